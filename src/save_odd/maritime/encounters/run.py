"""Run one encounter case: the MASS in own ship's slot, the targets scripted along their routes.

The MASS is the simulator's own ship: the potential field of
:func:`~save_odd.maritime.geometry.mass_view` steers it towards each of own ship's waypoints
in turn, under the MASS's turn-rate and acceleration limits, with the crash stop of designs
that have one. Targets follow their routes at their planned leg speeds and do not react
(the Imazu problems and DNV situations judge own ship alone); past the last waypoint a target
holds its course. Targets of at least :data:`TYPE_A_MIN_LENGTH_M` count as the ODD's type A.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.encounters.case import EncounterCase, ShipPlan
from save_odd.maritime.geometry import MassView, ShipStates, StepResult, mass_view, odd_columns
from save_odd.maritime.judge import EncounterTracks
from save_odd.maritime.scenario import MassSpec, ThresholdSpec

__all__ = ["TYPE_A_MIN_LENGTH_M", "CaseRun", "run_case"]

TYPE_A_MIN_LENGTH_M = 60.0
"""Targets at least this long are type A (large) for the MASS's weights, shorter ones type B."""
_TWO_PI = 2.0 * math.pi
FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class CaseRun(EncounterTracks):
    """The tracks and failures of one run; arrays over time steps (T) and ships (own first).

    The tracks are :class:`~save_odd.maritime.judge.EncounterTracks`' fields (``names``: own
    ship's ``own``, then the targets'); a run is made with keywords only.

    Attributes:
        case: The case run.
        design: The MASS's controller.
        dt: Time step, seconds.
        ttc_s: The MASS's smallest time to collision, (T,).
        gap_m: Smallest hull-to-hull separation, (T,).
        observed: The MASS's observation each step, as an ODD classifies it (the columns of
            :func:`~save_odd.maritime.geometry.odd_columns`, each (T,); ``giveway_ok`` 1: the
            scripted targets have no duty the MASS could see broken).
        failure: 0 none, 1 f1, 2 f2 per step, (T,).
        time_to_goal_s: When the MASS reached its goal (None: not within the horizon).
        thresholds: The failure thresholds used.
    """

    case: EncounterCase
    design: ControllerDesign
    dt: float
    ttc_s: FloatArray
    gap_m: FloatArray
    observed: dict[str, NDArray[Any]]
    failure: NDArray[np.int8]
    time_to_goal_s: float | None
    thresholds: ThresholdSpec

    @property
    def distance_m(self) -> FloatArray:
        """Centre-to-centre distance from own ship to each target, (T, targets)."""
        d: FloatArray = np.hypot(self.x[:, 1:] - self.x[:, :1], self.y[:, 1:] - self.y[:, :1])
        return d

    def tracks(self) -> EncounterTracks:
        """The run as tracks alone, for a COLREGs judge (own ship first)."""
        return EncounterTracks(
            self.t, self.x, self.y, self.heading, self.speed, self.length, self.names, self.valid
        )

    @property
    def separation_m(self) -> FloatArray:
        """Hull-to-hull separation from own ship to each target, (T, targets)."""
        half = 0.5 * (self.length[1:] + self.length[0])
        out: FloatArray = self.distance_m - half
        return out


class _Route:
    """A scripted ship's position along its route (straight legs at the planned speeds)."""

    def __init__(self, ship: ShipPlan) -> None:
        self.x, self.y = ship.x, ship.y
        self.h = math.radians(ship.course_deg)
        self.s = ship.speed_ms
        self.points = list(ship.waypoints)
        self.speeds = list(ship.leg_speeds_ms)

    def step(self, dt: float) -> None:
        budget = None
        while self.points:
            px, py = self.points[0]
            d = math.hypot(px - self.x, py - self.y)
            self.s = self.speeds[0]
            if budget is None:
                budget = self.s * dt
            if d > budget or self.s <= 0.0:
                if d > 1e-9:
                    self.h = math.atan2(px - self.x, py - self.y) % _TWO_PI
                self.x += min(budget, d) * math.sin(self.h)
                self.y += min(budget, d) * math.cos(self.h)
                return
            self.x, self.y = px, py
            budget -= d
            self.points.pop(0)
            self.speeds.pop(0)
        budget = self.s * dt if budget is None else budget
        self.x += budget * math.sin(self.h)
        self.y += budget * math.cos(self.h)


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def _cruising(case: EncounterCase, base: MassSpec) -> MassSpec:
    """``base`` cruising at own ship's speed in the file (its top speed raised to it)."""
    cruise = max(case.own.speed_ms, 0.5)
    return base.model_copy(
        update={"cruise_speed_ms": cruise, "max_speed_ms": max(base.max_speed_ms, cruise)}
    )


def _next_waypoint(
    points: list[tuple[float, float]], x: float, y: float, tolerance_m: float
) -> tuple[float, float]:
    """The waypoint own ship steers for at ``(x, y)``, dropping those reached (not the goal)."""
    while len(points) > 1 and math.hypot(points[0][0] - x, points[0][1] - y) < tolerance_m:
        points.pop(0)
    return points[0]


