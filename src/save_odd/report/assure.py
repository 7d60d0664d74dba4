"""The assurance case as a section of the HTML report: counts per requirement, open goals."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from save_odd.analysis.assure import GOAL_CLASSES, AssuranceCase
from save_odd.errors import ExperimentError
from save_odd.report.html import Section, Table, write_html

__all__ = ["ASSURANCE_ANCHOR", "assurance_section", "case_file_section", "write_assurance_html"]

ASSURANCE_ANCHOR = "assurance"
"""The report's anchor of the assurance section (``report.html#assurance``)."""
_OPEN_ROWS = 200


def _section(elements: Mapping[str, Mapping[str, Any]], source: str) -> Section:
    counts: dict[str, dict[str, int]] = {}
    open_rows: list[tuple[object, ...]] = []
    for key, node in elements.items():
        classes = [c for c in node.get("classes") or [] if c in GOAL_CLASSES]
        if not classes or not key.startswith("G_p"):
            continue
        req = key[2:].split("_", 1)[0]
        row = counts.setdefault(req, dict.fromkeys(GOAL_CLASSES, 0))
        row[classes[0]] += 1
        if node.get("undeveloped") and len(open_rows) < _OPEN_ROWS:
            open_rows.append((key, classes[0], str(node.get("text", ""))))
    top = elements.get("G_top", {})
    text = (
        f"GSN argument {source} (gsn2x YAML). Top goal: {top.get('text', '?')}.\n\n"
        "A situation's goal is supported by a solution pointing at the check result only when "
        "the evidence supports it; failing, never visited, prior-dominated and undecided "
        "situations are undeveloped goals, never solved ones."
    )
    summary = Table(
        "Situation goals per requirement",
        ("requirement", *GOAL_CLASSES),
        tuple((req, *(row[c] for c in GOAL_CLASSES)) for req, row in counts.items()),
    )
    tables = [summary]
    if open_rows:
        caption = "Undeveloped goals" + (
            f" (first {_OPEN_ROWS})" if len(open_rows) == _OPEN_ROWS else ""
        )
        tables.append(Table(caption, ("goal", "status", "text"), tuple(open_rows)))
    return Section("Assurance case", text, tuple(tables), anchor=ASSURANCE_ANCHOR)


def assurance_section(case: AssuranceCase, source: str = "case.gsn.yaml") -> Section:
    """The report section of an assurance case."""
    return _section(case.elements, source)


def case_file_section(path: Path) -> Section:
    """The report section of a case file ``save-odd assure`` wrote.

    Raises:
        ExperimentError: The file is not a GSN case.
    """
    from save_odd.io.yaml_lines import read_located_yaml

    located = read_located_yaml(path, what="assurance case", error=ExperimentError)
    if not isinstance(located.data, dict) or "G_top" not in located.data:
        raise ExperimentError(f"{path}: not an assurance case written by save-odd assure")
    return _section(located.data, path.name)


def write_assurance_html(path: Path, case: AssuranceCase, *, title: str) -> Path:
    """A one-section HTML report of the case (its anchor :data:`ASSURANCE_ANCHOR`)."""
    return write_html(path, title, [assurance_section(case)])
