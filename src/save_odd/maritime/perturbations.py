"""Out-of-ODD perturbations of a maritime scenario, written ``name:factor@time`` on the CLI."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, cast, get_args

from save_odd.errors import ScenarioError

__all__ = ["PERTURBATION_HELP", "Perturbation", "PerturbationKind", "parse_perturbation"]

PerturbationKind = Literal["speedup", "decelerate", "crowd", "oversize", "reckless"]

PERTURBATION_HELP: dict[PerturbationKind, str] = {
    "speedup": "every crewed vessel's speed and maximum speed are multiplied by FACTOR",
    "decelerate": "the crewed vessel nearest ahead of the MASS drops at once to FACTOR x its speed",
    "crowd": "FACTOR vessels of each type are put inside the MASS's perception range",
    "oversize": "every crewed vessel's length is multiplied by FACTOR",
    "reckless": "a FACTOR fraction (0 < FACTOR <= 1) of each type's crewed vessels ignores "
    "COLREGs: they neither give way nor take avoiding action, and keep course and speed",
}
"""What each perturbation does, from its time on (and after every scene reset)."""

_SPEC = re.compile(r"^\s*([a-z]+)\s*:\s*([0-9.eE+-]+)\s*@\s*([0-9.eE+-]+)\s*s?\s*$")


@dataclass(frozen=True)
class Perturbation:
    """One perturbation: what changes, by how much, and from which simulated time.

    Attributes:
        name: One of ``speedup``, ``decelerate``, ``crowd``, ``oversize``, ``reckless``.
        factor: Speed or size multiplier (``speedup``, ``decelerate``, ``oversize``), number of
            vessels per type (``crowd``) or fraction of vessels ignoring COLREGs (``reckless``).
        at_s: Simulated time from which it applies, seconds.
    """

    name: PerturbationKind
    factor: float
    at_s: float

    def __post_init__(self) -> None:
        if self.name not in get_args(PerturbationKind):
            known = ", ".join(get_args(PerturbationKind))
            raise ScenarioError(f"unknown perturbation {self.name!r} (known: {known})")
        if not self.factor > 0 or self.factor != self.factor:
            raise ScenarioError(f"perturbation {self.name}: factor must be > 0, got {self.factor}")
        if self.name == "crowd" and self.factor != int(self.factor):
            raise ScenarioError(f"perturbation crowd: factor is a vessel count, got {self.factor}")
        if self.name == "reckless" and self.factor > 1.0:
            raise ScenarioError(
                f"perturbation reckless: factor is a fraction <= 1, got {self.factor}"
            )
        if self.name == "decelerate" and self.factor >= 1.0:
            raise ScenarioError(f"perturbation decelerate: factor must be < 1, got {self.factor}")
        if not self.at_s >= 0:
            raise ScenarioError(f"perturbation {self.name}: time must be >= 0, got {self.at_s}")

    def spec(self) -> str:
        """The ``name:factor@time`` form that :func:`parse_perturbation` reads back."""
        return f"{self.name}:{self.factor:g}@{self.at_s:g}"


def parse_perturbation(text: str) -> Perturbation:
    """Parse ``name:factor@time``, e.g. ``speedup:1.5@300``.

    Args:
        text: The specification; time in seconds of simulated time (an ``s`` suffix is allowed).

    Returns:
        The perturbation.

    Raises:
        ScenarioError: The text is not of that form or names an unknown perturbation.

    Examples:
        >>> parse_perturbation("speedup:1.5@300")
        Perturbation(name='speedup', factor=1.5, at_s=300.0)
        >>> parse_perturbation("crowd:14@0").spec()
        'crowd:14@0'
    """
    m = _SPEC.match(text)
    if m is None:
        raise ScenarioError(
            f"perturbation {text!r}: expected NAME:FACTOR@TIME, e.g. speedup:1.5@300"
        )
    name, factor, at = m.groups()
    try:
        f, t = float(factor), float(at)
    except ValueError:
        raise ScenarioError(f"perturbation {text!r}: factor and time must be numbers") from None
    if name not in get_args(PerturbationKind):
        known = ", ".join(get_args(PerturbationKind))
        raise ScenarioError(f"perturbation {text!r}: unknown name {name!r} (known: {known})")
    return Perturbation(name=cast(PerturbationKind, name), factor=f, at_s=t)
