"""Native kernels: k backward products for bounded operators, direct solves for unbounded ones."""

from __future__ import annotations

import os
import weakref
from collections import OrderedDict
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

from save_odd.engine import budget, dispatch, kernels
from save_odd.engine.budget import require_memory, step_allowance, steps_refused
from save_odd.engine.graph import prob01, transition_graph
from save_odd.errors import OptionError
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.storage import storage_layout

__all__ = [
    "Matrix",
    "absorbing_states",
    "bounded_until",
    "expected_visits",
    "held_products",
    "next_step",
    "prepare_matrix",
    "prepared_matrix",
    "step_work",
    "unbounded_until",
]

Matrix: TypeAlias = "NDArray[np.float64] | sp.csr_array | SparsePlusRankOne"
"""A transition matrix the kernels accept: a C-contiguous float64 ndarray, a CSR array, or a
sparse matrix plus a rank-one term (:class:`~save_odd.scg.lowrank.SparsePlusRankOne`, the
uniform prior's exact form), which the kernels use without forming its ``N^2`` entries."""

_DENSE_SOLVE = 3000
"""Unbounded systems with at most this many unknowns are solved by dense LU."""


def prepare_matrix(matrix: Any, layout: str = "auto") -> Matrix:
    """Return the matrix in the layout the kernels use, choosing dense or CSR automatically.

    A :class:`~save_odd.scg.lowrank.SparsePlusRankOne` stays as it is for ``auto`` and
    ``sparse`` (its products cost its sparse part's non-zeros plus ``2 N``); only ``dense``
    forms its ``N^2`` entries, after checking that they fit in memory.

    Args:
        matrix: A square row-stochastic matrix (ndarray, any scipy.sparse array or matrix, or
            a :class:`~save_odd.scg.lowrank.SparsePlusRankOne`).
        layout: ``"auto"`` (as :func:`save_odd.scg.model.storage_layout` decides, the rule
            the models are stored by), ``"dense"`` or ``"sparse"``.

    Returns:
        A C-contiguous float64 ndarray, a ``scipy.sparse.csr_array`` with sorted indices, or
        the rank-one matrix itself.

    Raises:
        OptionError: The layout is unknown.
        ValueError: The matrix is not square.
        LimitError: A sparse or rank-one matrix made dense would not fit in the memory
            available.
    """
    if layout not in ("auto", "dense", "sparse"):
        raise OptionError(f"unknown layout {layout!r}; use auto, dense or sparse")
    if isinstance(matrix, SparsePlusRankOne):
        if layout != "dense":
            return matrix
        n = matrix.shape[0]
        require_memory(f"a dense {n} x {n} transition matrix", 8 * n * n)
        return np.ascontiguousarray(matrix.toarray(), dtype=np.float64)
    is_sparse = issparse(matrix)
    shape = matrix.shape if is_sparse else np.shape(matrix)
    if len(shape) != 2 or shape[0] != shape[1]:
        raise OptionError(f"transition matrix must be square, got shape {shape}")
    n = int(shape[0])
    if layout == "auto":
        layout = storage_layout(matrix)
    if layout == "dense":
        if is_sparse:
            require_memory(f"a dense {n} x {n} transition matrix", 8 * n * n)
            return np.ascontiguousarray(matrix.toarray(), dtype=np.float64)
        return np.ascontiguousarray(matrix, dtype=np.float64)
    csr = sp.csr_array(matrix, dtype=np.float64, copy=True)  # never tidy the caller's in place
    csr.eliminate_zeros()
    csr.sort_indices()
    return csr


_CACHE: OrderedDict[tuple[int, str], tuple[weakref.ref[Any], Matrix, NDArray[np.bool_]]] = (
    OrderedDict()
)
_CACHE_SIZE = 8


