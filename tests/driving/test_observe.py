from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.driving.observe import SceneState, observe_scene


def scene(ego_speed: float, xs: list[float], lanes: list[int], speeds: list[float]) -> SceneState:
    n = len(xs)
    return SceneState(
        100.0,
        1,
        ego_speed,
        5.0,
        np.array(xs, dtype=float) + 100.0,
        np.array(lanes, dtype=np.int64),
        np.array(speeds, dtype=float),
        np.full(n, 5.0),
    )


def test_no_vehicle_in_range() -> None:
    o = observe_scene(scene(25.0, [100.0, -90.0], [1, 1], [20.0, 20.0]), 60.0)
    assert (o.vehicles, o.headway_s, o.ttc_s, o.traffic_speed_ms) == (0, math.inf, math.inf, 0.0)


def test_leader_is_the_nearest_ahead_in_the_ego_lane() -> None:
    o = observe_scene(scene(20.0, [50.0, 25.0, 10.0, -5.0], [1, 1, 0, 1], [30, 10, 20, 20]), 60.0)
    assert o.vehicles == 4
    assert o.headway_s == (25.0 - 5.0) / 20.0
    assert o.ttc_s == (25.0 - 5.0) / (20.0 - 10.0)
    assert o.lane_index == 1


def test_leader_faster_is_not_closing() -> None:
    o = observe_scene(scene(20.0, [30.0], [1], [25.0]), 60.0)
    assert o.ttc_s == math.inf
    assert o.headway_s == 25.0 / 20.0


@settings(deadline=None, max_examples=100)
@given(
    st.floats(0, 40),
    st.lists(
        st.tuples(st.floats(-200, 200), st.integers(0, 2), st.floats(0, 40)), min_size=0, max_size=8
    ),
    st.floats(0, 5),
)
def test_constant_velocity_look_ahead(
    ego_speed: float, others: list[tuple[float, int, float]], seconds: float
) -> None:
    s = scene(ego_speed, [o[0] for o in others], [o[1] for o in others], [o[2] for o in others])
    now, later = observe_scene(s, 60.0), observe_scene(s.ahead(seconds), 60.0)
    assert now.lane_index == later.lane_index
    assert 0 <= later.vehicles <= len(others)
    assert later.headway_s >= 0 and later.ttc_s >= 0
    # positions move by speed x seconds, relative distances by the speed differences
    assert s.ahead(seconds).ego_x == s.ego_x + ego_speed * seconds
