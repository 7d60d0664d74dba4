"""The maritime twin hook: the perturbations that set the simulator to an observed world.

The runtime Monitor averages :data:`~save_odd.maritime.world.WORLD_QUANTITIES` over what the
fleet saw; :func:`world_perturbations` turns those means into ``speedup``, ``crowd`` and
``reckless`` perturbations from t = 0, so that a candidate controller can be simulated in the
world the fleet is in (issue 23's calibrated twin). Each factor is estimated against a
*reference*: the scenario's own simulator, run without perturbations (and once with a known
crowd), measured the same way. The references are simulated once per scenario and process
(seeded by the scenario's seed, so the same inputs give the same perturbations).

Estimators, each from one quantity (a quantity missing or NaN: no perturbation for it):

* ``speedup``: observed over reference mean speed of the vessels in range, per type where both
  are known (``speed_a_kn``, ``speed_b_kn``, averaged), else overall (``target_speed_kn``).
* ``crowd``: the extra vessels in range over the reference, divided by the extra vessels in
  range that ``crowd:6`` brings in the reference run at the estimated speed-up (crowd vessels
  of faster traffic leave the range sooner), times 6, rounded.
* ``reckless``: one minus the observed share of give-way vessels that give way.

What it cannot see: a ``decelerate`` event (once, not a regime) and ``oversize``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from save_odd.domain.twin import RegimeReferences, finite_value, world_means
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.perturbations import MAX_FACTOR, Perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MaritimeSim
from save_odd.maritime.world import WORLD_QUANTITIES

__all__ = [
    "CROWD_PROBE",
    "ITERATIONS",
    "REFERENCE_EPISODES",
    "TOLERANCE",
    "world_perturbations",
]

REFERENCE_EPISODES = 32
"""Episodes of each reference run (each runs the scenario's whole horizon)."""
CROWD_PROBE = 6
"""The ``crowd`` step of the reference run that measures how many extra vessels in range one
more crowd vessel per type brings."""
TOLERANCE = 0.1
"""A speed factor within this of 1, vessels in range within this share of the reference, or a
non-complying share below it, is no perturbation (the reference runs' own sampling error is
about 5 %)."""
ITERATIONS = 1
"""Corrections of speed and crowd against the reference (each up to three reference runs)."""
_REFERENCE_DESIGN = ControllerDesign(1.0, 1.0, 1.0)
"""The controller of the reference runs (the domain's default design)."""


def _run(scenario: Scenario, perturbations: tuple[Perturbation, ...]) -> dict[str, float]:
    sim = MaritimeSim(
        scenario,
        _REFERENCE_DESIGN,
        REFERENCE_EPISODES,
        scenario.seed,
        perturbations=perturbations,
    )
    return world_means((sim.step().world for _ in range(scenario.steps)), WORLD_QUANTITIES)


def _speedup(speed: float) -> float | None:
    """The ``speedup`` factor of a speed ratio: within (0, :data:`MAX_FACTOR`], none near 1."""
    return min(max(speed, 0.01), MAX_FACTOR) if abs(speed - 1.0) > TOLERANCE else None


_REFERENCES = RegimeReferences(
    Perturbation, ("speedup", "crowd", "reckless"), _speedup, _run, tolerance=TOLERANCE
)
"""The twin's knobs: speed (``speedup``), count (``crowd``), share (``reckless``); its reference
means per (scenario as JSON, perturbations), this process."""


def _speed_ratio(world: Mapping[str, float], ref: Mapping[str, float]) -> float | None:
    """Observed over reference speed: per type where both are known, else overall."""
    ratios = []
    for name in ("speed_a_kn", "speed_b_kn"):
        obs, base = finite_value(world, name), finite_value(ref, name)
        if obs is not None and base is not None and base > 0:
            ratios.append(obs / base)
    if not ratios:
        obs, base = finite_value(world, "target_speed_kn"), finite_value(ref, "target_speed_kn")
        if obs is None or base is None or base <= 0:
            return None
        ratios.append(obs / base)
    return float(np.mean(ratios))


def world_perturbations(scenario: Scenario, world: Mapping[str, float]) -> tuple[Perturbation, ...]:
    """``speedup``, ``crowd`` and ``reckless`` from t = 0 that reproduce ``world``.

    The share of non-complying give-way vessels gives ``reckless`` directly. Speed and crowd
    interact (a crowd slows traffic through more give-way manoeuvres; faster crowd vessels
    leave the range sooner), so they are found by two corrections against reference runs: the
    speed factor by the ratio of observed to reference speeds, the crowd from the extra vessels
    in range over what :data:`CROWD_PROBE` more vessels per type bring (with :data:`ITERATIONS`
    one, at most four reference runs of :data:`REFERENCE_EPISODES` episodes over the horizon,
    each cached).

    The domain's :meth:`~save_odd.domain.protocol.Domain.world_perturbations` (``world``: means
    of :data:`~save_odd.maritime.world.WORLD_QUANTITIES`), in the order speedup, crowd, reckless.
    """
    complied = finite_value(world, "giveway_complied")
    reckless = 0.0 if complied is None else min(max(1.0 - complied, 0.0), 1.0)
    seen = finite_value(world, "targets_in_range")
    speed, crowd = 1.0, 0
    ref = _REFERENCES.world(scenario, share=reckless)
    ratio = _speed_ratio(world, ref)
    if ratio is not None:
        speed = ratio
    for _ in range(ITERATIONS):
        ref = _REFERENCES.world(scenario, speed=speed, count=crowd, share=reckless)
        if seen is not None:
            n = finite_value(ref, "targets_in_range")
            more = _REFERENCES.world(
                scenario, speed=speed, count=crowd + CROWD_PROBE, share=reckless
            )
            n_more = finite_value(more, "targets_in_range")
            if n is not None and n_more is not None and n_more > n and seen > n * (1 + TOLERANCE):
                crowd = max(0, round(crowd + (seen - n) * CROWD_PROBE / (n_more - n)))
                ref = _REFERENCES.world(scenario, speed=speed, count=crowd, share=reckless)
        ratio = _speed_ratio(world, ref)
        if ratio is not None:
            speed *= ratio
    return _REFERENCES.perturbations(speed, crowd, reckless)
