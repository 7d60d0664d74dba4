from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from save_odd.driving import scene as sc
from save_odd.driving.controller import DrivingDesign
from save_odd.driving.scenario import DrivingScenario

pytest.importorskip("highway_env", reason="the driving extra is not installed")

DESIGN = DrivingDesign(time_gap_s=1.2, speed_ms=27.0)


@pytest.fixture
def world(small: DrivingScenario) -> tuple[object, object]:
    env = sc.make_env(small)
    ego = sc.new_scene(env, small, 11, np.random.default_rng(0))
    return env.unwrapped.road, ego


def test_new_scene_puts_an_idm_ego_in_place(
    world: tuple[object, object], small: DrivingScenario
) -> None:
    road, ego = world
    _, idm = sc.require_highway_env()
    assert type(ego) is idm
    assert ego in road.vehicles and len(road.vehicles) == small.vehicles_count + 1
    others = [v for v in road.vehicles if v is not ego]
    lo, hi = small.traffic.speed_ms
    assert all(lo <= v.target_speed <= hi and not v.check_collisions for v in others)
    assert ego.check_collisions


@pytest.mark.parametrize(
    ("action", "attribute", "value"),
    [
        ("controller", "TIME_WANTED", 1.2),
        ("larger-gap", "TIME_WANTED", 2.2),
        ("controller", "target_speed", 27.0),
        ("slow-down", "target_speed", 22.0),
        ("controller", "enable_lane_change", True),
        ("keep-lane", "enable_lane_change", False),
        ("right-lane", "enable_lane_change", False),
    ],
)
def test_actions_set_the_ego(
    world: tuple[object, object], small: DrivingScenario, action: str, attribute: str, value: object
) -> None:
    _, ego = world
    sc.drive(ego, DESIGN, sc.ACTIONS.index(action), small)
    assert getattr(ego, attribute) == pytest.approx(value)
    assert DESIGN.decel_ms2 == ego.ACC_MAX and -DESIGN.decel_ms2 == ego.COMFORT_ACC_MIN


def test_right_lane_moves_one_lane_right_when_safe(
    world: tuple[object, object], small: DrivingScenario
) -> None:
    road, ego = world
    for v in list(road.vehicles):  # an empty road: always safe
        if v is not ego:
            road.vehicles.remove(v)
    frm, to, lane = ego.lane_index
    sc.drive(ego, DESIGN, sc.ACTIONS.index("right-lane"), small)
    expected = min(lane + 1, small.lanes - 1)
    assert ego.target_lane_index == (frm, to, expected)


def test_recycle_keeps_traffic_around_the_ego(
    world: tuple[object, object], small: DrivingScenario
) -> None:
    road, ego = world
    far = [v for v in road.vehicles if v is not ego][:2]
    far[0].position[0] = ego.position[0] - 1000.0
    far[1].position[0] = ego.position[0] + 5000.0
    moved = sc.recycle(road, ego, sc.TrafficStyle(small, np.random.default_rng(1)))
    assert moved == 2
    r = small.thresholds.perception_m
    for v in far:
        dx = v.position[0] - ego.position[0]
        assert -max(2 * r, 100) <= dx <= max(6 * r, 400)
        assert v.lane_index == v.target_lane_index


def test_add_vehicles_in_range(world: tuple[object, object], small: DrivingScenario) -> None:
    road, ego = world
    before = len(road.vehicles)
    style = sc.TrafficStyle(small, np.random.default_rng(2), aggressive=1.0)
    added = sc.add_vehicles(road, ego, 5, style)
    assert added > 0 and len(road.vehicles) == before + added
    new = road.vehicles[before:]
    assert all(abs(v.position[0] - ego.position[0]) <= small.thresholds.perception_m for v in new)
    assert all(sc.AGGRESSIVE["TIME_WANTED"] == v.TIME_WANTED for v in new)


def test_recentre_shifts_everything() -> None:
    ego = SimpleNamespace(position=np.array([6000.0, 4.0]))
    other = SimpleNamespace(position=np.array([6050.0, 0.0]))
    road = SimpleNamespace(vehicles=[ego, other])
    assert sc.recentre(road, ego)
    assert ego.position[0] == 1000.0 and other.position[0] == 1050.0
    assert not sc.recentre(road, ego)
