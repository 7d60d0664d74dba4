"""The efficiency statistic: progress to goal, per episode and per fleet."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.deploy import FleetSystem
from save_odd.maritime.scenario import read_scenario
from save_odd.maritime.simulator import MaritimeSim

SCENARIO = Path(__file__).parents[2] / "examples" / "maritime" / "scenario.yaml"


def test_progress_is_the_distance_gained_on_the_goal() -> None:
    sc = read_scenario(SCENARIO)
    sim = MaritimeSim(sc, ControllerDesign(0.0, 0.0, 1.0), 4, 3, perturbations=[])
    goal = sim.goal.copy()
    d0 = np.hypot(goal[:, 0] - sim.x[:, 0], goal[:, 1] - sim.y[:, 0])
    for _ in range(30):
        sim.step()
    d1 = np.hypot(goal[:, 0] - sim.x[:, 0], goal[:, 1] - sim.y[:, 0])
    same = (sim.goal == goal).all(axis=1)  # no goal reached, no failure in 30 s
    assert same.any()
    np.testing.assert_allclose(sim.progress_m[same], (d0 - d1)[same], rtol=1e-9)
    assert (sim.progress_m[same] > 0).all()  # a goal-seeker gains on its goal
    assert (sim.progress_m <= 30 * sc.mass.max_speed_ms + 1e-9).all()


def test_fleet_statistics_report_progress_and_ship_hours() -> None:
    sc = read_scenario(SCENARIO)
    design = ControllerDesign(1.0, 1.0, 1.0)
    sim = MaritimeSim(sc, design, 3, 1, perturbations=[])
    fleet = FleetSystem(sim, {"d": design}, "d", mitigation="controller")
    for _ in range(60):
        fleet.step()
    stats = fleet.statistics()
    assert stats["ship_hours"] == 3 * 60 * sc.time_step_s / 3600.0
    assert stats["progress"] == float(sim.progress_m.sum()) and stats["progress"] > 0
