"""Violation degrees of bounded properties and their aggregation into a criticality score."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, TypeAlias

import numpy as np
from numpy.typing import NDArray

from save_odd.errors import OptionError

__all__ = ["AGGREGATIONS", "Aggregation", "aggregate", "normalised_degrees", "violation_degrees"]

Aggregation: TypeAlias = Literal["max", "sum", "normalised"]
AGGREGATIONS: tuple[Aggregation, ...] = ("max", "sum", "normalised")


def _bound_vectors(
    ops: Sequence[str | None], bounds: Sequence[float | None]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float64]]:
    if len(ops) != len(bounds):
        raise OptionError(f"{len(ops)} operators but {len(bounds)} bounds")
    known = ("<", "<=", ">", ">=", None)
    for op in ops:
        if op not in known:
            raise OptionError(f"unknown bound operator {op!r}")
    has = np.array([op is not None for op in ops], dtype=bool)
    upper = np.array([op in ("<", "<=") for op in ops], dtype=bool)
    strict = np.array([op in ("<", ">") for op in ops], dtype=bool)
    level = np.array([np.nan if b is None else float(b) for b in bounds], dtype=np.float64)
    return has, upper, strict, level


def violation_degrees(
    values: NDArray[np.float64], ops: Sequence[str | None], bounds: Sequence[float | None]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """How far each value lies on the wrong side of its property's bound.

    Upper bounds (``<``, ``<=``): ``v - b`` when violated; lower bounds (``>``, ``>=``):
    ``b - v``; 0 when satisfied. A value exactly on a strict bound is violated with degree 0.
    Queries without a bound (op None) are never violated.

    Args:
        values: (..., m) probabilities, one column per property.
        ops: The m comparison operators (None for ``P=?``).
        bounds: The m bounds (None for ``P=?``).

    Returns:
        ``(degrees, violated)``, both shaped like ``values``.

    Example:
        >>> d, v = violation_degrees(np.array([[0.85], [0.94], [0.97]]), [">="], [0.96])
        >>> np.round(d[:, 0], 12).tolist(), v[:, 0].tolist()
        ([0.11, 0.02, 0.0], [True, True, False])
    """
    values = np.asarray(values, dtype=np.float64)
    has, upper, strict, level = _bound_vectors(ops, bounds)
    if values.shape[-1] != has.shape[0]:
        raise OptionError(f"values have {values.shape[-1]} columns for {has.shape[0]} properties")
    degrees = np.zeros(values.shape, dtype=np.float64)
    violated = np.zeros(values.shape, dtype=bool)
    for j in np.flatnonzero(has):  # column by column: numpy is slow along a short last axis
        col, b = values[..., j], float(level[j])
        if upper[j]:
            wrong, gap = (col >= b if strict[j] else col > b), col - b
        else:
            wrong, gap = (col <= b if strict[j] else col < b), b - col
        violated[..., j] = wrong
        degrees[..., j] = np.where(wrong, gap, 0.0)  # gap >= 0 wherever the bound is broken
    return degrees, violated


def normalised_degrees(
    degrees: NDArray[np.float64], ops: Sequence[str | None], bounds: Sequence[float | None]
) -> NDArray[np.float64]:
    """Divide each degree by the room its bound leaves: ``1 - b`` (upper) or ``b`` (lower).

    Args:
        degrees: (..., m) degrees from :func:`violation_degrees`.
        ops: The m comparison operators.
        bounds: The m bounds.

    Returns:
        Degrees in [0, 1]; a bound that leaves no room gives 0 (its only violation has degree 0).

    Example:
        >>> normalised_degrees(np.array([[0.005, 0.1]]), ["<", ">="], [0.99, 0.5]).round(9).tolist()
        [[0.5, 0.2]]
    """
    has, upper, _, level = _bound_vectors(ops, bounds)
    room = np.where(upper, 1.0 - level, level)
    room = np.where(has & (room > 0.0), room, np.inf)
    return np.asarray(np.asarray(degrees, dtype=np.float64) / room, dtype=np.float64)


def aggregate(
    degrees: NDArray[np.float64],
    how: Aggregation = "max",
    *,
    ops: Sequence[str | None] | None = None,
    bounds: Sequence[float | None] | None = None,
) -> NDArray[np.float64]:
    """Aggregate per-property degrees (last axis) into one criticality per situation.

    Args:
        degrees: (..., m) degrees.
        how: ``"max"`` (default), ``"sum"``, or ``"normalised"`` (max of normalised degrees).
        ops: The operators, required for ``"normalised"``.
        bounds: The bounds, required for ``"normalised"``.

    Returns:
        (...,) criticality scores (0 where no property is violated or m is 0).

    Raises:
        OptionError: Unknown aggregation.
        ValueError: ``"normalised"`` without ops and bounds.

    Example:
        >>> aggregate(np.array([[0.1, 0.3], [0.0, 0.0]]), "sum").round(9).tolist()
        [0.4, 0.0]
    """
    degrees = np.asarray(degrees, dtype=np.float64)
    if degrees.shape[-1] == 0:
        return np.zeros(degrees.shape[:-1], dtype=np.float64)
    if how == "max":
        return _fold(np.maximum, degrees)
    if how == "sum":
        return _fold(np.add, degrees)
    if how == "normalised":
        if ops is None or bounds is None:
            raise OptionError("normalised aggregation needs the properties' ops and bounds")
        return _fold(np.maximum, normalised_degrees(degrees, ops, bounds))
    raise OptionError(f"unknown aggregation {how!r}; use one of {', '.join(AGGREGATIONS)}")


def _fold(op: np.ufunc, degrees: NDArray[np.float64]) -> NDArray[np.float64]:
    """``op`` over the last axis, left to right, one column at a time.

    The same values as ``reduce`` along that axis (NaN propagates): numpy reduces a short
    last axis element by element, while one call per column runs over contiguous memory.
    """
    out = np.array(degrees[..., 0], dtype=np.float64)
    for j in range(1, degrees.shape[-1]):
        op(out, degrees[..., j], out=out)
    return out
