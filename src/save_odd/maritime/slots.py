"""Per-slot vessel tables and the random draws that (re)populate a scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from save_odd.maritime.scenario import Scenario

__all__ = [
    "TYPE_A",
    "TYPE_B",
    "TYPE_MASS",
    "SlotTable",
    "VesselDraw",
    "build_slots",
    "draw_regimes",
    "draw_vessels",
]

TYPE_MASS, TYPE_A, TYPE_B = -1, 0, 1

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SlotTable:
    """Constants per ship slot; slot 0 is the MASS, then type A slots, then type B slots.

    Every array has one entry per slot. Ranges are ``lo`` / ``span`` pairs for uniform draws.
    """

    kind: NDArray[np.int8]
    base_count: NDArray[np.bool_]
    length_lo: FloatArray
    length_span: FloatArray
    vmax_lo: FloatArray
    vmax_span: FloatArray
    cruise_lo: FloatArray
    cruise_span: FloatArray
    rate_lo: FloatArray
    rate_span: FloatArray
    perception_lo: FloatArray
    perception_span: FloatArray
    accel: FloatArray
    give_way_turn: FloatArray
    slowdown: FloatArray
    risk_dcpa: FloatArray
    risk_tcpa: FloatArray
    emergency_tcpa: FloatArray
    hold: FloatArray

    @property
    def n_slots(self) -> int:
        """Slots including the MASS."""
        return int(self.kind.shape[0])

    @property
    def is_a(self) -> NDArray[np.bool_]:
        """Slots of type A."""
        out: NDArray[np.bool_] = self.kind == TYPE_A
        return out

    @property
    def is_b(self) -> NDArray[np.bool_]:
        """Slots of type B."""
        out: NDArray[np.bool_] = self.kind == TYPE_B
        return out


def build_slots(scenario: Scenario, n_a: int, n_b: int) -> SlotTable:
    """Slot table with ``n_a`` type A and ``n_b`` type B slots (at least the scenario's counts).

    Slots beyond a type's scenario count start inactive (they are for the ``crowd``
    perturbation).

    Args:
        scenario: The scenario.
        n_a: Number of type A slots.
        n_b: Number of type B slots.

    Returns:
        The table.
    """
    spec_a, spec_b, mass = scenario.vessels["A"], scenario.vessels["B"], scenario.mass
    kind = np.array([TYPE_MASS] + [TYPE_A] * n_a + [TYPE_B] * n_b, dtype=np.int8)
    base = np.array(
        [True] + [i < spec_a.count for i in range(n_a)] + [i < spec_b.count for i in range(n_b)]
    )

    def col(a: float, b: float, m: float) -> FloatArray:
        return np.where(kind == TYPE_A, a, np.where(kind == TYPE_B, b, m)).astype(np.float64)

    def rng2(a: tuple[float, float], b: tuple[float, float], m: float) -> tuple[FloatArray, ...]:
        return col(a[0], b[0], m), col(a[1] - a[0], b[1] - b[0], 0.0)

    length = rng2(spec_a.length_m, spec_b.length_m, mass.length_m)
    vmax = rng2(spec_a.max_speed_ms, spec_b.max_speed_ms, mass.max_speed_ms)
    cruise = rng2(spec_a.cruise_fraction, spec_b.cruise_fraction, 1.0)
    rate = rng2(spec_a.turn_rate_dps, spec_b.turn_rate_dps, mass.turn_rate_dps)
    perception = rng2(spec_a.perception_m, spec_b.perception_m, mass.perception_m)
    return SlotTable(
        kind=kind,
        base_count=base,
        length_lo=length[0],
        length_span=length[1],
        vmax_lo=vmax[0],
        vmax_span=vmax[1],
        cruise_lo=cruise[0],
        cruise_span=cruise[1],
        rate_lo=np.radians(rate[0]),
        rate_span=np.radians(rate[1]),
        perception_lo=perception[0],
        perception_span=perception[1],
        accel=col(spec_a.accel_ms2, spec_b.accel_ms2, mass.accel_ms2),
        give_way_turn=np.radians(col(spec_a.give_way_turn_deg, spec_b.give_way_turn_deg, 0.0)),
        slowdown=col(spec_a.give_way_slowdown, spec_b.give_way_slowdown, 1.0),
        risk_dcpa=col(spec_a.risk_dcpa_m, spec_b.risk_dcpa_m, 0.0),
        risk_tcpa=col(spec_a.risk_tcpa_s, spec_b.risk_tcpa_s, 0.0),
        emergency_tcpa=col(spec_a.emergency_tcpa_s, spec_b.emergency_tcpa_s, 0.0),
        hold=col(spec_a.avoid_hold_s, spec_b.avoid_hold_s, 0.0),
    )


@dataclass(frozen=True)
class VesselDraw:
    """Freshly drawn parameters of some vessels (one entry per drawn slot)."""

    length: FloatArray
    vmax: FloatArray
    cruise: FloatArray
    rate: FloatArray
    perception: FloatArray


def draw_vessels(table: SlotTable, slots: NDArray[np.intp], rng: np.random.Generator) -> VesselDraw:
    """Draw size, maximum and cruise speed, turn rate and perception range for ``slots``.

    Args:
        table: The slot table.
        slots: Slot index of each vessel to draw (any shape).
        rng: The random generator.

    Returns:
        Arrays shaped like ``slots``; the MASS slot gets its fixed values.
    """
    u = rng.random((5, *slots.shape))
    vmax = table.vmax_lo[slots] + table.vmax_span[slots] * u[1]
    return VesselDraw(
        length=table.length_lo[slots] + table.length_span[slots] * u[0],
        vmax=vmax,
        cruise=vmax * (table.cruise_lo[slots] + table.cruise_span[slots] * u[2]),
        rate=table.rate_lo[slots] + table.rate_span[slots] * u[3],
        perception=table.perception_lo[slots] + table.perception_span[slots] * u[4],
    )


def draw_regimes(
    table: SlotTable, scenario: Scenario, k: int, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Active slots ``(k, slots)`` of ``k`` new scenes, each in a regime drawn by its share.

    A type's first ``floor(count)`` slots sail, and one more with probability the count's
    fractional part (:class:`~save_odd.maritime.scenario.RegimeSpec`); the MASS always.
    Draws nothing from ``rng`` for a scenario without regimes (its streams stay as they were).

    >>> kind = {"length_m": [10, 20], "max_speed_ms": [6, 10], "turn_rate_dps": [3, 6],
    ...         "perception_m": [1000, 1500]}
    >>> calm_or_not = [{"share": 0.5, "counts": {"B": 0.5}}, {"share": 0.5}]
    >>> vessels = {"A": {"count": 2, **kind}, "B": {"count": 3, **kind}}
    >>> sc = Scenario.model_validate({"vessels": vessels, "regimes": calm_or_not})
    >>> table = build_slots(sc, 2, 3)
    >>> active = draw_regimes(table, sc, 4000, np.random.default_rng(0))
    >>> n_a, n_b = (active[:, table.kind == t].sum(axis=1) for t in (TYPE_A, TYPE_B))
    >>> bool(active[:, 0].all()), sorted(set(n_a.tolist())), sorted(set(n_b.tolist()))
    (True, [2], [0, 1, 3])
    >>> abs(float(n_b.mean()) - (0.5 * 0.5 + 0.5 * 3)) < 0.1
    True
    """
    if not scenario.regimes:
        return np.broadcast_to(table.base_count, (k, table.kind.size)).copy()
    shares, counts = scenario.regime_counts()
    regime = rng.choice(len(shares), size=k, p=np.asarray(shares) / sum(shares))
    active = np.zeros((k, table.kind.size), dtype=bool)
    active[:, table.kind == TYPE_MASS] = True
    for t, kind in enumerate((TYPE_A, TYPE_B)):
        cols = np.flatnonzero(table.kind == kind)
        mean = np.asarray([c[t] for c in counts])[regime]
        n = np.floor(mean) + (rng.random(k) < mean - np.floor(mean))
        active[:, cols] = np.arange(cols.size)[None, :] < n[:, None]
    return active
