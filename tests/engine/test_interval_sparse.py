"""Tests of save_odd.engine.interval_sparse: the sparse robust step against the dense one."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.engine.interval_sparse import (
    SparseIntervals,
    apply_plan,
    greedy_plan,
    sparse_robust_step,
    sparse_robust_until,
)
from save_odd.engine.interval_step import Resolution, resolve, robust_step, robust_until
from save_odd.errors import ModelError, NotStochasticError, OptionError
from save_odd.scg.intervals import SparseBound

SETTINGS = settings(max_examples=60, deadline=None)


def _bound(pattern: np.ndarray, entries: np.ndarray, rest: np.ndarray) -> SparseBound:
    rows, cols = np.nonzero(pattern)
    indptr = np.concatenate([[0], np.cumsum(pattern.sum(axis=1))])
    n = pattern.shape[0]
    return SparseBound(sp.csr_array((entries[rows, cols], cols, indptr), shape=(n, n)), rest)


def random_bounds(seed: int, n: int) -> tuple[SparseBound, SparseBound]:
    """Intervals around a random matrix of explicit entries plus a shared part per row.

    A third of the models have upper bounds equal to the point (the free mass exhausts every
    capacity); some rows are exact, some have no shared part, some only a shared part.
    """
    rng = np.random.default_rng(seed)
    pattern = rng.random((n, n)) < 0.4
    pattern[rng.random(n) < 0.15] = True  # rows without shared states
    weight = rng.random((n, n)) * pattern
    shared = rng.random(n) * (rng.random(n) < 0.6)
    shared[pattern.all(axis=1)] = 0.0
    total = weight.sum(axis=1) + shared * (n - pattern.sum(axis=1))
    empty = total <= 0
    pattern[empty, np.flatnonzero(empty)] = True  # an explicit self-loop
    weight[empty, np.flatnonzero(empty)] = 1.0
    total[empty] = 1.0
    point, point_rest = weight / total[:, None], shared / total
    low = point * (1.0 - rng.random((n, n)) * 0.3)
    low_rest = point_rest * (1.0 - rng.random(n) * 0.3)
    if rng.random() < 0.35:
        high, high_rest = point.copy(), point_rest.copy()
    else:
        high = np.clip(point + rng.random((n, n)) * 0.2, 0.0, 1.0) * pattern
        high_rest = np.clip(point_rest * (1.0 + rng.integers(0, 3, size=n)), 0.0, 1.0)
    exact = rng.random(n) < 0.15
    low[exact], high[exact] = point[exact], point[exact]
    low_rest[exact], high_rest[exact] = point_rest[exact], point_rest[exact]
    return _bound(pattern, low, low_rest), _bound(pattern, high, high_rest)


def _values(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed + 1)
    values = np.round(rng.random(n), 1)  # ties
    values[rng.random(n) < 0.3] = values[0]
    return values


@SETTINGS
@given(st.integers(0, 2**31), st.integers(1, 9), st.sampled_from(["max", "min"]))
def test_step_equals_the_dense_step(seed: int, n: int, how: Resolution) -> None:
    lo, hi = random_bounds(seed, n)
    bounds = SparseIntervals.of(lo, hi)
    values = _values(seed, n)
    dense = robust_step(lo.toarray(), hi.toarray(), values, how)
    np.testing.assert_allclose(sparse_robust_step(bounds, values, how), dense, atol=1e-12, rtol=0)
    block = np.column_stack([values, values[::-1]])
    expected = robust_step(lo.toarray(), hi.toarray(), block, how)
    np.testing.assert_allclose(sparse_robust_step(bounds, block, how), expected, atol=1e-12)


@SETTINGS
@given(st.integers(0, 2**31), st.integers(1, 9), st.sampled_from(["max", "min"]))
def test_plan_is_the_greedy_matrix_for_any_order(seed: int, n: int, how: Resolution) -> None:
    lo, hi = random_bounds(seed, n)
    bounds = SparseIntervals.of(lo, hi)
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    matrix = resolve(lo.toarray(), hi.toarray(), _values(seed, n), how, order=order)
    chosen = greedy_plan(bounds, _values(seed, n), how, order=order)
    y = rng.random(n)
    np.testing.assert_allclose(apply_plan(bounds, chosen, y), matrix @ y, atol=1e-12, rtol=0)
    np.testing.assert_allclose(apply_plan(bounds, chosen, np.ones(n)), 1.0, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(2, 9),
    st.sampled_from(["max", "min"]),
    st.sampled_from([0, 1, 4, None]),
)
def test_until_equals_the_dense_until(
    seed: int, n: int, how: Resolution, steps: int | None
) -> None:
    lo, hi = random_bounds(seed, n)
    rng = np.random.default_rng(seed + 2)
    left, right = rng.random(n) < 0.8, rng.random(n) < 0.3
    dense = robust_until(lo.toarray(), hi.toarray(), left, right, steps, how)
    ours = sparse_robust_until(SparseIntervals.of(lo, hi), left, right, steps, how)
    np.testing.assert_allclose(ours, dense, atol=1e-9, rtol=0)


def test_bounds_on_different_patterns_are_aligned() -> None:
    """A state explicit in one bound only takes the other bound's shared value."""
    lo = SparseBound.of_dense(np.array([[0.2, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
    hi = SparseBound(
        sp.csr_array(np.array([[0.0, 0.0, 0.3], [0, 1.0, 0], [0, 0, 1.0]])),
        np.array([0.6, 0.0, 0.0]),
    )
    hi_dense = np.array([[0.6, 0.6, 0.3], [0, 1.0, 0], [0, 0, 1.0]])
    np.testing.assert_array_equal(hi.toarray(), hi_dense)
    bounds = SparseIntervals.of(lo, hi)
    np.testing.assert_array_equal(bounds.lower.toarray(), lo.toarray())
    np.testing.assert_array_equal(bounds.upper.toarray(), hi_dense)
    values = np.array([0.0, 1.0, 0.5])
    for how in ("max", "min"):
        np.testing.assert_allclose(
            sparse_robust_step(bounds, values, how),
            robust_step(lo.toarray(), hi_dense, values, how),
            atol=1e-15,
        )


def _two(explicit: list[list[float]], rest: list[float]) -> SparseBound:
    return SparseBound(sp.csr_array(np.array(explicit)), np.array(rest))


@pytest.mark.parametrize(
    ("lower", "upper", "error", "message"),
    [
        (
            _two([[1.5, 0], [0, 1]], [0, 0]),
            _two([[1.5, 0], [0, 1]], [0, 0]),
            NotStochasticError,
            "lower bounds must be probabilities",
        ),
        (
            _two([[0.5, 0], [0, 1]], [0, 0]),
            _two([[0.5, 0], [0, 1]], [0, 0]),
            NotStochasticError,
            "row 0 admits no distribution",
        ),
        (
            _two([[0.5, 0], [0, 1]], [0.4, 0]),
            _two([[0.5, 0], [0, 1]], [0.3, 0]),
            NotStochasticError,
            "lower bound above upper bound in row 0",
        ),
        (
            _two([[0.6, 0.4], [0, 1]], [0, 0]),
            _two([[0.5, 0.5], [0, 1]], [0, 0]),
            NotStochasticError,
            r"lower bound above upper bound at \(0, 0\)",
        ),
        (
            _two([[0.5, 0.5], [0, 1]], [0, 0]),
            _two([[0.5, 0.5, 0], [0, 1, 0], [0, 0, 1]], [0] * 3),
            ModelError,
            "differ",
        ),
    ],
)
def test_bad_bounds_are_one_line_errors(
    lower: SparseBound, upper: SparseBound, error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=message):
        SparseIntervals.of(lower, upper)


def test_negative_step_bound_is_refused() -> None:
    lo, hi = random_bounds(0, 4)
    with pytest.raises(OptionError, match="step bound must be >= 0"):
        sparse_robust_until(SparseIntervals.of(lo, hi), np.ones(4, bool), np.eye(4)[0] > 0, -1)
