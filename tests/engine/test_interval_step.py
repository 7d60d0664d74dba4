"""Tests of save_odd.engine.interval_step: greedy resolution, the stepper, robust until."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from save_odd.engine.interval_step import (
    Resolution,
    RobustStepper,
    TransposedBounds,
    resolve,
    robust_step,
    robust_until,
    robust_until_bounds,
)
from save_odd.engine.native import bounded_until, unbounded_until
from save_odd.engine.robust import interval_matrices
from save_odd.errors import SaveOddError
from save_odd.scg.synthetic import counted_scg, random_scg

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
seeds = st.integers(0, 2**31)

# One situation s0 with intervals, two absorbing states; the target is state 2.
LO = np.array([[0.3, 0.2, 0.1], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
HI = np.array([[0.6, 0.5, 0.2], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
EVERYWHERE = np.ones(3, dtype=bool)
TARGET = np.array([False, False, True])


def _intervals(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random intervals around a random stochastic matrix (absorbing rows are points)."""
    rng = np.random.default_rng(seed)
    point = rng.dirichlet(np.ones(n), size=n) * (rng.random((n, n)) < 0.7)
    point[np.arange(n), np.arange(n)] += 1e-3
    absorbing = rng.random(n) < 0.2
    point[absorbing] = np.eye(n)[absorbing]
    point /= point.sum(axis=1, keepdims=True)
    lo = np.clip(point - rng.random((n, n)) * 0.2, 0, 1) * (point > 0)
    hi = np.clip(point + rng.random((n, n)) * 0.2, 0, 1) * (point > 0)
    return lo, hi


# -- the greedy step ---------------------------------------------------------------------------
@SETTINGS
@given(seeds, st.integers(2, 7), st.sampled_from(["max", "min"]))
def test_resolve_is_the_lp_optimum(seed: int, n: int, how: Resolution) -> None:
    rng = np.random.default_rng(seed)
    point = rng.dirichlet(np.ones(n), size=n) * (rng.random((n, n)) < 0.8)
    point[np.arange(n), np.arange(n)] += 1e-3
    point /= point.sum(axis=1, keepdims=True)
    lo = np.clip(point - rng.random((n, n)) * 0.2, 0, 1) * (point > 0)
    hi = np.clip(point + rng.random((n, n)) * 0.2, 0, 1) * (point > 0)
    values = rng.random(n)
    values[rng.random(n) < 0.3] = values[0]  # ties
    P = resolve(lo, hi, values, how)
    assert np.all(lo - 1e-15 <= P) and np.all(hi + 1e-15 >= P)
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-12)
    step = robust_step(lo, hi, values, how)
    np.testing.assert_allclose(step, P @ values, atol=1e-14)
    sign = -1.0 if how == "max" else 1.0
    for i in range(n):
        lp = linprog(
            sign * values,
            A_eq=np.ones((1, n)),
            b_eq=[1.0],
            bounds=list(zip(lo[i], hi[i], strict=True)),
        )
        assert lp.status == 0
        assert step[i] == pytest.approx(sign * lp.fun, abs=1e-9)


def test_robust_step_columns_match_single_columns() -> None:
    scg = counted_scg(3, 6)
    lo, hi = interval_matrices(scg, 0.9)
    values = np.random.default_rng(0).random((scg.n_states, 3))
    both = robust_step(lo, hi, values, "max")
    for j in range(3):
        np.testing.assert_allclose(both[:, j], robust_step(lo, hi, values[:, j], "max"))


def test_resolve_by_hand() -> None:
    """s0 keeps its lower bounds (0.6 in all) and hands the rest, 0.4, out in order of value."""
    values = np.array([0.2, 0.0, 1.0])
    np.testing.assert_allclose(resolve(LO, HI, values, "max")[0], [0.6, 0.2, 0.2], atol=1e-15)
    np.testing.assert_allclose(resolve(LO, HI, values, "min")[0], [0.4, 0.5, 0.1], atol=1e-15)
    # An explicit order breaks ties: here s1 before s0 although both are worth 0.
    order = np.array([2, 1, 0])
    tied = resolve(LO, HI, np.array([0.0, 0.0, 1.0]), "max", order=order)
    np.testing.assert_allclose(tied[0], [0.3, 0.5, 0.2], atol=1e-15)
    np.testing.assert_array_equal(resolve(LO, HI, values, "max")[1:], LO[1:])  # points stay


