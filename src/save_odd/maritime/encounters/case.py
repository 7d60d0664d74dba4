"""An encounter case: own ship and targets with their initial states and planned routes.

The importers of :mod:`save_odd.maritime.encounters` turn foreign scenario files into this one
form; the trial runner simulates it. Positions are metres in a local east/north frame whose
origin is own ship's start (``x`` east, ``y`` north); courses are degrees clockwise from north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from save_odd.errors import ScenarioError

__all__ = [
    "DEFAULT_LENGTH_M",
    "MAX_EXTENT_M",
    "MAX_LENGTH_M",
    "MAX_SPEED_MS",
    "MAX_TARGETS",
    "MAX_WAYPOINTS",
    "EncounterCase",
    "GeoOrigin",
    "ShipPlan",
]

MAX_SPEED_MS = 40.0
"""Fastest speed a foreign file may give a ship (about 78 knots): faster is out of range."""
MAX_TARGETS = 64
"""Most target ships one case may hold (the simulator's own bound on vessel slots)."""
MAX_WAYPOINTS = 1000
"""Most waypoints one ship's route may hold."""
MAX_EXTENT_M = 200_000.0
"""Farthest a waypoint may lie from own ship's start (about 108 nautical miles)."""
DEFAULT_LENGTH_M = 30.0
"""A ship's length when the file gives none (the MASS's own length)."""
MAX_LENGTH_M = 500.0
"""Longest ship a foreign file may give (a ship is at least 1 m)."""


@dataclass(frozen=True)
class ShipPlan:
    """One ship of a case: its start, its route and the speed on each leg.

    Attributes:
        name: Name (``own`` or the file's name/id of the target).
        x: Start east of the origin, metres.
        y: Start north of the origin, metres.
        speed_ms: Initial speed over ground, m/s.
        course_deg: Initial course over ground, degrees clockwise from north in [0, 360).
        waypoints: Route points ``(x, y)`` after the start, metres (may be empty: hold course).
        leg_speeds_ms: Speed on the leg to each waypoint (same length as ``waypoints``).
        length_m: Length overall, metres.
        mmsi: MMSI if the file gives one.
    """

    name: str
    x: float
    y: float
    speed_ms: float
    course_deg: float
    waypoints: tuple[tuple[float, float], ...] = ()
    leg_speeds_ms: tuple[float, ...] = ()
    length_m: float = DEFAULT_LENGTH_M
    mmsi: int | None = None

    def __post_init__(self) -> None:
        numbers = (self.x, self.y, self.speed_ms, self.course_deg, self.length_m)
        if not all(math.isfinite(v) for v in numbers):
            raise ScenarioError(
                f"ship {self.name}: position, speed, course and length must be finite"
            )
        if len(self.leg_speeds_ms) != len(self.waypoints):
            raise ScenarioError(f"ship {self.name}: one leg speed per waypoint")


@dataclass(frozen=True)
class GeoOrigin:
    """The latitude/longitude of the local frame's origin (for files given in degrees)."""

    lat: float
    lon: float


@dataclass(frozen=True)
class EncounterCase:
    """One encounter: own ship (the MASS's slot), the targets, and how long to run it.

    Attributes:
        name: Case name (``imazu01``, the DNV title...).
        file: The file it was read from.
        format: ``colav-simulator`` or ``dnv-traffic-situation``.
        own: Own ship; its last waypoint is the MASS's goal.
        targets: The other ships, scripted along their routes.
        horizon_s: Longest simulated time.
        origin: Geographic origin where the file is in lat/lon (None: a metric file).
    """

    name: str
    file: str
    format: str
    own: ShipPlan
    targets: tuple[ShipPlan, ...]
    horizon_s: float
    origin: GeoOrigin | None = field(default=None)

    @property
    def goal(self) -> tuple[float, float]:
        """Own ship's goal: its last waypoint (else 10 km ahead on its course)."""
        if self.own.waypoints:
            return self.own.waypoints[-1]
        c = math.radians(self.own.course_deg)
        return (self.own.x + 10_000.0 * math.sin(c), self.own.y + 10_000.0 * math.cos(c))
