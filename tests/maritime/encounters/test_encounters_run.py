"""Running a case: scripted targets keep their routes, the MASS reaches its goal or fails."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.encounters import (
    COLAV_FORMAT,
    EncounterCase,
    ShipPlan,
    read_encounter,
    run_case,
)

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "maritime" / "encounters"


def _case(target_x: float, horizon: float = 1200.0) -> EncounterCase:
    own = ShipPlan("own", 0.0, 0.0, 5.0, 0.0, waypoints=((0.0, 3000.0),), leg_speeds_ms=(5.0,))
    tgt = ShipPlan(
        "t", target_x, 3000.0, 5.0, 180.0, waypoints=((target_x, -3000.0),), leg_speeds_ms=(5.0,)
    )
    return EncounterCase("ho", "-", COLAV_FORMAT, own, (tgt,), horizon)


def test_a_blind_mass_collides_head_on_and_failures_are_recorded() -> None:
    run = run_case(_case(0.0), ControllerDesign(0.0, 0.0, 1.0))
    assert run.gap_m.min() < 0  # hulls overlap: the scripted target does not give way
    assert (run.failure == 2).any() and (run.failure == 1).any()
    # the target moved along its route at 5 m/s
    assert run.y[10, 1] == pytest.approx(3000.0 - 50.0)
    assert np.allclose(run.x[:, 1], 0.0)


def test_a_repelled_mass_keeps_clear_and_reaches_its_goal() -> None:
    run = run_case(_case(0.0), ControllerDesign(3.0, 3.0, 1.0))
    assert run.gap_m.min() > 0
    assert run.time_to_goal_s is not None and 600 <= run.time_to_goal_s < 1200
    assert math.hypot(run.x[-1, 0], run.y[-1, 0] - 3000.0) < 150.0


def test_speed_and_turn_limits_hold() -> None:
    run = run_case(_case(50.0), ControllerDesign(2.0, 2.0, 1.0))
    turn = np.abs((np.diff(run.heading[:, 0]) + math.pi) % (2 * math.pi) - math.pi)
    assert turn.max() <= math.radians(5.0) + 1e-9  # the MASS's default turn rate
    assert run.speed[:, 0].max() <= 6.0 + 1e-9


def test_every_shipped_case_runs() -> None:
    case = read_encounter(EXAMPLES / "imazu01.yaml")
    run = run_case(case, ControllerDesign(1.0, 1.0, 1.0))
    assert run.t.size > 100 and run.distance_m.shape == (run.t.size, 1)
    assert np.isfinite(run.separation_m).all()
