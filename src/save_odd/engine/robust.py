"""Robust checking: worst and best case of every property over an interval DTMC from the data."""

from __future__ import annotations

import time
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.budget import require_memory
from save_odd.engine.check import (
    CheckableModel,
    CheckResult,
    PropertyLike,
    check,
    graded,
    native_state_values,
    normalise_properties,
)
from save_odd.engine.degrees import Aggregation, violation_degrees
from save_odd.engine.interval_sparse import SparseIntervals, sparse_robust_step, sparse_robust_until
from save_odd.engine.interval_step import (
    FEASIBILITY_TOLERANCE,
    Resolution,
    TransposedBounds,
    check_row_sums,
    resolve,
    robust_step,
    robust_until,
    robust_until_bounds,
)
from save_odd.engine.method import DEFAULT_CONFIDENCE, DEFAULT_METHOD, CheckMethod
from save_odd.errors import ModelError, NotStochasticError, OptionError
from save_odd.lazy import issparse
from save_odd.pctl.ast import BoundOp, Next, Property
from save_odd.pctl.evaluate import state_mask, until_masks
from save_odd.scg.intervals import IntervalBound, Simultaneity, SparseBound, bounds_of_matrix

__all__ = [
    "FEASIBILITY_TOLERANCE",
    "Resolution",
    "RobustResult",
    "checked",
    "interval_bounds",
    "interval_matrices",
    "resolve",
    "robust_check",
    "robust_state_values",
    "robust_step",
    "robust_until",
]


def _dense(matrix: Any) -> NDArray[np.float64]:
    if hasattr(matrix, "toarray"):
        return np.asarray(matrix.toarray(), dtype=np.float64)
    return np.asarray(matrix, dtype=np.float64)


_DENSE_ARRAYS = 8
"""Dense (n, n) float arrays robust checking holds at once (bounds, transposes, widths, sums)."""


