"""The driving twin hook: the perturbations that set the highway to an observed world.

The runtime Monitor averages :data:`~save_odd.driving.world.WORLD_QUANTITIES` over what the
fleet saw; :func:`world_perturbations` turns those means into ``faster``, ``traffic`` and
``aggressive`` perturbations from t = 0 (issue 23's calibrated twin), estimated against
reference runs of the scenario's own simulator without perturbations (and with a known extra
traffic), measured the same way; each reference is simulated once per process, seeded by the
scenario's seed.

* ``aggressive``: the observed share of aggressive drivers in range (uncorrected: with faster
  traffic aggressive drivers leave the range sooner, and the share in range underestimates
  the share on the road, e.g. 0.25 for ``aggressive:0.5`` with ``faster:1.4``).
* ``faster``: observed over reference traffic speed (highway-env caps it at 1.5).
* ``traffic``: the extra vehicles in range over the reference, divided by the extra vehicles
  in range that ``traffic:6`` brings, times 6, rounded.

What it cannot see: ``noise`` (a perception fault, not a property of the traffic).
"""

from __future__ import annotations

from collections.abc import Mapping

from save_odd.domain.twin import ReferenceCache, finite_value, regime_perturbations, world_means
from save_odd.driving.controller import DrivingDesign
from save_odd.driving.perturbations import MAX_EXTRA_VEHICLES, DrivingPerturbation
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.simulator import DrivingSim
from save_odd.driving.world import WORLD_QUANTITIES

__all__ = [
    "MAX_SPEED_FACTOR",
    "REFERENCE_EPISODES",
    "REFERENCE_STEPS",
    "TOLERANCE",
    "TRAFFIC_PROBE",
    "reference_world",
    "world_perturbations",
]

REFERENCE_EPISODES = 4
"""Episodes of each reference run."""
REFERENCE_STEPS = 20
"""Steps of each reference run (at most the scenario's horizon)."""
TRAFFIC_PROBE = 6
"""The ``traffic`` factor of the reference run that measures what one more vehicle brings."""
TOLERANCE = 0.05
"""A speed factor within this of 1, or an aggressive share below it, is no perturbation; vehicles
in range count as extra traffic only beyond twice this share of the reference."""
MAX_SPEED_FACTOR = 1.5
"""The largest ``faster`` factor (the perturbation's own limit)."""
_REFERENCES = ReferenceCache(limit=64)
"""Reference means per (scenario as JSON, perturbations), this process."""


def _perturbations(
    speed: float, traffic: int, aggressive: float
) -> tuple[DrivingPerturbation, ...]:
    return regime_perturbations(
        DrivingPerturbation,
        ("faster", "traffic", "aggressive"),
        min(speed, MAX_SPEED_FACTOR) if speed > 1.0 + TOLERANCE else None,
        traffic,
        aggressive,
        max_count=MAX_EXTRA_VEHICLES,
        tolerance=TOLERANCE,
    )


def reference_world(
    scenario: DrivingScenario, *, speed: float = 1.0, traffic: int = 0, aggressive: float = 0.0
) -> dict[str, float]:
    """The world means of the reference run with these perturbations from t = 0.

    Args:
        scenario: The scenario (:meth:`~save_odd.domain.twin.ReferenceCache.reference`).
        speed: A ``faster`` factor (at most 1 + :data:`TOLERANCE`: none).
        traffic: A ``traffic`` factor (0: none).
        aggressive: An ``aggressive`` share (at most :data:`TOLERANCE`: none).

    Returns:
        Quantity -> mean over episodes and steps (NaN where never measured).
    """
    return _REFERENCES.reference(scenario, _perturbations(speed, traffic, aggressive), _run_means)


def _run_means(
    scenario: DrivingScenario, perturbations: tuple[DrivingPerturbation, ...]
) -> dict[str, float]:
    """One reference run's world means (its simulator closed after it)."""
    sim = DrivingSim(
        scenario, DrivingDesign(), REFERENCE_EPISODES, scenario.seed, perturbations=perturbations
    )
    try:
        steps = min(REFERENCE_STEPS, scenario.steps)
        return world_means((sim.step().world for _ in range(steps)), WORLD_QUANTITIES)
    finally:
        sim.close()


def world_perturbations(
    scenario: DrivingScenario, world: Mapping[str, float]
) -> tuple[DrivingPerturbation, ...]:
    """``faster``, ``traffic`` and ``aggressive`` from t = 0 that reproduce ``world``.

    Args:
        scenario: The deployment scenario (the twin simulates it without its perturbations).
        world: Means of :data:`~save_odd.driving.world.WORLD_QUANTITIES` (missing or NaN: no
            change for that quantity).

    Returns:
        The perturbations, in the order faster, traffic, aggressive (none when the world looks
        like the reference).
    """
    share = finite_value(world, "aggressive_share")
    aggressive = 0.0 if share is None else min(max(share, 0.0), 1.0)
    speed, traffic = 1.0, 0
    ref = reference_world(scenario, aggressive=aggressive)
    obs_speed, ref_speed = (
        finite_value(world, "traffic_speed_ms"),
        finite_value(ref, "traffic_speed_ms"),
    )
    if obs_speed is not None and ref_speed is not None and ref_speed > 0:
        speed = min(max(obs_speed / ref_speed, 1.0), MAX_SPEED_FACTOR)
    seen = finite_value(world, "vehicles_in_range")
    if seen is not None:
        ref = reference_world(scenario, speed=speed, aggressive=aggressive)
        more = reference_world(scenario, speed=speed, traffic=TRAFFIC_PROBE, aggressive=aggressive)
        n, n_more = finite_value(ref, "vehicles_in_range"), finite_value(more, "vehicles_in_range")
        if n is not None and n_more is not None and n_more > n and seen > n * (1 + 2 * TOLERANCE):
            traffic = max(0, round((seen - n) * TRAFFIC_PROBE / (n_more - n)))
    return _perturbations(speed, traffic, aggressive)
