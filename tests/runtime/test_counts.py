"""OnlineCounts: dense and sparse counts take transitions as observe counts them."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st

from save_odd.runtime.counts import OnlineCounts


@given(st.integers(0, 10_000), st.integers(2, 8), st.integers(0, 12))
def test_dense_and_sparse_counts_agree_and_undo(seed: int, n: int, moves: int) -> None:
    rng = np.random.default_rng(seed)
    start = rng.integers(0, 3, (n, n)).astype(float) * (rng.random((n, n)) < 0.4)
    dense, sparse, expected = OnlineCounts(start), OnlineCounts(sp.csr_array(start)), start.copy()
    saved = []
    for _ in range(moves):
        i, j = int(rng.integers(n)), int(rng.integers(n))
        saved.append((dense.count(i, j, 0.9), sparse.count(i, j, 0.9)))
        expected[i] *= 0.9
        expected[i, j] += 1.0
        assert np.array_equal(dense.matrix(), expected)
        merged = sparse.matrix()
        assert isinstance(merged, sp.csr_array)
        assert np.array_equal(merged.toarray(), expected)
        assert sparse.equals(expected) and dense.equals(sp.csr_array(expected))
    for a, b in reversed(saved):
        dense.restore(a)
        sparse.restore(b)
    assert np.array_equal(dense.matrix(), start)
    assert sparse.equals(start)


def test_a_sparse_row_change_does_not_touch_the_stored_counts() -> None:
    stored = sp.csr_array(np.array([[1.0, 0.0], [0.0, 2.0]]))
    counts = OnlineCounts(stored)
    counts.count(0, 1, 0.5)
    assert stored.toarray().tolist() == [[1.0, 0.0], [0.0, 2.0]]
    assert sp.csr_array(counts.matrix()).toarray().tolist() == [[0.5, 1.0], [0.0, 2.0]]
    assert not counts.equals(stored)
