"""Sea trials: the table, the JSON keys the checks read, the DNV output and the pictures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.errors import ScenarioError
from save_odd.experiments.trial import (
    designs_from_folder,
    run_trial,
    trial_json,
    trial_table,
    write_trial_outputs,
)
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.encounters import read_encounter

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime" / "encounters"
KEYS = {"name", "file", "format", "targets", "min_separation_m", "cpa_m", "tcpa_s", "f1", "f2",
        "collision", "time_to_goal_s", "colregs"}  # fmt: skip


def test_a_blind_design_collides_and_a_cautious_one_does_not() -> None:
    case = read_encounter(EXAMPLES / "dnv_baseline_01.json")
    blind, careful = ControllerDesign(0, 0, 1), ControllerDesign(3, 3, 1)
    rows = run_trial([case], [blind, careful])
    out = trial_json(rows)["cases"]
    assert set(out[0]) >= KEYS and out[0]["design"] == "0,0,1"
    assert out[0]["collision"] and out[0]["f2"] and out[0]["min_separation_m"] <= 0
    assert not out[1]["collision"] and out[1]["min_separation_m"] > 0
    assert out[0]["cpa_m"] < out[1]["cpa_m"]
    assert out[0]["colregs"]["judge"] == "save-odd colregs"
    table = trial_table(rows)
    assert "| 0,0,1 | DNV baseline 01: HO |" in table and "| 3,3,1 | 1 | 0 |" in table


def test_outputs_are_dnv_situation_output_and_png(tmp_path: Path) -> None:
    case = read_encounter(EXAMPLES / "dnv_baseline_02.json")
    rows = run_trial([case], [ControllerDesign(1, 1, 1)])
    files = write_trial_outputs(rows, tmp_path)
    names = {p.name for p in files}
    assert {"trial.json", "trial.md", "dnv_baseline_02.png"} <= names
    sit = json.loads((tmp_path / "design_00" / "dnv_baseline_02.situation_output.json").read_text())
    events = sit["systemUnderTest"]["eventData"]
    assert sit["version"] == "0.2.0" and len(events) > 10
    first = events[0]
    assert first["time"].endswith("Z") and len(first["waypoints"]) == 2
    tgt = first["targetShips"][0]
    assert {"position", "sog", "cog", "cpa", "tcpa"} <= set(tgt)
    assert abs(first["waypoints"][0]["position"]["lat"] - 58.7634) < 0.01  # own ship's start
    assert (tmp_path / "design_00" / "dnv_baseline_02.png").read_bytes()[:4] == b"\x89PNG"


def test_designs_folder(tmp_path: Path) -> None:
    (tmp_path / "report.json").write_text(json.dumps({"designs": [{"controller": "1,2,3"}]}))
    assert designs_from_folder(tmp_path) == [ControllerDesign(1, 2, 3)]
    (tmp_path / "report.json").write_text(json.dumps({"designs": [{"controller": "x"}]}))
    with pytest.raises(ScenarioError, match=r"designs\[0\].controller"):
        designs_from_folder(tmp_path)
    with pytest.raises(ScenarioError, match=r"no report\.json"):
        designs_from_folder(tmp_path / "none")
