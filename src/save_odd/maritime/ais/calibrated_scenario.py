"""A maritime scenario whose traffic is set from AIS estimates (a ``Calibration``).

The fields the traffic depends on, and what sets them:

* ``mass.perception_m``: the range the AIS counts were taken in, so that ``count_a`` and
  ``count_b`` are counted over the same disc in the simulator as in the data;
* ``world_m`` and ``vessels.{A,B}.count``: the simulator spreads ``count`` vessels of each
  type uniformly over a square of side ``world_m``, so ``count * pi r^2 / world_m^2`` are in
  range on average. The world is sized so that the denser type has :data:`COUNT_TARGET`
  vessels (rounding then changes a density by under 2 %), and each count is its fitted
  intensity times ``world_m^2 / (pi r^2)``;
* ``regimes`` (when the calibration fitted them, the default): the calm and the crowded sea,
  each episode in one by its share; the world is sized so that the densest type of the
  crowded regime has :data:`COUNT_TARGET` vessels, each regime's counts are its intensities
  times ``world_m^2 / (pi r^2)`` (fractions: one more vessel with that probability), and each
  type's ``count`` (its slots) is the larger of its regimes' counts, rounded up;
* ``vessels.{A,B}.max_speed_ms``: each vessel cruises at ``max_speed * cruise_fraction``, both
  drawn uniformly; the range is the 10-90 % range of the type's underway speeds divided by the
  middle of the base's ``cruise_fraction``.

Everything else (the MASS, manoeuvring, thresholds, horizon, properties) is the base's: AIS
shows crewed traffic, not the MASS.
"""

from __future__ import annotations

import math

import yaml

from save_odd.maritime.ais.calibrate import Calibration
from save_odd.maritime.ais.tracks import KNOT_MS
from save_odd.maritime.scenario import Scenario

__all__ = [
    "COUNT_TARGET",
    "MAX_COUNT",
    "MAX_WORLD_M",
    "calibrated_scenario",
    "default_base",
    "scenario_yaml",
]

COUNT_TARGET = 40
"""Vessels of the denser type in the calibrated world."""
MAX_COUNT = 64
"""The most vessels a scenario's type may have."""
MAX_WORLD_M = 1e6
"""The largest world a scenario may have."""


_DEFAULT_TYPES: dict[str, tuple[object, object]] = {
    "count": (8, 10),
    "length_m": ([120, 300], [8, 30]),
    "max_speed_ms": ([4.0, 7.0], [6.0, 12.0]),
    "cruise_fraction": ([0.6, 0.9], [0.5, 0.9]),
    "turn_rate_dps": ([0.5, 1.5], [3.0, 8.0]),
    "perception_m": ([2000, 3000], [800, 1500]),
    "accel_ms2": (0.05, 0.3),
    "give_way_turn_deg": (20, 35),
    "give_way_slowdown": (0.6, 1.0),
    "risk_dcpa_m": (400, 200),
    "risk_tcpa_s": (400, 200),
    "emergency_tcpa_s": (60, 30),
}
"""The vessel types of ``examples/maritime/scenario.yaml``, parameter: (type A, type B)
(large, slow A; small, fast B)."""


def default_base() -> Scenario:
    """The base when none is given: the example scenario's vessel types, defaults elsewhere."""
    vessels = {
        name: {key: pair[k] for key, pair in _DEFAULT_TYPES.items()}
        for k, name in enumerate(("A", "B"))
    }
    return Scenario.model_validate({"name": "ais", "vessels": vessels})


def _in_world(intensity: float, world_m: float, disc_m2: float) -> float:
    """Vessels in the world for a mean ``intensity`` in range (0 for none or not finite)."""
    if not math.isfinite(intensity) or intensity <= 0:
        return 0.0
    return intensity * world_m**2 / disc_m2


def _count(intensity: float, world_m: float, disc_m2: float) -> int:
    return min(MAX_COUNT, round(_in_world(intensity, world_m, disc_m2)))


