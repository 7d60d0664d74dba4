"""A transition matrix ``S + u v^T``: sparse observations plus a prior spread over every state.

The Bayes estimate with a symmetric Dirichlet prior over all ``N`` states has no zero entry,
``P_ij = (c_ij + alpha) / (n_i + alpha N)``, so stored explicitly it costs ``N^2``. Written as
``diag(w) C + (alpha w) 1^T`` with ``w_i = 1 / (n_i + alpha N)`` it is a sparse matrix plus a
rank-one term, and every product the engine needs costs ``nnz(C) + N``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import ModelError
from save_odd.lazy import scipy_sparse as sp

__all__ = ["SparsePlusRankOne"]


@dataclass(frozen=True, eq=False)
class SparsePlusRankOne:
    """The square matrix ``sparse + outer(spread, weights)``, never materialised.

    Row ``i`` is ``sparse[i] + spread[i] * weights``: for the uniform Dirichlet prior
    ``weights`` is all ones and ``spread[i]`` is the prior's probability of each single state
    from ``i`` (zero for failures and sinks, whose rows are explicit self-loops).

    Attributes:
        sparse: (n, n) CSR float64 part (sorted indices, no stored zeros).
        spread: (n,) left vector ``u``, non-negative.
        weights: (n,) right vector ``v``, non-negative.
    """

    sparse: sp.csr_array
    spread: npt.NDArray[np.float64]
    weights: npt.NDArray[np.float64]

    __array_ufunc__ = None  # ``ndarray @ op`` defers to :meth:`__rmatmul__`

    def __post_init__(self) -> None:
        csr = self.sparse
        if not (isinstance(csr, sp.csr_array) and csr.dtype == np.float64):
            csr = sp.csr_array(csr, dtype=np.float64)
        if csr.ndim != 2 or csr.shape[0] != csr.shape[1]:
            raise ModelError(f"the sparse part must be square, got shape {csr.shape}")
        if not (csr.data.all() and csr.has_sorted_indices):  # stored zeros, or unsorted
            csr = sp.csr_array(csr, copy=True)  # the caller's arrays stay as they are
            csr.eliminate_zeros()
            csr.sort_indices()
        n = csr.shape[0]
        spread = np.array(self.spread, dtype=np.float64).reshape(-1)
        weights = np.array(self.weights, dtype=np.float64).reshape(-1)
        for name, vec in (("spread", spread), ("weights", weights)):
            if vec.shape != (n,):
                raise ModelError(f"{name} has {vec.size} entries, expected {n}")
            if not (np.isfinite(vec).all() and (vec >= 0).all()):
                raise ModelError(f"{name} must be finite and non-negative")
            vec.setflags(write=False)
        object.__setattr__(self, "sparse", csr)
        object.__setattr__(self, "spread", spread)
        object.__setattr__(self, "weights", weights)

    @classmethod
    def uniform(
        cls, sparse: Any, spread: npt.ArrayLike, *, weights: npt.ArrayLike | None = None
    ) -> SparsePlusRankOne:
        """``sparse + outer(spread, 1)`` (or ``weights`` instead of ones)."""
        csr = sp.csr_array(sparse, dtype=np.float64)
        w = np.ones(csr.shape[0]) if weights is None else weights
        return cls(csr, np.asarray(spread, dtype=np.float64), np.asarray(w, dtype=np.float64))

    # -- array-like surface --------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(n, n)."""
        n = int(self.sparse.shape[0])
        return (n, n)

    @property
    def ndim(self) -> int:
        """2, like a matrix."""
        return 2

    @property
    def dtype(self) -> np.dtype[np.float64]:
        """float64."""
        return np.dtype(np.float64)

    @property
    def nnz(self) -> int:
        """Entries stored: the sparse part's non-zeros plus the two vectors."""
        return int(self.sparse.nnz) + 2 * self.shape[0]

    @property
    def dense_rows(self) -> npt.NDArray[np.bool_]:
        """Rows with a rank-one part (every column with weight > 0 is reachable from them)."""
        return np.asarray(self.spread > 0.0)

    def count_nonzero(self) -> int:
        """Non-zero entries of the full matrix, counted without forming it."""
        support = self.weights > 0.0
        rows = self.dense_rows
        csr = self.sparse
        row_of = np.repeat(np.arange(self.shape[0]), np.diff(csr.indptr))
        # Entries of the sparse part outside the rank-one part's support of their row.
        extra = int(np.count_nonzero(~(rows[row_of] & support[csr.indices])))
        return int(rows.sum()) * int(support.sum()) + extra

    def row_sums(self) -> npt.NDArray[np.float64]:
        """Each row's sum."""
        sums = np.asarray(self.sparse.sum(axis=1), dtype=np.float64).ravel()
        return np.asarray(sums + self.spread * float(self.weights.sum()), dtype=np.float64)

    def __matmul__(self, other: Any) -> npt.NDArray[np.float64]:
        """``P @ x`` for a vector (n,) or a block of columns (n, m)."""
        x = np.asarray(other, dtype=np.float64)
        out = np.asarray(self.sparse @ x, dtype=np.float64)
        if x.ndim == 1:
            return out + self.spread * float(self.weights @ x)
        return out + np.outer(self.spread, self.weights @ x)

    def __rmatmul__(self, other: Any) -> npt.NDArray[np.float64]:
        """``y @ P`` for a row vector (n,) or a block of rows (m, n)."""
        y = np.asarray(other, dtype=np.float64)
        out = np.asarray(y @ self.sparse, dtype=np.float64)
        if y.ndim == 1:
            return out + float(y @ self.spread) * self.weights
        return out + np.outer(y @ self.spread, self.weights)

    def row(self, i: int) -> npt.NDArray[np.float64]:
        """Row ``i`` as a dense vector (n entries)."""
        out = self.spread[i] * self.weights
        lo, hi = int(self.sparse.indptr[i]), int(self.sparse.indptr[i + 1])
        out[self.sparse.indices[lo:hi]] += self.sparse.data[lo:hi]
        return np.asarray(out, dtype=np.float64)

    def toarray(self) -> npt.NDArray[np.float64]:
        """The full dense matrix (n^2 floats: callers check the memory first)."""
        out = np.outer(self.spread, self.weights)
        out += self.sparse.toarray()
        return out

    def tocsr(self) -> sp.csr_array:
        """The full matrix as CSR (as many entries as :meth:`count_nonzero`; check first)."""
        rows = np.flatnonzero(self.dense_rows)
        cols = np.flatnonzero(self.weights > 0.0)
        low = sp.csr_array(
            (
                np.outer(self.spread[rows], self.weights[cols]).ravel(),
                (np.repeat(rows, cols.size), np.tile(cols, rows.size)),
            ),
            shape=self.shape,
        )
        out = sp.csr_array(self.sparse + low)
        out.sort_indices()
        return out

    # -- derived matrices ---------------------------------------------------------------------
    def with_rows(
        self,
        index: npt.ArrayLike,
        rows: Any,
        spread: npt.ArrayLike,
    ) -> SparsePlusRankOne:
        """A copy whose rows ``index`` are ``rows[k] + spread[k] * weights``.

        Args:
            index: Row indices to replace (distinct).
            rows: (len(index), n) new sparse parts (any scipy.sparse or ndarray).
            spread: (len(index),) new rank-one coefficients.
        """
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        n = self.shape[0]
        new_rows = sp.csr_array(rows, dtype=np.float64, shape=(idx.size, n))
        keep = np.ones(n)
        keep[idx] = 0.0
        placed = sp.csr_array((np.ones(idx.size), (idx, np.arange(idx.size))), shape=(n, idx.size))
        sparse = sp.csr_array(sp.diags_array(keep) @ self.sparse + placed @ new_rows)
        u = np.array(self.spread)
        u[idx] = np.asarray(spread, dtype=np.float64).reshape(-1)
        return SparsePlusRankOne(sparse, u, self.weights)

    def with_absorbing(self, index: npt.ArrayLike) -> SparsePlusRankOne:
        """A copy where states ``index`` are absorbing (a self-loop of 1, no rank-one part)."""
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        loops = sp.csr_array(
            (np.ones(idx.size), (np.arange(idx.size), idx)), shape=(idx.size, self.shape[0])
        )
        return self.with_rows(idx, loops, np.zeros(idx.size))

    def restricted(self, index: npt.ArrayLike) -> SparsePlusRankOne:
        """The square block ``P[index][:, index]`` in the same form."""
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        block = sp.csr_array(self.sparse[idx][:, idx])
        return SparsePlusRankOne(block, self.spread[idx], self.weights[idx])

    def transposed_products(self) -> SparsePlusRankOne:
        """The transpose ``S^T + v u^T`` in the same form (for forward products)."""
        return SparsePlusRankOne(sp.csr_array(self.sparse.T), self.weights, self.spread)
