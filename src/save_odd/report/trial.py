"""The report's sea-trial section: every case's separation, failures and COLREGs verdict.

It reads the ``trial.json`` that ``save-odd trial --out`` writes; the tracks' pictures beside
it (``design_NN/<case>.png``) are the report's figures of the run.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from save_odd.report.html import Section, Table

__all__ = ["trial_section"]


def _metres(value: Any) -> str:
    return "-" if value is None else f"{float(value):,.0f}"


def _breaches(colregs: Mapping[str, Any]) -> str:
    rules = sorted({str(v.get("rule")) for v in colregs.get("violations", [])})
    return ", ".join(rules) if rules else "none"


def trial_section(path: Path, data: Mapping[str, Any]) -> Section:
    """One row per design and case, and a paragraph counting collisions, near misses, goals."""
    cases = data["cases"]
    rows = tuple(
        (
            c["design"],
            c["name"],
            c["targets"],
            _metres(c["min_separation_m"]),
            _metres(c["cpa_m"]),
            "yes" if c["f1"] else "no",
            "yes" if c["f2"] else "no",
            "yes" if c["collision"] else "no",
            _metres(c["time_to_goal_s"]),
            _breaches(c["colregs"]),
        )
        for c in cases
    )
    table = Table(
        f"sea trials: {len(cases)} runs (design x case)",
        (
            "design",
            "case",
            "targets",
            "min separation (m)",
            "CPA (m)",
            "f1",
            "f2",
            "collision",
            "time to goal (s)",
            "COLREGs breaches (our judge)",
        ),
        rows,
    )
    n = len(cases)
    text = (
        f"{n} runs: {sum(bool(c['collision']) for c in cases)} with a collision (hulls "
        f"touched), {sum(bool(c['f2']) for c in cases)} with a near miss (f2), "
        f"{sum(c['time_to_goal_s'] is not None for c in cases)} reaching the goal, "
        f"{sum(bool(c['colregs'].get('violations')) for c in cases)} with a COLREGs breach by "
        "our judge. The pictures of the tracks follow among the run's figures."
    )
    return Section(f"Sea trials ({path.name})", text, (table,))