def _mean_count(intensity: float, world_m: float, disc_m2: float) -> float:
    """:func:`_in_world` to two decimals, at most 64 (a regime's count may be fractional)."""
    return min(float(MAX_COUNT), round(_in_world(intensity, world_m, disc_m2), 2))


def _regime_seas(calibration: Calibration) -> tuple[list[float], list[dict[str, float]]]:
    """The regimes' shares (four decimals, summing to 1) and their means.

    A share that rounds to 0 leaves its regime out (a fit on little data can put every row in
    one sea).
    """
    kept = [
        (round(g.share.value, 4), {k: v.value for k, v in g.intensity.items()})
        for g in calibration.regimes or ()
        if round(g.share.value, 4) > 0 and math.isfinite(g.share.value)
    ]
    shares = [w for w, _ in kept]
    if shares:
        shares[-1] = round(1.0 - sum(shares[:-1]), 4)
    return shares, [sea for _, sea in kept]


def calibrated_scenario(base: Scenario, calibration: Calibration, *, odd: str) -> Scenario:
    """``base`` with its traffic set from ``calibration`` (see the module's docstring).

    Args:
        base: The scenario whose MASS, behaviour and requirements are kept.
        calibration: The estimates.
        odd: The ``odd`` path to write in the scenario (relative to where it will be saved).

    Raises:
        ScenarioError: The calibrated scenario does not validate.
    """
    r = calibration.range_m
    disc = math.pi * r * r
    m = {k: t.intensity.value for k, t in calibration.types.items()}
    shares, seas = _regime_seas(calibration)
    m_max = max((v for sea in seas or [m] for v in sea.values() if math.isfinite(v)), default=0.0)
    world = base.world_m
    if m_max > 0:
        world = min(MAX_WORLD_M, max(3.0 * r, math.sqrt(COUNT_TARGET * disc / m_max)))
    world = round(world, 1)
    regime_counts = [{k: _mean_count(v, world, disc) for k, v in sea.items()} for sea in seas]
    regimes = [{"share": w, "counts": c} for w, c in zip(shares, regime_counts, strict=True)]
    vessels = {}
    for name, spec in base.vessels.items():
        est = calibration.types.get(name)
        slots = _count(m.get(name, 0.0), world, disc)
        if regimes:
            slots = math.ceil(max(c.get(name, 0.0) for c in regime_counts))
        update: dict[str, object] = {"count": slots}
        if est is not None and est.speed_quantiles_kn is not None:
            f_mid = 0.5 * (spec.cruise_fraction[0] + spec.cruise_fraction[1])
            lo = max(0.1, est.speed_quantiles_kn[0] * KNOT_MS / f_mid)
            hi = max(lo, est.speed_quantiles_kn[2] * KNOT_MS / f_mid)
            update["max_speed_ms"] = (round(lo, 2), round(hi, 2))
        vessels[name] = spec.model_copy(update=update).model_dump()
    data = base.model_dump()
    data.update(
        name=f"{base.name}-calibrated",
        odd=odd,
        world_m=world,
        vessels=vessels,
        mass={**data["mass"], "perception_m": round(r, 1)},
        perturbations=[],
        regimes=regimes,
    )
    return Scenario.from_text(
        yaml.safe_dump(_plain(data), sort_keys=False), source="<calibrated scenario>"
    )


def _plain(data: object) -> object:
    """Tuples to lists, recursively (for YAML)."""
    if isinstance(data, dict):
        return {k: _plain(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_plain(v) for v in data]
    return data


def scenario_yaml(scenario: Scenario, *, header: str = "") -> str:
    """The scenario as YAML text ``save-odd simulate`` reads, ``header`` as leading comments."""
    body = yaml.safe_dump(
        _plain(scenario.model_dump(mode="json")), sort_keys=False, allow_unicode=True, width=100
    )
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    return "\n".join([*lines, body]) if lines else body
