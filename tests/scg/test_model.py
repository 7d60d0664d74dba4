from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import AugmentedSCG, UnknownLabelError, UnknownStateError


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


def test_sparse_storage_chosen_for_large_sparse() -> None:
    n = 2000
    P = sp.random_array((n, n), density=0.002, random_state=0, format="csr") + sp.eye_array(n)
    P = sp.csr_array(P / P.sum(axis=1)[:, None])
    scg = AugmentedSCG.from_matrix(P, states=[f"s{i + 1}" for i in range(n)])
    assert scg.is_sparse
    sunk = scg.with_sinks(["s3"])
    assert sunk.is_sparse and sunk.matrix[[2]].toarray()[0, 2] == 1.0
    assert np.allclose(sunk.matrix.sum(axis=1), 1.0)


def _ring(n: int, width: int) -> np.ndarray:
    """An (n, n) stochastic matrix with ``width`` non-zeros per row (``width * n`` in all)."""
    P = np.zeros((n, n))
    for k in range(width):
        P[np.arange(n), (np.arange(n) + k) % n] = 1.0 / width
    return P


@pytest.mark.parametrize(
    ("n", "width", "layout"),
    [
        (256, 1, "dense"),  # small models are dense whatever their fill
        (257, 1, "sparse"),
        (257, 257, "dense"),
        (1000, 200, "dense"),  # exactly 20 % non-zeros
        (1000, 199, "sparse"),
        (1000, 50, "sparse"),  # 5 %: the old model rule kept this dense, the engine made it CSR
        (2000, 10, "sparse"),
    ],
)
def test_storage_layout_thresholds(n: int, width: int, layout: str) -> None:
    from save_odd.scg.model import storage_layout

    P = _ring(n, width)
    assert storage_layout(P) == layout
    assert storage_layout(sp.csr_array(P)) == layout
    assert storage_layout(sp.coo_matrix(P)) == layout


def test_storage_layout_ignores_stored_zeros() -> None:
    from save_odd.scg.model import storage_layout

    P = sp.csr_array(_ring(300, 100))
    assert storage_layout(P) == "dense"  # 33 %
    P.data[P.indices % 3 != 0] = 0.0  # stored, but zero: about 11 %
    assert P.nnz == 300 * 100 and storage_layout(P) == "sparse"


@settings(max_examples=30, deadline=None)
@given(n=st.integers(250, 420), width=st.integers(1, 120), sparse_in=st.booleans())
def test_models_are_stored_as_the_engine_multiplies_them(
    n: int, width: int, sparse_in: bool
) -> None:
    from save_odd.engine.native import prepare_matrix
    from save_odd.scg.model import storage_layout

    P = _ring(n, width)
    states = [f"s{i}" for i in range(n)]
    scg = AugmentedSCG.from_matrix(sp.csr_array(P) if sparse_in else P, states=states)
    assert scg.is_sparse == (storage_layout(P) == "sparse")
    prepared = prepare_matrix(scg.matrix)
    assert sp.issparse(prepared) == scg.is_sparse
    if not scg.is_sparse:
        assert prepared is scg.matrix  # no copy: the engine keeps the model's own array
    sunk = scg.with_sinks(states[: n // 2])  # fewer non-zeros: the copy's storage is decided again
    assert sunk.is_sparse == (storage_layout(sunk.dense_matrix()) == "sparse")
    np.testing.assert_array_equal(sunk.dense_matrix()[n // 2 :], P[n // 2 :])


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
