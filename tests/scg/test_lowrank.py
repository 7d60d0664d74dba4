"""SparsePlusRankOne against the dense matrix it stands for."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st

from save_odd.errors import ModelError
from save_odd.scg.lowrank import SparsePlusRankOne


def _random(seed: int, n: int) -> SparsePlusRankOne:
    rng = np.random.default_rng(seed)
    counts = sp.random_array((n, n), density=0.3, rng=rng) * 10
    alpha = float(rng.uniform(0.01, 2.0))
    w = 1.0 / (np.asarray(counts.sum(axis=1)).ravel() + alpha * n)
    return SparsePlusRankOne.uniform(sp.diags_array(w) @ counts, alpha * w)


@given(st.integers(0, 10_000), st.integers(1, 12), st.integers(1, 3))
def test_products_rows_and_conversions_match_the_dense_matrix(seed: int, n: int, m: int) -> None:
    op = _random(seed, n)
    dense = op.toarray()
    np.testing.assert_allclose(dense.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(op.row_sums(), 1.0, atol=1e-12)
    x = np.random.default_rng(seed + 1).uniform(size=(n, m))
    np.testing.assert_allclose(op @ x, dense @ x, atol=1e-12)
    np.testing.assert_allclose(op @ x[:, 0], dense @ x[:, 0], atol=1e-12)
    np.testing.assert_allclose(x.T @ op, x.T @ dense, atol=1e-12)
    np.testing.assert_allclose(x[:, 0] @ op, x[:, 0] @ dense, atol=1e-12)
    np.testing.assert_allclose(op.tocsr().toarray(), dense, atol=1e-15)
    assert op.count_nonzero() == np.count_nonzero(dense)
    for i in range(n):
        np.testing.assert_allclose(op.row(i), dense[i], atol=1e-15)
    idx = np.arange(0, n, 2)
    np.testing.assert_allclose(op.restricted(idx).toarray(), dense[np.ix_(idx, idx)], atol=1e-15)
    np.testing.assert_allclose(op.transposed_products().toarray(), dense.T, atol=1e-15)
    sunk = op.with_absorbing(idx).toarray()
    expected = dense.copy()
    expected[idx] = 0.0
    expected[idx, idx] = 1.0
    np.testing.assert_allclose(sunk, expected, atol=1e-15)


def test_with_rows_replaces_only_those_rows() -> None:
    op = _random(3, 5)
    new = op.with_rows([1], np.array([[0.0, 0.5, 0.0, 0.0, 0.0]]), [0.1])
    dense, before = new.toarray(), op.toarray()
    np.testing.assert_allclose(dense[1], [0.1, 0.6, 0.1, 0.1, 0.1])
    np.testing.assert_allclose(np.delete(dense, 1, axis=0), np.delete(before, 1, axis=0))


@pytest.mark.parametrize(
    ("sparse", "spread", "weights", "message"),
    [
        (np.zeros((2, 3)), np.zeros(2), np.ones(2), "square"),
        (np.zeros((2, 2)), np.zeros(3), np.ones(2), "spread has 3 entries"),
        (np.zeros((2, 2)), np.array([-1.0, 0.0]), np.ones(2), "spread must be finite"),
        (np.zeros((2, 2)), np.zeros(2), np.array([np.nan, 1.0]), "weights must be finite"),
    ],
)
def test_bad_parts_are_model_errors(
    sparse: np.ndarray, spread: np.ndarray, weights: np.ndarray, message: str
) -> None:
    with pytest.raises(ModelError, match=message):
        SparsePlusRankOne(sp.csr_array(sparse), spread, weights)
