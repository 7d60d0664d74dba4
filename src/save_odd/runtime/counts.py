"""The online transition counts: updated in place per transition, dense or sparse as stored."""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.model import Counts

__all__ = ["OnlineCounts", "SavedRow", "counted_row"]

SavedRow: TypeAlias = tuple[int, Any]
"""A row as it was before a transition: its index and what :meth:`OnlineCounts.restore` takes."""


def counted_row(
    cols: npt.NDArray[np.int64], vals: npt.NDArray[np.float64], j: int, forgetting: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """One sparse row (sorted columns) after a transition to ``j``: times ``forgetting``, +1.

    The inputs are not changed (a restore or a replay may still hold them).
    """
    vals = vals * forgetting
    k = int(np.searchsorted(cols, j))
    if k < cols.size and cols[k] == j:
        vals[k] += 1.0
        return cols, vals
    return np.insert(cols, k, j), np.insert(vals, k, 1.0)


class OnlineCounts:
    """Counts that take one transition at a time, as :meth:`AugmentedSCG.observe` counts it.

    Dense counts are changed in place (two row operations per transition). Sparse counts keep
    the stored CSR and the rows changed since as ``(columns, values)`` pairs, merged into a new
    CSR only when :meth:`matrix` is asked for: a transition costs its row, never ``N^2``. The
    operations (row times lambda, then plus one) are those of ``observe`` and of the knowledge
    base's replay, in the same order, so all three give the same bits.
    """

    def __init__(self, counts: Counts) -> None:
        self._dense: npt.NDArray[np.float64] | None = None
        self._csr: sp.csr_array | None = None
        if isinstance(counts, np.ndarray):
            self._dense = np.array(counts, dtype=np.float64)
        else:
            self._csr = sp.csr_array(counts, dtype=np.float64)
        self._rows: dict[int, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]] = {}

    @property
    def shape(self) -> tuple[int, int]:
        """(states, states)."""
        source: Any = self._dense if self._dense is not None else self._csr
        return (int(source.shape[0]), int(source.shape[1]))

    def _row(self, i: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        if i in self._rows:
            return self._rows[i]
        csr = self._csr
        assert csr is not None
        lo, hi = int(csr.indptr[i]), int(csr.indptr[i + 1])
        cols = csr.indices[lo:hi].astype(np.int64)
        order = np.argsort(cols, kind="stable")
        return cols[order], np.asarray(csr.data[lo:hi][order], dtype=np.float64)

    def count(self, i: int, j: int, forgetting: float) -> SavedRow:
        """Count one transition ``i -> j``; return the row as it was (for :meth:`restore`)."""
        if self._dense is not None:
            saved = self._dense[i].copy()
            self._dense[i] *= forgetting
            self._dense[i, j] += 1.0
            return (i, saved)
        cols, vals = self._row(i)
        saved_row = (cols, vals) if i in self._rows else None
        self._rows[i] = counted_row(cols, vals, j, forgetting)
        self._merged = None
        return (i, saved_row)

    def restore(self, saved: SavedRow) -> None:
        """Put back a row returned by :meth:`count`."""
        i, row = saved
        if self._dense is not None:
            self._dense[i] = row
        elif row is None:
            self._rows.pop(i, None)
        else:
            self._rows[i] = row
        self._merged = None

    _merged: sp.csr_array | None = None

    def matrix(self) -> Counts:
        """The counts now: the dense array itself, or a CSR with the changed rows merged in."""
        if self._dense is not None:
            return self._dense
        assert self._csr is not None
        if not self._rows:
            return self._csr
        if self._merged is None:
            self._merged = _merge_rows(self._csr, self._rows)
        return self._merged

    def copy(self) -> OnlineCounts:
        """An independent copy."""
        return OnlineCounts(np.array(self.matrix()) if self._dense is not None else self.matrix())

    def equals(self, other: Counts) -> bool:
        """Whether these counts equal ``other`` entry for entry (dense or sparse)."""
        mine = self.matrix()
        if isinstance(mine, np.ndarray) and isinstance(other, np.ndarray):
            return bool(np.array_equal(mine, other))
        a, b = sp.csr_array(mine), sp.csr_array(other)
        if a.shape != b.shape:
            return False
        return bool((a != b).nnz == 0)


def _merge_rows(
    csr: sp.csr_array, rows: dict[int, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]]
) -> sp.csr_array:
    """``csr`` with the given rows replaced (one pass over its arrays)."""
    n = csr.shape[0]
    touched = np.array(sorted(rows), dtype=np.int64)
    lengths = np.diff(csr.indptr).astype(np.int64)
    row_of = np.repeat(np.arange(n, dtype=np.int64), lengths)
    keep = ~np.isin(row_of, touched)
    new_len = lengths.copy()
    new_len[touched] = [rows[int(i)][0].size for i in touched]
    indptr = np.concatenate([[0], np.cumsum(new_len)])
    indices = np.empty(int(indptr[-1]), dtype=np.int64)
    data = np.empty(int(indptr[-1]), dtype=np.float64)
    position = np.arange(row_of.size, dtype=np.int64) - np.asarray(csr.indptr, np.int64)[row_of]
    where = indptr[row_of[keep]] + position[keep]  # an untouched row keeps its order
    indices[where] = csr.indices[keep]
    data[where] = csr.data[keep]
    for i in touched:
        cols, vals = rows[int(i)]
        lo = int(indptr[i])
        indices[lo : lo + cols.size] = cols
        data[lo : lo + cols.size] = vals
    return sp.csr_array((data, indices, indptr), shape=csr.shape)
