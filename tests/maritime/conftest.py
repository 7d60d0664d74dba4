"""Fixtures of the maritime tests: the example scenario and a small, quick variant of it."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.maritime.scenario import Scenario, read_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
DEPLOYMENT = ROOT / "examples" / "maritime" / "deployment.yaml"


@pytest.fixture(scope="session")
def scenario() -> Scenario:
    return read_scenario(SCENARIO)


@pytest.fixture(scope="session")
def short_scenario(scenario: Scenario) -> Scenario:
    """The example with a 120 s horizon, for quick runs."""
    return scenario.model_copy(update={"horizon_s": 120.0})
