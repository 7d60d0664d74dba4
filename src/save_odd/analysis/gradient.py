"""A sensitivity as low-rank factors, and its most helpful transitions found without forming it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.budget import require_memory
from save_odd.lazy import issparse
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = ["BLOCK_ENTRIES", "Candidate", "LowRankGradient", "ranking_key", "top_transitions"]

BLOCK_ENTRIES = 2**21
"""Gradient entries formed at once (a block of rows) while ranking a model's transitions."""
_NEGLIGIBLE = 1e-15
"""Shifts at most this large (in magnitude) change nothing worth listing."""


@dataclass(frozen=True, eq=False)
class LowRankGradient:
    """The (n, n) gradient ``left^T @ right``, kept as its factors.

    Attributes:
        left: (r, n) row factors (forward masses, or expected visits).
        right: (r, n) column factors (values at the remaining horizons).
    """

    left: NDArray[np.float64]
    right: NDArray[np.float64]

    @classmethod
    def zeros(cls, n: int) -> LowRankGradient:
        """The zero gradient on ``n`` states (rank 0)."""
        return cls(np.zeros((0, n)), np.zeros((0, n)))

    @property
    def n(self) -> int:
        """The number of states."""
        return int(self.left.shape[1])

    @property
    def rank(self) -> int:
        """The number of factor pairs."""
        return int(self.left.shape[0])

    def negated(self) -> LowRankGradient:
        """``-gradient``."""
        return LowRankGradient(-self.left, self.right)

    def row(self, i: int) -> NDArray[np.float64]:
        """Row ``i`` (n entries)."""
        return np.asarray(self.left[:, i] @ self.right, dtype=np.float64)

    def entries(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> NDArray[np.float64]:
        """The entries at ``(rows[k], cols[k])``, a block of them at a time."""
        out = np.empty(rows.size)
        chunk = max(1, BLOCK_ENTRIES // max(1, self.rank))
        for lo in range(0, rows.size, chunk):
            r, c = rows[lo : lo + chunk], cols[lo : lo + chunk]
            out[lo : lo + chunk] = np.einsum("ki,ki->i", self.left[:, r], self.right[:, c])
        return out

    def toarray(self) -> NDArray[np.float64]:
        """The dense (n, n) gradient, after checking the memory."""
        n = self.n
        require_memory(f"a dense {n} x {n} gradient", 8 * n * n)
        if self.rank == 0:
            return np.zeros((n, n))
        return np.asarray(self.left.T @ self.right, dtype=np.float64)


@dataclass(frozen=True)
class Candidate:
    """One transition's entry of the gradient.

    Attributes:
        source: Row index.
        target: Column index.
        probability: ``P[source, target]`` (> 0).
        derivative: The gradient's entry.
        shift: The derivative minus its row's probability-weighted mean.
    """

    source: int
    target: int
    probability: float
    derivative: float
    shift: float


def ranking_key(shift: NDArray[np.float64]) -> NDArray[np.int64]:
    """``|shift|`` to 12 significant digits, as an integer that sorts like it.

    Shifts equal to 12 digits tie (and are then ranked in row-major order): two that are
    equal in exact arithmetic, as mirrored entries of a row often are, stay tied whatever the
    order the model's storage summed them in.

    Example:
        >>> a, b, c = ranking_key(np.array([0.1 + 0.2, 0.3, -0.31]))
        >>> bool(a == b), bool(c > a)
        (True, True)
    """
    size = np.abs(np.asarray(shift, dtype=np.float64))
    exponent = np.floor(np.log10(np.where(size > 0, size, 1.0)))
    mantissa = np.round(size / 10.0**exponent * 1e11)  # in [1e11, 1e12]
    key = (exponent.astype(np.int64) + 400) * 10**13 + mantissa.astype(np.int64)
    return np.where(size > 0, key, 0)


class _Pool:
    """The best ``count`` entries so far by ``(-ranking_key(shift), source, target)``."""

    def __init__(self, count: int) -> None:
        self.count = count
        self.data: list[NDArray[Any]] = [np.zeros(0, dtype=np.intp)] * 2 + [np.zeros(0)] * 3
        self.keys = np.zeros(0, dtype=np.int64)

    def add(self, rows: Any, cols: Any, probs: Any, derivs: Any, shifts: Any) -> None:
        keep = np.abs(shifts) > _NEGLIGIBLE
        parts = [rows[keep], cols[keep], probs[keep], derivs[keep], shifts[keep]]
        keys = ranking_key(parts[4])
        if keys.size > self.count:  # the count largest keys and their ties
            cut = np.partition(keys, keys.size - self.count)[keys.size - self.count]
            near = keys >= cut
            parts, keys = [p[near] for p in parts], keys[near]
        merged = [np.concatenate((old, new)) for old, new in zip(self.data, parts, strict=True)]
        keys = np.concatenate((self.keys, keys))
        order = np.lexsort((merged[1], merged[0], -keys))[: self.count]
        self.data = [m[order] for m in merged]
        self.keys = keys[order]

    def floor(self) -> float:
        """Below the ``count``-th best ``|shift|``'s tie class (-1 while fewer are held)."""
        if self.data[0].size < self.count:
            return -1.0
        return float(np.abs(self.data[4][-1])) * (1.0 - 1e-10)

    def candidates(self) -> list[Candidate]:
        rows, cols, probs, derivs, shifts = self.data
        return [
            Candidate(int(rows[k]), int(cols[k]), float(probs[k]), float(derivs[k]), float(s))
            for k, s in enumerate(shifts)
        ]


def _row_bounds(
    gradient: LowRankGradient, means: NDArray[np.float64], columns: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """An upper bound of ``|G[i, j] - means[i]|`` over ``columns``, for every row ``i``.

    ``G[i, j] = sum_r left[r, i] right[r, j]`` lies between the sums of each term's extremes
    over the columns; the bound is widened by a relative 1e-9 against rounding. Formed a
    block of rows at a time (:data:`BLOCK_ENTRIES` factor entries).
    """
    n = gradient.n
    if gradient.rank == 0 or not columns.any():
        return np.zeros(n)
    high = np.empty(gradient.rank)
    low = np.empty(gradient.rank)
    for r in range(gradient.rank):
        chosen = gradient.right[r][columns]
        high[r], low[r] = chosen.max(), chosen.min()
    size = np.maximum(np.abs(high), np.abs(low))
    out = np.empty(n)
    step = max(1, BLOCK_ENTRIES // gradient.rank)
    for lo in range(0, n, step):
        left = gradient.left[:, lo : lo + step]
        positive = np.maximum(left, 0.0)
        negative = left - positive
        top = positive.T @ high + negative.T @ low
        bottom = positive.T @ low + negative.T @ high
        m = means[lo : lo + step]
        scale = np.abs(left).T @ size + np.abs(m)
        out[lo : lo + step] = np.maximum(top - m, m - bottom) + 1e-9 * scale + 1e-300
    return out


def _row_means(matrix: Any, gradient: LowRankGradient) -> NDArray[np.float64]:
    """``sum_j P[i, j] G[i, j]`` for every row, a few factor pairs per product with ``P``."""
    out = np.zeros(gradient.n)
    step = max(1, min(gradient.rank, BLOCK_ENTRIES // max(1, gradient.n)))
    for lo in range(0, gradient.rank, step):
        products = np.asarray(matrix @ gradient.right[lo : lo + step].T)  # (n, step)
        out += np.einsum("ri,ir->i", gradient.left[lo : lo + step], products)
    return out


def top_transitions(matrix: Any, gradient: LowRankGradient, count: int) -> list[Candidate]:
    """The ``count`` transitions with the largest ``|shift|``, never forming the gradient.

    Over the entries with ``P[i, j] > 0`` and ``|shift| > 1e-15``, by :func:`ranking_key`
    (``|shift|`` to 12 digits), ties in row-major order.
    Explicit entries (a CSR matrix's, a rank-one model's sparse part) are evaluated one by
    one; dense rows (an ndarray's, the rank-one part's) a block of rows at a time, in the
    order of an upper bound of their entries, stopping once no remaining row can enter the
    best ``count``: on a rank-one model of ``n`` states a few blocks, not ``n^2`` entries.

    Args:
        matrix: The model's (n, n) matrix: dense, CSR or rank-one.
        gradient: The gradient's factors.
        count: How many.

    Returns:
        The candidates, most helpful first.
    """
    n = gradient.n
    pool = _Pool(count)
    if count <= 0 or gradient.rank == 0:
        return []
    means = _row_means(matrix, gradient)
    explicit = matrix.sparse if isinstance(matrix, SparsePlusRankOne) else matrix
    if issparse(explicit):
        rows = np.repeat(np.arange(n), np.diff(explicit.indptr))
        cols = np.asarray(explicit.indices, dtype=np.intp)
        probs = np.asarray(explicit.data, dtype=np.float64)
        if isinstance(matrix, SparsePlusRankOne):
            probs = matrix.spread[rows] * matrix.weights[cols] + probs
        keep = probs > 0.0
        rows, cols, probs = rows[keep], cols[keep], probs[keep]
        derivs = gradient.entries(rows, cols)
        pool.add(rows, cols, probs, derivs, derivs - means[rows])
    if isinstance(matrix, SparsePlusRankOne):
        dense_rows = np.flatnonzero(matrix.spread > 0.0)
        columns = matrix.weights > 0.0
    elif isinstance(matrix, np.ndarray):
        dense_rows = np.arange(n)
        columns = np.ones(n, dtype=bool)
    else:
        return pool.candidates()
    bounds = _row_bounds(gradient, means, columns)
    dense_rows = dense_rows[np.lexsort((dense_rows, -bounds[dense_rows]))]
    block = max(1, BLOCK_ENTRIES // max(1, n))
    for lo in range(0, dense_rows.size, block):
        if pool.floor() > bounds[dense_rows[lo]]:
            break
        index = np.sort(dense_rows[lo : lo + block])
        derivs = gradient.left[:, index].T @ gradient.right
        if isinstance(matrix, SparsePlusRankOne):
            probs = np.outer(matrix.spread[index], matrix.weights)
            valid = np.broadcast_to(columns, probs.shape).copy()
            part = matrix.sparse[index]
            valid[np.repeat(np.arange(index.size), np.diff(part.indptr)), part.indices] = False
        else:
            probs = np.asarray(matrix[index], dtype=np.float64)
            valid = probs > 0.0
        local, cols = np.nonzero(valid)
        rows = index[local]
        pool.add(
            rows, cols, probs[local, cols], derivs[local, cols], derivs[local, cols] - means[rows]
        )
    return pool.candidates()
