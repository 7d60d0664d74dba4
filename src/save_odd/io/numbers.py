"""Finite, bounded numbers: one check for command-line options and for fields of YAML files."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

from save_odd.errors import OptionError

__all__ = ["MAX_SEED", "SEED", "Limits", "check_option"]

MAX_SEED = 2**63 - 1
"""Largest seed accepted anywhere (seeds are whole numbers in ``[0, MAX_SEED]``)."""

N = TypeVar("N", int, float)


def _fmt(x: float) -> str:
    if isinstance(x, int):
        return str(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else f"{x:g}"


def _end(
    open_mark: str, open_bound: float | None, closed_mark: str, closed_bound: float | None
) -> tuple[str, float] | None:
    """One end of an interval: its bracket and bound, the strict bound first, None if neither."""
    if open_bound is not None:
        return open_mark, open_bound
    if closed_bound is not None:
        return closed_mark, closed_bound
    return None


@dataclass(frozen=True)
class Limits:
    """What a number must be: finite, optionally whole, and within bounds.

    Call it on a value (a pydantic ``AfterValidator``; raises ``ValueError``) or use
    :meth:`check` / :func:`check_option` (raises :class:`SaveOddError` naming the option).

    Attributes:
        gt: Exclusive lower bound.
        ge: Inclusive lower bound.
        lt: Exclusive upper bound.
        le: Inclusive upper bound.
        integer: The value must be a whole number.
        words: The rule in words, instead of the one made from the bounds.

    Example:
        >>> Limits(gt=0).problem(float("inf"))
        'must be a finite number greater than 0, got inf'
        >>> Limits(ge=0, integer=True).problem(-1)
        'must be a whole number at least 0, got -1'
        >>> Limits(gt=0, le=1).problem(0.5) is None
        True
    """

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    integer: bool = False
    words: str | None = None

    def describe(self) -> str:
        """The rule in words, e.g. ``a finite number in (0, 1]``."""
        if self.words is not None:
            return self.words
        kind = "a whole number" if self.integer else "a finite number"
        low = _end("(", self.gt, "[", self.ge)
        high = _end(")", self.lt, "]", self.le)
        if low is not None and high is not None:
            return f"{kind} in {low[0]}{_fmt(low[1])}, {_fmt(high[1])}{high[0]}"
        if low is not None:
            return f"{kind} {'greater than' if low[0] == '(' else 'at least'} {_fmt(low[1])}"
        if high is not None:
            return f"{kind} {'less than' if high[0] == ')' else 'at most'} {_fmt(high[1])}"
        return kind

    def problem(self, value: float) -> str | None:
        """What is wrong with ``value`` (``must be ..., got ...``), or None if it is fine."""
        x: float = value if isinstance(value, int) else float(value)  # big ints stay exact
        ok = isinstance(x, int) or math.isfinite(x)
        ok = ok and (not self.integer or isinstance(x, int) or x.is_integer())
        ok = ok and (self.gt is None or x > self.gt)
        ok = ok and (self.ge is None or x >= self.ge)
        ok = ok and (self.lt is None or x < self.lt)
        ok = ok and (self.le is None or x <= self.le)
        if ok:
            return None
        shown = _fmt(x) if isinstance(x, int) or math.isfinite(x) else str(x)
        if len(shown) > 24:
            shown = f"a {len(shown.lstrip('-'))}-digit number"
        return f"must be {self.describe()}, got {shown}"

    def __call__(self, value: N) -> N:
        """Return ``value`` if it is fine (pydantic ``AfterValidator``).

        Raises:
            ValueError: It is not.
        """
        problem = self.problem(value)
        if problem is not None:
            raise ValueError(problem)
        return value

    def check(self, value: N, name: str) -> N:
        """Return ``value`` if it is fine.

        Args:
            value: The number.
            name: How the user wrote the option or field, e.g. ``--alpha``.

        Raises:
            SaveOddError: It is not (one line naming ``name``).
        """
        problem = self.problem(value)
        if problem is not None:
            raise OptionError(f"{name} {problem}")
        return value


def check_option(
    value: N,
    name: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    integer: bool = False,
) -> N:
    """Check one option: ``check_option(alpha, "--alpha", gt=0)``.

    Raises:
        SaveOddError: ``value`` is not finite, not whole (with ``integer``) or out of bounds.

    Example:
        >>> check_option(2.0, "--step", gt=0)
        2.0
    """
    return Limits(gt=gt, ge=ge, lt=lt, le=le, integer=integer).check(value, name)


SEED = Limits(ge=0, le=MAX_SEED, integer=True)
"""A seed: a whole number in ``[0, MAX_SEED]`` (``--seed`` options and ``seed:`` fields)."""
