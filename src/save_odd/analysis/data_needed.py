"""The "data needed" estimate: more transitions from a situation that would decide its verdict."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.check import PropertyLike, normalise_properties
from save_odd.engine.robust import (
    RobustResult,
    interval_bounds,
    robust_check,
    robust_state_values,
)
from save_odd.errors import OptionError
from save_odd.lazy import scipy_sparse as sp
from save_odd.pctl.ast import Property
from save_odd.scg import AugmentedSCG
from save_odd.scg.intervals import Simultaneity

__all__ = ["DEFAULT_LIMIT", "DataNeeded", "data_needed", "first_guess"]

DEFAULT_LIMIT = 10**7
"""More transitions than this from one situation are reported as not deciding (inf)."""

_RELATIVE_PRECISION = 0.02


@dataclass(frozen=True, eq=False)
class DataNeeded:
    """For each (situation, property) how many more transitions from the situation decide it.

    Attributes:
        situations: The situation ids.
        properties: The properties.
        observed: (n_situations,) transitions observed from each situation so far.
        additional: (n_situations, m) more transitions from that situation that make the
            worst and best case agree on the verdict: 0 where they already agree, ``inf``
            where no amount from this situation alone does (up to ``limit``; the other
            situations' uncertainty dominates, or the point value sits on the bound).
        expected: (n_situations, m) the verdict the point estimate predicts (True = holds).
        confidence: The confidence of the intervals.
    """

    situations: Sequence[str]
    properties: tuple[Property, ...]
    observed: NDArray[np.float64] = field(repr=False)
    additional: NDArray[np.float64] = field(repr=False)
    expected: NDArray[np.bool_] = field(repr=False)
    confidence: float = 0.95

    def __post_init__(self) -> None:
        for array in (self.observed, self.additional, self.expected):
            array.setflags(write=False)

    def per_situation(self) -> NDArray[np.float64]:
        """(n_situations,) transitions that decide every property of a situation (the max)."""
        if self.additional.shape[1] == 0:
            return np.zeros(len(self.situations))
        return np.asarray(self.additional.max(axis=1), dtype=np.float64)

    def undecided(self) -> list[str]:
        """The situations with some undecided property, in model order."""
        return [s for s, a in zip(self.situations, self.per_situation(), strict=True) if a > 0]

    def to_dict(self) -> dict[str, Any]:
        """Plain data; ``inf`` becomes None (JSON has no infinity)."""

        def num(value: float) -> float | None:
            return None if math.isinf(value) else float(value)

        return {
            "confidence": self.confidence,
            "properties": [str(p) for p in self.properties],
            "situations": [
                {
                    "id": sid,
                    "observed": float(self.observed[i]),
                    "additional": [num(float(a)) for a in self.additional[i]],
                    "expected_to_hold": [bool(e) for e in self.expected[i]],
                }
                for i, sid in enumerate(self.situations)
                if (self.additional[i] > 0).any()
            ],
        }


def first_guess(observed: float, point: float, near: float, bound: float) -> float:
    """Extra transitions after which the near side of the value interval passes the bound.

    The near side's distance from the point value shrinks like ``1 / sqrt(n)`` with the
    number ``n`` of observations, so it passes ``bound`` once
    ``n = observed * ((near - point) / (bound - point))^2``.

    Args:
        observed: Transitions observed so far (at least 1 is assumed).
        point: The point value.
        near: The end of the value interval on the bound's side.
        bound: The property's bound.

    Returns:
        The extra transitions (``inf`` when the point value is on the bound).

    Example:
        >>> round(first_guess(40, 0.93, 0.97, 0.95), 6)
        120.0
    """
    gap = abs(bound - point)
    if gap == 0.0:
        return math.inf
    n = max(observed, 1.0)
    return max(n * (abs(near - point) / gap) ** 2 - n, 1.0)


def data_needed(
    scg: AugmentedSCG,
    properties: PropertyLike | Sequence[PropertyLike],
    confidence: float = 0.95,
    *,
    result: RobustResult | None = None,
    simultaneous: Simultaneity = "model",
    limit: float = DEFAULT_LIMIT,
) -> DataNeeded:
    """Estimate, per undecided verdict, the transitions from its situation that would decide it.

    A verdict is undecided when the robust interval of the value straddles the bound (the
    worst case violates it, the best case does not). Future transitions from the situation
    are assumed to follow the observed proportions: its counts are scaled to ``n + extra``
    (the other rows unchanged), the intervals recomputed and the property checked robustly
    again. The search starts from :func:`first_guess`, doubles until the verdict is decided
    (or ``limit`` is passed: ``inf``), then bisects to 2 %.

    Args:
        scg: A model learnt from counts.
        properties: The properties (with bounds; ``P=?`` queries are never undecided).
        confidence: 1 - delta of the intervals.
        result: The robust check of ``scg`` at this confidence, if already computed.
        simultaneous: The Bonferroni scope of the intervals (``model`` by default).
        limit: The most extra transitions considered per situation.

    Returns:
        The :class:`DataNeeded` table.

    Raises:
        SaveOddError: ``result`` was computed for other properties or situations.

    Example:
        >>> scg = AugmentedSCG.from_counts([[30, 10], [0, 0]], situations=["s1"],
        ...                                failures=["f1"], estimator="mle")
        >>> d = data_needed(scg, ['P<0.4 [ X "f1" ]'])
        >>> float(d.additional[0, 0]), d.undecided()
        (18.0, ['s1'])
    """
    props = normalise_properties(properties)
    if result is None:
        result = robust_check(scg, props, confidence, simultaneous=simultaneous)
    elif result.properties != props or result.situations != scg.situations:
        raise OptionError("result was computed for other properties or situations")
    observed = scg.row_totals()
    undecided = result.undecided
    expected = ~np.asarray(
        _violated(result.point, props),
        dtype=bool,
    )
    additional = np.zeros(undecided.shape, dtype=np.float64)
    for i, j in zip(*np.nonzero(undecided), strict=True):
        additional[i, j] = _search(
            scg, props[j], int(i), int(j), result, confidence, simultaneous, limit
        )
    return DataNeeded(
        situations=scg.situations,
        properties=props,
        observed=np.asarray(observed, dtype=np.float64),
        additional=additional,
        expected=expected,
        confidence=confidence,
    )


def _violated(values: NDArray[np.float64], props: Sequence[Property]) -> NDArray[np.bool_]:
    from save_odd.engine.degrees import violation_degrees

    _, violated = violation_degrees(values, [p.op for p in props], [p.bound for p in props])
    return violated


def _search(
    scg: AugmentedSCG,
    prop: Property,
    i: int,
    j: int,
    result: RobustResult,
    confidence: float,
    simultaneous: Simultaneity,
    limit: float,
) -> float:
    if scg.counts is None or prop.bound is None:
        return math.inf
    point = float(result.point[i, j])
    holds = not bool(_violated(result.point[i : i + 1, j : j + 1], [prop])[0, 0])
    near = float(result.values[i, j] if holds else result.best[i, j])
    guess = first_guess(float(scg.row_totals()[i]), point, near, prop.bound)
    if math.isinf(guess):
        return math.inf

    def decided(extra: float) -> bool:
        return _decided_with(scg, prop, i, extra, confidence, simultaneous)

    low, high = 0.0, min(math.ceil(guess), limit)
    while not decided(high):
        if high >= limit:
            return math.inf
        low, high = high, min(2.0 * high, limit)
    while high - low > max(1.0, _RELATIVE_PRECISION * high):
        mid = math.floor((low + high) / 2.0)
        if decided(mid):
            high = mid
        else:
            low = mid
    return float(math.ceil(high))


def _decided_with(
    scg: AugmentedSCG,
    prop: Property,
    i: int,
    extra: float,
    confidence: float,
    simultaneous: Simultaneity,
) -> bool:
    """Whether ``extra`` more transitions from situation ``i`` decide ``prop`` there."""
    assert scg.counts is not None
    model = replace(scg, counts=_scaled_row(scg, i, extra))
    lo, hi = interval_bounds(model, confidence, simultaneous=simultaneous)
    low, high = robust_state_values(model, [prop], lo, hi)
    values = np.array([[low[i, 0], high[i, 0]]]).T
    violated = _violated(values, [prop])[:, 0]
    return bool(violated[0] == violated[1])


def _scaled_row(scg: AugmentedSCG, i: int, extra: float) -> Any:
    """The counts with row ``i`` grown by ``extra`` observations in its current proportions.

    A row without data takes the model's row ``i`` as its proportions. Dense counts stay
    dense, sparse ones sparse (no N^2 copy).
    """
    counts = scg.counts
    if isinstance(counts, np.ndarray):
        out = np.array(counts, dtype=np.float64)
        total = out[i].sum()
        if total > 0:
            out[i] *= (total + extra) / total
        else:
            out[i] = _model_row(scg.matrix, i) * extra
        return out
    csr = sp.csr_array(counts, dtype=np.float64, copy=True)
    lo, hi = int(csr.indptr[i]), int(csr.indptr[i + 1])
    total = float(csr.data[lo:hi].sum())
    if total > 0:
        csr.data[lo:hi] *= (total + extra) / total
        return csr
    row = _model_row(scg.matrix, i) * extra
    cols = np.flatnonzero(row)
    added = sp.csr_array((row[cols], (np.full(cols.size, i), cols)), shape=csr.shape)
    return sp.csr_array(csr + added)


def _model_row(matrix: Any, i: int) -> NDArray[np.float64]:
    """Row ``i`` of a dense, CSR or rank-one transition matrix, as a dense vector."""
    if isinstance(matrix, np.ndarray):
        return np.asarray(matrix[i], dtype=np.float64)
    if hasattr(matrix, "row"):
        return np.asarray(matrix.row(i), dtype=np.float64)
    return np.asarray(sp.csr_array(matrix)[[i]].toarray()[0], dtype=np.float64)
