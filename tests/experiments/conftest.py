"""Fixtures of the campaign tests: a tiny design portfolio and a short, failure-prone campaign."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.domain.deploy import auto_designs
from save_odd.experiments.campaign import CampaignSpec
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.scenario import read_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
DEPLOYMENT = ROOT / "examples" / "maritime" / "deployment.yaml"

# Every drift from the first second, so that 3 ships x 120 s see failures in some replicates.
DRIFT = ("reckless:1@0", "speedup:3@0", "crowd:10@0")


@pytest.fixture(scope="session")
def designs_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    quick = read_scenario(SCENARIO).model_copy(update={"horizon_s": 60.0})
    folder = tmp_path_factory.mktemp("campaign-designs")
    auto_designs(MARITIME, quick, folder, n_designs=2, episodes=2)
    return folder


@pytest.fixture(scope="session")
def tiny_spec(designs_folder: Path) -> CampaignSpec:
    return CampaignSpec(
        scenario=str(DEPLOYMENT),
        designs=str(designs_folder),
        ships=3,
        steps=120,
        seed=7,
        perturbations=DRIFT,
        drop=("reckless", "speedup", "crowd"),
    )
