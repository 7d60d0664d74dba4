from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.errors import ExperimentError
from save_odd.experiments.campaign import CampaignSpec
from save_odd.experiments.executor import Executor
from save_odd.experiments.sweep import point_folder, run_sweep, sweep_specs


def test_specs_replace_the_scenarios_perturbation(tiny_spec: CampaignSpec) -> None:
    specs = sweep_specs(tiny_spec, "speedup", [1.0, 2.5], 30)
    assert [s.perturbations[-1] for s in specs] == ["speedup:1@30", "speedup:2.5@30"]
    assert [p for p in specs[0].perturbations if p.startswith("speedup")] == ["speedup:1@30"]
    assert all("speedup" in s.drop for s in specs)
    assert [s.extra["strength"] for s in specs] == [1.0, 2.5]


@pytest.mark.parametrize(
    ("name", "strengths", "message"),
    [
        ("speedup", [], "at least one strength"),
        ("speedup", [1.0, 1.0], "strengths repeat"),
        ("speedup", [-1.0], "sweep: perturbation"),
        ("warp", [1.0], "sweep: perturbation"),
    ],
)
def test_bad_sweeps(
    tiny_spec: CampaignSpec, name: str, strengths: list[float], message: str
) -> None:
    with pytest.raises(ExperimentError, match=message):
        sweep_specs(tiny_spec, name, strengths, 0)


def test_sweep_writes_points_json_and_plot(tiny_spec: CampaignSpec, tmp_path: Path) -> None:
    ticks: list[tuple[int, int]] = []
    data = run_sweep(
        tiny_spec,
        tmp_path,
        name="speedup",
        strengths=[1.0, 3.0],
        at_s=0,
        replicates=2,
        executor=Executor(workers=2),
        progress=lambda d, t: ticks.append((d, t)),
    )
    assert [p["strength"] for p in data["points"]] == [1.0, 3.0]
    assert ticks[-1] == (4, 4)
    assert all(p["arms"]["baseline"]["episodes"] == 6 for p in data["points"])
    assert json.loads((tmp_path / "sweep.json").read_text()) == data
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert (point_folder(tmp_path, "speedup", 3.0) / "replicates" / "r00001.json").is_file()
    again = run_sweep(
        tiny_spec, tmp_path, name="speedup", strengths=[1.0, 3.0], at_s=0, replicates=2
    )
    assert again == data  # resumed from the folders: nothing run again, the same numbers
