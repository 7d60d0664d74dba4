"""The driving twin hook: ``FleetStep.world`` and ``world_perturbations`` recover a drift."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from save_odd.driving.world import WORLD_QUANTITIES

pytest.importorskip("highway_env")

from save_odd.driving.domain import DRIVING
from save_odd.driving.perturbations import parse_perturbation

SCENARIO = Path(__file__).parents[2] / "examples" / "driving" / "scenario.yaml"


def observed_world(perturbations: list[str], *, episodes: int = 4, steps: int = 20) -> dict:
    """Means of FleetStep.world over a run, NaNs ignored (what the Monitor hands the hook)."""
    scenario = DRIVING.read_scenario(SCENARIO)
    perts = [parse_perturbation(p) for p in perturbations]
    sim = DRIVING.simulator(
        scenario, DRIVING.parse_design(DRIVING.default_design), episodes, 7, perturbations=perts
    )
    acc: dict[str, list[np.ndarray]] = {}
    for _ in range(steps):
        step = sim.step()
        assert set(step.world) == set(WORLD_QUANTITIES)
        for k, v in step.world.items():
            assert np.asarray(v).shape == (episodes,)
            acc.setdefault(k, []).append(np.asarray(v, dtype=np.float64))
    return {k: float(np.nanmean(np.concatenate(v))) for k, v in acc.items()}


def test_faster_traffic_and_aggressive_drivers_are_recovered() -> None:
    scenario = DRIVING.read_scenario(SCENARIO)
    world = observed_world(["faster:1.4@0", "aggressive:0.5@0"])
    found = {p.name: p.factor for p in DRIVING.world_perturbations(scenario, world)}
    assert abs(found["faster"] - 1.4) <= 0.2 * 1.4
    assert 0.15 <= found["aggressive"] <= 0.7  # the share in range: aggressive drivers leave it
    assert "traffic" not in found


def test_extra_traffic_is_recovered_and_calm_traffic_needs_nothing() -> None:
    scenario = DRIVING.read_scenario(SCENARIO)
    found = {
        p.name: p.factor
        for p in DRIVING.world_perturbations(scenario, observed_world(["traffic:6@0"]))
    }
    assert 3 <= found["traffic"] <= 9 and "aggressive" not in found
    calm = {p.name for p in DRIVING.world_perturbations(scenario, observed_world([]))}
    assert "aggressive" not in calm and "traffic" not in calm
    assert DRIVING.world_perturbations(scenario, {}) == ()
