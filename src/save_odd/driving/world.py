"""What the ego measures of its world beyond the ODD's observations (``FleetStep.world``).

The quantities a calibrated twin (issue 23) sets the simulator from: how fast the other
vehicles within the perception range go, how many there are, and how many of them drive
aggressively (a time gap that an observer reads off their following distance; here taken
from the simulator's own drivers, so without measurement error).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["AGGRESSIVE_GAP_S", "WORLD_QUANTITIES", "scene_world", "stack_world"]

WORLD_QUANTITIES: tuple[str, ...] = ("traffic_speed_ms", "vehicles_in_range", "aggressive_share")
"""``traffic_speed_ms``: mean speed of the other vehicles within the perception range (NaN:
none); ``vehicles_in_range``: how many; ``aggressive_share``: the share of them whose IDM time
gap is at most :data:`AGGRESSIVE_GAP_S` (NaN: none)."""

AGGRESSIVE_GAP_S = 0.5
"""A driver keeping at most this time gap counts as aggressive (design-time traffic keeps 1.5 s,
the ``aggressive`` perturbation 0.3 s)."""


def scene_world(ego: Any, vehicles: Iterable[Any], perception_m: float) -> dict[str, float]:
    """One episode's :data:`WORLD_QUANTITIES` (highway-env vehicles; the road is along x).

    Example:
        >>> from types import SimpleNamespace as V
        >>> ego = V(position=(0.0, 0.0))
        >>> cars = [V(position=(10.0, 0.0), speed=20.0, TIME_WANTED=1.5),
        ...         V(position=(30.0, 4.0), speed=30.0, TIME_WANTED=0.3),
        ...         V(position=(500.0, 0.0), speed=10.0, TIME_WANTED=1.5)]
        >>> scene_world(ego, cars, 60.0)
        {'traffic_speed_ms': 25.0, 'vehicles_in_range': 2.0, 'aggressive_share': 0.5}
    """
    x0 = float(ego.position[0])
    near = [v for v in vehicles if v is not ego and abs(float(v.position[0]) - x0) <= perception_m]
    if not near:
        return {
            "traffic_speed_ms": math.nan,
            "vehicles_in_range": 0.0,
            "aggressive_share": math.nan,
        }
    speed = float(np.mean([float(v.speed) for v in near]))
    gaps = [float(getattr(v, "TIME_WANTED", math.inf)) for v in near]
    aggressive = float(np.mean([g <= AGGRESSIVE_GAP_S for g in gaps]))
    return {
        "traffic_speed_ms": speed,
        "vehicles_in_range": float(len(near)),
        "aggressive_share": aggressive,
    }


def stack_world(rows: Iterable[Mapping[str, float]]) -> dict[str, NDArray[np.float64]]:
    """Per-episode rows as one float array per quantity."""
    listed = list(rows)
    return {k: np.array([r[k] for r in listed], dtype=np.float64) for k in WORLD_QUANTITIES}
