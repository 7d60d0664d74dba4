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

from save_odd.domain.twin import RegimeReferences, finite_value, world_means
from save_odd.driving.controller import DrivingDesign
from save_odd.driving.perturbations import DrivingPerturbation
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.simulator import DrivingSim
from save_odd.driving.world import WORLD_QUANTITIES

__all__ = [
    "MAX_SPEED_FACTOR",
    "REFERENCE_EPISODES",
    "REFERENCE_STEPS",
    "TOLERANCE",
    "TRAFFIC_PROBE",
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


def _faster(speed: float) -> float | None:
    """The ``faster`` factor of a speed ratio: at most :data:`MAX_SPEED_FACTOR`, none near 1."""
    return min(speed, MAX_SPEED_FACTOR) if speed > 1.0 + TOLERANCE else None


def _run(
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


_REFERENCES = RegimeReferences(
    DrivingPerturbation, ("faster", "traffic", "aggressive"), _faster, _run, tolerance=TOLERANCE
)
"""The twin's knobs: speed (``faster``), count (``traffic``), share (``aggressive``); its
reference means per (scenario as JSON, perturbations), this process."""


def world_perturbations(
    scenario: DrivingScenario, world: Mapping[str, float]
) -> tuple[DrivingPerturbation, ...]:
    """``faster``, ``traffic`` and ``aggressive`` from t = 0 that reproduce ``world``.

    The domain's :meth:`~save_odd.domain.protocol.Domain.world_perturbations` (``world``: means
    of :data:`~save_odd.driving.world.WORLD_QUANTITIES`), in that order, against reference runs
    of the scenario without its perturbations.
    """
    share = finite_value(world, "aggressive_share")
    aggressive = 0.0 if share is None else min(max(share, 0.0), 1.0)
    speed, traffic = 1.0, 0
    ref = _REFERENCES.world(scenario, share=aggressive)
    obs_speed, ref_speed = (
        finite_value(world, "traffic_speed_ms"),
        finite_value(ref, "traffic_speed_ms"),
    )
    if obs_speed is not None and ref_speed is not None and ref_speed > 0:
        speed = min(max(obs_speed / ref_speed, 1.0), MAX_SPEED_FACTOR)
    seen = finite_value(world, "vehicles_in_range")
    if seen is not None:
        ref = _REFERENCES.world(scenario, speed=speed, share=aggressive)
        more = _REFERENCES.world(scenario, speed=speed, count=TRAFFIC_PROBE, share=aggressive)
        n, n_more = finite_value(ref, "vehicles_in_range"), finite_value(more, "vehicles_in_range")
        if n is not None and n_more is not None and n_more > n and seen > n * (1 + 2 * TOLERANCE):
            traffic = max(0, round((seen - n) * TRAFFIC_PROBE / (n_more - n)))
    return _REFERENCES.perturbations(speed, traffic, aggressive)
