"""The maritime twin hook: ``FleetStep.world`` and ``world_perturbations`` recover a drift."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from save_odd.domain.protocol import FleetStep
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.perturbations import parse_perturbation
from save_odd.maritime.world import WORLD_QUANTITIES

SCENARIO = Path(__file__).parents[2] / "examples" / "maritime" / "scenario.yaml"
DESIGN = ControllerDesign(1.911, 0.8094, 0.1229)  # the design-time controller of the campaigns


def observed_world(perturbations: list[str], *, seed: int = 5, episodes: int = 24) -> dict:
    """Means of FleetStep.world over a run, NaNs ignored (what the Monitor hands the hook)."""
    scenario = MARITIME.read_scenario(SCENARIO)
    perts = [parse_perturbation(p) for p in perturbations]
    sim = MARITIME.simulator(scenario, DESIGN, episodes, seed, perturbations=perts)
    acc: dict[str, list[np.ndarray]] = {}
    sim.reset(seed=seed)
    for _ in range(scenario.steps):
        step = sim.step()
        assert isinstance(step, FleetStep)
        for k, v in step.world.items():
            acc.setdefault(k, []).append(np.asarray(v, dtype=np.float64))
    return {k: float(np.nanmean(np.concatenate(v))) for k, v in acc.items()}


def by_name(perts: tuple) -> dict[str, float]:
    return {p.name: p.factor for p in perts}


def test_world_is_filled_per_episode() -> None:
    scenario = MARITIME.read_scenario(SCENARIO)
    sim = MARITIME.simulator(scenario, DESIGN, 3, 1, perturbations=[])
    step = sim.step()
    assert set(step.world) == set(WORLD_QUANTITIES)
    assert all(np.asarray(v).shape == (3,) for v in step.world.values())
    counts = np.asarray(step.values["count_a"]) + np.asarray(step.values["count_b"])
    np.testing.assert_array_equal(step.world["targets_in_range"], counts)


def test_reckless_traffic_does_not_comply_and_compliant_traffic_does() -> None:
    assert observed_world([], episodes=6)["giveway_complied"] == 1.0
    assert observed_world(["reckless:1@0"], episodes=6)["giveway_complied"] == 0.0


@pytest.mark.parametrize("factor", [2.0, 3.0])
def test_speedup_is_recovered_within_20_percent(factor: float) -> None:
    found = by_name(
        MARITIME.world_perturbations(
            MARITIME.read_scenario(SCENARIO), observed_world([f"speedup:{factor:g}@0"])
        )
    )
    assert abs(found["speedup"] - factor) <= 0.2 * factor
    assert "reckless" not in found


def test_paper_drift_is_recovered() -> None:
    world = observed_world(["speedup:2@0", "crowd:6@0"])
    found = by_name(MARITIME.world_perturbations(MARITIME.read_scenario(SCENARIO), world))
    assert abs(found["speedup"] - 2.0) <= 0.4
    assert 3 <= found["crowd"] <= 9
    assert "reckless" not in found


def test_design_time_world_needs_no_crowd_and_no_reckless() -> None:
    world = observed_world([])
    found = by_name(MARITIME.world_perturbations(MARITIME.read_scenario(SCENARIO), world))
    assert set(found) <= {"speedup"} and abs(found.get("speedup", 1.0) - 1.0) <= 0.15


def test_missing_quantities_change_nothing() -> None:
    assert MARITIME.world_perturbations(MARITIME.read_scenario(SCENARIO), {}) == ()
    found = by_name(
        MARITIME.world_perturbations(
            MARITIME.read_scenario(SCENARIO),
            {"giveway_complied": 0.25, "target_speed_kn": float("nan")},
        )
    )
    assert found == {"reckless": 0.75}
