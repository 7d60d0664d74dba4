"""Deployment perturbations of the driving scenario, written ``NAME:FACTOR@TIME``."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Literal

from save_odd.io.numbers import Limits
from save_odd.io.perturbation import PerturbationRecord

__all__ = [
    "DEFAULT_PERTURBATIONS",
    "MAX_EXTRA_VEHICLES",
    "PERTURBATION_HELP",
    "DrivingPerturbation",
    "PerturbationKind",
    "parse_perturbation",
    "perturbation_problem",
]

PerturbationKind = Literal["traffic", "faster", "aggressive", "noise"]

MAX_EXTRA_VEHICLES = 30
"""Most vehicles the ``traffic`` perturbation adds to a scene."""

DEFAULT_PERTURBATIONS: tuple[str, ...] = ("traffic:6@10", "faster:1.2@10", "aggressive:0.5@10")
"""Used when neither the deployment file nor the command line names any: from 10 s on, six more
vehicles crowd the ego's surroundings, the other vehicles want 20 % more speed and half of them
drive aggressively (the design-time traffic was sparser, slower and calmer)."""

PERTURBATION_HELP: dict[PerturbationKind, str] = {
    "traffic": "FACTOR more vehicles (a whole number, 1 to 30) are placed within the ego's "
    "perception range, in every scene",
    "faster": "the other vehicles' desired speed (and the road's speed limit) are multiplied by "
    "FACTOR (1 < FACTOR <= 1.5; highway-env caps speeds at 40 m/s)",
    "aggressive": "a FACTOR fraction (0 < FACTOR <= 1) of the other vehicles drive aggressively: "
    "IDM time gap 0.3 s and 1 m jam gap, acceleration 5 m/s², MOBIL politeness 0, no lane-change "
    "threshold, and they cut in imposing up to 9 m/s² of braking",
    "noise": "the ego perceives headway and time to collision with multiplicative noise "
    "exp(FACTOR x N(0, 1)) and misses each vehicle in range with probability FACTOR / 2 "
    "(0 < FACTOR <= 1)",
}
"""What each perturbation does, from its time on (and in every new scene after it)."""

_FACTOR: Mapping[str, Limits] = {  # every PerturbationKind, in its order
    "traffic": Limits(
        ge=1,
        le=MAX_EXTRA_VEHICLES,
        integer=True,
        words=f"a vehicle count, a whole number 1 to {MAX_EXTRA_VEHICLES}",
    ),
    "faster": Limits(gt=1, le=1.5, words="> 1 (and at most 1.5)"),
    "aggressive": Limits(gt=0, le=1, words="a fraction, > 0 and <= 1"),
    "noise": Limits(gt=0, le=1, words="> 0 (and at most 1)"),
}


@dataclass(frozen=True)
class DrivingPerturbation(PerturbationRecord):
    """A driving perturbation (:class:`~save_odd.io.perturbation.PerturbationRecord`).

    ``name`` is one of ``traffic``, ``faster``, ``aggressive``, ``noise``
    (:data:`PERTURBATION_HELP`); ``factor`` the vehicles added, the speed factor, the fraction
    of aggressive drivers or the noise level.

    Examples:
        >>> parse_perturbation("faster:1.3@20")
        DrivingPerturbation(name='faster', factor=1.3, at_s=20.0)
        >>> parse_perturbation("traffic:6@0").spec()
        'traffic:6@0'
        >>> perturbation_problem("faster", 3, 0)
        'faster: factor must be > 1 (and at most 1.5), got 3'
    """

    name: PerturbationKind

    FACTORS: ClassVar[Mapping[str, Limits]] = _FACTOR
    EXAMPLE: ClassVar[str] = "faster:1.3@20"


parse_perturbation = DrivingPerturbation.parse
"""``name:factor@time`` as a driving perturbation, e.g. ``faster:1.3@20`` (ScenarioError: not
of that form, or against a perturbation's rule)."""
perturbation_problem = DrivingPerturbation.problem
"""What is wrong with a driving perturbation, or None (one rule for files and the command line)."""
