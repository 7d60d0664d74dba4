"""Fixtures of the driving tests: the example files and a small, quick scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.driving.scenario import DrivingScenario, read_scenario
from save_odd.odd import ODD

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "driving"
SCENARIO = EXAMPLES / "scenario.yaml"
DEPLOYMENT = EXAMPLES / "deployment.yaml"


@pytest.fixture(scope="session")
def scenario() -> DrivingScenario:
    return read_scenario(SCENARIO)


@pytest.fixture(scope="session")
def small(scenario: DrivingScenario) -> DrivingScenario:
    """The example with 6 vehicles and an 8 s horizon, for quick runs."""
    return scenario.model_copy(update={"vehicles_count": 6, "horizon_s": 8.0})


@pytest.fixture(scope="session")
def odd() -> ODD:
    return ODD.from_yaml(EXAMPLES / "odd.yaml")
