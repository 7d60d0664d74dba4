"""The MASS's COLREGs evasion: give-way alters to starboard, stand-on holds, hysteresis."""

from __future__ import annotations

import numpy as np
import pytest

from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign, parse_controller
from save_odd.maritime.evasion import EvasionParams, EvasionState, plan_evasion


def two_ships(ox: float, oy: float, oh_deg: float, os: float = 5.0):
    """The MASS at the origin heading north at 5 m/s, one other vessel."""
    x, y = np.array([[0.0, ox]]), np.array([[0.0, oy]])
    h = np.radians(np.array([[0.0, oh_deg]]))
    s = np.array([[5.0, os]])
    return x, y, h, s, np.array([[30.0, 100.0]]), np.ones((1, 2), bool)


def plan(ships, state=None, cpa=500.0, early=600.0):
    params = EvasionParams(np.array([cpa]), np.array([early]), np.array([30.0]), np.array([60.0]))
    x, y, h, s, length, active = ships
    return plan_evasion(
        x,
        y,
        h,
        s,
        length,
        active,
        heading_cmd=h[:, 0].copy(),
        perception_m=3000.0,
        max_decel_ms2=0.4,
        params=params,
        state=state or EvasionState.initial(1),
        dt=1.0,
    )


def test_head_on_gives_way_to_starboard() -> None:
    cmd = plan(two_ships(0.0, 2000.0, 180.0))
    assert cmd.active[0] and not cmd.crash[0]
    assert 30.0 <= np.degrees(cmd.heading[0]) <= 90.0  # clockwise from north: starboard


def test_crossing_from_port_stands_on_until_the_give_way_vessel_fails_to_act() -> None:
    far = plan(two_ships(-1500.0, 1500.0, 90.0))  # from port, TCPA 300 s: stand on
    assert not far.active[0]
    near = plan(two_ships(-250.0, 250.0, 90.0))  # TCPA 50 s < 60 s, still on collision course
    assert near.active[0] and np.degrees(near.heading[0]) > 0.0  # to starboard, never port


def test_crossing_from_starboard_gives_way_early() -> None:
    cmd = plan(two_ships(1500.0, 1500.0, 270.0))
    assert cmd.active[0] and np.degrees(cmd.heading[0]) >= 30.0


def test_no_threat_and_no_margin_mean_no_action() -> None:
    assert not plan(two_ships(0.0, -2000.0, 180.0)).active[0]  # astern, opening
    assert not plan(two_ships(0.0, 2000.0, 180.0), cpa=0.0).active[0]  # planner off


def test_the_evasive_course_is_held_then_released() -> None:
    first = plan(two_ships(0.0, 2000.0, 180.0))
    held = plan(two_ships(0.0, -3000.0, 0.0), state=first.state)  # the threat has gone
    assert held.active[0] and held.heading[0] == first.heading[0]
    state = held.state
    for _ in range(40):
        state = plan(two_ships(0.0, -3000.0, 0.0), state=state).state
    assert np.isnan(state.course[0])


def test_labels_of_the_paper_designs_are_unchanged_and_new_ones_round_trip() -> None:
    assert ControllerDesign(1.0, 0.5, 2.0, True).label == "1,0.5,2,crash"
    d = parse_controller("3,3,0.1,speed=0.6,cpa=500,early=300,bold=45,crash".replace(",crash", ""))
    assert parse_controller(d.label) == d and d.evasive and d.params()["cpa_margin_m"] == 500
    with pytest.raises(ScenarioError, match="speed must be a number"):
        parse_controller("1,1,1,speed=5")
    with pytest.raises(ScenarioError, match="KEY=VALUE"):
        parse_controller("1,1,1,wind=3")
