"""One simulation state's geometry: what the MASS observes and the COLREGs duty of every vessel."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from save_odd.maritime.colregs import ROLE_GIVE_WAY, ROLE_STAND_ON, encounter_codes
from save_odd.maritime.scenario import MassSpec, ThresholdSpec
from save_odd.maritime.slots import SlotTable

__all__ = [
    "FAILURE_NAMES",
    "FAIL_F1",
    "FAIL_F2",
    "FAIL_NONE",
    "BoolArray",
    "FloatArray",
    "MassView",
    "PairIndex",
    "ShipStates",
    "StepResult",
    "colregs_actions",
    "mass_encounters",
    "mass_view",
    "odd_columns",
]

FAIL_NONE, FAIL_F1, FAIL_F2 = 0, 1, 2
FAILURE_NAMES: tuple[str, ...] = ("", "f1", "f2")
"""``FAILURE_NAMES[code]``: the trace label of a failure code."""

FloatArray = NDArray[np.float64]
"""One float per episode, slot or pair (the simulator's state arrays)."""
BoolArray = NDArray[np.bool_]
"""One flag per episode, slot or pair."""
_KNOTS_PER_MS = 3600.0 / 1852.0
_PAIR_CHUNK = 131_072  # ship pairs per block: bounds the pairwise temporaries (float32)


@dataclass(frozen=True)
class StepResult:
    """What the MASS observed in one step of every episode (before it acted).

    Attributes:
        step: The step index.
        count_a: Type A vessels within the MASS's perception range.
        count_b: Type B vessels within it.
        ttc_s: Smallest time to collision with a perceived vessel (inf: none on a collision course).
        min_gap_m: Smallest hull-to-hull separation to any vessel.
        failure: 0 none, 1 ``f1`` (TTC below the reaction time), 2 ``f2`` (near collision).
        closing_kn: Fastest rate at which a perceived vessel closes on the MASS, knots (0:
            none closing; None: not computed).
        world: What the MASS measured of its world besides (``maritime.world``), per episode;
            empty where the state was not measured (a prediction).
    """

    step: int
    count_a: NDArray[np.int64]
    count_b: NDArray[np.int64]
    ttc_s: FloatArray
    min_gap_m: FloatArray
    failure: NDArray[np.int8]
    closing_kn: FloatArray | None = None
    world: Mapping[str, FloatArray] = field(default_factory=dict)


def odd_columns(obs: StepResult, giveway_ok: FloatArray) -> dict[str, NDArray[Any]]:
    """The observation columns an ODD classifies, per episode.

    ``count_a``, ``count_b``, ``ttc_s`` (the paper's ODD) and ``closing_kn``, ``giveway_ok``
    (the drift-aware example's): ``giveway_ok`` is 1 unless a vessel in range that must give
    way does not (0), as the caller measured it.
    """
    n = obs.ttc_s.shape[0]
    closing = np.zeros(n) if obs.closing_kn is None else obs.closing_kn
    return {
        "count_a": obs.count_a,
        "count_b": obs.count_b,
        "ttc_s": obs.ttc_s,
        "closing_kn": closing,
        "giveway_ok": giveway_ok,
    }


@dataclass(frozen=True)
class MassView:
    """The MASS's observation and its potential-field command (desired heading and speed)."""

    obs: StepResult
    heading: FloatArray
    speed: FloatArray


class ShipStates(NamedTuple):
    """Every ship of every episode at one instant: arrays (episodes, slots), slot 0 the MASS.

    The state the simulator's geometry reads; one bundle, so that every function of it takes
    the same six arrays in the same order (a tuple: ``*ships`` passes them one by one).

    Attributes:
        x: East positions, metres.
        y: North positions, metres.
        h: Headings, radians clockwise from north.
        s: Speeds, m/s.
        length: Lengths, metres.
        active: Slots in the scene.
    """

    x: FloatArray
    y: FloatArray
    h: FloatArray
    s: FloatArray
    length: FloatArray
    active: BoolArray

    def ahead(self, seconds: float) -> ShipStates:
        """The ships ``seconds`` on, the active ones moved along straight courses at their speeds.

        What a prediction on present courses sees (inactive slots stay where they are parked).
        """
        dx, dy = np.sin(self.h) * self.s * seconds, np.cos(self.h) * self.s * seconds
        moving = self.active
        return self._replace(
            x=np.where(moving, self.x + dx, self.x), y=np.where(moving, self.y + dy, self.y)
        )


def mass_view(
    ships: ShipStates,
    *,
    is_a: BoolArray,
    goal: FloatArray,
    weights: FloatArray,
    mass: MassSpec,
    thresholds: ThresholdSpec,
    step: int,
    lookahead: FloatArray | None = None,
) -> MassView:
    """Observe from slot 0 (the MASS) and compute its potential-field command.

    TTC is the first time the hulls plus ``collision_margin_m`` would touch on straight courses
    (:func:`~save_odd.maritime.cpa.time_to_collision`). The field repels from where each
    perceived vessel will be at ``min(TCPA, lookahead)``, with strength
    ``w * ((reach - gap) / reach)²``, and attracts to the goal with strength ``w_goal``.

    Args:
        ships: The ships' state.
        is_a: Per slot, whether it is type A (else B; slot 0 ignored).
        goal: Goal of each episode's MASS, (episodes, 2).
        weights: ``(w_a, w_b, w_goal)`` per episode, (episodes, 3).
        mass: The MASS's parameters.
        thresholds: Failure thresholds.
        step: Step index, copied into the observation.
        lookahead: Per episode, the field's look-ahead in seconds (None: ``mass.lookahead_s``).

    Returns:
        The observation and the command.
    """
    x, y, h, s, length, active = ships
    hx, hy = np.sin(h), np.cos(h)
    vx, vy = s * hx, s * hy
    dx, dy = x[:, 1:] - x[:, :1], y[:, 1:] - y[:, :1]
    dvx, dvy = vx[:, 1:] - vx[:, :1], vy[:, 1:] - vy[:, :1]
    d2 = dx * dx + dy * dy
    rv = dx * dvx + dy * dvy
    vv = dvx * dvx + dvy * dvy
    dist = np.sqrt(d2)
    half = 0.5 * (length[:, 1:] + length[:, :1])
    act = active[:, 1:]
    seen = act & (dist <= mass.perception_m)
    count_a = (seen & is_a[1:]).sum(axis=1)
    count_b = (seen & ~is_a[1:]).sum(axis=1)
    coll = half + thresholds.collision_margin_m
    c = d2 - coll * coll
    disc = rv * rv - vv * c
    appr = (vv > 0.0) & (disc > 0.0) & (rv < 0.0)
    root = (-rv - np.sqrt(np.where(appr, disc, 0.0))) / np.where(appr, vv, 1.0)
    ttc_j = np.where(c < 0.0, 0.0, np.where(appr, root, np.inf))
    ttc = np.where(seen, ttc_j, np.inf).min(axis=1, initial=np.inf)
    gap = np.where(act, dist - half, np.inf).min(axis=1, initial=np.inf)
    near, react = thresholds.near_collision_m, thresholds.reaction_time_s
    failure = np.where(gap < near, FAIL_F2, np.where(ttc < react, FAIL_F1, FAIL_NONE))
    closing = np.where(seen, -rv / np.maximum(dist, 1e-9), 0.0).max(axis=1, initial=0.0)
    obs = StepResult(
        step,
        count_a,
        count_b,
        ttc,
        gap,
        failure.astype(np.int8),
        closing_kn=np.maximum(closing, 0.0) * _KNOTS_PER_MS,
    )
    rel = _Relative(dx, dy, dvx, dvy, rv, vv, half, seen)
    heading, speed = _field_command(x, y, h, rel, is_a, goal, weights, mass, lookahead)
    return MassView(obs=obs, heading=heading, speed=speed)


class _Relative(NamedTuple):
    """Every other slot relative to the MASS: offset, velocity, r.v, v.v, half lengths, seen."""

    dx: FloatArray
    dy: FloatArray
    dvx: FloatArray
    dvy: FloatArray
    rv: FloatArray
    vv: FloatArray
    half: FloatArray
    seen: BoolArray


def _field_command(
    x: FloatArray,
    y: FloatArray,
    h: FloatArray,
    rel: _Relative,
    is_a: BoolArray,
    goal: FloatArray,
    weights: FloatArray,
    mass: MassSpec,
    lookahead: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """The MASS's potential-field heading and speed (see :func:`mass_view`)."""
    horizon = mass.lookahead_s if lookahead is None else lookahead[:, None]
    tau = np.clip(-rel.rv / np.maximum(rel.vv, 1e-12), 0.0, horizon)
    px, py = rel.dx + rel.dvx * tau, rel.dy + rel.dvy * tau
    dp = np.maximum(np.hypot(px, py), 1e-9)
    reach = mass.repulsion_range_m
    w = np.where(is_a[1:], weights[:, :1], weights[:, 1:2])
    closeness = np.square(np.clip((reach - (dp - rel.half)) / reach, 0.0, 1.0))
    mag = np.where(rel.seen, w * closeness, 0.0)
    gx, gy = goal[:, 0] - x[:, 0], goal[:, 1] - y[:, 0]
    gd = np.maximum(np.hypot(gx, gy), 1e-9)
    fx = weights[:, 2] * gx / gd - (mag * px / dp).sum(axis=1)
    fy = weights[:, 2] * gy / gd - (mag * py / dp).sum(axis=1)
    fmag = np.hypot(fx, fy)
    heading = np.where(fmag > 1e-9, np.arctan2(fx, fy), h[:, 0])
    speed = mass.cruise_speed_ms * np.clip(fmag / np.maximum(weights[:, 2], 0.1), 0.0, 1.0)
    return heading, speed


@dataclass(frozen=True)
class PairIndex:
    """Index arrays over the ship pairs ``i < j`` of every episode (each pair seen once).

    For the flat index ``k = episode * n_pairs + p`` of pair ``p = (iu[p], ju[p])``, ``fwd_*``
    describe ``iu`` deciding about ``ju``, ``bwd_*`` the reverse; ``*_own`` and ``*_other`` are
    flat (episode, slot) indices, ``*_slot`` the deciding ship's slot.
    """

    shape: tuple[int, int]
    iu: NDArray[np.intp]
    ju: NDArray[np.intp]
    fwd_ok: NDArray[np.bool_]
    fwd_own: NDArray[np.intp]
    fwd_other: NDArray[np.intp]
    fwd_slot: NDArray[np.intp]
    bwd_own: NDArray[np.intp]
    bwd_other: NDArray[np.intp]
    bwd_slot: NDArray[np.intp]

    @staticmethod
    def build(episodes: int, slots: int) -> PairIndex:
        """Index arrays for ``episodes`` x ``slots`` ships (slot 0, the MASS, never decides)."""
        iu, ju = np.triu_indices(slots, 1)
        base = (np.arange(episodes, dtype=np.intp) * slots)[:, None]
        own, other = (base + iu).ravel(), (base + ju).ravel()
        slot_i = np.broadcast_to(iu, (episodes, iu.size)).ravel()
        slot_j = np.broadcast_to(ju, (episodes, ju.size)).ravel()
        return PairIndex(
            shape=(episodes, slots),
            iu=iu,
            ju=ju,
            fwd_ok=iu != 0,
            fwd_own=own,
            fwd_other=other,
            fwd_slot=slot_i,
            bwd_own=other,
            bwd_other=own,
            bwd_slot=slot_j,
        )


def _closing_pairs(
    x: FloatArray,
    y: FloatArray,
    vx: FloatArray,
    vy: FloatArray,
    active: BoolArray,
    perception: FloatArray,
    pairs: PairIndex,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The closing pairs in perception range: flat indices of ``pairs``'s forward, backward ones.

    A cheap float32 pass over each pair once (d2 and r.v are symmetric); the caller does
    float64 work on those only.
    """
    e = x.shape[0]
    iu, ju = pairs.iu, pairs.ju
    x32, y32 = x.astype(np.float32), y.astype(np.float32)
    vx32, vy32 = vx.astype(np.float32), vy.astype(np.float32)
    p2 = (perception * perception).astype(np.float32)
    n_pairs = iu.size
    block = max(1, _PAIR_CHUNK // max(1, n_pairs))
    fwd, bwd = [], []
    for a in range(0, e, block):
        sl = slice(a, min(e, a + block))
        xs, ys, vxs, vys = x32[sl], y32[sl], vx32[sl], vy32[sl]
        dx = xs[:, ju] - xs[:, iu]  # from ship iu to ship ju
        dy = ys[:, ju] - ys[:, iu]
        rv = (vxs[:, ju] - vxs[:, iu]) * dx
        rv += (vys[:, ju] - vys[:, iu]) * dy
        dx *= dx
        dy *= dy
        dx += dy
        act, ps = active[sl], p2[sl]
        both = (rv <= 0.0) & act[:, iu] & act[:, ju]
        fwd.append(np.flatnonzero(both & (dx <= ps[:, iu]) & pairs.fwd_ok) + a * n_pairs)
        bwd.append(np.flatnonzero(both & (dx <= ps[:, ju])) + a * n_pairs)
    return np.concatenate(fwd), np.concatenate(bwd)


def colregs_actions(
    ships: ShipStates,
    perception: FloatArray,
    table: SlotTable,
    *,
    pairs: PairIndex | None = None,
) -> tuple[BoolArray, BoolArray]:
    """Which crewed vessels must give way, and which stand-on vessels must act (rule 17).

    A pair is a risk for vessel ``i`` when the other ship is within ``i``'s perception range,
    closing, with ``0 <= TCPA < risk_tcpa`` and DCPA below ``risk_dcpa`` plus half the two
    lengths. For each risk pair :func:`~save_odd.maritime.colregs.encounter_codes` gives ``i``'s
    role; a stand-on vessel acts itself once TCPA falls below ``emergency_tcpa``. The MASS
    (slot 0) is a ship the others see, but has no duties here: its controller steers it.

    Args:
        ships: The ships' state.
        perception: Perception range of each vessel, (episodes, slots), metres.
        table: The slot table (per-type COLREGs parameters).
        pairs: Precomputed pair indices for this shape (computed when None).

    Returns:
        ``(give_way, emergency)`` boolean arrays shaped like ``ships.x``.
    """
    x, y, h, s, length, active = ships
    e, m = x.shape
    hx, hy = np.sin(h), np.cos(h)
    vx, vy = s * hx, s * hy
    reach = table.risk_dcpa + 0.5 * length
    half = 0.5 * length
    if pairs is None or pairs.shape != (e, m):
        pairs = PairIndex.build(e, m)
    give_way = np.zeros((e, m), dtype=bool)
    emergency = np.zeros((e, m), dtype=bool)
    kf, kb = _closing_pairs(x, y, vx, vy, active, perception, pairs)
    if kf.size + kb.size == 0:
        return give_way, emergency
    own = np.concatenate([pairs.fwd_own.take(kf), pairs.bwd_own.take(kb)])
    other = np.concatenate([pairs.fwd_other.take(kf), pairs.bwd_other.take(kb)])
    i = np.concatenate([pairs.fwd_slot.take(kf), pairs.bwd_slot.take(kb)])
    xf, yf, vxf, vyf = x.ravel(), y.ravel(), vx.ravel(), vy.ravel()
    rx, ry = xf.take(other) - xf.take(own), yf.take(other) - yf.take(own)
    dvx, dvy = vxf.take(other) - vxf.take(own), vyf.take(other) - vyf.take(own)
    rv = rx * dvx + ry * dvy
    vv = dvx * dvx + dvy * dvy
    tcpa = -rv / np.maximum(vv, 1e-12)
    d2 = rx * rx + ry * ry
    r = reach.ravel().take(own) + half.ravel().take(other)
    risky = (tcpa >= 0.0) & (tcpa < table.risk_tcpa.take(i)) & (d2 + rv * tcpa < r * r)
    if not risky.any():
        return give_way, emergency
    sel = np.flatnonzero(risky)
    own, other, i = own.take(sel), other.take(sel), i.take(sel)
    rx, ry, tcpa = rx.take(sel), ry.take(sel), tcpa.take(sel)
    dist = np.maximum(np.sqrt(d2.take(sel)), 1e-9)
    hxf, hyf = hx.ravel(), hy.ravel()
    hxi, hyi, hxj, hyj = hxf.take(own), hyf.take(own), hxf.take(other), hyf.take(other)
    _, role = encounter_codes(
        (rx * hxi + ry * hyi) / dist,
        (rx * hyi - ry * hxi) / dist,
        -(rx * hxj + ry * hyj) / dist,
        hxi * hxj + hyi * hyj,
        np.ones(own.size, dtype=bool),
    )
    give_way.ravel()[own[role == ROLE_GIVE_WAY]] = True
    em = (role == ROLE_STAND_ON) & (tcpa < table.emergency_tcpa.take(i))
    emergency.ravel()[own[em]] = True
    return give_way, emergency


def mass_encounters(ships: ShipStates, perception_m: float) -> NDArray[np.int8]:
    """COLREGs encounter kind of each vessel as the MASS sees it (slot 0 itself: 0, none).

    Args:
        ships: The ships' state (lengths are not read).
        perception_m: The MASS's perception range; farther vessels are ``none``.

    Returns:
        Encounter codes (:data:`~save_odd.maritime.colregs.KIND_NAMES`), shaped like
        ``ships.x``.
    """
    x, y, h, s, active = ships.x, ships.y, ships.h, ships.s, ships.active
    hx, hy = np.sin(h), np.cos(h)
    dx, dy = x - x[:, :1], y - y[:, :1]
    dvx, dvy = s * hx - s[:, :1] * hx[:, :1], s * hy - s[:, :1] * hy[:, :1]
    r = np.maximum(np.hypot(dx, dy), 1e-9)
    closing = dx * dvx + dy * dvy < 0.0
    kind, _ = encounter_codes(
        (dx * hx[:, :1] + dy * hy[:, :1]) / r,
        (dx * hy[:, :1] - dy * hx[:, :1]) / r,
        -(dx * hx + dy * hy) / r,
        hx[:, :1] * hx + hy[:, :1] * hy,
        active & (r <= perception_m) & closing,
    )
    kind[:, 0] = 0
    return kind
