"""What the MASS measures of its world beyond the ODD's observations (``FleetStep.world``).

A calibrated twin (issue 23) sets the simulator to the world the fleet observes; these are the
per-episode quantities it calibrates from. Each is something a real MASS could measure from
AIS and radar: the speeds of the vessels it perceives, how many there are, and whether a
vessel that must give way (COLREGs rules 15-16 as this simulator applies them) is doing so.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

__all__ = ["KNOTS_PER_MS", "WORLD_QUANTITIES", "giveway_ok", "world_quantities"]

KNOTS_PER_MS = 3600.0 / 1852.0
"""Knots per metre per second (one nautical mile is 1852 m)."""

WORLD_QUANTITIES: tuple[str, ...] = (
    "target_speed_kn",
    "speed_a_kn",
    "speed_b_kn",
    "targets_in_range",
    "giveway_complied",
    "closing_speed_kn",
)
"""``target_speed_kn``: mean speed of the crewed vessels within the MASS's perception range that
are not manoeuvring for an encounter (NaN: none; a vessel giving way slows, which would make the
traffic look slower near a MASS that draws give-way manoeuvres); ``speed_a_kn`` /
``speed_b_kn``: the same per type; ``targets_in_range``: how many
there are; ``giveway_complied``: the share of the vessels in range that have a give-way duty
(rule 16) and carry it out (NaN: no such vessel); ``closing_speed_kn``: the fastest rate at which
a vessel in range closes on the MASS (0: none closing)."""

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def world_quantities(
    x: FloatArray,
    y: FloatArray,
    h: FloatArray,
    s: FloatArray,
    active: BoolArray,
    is_a: BoolArray,
    give_way: BoolArray,
    manoeuvring: BoolArray,
    ignores_colregs: BoolArray,
    perception_m: float,
) -> Mapping[str, FloatArray]:
    """The :data:`WORLD_QUANTITIES` of every episode, from one state.

    Args:
        x: East positions, (episodes, slots), metres; slot 0 is the MASS.
        y: North positions, metres.
        h: Headings, radians clockwise from north.
        s: Speeds, m/s.
        active: Slots in the scene.
        is_a: Per slot, whether it is of type A.
        give_way: Per vessel, whether it has a give-way duty in this state (before any vessel
            that ignores COLREGs drops it).
        manoeuvring: Per vessel, whether it is altering course or speed for an encounter
            (its speed then says nothing about the traffic's own speed).
        ignores_colregs: Per slot, whether the vessel ignores COLREGs (does not act on a duty).
        perception_m: The MASS's perception range.

    Returns:
        One float array per quantity, one value per episode.

    Example:
        >>> z = np.zeros((1, 2))
        >>> w = world_quantities(np.array([[0.0, 100.0]]), z, z, np.array([[5.0, 2.0]]),
        ...                      np.ones((1, 2), bool), np.array([False, True]),
        ...                      np.zeros((1, 2), bool), np.zeros((1, 2), bool),
        ...                      np.zeros(2, bool), 1000.0)
        >>> round(float(w["target_speed_kn"][0]), 2), float(w["targets_in_range"][0])
        (3.89, 1.0)
    """
    dx, dy = x[:, 1:] - x[:, :1], y[:, 1:] - y[:, :1]
    dist = np.hypot(dx, dy)
    seen = active[:, 1:] & (dist <= perception_m)
    speed = s[:, 1:] * KNOTS_PER_MS
    a = is_a[1:]
    steady = seen & ~manoeuvring[:, 1:]

    def mean(mask: BoolArray, v: FloatArray) -> FloatArray:
        n = mask.sum(axis=1)
        total = np.where(mask, v, 0.0).sum(axis=1)
        out: FloatArray = np.where(n > 0, total / np.maximum(n, 1), np.nan)
        return out

    duty = seen & give_way[:, 1:]
    complied = np.broadcast_to(~ignores_colregs[1:], duty.shape).astype(np.float64)
    vx, vy = s * np.sin(h), s * np.cos(h)
    dvx, dvy = vx[:, 1:] - vx[:, :1], vy[:, 1:] - vy[:, :1]
    closing = -(dx * dvx + dy * dvy) / np.maximum(dist, 1e-9) * KNOTS_PER_MS
    return {
        "target_speed_kn": mean(steady, speed),
        "speed_a_kn": mean(steady & a, speed),
        "speed_b_kn": mean(steady & ~a, speed),
        "targets_in_range": seen.sum(axis=1).astype(np.float64),
        "giveway_complied": mean(duty, complied),
        "closing_speed_kn": np.where(seen, np.maximum(closing, 0.0), 0.0).max(axis=1, initial=0.0),
    }


def giveway_ok(world: Mapping[str, FloatArray], n: int) -> FloatArray:
    """Per episode 1.0 unless some vessel in range that must give way does not (0.0).

    The drift-aware ODD's ``giveway_ok`` observation (no vessel with a duty: 1).
    """
    complied = world.get("giveway_complied")
    if complied is None:
        return np.ones(n)
    c = np.asarray(complied, dtype=np.float64)
    out: FloatArray = np.where(np.isfinite(c) & (c < 1.0), 0.0, 1.0)
    return out
