"""Self-contained HTML reports: sections of text, tables and PNG figures embedded as base64."""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

__all__ = ["Figure", "Section", "Table", "render_html", "write_html"]


@dataclass(frozen=True)
class Table:
    """A table: a caption, column names and rows of cells (rendered as text)."""

    caption: str
    columns: tuple[str, ...]
    rows: tuple[tuple[object, ...], ...]


@dataclass(frozen=True)
class Figure:
    """A PNG figure with a caption."""

    caption: str
    png: bytes = field(repr=False)


@dataclass(frozen=True)
class Section:
    """A report section.

    Attributes:
        title: Heading.
        text: Paragraphs (separated by blank lines).
        tables: Tables after the text.
        figures: Figures after the tables.
        details: Tables in a collapsed ``<details>`` block at the end (e.g. configuration).
        details_title: The summary line of that block.
        anchor: The section's id in the page (default ``s<position>``).
    """

    title: str
    text: str = ""
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()
    details: tuple[Table, ...] = ()
    details_title: str = "configuration"
    anchor: str = ""


_STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222}
h1{border-bottom:2px solid #444}h2{margin-top:2em;border-bottom:1px solid #bbb}
table{border-collapse:collapse;margin:1em 0;font-size:0.85em}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:left}th{background:#eee}
caption{font-weight:bold;text-align:left;padding:4px 0}
figure{margin:1em 0}figcaption{font-size:0.85em;color:#555}img{max-width:100%}
p.meta{color:#666;font-size:0.85em}
summary{cursor:pointer;color:#444;margin:1em 0}
"""


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return ", ".join(str(v) for v in value) or "-"
    return "-" if value is None else str(value)


def _table(tab: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in tab.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_cell(c))}</td>" for c in row) + "</tr>"
        for row in tab.rows
    )
    return (
        f"<table><caption>{html.escape(tab.caption)}</caption>"
        f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    )


def render_html(title: str, sections: Sequence[Section], *, subtitle: str = "") -> str:
    """The whole report as one HTML string, figures embedded (no external resources)."""
    out = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
        f"</title><style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>"
    ]
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    out.append(f"<p class='meta'>{html.escape(subtitle)} generated {stamp} by save-odd</p>")
    for k, sec in enumerate(sections):
        anchor = html.escape(sec.anchor or f"s{k}")
        out.append(f"<section id='{anchor}'><h2>{html.escape(sec.title)}</h2>")
        for para in filter(None, sec.text.split("\n\n")):
            out.append(f"<p>{html.escape(para)}</p>")
        out.extend(_table(tab) for tab in sec.tables)
        for fig in sec.figures:
            data = base64.b64encode(fig.png).decode("ascii")
            out.append(
                f"<figure><img alt='{html.escape(fig.caption)}' "
                f"src='data:image/png;base64,{data}'><figcaption>"
                f"{html.escape(fig.caption)}</figcaption></figure>"
            )
        if sec.details:
            out.append(f"<details><summary>{html.escape(sec.details_title)}</summary>")
            out.extend(_table(tab) for tab in sec.details)
            out.append("</details>")
        out.append("</section>")
    out.append("</body></html>")
    return "\n".join(out)


def write_html(
    path: str | Path, title: str, sections: Sequence[Section], *, subtitle: str = ""
) -> Path:
    """Write :func:`render_html` to ``path``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(render_html(title, sections, subtitle=subtitle), encoding="utf-8")
    return p
