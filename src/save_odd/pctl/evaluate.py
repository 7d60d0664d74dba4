"""Evaluate PCTL state formulas to boolean masks over a model's states."""

from __future__ import annotations

from collections.abc import Mapping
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
    Property,
    StateFormula,
    Until,
)

__all__ = ["LabelledModel", "state_mask", "until_masks"]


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


def until_masks(
    prop: Property, model: LabelledModel
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], int | None, bool]:
    """A property's path as ``left U<=steps right``: ``(left, right, steps, complement)``.

    ``F φ`` is ``true U φ``; ``G φ`` is ``1 - P(true U !φ)`` (``complement`` True). ``X`` has
    no until form and raises ``TypeError``.
    """
    path = prop.path
    n = model.n_states
    if isinstance(path, Eventually):
        return np.ones(n, dtype=bool), state_mask(path.arg, model), path.bound, False
    if isinstance(path, Globally):
        return np.ones(n, dtype=bool), state_mask(Not(path.arg), model), path.bound, True
    if isinstance(path, Until):
        return state_mask(path.left, model), state_mask(path.right, model), path.bound, False
    raise TypeError(f"{path!r} has no until form")
