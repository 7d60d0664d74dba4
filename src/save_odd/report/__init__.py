"""Reports a person wants to look at: figures and self-contained HTML from any run folder."""

from __future__ import annotations

from save_odd.report.figures import (
    criticality_heatmap,
    png_bytes,
    rq1_figure,
    rq2_figure,
    rq3_figure,
    scg_graph,
    sweep_figure,
)
from save_odd.report.html import Figure, Section, Table, render_html, write_html
from save_odd.report.run import DEFAULT_PROPERTIES, build_report, collect_sections

__all__ = [
    "DEFAULT_PROPERTIES",
    "Figure",
    "Section",
    "Table",
    "build_report",
    "collect_sections",
    "criticality_heatmap",
    "png_bytes",
    "render_html",
    "rq1_figure",
    "rq2_figure",
    "rq3_figure",
    "scg_graph",
    "sweep_figure",
    "write_html",
]
