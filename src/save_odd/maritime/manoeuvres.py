"""The MASS's manoeuvres: what each one makes of its controller's heading and speed command."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from save_odd.errors import ScenarioError

__all__ = [
    "CONTROLLER",
    "CRASH_STOP",
    "EVASIVE",
    "EVASIVE_CPA_M",
    "HOLD",
    "MANOEUVRES",
    "PORT",
    "SLOW_DOWN",
    "SLOW_FRACTION",
    "STARBOARD",
    "TURN_DEG",
    "apply_manoeuvres",
    "manoeuvre_codes",
]

MANOEUVRES: tuple[str, ...] = (
    *("controller", "hold", "slow-down", "starboard", "port", "crash-stop", "evasive"),
)
"""Every manoeuvre a MASS can be told to carry out, by code (its index here):

* ``controller``: nothing beyond its controller (heading and speed as the field says);
* ``hold``: stand on, keep the current course and speed (COLREGs rule 17(a)(i));
* ``slow-down``: at most :data:`SLOW_FRACTION` of the cruise speed at the ordinary
  deceleration, steering as the controller says (rule 6, safe speed; rule 8(e));
* ``starboard`` / ``port``: the controller's heading plus / minus :data:`TURN_DEG`, at the
  controller's speed (rule 8: an alteration large enough to be readily seen);
* ``crash-stop``: full astern to a stop, holding the heading (the minimal-risk manoeuvre);
* ``evasive``: the MASS's own COLREGs duties (:mod:`~save_odd.maritime.evasion`): early,
  substantial alteration to starboard against the predicted tracks when it must give way,
  stand-on with action when the give-way vessel does not act, crash stop only where stopping
  beats the time to collision (with the design's passing distance, else
  :data:`EVASIVE_CPA_M`); :class:`~save_odd.maritime.simulator.MaritimeSim` plans it, so
  :func:`apply_manoeuvres` leaves its command as it is.

A controller design's own crash stop (TTC below ``crash_stop_ttc_s``) overrides all of them."""

CONTROLLER, HOLD, SLOW_DOWN, STARBOARD, PORT, CRASH_STOP, EVASIVE = range(len(MANOEUVRES))

EVASIVE_CPA_M = 500.0
"""The passing distance of ``evasive`` for a design without its own (a quarter nautical mile)."""

TURN_DEG = 30.0
"""The course alteration of ``starboard`` and ``port`` (a substantial, readily seen one)."""

SLOW_FRACTION = 0.5
"""The speed limit of ``slow-down``, as a fraction of the MASS's cruise speed."""


def manoeuvre_codes(names: Sequence[str]) -> NDArray[np.int8]:
    """The codes of manoeuvre ``names`` (their indices in :data:`MANOEUVRES`).

    Raises:
        ScenarioError: A name is not a manoeuvre.
    """
    bad = [n for n in names if n not in MANOEUVRES]
    if bad:
        raise ScenarioError(f"unknown manoeuvre {bad[0]!r} (known: {', '.join(MANOEUVRES)})")
    return np.array([MANOEUVRES.index(n) for n in names], dtype=np.int8)


def apply_manoeuvres(
    codes: ArrayLike,
    heading_cmd: NDArray[np.float64],
    speed_cmd: NDArray[np.float64],
    crash: NDArray[np.bool_],
    *,
    heading: NDArray[np.float64],
    speed: NDArray[np.float64],
    cruise_ms: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Turn each episode's controller command into the command of its manoeuvre.

    Args:
        codes: Per episode, a code of :data:`MANOEUVRES`.
        heading_cmd: The controller's desired heading per episode (radians).
        speed_cmd: The controller's desired speed per episode (m/s).
        crash: Per episode, whether the controller's own crash stop is on.
        heading: The MASS's current heading per episode.
        speed: The MASS's current speed per episode.
        cruise_ms: The MASS's cruise speed.

    Returns:
        Desired heading, desired speed and crash stop per episode (new arrays); the caller
        stops a crash-stopping MASS, holding its heading.
    """
    code = np.broadcast_to(np.asarray(codes, dtype=np.int8), crash.shape)
    bad = (code < 0) | (code >= len(MANOEUVRES))
    if bad.any():
        raise ScenarioError(
            f"manoeuvre code {int(code[bad][0])} is not one of 0..{len(MANOEUVRES) - 1}"
        )
    crash = crash | (code == CRASH_STOP)
    h_des, v_des = heading_cmd.copy(), speed_cmd.copy()
    free = ~crash
    hold = free & (code == HOLD)
    h_des[hold], v_des[hold] = heading[hold], speed[hold]
    slow = free & (code == SLOW_DOWN)
    v_des[slow] = np.minimum(v_des[slow], SLOW_FRACTION * cruise_ms)
    turn = np.radians(TURN_DEG)
    h_des[free & (code == STARBOARD)] += turn
    h_des[free & (code == PORT)] -= turn
    return h_des, v_des, crash
