from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from save_odd import AugmentedSCG, NotStochasticError, UnknownLabelError, UnknownStateError


def small() -> AugmentedSCG:
    P = [[0.5, 0.3, 0.2, 0.0], [0.1, 0.6, 0.0, 0.3], [0, 0, 1, 0], [0, 0, 0, 1]]
    return AugmentedSCG.from_matrix(
        P, states=["s1", "s2", "f1", "f2"], failures=["f1", "f2"], labels={"out_of_odd": ["s2"]}
    )


def test_from_matrix_and_labels() -> None:
    scg = small()
    assert scg.states == ("s1", "s2", "f1", "f2")
    assert scg.label("f1").tolist() == [False, False, True, False]
    assert scg.label("out_of_odd").tolist() == [False, True, False, False]
    with pytest.raises(UnknownLabelError, match=r"unknown label 'f9'; known labels: .*f1"):
        scg.label("f9")


def test_failures_reordered_last() -> None:
    P = np.array([[1.0, 0, 0], [0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    scg = AugmentedSCG.from_matrix(P, states=["f1", "s1", "s2"], failures=["f1"])
    assert scg.states == ("s1", "s2", "f1")
    assert scg.dense_matrix().tolist() == [[0.5, 0, 0.5], [0.3, 0.5, 0.2], [0, 0, 1]]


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


def test_with_sinks_and_observe() -> None:
    scg = small()
    sunk = scg.with_sinks(["s2"])
    assert sunk.sinks == ("s2",)
    assert sunk.dense_matrix()[1].tolist() == [0, 1, 0, 0]
    assert scg.dense_matrix()[1].tolist() == [0.1, 0.6, 0.0, 0.3]  # original untouched
    assert sunk.label("sink").tolist() == [False, True, False, False]
    with pytest.raises(UnknownStateError):
        scg.with_sinks(["s7"])


def test_observe_mle_and_forgetting() -> None:
    c = np.array([[2.0, 2.0, 0, 0], [0, 4.0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2"], failures=["f1", "f2"], estimator="mle"
    )
    new = scg.observe("s1", "f2", 4, forgetting=0.5)
    assert new.counts is not None and new.counts[0].tolist() == [1.0, 1.0, 0.0, 4.0]
    assert new.dense_matrix()[0].tolist() == [1 / 6, 1 / 6, 0.0, 4 / 6]
    assert scg.counts is not None and scg.counts[0, 3] == 0  # immutable


def test_observe_bayes_matches_batch() -> None:
    c = np.array([[2.0, 2.0, 1, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2"], failures=["f1", "f2"], estimator="bayes", alpha=0.5
    )
    assert scg.unseen == ("s2",)
    new = scg.observe("s2", "s1", 3)
    c2 = c.copy()
    c2[1, 0] += 3
    batch = AugmentedSCG.from_counts(
        c2, situations=["s1", "s2"], failures=["f1", "f2"], estimator="bayes", alpha=0.5
    )
    assert np.allclose(new.dense_matrix(), batch.dense_matrix(), atol=0, rtol=1e-15)
    assert new.unseen == ()


def test_bayes_posterior_mean() -> None:
    c = np.array([[3.0, 1.0, 0.0], [0, 0, 0], [0, 0, 0]])
    scg = AugmentedSCG.from_counts(c, situations=["s1", "s2"], failures=["f1"], alpha=1.0)
    assert scg.dense_matrix()[0].tolist() == [4 / 7, 2 / 7, 1 / 7]
    assert scg.dense_matrix()[1].tolist() == [0, 1, 0]  # unseen -> self-loop
    uni = AugmentedSCG.from_counts(c, situations=["s1", "s2"], failures=["f1"], unseen="uniform")
    assert np.allclose(uni.dense_matrix()[1], 1 / 3)


def test_informative_prior() -> None:
    prior = small()
    c = np.zeros((4, 4))
    c[0, 0] = 10
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2"], failures=["f1", "f2"], prior=prior, prior_weight=10
    )
    assert np.allclose(scg.dense_matrix()[0], [(10 + 5) / 20, 3 / 20, 2 / 20, 0])


def test_sparse_storage_chosen_for_large_sparse() -> None:
    n = 2000
    P = sp.random_array((n, n), density=0.002, random_state=0, format="csr") + sp.eye_array(n)
    P = sp.csr_array(P / P.sum(axis=1)[:, None])
    scg = AugmentedSCG.from_matrix(P, states=[f"s{i + 1}" for i in range(n)])
    assert scg.is_sparse
    sunk = scg.with_sinks(["s3"])
    assert sunk.is_sparse and sunk.matrix[[2]].toarray()[0, 2] == 1.0
    assert np.allclose(sunk.matrix.sum(axis=1), 1.0)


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


@pytest.mark.parametrize("sparse", [False, True])
def test_main_transitions_read_rows_without_a_dense_copy(
    sparse: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    from save_odd.engine.testing import random_scg

    scg = random_scg(5, 2000, sparse=sparse, successors=6)
    assert sp.issparse(scg.matrix) == sparse
    dense = scg.matrix.toarray() if sparse else np.asarray(scg.matrix)
    dense = dense.copy()
    dense[3, :] = 0.0  # a tie: equal probabilities come out by target index
    dense[3, [7, 2, 9]] = [0.25, 0.25, 0.5]
    scg = AugmentedSCG.from_matrix(
        sp.csr_array(dense) if sparse else dense,
        states=list(scg.states),
        failures=list(scg.failures),
    )
    monkeypatch.setattr(AugmentedSCG, "dense_matrix", lambda self: pytest.fail("made dense"))
    main = scg.main_transitions(4)
    assert len(main) == scg.n_situations
    assert main[3] == [(9, 0.5), (2, 0.25), (7, 0.25)]
    for i in (0, 17, 1999):
        order = np.argsort(-dense[i], kind="stable")[:4]
        assert main[i] == [(int(j), float(dense[i, j])) for j in order if dense[i, j] > 0]
    assert scg.main_transitions(0)[0] == []
