"""Our engine on the authors' published inputs, their numbers beside ours."""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.analysis import synthesise
from save_odd.engine import check
from save_odd.errors import ExperimentError
from save_odd.experiments.rq1 import authors_properties
from save_odd.io.text import read_text
from save_odd.scg import AugmentedSCG, load_any

__all__ = ["AuthorsComparison", "lazy_turn_model", "parse_authors_rq1", "reproduce_authors"]


def lazy_turn_model(scg: AugmentedSCG) -> AugmentedSCG:
    """The authors' generated model: a ``Turn`` module makes each step happen with p = 1/2.

    Their ``[monitor_time]`` command is enabled with ``[check_situation]``, so per tick the
    situation moves with probability 1/2 and stays otherwise: ``(I + P) / 2``.
    """
    P = scg.dense_matrix()
    lazy = 0.5 * np.eye(P.shape[0]) + 0.5 * P
    return AugmentedSCG.from_matrix(lazy, states=scg.states, failures=scg.failures)


def _authors_row(line: str, where: str) -> dict[str, Any]:
    parts = line.split()
    if len(parts) < 4:
        raise ExperimentError(f"{where}: expected 4 fields, got {len(parts)}")
    if not (parts[0].startswith("[") and parts[0].endswith("]")):
        raise ExperimentError(f"{where}: violated properties {parts[0]!r} must look like [f1,f2]")
    violated = [v for v in parts[0][1:-1].split(",") if v]
    try:
        worst = float(parts[1])
    except ValueError:
        raise ExperimentError(f"{where}: worst value {parts[1]!r} is not a number") from None
    if not math.isfinite(worst):
        raise ExperimentError(f"{where}: worst value {parts[1]!r} is not finite")
    if parts[2] not in ("True", "False"):
        raise ExperimentError(f"{where}: success {parts[2]!r} must be True or False")
    text = " ".join(parts[3:])
    try:
        sinks = ast.literal_eval(text)  # a Python list literal, never eval
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        raise ExperimentError(f"{where}: sinks {text!r} are not a list literal") from None
    if not isinstance(sinks, list) or not all(isinstance(x, str) for x in sinks):
        raise ExperimentError(f"{where}: sinks {text!r} must be a list of situation names")
    return {"violated": violated, "worst": worst, "success": parts[2] == "True", "sinks": sinks}


def parse_authors_rq1(path: Path) -> list[dict[str, Any]]:
    """Read ``rq1-authors-results.txt``: violated, worst error, success, sinks per line."""
    text = read_text(path, what="authors' results file")
    return [
        _authors_row(line, f"{path}, line {line_no}")
        for line_no, line in enumerate(text.splitlines(), start=1)
        if line.strip()
    ]


@dataclass(frozen=True)
class AuthorsComparison:
    """Their published figures beside ours."""

    variant20: dict[str, Any]
    coverage_grid: dict[str, Any]
    pre_deployment: list[dict[str, Any]]

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form."""
        return {
            "variant20": self.variant20,
            "coverage_grid": self.coverage_grid,
            "pre_deployment": self.pre_deployment,
        }


def reproduce_authors(paper_dir: Path) -> AuthorsComparison:
    """Check the authors' deployment model, coverage grid and pre-deployment matrices."""
    if not paper_dir.is_dir():
        raise ExperimentError(f"the authors' artefacts are not at {paper_dir}")
    props = authors_properties()
    results = paper_dir / "rq1-authors-results.txt"
    rows = parse_authors_rq1(results)
    if len(rows) < 20:
        raise ExperimentError(
            f"{results}: expected 20 result lines (one per variant), got {len(rows)}"
        )
    theirs = rows[19]
    model = load_any(paper_dir / "rq1-variant20-deployment.csv")
    ours = synthesise(model, props, max_sinks=None)
    lazy = synthesise(lazy_turn_model(model), props, max_sinks=None)
    limited = synthesise(model, props, max_sinks=4)
    variant20 = {
        "theirs": theirs,
        "ours_one_step": {
            "worst": ours.worst_criticality,
            "sinks": list(ours.sinks),
            "success": ours.success,
            "vacuous": ours.vacuous,
        },
        "ours_turn_semantics": {"worst": lazy.worst_criticality, "sinks": list(lazy.sinks)},
        "ours_max_4_sinks": {"success": limited.success, "sinks": list(limited.sinks)},
        "worst_difference": ours.worst_criticality - theirs["worst"],
        "same_sinks": list(ours.sinks) == theirs["sinks"],
    }
    grid = load_any(paper_dir / "coverageGrid.csv")
    r = check(grid, props)
    coverage = {
        "situations": list(r.situations),
        "values": r.values.tolist(),
        "violated": r.violated.tolist(),
        "ranking": r.ranking(),
    }
    pre = []
    for k in range(20):
        m = load_any(paper_dir / f"pre-deploy-counts-{k}.csv")
        rk = check(m, props)
        pre.append(
            {
                "file": f"pre-deploy-counts-{k}.csv",
                "violations": int(rk.violated.sum()),
                "max_f1": float(rk.values[:, 0].max()),
                "max_f2": float(rk.values[:, 1].max()),
            }
        )
    return AuthorsComparison(variant20, coverage, pre)
