from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.engine import backward_reachable, prob0, prob01, prob1, transition_graph
from save_odd.scg.synthetic import random_scg, rank_one_scg


def test_chain() -> None:
    # 0 -> 1 -> 2(target), 3 -> 3 (trap), 0 -> 3
    P = np.array(
        [[0.0, 0.5, 0.0, 0.5], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    )
    g = transition_graph(P)
    target = np.array([False, False, True, False])
    every = np.ones(4, bool)
    assert backward_reachable(g, target, every).tolist() == [True, True, True, False]
    zero, one = prob01(g, every, target)
    assert zero.tolist() == [False, False, False, True]
    assert one.tolist() == [False, True, True, False]
    # blocking state 1 with phi1 makes state 0 unable to reach the target
    left = np.array([True, False, True, True])
    assert prob0(g, left, target).tolist() == [True, True, False, True]
    assert backward_reachable(g, np.zeros(4, bool), every).tolist() == [False] * 4


def test_transition_graph_does_not_touch_the_matrix() -> None:
    import scipy.sparse as sp

    m = sp.csr_array(np.array([[0.5, 0.5], [0.0, 1.0]]))
    transition_graph(m)
    assert m.data.tolist() == [0.5, 0.5, 1.0]


@pytest.mark.parametrize("seed", range(5))
def test_against_long_horizon(seed: int) -> None:
    scg = random_scg(seed, 25, sparse=True, successors=3, self_loops=3, unreachable=2, sinks=2)
    P = scg.dense_matrix()
    g = transition_graph(P)
    rng = np.random.default_rng(seed)
    left = rng.random(scg.n_states) < 0.8
    right = scg.label("f1") | (rng.random(scg.n_states) < 0.05)
    x = right.astype(float)
    for _ in range(5000):
        x = np.where(right, 1.0, np.where(left, P @ x, 0.0))
    zero = prob0(g, left, right)
    one = prob1(g, left, right)
    assert np.all(x[zero] == 0.0)
    assert np.all(x[~zero] > 0.0)
    assert np.allclose(x[one], 1.0)
    assert np.all(x[~one] < 1.0 - 1e-9)


@settings(max_examples=60)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 25), support=st.integers(1, 8))
def test_rank_one_hub_graph_gives_the_dense_prob0_prob1(seed: int, n: int, support: int) -> None:
    model = rank_one_scg(seed, n, support=support, prior_rows=0.5, unseen=min(2, n), sinks=n // 4)
    op = model.matrix
    hub = transition_graph(op)
    assert hub.shape == (op.shape[0] + 1,) * 2
    assert hub.nnz <= op.sparse.nnz + 2 * op.shape[0]  # no N^2 edges
    plain = transition_graph(op.toarray())
    rng = np.random.default_rng(seed)
    for _ in range(3):
        left = rng.random(op.shape[0]) < 0.7
        right = rng.random(op.shape[0]) < 0.2
        for got, want in zip(prob01(hub, left, right), prob01(plain, left, right), strict=True):
            np.testing.assert_array_equal(got, want)
