"""The ``NAME:FACTOR@TIME`` text of a perturbation: one grammar and one rule for every domain."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Self

from save_odd.errors import ScenarioError
from save_odd.io.numbers import Limits

__all__ = ["PerturbationRecord", "perturbation_problem", "read_perturbation_text"]

_SPEC = re.compile(r"^\s*([a-z]+)\s*:\s*([0-9.eE+-]+)\s*@\s*([0-9.eE+-]+)\s*s?\s*$")
_TIME = Limits(ge=0)


def perturbation_problem(
    name: str, factor: float, at_s: float, factors: Mapping[str, Limits]
) -> str | None:
    """What is wrong with a perturbation, or None (one rule for files and the command line).

    Args:
        name: The perturbation's name.
        factor: Its factor.
        at_s: Its start time, seconds (>= 0).
        factors: Every known name's rule for its factor, in the order an error lists them.

    Examples:
        >>> perturbation_problem("faster", 3, 0, {"faster": Limits(gt=1, le=2)})
        'faster: factor must be a finite number in (1, 2], got 3'
        >>> perturbation_problem("slower", 3, 0, {"faster": Limits(gt=1)})
        "unknown name 'slower' (known: faster)"
    """
    rule = factors.get(name)
    if rule is None:
        return f"unknown name {name!r} (known: {', '.join(factors)})"
    problem = rule.problem(factor)
    if problem is not None:
        return f"{name}: factor {problem}"
    problem = _TIME.problem(at_s)
    if problem is not None:
        return f"{name}: time {problem}"
    return None


def read_perturbation_text(
    text: str, factors: Mapping[str, Limits], example: str
) -> tuple[str, float, float]:
    """``(name, factor, at_s)`` of ``name:factor@time`` (an ``s`` after the time is allowed).

    Raises:
        ScenarioError: One line naming the text: not of that form (``example`` shows it), not
            numbers, or against :func:`perturbation_problem`'s rule.
    """
    m = _SPEC.match(text)
    if m is None:
        raise ScenarioError(f"perturbation {text!r}: expected NAME:FACTOR@TIME, e.g. {example}")
    name, factor, at = m.groups()
    try:
        f, t = float(factor), float(at)
    except ValueError:
        raise ScenarioError(f"perturbation {text!r}: factor and time must be numbers") from None
    problem = perturbation_problem(name, f, t, factors)
    if problem is not None:
        raise ScenarioError(f"perturbation {text!r}: {problem}")
    return name, f, t


@dataclass(frozen=True)
class PerturbationRecord:
    """One perturbation: what changes, by how much, and from which simulated time.

    A domain subclasses it (a frozen dataclass that narrows ``name`` to its kinds) and sets
    :attr:`FACTORS` to its rule, which every instance is checked against when it is made, and
    :attr:`EXAMPLE`; its ``perturbation_problem`` and ``parse_perturbation`` are then
    :meth:`problem` and :meth:`parse`.

    Attributes:
        name: The perturbation's kind, one of the domain's.
        factor: By how much it changes the world (each kind's own meaning).
        at_s: Simulated time from which it applies, seconds.
    """

    FACTORS: ClassVar[Mapping[str, Limits]] = {}
    """Every known name's rule for its factor (the domain's)."""
    EXAMPLE: ClassVar[str] = ""
    """A valid text of the domain's, shown when a text is not of the form."""

    name: str
    factor: float
    at_s: float = 0.0

    def __post_init__(self) -> None:
        problem = perturbation_problem(self.name, self.factor, self.at_s, self.FACTORS)
        if problem is not None:
            raise ScenarioError(f"perturbation {problem}")

    @classmethod
    def problem(cls, name: str, factor: float, at_s: float) -> str | None:
        """What is wrong with a perturbation of this domain, or None (:attr:`FACTORS`'s rule)."""
        return perturbation_problem(name, factor, at_s, cls.FACTORS)

    @classmethod
    def parse(cls, text: str) -> Self:
        """This domain's perturbation from ``name:factor@time`` (:func:`read_perturbation_text`).

        Raises:
            ScenarioError: The text is not of that form or breaks a perturbation's rule.
        """
        name, factor, at_s = read_perturbation_text(text, cls.FACTORS, cls.EXAMPLE)
        return cls(name=name, factor=factor, at_s=at_s)

    def spec(self) -> str:
        """The ``name:factor@time`` form the domain's ``parse_perturbation`` reads back."""
        return f"{self.name}:{self.factor:g}@{self.at_s:g}"