def interval_matrices(
    scg: Any,
    confidence: float = DEFAULT_CONFIDENCE,
    lower: Any = None,
    upper: Any = None,
    *,
    simultaneous: Simultaneity = "model",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The (lower, upper) matrices to check, dense: given explicitly, or from the model's data.

    A model stored sparse gets its bounds made dense here (after the memory check);
    :func:`interval_bounds` keeps them sparse.

    Args:
        scg: The model (its ``intervals`` method is used when ``lower``/``upper`` are None).
        confidence: 1 - delta for the data's intervals.
        lower: Explicit lower bounds (n, n), or None.
        upper: Explicit upper bounds (n, n), or None.
        simultaneous: Bonferroni split of delta: ``"model"`` (default), ``"row"`` or ``"none"``.

    Returns:
        Dense float64 ``(lower, upper)``, validated.

    Raises:
        OptionError: ``confidence`` outside (0, 1).
        SaveOddError: Bad shapes, ``lower > upper``, values outside [0, 1], or a row whose
            intervals admit no distribution.
        LimitError: The dense arrays would not fit in the memory available.
    """
    if not 0.0 < confidence < 1.0:
        raise OptionError(f"confidence must be in (0, 1), got {confidence}")
    n = int(scg.n_states)
    require_memory(
        f"robust checking of {n} states ({_DENSE_ARRAYS} dense {n} x {n} arrays)",
        _DENSE_ARRAYS * 8 * n * n,
    )
    own_lo = own_hi = False  # already private float64 copies (the data's intervals)
    if lower is None or upper is None:
        if hasattr(scg, "intervals"):
            data_lo, data_hi = _data_intervals(scg, confidence, simultaneous)
            own_lo, own_hi = lower is None, upper is None
        else:
            dense = _dense(scg.matrix)
            data_lo, data_hi = dense, dense
        lower = data_lo if lower is None else lower
        upper = data_hi if upper is None else upper
    lo = lower if own_lo and isinstance(lower, np.ndarray) else np.array(_dense(lower), dtype=float)
    hi = upper if own_hi and isinstance(upper, np.ndarray) else np.array(_dense(upper), dtype=float)
    for name, arr in (("lower", lo), ("upper", hi)):
        if arr.shape != (n, n):
            raise ModelError(f"{name} bounds have shape {arr.shape}, expected {(n, n)}")
        # NaN and +-inf fail both comparisons' conjunction, like values outside [0, 1].
        if not np.logical_and(arr >= 0.0, arr <= 1.0).all():
            raise NotStochasticError(f"{name} bounds must be probabilities in [0, 1]")
    if (lo > hi).any():
        i, j = np.argwhere(lo > hi)[0]
        raise NotStochasticError(f"lower bound above upper bound at ({int(i)}, {int(j)})")
    low_sum, high_sum = lo.sum(axis=1), hi.sum(axis=1)
    check_row_sums(low_sum, high_sum)
    return lo, hi


_INTERVAL_CACHE: OrderedDict[tuple[Any, ...], tuple[Any, IntervalBound, IntervalBound]] = (
    OrderedDict()
)
_INTERVAL_CACHE_SIZE = 4

_SPARSE_BYTES = 256
"""Bytes robust checking holds per explicit interval entry and per state (bounds, plan, sums)."""


def _read_only(counts: Any) -> bool:
    """Counts that cannot change under a cache entry: a read-only ndarray or CSR data."""
    if isinstance(counts, np.ndarray):
        return not counts.flags.writeable
    data = getattr(counts, "data", None)
    return issparse(counts) and isinstance(data, np.ndarray) and not data.flags.writeable


def _exact_rows(
    bounds: tuple[IntervalBound, IntervalBound], exact: NDArray[np.intp]
) -> tuple[IntervalBound, IntervalBound]:
    """Copies of ``(lower, upper)`` whose rows ``exact`` are one self-loop of probability 1."""
    out: list[IntervalBound] = []
    for bound in bounds:
        if isinstance(bound, SparseBound):
            out.append(bound.with_exact(exact))
        else:
            arr = np.array(bound, dtype=np.float64)
            arr[exact] = 0.0
            arr[exact, exact] = 1.0
            out.append(arr)
    return out[0], out[1]


def _data_intervals(
    scg: Any, confidence: float, simultaneous: Simultaneity
) -> tuple[IntervalBound, IntervalBound]:
    """``scg.intervals`` with the sink-free part cached per (read-only) count matrix.

    Synthesis checks many models that share one count matrix and differ only in their sinks,
    whose rows are exact; the quantiles (the costly part) are computed once. Dense arrays
    returned are fresh float64 copies, owned by the caller; sparse bounds are immutable.
    """
    counts = getattr(scg, "counts", None)
    sinks = tuple(getattr(scg, "sinks", ()))
    if not _read_only(counts):
        lo, hi = scg.intervals(confidence, simultaneous=simultaneous)
        if isinstance(lo, SparseBound) and isinstance(hi, SparseBound):
            return lo, hi
        return np.array(_dense(lo), dtype=np.float64), np.array(_dense(hi), dtype=np.float64)
    key = (
        id(counts),
        id(getattr(scg, "prior", None)),
        getattr(scg, "estimator", None),
        int(scg.n_situations),
        confidence,
        simultaneous,
    )
    hit = _INTERVAL_CACHE.get(key)
    if hit is not None and hit[0]() is counts:
        _INTERVAL_CACHE.move_to_end(key)
        base_lo, base_hi = hit[1], hit[2]
    else:
        base = replace(scg, sinks=()) if sinks else scg
        base_lo, base_hi = base.intervals(confidence, simultaneous=simultaneous)
        _INTERVAL_CACHE[key] = (weakref.ref(counts), base_lo, base_hi)
        while len(_INTERVAL_CACHE) > _INTERVAL_CACHE_SIZE:
            _INTERVAL_CACHE.popitem(last=False)
    if not sinks:
        if isinstance(base_lo, SparseBound):
            return base_lo, base_hi
        return np.array(base_lo, dtype=np.float64), np.array(base_hi, dtype=np.float64)
    exact = np.array([scg.index(x) for x in sinks], dtype=np.intp)
    return _exact_rows((base_lo, base_hi), exact)


def _sparse_model(scg: Any) -> bool:
    """Whether the model is stored sparse: sparse counts, or no counts and a non-dense matrix."""
    counts = getattr(scg, "counts", None)
    if counts is not None and hasattr(scg, "intervals"):
        return bool(issparse(counts))
    return not isinstance(getattr(scg, "matrix", None), np.ndarray)


def _as_sparse(bound: Any, n: int, name: str) -> SparseBound:
    if isinstance(bound, SparseBound):
        out = bound
    else:
        if not issparse(bound):
            bound = np.asarray(bound, dtype=np.float64)
        out = SparseBound.of_dense(bound)
    if out.shape != (n, n):
        raise ModelError(f"{name} bounds have shape {out.shape}, expected {(n, n)}")
    return out


def interval_bounds(
    scg: Any,
    confidence: float = DEFAULT_CONFIDENCE,
    lower: Any = None,
    upper: Any = None,
    *,
    simultaneous: Simultaneity = "model",
) -> tuple[IntervalBound, IntervalBound]:
    """The (lower, upper) bounds to check, in the model's storage: dense or sparse.

    A dense model gets :func:`interval_matrices`. A model stored sparse (sparse counts, or no
    counts and a CSR or rank-one matrix) and explicit :class:`SparseBound` bounds get two
    :class:`SparseBound` on one pattern: ``nnz + N`` numbers, never ``N^2``.

    Args:
        scg: The model (its ``intervals`` method is used when ``lower``/``upper`` are None).
        confidence: 1 - delta for the data's intervals.
        lower: Explicit lower bounds (dense, scipy.sparse or :class:`SparseBound`), or None.
        upper: Explicit upper bounds, or None.
        simultaneous: Bonferroni split of delta: ``"model"`` (default), ``"row"`` or ``"none"``.

    Returns:
        ``(lower, upper)``, validated.

    Raises:
        OptionError: ``confidence`` outside (0, 1).
        SaveOddError: Bad shapes, ``lower > upper``, values outside [0, 1], or a row whose
            intervals admit no distribution.
        LimitError: They would not fit in the memory available.
    """
    if not 0.0 < confidence < 1.0:
        raise OptionError(f"confidence must be in (0, 1), got {confidence}")
    explicit = isinstance(lower, SparseBound) or isinstance(upper, SparseBound)
    if not explicit and not ((lower is None or upper is None) and _sparse_model(scg)):
        return interval_matrices(scg, confidence, lower, upper, simultaneous=simultaneous)
    n = int(scg.n_states)
    source = getattr(scg, "counts", None)
    source = getattr(scg, "matrix", None) if source is None else source
    require_memory(
        f"robust checking of {n} states ({int(getattr(source, 'nnz', 0))} stored transitions)",
        _SPARSE_BYTES * (int(getattr(source, "nnz", 0)) + n),
    )
    if lower is None or upper is None:
        if hasattr(scg, "intervals") and getattr(scg, "counts", None) is not None:
            data_lo, data_hi = _data_intervals(scg, confidence, simultaneous)
        else:
            data_lo, data_hi = bounds_of_matrix(scg.matrix)
        lower = data_lo if lower is None else lower
        upper = data_hi if upper is None else upper
    lo, hi = _as_sparse(lower, n, "lower"), _as_sparse(upper, n, "upper")
    entries = int(lo.explicit.nnz) + int(hi.explicit.nnz)
    require_memory(
        f"robust checking of {n} states ({entries} explicit interval entries)",
        _SPARSE_BYTES * (entries + n),
    )
    prepared = SparseIntervals.of(lo, hi)
    return prepared.lower, prepared.upper


def robust_state_values(
    model: CheckableModel,
    properties: Sequence[Property],
    lower: IntervalBound,
    upper: IntervalBound,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimum and maximum of every property from every state over the interval DTMC.

    ``G φ`` is ``1 - F !φ``: its maximum is one minus the minimum of ``F !φ`` and vice versa.
    Dense bounds take the dense stepper; :class:`SparseBound` bounds the O(nnz + N log N) step
    of :mod:`save_odd.engine.interval_sparse`.

    Args:
        model: The model (for its labels).
        properties: The parsed properties.
        lower: (n, n) validated lower bounds, dense or :class:`SparseBound`.
        upper: (n, n) validated upper bounds, dense or :class:`SparseBound`.

    Returns:
        ``(minimum, maximum)``, each (n_states, m).
    """
    if isinstance(lower, SparseBound) or isinstance(upper, SparseBound):
        n = int(model.n_states)
        return _sparse_state_values(
            model,
            properties,
            SparseIntervals.of(_as_sparse(lower, n, "lower"), _as_sparse(upper, n, "upper")),
        )
    n = model.n_states
    low = np.empty((n, len(properties)))
    high = np.empty((n, len(properties)))
    bounds: TransposedBounds | None = None
    for j, prop in enumerate(properties):
        if isinstance(prop.path, Next):
            target = state_mask(prop.path.arg, model).astype(np.float64)
            low[:, j] = robust_step(lower, upper, target, "min")
            high[:, j] = robust_step(lower, upper, target, "max")
            continue
        left, right, steps, complement = until_masks(prop, model)
        if bounds is None:
            bounds = TransposedBounds.of(lower, upper)
        lo = robust_until_bounds(bounds, left, right, steps, "min")
        hi = robust_until_bounds(bounds, left, right, steps, "max")
        if complement:
            lo, hi = 1.0 - hi, 1.0 - lo
        low[:, j] = lo
        high[:, j] = hi
    return np.clip(low, 0.0, 1.0), np.clip(high, 0.0, 1.0)


def _sparse_state_values(
    model: CheckableModel, properties: Sequence[Property], bounds: SparseIntervals
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`robust_state_values` on sparse bounds."""
    n = bounds.n_states
    low = np.empty((n, len(properties)))
    high = np.empty((n, len(properties)))
    for j, prop in enumerate(properties):
        if isinstance(prop.path, Next):
            target = state_mask(prop.path.arg, model).astype(np.float64)
            low[:, j] = sparse_robust_step(bounds, target, "min")
            high[:, j] = sparse_robust_step(bounds, target, "max")
            continue
        left, right, steps, complement = until_masks(prop, model)
        lo = sparse_robust_until(bounds, left, right, steps, "min")
        hi = sparse_robust_until(bounds, left, right, steps, "max")
        if complement:
            lo, hi = 1.0 - hi, 1.0 - lo
        low[:, j] = lo
        high[:, j] = hi
    return np.clip(low, 0.0, 1.0), np.clip(high, 0.0, 1.0)


# -- the result --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class RobustResult(CheckResult):
    """A :class:`CheckResult` whose ``values`` are the worst case over an interval DTMC.

    The worst case is the maximum for upper-bounded properties (``<``, ``<=``) and the minimum
    for lower-bounded ones (``>``, ``>=``); ``P=?`` queries report the maximum. ``violated``,
    ``degrees``, ``criticality`` and ``ranking()`` are those of the worst case, so whatever
    consumes a :class:`CheckResult` declares a situation safe only when its worst case is.
    Its ``method`` is robust on the native engine, at the confidence asked for.

    Attributes:
        lower: (n_situations, m) minimum over the intervals.
        upper: (n_situations, m) maximum over the intervals.
        best: (n_situations, m) best case (the other end of ``[lower, upper]``).
        point: (n_situations, m) values of the point estimate (the model's own matrix).
        confidence: 1 - delta of the intervals (None when given explicitly).
        simultaneous: The Bonferroni scope of the intervals (``none``, ``row`` or ``model``).
        state_lower: (n_states, m) minimum for every state.
        state_upper: (n_states, m) maximum for every state.
    """

    lower: NDArray[np.float64] = field(repr=False)
    upper: NDArray[np.float64] = field(repr=False)
    best: NDArray[np.float64] = field(repr=False)
    point: NDArray[np.float64] = field(repr=False)
    confidence: float | None = None
    simultaneous: str = "model"
    state_lower: NDArray[np.float64] = field(repr=False)
    state_upper: NDArray[np.float64] = field(repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        for array in (
            self.lower,
            self.upper,
            self.best,
            self.point,
            self.state_lower,
            self.state_upper,
        ):
            array.setflags(write=False)

    @property
    def worst(self) -> NDArray[np.float64]:
        """The worst case (the same array as ``values``)."""
        return self.values

    @property
    def undecided(self) -> NDArray[np.bool_]:
        """(n_situations, m) the worst case violates the bound but the best case does not."""
        ops = [p.op for p in self.properties]
        levels = [p.bound for p in self.properties]
        _, best_bad = violation_degrees(self.best, ops, levels)
        return np.asarray(self.violated & ~best_bad, dtype=bool)

    def to_dict(self) -> dict[str, Any]:
        """:meth:`CheckResult.to_dict` plus per situation ``point``, ``lower``, ``upper``."""
        out = super().to_dict()
        out["confidence"] = self.confidence
        out["simultaneous"] = self.simultaneous
        undecided = self.undecided
        for i, row in enumerate(out["situations"]):
            row["point"] = [float(v) for v in self.point[i]]
            row["lower"] = [float(v) for v in self.lower[i]]
            row["upper"] = [float(v) for v in self.upper[i]]
            row["undecided"] = [bool(v) for v in undecided[i]]
        return out


def robust_check(
    scg: CheckableModel,
    properties: PropertyLike | Sequence[PropertyLike],
    confidence: float = DEFAULT_CONFIDENCE,
    lower: Any = None,
    upper: Any = None,
    *,
    simultaneous: Simultaneity = "model",
    bounds: Sequence[tuple[BoundOp, float]] | None = None,
    aggregation: Aggregation = "max",
) -> RobustResult:
    """Check properties robustly: worst and best case over every matrix inside the intervals.

    The intervals come from the data (``scg.intervals(confidence, simultaneous=...)``; by
    default simultaneous over the whole model, so that with confidence ``confidence`` every
    true transition probability lies in its interval at once and the worst case bounds the
    true value), unless ``lower`` and/or ``upper`` are given. A model without counts gives
    degenerate intervals and the point values. A model stored sparse (sparse counts, or a CSR
    or rank-one matrix) is checked on :class:`SparseBound` bounds (:func:`interval_bounds`),
    O(nnz + N log N) per step, never N^2.

    Args:
        scg: The augmented SCG.
        properties: One property or several (text or parsed).
        confidence: 1 - delta, in (0, 1).
        lower: Explicit (n, n) lower bounds replacing the data's (dense or SparseBound).
        upper: Explicit (n, n) upper bounds replacing the data's (dense or SparseBound).
        simultaneous: ``"model"`` (default), ``"row"`` or ``"none"`` (see
            :func:`save_odd.scg.intervals.per_entry_delta`).
        bounds: Optional bounds applied to the properties in order.
        aggregation: How criticality aggregates the worst-case degrees.

    Returns:
        The :class:`RobustResult`.

    Raises:
        OptionError: ``confidence`` outside (0, 1).
        SaveOddError: Bad intervals.
        PropertyParseError: A property does not parse.
        UnknownLabelError: A property names an unknown label.
        LimitError: The bounds would not fit in the memory available.

    Example:
        >>> from save_odd.scg import AugmentedSCG
        >>> scg = AugmentedSCG.from_counts([[30, 10], [0, 0]], situations=["s1"],
        ...                                failures=["f1"], estimator="mle")
        >>> r = robust_check(scg, ['P<0.4 [ X "f1" ]'])
        >>> [round(float(a[0, 0]), 3) for a in (r.point, r.lower, r.upper)]
        [0.25, 0.114, 0.434]
        >>> bool(r.violated[0, 0]), r.ranking()
        (True, ['s1'])
    """
    method = CheckMethod(robust=True, confidence=confidence)
    props = normalise_properties(properties, bounds)
    start = time.perf_counter()
    lo_m, hi_m = interval_bounds(scg, confidence, lower, upper, simultaneous=simultaneous)
    state_lower, state_upper = robust_state_values(scg, props, lo_m, hi_m)
    seconds = time.perf_counter() - start
    explicit = lower is not None or upper is not None
    return _robust_result(
        scg,
        props,
        (state_lower, state_upper),
        method=method,
        seconds=seconds,
        aggregation=aggregation,
        confidence=None if explicit else confidence,
        simultaneous="explicit" if explicit else simultaneous,
    )


def _robust_result(
    scg: CheckableModel,
    props: tuple[Property, ...],
    state_bounds: tuple[NDArray[np.float64], NDArray[np.float64]],
    *,
    method: CheckMethod,
    seconds: float,
    aggregation: Aggregation,
    confidence: float | None,
    simultaneous: str,
) -> RobustResult:
    """The result of :func:`robust_check` from every state's lower and upper values.

    The worst case of a property is its lower value under a lower bound (``>``, ``>=``), its
    upper value otherwise; the point values are checked here too.
    """
    state_lower, state_upper = state_bounds
    k = len(scg.situations)
    point = native_state_values(scg, props)[:k]
    low, high = state_lower[:k], state_upper[:k]
    lower_bounded = np.array([p.op in (">", ">=") for p in props], dtype=bool)
    worst = np.ascontiguousarray(np.where(lower_bounded, low, high))
    best = np.ascontiguousarray(np.where(lower_bounded, high, low))
    return RobustResult(
        **graded(scg, worst, props, aggregation),
        state_values=np.where(lower_bounded, state_lower, state_upper),
        method=method,
        seconds=seconds,
        lower=np.ascontiguousarray(low),
        upper=np.ascontiguousarray(high),
        best=best,
        point=np.ascontiguousarray(point),
        confidence=confidence,
        simultaneous=simultaneous,
        state_lower=state_lower,
        state_upper=state_upper,
    )


def checked(
    scg: CheckableModel,
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    method: CheckMethod = DEFAULT_METHOD,
    aggregation: Aggregation = "max",
) -> CheckResult:
    """Check ``properties`` as ``method`` says: what synthesis, selection and criticality call.

    A point method is :func:`check` on its engine; a robust one is :func:`robust_check` over
    the data's intervals at its confidence.

    Args:
        scg: The model.
        properties: The properties.
        method: How to check (point or robust, engine, confidence).
        aggregation: How criticality aggregates degrees.

    Returns:
        A :class:`CheckResult` (a :class:`RobustResult` when ``method.robust``).

    Example:
        >>> from save_odd.scg import AugmentedSCG
        >>> scg = AugmentedSCG.from_counts([[30, 5, 5], [0, 0, 0], [0, 0, 0]],
        ...     situations=["s1"], failures=["f1", "f2"], estimator="mle")
        >>> [checked(scg, ['P<0.2 [ X "f1" ]'], method=CheckMethod(robust=r)).any_violated
        ...  for r in (False, True)]
        [False, True]
    """
    if method.robust:
        return robust_check(scg, properties, method.confidence, aggregation=aggregation)
    return check(scg, properties, engine=method.engine, aggregation=aggregation)