def prepared_matrix(matrix: Any, layout: str = "auto") -> tuple[Matrix, NDArray[np.bool_]]:
    """:func:`prepare_matrix` and :func:`absorbing_states`, cached for read-only models.

    A frozen model's matrix (a read-only ndarray, or a CSR array, which the models never change)
    is converted once; the cache holds the last few, keyed by identity and dropped when the
    source is garbage collected.

    Args:
        matrix: The model's transition matrix.
        layout: ``auto``, ``dense`` or ``sparse``.

    Returns:
        The prepared matrix and its absorbing states.
    """
    cacheable = (
        issparse(matrix)
        or isinstance(matrix, SparsePlusRankOne)
        or (isinstance(matrix, np.ndarray) and not matrix.flags.writeable)
    )
    key = (id(matrix), layout)
    if cacheable and key in _CACHE:
        ref, prepared, absorbing = _CACHE[key]
        if ref() is matrix:
            _CACHE.move_to_end(key)
            return prepared, absorbing
        del _CACHE[key]
    prepared = prepare_matrix(matrix, layout)
    absorbing = absorbing_states(prepared)
    if cacheable:
        _CACHE[key] = (weakref.ref(matrix), prepared, absorbing)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return prepared, absorbing


def absorbing_states(matrix: Matrix) -> NDArray[np.bool_]:
    """States whose row is a self-loop with probability 1.

    Args:
        matrix: A row-stochastic matrix.

    Returns:
        The boolean vector.

    Example:
        >>> absorbing_states(np.array([[0.5, 0.5], [0.0, 1.0]])).tolist()
        [False, True]
    """
    if isinstance(matrix, SparsePlusRankOne):
        diagonal = matrix.sparse.diagonal() + matrix.spread * matrix.weights
    else:
        diagonal = matrix.diagonal() if issparse(matrix) else np.diagonal(matrix)
    return np.asarray(diagonal == 1.0, dtype=bool)


def _as_columns(mask: NDArray[np.bool_], n: int) -> NDArray[np.bool_]:
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim == 1:
        mask = mask[:, None]
    if mask.shape[0] != n:
        raise OptionError(f"state masks must have {n} rows, got {mask.shape[0]}")
    return mask


def _stacked(matrix: sp.csr_array, m: int) -> sp.csr_array:
    """The block-diagonal CSR matrix ``diag(P, ..., P)`` with ``m`` blocks."""
    n, nnz = matrix.shape[0], matrix.nnz
    if m == 1:
        return matrix
    indptr = np.concatenate(
        [matrix.indptr[:-1] + j * nnz for j in range(m)] + [np.array([m * nnz])]
    )
    indices = np.concatenate([matrix.indices + j * n for j in range(m)])
    data = np.tile(matrix.data, m)
    return sp.csr_array((data, indices, indptr), shape=(m * n, m * n))


