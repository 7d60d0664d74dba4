"""Tests of save_odd.scg.intervals: Clopper-Pearson and Beta-marginal intervals, Bonferroni."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from save_odd import AugmentedSCG
from save_odd.errors import SaveOddError
from save_odd.scg.estimators import EstimatorConfig
from save_odd.scg.intervals import (
    Simultaneity,
    SparseBound,
    bounds_of_matrix,
    per_entry_delta,
    transition_intervals,
)
from save_odd.scg.lowrank import SparsePlusRankOne

MLE = EstimatorConfig("mle")
BAYES = EstimatorConfig("bayes", alpha=1.0)


@pytest.mark.parametrize(
    ("simultaneous", "expected"),
    [("none", 0.05), ("row", 0.05 / 4), ("model", 0.05 / 12)],
)
def test_per_entry_delta(simultaneous: str, expected: float) -> None:
    assert per_entry_delta(0.05, 4, 3, simultaneous) == pytest.approx(expected)  # type: ignore[arg-type]
    assert per_entry_delta(0.05, 4, 0, "model") == pytest.approx(0.05 / 4)  # no uncertain rows


def test_bad_simultaneity() -> None:
    with pytest.raises(SaveOddError, match="simultaneous must be none, row or model, got 'all'"):
        per_entry_delta(0.05, 4, 3, "all")  # type: ignore[arg-type]


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.1, float("nan")])
def test_bad_confidence(confidence: float) -> None:
    with pytest.raises(SaveOddError, match="confidence must be in"):
        transition_intervals(np.array([[1.0, 1.0], [0, 0]]), 1, MLE, confidence=confidence)


def test_clopper_pearson_by_hand() -> None:
    """With no successes the bounds have closed forms: [0, 1 - (delta/2)^(1/n)]."""
    counts = np.array([[10.0, 0.0], [0.0, 0.0]])
    lo, hi = transition_intervals(counts, 1, MLE, confidence=0.95)
    assert lo[0, 1] == 0.0 and hi[0, 1] == pytest.approx(1 - 0.025 ** (1 / 10), abs=1e-12)
    assert lo[0, 0] == pytest.approx(0.025 ** (1 / 10), abs=1e-12) and hi[0, 0] == 1.0
    assert lo[1].tolist() == hi[1].tolist() == [0.0, 1.0]  # the failure row is exact


def test_beta_marginal_by_hand() -> None:
    """Counts [3, 1, 0] with alpha 1: the unseen entry's marginal is Beta(1, 6), whose
    quantile is 1 - (1 - q)^(1/6)."""
    counts = np.array([[3.0, 1.0, 0.0], [0, 0, 0], [0, 0, 0]])
    lo, hi = transition_intervals(counts, 2, BAYES, confidence=0.9)
    assert lo[0, 2] == pytest.approx(1 - 0.95 ** (1 / 6), abs=1e-12)
    assert hi[0, 2] == pytest.approx(1 - 0.05 ** (1 / 6), abs=1e-12)
    # s2 was never left: only the prior, Dirichlet(1, 1, 1), whose marginals are Beta(1, 2).
    assert lo[1, 0] == pytest.approx(1 - 0.95**0.5, abs=1e-12)
    assert hi[1, 0] == pytest.approx(1 - 0.05**0.5, abs=1e-12)


def test_rows_without_information_are_unit_intervals() -> None:
    counts = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0, 0, 0]])
    for config in (MLE, EstimatorConfig("bayes", alpha=0.0)):
        lo, hi = transition_intervals(counts, 2, config)
        assert lo[0].tolist() == [0.0, 0.0, 0.0] and hi[0].tolist() == [1.0, 1.0, 1.0]


def test_sinks_and_failures_are_exact() -> None:
    counts = np.array([[2.0, 2.0, 1.0], [1.0, 3.0, 1.0], [0, 0, 0]])
    lo, hi = transition_intervals(counts, 2, BAYES, sinks=np.array([1], dtype=np.int64))
    for row in (1, 2):
        assert lo[row].tolist() == hi[row].tolist() == np.eye(3)[row].tolist()
    assert (lo[0] < hi[0]).all()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 60), st.integers(1, 60), st.floats(0.5, 0.999))
def test_clopper_pearson_is_symmetric(successes: int, trials: int, confidence: float) -> None:
    """The interval of ``x`` successes is one minus that of ``n - x`` (two outcomes)."""
    x = min(successes, trials)
    counts = np.array([[float(x), float(trials - x)], [0.0, 0.0]])
    lo, hi = transition_intervals(counts, 1, MLE, confidence=confidence)
    assert lo[0, 0] == pytest.approx(1.0 - hi[0, 1], abs=1e-12)
    assert hi[0, 0] == pytest.approx(1.0 - lo[0, 1], abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float64, (4, 4), elements=st.floats(0, 50).map(round)),
    st.sampled_from([MLE, BAYES]),
    st.floats(0.5, 0.98),
)
def test_more_confidence_and_simultaneity_widen(
    counts: np.ndarray, config: EstimatorConfig, confidence: float
) -> None:
    """Nested: per entry inside per row inside per model, and inside a higher confidence."""
    steps: list[tuple[float, Simultaneity]] = [
        (confidence, "none"),
        (confidence, "row"),
        (confidence, "model"),
        (confidence + 0.01, "model"),
    ]
    widths = [
        transition_intervals(counts, 3, config, confidence=conf, simultaneous=how)
        for conf, how in steps
    ]
    for (lo_a, hi_a), (lo_b, hi_b) in itertools.pairwise(widths):
        assert (lo_b <= lo_a + 1e-12).all() and (hi_b >= hi_a - 1e-12).all()
    lo, hi = widths[0]
    assert ((lo >= 0) & (lo <= hi + 1e-15) & (hi <= 1)).all()


@given(
    hnp.arrays(np.float64, (4, 4), elements=st.floats(0, 50).map(round)),
    st.sampled_from(["mle", "bayes"]),
    st.floats(0.5, 0.999),
)
@settings(max_examples=80, deadline=None)
def test_intervals_contain_estimate(c: np.ndarray, est: str, conf: float) -> None:
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2", "s3"], failures=["f1"], estimator=est, unseen="uniform"
    )  # type: ignore[arg-type]
    lo, hi = scg.intervals(conf)
    P = scg.dense_matrix()
    seen = c[:3].sum(axis=1) > 0
    assert (lo <= hi + 1e-15).all()
    assert ((lo[:3][seen] <= P[:3][seen] + 1e-12) & (P[:3][seen] <= hi[:3][seen] + 1e-12)).all()
    lo_m, hi_m = scg.intervals(conf, simultaneous="model")
    assert (lo_m <= lo + 1e-12).all() and (hi_m >= hi - 1e-12).all()


# -- sparse counts: explicit entries plus one shared value per row --------------------------------
def _sparse_case(seed: int, n_sit: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = n_sit + 2
    counts = (rng.random((n, n)) < 0.3) * rng.integers(1, 30, size=(n, n)).astype(float)
    counts[n_sit:] = 0.0
    counts[rng.random(n) < 0.2] = 0.0  # situations never left
    return counts


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(1, 12),
    st.sampled_from(["mle", "bayes"]),
    st.sampled_from([0.0, 0.4, 1.0]),
    st.sampled_from(["none", "row", "model"]),
    st.sampled_from([0.5, 0.95]),
)
def test_sparse_counts_give_the_dense_intervals(
    seed: int, n_sit: int, name: str, alpha: float, simultaneous: Simultaneity, confidence: float
) -> None:
    counts = _sparse_case(seed, n_sit)
    config = EstimatorConfig(name, alpha=alpha)  # type: ignore[arg-type]
    sinks = np.arange(0, n_sit, 3, dtype=np.int64)[:2]
    kwargs = {"confidence": confidence, "simultaneous": simultaneous, "sinks": sinks}
    lo, hi = transition_intervals(counts, n_sit, config, **kwargs)  # type: ignore[arg-type]
    s_lo, s_hi = transition_intervals(sp.csr_array(counts), n_sit, config, **kwargs)  # type: ignore[arg-type]
    assert isinstance(s_lo, SparseBound) and isinstance(s_hi, SparseBound)
    np.testing.assert_allclose(s_lo.toarray(), lo, atol=1e-15, rtol=1e-12)
    np.testing.assert_allclose(s_hi.toarray(), hi, atol=1e-15, rtol=1e-12)
    # explicit entries: the observed ones and one self-loop per exact row, never N^2
    assert s_hi.explicit.nnz <= np.count_nonzero(counts[:n_sit]) + 2 + len(sinks)


def test_a_ten_thousand_state_uniform_prior_has_no_n_squared_entries() -> None:
    rng = np.random.default_rng(7)
    n_sit, n = 10_000, 10_002
    rows = np.repeat(np.arange(n_sit), 5)
    counts = sp.csr_array(
        (rng.integers(1, 9, size=rows.size).astype(float), (rows, rng.integers(0, n, rows.size))),
        shape=(n, n),
    )
    lo, hi = transition_intervals(counts, n_sit, BAYES, simultaneous="model")
    assert lo.explicit.nnz == hi.explicit.nnz == counts.nnz + 2
    row = 17
    c = counts[[row]].toarray().ravel()
    total = c.sum() + 1.0 * n
    from scipy.stats import beta

    delta = 0.05 / (n * n_sit)
    unseen = int(np.flatnonzero(c == 0)[0])
    assert hi.row(row)[unseen] == pytest.approx(
        beta.ppf(1 - delta / 2, 1.0, total - 1.0), rel=1e-12
    )
    assert lo.rest[row] == pytest.approx(beta.ppf(delta / 2, 1.0, total - 1.0), rel=1e-12)
    seen = int(np.flatnonzero(c)[0])
    assert hi.row(row)[seen] == pytest.approx(
        beta.ppf(1 - delta / 2, c[seen] + 1.0, total - c[seen] - 1.0), rel=1e-12
    )


def test_support_observed_puts_the_prior_on_seen_successors_and_failures() -> None:
    counts = _sparse_case(3, 8)
    config = EstimatorConfig("bayes", alpha=0.5)
    object.__setattr__(config, "support", "observed")  # the field the estimator rewrite adds
    mask = counts[:8] > 0
    mask[:, 8:] = True
    pseudo = 0.5 * mask
    dense_lo, dense_hi = transition_intervals(counts, 8, BAYES, pseudo=pseudo)
    for c in (counts, sp.csr_array(counts)):
        lo, hi = transition_intervals(c, 8, config)
        np.testing.assert_allclose(_full(lo), dense_lo, atol=1e-15)
        np.testing.assert_allclose(_full(hi), dense_hi, atol=1e-15)
        assert _full(hi)[~np.vstack([mask, np.eye(10, dtype=bool)[8:]])].max() == 0.0
    lo, hi = transition_intervals(sp.csr_array(counts), 8, BAYES, pseudo=sp.csr_array(pseudo))
    np.testing.assert_allclose(hi.toarray(), dense_hi, atol=1e-15)
    assert isinstance(hi, SparseBound) and float(hi.rest.max()) == 0.0


def _full(bound: object) -> np.ndarray:
    return bound.toarray() if isinstance(bound, SparseBound) else np.asarray(bound)


@pytest.mark.parametrize("sparse", [False, True])
def test_support_possible_needs_its_pseudo_counts(sparse: bool) -> None:
    config = EstimatorConfig("bayes")
    object.__setattr__(config, "support", "possible")
    counts = _sparse_case(1, 4)
    with pytest.raises(SaveOddError, match="support 'possible' need its pseudo-counts"):
        transition_intervals(sp.csr_array(counts) if sparse else counts, 4, config)


@pytest.mark.parametrize("sparse", [False, True])
def test_pseudo_counts_of_the_wrong_shape(sparse: bool) -> None:
    counts = _sparse_case(1, 4)
    with pytest.raises(SaveOddError, match="pseudo-counts have shape"):
        transition_intervals(
            sp.csr_array(counts) if sparse else counts, 4, BAYES, pseudo=np.ones((3, 6))
        )


def test_sparse_bound_products_and_rows() -> None:
    explicit = sp.csr_array(np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    bound = SparseBound(explicit, np.array([0.1, 0.3, 0.0]))
    dense = np.array([[0.5, 0.1, 0.1], [0.3, 0.3, 0.3], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(bound.toarray(), dense)
    for i in range(3):
        np.testing.assert_allclose(bound.row(i), dense[i])
    x = np.array([[1.0, 2.0], [3.0, -1.0], [0.5, 0.0]])
    np.testing.assert_allclose(bound @ x, dense @ x)
    np.testing.assert_allclose(bound @ x[:, 0], dense @ x[:, 0])
    np.testing.assert_allclose(bound.row_sums(), dense.sum(axis=1))
    assert bound.entries() == np.count_nonzero(dense)
    exact = bound.with_exact([1]).toarray()
    np.testing.assert_allclose(exact, np.array([[0.5, 0.1, 0.1], [0, 1.0, 0], [0, 0, 1.0]]))
    # a stored zero is explicit: it does not take the row's shared value
    zero = SparseBound(sp.csr_array(([0.0], [1], [0, 1, 1, 1]), shape=(3, 3)), np.full(3, 0.2))
    assert zero.toarray()[0].tolist() == [0.2, 0.0, 0.2]


def test_bounds_of_a_rank_one_matrix_are_its_entries() -> None:
    rng = np.random.default_rng(2)
    counts = sp.random_array((6, 6), density=0.4, rng=rng) * 5
    w = 1.0 / (np.asarray(counts.sum(axis=1)).ravel() + 0.7 * 6)
    op = SparsePlusRankOne.uniform(sp.diags_array(w) @ counts, 0.7 * w)
    lo, hi = bounds_of_matrix(op)
    np.testing.assert_allclose(lo.toarray(), op.toarray(), atol=1e-15)
    assert hi is lo
    csr_lo, _ = bounds_of_matrix(sp.csr_array(op.toarray()))
    np.testing.assert_allclose(csr_lo.toarray(), op.toarray(), atol=1e-15)
    with pytest.raises(SaveOddError, match="equal weights"):
        bounds_of_matrix(SparsePlusRankOne(op.sparse, op.spread, np.arange(6.0)))


@pytest.mark.parametrize(
    ("explicit", "rest", "message"),
    [(np.zeros((2, 3)), np.zeros(2), "square"), (np.zeros((2, 2)), np.zeros(3), "rest has 3")],
)
def test_bad_sparse_bounds(explicit: np.ndarray, rest: np.ndarray, message: str) -> None:
    with pytest.raises(SaveOddError, match=message):
        SparseBound(sp.csr_array(explicit), rest)