@pytest.mark.parametrize("how", ["max", "min"])
def test_resolve_leaves_no_rounding_residue(how: Resolution) -> None:
    """1 - 0.7 exceeds the width 0.3 by 5.6e-17: that rounding is no transition to s2."""
    lo = np.array([[0.7, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    hi = np.array([[1.0, 0.3, 0.3], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    values = np.array([0.0, 1.0, 0.5]) if how == "max" else np.array([1.0, 0.0, 0.5])
    P = resolve(lo, hi, values, how)
    assert P[0].tolist() == [0.7, 0.3, 0.0]
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-15)


def test_robust_step_by_hand() -> None:
    values = np.array([0.2, 0.0, 1.0])
    assert robust_step(LO, HI, values, "max").tolist() == pytest.approx([0.32, 0.0, 1.0])
    assert robust_step(LO, HI, values, "min").tolist() == pytest.approx([0.18, 0.0, 1.0])


@pytest.mark.parametrize(
    ("steps", "how", "expected"),
    [
        (0, "max", 0.0),
        (1, "max", 0.2),  # 0.1 + the budget's first 0.1 to the target
        (2, "max", 0.32),  # 0.6 * 0.2 + 0.2
        (None, "max", 0.5),  # x = 0.6 x + 0.2
        (1, "min", 0.1),
        (2, "min", 0.14),  # 0.4 * 0.1 + 0.1 (the budget to s1 first, then s0)
        (None, "min", 1 / 6),  # x = 0.4 x + 0.1
    ],
)
def test_robust_until_by_hand(steps: int | None, how: Resolution, expected: float) -> None:
    got = robust_until(LO, HI, EVERYWHERE, TARGET, steps, how)
    assert got[0] == pytest.approx(expected, abs=1e-12)
    assert got[1:].tolist() == [0.0, 1.0]


@pytest.mark.parametrize("steps", [-1, -50])
def test_negative_step_bound_is_an_error(steps: int) -> None:
    with pytest.raises(SaveOddError, match=f"step bound must be >= 0, got {steps}"):
        robust_until(LO, HI, EVERYWHERE, TARGET, steps, "max")


def test_transposed_bounds() -> None:
    bounds = TransposedBounds.of(LO, HI)
    np.testing.assert_array_equal(bounds.lower_t, LO.T)
    np.testing.assert_array_equal(bounds.width_t, (HI - LO).T)
    np.testing.assert_allclose(bounds.budget, [0.4, 0.0, 0.0], atol=1e-15)
    assert bounds.target[0] == pytest.approx(0.4) and np.isneginf(bounds.target[1:]).all()
    assert bounds.lower_t.flags.c_contiguous and bounds.width_t.flags.c_contiguous


@SETTINGS
@given(seeds, st.integers(2, 12), st.sampled_from([0, 1, 3, 7, None]))
def test_shared_bounds_give_the_same_values(seed: int, n: int, steps: int | None) -> None:
    lo, hi = _intervals(seed, n)
    right = np.random.default_rng(seed).random(n) < 0.3
    left = ~(np.random.default_rng(seed + 1).random(n) < 0.2)
    bounds = TransposedBounds.of(lo, hi)
    for how in ("max", "min"):
        np.testing.assert_array_equal(
            robust_until_bounds(bounds, left, right, steps, how),
            robust_until(lo, hi, left, right, steps, how),
        )


@SETTINGS
@given(seeds, st.integers(2, 12))
def test_bounded_values_grow_with_the_horizon_and_bracket_every_resolution(
    seed: int, n: int
) -> None:
    """``F<=k``: min <= max, both non-decreasing in k, and a matrix inside the intervals (the
    extremal one of some random values) has its point value between them, for every k."""
    lo, hi = _intervals(seed, n)
    rng = np.random.default_rng(seed)
    right = rng.random(n) < 0.3
    inside = resolve(lo, hi, rng.random(n), "max")
    everywhere = np.ones(n, dtype=bool)
    previous = np.zeros((2, n))
    for k in range(6):
        low = robust_until(lo, hi, everywhere, right, k, "min")
        high = robust_until(lo, hi, everywhere, right, k, "max")
        point = bounded_until(inside, everywhere, right, k)[:, 0]
        assert np.all(low <= point + 1e-12) and np.all(point <= high + 1e-12)
        assert np.all(previous[0] <= low + 1e-12) and np.all(previous[1] <= high + 1e-12)
        previous = np.stack([low, high])


@SETTINGS
@given(seeds, st.integers(1, 10), st.booleans())
def test_point_intervals_give_the_native_values(seed: int, n: int, sparse: bool) -> None:
    scg = random_scg(seed, n, sparse=sparse, self_loops=seed % 2)
    P = scg.dense_matrix()
    left, right = ~scg.label("out_of_odd"), scg.label("f1")
    for steps in (0, 4, None):
        expected = (
            unbounded_until(P, left, right)
            if steps is None
            else bounded_until(P, left, right, steps)
        )[:, 0]
        for how in ("max", "min"):
            got = robust_until(P, P, left, right, steps, how)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


# -- the incremental stepper -------------------------------------------------------------------
@SETTINGS
@given(seeds, st.integers(2, 40), st.sampled_from(["max", "min"]))
def test_incremental_steps_match_fresh_greedy_steps(seed: int, n: int, how: Resolution) -> None:
    from save_odd.engine.interval_step import TransposedBounds

    scg = counted_scg(seed % 1000, n)
    lo, hi = interval_matrices(scg, 0.9)
    stepper = RobustStepper(TransposedBounds.of(lo, hi), how)
    rng = np.random.default_rng(seed)
    values = (rng.random(scg.n_states) < 0.3).astype(float)  # few levels first
    for _ in range(12):
        np.testing.assert_allclose(
            stepper(values),
            robust_step(lo, hi, values, how),
            atol=1e-14,
        )
        # Small moves (few swaps), big moves (rebuilds) and exact ties.
        scale = rng.choice([1e-3, 1e-1, 1.0])
        values = np.clip(values + scale * rng.standard_normal(values.size), 0, 1)
        values[rng.random(values.size) < 0.1] = values[0]


@SETTINGS
@given(seeds, st.integers(8, 120), st.sampled_from(["max", "min"]), st.booleans())
def test_prefix_steps_match_fresh_greedy_steps(
    seed: int, n: int, how: Resolution, unspent: bool
) -> None:
    """Budgets spent early (only a prefix of the order matters), point rows, and (``unspent``)
    rows whose upper bounds sum just below one, so that some budget is never spent."""
    from types import SimpleNamespace

    from save_odd.engine.interval_step import TransposedBounds

    rng = np.random.default_rng(seed)
    point = rng.dirichlet(np.ones(n), size=n)
    lo = point * rng.uniform(0.3, 0.9, size=(n, 1))
    hi = np.minimum(1.0, lo + rng.random((n, n)) * 0.3 * (rng.random((n, n)) < 0.7))
    short = hi.sum(axis=1) < 1.0
    hi[short] = point[short]
    if unspent:
        rows = rng.random(n) < 0.2
        budget = 1.0 - lo[rows].sum(axis=1, keepdims=True)
        width = hi[rows] - lo[rows]
        hi[rows] = lo[rows] + width * budget * (1 - 1e-11) / width.sum(axis=1, keepdims=True)
    sinks = rng.random(n) < 0.1
    lo[sinks] = hi[sinks] = np.eye(n)[sinks]
    lo, hi = interval_matrices(SimpleNamespace(n_states=n), 0.9, lo, hi)
    stepper = RobustStepper(TransposedBounds.of(lo, hi), how)
    values = rng.random(n)
    for _ in range(25):
        np.testing.assert_allclose(stepper(values), robust_step(lo, hi, values, how), atol=1e-14)
        move = rng.integers(4)
        ranked = np.argsort(-values if how == "max" else values, kind="stable")
        if move == 0:  # swap two of the first few successors
            i, j = ranked[rng.integers(0, max(1, n // 4), size=2)]
            values[i], values[j] = values[j], values[i]
        elif move == 1:  # bring a late successor to the front or send an early one back
            i, j = ranked[rng.integers(0, max(1, n // 4))], ranked[rng.integers(n // 2, n)]
            values[i], values[j] = values[j], values[i]
        elif move == 2:
            values = np.clip(values + 1e-3 * rng.standard_normal(n), 0, 1)
        else:
            values = rng.random(n)
            values[rng.random(n) < 0.1] = values[0]
