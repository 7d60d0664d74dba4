"""What the ego observes of a scene: density, headway, time to collision, lane, traffic speed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["OBSERVATIONS", "Observation", "SceneState", "observe_scene"]

OBSERVATIONS: tuple[str, ...] = (
    "vehicles",
    "headway_s",
    "ttc_s",
    "lane_index",
    "traffic_speed_ms",
)
"""The observation quantities of a driving trace, in trace order."""

_MIN_SPEED = 0.1
"""Speeds below this count as this for the time headway (m/s), so that it stays finite."""


@dataclass(frozen=True)
class SceneState:
    """One episode's scene as arrays: the ego and the other vehicles (positions along the road).

    Attributes:
        ego_x: The ego's longitudinal position, m.
        ego_lane: Its lane (0 the leftmost).
        ego_speed: Its speed, m/s.
        ego_length: Its length, m.
        x: Every other vehicle's longitudinal position, m.
        lane: Their lanes.
        speed: Their speeds, m/s.
        length: Their lengths, m.
    """

    ego_x: float
    ego_lane: int
    ego_speed: float
    ego_length: float
    x: NDArray[np.float64]
    lane: NDArray[np.int64]
    speed: NDArray[np.float64]
    length: NDArray[np.float64]

    def ahead(self, seconds: float) -> SceneState:
        """The scene ``seconds`` later at constant velocities, every vehicle in its lane."""
        return SceneState(
            self.ego_x + self.ego_speed * seconds,
            self.ego_lane,
            self.ego_speed,
            self.ego_length,
            self.x + self.speed * seconds,
            self.lane,
            self.speed,
            self.length,
        )


@dataclass(frozen=True)
class Observation:
    """The observation quantities of one episode (:data:`OBSERVATIONS`).

    Attributes:
        vehicles: Vehicles within the perception range, ahead or behind, in any lane (the
            ODD's ``density``).
        headway_s: Bumper-to-bumper gap to the leader in the ego's lane over the ego's speed
            (inf: no leader in range).
        ttc_s: Gap over closing speed to that leader (inf: none, or not closing).
        lane_index: The ego's lane (0 the leftmost).
        traffic_speed_ms: Mean speed of the vehicles in range (0: none).
    """

    vehicles: int
    headway_s: float
    ttc_s: float
    lane_index: int
    traffic_speed_ms: float


def observe_scene(scene: SceneState, perception_m: float) -> Observation:
    """The ego's observation of ``scene`` with perception range ``perception_m``.

    Examples:
        >>> s = SceneState(0.0, 1, 25.0, 5.0, np.array([30.0, -20.0, 200.0]),
        ...                np.array([1, 0, 1]), np.array([20.0, 25.0, 20.0]), np.full(3, 5.0))
        >>> o = observe_scene(s, 60.0)
        >>> o.vehicles, o.headway_s, o.ttc_s, o.lane_index, o.traffic_speed_ms
        (2, 1.0, 5.0, 1, 22.5)
        >>> observe_scene(s.ahead(1.0), 60.0).headway_s   # 5 m closer
        0.8
    """
    dx = scene.x - scene.ego_x
    near = np.abs(dx) <= perception_m
    density = int(near.sum())
    traffic = float(scene.speed[near].mean()) if density else 0.0
    ahead = (scene.lane == scene.ego_lane) & (dx > 0) & (dx <= perception_m)
    if not ahead.any():
        return Observation(density, math.inf, math.inf, scene.ego_lane, traffic)
    i = int(np.flatnonzero(ahead)[np.argmin(dx[ahead])])
    gap = max(0.0, float(dx[i]) - 0.5 * (scene.ego_length + float(scene.length[i])))
    headway = gap / max(scene.ego_speed, _MIN_SPEED)
    closing = scene.ego_speed - float(scene.speed[i])
    ttc = gap / closing if closing > 0 else math.inf
    return Observation(density, headway, ttc, scene.ego_lane, traffic)
