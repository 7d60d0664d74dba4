"""Situations (valid tuples of attribute values) and out-of-ODD verdicts."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["OutOfOdd", "Situation", "situation_name"]


def situation_name(attributes: tuple[str, ...], values: tuple[str, ...]) -> str:
    """The canonical name of a situation, e.g. ``density_a=low,density_b=none,ttc=short``."""
    return ",".join(f"{a}={v}" for a, v in zip(attributes, values, strict=True))


@dataclass(frozen=True)
class Situation:
    """One cell of the Situation Coverage Grid.

    Attributes:
        id: ``s1`` .. ``sN`` in grid order.
        index: 0-based position in the grid (and state index in an augmented SCG).
        attributes: the ODD's attribute names, as declared.
        values: this situation's value of each attribute.
    """

    id: str
    index: int
    attributes: tuple[str, ...]
    values: tuple[str, ...]

    @property
    def name(self) -> str:
        """``attr=value`` pairs joined by commas."""
        return situation_name(self.attributes, self.values)

    def value(self, attribute: str) -> str:
        """This situation's value of ``attribute``."""
        return self.values[self.attributes.index(attribute)]

    def as_dict(self) -> dict[str, str]:
        """Attribute -> value mapping."""
        return dict(zip(self.attributes, self.values, strict=True))


@dataclass(frozen=True)
class OutOfOdd:
    """An observation that falls outside the ODD, naming the attribute and value to blame.

    Attributes:
        attribute: the attribute or observation that fell outside (or ``"*"`` for a whole
            combination that the ODD excludes).
        value: the offending value as observed.
        reason: a sentence saying what is wrong.
    """

    attribute: str
    value: object
    reason: str

    def __bool__(self) -> bool:  # an OutOfOdd is never a situation: ``if odd.classify(o):``
        return False