def _stacked_products(
    matrix: sp.csr_array,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None,
    low_rank: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> NDArray[np.float64]:
    """:func:`held_products` for CSR: one single-vector product per step on the stacked columns.

    With ``low_rank = (u, v)`` the step is ``S x + u (v . x)`` (``matrix`` is ``S``): the
    rank-one term costs ``2 n`` per column and step, and the ``N^2`` matrix is never formed.
    """
    n, m = start.shape
    big = _stacked(matrix, m)
    x = np.ascontiguousarray(start.T).ravel()
    where = np.flatnonzero(reset.T)
    values = x[where]
    for i in range(steps):
        y = big @ x
        if low_rank is not None:
            spread, weights = low_rank
            # (m, n) views of the stacked columns: y_j += u (v . x_j) for every column j.
            # einsum, not BLAS: two threads each in OpenBLAS's dgemv contend for its pool.
            y.reshape(m, n)[...] += np.outer(np.einsum("ij,j->i", x.reshape(m, n), weights), spread)
        y[where] = values
        if record is not None:
            record[i + 1] = y.reshape(m, n).T
        if np.array_equal(y, x):  # an exact fixed point: every later iterate is the same
            if record is not None:
                record[i + 2 :] = y.reshape(m, n).T
            break
        x = y
    return np.ascontiguousarray(x.reshape(m, n).T)


def held_products(
    matrix: Matrix,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """``steps`` times: ``x <- P x``, then rows marked in ``reset`` back to ``start``.

    The loop of :func:`bounded_until` (and of the incremental re-check in
    :mod:`save_odd.engine.sinking`), run with the strategy
    :func:`save_odd.engine.dispatch.strategy` picks for the matrix, columns and steps.

    Args:
        matrix: The prepared (n, n) matrix (see :func:`prepare_matrix`).
        start: (n, m) initial values ``x_0``.
        reset: (n, m) entries set back to their ``start`` value after every product.
        steps: The number of products.
        record: Optional ``(steps + 1, n, m)`` array that receives every ``x_i``.

    An iterate equal to the one before is an exact fixed point (every later one is the same):
    the loop stops there, filling the rest of ``record`` with it.

    Returns:
        (n, m) ``x_steps``.
    """
    m = start.shape[1]
    if record is not None:
        record[0] = start
    strategy = dispatch.strategy(matrix, m, steps)
    if strategy == "fused":  # every column in one pass per step
        return kernels.backend_products(matrix, start, reset, steps, record, backend="numba")
    if strategy == "gemm":  # one matrix product per step and row block
        return kernels.dense_products(np.asarray(matrix), start, reset, steps, record)
    if strategy in ("stacked", "rank-one"):
        dispatch.ran_on_scipy(matrix, m, steps)
        return _threaded_stacked(matrix, start, reset, steps, record)
    return _column_products(np.asarray(matrix), start, reset, steps, record, strategy == "blocks")


def _threaded_stacked(
    matrix: sp.csr_array | SparsePlusRankOne,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """The stacked loop, its columns split over :func:`~save_odd.engine.dispatch.sparse_threads`.

    A rank-one matrix runs scipy's products for its sparse part ``S`` plus ``u (v . x)`` per
    column. The columns are independent and scipy's kernel releases the GIL: one thread per
    group of columns.
    """
    m = start.shape[1]
    low_rank: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    if isinstance(matrix, SparsePlusRankOne):
        csr, low_rank = matrix.sparse, (matrix.spread, matrix.weights)
    else:
        csr = sp.csr_array(matrix)
    splits = [g for g in np.array_split(np.arange(m), dispatch.sparse_threads(csr, m)) if g.size]
    groups = [slice(int(g[0]), int(g[-1]) + 1) for g in splits]
    if len(groups) == 1:
        return _stacked_products(csr, start, reset, steps, record, low_rank)
    parts = kernels.thread_pool(os.getpid()).map(
        lambda g: _stacked_products(
            csr,
            start[:, g],
            reset[:, g],
            steps,
            None if record is None else record[:, :, g],
            low_rank,
        ),
        groups,
    )
    out = np.empty_like(start)
    for g, part in zip(groups, parts, strict=True):
        out[:, g] = part
    return out


FIXED_POINT_EVERY = 8
"""Products between two tests for an exact fixed point in the per-column loop.

An iterate equal to the one before stays so, so testing every few products gives the same
result (at most this many products late); a test per product cost a third of a 200-state
check (two comparisons of ``n`` floats against two gemv).
"""


def _column_products(
    dense: NDArray[np.float64],
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None,
    by_blocks: bool,
) -> NDArray[np.float64]:
    """One gemv per column and step on a dense matrix (``by_blocks``: per row block, too).

    Row blocks (:func:`~save_odd.engine.dispatch.row_blocks`) read a matrix larger than the
    cache once per step for every column instead of once per column.
    """
    n, m = start.shape
    pairs = [(start[:, j].copy(), np.empty(n)) for j in range(m)]  # (x_i, buffer of x_i+1)
    wheres = [np.flatnonzero(reset[:, j]) for j in range(m)]
    held = [(j, w, start[w, j]) for j, w in enumerate(wheres) if w.size]
    blocks = [(a, b, dense[a:b]) for a, b in dispatch.row_blocks(n)] if by_blocks else []
    for i in range(steps):
        if by_blocks:
            for a, b, block in blocks:
                for x, y in pairs:
                    np.matmul(block, x, out=y[a:b])
        else:
            for x, y in pairs:
                np.matmul(dense, x, out=y)
        for j, w, v in held:
            pairs[j][1][w] = v
        test = (i + 1) % FIXED_POINT_EVERY == 0
        fixed = test and all(np.array_equal(x, y) for x, y in pairs)
        pairs = [(y, x) for x, y in pairs]
        if record is not None:
            rows = slice(i + 1, None) if fixed else slice(i + 1, i + 2)
            for j, (x, _) in enumerate(pairs):
                record[rows, :, j] = x
        if fixed:  # an exact fixed point: every later iterate is the same
            break
    return np.stack([x for x, _ in pairs], axis=1)


def next_step(matrix: Matrix, targets: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``P(X φ)`` from every state: one product ``P @ 1_φ``.

    Args:
        matrix: The (n, n) transition matrix.
        targets: (n,) or (n, m) boolean masks of φ, one column per property.

    Returns:
        (n, m) probabilities.

    Example:
        >>> P = np.array([[0.5, 0.5], [0.0, 1.0]])
        >>> next_step(P, np.array([False, True]))[:, 0].tolist()
        [0.5, 1.0]
    """
    targets = _as_columns(targets, matrix.shape[0])
    x = targets.astype(np.float64)
    if isinstance(matrix, SparsePlusRankOne):
        # The rank-one branch: S x by scipy, plus u (v . x) for every column.
        out = np.asarray(matrix.sparse @ x, dtype=np.float64)
        out += np.outer(matrix.spread, matrix.weights @ x)
        return out.reshape(targets.shape)
    return np.asarray(matrix @ x, dtype=np.float64).reshape(targets.shape)


def bounded_until(
    matrix: Matrix,
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int,
    absorbing: NDArray[np.bool_] | None = None,
    work_limit: int | None = None,
) -> NDArray[np.float64]:
    """``P(φ1 U<=k φ2)`` from every state by k backward products, all columns together.

    ``x_0 = 1_φ2`` and ``x_{i+1} = P x_i`` on ``φ1 & !φ2`` states, with φ2 states held at 1 and
    ``!φ1 & !φ2`` states at 0. Absorbing states keep their value under ``P`` by themselves, so
    only non-absorbing held states are reset after each product (none, for failure targets).
    The products stop at an exact fixed point (an iterate equal to the one before), which
    is then the exact answer for any larger k; so a huge k costs only the steps to get there.
    A k whose products do not fit the work limit (:mod:`save_odd.engine.budget`) runs as
    many as fit (or as squaring would cost, where that fits: about ``log2 k`` products of
    dense ``(n + m)``-square matrices), then, with no fixed point among them, squares; it is
    refused when neither fits.

    Args:
        matrix: The (n, n) transition matrix (see :func:`prepare_matrix`).
        left: (n,) or (n, m) masks of φ1 (all true for ``F``).
        right: (n,) or (n, m) masks of φ2.
        steps: The horizon k >= 0 (the state at step 0 counts).
        absorbing: The absorbing states, if already known.
        work_limit: Multiply-adds allowed without a fixed point
            (:data:`~save_odd.engine.budget.MAX_ITERATION_WORK` when None).

    Returns:
        (n, m) probabilities, float64.

    Raises:
        LimitError: ``steps`` is past the work limit and no fixed point comes within it.

    Example:
        >>> P = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
        >>> bounded_until(P, np.ones(3, bool), np.array([False, False, True]), 2)[:, 0].tolist()
        [0.5, 1.0, 1.0]
    """
    if steps < 0:
        raise OptionError(f"step bound must be >= 0, got {steps}")
    n = matrix.shape[0]
    right = _as_columns(right, n)
    left = np.broadcast_to(_as_columns(left, n), right.shape)
    held = right | ~left
    if absorbing is None:
        absorbing = absorbing_states(matrix)
    reset = held & ~absorbing[:, None]
    start = right.astype(np.float64)
    m = start.shape[1]
    if steps == 0 or m == 0:
        return start
    work = step_work(matrix, m)
    allowed = step_allowance(steps, work, work_limit)
    squaring = _squaring_work(n, reset, steps) if allowed < steps else None
    cap = budget.MAX_ITERATION_WORK if work_limit is None else work_limit
    if squaring is not None and squaring > cap:
        squaring = None
    if squaring is not None:  # look for a fixed point only as long as squaring would take
        allowed = min(allowed, max(1, squaring // work))
    x = held_products(matrix, start, reset, allowed)
    if allowed < steps and not np.array_equal(held_products(matrix, x, reset, 1), x):
        if squaring is None:
            raise steps_refused("bounded until", steps, allowed, work, work_limit)
        return _by_squaring(matrix, start, reset, steps)
    return x


def _patterns(reset: NDArray[np.bool_]) -> list[list[int]]:
    """The columns of ``reset`` grouped by their pattern of reset rows."""
    groups: dict[bytes, list[int]] = {}
    for j in range(reset.shape[1]):
        groups.setdefault(np.packbits(reset[:, j]).tobytes(), []).append(j)
    return list(groups.values())


def _squaring_work(n: int, reset: NDArray[np.bool_], steps: int) -> int | None:
    """Multiply-adds of :func:`_by_squaring`, or None when its dense matrices do not fit.

    Each group of columns sharing their reset rows squares one ``(n + g, n + g)`` matrix
    about ``log2 k`` times (and multiplies it into the vector as often).
    """
    sizes = [n + len(cols) for cols in _patterns(reset)]
    free = budget.available_memory()
    if free is not None and 3 * 8 * max(sizes) ** 2 > free // 2:
        return None
    return sum(2 * steps.bit_length() * size**3 for size in sizes)


def _by_squaring(
    matrix: Matrix, start: NDArray[np.float64], reset: NDArray[np.bool_], steps: int
) -> NDArray[np.float64]:
    """The ``steps``-th iterate of :func:`_products` by repeated squaring (no fixed point needed).

    One step is affine, ``x <- A x + c`` (``A`` the matrix with the reset rows zeroed, ``c``
    the start values there), so ``[x; 1]`` evolves by ``M = [[A, C], [0, I]]``, and
    ``M^k`` takes about ``log2 k`` products of dense matrices.
    """
    n = start.shape[0]
    # Only reached where _squaring_work found room for (n + g)-square dense matrices.
    dense = matrix if isinstance(matrix, np.ndarray) else matrix.toarray()
    out = np.empty_like(start)
    for cols in _patterns(reset):
        g = len(cols)
        rows = reset[:, cols[0]]
        power = np.zeros((n + g, n + g))
        power[:n, :n] = dense
        power[:n, :n][rows] = 0.0
        power[:n, n:] = np.where(rows[:, None], start[:, cols], 0.0)
        power[n:, n:] = np.eye(g)
        vector = np.vstack([start[:, cols], np.eye(g)])  # (n + g, g): x and the constant 1s
        k = steps
        while k:
            if k & 1:
                vector = power @ vector
            k >>= 1
            if k:
                power = power @ power
        out[:, cols] = np.clip(vector[:n], 0.0, 1.0)
    return out


def step_work(matrix: Matrix, columns: int) -> int:
    """Multiply-adds of one backward step on ``columns`` columns (non-zeros times columns).

    A rank-one matrix counts its sparse part's non-zeros plus ``2 n`` (its two vectors).
    """
    nnz = int(matrix.size) if isinstance(matrix, np.ndarray) else int(matrix.nnz)
    return max(1, nnz * columns)


def _solve(system: Matrix, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """Solve ``system @ x = rhs`` directly, with one step of iterative refinement.

    scipy's linear algebra loads here, not with every model (its import is slow): bounded
    properties, the common case, never solve.
    """
    if issparse(system):
        import scipy.sparse.linalg as spla

        lu = spla.splu(sp.csc_array(system))
        x = np.asarray(lu.solve(rhs), dtype=np.float64)
        x += lu.solve(rhs - system @ x)
        return x
    import scipy.linalg as sla

    factor = sla.lu_factor(system, check_finite=False)
    x = np.asarray(sla.lu_solve(factor, rhs, check_finite=False), dtype=np.float64)
    x += sla.lu_solve(factor, rhs - system @ x, check_finite=False)
    return x


def _exit_mass(rows: Any, index: NDArray[np.intp]) -> NDArray[np.float64]:
    """For each row ``r`` (the state ``index[r]``), the sum of its entries off the diagonal."""
    if issparse(rows):
        csr = sp.csr_array(rows)
        owner = np.repeat(np.arange(csr.shape[0]), np.diff(csr.indptr))
        weights = np.where(csr.indices == index[owner], 0.0, csr.data)
        return np.bincount(owner, weights=weights, minlength=csr.shape[0]).astype(np.float64)
    off = np.array(rows, dtype=np.float64)
    off[np.arange(index.size), index] = 0.0
    return np.asarray(off.sum(axis=1), dtype=np.float64)


def unbounded_until(
    matrix: Matrix, left: NDArray[np.bool_], right: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """``P(φ1 U φ2)`` from every state: prob0/prob1 precomputation, then a direct solve.

    The states left undecided by the graph analysis solve ``(I - A) x = b`` with ``A`` the
    transitions among them and ``b`` their one-step probability into prob1; columns with the same
    undecided set share one LU factorisation.

    Args:
        matrix: The (n, n) transition matrix.
        left: (n,) or (n, m) masks of φ1 (all true for ``F``).
        right: (n,) or (n, m) masks of φ2.

    Returns:
        (n, m) probabilities, float64 (residual about 1e-15).

    Example:
        >>> P = np.array([[0.5, 0.25, 0.25], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        >>> unbounded_until(P, np.ones(3, bool), np.array([False, True, False]))[:, 0].tolist()
        [0.5, 1.0, 0.0]
    """
    n = matrix.shape[0]
    right = _as_columns(right, n)
    left = np.broadcast_to(_as_columns(left, n), right.shape)
    m = right.shape[1]
    result = np.zeros((n, m), dtype=np.float64)
    graph = transition_graph(matrix)
    groups: dict[bytes, list[int]] = {}
    maybes: dict[bytes, NDArray[np.bool_]] = {}
    ones: list[NDArray[np.bool_]] = []
    for j in range(m):
        zero, one = prob01(graph, left[:, j], right[:, j])
        ones.append(one)
        result[one, j] = 1.0
        maybe = ~zero & ~one
        if maybe.any():
            key = np.packbits(maybe).tobytes()
            groups.setdefault(key, []).append(j)
            maybes[key] = maybe
    for key, columns in groups.items():
        index = np.flatnonzero(maybes[key])
        if isinstance(matrix, SparsePlusRankOne):
            values = _rank_one_maybe_solve(matrix, index, [ones[j] for j in columns])
        else:
            values = _maybe_solve(matrix, index, [ones[j] for j in columns])
        result[np.ix_(index, np.asarray(columns))] = np.clip(values, 0.0, 1.0)
    return result


def _maybe_solve(
    matrix: NDArray[np.float64] | sp.csr_array,
    index: NDArray[np.intp],
    ones: list[NDArray[np.bool_]],
) -> NDArray[np.float64]:
    """The values on the undecided states ``index``, one column per prob1 set in ``ones``."""
    rows: Any = matrix[index]
    rhs = np.stack([np.asarray(rows[:, one].sum(axis=1)).ravel() for one in ones], axis=1)
    system, exits = _scaled_system(rows, index)
    return _solve(system, rhs / exits[:, None])


def _scaled_system(
    rows: Any, index: NDArray[np.intp]
) -> tuple[NDArray[np.float64] | sp.csr_array, NDArray[np.float64]]:
    """``(K, exits)`` with ``I - P[index, index] = diag(exits) K`` (dense or CSR ``K``).

    ``rows`` is ``P[index]``.
    """
    block: Any = rows[:, index]
    # Row s reads exit_s x_s - sum_{t != s} P[s, t] x_t = b_s, with exit_s the mass leaving s
    # summed from its off-diagonal entries rather than 1 - P[s, s]: for a nearly absorbing
    # row (self-loop 1 - 1e-12, say) 1 - P[s, s] keeps few correct digits, or none.
    # Each row is divided by exit_s (> 0: a state that cannot leave is prob0 or prob1).
    exits = _exit_mass(rows, index)
    system: NDArray[np.float64] | sp.csr_array
    if issparse(block) and index.size > _DENSE_SOLVE:
        off = sp.csr_array(block)
        off.setdiag(0.0)
        off.eliminate_zeros()
        system = sp.csr_array(
            sp.eye_array(index.size, format="csr") - sp.diags_array(1.0 / exits) @ off
        )
    else:
        dense = np.array(block.toarray() if issparse(block) else block, dtype=np.float64)
        np.fill_diagonal(dense, 0.0)
        dense /= -exits[:, None]
        np.fill_diagonal(dense, 1.0)
        system = dense
    return system, exits


def expected_visits(matrix: Matrix, index: NDArray[np.intp], source: int) -> NDArray[np.float64]:
    """Expected visits to the states ``index`` from ``source`` before leaving them.

    Solves ``(I - A)^T z = e_source`` with ``A = P[index, index]`` (``source`` one of
    ``index``), the transpose of the system :func:`unbounded_until` solves on its undecided
    states, scaled the same way (by the exit mass of each row); a rank-one matrix by
    Sherman-Morrison on a sparse LU, never densified.

    Args:
        matrix: The (n, n) transition matrix.
        index: The states (sorted, distinct), each able to leave the set.
        source: The state the visits start from (a member of ``index``).

    Returns:
        ``z`` with one entry per state of ``index``.

    Example:
        >>> P = np.array([[0.5, 0.25, 0.25], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        >>> expected_visits(P, np.array([0]), 0).tolist()
        [2.0]
    """
    index = np.asarray(index, dtype=np.intp)
    rhs = (index == source).astype(np.float64)
    if isinstance(matrix, SparsePlusRankOne):
        rows = sp.csr_array(matrix.sparse[index])
        u, v = matrix.spread[index], matrix.weights[index]
        exits = _exit_mass(rows, index) + u * (float(matrix.weights.sum()) - v)
        off = sp.csr_array(rows[:, index])
        off.setdiag(0.0)
        off.eliminate_zeros()
        # K = K0 - a b^T (see _rank_one_maybe_solve); K^T y = e, z = y / exits.
        base = sp.diags_array(1.0 + u * v / exits) - sp.diags_array(1.0 / exits) @ off
        y = _sherman_morrison_solve(sp.csc_array(base.T), v, u / exits, rhs[:, None])
        return np.asarray(y[:, 0] / exits, dtype=np.float64)
    if isinstance(matrix, np.ndarray):
        require_memory(
            f"the gradient's solve on {index.size} undecided states", 2 * 8 * index.size**2
        )
    system, exits = _scaled_system(matrix[index], index)
    transposed: Any = (
        np.ascontiguousarray(system.T) if isinstance(system, np.ndarray) else sp.csr_array(system.T)
    )
    return np.asarray(_solve(transposed, rhs[:, None])[:, 0] / exits, dtype=np.float64)


def _rank_one_maybe_solve(
    matrix: SparsePlusRankOne, index: NDArray[np.intp], ones: list[NDArray[np.bool_]]
) -> NDArray[np.float64]:
    """:func:`_maybe_solve` for ``S + u v^T``: Sherman-Morrison on a sparse LU, no dense block.

    With ``D`` the exit masses (as in :func:`_maybe_solve`, from the off-diagonal entries of
    the whole row, ``S``'s and ``u_s (sum(v) - v_s)``), the system on the undecided states is
    ``(K - a b^T) x = D^-1 r`` with ``K = I + D^-1 diag(u_b v_b) - D^-1 offdiag(S_b)``,
    ``a = D^-1 u_b`` and ``b = v_b``; ``K`` is sparse and factored once.
    """
    sparse, spread, weights = matrix.sparse, matrix.spread, matrix.weights
    rows = sp.csr_array(sparse[index])
    u, v = spread[index], weights[index]
    total = float(weights.sum())
    rhs = np.stack(
        [
            np.asarray(rows[:, one].sum(axis=1)).ravel() + u * float(weights[one].sum())
            for one in ones
        ],
        axis=1,
    )
    exits = _exit_mass(rows, index) + u * (total - v)
    off = sp.csr_array(rows[:, index])
    off.setdiag(0.0)
    off.eliminate_zeros()
    system = sp.csc_array(sp.diags_array(1.0 + u * v / exits) - sp.diags_array(1.0 / exits) @ off)
    return _sherman_morrison_solve(system, u / exits, v, rhs / exits[:, None])


def _sherman_morrison_solve(
    system: sp.csc_array,
    left: NDArray[np.float64],
    right: NDArray[np.float64],
    rhs: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Solve ``(K - left right^T) x = rhs`` from a sparse LU of ``K``, refined once.

    ``x = y + z (right . y) / (1 - right . z)`` with ``K y = rhs`` and ``K z = left``.
    """
    import scipy.sparse.linalg as spla  # loaded with the first unbounded property

    lu = spla.splu(system)
    z = np.asarray(lu.solve(left), dtype=np.float64)
    denominator = 1.0 - float(right @ z)

    def apply_inverse(b: NDArray[np.float64]) -> NDArray[np.float64]:
        y = np.asarray(lu.solve(b), dtype=np.float64)
        return y + np.outer(z, (right @ y) / denominator)

    x = apply_inverse(rhs)
    residual = rhs - (system @ x - np.outer(left, right @ x))
    return x + apply_inverse(residual)
