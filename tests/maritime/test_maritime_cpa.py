from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.maritime.cpa import cpa, time_to_collision


def test_cpa_hand_worked_crossing() -> None:
    # target 1000 m east, 1000 m north of own; own goes north at 5, target west at 5 m/s:
    # r = (1000, 1000), v = (-5, -5): heading straight at us, CPA at t = 200 s, distance 0
    tcpa, dcpa = cpa([1000.0, 1000.0], [-5.0, -5.0])
    assert float(tcpa) == pytest.approx(200.0)
    assert float(dcpa) == pytest.approx(0.0, abs=1e-9)


def test_cpa_hand_worked_offset_pass() -> None:
    # r = (300, 400) (500 m away), v = (0, -10): passes 300 m abeam after 40 s
    tcpa, dcpa = cpa([300.0, 400.0], [0.0, -10.0])
    assert float(tcpa) == pytest.approx(40.0)
    assert float(dcpa) == pytest.approx(300.0)


def test_cpa_diverging_has_negative_tcpa() -> None:
    tcpa, dcpa = cpa([0.0, 100.0], [0.0, 2.0])
    assert float(tcpa) == pytest.approx(-50.0)
    assert float(dcpa) == pytest.approx(0.0)


def test_cpa_zero_relative_velocity() -> None:
    tcpa, dcpa = cpa([30.0, 40.0], [0.0, 0.0])
    assert float(tcpa) == 0.0
    assert float(dcpa) == pytest.approx(50.0)


def test_cpa_broadcasts() -> None:
    r = np.broadcast_to(np.array([100.0, 0.0]), (4, 3, 2))
    v = np.array([-10.0, 0.0])
    tcpa, dcpa = cpa(r, v)
    assert tcpa.shape == (4, 3) and dcpa.shape == (4, 3)
    assert np.allclose(tcpa, 10.0)


def test_cpa_rejects_bad_shape() -> None:
    with pytest.raises(ValueError, match="length 2"):
        cpa([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])


def test_ttc_hand_worked() -> None:
    # head-on at 10 m/s closing from 100 m, collision radius 20: contact at 8 s
    assert float(time_to_collision([100.0, 0.0], [-10.0, 0.0], 20.0)) == pytest.approx(8.0)
    # passing 30 m abeam never comes within 20 m
    assert math.isinf(float(time_to_collision([100.0, 30.0], [-10.0, 0.0], 20.0)))
    # (3, 4) * 20 = 100 m away, closing along the line at 5 m/s, radius 50: (100 - 50)/5 = 10 s
    ttc = time_to_collision([60.0, 80.0], [-3.0, -4.0], 50.0)
    assert float(ttc) == pytest.approx(10.0)


def test_ttc_inside_and_still() -> None:
    assert float(time_to_collision([5.0, 0.0], [1.0, 0.0], 20.0)) == 0.0
    assert math.isinf(float(time_to_collision([50.0, 0.0], [0.0, 0.0], 20.0)))
    assert math.isinf(float(time_to_collision([50.0, 0.0], [3.0, 0.0], 20.0)))  # opening


def test_ttc_vectorised_radius() -> None:
    ttc = time_to_collision(
        np.array([[100.0, 0.0]] * 3), [-10.0, 0.0], np.array([10.0, 20.0, 200.0])
    )
    assert ttc.tolist() == pytest.approx([9.0, 8.0, 0.0])


coord = st.floats(-5000, 5000, allow_nan=False)
speed = st.floats(-15, 15, allow_nan=False).filter(lambda u: u == 0 or abs(u) > 1e-3)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(coord, coord, speed, speed, st.floats(1, 500))
def test_ttc_consistent_with_cpa(rx: float, ry: float, vx: float, vy: float, d: float) -> None:
    r, v = np.array([rx, ry]), np.array([vx, vy])
    tcpa, dcpa = cpa(r, v)
    assert float(dcpa) <= math.hypot(rx, ry) + 1e-6 or float(tcpa) < 0
    ttc = float(time_to_collision(r, v, d))
    if math.hypot(rx, ry) < d:
        assert ttc == 0.0
    elif math.isfinite(ttc):
        # at the TTC the separation equals the radius, and the CPA lies inside it, later
        assert float(np.hypot(*(r + v * ttc))) == pytest.approx(d, rel=1e-6, abs=1e-6)
        assert float(dcpa) <= d + 1e-6 and ttc <= float(tcpa) + 1e-6
    else:
        assert float(dcpa) >= d - 1e-6 or float(tcpa) <= 0
