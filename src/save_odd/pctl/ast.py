"""The abstract syntax of the PCTL fragment SAVE-ODD checks: state formulas, path formulas, P."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Literal, TypeAlias

from save_odd.errors import FormulaError

__all__ = [
    "And",
    "BoolConst",
    "BoundOp",
    "Eventually",
    "Globally",
    "Label",
    "Next",
    "Not",
    "Or",
    "PathFormula",
    "Property",
    "StateFormula",
    "Until",
    "format_state",
    "labels_in",
    "state_nodes",
    "write_state",
]

BoundOp: TypeAlias = Literal["<", "<=", ">", ">="]
"""A comparison of a probability bound; ``None`` on a :class:`Property` means ``P=?``."""


@dataclass(frozen=True, slots=True)
class BoolConst:
    """The constant ``true`` or ``false``."""

    value: bool


@dataclass(frozen=True, slots=True)
class Label:
    """An atomic proposition: a label of the model (failure, situation id, attribute predicate)."""

    name: str


@dataclass(frozen=True, slots=True)
class Not:
    """Negation ``!φ``."""

    arg: StateFormula


@dataclass(frozen=True, slots=True)
class And:
    """Conjunction ``φ1 & φ2``."""

    left: StateFormula
    right: StateFormula


@dataclass(frozen=True, slots=True)
class Or:
    """Disjunction ``φ1 | φ2``."""

    left: StateFormula
    right: StateFormula


StateFormula: TypeAlias = BoolConst | Label | Not | And | Or


@dataclass(frozen=True, slots=True)
class Next:
    """``X φ``: φ holds in the next state."""

    arg: StateFormula


@dataclass(frozen=True, slots=True)
class Eventually:
    """``F<=k φ`` (``bound`` = k steps, state at step 0 counts) or ``F φ`` (``bound`` None)."""

    arg: StateFormula
    bound: int | None = None


@dataclass(frozen=True, slots=True)
class Globally:
    """``G<=k φ`` (φ holds at steps 0..k) or ``G φ`` (``bound`` None)."""

    arg: StateFormula
    bound: int | None = None


@dataclass(frozen=True, slots=True)
class Until:
    """``φ1 U<=k φ2`` or ``φ1 U φ2`` (``bound`` None)."""

    left: StateFormula
    right: StateFormula
    bound: int | None = None


PathFormula: TypeAlias = Next | Eventually | Globally | Until


def _format_bound(bound: int | None) -> str:
    return "" if bound is None else f"<={bound}"


def _precedence(formula: StateFormula) -> int:
    if isinstance(formula, Or):
        return 1
    if isinstance(formula, And):
        return 2
    if isinstance(formula, Not):
        return 3
    return 4


def format_state(formula: StateFormula) -> str:
    """Write a state formula in PRISM syntax, with the fewest parentheses that keep its meaning.

    Args:
        formula: The formula (any depth: it is written without recursion).

    Returns:
        The text, e.g. ``!"f1" & ("f2" | "out_of_odd")``.
    """
    return write_state(formula, lambda name: '"' + name + '"')


def write_state(
    formula: StateFormula, label: Callable[[str], str], *, parenthesise: bool = False
) -> str:
    """Write a state formula with labels written by ``label``, iteratively (any depth).

    Args:
        formula: The formula.
        label: A label's text from its name (e.g. quoted, or renamed for Storm).
        parenthesise: Put every operand in parentheses (``!("a")``, ``("a") | ("b")``); by
            default only those that need them.

    Returns:
        The text.

    Example:
        >>> write_state(Or(Label("a"), Not(Label("b"))), str.upper, parenthesise=True)
        '(A) | (!(B))'
    """
    out: list[str] = []
    stack: list[tuple[StateFormula | str, int]] = [(formula, 0)]
    while stack:
        item, minimum = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        wrap = minimum > 0 if parenthesise else _precedence(item) < minimum
        if wrap:
            out.append("(")
            stack.append((")", 0))
        if isinstance(item, BoolConst):
            out.append("true" if item.value else "false")
        elif isinstance(item, Label):
            out.append(label(item.name))
        elif isinstance(item, Not):
            out.append("!")
            stack.append((item.arg, 5 if parenthesise else 3))
        elif isinstance(item, And):
            stack += [(item.right, 3), (" & ", 0), (item.left, 2)]
        else:
            stack += [(item.right, 2), (" | ", 0), (item.left, 1)]
    return "".join(out)


def state_nodes(formula: StateFormula | PathFormula | Property) -> Iterator[StateFormula]:
    """Every state sub-formula of a formula, iteratively (parents before children).

    Args:
        formula: A state formula, path formula or property.

    Yields:
        The state formulas it contains, itself first when it is one.
    """
    if isinstance(formula, Property):
        formula = formula.path
    stack: list[StateFormula]
    if isinstance(formula, Next | Eventually | Globally):
        stack = [formula.arg]
    elif isinstance(formula, Until):
        stack = [formula.right, formula.left]
    else:
        stack = [formula]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, Not):
            stack.append(node.arg)
        elif isinstance(node, And | Or):
            stack += [node.right, node.left]


def _format_path(path: PathFormula) -> str:
    def operand(child: StateFormula) -> str:
        text = format_state(child)
        return f"({text})" if _precedence(child) < 3 else text

    if isinstance(path, Next):
        return f"X {operand(path.arg)}"
    if isinstance(path, Eventually):
        return f"F{_format_bound(path.bound)} {operand(path.arg)}"
    if isinstance(path, Globally):
        return f"G{_format_bound(path.bound)} {operand(path.arg)}"
    return f"{operand(path.left)} U{_format_bound(path.bound)} {operand(path.right)}"


def labels_in(formula: StateFormula | PathFormula | Property) -> frozenset[str]:
    """Return the label names a formula mentions.

    Args:
        formula: A state formula, path formula or property (any depth).

    Returns:
        The set of label names.
    """
    return frozenset(node.name for node in state_nodes(formula) if isinstance(node, Label))


@dataclass(frozen=True, slots=True)
class Property:
    """A probability query ``P op b [ path ]``; ``op`` and ``bound`` are None for ``P=?``.

    Attributes:
        path: The path formula.
        op: The comparison, or None for a query without a bound.
        bound: The probability bound in [0, 1], or None.
        text: The source text it was parsed from (empty when built in code).
    """

    path: PathFormula
    op: BoundOp | None = None
    bound: float | None = None
    text: str = ""

    def __post_init__(self) -> None:
        if (self.op is None) != (self.bound is None):
            raise FormulaError("op and bound must be given together")
        if self.bound is not None and not (0.0 <= self.bound <= 1.0 and math.isfinite(self.bound)):
            raise FormulaError(f"probability bound {self.bound} is not in [0, 1]")

    @property
    def is_upper(self) -> bool:
        """Whether the bound is an upper bound (``<`` or ``<=``)."""
        return self.op in ("<", "<=")

    @property
    def is_bounded_path(self) -> bool:
        """Whether the path formula has a step bound (``X`` counts as bounded)."""
        return isinstance(self.path, Next) or self.path.bound is not None

    def with_bound(self, op: BoundOp | None, bound: float | None) -> Property:
        """Return this property with another bound (None, None for ``P=?``)."""
        return replace(self, op=op, bound=bound)

    def query(self) -> str:
        """Return the ``P=? [ ... ]`` form of this property (PRISM syntax)."""
        return f"P=? [ {_format_path(self.path)} ]"

    def __str__(self) -> str:
        head = "P=?" if self.op is None else f"P{self.op}{self.bound!r}"
        return f"{head} [ {_format_path(self.path)} ]"
