"""PCTL over a model's states: state formulas as boolean masks, path formulas as untils."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from save_odd.errors import UnknownLabelError
from save_odd.pctl.ast import (
    And,
    BoolConst,
    Eventually,
    Globally,
    Label,
    Not,
    Or,
    PathFormula,
    Property,
    StateFormula,
    Until,
)

__all__ = ["LabelledModel", "UntilForm", "state_mask", "until_form", "until_masks"]


@runtime_checkable
class LabelledModel(Protocol):
    """Anything with ``n_states`` and ``label(name)`` (e.g. :class:`save_odd.scg.AugmentedSCG`)."""

    @property
    def n_states(self) -> int:
        """The number of states."""
        ...

    def label(self, name: str) -> NDArray[np.bool_]:
        """The states carrying label ``name``; raises :class:`UnknownLabelError` if unknown."""
        ...


def _lookup(model: LabelledModel | Mapping[str, NDArray[np.bool_]], name: str) -> NDArray[np.bool_]:
    if isinstance(model, Mapping):
        if name not in model:
            known = ", ".join(sorted(model))
            raise UnknownLabelError(f"unknown label {name!r}; known labels: {known}")
        return np.asarray(model[name], dtype=bool)
    return np.asarray(model.label(name), dtype=bool)


def _size(model: LabelledModel | Mapping[str, NDArray[np.bool_]]) -> int:
    if isinstance(model, Mapping):
        for mask in model.values():
            return int(np.asarray(mask).shape[0])
        raise UnknownLabelError("the model has no labels")
    return int(model.n_states)


def state_mask(
    formula: StateFormula, model: LabelledModel | Mapping[str, NDArray[np.bool_]]
) -> NDArray[np.bool_]:
    """Return the states satisfying a state formula.

    Args:
        formula: The state formula.
        model: A labelled model, or a mapping from label name to boolean mask.

    Returns:
        A boolean vector over the model's states (a fresh array).

    Raises:
        UnknownLabelError: The formula names a label the model lacks (named, with the known ones).

    Example:
        >>> from save_odd.pctl.parser import parse_state_formula
        >>> labels = {"f1": np.array([False, True]), "a": np.array([True, True])}
        >>> state_mask(parse_state_formula('"a" & !"f1"'), labels).tolist()
        [True, False]
    """
    # Post-order with an explicit stack, so that any depth (a 50,000-term chain) evaluates.
    masks: list[NDArray[np.bool_]] = []
    stack: list[tuple[StateFormula, bool]] = [(formula, False)]
    while stack:
        node, ready = stack.pop()
        if isinstance(node, Label):
            masks.append(_lookup(model, node.name).copy())
        elif isinstance(node, BoolConst):
            masks.append(np.full(_size(model), node.value, dtype=bool))
        elif not ready:
            stack.append((node, True))
            if isinstance(node, Not):
                stack.append((node.arg, False))
            elif isinstance(node, And | Or):
                stack += [(node.right, False), (node.left, False)]
            else:  # pragma: no cover - the AST has no other state formulas
                raise TypeError(f"not a state formula: {node!r}")
        elif isinstance(node, Not):
            np.logical_not(masks[-1], out=masks[-1])
        else:
            right = masks.pop()
            if isinstance(node, And):
                masks[-1] &= right
            else:
                masks[-1] |= right
    return masks[0]


@dataclass(frozen=True)
class UntilForm:
    """A path formula read as ``left U<=bound right``, its value maybe to be complemented.

    The one decomposition every engine and exporter uses (native, robust, Storm, PRISM).

    Attributes:
        left: φ1, or None where the path has no left operand (``F`` and ``G``: φ1 is true).
        right: φ2.
        bound: The step bound k, or None for an unbounded until.
        complement: Whether the path's probability is ``1 - P(left U right)`` (``G``).
    """

    left: StateFormula | None
    right: StateFormula
    bound: int | None
    complement: bool


def _negation(formula: StateFormula) -> StateFormula:
    return formula.arg if isinstance(formula, Not) else Not(formula)


def until_form(path: PathFormula) -> UntilForm:
    """A path formula as an until: ``F φ`` is ``true U φ``, ``G φ`` is ``1 - P(true U !φ)``.

    ``G !φ`` becomes ``true U φ`` (no double negation).

    Args:
        path: The path formula.

    Returns:
        The :class:`UntilForm`.

    Raises:
        TypeError: ``X`` has no until form.

    Example:
        >>> until_form(Globally(Not(Label("f1")), 5))
        UntilForm(left=None, right=Label(name='f1'), bound=5, complement=True)
    """
    if isinstance(path, Eventually):
        return UntilForm(None, path.arg, path.bound, complement=False)
    if isinstance(path, Globally):
        return UntilForm(None, _negation(path.arg), path.bound, complement=True)
    if isinstance(path, Until):
        return UntilForm(path.left, path.right, path.bound, complement=False)
    raise TypeError(f"{path!r} has no until form")


def until_masks(
    prop: Property, model: LabelledModel
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], int | None, bool]:
    """A property's path as ``left U<=steps right``: ``(left, right, steps, complement)``.

    The masks of :func:`until_form`'s operands (``left`` all true for ``F`` and ``G``).
    ``X`` has no until form and raises ``TypeError``.
    """
    form = until_form(prop.path)
    if form.left is None:
        left = np.ones(model.n_states, dtype=bool)
    else:
        left = state_mask(form.left, model)
    return left, state_mask(form.right, model), form.bound, form.complement
