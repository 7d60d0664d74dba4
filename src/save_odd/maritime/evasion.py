"""The MASS's own COLREGs duties: an evasive action planned against the others' predicted tracks.

The potential field repels the MASS from where the others will be; it has no idea of who must
give way. This planner gives the MASS the duties of a power-driven vessel (rules 8, 13-17),
planned against every perceived vessel's track predicted on its present course and speed:

* **Threat**: a vessel in perception range closing with ``0 <= TCPA <= horizon_s`` and a
  DCPA below the passing distance (``cpa_margin_m`` plus the two half-lengths).
* **Give-way** (the threat is head-on, crossing from starboard, or being overtaken by the
  MASS; rules 13-16): act early and substantially (rule 8(a), (b)): the smallest alteration to
  starboard among :data:`ALTERATIONS_DEG` (at least ``bold_deg``) whose predicted track passes
  every perceived vessel at the passing distance; if none does, whichever of them and the
  controller's own heading passes the others widest, at :data:`SLOW_FRACTION` of the speed
  (rule 8(e): slacken speed to gain time).
* **Stand-on** (the threat crosses from port or overtakes the MASS; rule 17): keep course and
  speed while the give-way vessel can still act; once TCPA is below ``stand_on_s`` and the
  predicted DCPA is still below the passing distance (the give-way vessel has not acted), act
  as a give-way vessel would, to starboard (rule 17(c): never to port for a vessel on the port
  side).
* **Crash stop** only where stopping beats the time to collision: no alteration clears, the
  MASS can stop (speed / full-astern deceleration) before the smallest TTC, and a stopped MASS
  would be passed at the passing distance.
* **Hysteresis**: an alteration, once taken, is kept (as a course, not relative to the moving
  heading) for at least ``hold_s`` and until no threat has been seen for ``clear_s``; it is
  replaced at once only by a larger alteration when its own track is no longer clear.

Everything is per episode (NumPy arrays), pure, and draws nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from save_odd.maritime.colregs import ROLE_GIVE_WAY, encounter_codes
from save_odd.maritime.geometry import BoolArray, FloatArray, ShipStates

__all__ = [
    "ALTERATIONS_DEG",
    "SLOW_FRACTION",
    "EvasionCommand",
    "EvasionParams",
    "EvasionState",
    "plan_evasion",
]

ALTERATIONS_DEG: tuple[float, ...] = (30.0, 45.0, 60.0, 90.0)
"""The starboard alterations tried, smallest first (each large enough to be readily seen)."""
SLOW_FRACTION = 0.5
"""The speed kept when no alteration clears."""


@dataclass(frozen=True)
class EvasionParams:
    """Per-episode parameters of the planner (arrays of one value per episode).

    Attributes:
        cpa_margin_m: Passing distance beyond the hulls; 0: the planner is off there.
        horizon_s: How far ahead a closing vessel counts as a threat (early action).
        bold_deg: The smallest alteration taken.
        stand_on_s: TCPA below which a stand-on MASS acts itself.
        hold_s: Least time an alteration is kept.
        clear_s: Time without a threat before an alteration is released.
    """

    cpa_margin_m: FloatArray
    horizon_s: FloatArray
    bold_deg: FloatArray
    stand_on_s: FloatArray
    hold_s: float = 30.0
    clear_s: float = 10.0


@dataclass(frozen=True)
class EvasionState:
    """What each episode's planner carries from one step to the next.

    Attributes:
        course: The held evasive course (radians), NaN when none is held.
        since_s: Time the course has been held.
        clear_s: Time since a threat was last seen.
    """

    course: FloatArray
    since_s: FloatArray
    clear_s: FloatArray

    @staticmethod
    def initial(n: int) -> EvasionState:
        """No evasion under way in any of ``n`` episodes."""
        return EvasionState(np.full(n, np.nan), np.zeros(n), np.zeros(n))


@dataclass(frozen=True)
class EvasionCommand:
    """The planner's command per episode.

    Attributes:
        heading: Desired heading (radians) where it steers, NaN where the controller does.
        slow: Where the speed is held to :data:`SLOW_FRACTION` of the cruise speed (no
            alteration clears).
        crash: Where it orders the crash stop.
        state: The state to hand the next step.
    """

    heading: FloatArray
    slow: BoolArray
    crash: BoolArray
    state: EvasionState

    @property
    def active(self) -> BoolArray:
        """Where the planner overrides the controller this step."""
        out: BoolArray = np.isfinite(self.heading) | self.crash
        return out


def _cpa(
    dx: FloatArray, dy: FloatArray, rvx: FloatArray, rvy: FloatArray
) -> tuple[FloatArray, FloatArray]:
    vv = rvx * rvx + rvy * rvy
    tcpa = np.where(vv > 1e-12, -(dx * rvx + dy * rvy) / np.maximum(vv, 1e-12), 0.0)
    px, py = dx + rvx * tcpa, dy + rvy * tcpa
    return tcpa, np.hypot(px, py)


@dataclass(frozen=True)
class _Scene:
    """The other vessels as the MASS sees them this step, for :meth:`conflicts`."""

    dx: FloatArray
    dy: FloatArray
    ovx: FloatArray
    ovy: FloatArray
    seen: BoolArray
    passing: FloatArray
    horizon: FloatArray

    @classmethod
    def of(cls, ships: ShipStates, perception_m: float, params: EvasionParams) -> _Scene:
        x, y, h, s, length, active = ships
        on = params.cpa_margin_m > 0
        dx, dy = x[:, 1:] - x[:, :1], y[:, 1:] - y[:, :1]
        dist = np.hypot(dx, dy)
        seen = active[:, 1:] & (dist <= perception_m) & on[:, None]
        ovx, ovy = s[:, 1:] * np.sin(h[:, 1:]), s[:, 1:] * np.cos(h[:, 1:])
        passing = params.cpa_margin_m[:, None] + 0.5 * (length[:, 1:] + length[:, :1])
        return cls(dx, dy, ovx, ovy, seen, passing, params.horizon_s[:, None])

    def cpa(self, course: FloatArray, speed: FloatArray) -> tuple[FloatArray, FloatArray]:
        """TCPA and DCPA of every vessel were the MASS on this course and speed."""
        mvx, mvy = speed * np.sin(course), speed * np.cos(course)
        return _cpa(self.dx, self.dy, self.ovx - mvx[:, None], self.ovy - mvy[:, None])

    def conflicts(self, course: FloatArray, speed: FloatArray) -> tuple[BoolArray, FloatArray]:
        """Per vessel: would the MASS on this course and speed pass too close within horizon.

        Also per episode: the least passing margin left (inf: no vessel ahead in time).
        """
        tcpa, dcpa = self.cpa(course, speed)
        seen, passing = self.seen, self.passing
        bad = seen & (tcpa >= 0.0) & (tcpa <= self.horizon) & (dcpa < passing)
        return bad, np.where(seen & (tcpa >= 0.0), dcpa - passing, np.inf).min(axis=1)


def _must_act(
    scene: _Scene,
    h: FloatArray,
    own_s: FloatArray,
    now_bad: BoolArray,
    threat: BoolArray,
    params: EvasionParams,
) -> tuple[BoolArray, FloatArray]:
    """Whether the MASS must act (rules 13-17, decided by the most urgent threat); the TCPAs."""
    n = h.shape[0]
    tcpa, _ = scene.cpa(h[:, 0], own_s)
    urgent = np.where(now_bad, tcpa, np.inf).argmin(axis=1)
    e = np.arange(n)
    ux, uy = scene.dx[e, urgent], scene.dy[e, urgent]
    d = np.maximum(np.hypot(ux, uy), 1e-9)
    ux, uy = ux / d, uy / d
    hx, hy = np.sin(h[:, 0]), np.cos(h[:, 0])
    gx, gy = np.sin(h[e, urgent + 1]), np.cos(h[e, urgent + 1])
    _, role = encounter_codes(
        ux * hx + uy * hy, ux * hy - uy * hx, -(ux * gx + uy * gy), hx * gx + hy * gy, threat
    )
    t_urgent = tcpa[e, urgent]
    return threat & ((role == ROLE_GIVE_WAY) | (t_urgent <= params.stand_on_s)), tcpa


def _alterations(
    scene: _Scene,
    h: FloatArray,
    heading_cmd: FloatArray,
    own_s: FloatArray,
    params: EvasionParams,
) -> tuple[FloatArray, FloatArray]:
    """The smallest clear starboard alteration, and the course of the largest margin.

    Alterations are at least ``bold_deg`` (NaN: none clears); the controller's own heading
    competes for the largest margin (its field repels from the others too).
    """
    chosen = np.full(h.shape[0], np.nan)
    best, best_margin = heading_cmd.copy(), scene.conflicts(heading_cmd, own_s)[1]
    for alt in ALTERATIONS_DEG:
        course = h[:, 0] + np.radians(np.maximum(alt, params.bold_deg))
        bad, margin = scene.conflicts(course, own_s)
        chosen = np.where(~bad.any(axis=1) & np.isnan(chosen), course, chosen)
        better = margin > best_margin
        best, best_margin = np.where(better, course, best), np.where(better, margin, best_margin)
    return chosen, best


def plan_evasion(
    x: FloatArray,
    y: FloatArray,
    h: FloatArray,
    s: FloatArray,
    length: FloatArray,
    active: BoolArray,
    *,
    heading_cmd: FloatArray,
    perception_m: float,
    max_decel_ms2: float,
    params: EvasionParams,
    state: EvasionState,
    dt: float,
) -> EvasionCommand:
    """Plan each episode's evasive action for this step (slot 0 is the MASS).

    ``x`` to ``active`` are the fields of a :class:`~save_odd.maritime.geometry.ShipStates`
    (``plan_evasion(*ships, ...)``).

    Args:
        x: East positions, (episodes, slots), metres.
        y: North positions.
        h: Headings, radians clockwise from north.
        s: Speeds, m/s.
        length: Lengths, metres.
        active: Slots in the scene.
        heading_cmd: The controller's desired heading per episode (radians).
        perception_m: The MASS's perception range.
        max_decel_ms2: Its full-astern deceleration.
        params: The planner's parameters.
        state: What the previous step left.
        dt: Seconds per step.

    Returns:
        The command, and the state for the next step.
    """
    n = x.shape[0]
    scene = _Scene.of(ShipStates(x, y, h, s, length, active), perception_m, params)
    conflicts = scene.conflicts
    own_s = s[:, 0]
    now_bad, _ = conflicts(h[:, 0], own_s)
    threat: BoolArray = np.asarray(now_bad.any(axis=1), dtype=bool)
    must_act, tcpa = _must_act(scene, h, own_s, now_bad, threat, params)
    held = np.isfinite(state.course)
    chosen, best = _alterations(scene, h, heading_cmd, own_s, params)
    none_clear = np.isnan(chosen)
    # the held course: kept while it is clear, replaced when it is not (safety before steadiness)
    held_bad, _ = conflicts(np.where(held, state.course, h[:, 0]), own_s)
    keep = held & ~held_bad.any(axis=1)
    start = must_act & ~keep
    course_out = np.where(start, np.where(none_clear, best, chosen), state.course)
    since = np.where(start, 0.0, np.where(held, state.since_s + dt, 0.0))
    clear_s = np.where(threat, 0.0, state.clear_s + dt)
    release = held & ~start & (since >= params.hold_s) & (clear_s >= params.clear_s)
    course_out = np.where(release, np.nan, course_out)
    acting = np.isfinite(course_out)
    out_bad, _ = conflicts(np.where(acting, course_out, h[:, 0]), own_s)
    slow = acting & out_bad.any(axis=1)
    # none clears and the field's own heading is the best: the field steers, slowed
    field = start & none_clear & (best == heading_cmd)
    course_out = np.where(field, np.nan, course_out)
    slow = slow | field
    # crash stop only where stopping beats the time to collision
    stop_t = own_s / max(max_decel_ms2, 1e-9)
    stopped_bad, _ = conflicts(h[:, 0], np.zeros(n))
    t_hit = np.where(now_bad, tcpa, np.inf).min(axis=1)
    crash = must_act & none_clear & (stop_t < t_hit) & ~stopped_bad.any(axis=1)
    course_out = np.where(crash, np.nan, course_out)
    return EvasionCommand(
        heading=course_out,
        slow=slow & ~crash,
        crash=crash,
        state=EvasionState(course_out, np.where(crash, 0.0, since), clear_s),
    )
