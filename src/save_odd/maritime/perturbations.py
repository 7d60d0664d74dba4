"""Out-of-ODD perturbations of a maritime scenario, written ``name:factor@time`` on the CLI."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Literal

from save_odd.io.numbers import Limits
from save_odd.io.perturbation import PerturbationRecord

__all__ = [
    "DEFAULT_PERTURBATIONS",
    "MAX_CROWD",
    "MAX_FACTOR",
    "PERTURBATION_HELP",
    "Perturbation",
    "PerturbationKind",
    "parse_perturbation",
    "perturbation_problem",
]

DEFAULT_PERTURBATIONS: tuple[str, ...] = ("reckless:1@150", "speedup:2@150", "crowd:6@150")
"""The out-of-ODD perturbations used when neither the scenario nor the CLI gives one: from
150 s on, the crewed vessels ignore COLREGs (they neither give way nor take avoiding action),
go twice as fast, and 6 more vessels of each type join the MASS's surroundings (placed again
after every reset); the design-time models assumed sparser, COLREGs-compliant traffic at its
usual speed."""

PerturbationKind = Literal["speedup", "decelerate", "crowd", "oversize", "reckless"]

MAX_FACTOR = 100.0
"""Largest ``speedup`` and ``oversize`` factor."""

MAX_CROWD = 64
"""Most ``crowd`` vessels per type (the most a scenario's vessel type may have)."""

PERTURBATION_HELP: dict[PerturbationKind, str] = {
    "speedup": "every crewed vessel's speed and maximum speed are multiplied by FACTOR "
    "(0 < FACTOR <= 100)",
    "decelerate": "the crewed vessel nearest ahead of the MASS drops at once to FACTOR x its speed "
    "(0 < FACTOR < 1)",
    "crowd": "FACTOR vessels of each type (a whole number, 1 to 64) are put inside the MASS's "
    "perception range",
    "oversize": "every crewed vessel's length is multiplied by FACTOR (0 < FACTOR <= 100)",
    "reckless": "a FACTOR fraction (0 < FACTOR <= 1) of each type's crewed vessels ignores "
    "COLREGs: they neither give way nor take avoiding action, and keep course and speed",
}
"""What each perturbation does, from its time on (and after every scene reset)."""

_FACTOR: Mapping[str, Limits] = {  # every PerturbationKind, in its order
    "speedup": Limits(gt=0, le=MAX_FACTOR, words=f"> 0 (and at most {MAX_FACTOR:g})"),
    "decelerate": Limits(gt=0, lt=1, words="< 1 (and > 0)"),
    "crowd": Limits(
        ge=1, le=MAX_CROWD, integer=True, words=f"a vessel count, a whole number 1 to {MAX_CROWD}"
    ),
    "oversize": Limits(gt=0, le=MAX_FACTOR, words=f"> 0 (and at most {MAX_FACTOR:g})"),
    "reckless": Limits(gt=0, le=1, words="a fraction, > 0 and <= 1"),
}


@dataclass(frozen=True)
class Perturbation(PerturbationRecord):
    """A maritime perturbation (:class:`~save_odd.io.perturbation.PerturbationRecord`).

    ``name`` is one of ``speedup``, ``decelerate``, ``crowd``, ``oversize``, ``reckless``;
    ``factor`` a speed or size multiplier (``speedup``, ``decelerate``, ``oversize``), a number
    of vessels per type (``crowd``) or the fraction of vessels ignoring COLREGs (``reckless``).
    The text's time is seconds of simulated time (an ``s`` suffix is allowed).

    Examples:
        >>> parse_perturbation("speedup:1.5@300")
        Perturbation(name='speedup', factor=1.5, at_s=300.0)
        >>> parse_perturbation("crowd:14@0").spec()
        'crowd:14@0'
        >>> perturbation_problem("speedup", float("inf"), 0)
        'speedup: factor must be > 0 (and at most 100), got inf'
    """

    name: PerturbationKind

    FACTORS: ClassVar[Mapping[str, Limits]] = _FACTOR
    EXAMPLE: ClassVar[str] = "speedup:1.5@300"


parse_perturbation = Perturbation.parse
"""``name:factor@time`` as a maritime perturbation, e.g. ``speedup:1.5@300`` (ScenarioError:
not of that form, or an unknown or out-of-range perturbation)."""
perturbation_problem = Perturbation.problem
"""What is wrong with a maritime perturbation, or None: one rule for ``--perturb`` and scenario
files (e.g. ``crowd: factor must be a vessel count, a whole number 1 to 64, got 100``)."""
