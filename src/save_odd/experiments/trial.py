"""Sea trials: run standard encounter sets (Imazu, DNV) with MASS designs and tabulate them.

Each case of :mod:`save_odd.maritime.encounters` runs once per design (it is deterministic:
scripted targets, no random draw). Per design and case the table gives the minimum hull-to-hull
separation, the closest point of approach (centre to centre, and when it came), the failures
``f1``/``f2`` of the scenario's thresholds, whether the hulls touched, the time to reach the
goal and the COLREGs verdict of :mod:`save_odd.maritime.judge`.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.domain.defaults import design_name
from save_odd.errors import ScenarioError
from save_odd.io.json_input import read_json_file
from save_odd.maritime.controller import ControllerDesign, parse_controller
from save_odd.maritime.encounters import CaseRun, EncounterCase, run_case, situation_output
from save_odd.maritime.judge import COLREGS_FAILURE, Verdict, judge_tracks
from save_odd.maritime.scenario import MassSpec, ThresholdSpec

__all__ = [
    "TrialRow",
    "designs_from_folder",
    "run_trial",
    "trial_json",
    "trial_table",
    "write_trial_outputs",
]


@dataclass(frozen=True)
class TrialRow:
    """One design on one case.

    Attributes:
        design: The MASS's controller.
        run: The simulated run.
        verdict: The COLREGs verdict on the MASS.
        failure_kinds: The failures counted (an ODD's ``failures``; ``colregs``, a COLREGs
            breach by the MASS, among them when the ODD lists it).
    """

    design: ControllerDesign
    run: CaseRun
    verdict: Verdict
    failure_kinds: tuple[str, ...] = ("f1", "f2")

    @property
    def case(self) -> EncounterCase:
        """The case."""
        return self.run.case

    def to_dict(self) -> dict[str, Any]:
        """The row as the ``cases`` entries of ``save-odd trial --json``."""
        run = self.run
        d = run.distance_m
        k, _j = np.unravel_index(int(np.argmin(d)), d.shape)
        failure = run.failure
        f1 = bool((run.ttc_s < run.thresholds.reaction_time_s).any())
        happened = {"f1": f1, "f2": bool((failure == 2).any()),
                    COLREGS_FAILURE: bool(self.verdict.violations)}  # fmt: skip
        return {
            "name": self.case.name,
            "file": self.case.file,
            "format": self.case.format,
            "design": self.design.label,
            "targets": len(self.case.targets),
            "min_separation_m": round(float(run.separation_m.min()), 1),
            "cpa_m": round(float(d[k].min()), 1),
            "tcpa_s": round(float(run.t[k]), 1),
            "f1": f1,
            "f2": happened["f2"],
            "collision": bool((run.separation_m <= 0.0).any()),
            "time_to_goal_s": run.time_to_goal_s,
            "colregs": self.verdict.to_dict(),
            "failures": [k for k in self.failure_kinds if happened.get(k, False)],
        }


def designs_from_folder(folder: str | Path) -> list[ControllerDesign]:
    """The designs of a ``save-odd design`` folder (its ``report.json``), in its order.

    Raises:
        ScenarioError: The folder has no readable report, or a row is no maritime design.
    """
    report = Path(folder) / "report.json"
    if not report.is_file():
        raise ScenarioError(f"{folder}: no report.json (not a `save-odd design` folder)")
    data = read_json_file(report, what="design report", error=ScenarioError)
    rows = data.get("designs") if isinstance(data, dict) else None
    if not isinstance(rows, list) or not rows:
        raise ScenarioError(f"{report}: designs: expected a non-empty list")
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict) or not isinstance(row.get("controller"), str):
            raise ScenarioError(f"{report}: designs[{i}].controller: expected WA,WB,WG text")
        try:
            out.append(parse_controller(row["controller"]))
        except ScenarioError as exc:
            raise ScenarioError(f"{report}: designs[{i}].controller: {exc}") from None
    return out


def run_trial(
    cases: Sequence[EncounterCase],
    designs: Sequence[ControllerDesign],
    *,
    mass: MassSpec | None = None,
    thresholds: ThresholdSpec | None = None,
    failure_kinds: Sequence[str] = ("f1", "f2"),
) -> list[TrialRow]:
    """Run every case with every design (designs outer), and judge the MASS's COLREGs duties.

    ``failure_kinds`` are the failures a row counts (an ODD's ``failures``): ``f1``, ``f2``
    and :data:`~save_odd.maritime.judge.COLREGS_FAILURE` are known; other names never occur.
    """
    rows = []
    kinds = tuple(failure_kinds)
    for design in designs:
        for case in cases:
            run = run_case(case, design, mass=mass, thresholds=thresholds)
            rows.append(TrialRow(design, run, judge_tracks(run.tracks()), kinds))
    return rows


def trial_json(rows: Sequence[TrialRow]) -> dict[str, Any]:
    """``{"cases": [...]}``, one entry per design and case."""
    return {"cases": [r.to_dict() for r in rows]}


def trial_table(rows: Sequence[TrialRow]) -> str:
    """A Markdown table: one line per design and case, then each design's totals."""
    head = (
        "| design | case | targets | min sep (m) | CPA (m) | at (s) | f1 | f2 | collision "
        "| time to goal (s) | COLREGs breaches |\n"
        "|---|---|---:|---:|---:|---:|---|---|---|---:|---|"
    )
    lines = [head]
    for r in rows:
        d = r.to_dict()
        goal = "-" if d["time_to_goal_s"] is None else f"{d['time_to_goal_s']:.0f}"
        rules = ", ".join(f"{v['rule']} ({v['target']}, {v['time_s']:.0f} s)"
                          for v in d["colregs"]["violations"]) or "none"  # fmt: skip
        lines.append(
            f"| {d['design']} | {d['name']} | {d['targets']} | {d['min_separation_m']:.0f} | "
            f"{d['cpa_m']:.0f} | {d['tcpa_s']:.0f} | {'yes' if d['f1'] else 'no'} | "
            f"{'yes' if d['f2'] else 'no'} | {'yes' if d['collision'] else 'no'} | {goal} | "
            f"{rules} |"
        )
    lines.append("")
    lines.append("| design | cases | collisions | near misses (f2) | f1 | reached goal | "
                 "cases with a breach |")  # fmt: skip
    lines.append("|---|---:|---:|---:|---:|---:|---:|")
    for label in dict.fromkeys(r.design.label for r in rows):
        ds = [r.to_dict() for r in rows if r.design.label == label]
        lines.append(
            f"| {label} | {len(ds)} | {sum(d['collision'] for d in ds)} | "
            f"{sum(d['f2'] for d in ds)} | {sum(d['f1'] for d in ds)} | "
            f"{sum(d['time_to_goal_s'] is not None for d in ds)} | "
            f"{sum(bool(d['colregs']['violations']) for d in ds)} |"
        )
    return "\n".join(lines) + "\n"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "case"


def _situation(row: TrialRow) -> dict[str, Any]:
    run = row.run
    own_xy = np.stack([run.x[:, 0], run.y[:, 0]], axis=-1)
    targets = []
    for j in range(1, run.x.shape[1]):
        r = np.stack([run.x[:, j] - run.x[:, 0], run.y[:, j] - run.y[:, 0]], -1)
        vo = np.stack([np.sin(run.heading[:, 0]), np.cos(run.heading[:, 0])], -1) * run.speed[:, :1]
        vt = np.stack([np.sin(run.heading[:, j]), np.cos(run.heading[:, j])], -1)
        vt = vt * run.speed[:, j : j + 1]
        from save_odd.maritime.cpa import cpa

        tcpa, dcpa = cpa(r, vt - vo)
        targets.append({
            "xy": np.stack([run.x[:, j], run.y[:, j]], -1),
            "sog_ms": run.speed[:, j],
            "cog_deg": np.degrees(run.heading[:, j]),
            "cpa_m": dcpa,
            "tcpa_s": tcpa,
        })  # fmt: skip
    from save_odd import __version__

    return situation_output(row.case, run.t, own_xy, run.speed[:, 0], targets, version=__version__)


def write_trial_outputs(rows: Sequence[TrialRow], folder: Path) -> list[Path]:
    """Write the table, the JSON and, per design and case, a situation_output and a picture.

    Files: ``trial.json``, ``trial.md``, ``design_NN/<case>.situation_output.json`` and
    ``design_NN/<case>.png`` in ``folder``.

    Returns:
        The files written.
    """
    from save_odd.maritime.encounters.picture import plot_case

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    labels = list(dict.fromkeys(r.design.label for r in rows))
    seen: dict[str, int] = {}
    for r in rows:
        sub = folder / design_name(labels.index(r.design.label))
        sub.mkdir(exist_ok=True)
        base = _slug(Path(r.case.file).stem)
        key = f"{sub}/{base}"
        seen[key] = seen.get(key, 0) + 1
        if seen[key] > 1:
            base = f"{base}_{seen[key]}"
        js = sub / f"{base}.situation_output.json"
        js.write_text(json.dumps(_situation(r), indent=1, allow_nan=False) + "\n", encoding="utf-8")
        written += [js, plot_case(r.run, r.verdict, sub / f"{base}.png")]
    summary = trial_json(rows)
    for case in summary["cases"]:
        if case["time_to_goal_s"] is not None and not math.isfinite(case["time_to_goal_s"]):
            case["time_to_goal_s"] = None
    (folder / "trial.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    (folder / "trial.md").write_text(trial_table(rows), encoding="utf-8")
    return [*written, folder / "trial.json", folder / "trial.md"]