def _own_step(
    state: tuple[float, float, float, float],
    h_des: float,
    v_des: float,
    decel: float,
    spec: MassSpec,
    dt: float,
) -> tuple[float, float, float, float]:
    """Own ship's ``(x, y, heading, speed)`` one step on, towards the desired heading and speed.

    It turns and changes speed at most as fast as ``spec`` lets it.
    """
    ox, oy, oh, os_ = state
    rate = math.radians(spec.turn_rate_dps) * dt
    oh = (oh + max(-rate, min(rate, _wrap(h_des - oh)))) % _TWO_PI
    os_ = min(max(os_ + max(-decel, min(spec.accel_ms2 * dt, v_des - os_)), 0.0), spec.max_speed_ms)
    return ox + os_ * math.sin(oh) * dt, oy + os_ * math.cos(oh) * dt, oh, os_


def _own_order(
    view: MassView,
    design: ControllerDesign,
    ttc: float,
    heading: float,
    spec: MassSpec,
    th: ThresholdSpec,
    dt: float,
) -> tuple[float, float, float]:
    """The MASS's wanted heading, speed and speed change this step (a crash stop: full astern)."""
    if design.crash_stop and ttc < th.crash_stop_ttc_s:
        return heading, 0.0, spec.max_decel_ms2 * dt
    return float(view.heading[0]), float(view.speed[0]), spec.accel_ms2 * dt


def run_case(
    case: EncounterCase,
    design: ControllerDesign,
    *,
    mass: MassSpec | None = None,
    thresholds: ThresholdSpec | None = None,
    dt: float = 1.0,
) -> CaseRun:
    """Simulate ``case`` with the MASS steered by ``design`` until its goal or the horizon.

    The MASS cruises at own ship's speed in the file (its ``max_speed_ms`` raised to it where
    lower); the other MASS parameters and the thresholds are ``mass`` and ``thresholds``
    (default: the scenario defaults).

    Args:
        case: The encounter.
        design: The MASS's controller.
        mass: The MASS's parameters.
        thresholds: Failure thresholds (f1: TTC below the reaction time; f2: near collision).
        dt: Time step, seconds.

    Returns:
        The tracks, per-step failures and the time to goal.
    """
    spec = _cruising(case, mass or MassSpec())
    th = thresholds or ThresholdSpec()
    n_ships = 1 + len(case.targets)
    steps = max(1, round(case.horizon_s / dt))
    routes = [_Route(t) for t in case.targets]
    length = np.array([spec.length_m, *(t.length_m for t in case.targets)])
    is_a = np.array([False, *(t.length_m >= TYPE_A_MIN_LENGTH_M for t in case.targets)])
    active, weights = np.ones((1, n_ships), dtype=bool), np.array([design.weights()])
    own_points = list(case.own.waypoints) or [case.goal]
    ox, oy = case.own.x, case.own.y
    oh, os_ = math.radians(case.own.course_deg), case.own.speed_ms
    rec = np.zeros((steps + 1, 4, n_ships))
    seen: list[StepResult] = []  # what the MASS observed, step by step
    reached: float | None = None
    for k in range(steps + 1):
        xs = np.array([[ox, *(r.x for r in routes)]])
        ys = np.array([[oy, *(r.y for r in routes)]])
        hs = np.array([[oh, *(r.h for r in routes)]])
        ss = np.array([[os_, *(r.s for r in routes)]])
        rec[k] = np.stack([xs[0], ys[0], hs[0], ss[0]])
        goal = np.array([_next_waypoint(own_points, ox, oy, spec.goal_tolerance_m)])
        view = mass_view(
            ShipStates(xs, ys, hs, ss, length[None, :], active),
            is_a=is_a, goal=goal, weights=weights, mass=spec, thresholds=th, step=k,
        )  # fmt: skip
        seen.append(view.obs)
        if math.hypot(own_points[-1][0] - ox, own_points[-1][1] - oy) < spec.goal_tolerance_m:
            reached = k * dt
        if reached is not None or k == steps:
            break
        wanted = _own_order(view, design, float(view.obs.ttc_s[0]), oh, spec, th, dt)
        ox, oy, oh, os_ = _own_step((ox, oy, oh, os_), *wanted, spec, dt)
        for r in routes:
            r.step(dt)
    return _case_run(case, design, dt, rec[: len(seen)], length, seen, reached, th)


def _case_run(
    case: EncounterCase,
    design: ControllerDesign,
    dt: float,
    rec: FloatArray,
    length: FloatArray,
    seen: list[StepResult],
    reached: float | None,
    th: ThresholdSpec,
) -> CaseRun:
    """The run from its recorded states ``rec`` (T, 4, ships) and observations ``seen``."""
    columns = [odd_columns(obs, np.ones(1)) for obs in seen]
    return CaseRun(
        case=case,
        design=design,
        dt=dt,
        t=np.arange(len(seen), dtype=np.float64) * dt,
        x=rec[:, 0].copy(),
        y=rec[:, 1].copy(),
        heading=rec[:, 2].copy(),
        speed=rec[:, 3].copy(),
        length=length,
        names=("own", *(t.name for t in case.targets)),
        ttc_s=np.array([obs.ttc_s[0] for obs in seen], dtype=np.float64),
        gap_m=np.array([obs.min_gap_m[0] for obs in seen], dtype=np.float64),
        observed={name: np.concatenate([c[name] for c in columns]) for name in columns[0]},
        failure=np.array([obs.failure[0] for obs in seen], dtype=np.int8),
        time_to_goal_s=reached,
        thresholds=th,
    )
