from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.analysis import gradient
from save_odd.analysis.gradient import LowRankGradient, ranking_key, top_transitions
from save_odd.errors import LimitError
from save_odd.scg.synthetic import rank_one_scg

SETTINGS = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def dense_ranking(P: np.ndarray, G: np.ndarray, count: int) -> list[tuple[int, int]]:
    centred = G - (P * G).sum(axis=1, keepdims=True)
    rows, cols = np.nonzero((P > 0) & (np.abs(centred) > 1e-15))
    order = np.lexsort((cols, rows, -ranking_key(centred[rows, cols])))[:count]
    return [(int(rows[k]), int(cols[k])) for k in order]


@SETTINGS
@given(st.integers(0, 2**31), st.integers(2, 30), st.integers(0, 4), st.integers(1, 12))
def test_the_ranking_equals_the_dense_one_in_every_storage(
    seed: int, n: int, rank: int, count: int
) -> None:
    rng = np.random.default_rng(seed)
    model = rank_one_scg(seed, n, support=max(2, n // 2), unseen=1)
    P = model.matrix.toarray()
    factors = LowRankGradient(rng.normal(size=(rank, P.shape[0])), rng.random((rank, P.shape[0])))
    G = factors.toarray()
    want = dense_ranking(P, G, count)
    for matrix in (P, sp.csr_array(P), model.matrix):
        got = top_transitions(matrix, factors, count)
        assert [(c.source, c.target) for c in got] == want
        for c in got:
            assert c.derivative == pytest.approx(G[c.source, c.target], abs=1e-12)
            assert c.probability == pytest.approx(P[c.source, c.target], rel=1e-15)


def test_small_blocks_stop_early_and_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    model = rank_one_scg(5, 200, support=150)
    P = model.matrix.toarray()
    rng = np.random.default_rng(5)
    factors = LowRankGradient(rng.random((3, P.shape[0])), rng.random((3, P.shape[0])))
    want = top_transitions(P, factors, 6)
    monkeypatch.setattr(gradient, "BLOCK_ENTRIES", 1)  # one row per block
    got = top_transitions(model.matrix, factors, 6)
    assert [(c.source, c.target) for c in got] == [(c.source, c.target) for c in want]
    np.testing.assert_allclose([c.shift for c in got], [c.shift for c in want], rtol=1e-12)
    assert [(c.source, c.target) for c in want] == dense_ranking(P, factors.toarray(), 6)


def test_factors_in_pieces_and_the_memory_check(monkeypatch: pytest.MonkeyPatch) -> None:
    from save_odd.io import memory

    rng = np.random.default_rng(0)
    g = LowRankGradient(rng.random((2, 5)), rng.random((2, 5)))
    dense = g.left.T @ g.right
    np.testing.assert_allclose(g.row(3), dense[3])
    rows, cols = np.array([0, 4, 2]), np.array([1, 1, 3])
    np.testing.assert_allclose(g.entries(rows, cols), dense[rows, cols])
    np.testing.assert_allclose(g.negated().toarray(), -dense)
    assert g.rank == 2 and g.n == 5
    assert not LowRankGradient.zeros(3).toarray().any()
    assert top_transitions(np.eye(3), LowRankGradient.zeros(3), 4) == []
    monkeypatch.setattr(memory, "available_memory", lambda: 100)
    with pytest.raises(LimitError, match=r"a dense 5 x 5 gradient needs 200 B"):
        g.toarray()
