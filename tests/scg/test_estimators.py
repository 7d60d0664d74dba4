"""Tests of save_odd.scg.estimators: MLE and Bayesian rows, pseudo-counts, stochastic checks."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from save_odd import AugmentedSCG, NotStochasticError
from save_odd.errors import ModelError, OptionError
from save_odd.scg.estimators import (
    EstimatorConfig,
    estimate,
    estimate_matrix,
    estimate_rows,
    make_pseudo_counts,
    pseudo_counts,
    validate_stochastic,
)
from save_odd.scg.lowrank import SparsePlusRankOne

STATES = ("s1", "s2", "f1")
ROWS = np.array([[3.0, 1.0, 0.0], [0.0, 0.0, 0.0]])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "map"}, "estimator must be 'mle' or 'bayes', got 'map'"),
        ({"alpha": -1.0}, "alpha must be >= 0, got -1.0"),
        ({"alpha": float("nan")}, "alpha must be >= 0, got nan"),
        ({"prior_weight": 0.0}, "prior weight must be > 0, got 0.0"),
        ({"prior_weight": -2.0}, "prior weight must be > 0, got -2.0"),
        ({"unseen": "drop"}, "unseen policy must be self-loop, uniform or error: 'drop'"),
    ],
)
def test_bad_config(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(OptionError, match=match):
        EstimatorConfig(**kwargs)  # type: ignore[arg-type]


def test_pseudo_counts() -> None:
    assert pseudo_counts(2, 3, EstimatorConfig("mle", alpha=5.0)) == 0.0
    assert pseudo_counts(2, 3, EstimatorConfig("bayes", alpha=0.5)) == 0.5
    prior = np.array([[0.5, 0.5, 0.0], [0.0, 0.2, 0.8]])
    np.testing.assert_array_equal(pseudo_counts(2, 3, EstimatorConfig("bayes"), prior), prior)
    weighted = pseudo_counts(2, 3, EstimatorConfig("bayes", prior_weight=10.0), prior)
    np.testing.assert_array_equal(weighted, 10.0 * prior)
    with pytest.raises(ModelError, match=r"prior SCG has shape \(1, 3\), expected \(2, 3\)"):
        pseudo_counts(2, 3, EstimatorConfig("bayes"), prior[:1])


def test_rows_by_hand() -> None:
    index = np.array([0, 1], dtype=np.int64)
    mle, unseen = estimate_rows(ROWS, index, EstimatorConfig("mle"))
    assert mle.tolist() == [[0.75, 0.25, 0.0], [0.0, 1.0, 0.0]]  # unseen s2: a self-loop
    assert unseen.tolist() == [False, True]
    bayes, _ = estimate_rows(ROWS, index, EstimatorConfig("bayes"), pseudo=1.0)
    assert bayes.tolist() == [[4 / 7, 2 / 7, 1 / 7], [0.0, 1.0, 0.0]]  # unseen: the policy
    uniform, _ = estimate_rows(ROWS, index, EstimatorConfig("mle", unseen="uniform"))
    assert uniform[1].tolist() == [1 / 3, 1 / 3, 1 / 3]


def test_failure_rows_absorb_and_unseen_are_listed() -> None:
    counts = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 2.0], [5.0, 5.0, 0.0]])
    P, unseen = estimate(counts, 2, EstimatorConfig("mle"))
    assert P.tolist() == [[1.0, 0.0, 0.0], [0.5, 0.0, 0.5], [0.0, 0.0, 1.0]]
    assert unseen == (0,)


def test_unseen_policy_error_names_the_situations() -> None:
    counts = np.zeros((13, 13))
    counts[0, 1] = 1.0
    names = (*(f"s{i}" for i in range(12)), "f1")
    with pytest.raises(NotStochasticError, match=r"policy 'error'\): s1, s2, .*, s10$"):
        estimate(counts, 12, EstimatorConfig("mle", unseen="error"), state_names=names)
    with pytest.raises(NotStochasticError, match=r"\(policy 'error'\): #1, #2"):
        estimate(counts[:3, :3], 3, EstimatorConfig("mle", unseen="error"))


def test_bayes_posterior_mean() -> None:
    c = np.array([[3.0, 1.0, 0.0], [0, 0, 0], [0, 0, 0]])
    scg = AugmentedSCG.from_counts(c, situations=["s1", "s2"], failures=["f1"], alpha=1.0)
    assert scg.dense_matrix()[0].tolist() == [4 / 7, 2 / 7, 1 / 7]
    assert scg.dense_matrix()[1].tolist() == [0, 1, 0]  # unseen -> self-loop
    uni = AugmentedSCG.from_counts(c, situations=["s1", "s2"], failures=["f1"], unseen="uniform")
    assert np.allclose(uni.dense_matrix()[1], 1 / 3)


def test_informative_prior() -> None:
    P = [[0.5, 0.3, 0.2, 0.0], [0.1, 0.6, 0.0, 0.3], [0, 0, 1, 0], [0, 0, 0, 1]]
    prior = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1", "f2"], failures=["f1", "f2"])
    c = np.zeros((4, 4))
    c[0, 0] = 10
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2"], failures=["f1", "f2"], prior=prior, prior_weight=10
    )
    assert np.allclose(scg.dense_matrix()[0], [(10 + 5) / 20, 3 / 20, 2 / 20, 0])


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float64, (5, 5), elements=st.floats(0, 40).map(round)),
    st.floats(0.0, 3.0),
    st.sampled_from(["self-loop", "uniform"]),
)
def test_estimates_are_stochastic_and_follow_the_formula(
    counts: np.ndarray, alpha: float, unseen: str
) -> None:
    config = EstimatorConfig("bayes", alpha=alpha, unseen=unseen)  # type: ignore[arg-type]
    P, unseen_idx = estimate(counts, 3, config)
    validate_stochastic(P, tuple(f"x{i}" for i in range(5)))
    assert (P >= 0).all()
    totals = counts[:3].sum(axis=1)
    assert unseen_idx == tuple(int(i) for i in np.flatnonzero(totals == 0))
    for i in np.flatnonzero(totals > 0):  # the Dirichlet posterior mean
        expected = (counts[i] + alpha) / (totals[i] + 5 * alpha)
        np.testing.assert_allclose(P[i], expected, rtol=1e-12, atol=0)
    for i in unseen_idx:  # the policy, whatever the pseudo-counts
        expected = np.eye(5)[i] if unseen == "self-loop" else np.full(5, 0.2)
        np.testing.assert_array_equal(P[i], expected)
    np.testing.assert_array_equal(P[3:], np.eye(5)[3:])


@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize(
    ("row", "match"),
    [
        ([0.5, 0.3, 0.1], r"^row for state 's2' sums to 0.9, expected 1 \+- 1e-09$"),
        ([1.2, -0.2, 0.0], r"^row for state 's2' has (entry -0.2 towards 's2'|a negative or NaN)"),
        ([np.nan, 0.5, 0.5], r"^row for state 's2' has (entry nan towards 's1'|a negative or NaN)"),
    ],
)
def test_not_stochastic_rows_are_named(row: list[float], match: str, sparse: bool) -> None:
    """The bad row is the second (state s2), dense or CSR; identity rows pass."""
    P = np.array([[0.0, 1.0, 0.0], row, [0.0, 0.0, 1.0]])
    with pytest.raises(NotStochasticError, match=match):
        validate_stochastic(sp.csr_array(P) if sparse else P, ("s1", "s2", "f1"))
    identity = sp.csr_array(np.eye(3)) if sparse else np.eye(3)
    validate_stochastic(identity, ("s1", "s2", "f1"))


def test_rows_within_the_tolerance_pass() -> None:
    validate_stochastic(np.array([[0.5, 0.5 + 5e-10], [0.0, 1.0]]), ("s1", "f1"))
    with pytest.raises(NotStochasticError, match=r"sums to 1\.000000002"):
        validate_stochastic(np.array([[0.5, 0.5 + 2e-9], [0.0, 1.0]]), ("s1", "f1"))


@pytest.mark.parametrize(
    ("row", "match"),
    [
        ([0.5, 0.3, 0.1, 0.0], r"row for state 's1' sums to 0.9, expected 1 \+- 1e-09"),
        ([1.2, -0.2, 0.0, 0.0], r"row for state 's1' has entry -0.2 towards 's2'"),
    ],
)
def test_not_stochastic_names_row(row: list[float], match: str) -> None:
    P = [row, [0.1, 0.6, 0.0, 0.3], [0, 0, 1, 0], [0, 0, 0, 1]]
    with pytest.raises(NotStochasticError, match=match):
        AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1", "f2"], failures=["f1", "f2"])


# -- sparse storage: CSR and sparse plus rank-one against the dense estimate --------------------


@st.composite
def count_matrices(draw: st.DrawFn) -> tuple[sp.csr_array, int]:
    """Random sparse counts over up to 10 situations and 2 failures, some rows empty."""
    n_sit = draw(st.integers(1, 10))
    n = n_sit + draw(st.integers(0, 2))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    fill = draw(st.floats(0.05, 0.6))
    dense = np.where(rng.random((n, n)) < fill, rng.integers(1, 30, (n, n)), 0)
    dense[n_sit:] = 0
    dense[rng.random(n) < 0.2] = 0  # some situations never left
    return sp.csr_array(dense.astype(np.float64)), n_sit


def _support(counts: sp.csr_array, n_sit: int, seed: int) -> sp.csr_array:
    rng = np.random.default_rng(seed)
    n = counts.shape[0]
    pattern = rng.random((n_sit, n)) < 0.4
    pattern[:, n_sit:] = True
    return sp.csr_array(pattern)


@settings(max_examples=80, deadline=None)
@given(
    count_matrices(),
    st.sampled_from(["mle", "bayes"]),
    st.one_of(st.just(0.0), st.floats(1e-9, 3.0)),  # a subnormal alpha's spread underflows to 0
    st.sampled_from(["self-loop", "uniform"]),
    st.sampled_from(["all", "support", "prior-dense", "prior-rank-one"]),
)
def test_sparse_estimates_equal_the_dense_estimate(
    data: tuple[sp.csr_array, int], name: str, alpha: float, unseen: str, pseudo_kind: str
) -> None:
    counts, n_sit = data
    n = counts.shape[0]
    config = EstimatorConfig(name, alpha=alpha, unseen=unseen)  # type: ignore[arg-type]
    prior = support = None
    if name == "bayes" and pseudo_kind == "support":
        support = _support(counts, n_sit, n)
    elif name == "bayes" and pseudo_kind.startswith("prior"):
        rank_one = estimate_matrix(
            counts + sp.eye_array(n), n_sit, EstimatorConfig("bayes", 0.5), layout="sparse"
        ).matrix
        assert isinstance(rank_one, SparsePlusRankOne)
        prior = rank_one if pseudo_kind == "prior-rank-one" else rank_one.toarray()[:n_sit]
        config = EstimatorConfig("bayes", prior_weight=2.5, unseen=unseen)  # type: ignore[arg-type]
    pseudo = make_pseudo_counts(n_sit, n, config, prior=prior, support=support)
    dense = estimate_matrix(counts.toarray(), n_sit, config, pseudo=pseudo, layout="dense")
    sparse = estimate_matrix(counts, n_sit, config, pseudo=pseudo, layout="sparse")
    assert isinstance(dense.matrix, np.ndarray)
    assert not isinstance(sparse.matrix, np.ndarray)
    np.testing.assert_allclose(sparse.matrix.toarray(), dense.matrix, rtol=0, atol=1e-12)
    assert sparse.unseen == dense.unseen
    assert sparse.prior_dominated == dense.prior_dominated
    validate_stochastic(sparse.matrix, tuple(f"x{i}" for i in range(n)))
    seen_rows = len(sparse.unseen) < n_sit
    prior_spread = name == "bayes" and (
        (pseudo_kind == "all" and alpha > 0) or pseudo_kind == "prior-rank-one"
    )
    uniform_rows = unseen == "uniform" and len(sparse.unseen) > 0
    expected = (prior_spread and seen_rows) or uniform_rows
    assert isinstance(sparse.matrix, SparsePlusRankOne) == expected


def test_the_uniform_prior_is_sparse_plus_rank_one_with_the_documented_parts() -> None:
    counts = sp.csr_array(np.array([[3.0, 1.0, 0.0, 0.0], [0, 0, 0, 0], [0, 0, 0, 0], [0] * 4]))
    est = estimate_matrix(counts, 2, EstimatorConfig("bayes", alpha=0.5), layout="sparse")
    op = est.matrix
    assert isinstance(op, SparsePlusRankOne)
    w0 = 1.0 / (4.0 + 0.5 * 4)
    np.testing.assert_array_equal(op.weights, np.ones(4))
    np.testing.assert_allclose(op.spread, [0.5 * w0, 0.0, 0.0, 0.0])  # s2 unseen: a self-loop
    np.testing.assert_allclose(op.sparse.toarray()[0], [3 * w0, w0, 0, 0])
    assert op.sparse.toarray()[1:].tolist() == np.eye(4)[1:].tolist()
    assert est.unseen == (1,) and est.prior_dominated == ()  # alpha |S| = 2 < 4 observed


def test_prior_dominated_rows() -> None:
    counts = np.zeros((5, 5))
    counts[0, 1] = 2.0  # alpha |S| = 5 > 2: the prior outweighs the data
    counts[1, 2] = 9.0  # 5 < 9
    counts[2, 3] = 5.0  # equal: not exceeded
    est = estimate_matrix(counts, 4, EstimatorConfig("bayes", alpha=1.0))
    assert est.unseen == (3,) and est.prior_dominated == (0,)
    observed = make_pseudo_counts(
        4, 5, EstimatorConfig("bayes", support="observed"), support=sp.csr_array(counts[:4] > 0)
    )
    assert observed.mass().tolist() == [1.0, 1.0, 1.0, 0.0]
    assert estimate_matrix(counts, 4, EstimatorConfig("mle")).prior_dominated == ()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"support": "near"}, "prior support must be all, possible or observed, got 'near'"),
        ({"name": "mle", "support": "observed"}, "prior support 'observed' needs the bayes"),
    ],
)
def test_bad_support_config(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(OptionError, match=match):
        EstimatorConfig(**kwargs)  # type: ignore[arg-type]


def test_rank_one_rows_with_negative_entries_or_bad_sums_are_named() -> None:
    bad = SparsePlusRankOne(sp.csr_array(np.array([[0.5, -0.1], [0.0, 1.0]])), [0.1, 0.0], [1, 1])
    with pytest.raises(NotStochasticError, match=r"row for state 's1' has a negative or NaN"):
        validate_stochastic(bad, ("s1", "f1"))
    off = SparsePlusRankOne(sp.csr_array(np.array([[0.5, 0.0], [0.0, 1.0]])), [0.2, 0.0], [1, 1])
    with pytest.raises(NotStochasticError, match=r"row for state 's1' sums to 0.9"):
        validate_stochastic(off, ("s1", "f1"))
    validate_stochastic(off, ("s1", "f1"), n_rows=0)
