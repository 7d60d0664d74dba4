"""The deployment timeline counts each of the domain's failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from save_odd.domain.timeline import build_timeline, plot_timeline


def test_timeline_counts_every_failure_name(tmp_path: Path) -> None:
    base = np.array([[0, 3], [1, 0], [2, 3]], dtype=np.int8)  # (steps, seeds)
    save = np.array([[0, 0], [1, 0], [0, 0]], dtype=np.int8)
    timeline = build_timeline(
        base,
        save,
        [],
        [],
        dt=0.5,
        properties=['P<=0.1 [ F<=4 "slow" ]', 'P<=0.1 [ F<=4 "crash" ]'],
        perturbations=["faster-traffic", "push:2@1"],
        failure_names=("", "slow", "gap", "crash"),
    )
    assert timeline["seeds"][1] == {
        "seed": 1,
        "baseline_slow": 0,
        "baseline_gap": 0,
        "baseline_crash": 2,
        "save_slow": 0,
        "save_gap": 0,
        "save_crash": 0,
        "baseline_collision": True,  # the last failure name is the collision
        "save_collision": False,
    }
    assert timeline["worst_failure"] == "crash"  # what the report and the CLI name
    assert timeline["cumulative"]["baseline"]["crash"] == [1, 1, 2]
    assert [r["baseline_failures"] for r in timeline["requirements"]] == [1, 1]
    plot_timeline(timeline, tmp_path / "t.png")  # a spec without @TIME draws no line
    assert (tmp_path / "t.png").stat().st_size > 0
