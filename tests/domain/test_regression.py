"""The maritime case study behind the domain interface gives the numbers it gave before.

``tests/domain/data/`` holds the design study's ``report.json`` and each mitigation's deploy
metrics, recorded on the code before the study and the deployment moved to
:mod:`save_odd.domain` (``SAVE_ODD_RECORD=1`` rewrites them; only do that on purpose).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
DEPLOYMENT = ROOT / "examples" / "maritime" / "deployment.yaml"
MITIGATIONS = ("controller", "crash-stop", "slow-down", "starboard", "predictive")
PERTURBATIONS = ("reckless:1@20", "speedup:2@20", "crowd:6@20")
"""The deployment's perturbations, early so that most of the 200 steps see them."""
RECORD = os.environ.get("SAVE_ODD_RECORD") == "1"
ARM_KEYS = (
    "f1",
    "f2",
    "violations",
    "detections",
    "adaptations",
    "recoveries",
    "mitigation_steps",
    "controller_switches",
    "manoeuvre_steps",
    "manoeuvre_changes",
    "first_violation_s",
    "first_detection_s",
    "first_adaptation_s",
    "controllers",
)


def _compare(name: str, got: dict[str, Any]) -> None:
    path = DATA / name
    if RECORD:
        path.write_text(json.dumps(got, indent=2) + "\n", encoding="utf-8")
    assert got == json.loads(path.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 sampled designs x 8 episodes of the example scenario cut to 300 s (seed 0)."""
    from save_odd.maritime.designs import run_designs
    from save_odd.maritime.scenario import read_scenario

    out = tmp_path_factory.mktemp("study")
    scenario = read_scenario(SCENARIO).model_copy(update={"horizon_s": 300.0})
    run_designs(
        scenario,
        n_designs=3,
        seed=0,
        episodes=8,
        out_dir=out,
        properties=scenario.properties,
    )
    return out


def test_design_study_report_unchanged(study: Path) -> None:
    report = json.loads((study / "report.json").read_text(encoding="utf-8"))
    _compare("design_report.json", report)


@pytest.mark.parametrize("mitigation", MITIGATIONS)
def test_deploy_metrics_unchanged(tmp_path: Path, study: Path, mitigation: str) -> None:
    from save_odd.domain.deploy import load_portfolio, run_deploy
    from save_odd.maritime.domain import MARITIME
    from save_odd.maritime.perturbations import parse_perturbation
    from save_odd.maritime.scenario import read_scenario

    result = run_deploy(
        MARITIME,
        read_scenario(DEPLOYMENT),
        load_portfolio(MARITIME, study),
        tmp_path,
        seeds=6,
        steps=200,
        perturbations=[parse_perturbation(s) for s in PERTURBATIONS],
        mitigation=mitigation,
    )
    got = {arm: {k: result.metrics[arm][k] for k in ARM_KEYS} for arm in ("baseline", "save")}
    got["perturbations"] = result.metrics["perturbations"]
    got["initial_controller"] = result.metrics["initial_controller"]
    got["iterations"] = result.metrics["latency_ms"]["iterations"]
    timeline = json.loads((tmp_path / "timeline.json").read_text(encoding="utf-8"))
    got["timeline"] = {k: timeline[k] for k in ("requirements", "adaptations", "seeds")}
    _compare(f"deploy_{mitigation}.json", got)
