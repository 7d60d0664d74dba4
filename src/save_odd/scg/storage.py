"""How a model's matrices are stored: the one dense-or-sparse rule, count storage, row edits."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from save_odd.errors import ModelError
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = [
    "DENSE_DENSITY",
    "DENSE_STATES",
    "RANK_ONE_STATES",
    "CountMode",
    "Counts",
    "Layout",
    "Matrix",
    "checked_counts",
    "choose_storage",
    "count_row",
    "count_storage",
    "make_absorbing",
    "replace_count_row",
    "replace_csr_row",
    "replace_csr_rows",
    "row_entries",
    "storage_layout",
    "top_transitions",
]

Matrix: TypeAlias = "npt.NDArray[np.float64] | sp.csr_array | SparsePlusRankOne"
"""A transition matrix: dense, CSR, or sparse plus a rank-one term (the uniform prior's form)."""
CountMode: TypeAlias = Literal["ticks", "changes"]
"""How traces are counted: every time step, or only the steps where the situation changes."""

Layout = Literal["dense", "sparse"]
"""How a transition matrix is stored and multiplied: numpy (BLAS) or scipy CSR."""

DENSE_STATES = 256
"""Models with at most this many states are always dense."""
DENSE_DENSITY = 0.2
"""Larger models at or above this fraction of non-zeros are dense, those below it CSR."""
RANK_ONE_STATES = 96
"""A sparse-plus-rank-one matrix (the Bayes estimate's own form) of at least this many states
stays so when its explicit part is sparse: its products cost non-zeros plus states, against
states squared. The estimator makes that form below :data:`DENSE_STATES` only when asked
(``layout="sparse"``), as the runtime does for the models it checks again and again; there the
compiled loop (:data:`save_odd.engine.dispatch.ONE_CALL_STEP_WORK`) checks a 202-state model
2.5 times as fast as the dense one, 1.7-3.1 times at 100-250 situations
(``benchmarks/results/small-loops.json``)."""
Counts: TypeAlias = "npt.NDArray[np.float64] | sp.csr_array"
"""Observed transition counts: dense or CSR, as :func:`storage_layout` says."""


def storage_layout(matrix: Any) -> Layout:
    """The one dense-or-sparse rule: the model's storage and the engine's ``auto`` layout.

    Dense (numpy, BLAS) for models with at most :data:`DENSE_STATES` states or at least
    :data:`DENSE_DENSITY` non-zeros, CSR otherwise: the thresholds the native kernels were
    tuned with (``benchmarks/engine.py``; README, engine section). Stored zeros of a sparse
    matrix do not count.

    A :class:`~save_odd.scg.lowrank.SparsePlusRankOne` is judged by its explicit part (its
    rank-one part costs two vectors, whatever its fill), and is dense only below
    :data:`RANK_ONE_STATES` states.

    Args:
        matrix: A square matrix (ndarray, nested sequence, any scipy.sparse array, or
            sparse plus rank-one).

    Returns:
        ``"dense"`` or ``"sparse"``.

    Example:
        >>> storage_layout(np.eye(300)), storage_layout(np.ones((300, 300)))
        ('sparse', 'dense')
    """
    small = DENSE_STATES
    if isinstance(matrix, SparsePlusRankOne):
        matrix, small = matrix.sparse, RANK_ONE_STATES - 1
    n = int(matrix.shape[0] if issparse(matrix) else np.shape(matrix)[0])
    if n <= small:
        return "dense"
    nnz = int(matrix.count_nonzero()) if issparse(matrix) else int(np.count_nonzero(matrix))
    return "dense" if nnz >= DENSE_DENSITY * n * n else "sparse"


def choose_storage(matrix: Matrix) -> Matrix:
    """The matrix stored as :func:`storage_layout` says: float64 C-contiguous ndarray or CSR.

    A sparse plus rank-one matrix stays so when sparse (dense: it is made dense).

    Args:
        matrix: A square transition matrix (ndarray, scipy.sparse or sparse plus rank-one).

    Returns:
        The same matrix when it is already stored that way, a converted copy otherwise.
    """
    if isinstance(matrix, SparsePlusRankOne):
        return matrix if storage_layout(matrix) == "sparse" else matrix.toarray()
    if storage_layout(matrix) == "sparse":
        if isinstance(matrix, sp.csr_array) and matrix.dtype == np.float64:
            return matrix
        return sp.csr_array(matrix, dtype=np.float64)
    if not isinstance(matrix, np.ndarray):
        return np.asarray(matrix.toarray(), dtype=np.float64)
    return np.ascontiguousarray(matrix, dtype=np.float64)


def count_storage(counts: Any) -> Counts:
    """Counts stored as :func:`storage_layout` says: a float64 ndarray or CSR (sorted, no zeros).

    Args:
        counts: A square count matrix (ndarray or any scipy.sparse).

    Returns:
        The counts themselves when already stored so, else a converted copy.
    """
    if storage_layout(counts) == "dense":
        if issparse(counts):
            return np.asarray(counts.toarray(), dtype=np.float64)
        if isinstance(counts, np.ndarray) and counts.dtype == np.float64:
            return counts
        return np.array(counts, dtype=np.float64)
    sorted_csr = isinstance(counts, sp.csr_array) and counts.has_sorted_indices
    if sorted_csr and counts.dtype == np.float64:
        return counts
    csr = sp.csr_array(counts, dtype=np.float64, copy=True)
    csr.sum_duplicates()
    csr.eliminate_zeros()
    csr.sort_indices()
    return csr


def checked_counts(counts: Any, n_states: int, states: Sequence[str]) -> Counts:
    """Validated counts in their storage: shape, finite, non-negative, row sums finite."""
    if issparse(counts):
        if counts.shape != (n_states, n_states):
            raise ModelError(f"counts have shape {counts.shape}, expected {(n_states, n_states)}")
        csr = sp.csr_array(counts, dtype=np.float64, copy=True)
        csr.sum_duplicates()
        data = csr.data
    else:
        dense = np.array(counts, dtype=np.float64)
        if dense.shape != (n_states, n_states):
            raise ModelError(f"counts have shape {dense.shape}, expected {(n_states, n_states)}")
        data = dense
    if not (data >= 0).all() or not np.isfinite(data).all():
        raise ModelError("counts must be finite non-negative numbers")
    stored = csr if issparse(counts) else dense
    with np.errstate(over="ignore"):
        sums = np.asarray(stored.sum(axis=1), dtype=np.float64).ravel()
    overflow = np.flatnonzero(~np.isfinite(sums))
    if overflow.size:
        raise ModelError(f"the counts out of {states[int(overflow[0])]!r} overflow when summed")
    return count_storage(stored)


def count_row(counts: Counts, i: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Sorted columns and values of the non-zero counts of row ``i``."""
    if isinstance(counts, np.ndarray):
        cols = np.flatnonzero(counts[i]).astype(np.int64)
        return cols, np.array(counts[i, cols], dtype=np.float64)
    lo, hi = int(counts.indptr[i]), int(counts.indptr[i + 1])
    cols = counts.indices[lo:hi].astype(np.int64)
    order = np.argsort(cols, kind="stable")
    return cols[order], np.array(counts.data[lo:hi][order], dtype=np.float64)


def replace_csr_row(
    csr: sp.csr_array, i: int, cols: npt.NDArray[np.int64], vals: npt.NDArray[np.float64]
) -> sp.csr_array:
    """A copy of ``csr`` whose row ``i`` is ``cols, vals`` (sorted): one pass over the arrays."""
    return replace_csr_rows(csr, [(i, cols, vals)])


def replace_csr_rows(
    csr: sp.csr_array,
    rows: Sequence[tuple[int, npt.NDArray[np.int64], npt.NDArray[np.float64]]],
) -> sp.csr_array:
    """A copy of ``csr`` with each ``(i, cols, vals)`` as row ``i``, in one pass over the arrays.

    The rows are distinct (else :class:`ModelError`), their columns sorted; however many change,
    the arrays are copied once.

    >>> m = replace_csr_rows(sp.csr_array(np.eye(3)), [(2, np.array([0]), np.array([5.0]))])
    >>> m.toarray().tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 0.0, 0.0]]
    """
    if len({row[0] for row in rows}) != len(rows):
        raise ModelError("rows to replace must be distinct")
    lengths = np.diff(csr.indptr).astype(np.int64)
    indices: list[npt.NDArray[Any]] = []
    data: list[npt.NDArray[np.float64]] = []
    done = 0
    for i, cols, vals in sorted(rows, key=lambda row: row[0]):
        lo, hi = int(csr.indptr[i]), int(csr.indptr[i + 1])
        indices += [csr.indices[done:lo], cols.astype(csr.indices.dtype)]
        data += [csr.data[done:lo], vals.astype(np.float64)]
        lengths[i] = cols.size
        done = hi
    indices.append(csr.indices[done:])
    data.append(csr.data[done:])
    indptr = np.zeros(lengths.size + 1, dtype=np.int64)
    np.cumsum(lengths, out=indptr[1:])
    return sp.csr_array((np.concatenate(data), np.concatenate(indices), indptr), shape=csr.shape)


def replace_count_row(
    counts: Counts, i: int, cols: npt.NDArray[np.int64], vals: npt.NDArray[np.float64]
) -> Counts:
    """A copy of the counts with row ``i`` replaced, in the same storage."""
    if isinstance(counts, np.ndarray):
        out = np.array(counts, dtype=np.float64)
        out[i] = 0.0
        out[i, cols] = vals
        return out
    return replace_csr_row(counts, i, cols, vals)


def row_entries(
    matrix: Matrix, rows: Sequence[int]
) -> list[tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]]:
    """Columns and values of the non-zero entries of each row."""
    if isinstance(matrix, SparsePlusRankOne):
        explicit = iter(row_entries(matrix.sparse, [i for i in rows if matrix.spread[i] <= 0.0]))
        out = []
        for i in rows:
            if matrix.spread[i] > 0.0:  # only in a malformed model: read the whole row
                full = matrix.row(i)
                cols = np.flatnonzero(full)
                out.append((cols.astype(np.int64), full[cols]))
            else:
                out.append(next(explicit))
        return out
    if isinstance(matrix, np.ndarray):
        out = []
        for i in rows:
            cols = np.flatnonzero(matrix[i])
            out.append((cols, matrix[i, cols]))
        return out
    csr = matrix if isinstance(matrix, sp.csr_array) else sp.csr_array(matrix)
    out = []
    for i in rows:
        lo, hi = int(csr.indptr[i]), int(csr.indptr[i + 1])
        keep = csr.data[lo:hi] != 0
        out.append((csr.indices[lo:hi][keep].astype(np.int64), csr.data[lo:hi][keep]))
    return out


def make_absorbing(matrix: Matrix, idx: npt.NDArray[np.int64]) -> Matrix:
    """A copy where states ``idx`` are absorbing (a self-loop of 1), in the same storage."""
    if idx.size == 0:
        return matrix
    if isinstance(matrix, SparsePlusRankOne):
        return matrix.with_absorbing(idx)
    if issparse(matrix):
        keep = np.ones(matrix.shape[0])
        keep[idx] = 0.0
        diag = np.zeros(matrix.shape[0])
        diag[idx] = 1.0
        out = sp.diags_array(keep) @ matrix + sp.diags_array(diag)
        out = sp.csr_array(out)
        out.eliminate_zeros()
        return out
    out = np.array(matrix)
    out[idx] = 0.0
    out[idx, idx] = 1.0
    return out


def top_transitions(matrix: Matrix, k: int, count: int) -> list[list[tuple[int, float]]]:
    """The ``count`` most probable transitions of each of the first ``k`` rows, without N^2 work.

    A rank-one part is read from the order of its row vector, computed once, so a row costs its
    explicit entries plus ``count``, never the number of states.

    Args:
        matrix: Dense, CSR or sparse plus rank-one.
        k: Rows to read (the situations).
        count: Transitions per row (at most).

    Returns:
        Per row, ``(target index, probability)`` pairs with probability > 0, most probable first,
        ties by target index.
    """
    count = max(0, count)
    if isinstance(matrix, np.ndarray):
        out: list[list[tuple[int, float]]] = []
        for i in range(k):
            targets = np.flatnonzero(matrix[i] > 0.0)
            values = np.asarray(matrix[i, targets], dtype=np.float64)
            order = np.lexsort((targets, -values))[:count]
            out.append([(int(targets[j]), float(values[j])) for j in order])
        return out
    op = matrix if isinstance(matrix, SparsePlusRankOne) else None
    csr = sp.csr_array(op.sparse if op is not None else matrix)
    nnz = int(csr.indptr[k])
    rows = np.repeat(np.arange(k, dtype=np.int64), np.diff(csr.indptr[: k + 1]))
    cols = csr.indices[:nnz].astype(np.int64)
    vals = np.asarray(csr.data[:nnz], dtype=np.float64)
    if op is not None and count:
        u, v = op.spread[:k], op.weights
        vals = vals + u[rows] * v[cols]
        ranked = np.lexsort((np.arange(v.size), -v))
        ranked = ranked[v[ranked] > 0.0]
        dense_rows = np.flatnonzero(u > 0.0)
        # Outside its explicit entries a row is u_i * v: its best are the best of v, so
        # the first (count + explicit entries) of v's order always hold the row's top.
        take = np.minimum(count + np.diff(csr.indptr)[dense_rows], ranked.size)
        cand_rows = np.repeat(dense_rows, take)
        starts = np.cumsum(take) - take
        cand_cols = ranked[np.arange(int(take.sum())) - np.repeat(starts, take)]
        n = int(matrix.shape[0])
        outside = ~np.isin(cand_rows * n + cand_cols, rows * n + cols)
        cand_rows, cand_cols = cand_rows[outside], cand_cols[outside]
        rows = np.concatenate([rows, cand_rows])
        cols = np.concatenate([cols, cand_cols])
        vals = np.concatenate([vals, u[cand_rows] * v[cand_cols]])
    keep = vals > 0.0
    rows, cols, vals = rows[keep], cols[keep], vals[keep]
    order = np.lexsort((cols, -vals, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    first = np.searchsorted(rows, np.arange(k + 1))
    rank = np.arange(rows.size) - first[rows]
    top = rank < count
    rows, cols, vals = rows[top], cols[top], vals[top]
    bounds = np.searchsorted(rows, np.arange(k + 1))
    col_list, val_list = cols.tolist(), vals.tolist()
    return [
        list(
            zip(
                col_list[bounds[i] : bounds[i + 1]],
                val_list[bounds[i] : bounds[i + 1]],
                strict=True,
            )
        )
        for i in range(k)
    ]
