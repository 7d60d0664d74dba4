from __future__ import annotations

import numpy as np
import pytest

from save_odd.errors import ScenarioError
from save_odd.maritime.manoeuvres import (
    CONTROLLER,
    CRASH_STOP,
    HOLD,
    MANOEUVRES,
    PORT,
    SLOW_DOWN,
    SLOW_FRACTION,
    STARBOARD,
    TURN_DEG,
    apply_manoeuvres,
    manoeuvre_codes,
)

CRUISE = 5.0


def _apply(code: int, crash: bool = False) -> tuple[float, float, bool]:
    h, v, c = apply_manoeuvres(
        np.array([code]),
        np.array([1.0]),  # the controller's heading
        np.array([4.0]),  # the controller's speed
        np.array([crash]),
        heading=np.array([0.5]),  # the current heading
        speed=np.array([3.0]),  # the current speed
        cruise_ms=CRUISE,
    )
    return float(h[0]), float(v[0]), bool(c[0])


def test_codes_are_the_indices_of_their_names() -> None:
    assert manoeuvre_codes(MANOEUVRES).tolist() == list(range(len(MANOEUVRES)))
    assert tuple(
        manoeuvre_codes(["controller", "hold", "slow-down", "starboard", "port", "crash-stop"])
    ) == (CONTROLLER, HOLD, SLOW_DOWN, STARBOARD, PORT, CRASH_STOP)


def test_each_manoeuvre_changes_the_command_as_documented() -> None:
    turn = np.radians(TURN_DEG)
    assert _apply(CONTROLLER) == (1.0, 4.0, False)
    assert _apply(HOLD) == (0.5, 3.0, False)  # course and speed kept
    assert _apply(SLOW_DOWN) == (1.0, SLOW_FRACTION * CRUISE, False)
    assert _apply(STARBOARD) == pytest.approx((1.0 + turn, 4.0, False))
    assert _apply(PORT) == pytest.approx((1.0 - turn, 4.0, False))
    assert _apply(CRASH_STOP)[2] is True


@pytest.mark.parametrize("code", [HOLD, SLOW_DOWN, STARBOARD, PORT])
def test_the_controllers_crash_stop_overrides_every_manoeuvre(code: int) -> None:
    h, v, crash = _apply(code, crash=True)
    assert crash and (h, v) == (1.0, 4.0)  # left for the simulator to stop


@pytest.mark.parametrize("names", [["anchor"], ["hold", "full-ahead"], ["Controller"]])
def test_unknown_manoeuvres_are_refused(names: list[str]) -> None:
    with pytest.raises(ScenarioError, match="unknown manoeuvre"):
        manoeuvre_codes(names)


@pytest.mark.parametrize("code", [-1, len(MANOEUVRES), 100])
def test_bad_codes_are_refused(code: int) -> None:
    with pytest.raises(ScenarioError, match="not one of"):
        _apply(code)
