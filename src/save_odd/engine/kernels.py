"""Fused kernels: every column of a bounded horizon in one pass over the matrix per step.

:func:`backend_products` runs the loop of :func:`save_odd.engine.native.held_products`
(``x <- P x``, held entries back to their start value, an exact fixed point stops it, every
iterate optionally recorded) for all ``m`` columns at once; :mod:`save_odd.engine.dispatch`
decides when:

* CSR and :class:`~save_odd.scg.lowrank.SparsePlusRankOne` matrices: a numba kernel reads
  each row once per step for every column, adds the rank-one term ``u (v . x)`` on the fly
  (the next step's ``v . x`` is summed while the rows are written), counts what moved and
  sets the held entries back, in one pass over the rows; for big steps two threads take
  half the rows each and meet after every step (:func:`csr_products`).
  No fast-math: every entry is summed in scipy's order, so values equal scipy's to rounding
  of the rank-one dot product (1e-15). Without numba the same loop runs on scipy.
* dense matrices with many columns: one matrix product ``P @ X`` of the whole ``(n, m)``
  block per step, row block by row block (:func:`~save_odd.engine.dispatch.row_blocks`), so
  the matrix is read once per step, not once per property (:func:`dense_products`).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from itertools import pairwise
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from save_odd.engine import dispatch
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = [
    "CALL_WORK",
    "ROW_SPLIT_WORK",
    "Backend",
    "backend_products",
    "csr_products",
    "dense_products",
    "row_parts",
    "thread_pool",
    "warm",
]

Backend = Literal["numba", "scipy", "dense"]
"""How :func:`backend_products` runs: the numba CSR kernel, its scipy fallback, or BLAS."""


def backend_products(
    matrix: Any,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None = None,
    backend: Backend | None = None,
) -> NDArray[np.float64]:
    """``steps`` times: ``x <- P x``, then the entries marked in ``reset`` back to ``start``.

    The contract of :func:`save_odd.engine.native.held_products` (an iterate equal to the one
    before is an exact fixed point, where the loop stops and the rest of ``record`` is
    filled with it) on the kernel ``backend`` names, for callers that pick it themselves
    (native's dispatch, tests and benchmarks): the engine's entry stays
    :func:`save_odd.engine.native.held_products`, which asks the dispatch.

    Args:
        matrix: The (n, n) matrix: C-contiguous float64 ndarray, CSR (sorted indices) or
            :class:`~save_odd.scg.lowrank.SparsePlusRankOne`.
        start: (n, m) initial values ``x_0``.
        reset: (n, m) entries held at their ``start`` value.
        steps: The number of products (>= 0).
        record: Optional ``(steps + 1, n, m)`` array (any strides) receiving every ``x_i``.
        backend: Force a kernel (``"numba"``, ``"scipy"`` or ``"dense"``); by default numba
            where :func:`save_odd.engine.dispatch.fused` says so, else BLAS for an ndarray
            and scipy for the others.

    Returns:
        (n, m) ``x_steps``, float64.
    """
    start = np.ascontiguousarray(start, dtype=np.float64)
    reset = np.ascontiguousarray(reset, dtype=np.bool_)
    if record is not None:
        record[0] = start
    if backend is None:
        if dispatch.fused(matrix, start.shape[1], steps):
            backend = "numba"
        else:
            backend = "dense" if isinstance(matrix, np.ndarray) else "scipy"
    if backend == "dense":
        return dense_products(np.asarray(matrix), start, reset, steps, record)
    return csr_products(matrix, start, reset, steps, record, numba=backend == "numba")


@cache
def warm() -> bool:
    """Load the compiled kernels now, not in a first check: False without numba (once a process).

    The first call of a kernel loads its machine code from numba's on-disk cache (0.33-0.44 s
    in a fresh process on the 2-core machine, after numba's own 0.27-0.41 s import); a
    long-running loop pays it when it starts, so its first answer is not the slow one (one
    product of a 2-state sparse-plus-rank-one matrix without a record, one with a strided
    record: the two signatures a loop's checks and synthesis call).
    """
    if _compiled_loop() is None:
        return False
    tiny = SparsePlusRankOne(sp.csr_array(np.eye(2)), np.zeros(2), np.ones(2))
    start, reset = np.ones((2, 1)), np.zeros((2, 1), dtype=np.bool_)
    csr_products(tiny, start, reset, 1)
    iterates = np.empty((1, 2, 2))  # a record through a transpose, as the sink synthesis keeps
    csr_products(tiny, start, reset, 1, iterates.transpose(1, 2, 0))
    return True


def dense_products(
    matrix: NDArray[np.float64],
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """:func:`backend_products` on a dense matrix: one ``P @ X`` per step for every column.

    The matrix goes row block by row block (:func:`~save_odd.engine.dispatch.row_blocks`),
    every column with each.

    Args:
        matrix: The (n, n) C-contiguous float64 matrix.
        start: (n, m) ``x_0``.
        reset: (n, m) held entries.
        steps: The number of products.
        record: Optional ``(steps + 1, n, m)`` receiving every iterate (``record[0]`` is not
            written here).

    Returns:
        (n, m) ``x_steps``.
    """
    n, m = start.shape
    held = np.nonzero(reset)
    values = start[held]
    x = np.array(start, dtype=np.float64, order="F")
    y = np.empty((n, m), dtype=np.float64, order="F")
    blocks = dispatch.row_blocks(n)
    for i in range(steps):
        for a, b in blocks:
            np.matmul(matrix[a:b], x, out=y[a:b])
        y[held] = values
        if record is not None:
            record[i + 1] = y
        if np.array_equal(y, x):  # an exact fixed point: every later iterate is the same
            if record is not None:
                record[i + 2 :] = y
            break
        x, y = y, x
    return np.ascontiguousarray(x)


def csr_products(
    matrix: sp.csr_array | SparsePlusRankOne,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None = None,
    *,
    numba: bool = True,
) -> NDArray[np.float64]:
    """:func:`backend_products` on a CSR or sparse-plus-rank-one matrix, all columns per pass.

    Big steps (:data:`ROW_SPLIT_WORK`) are cut into two parts of the rows, one per thread
    (:func:`row_parts`); every part reads its rows once per step for all the columns.

    Args:
        matrix: The (n, n) CSR matrix (sorted indices) or SparsePlusRankOne.
        start: (n, m) C-contiguous ``x_0``.
        reset: (n, m) C-contiguous held entries.
        steps: The number of products.
        record: Optional ``(steps + 1, n, m)`` receiving ``x_1 .. x_steps`` (``record[0]`` is
            not written here).
        numba: Use the numba kernel when numba is installed (scipy otherwise).

    Returns:
        (n, m) ``x_steps``.
    """
    if isinstance(matrix, SparsePlusRankOne):
        csr, spread, weights, rank_one = matrix.sparse, matrix.spread, matrix.weights, True
    else:
        csr = sp.csr_array(matrix)
        spread = weights = np.zeros(0)
        rank_one = False
    problem = _Products(
        csr=csr,
        spread=spread,
        weights=weights,
        rank_one=rank_one,
        start=np.ascontiguousarray(start, dtype=np.float64),
        reset=np.ascontiguousarray(reset, dtype=np.bool_),
        steps=steps,
        record=record,
    )
    kernel = _compiled() if numba else None
    if kernel is None:
        return _scipy_products(problem)
    return _split_products(kernel, problem)


@dataclass(frozen=True)
class _Products:
    """One call of :func:`csr_products`: ``S`` (plus ``u v^T`` when ``rank_one``) and columns."""

    csr: sp.csr_array
    spread: NDArray[np.float64]
    weights: NDArray[np.float64]
    rank_one: bool
    start: NDArray[np.float64]
    reset: NDArray[np.bool_]
    steps: int
    record: NDArray[np.float64] | None


ROW_SPLIT_WORK = 200_000
"""Non-zeros times columns of one step from which its rows are cut in two parts, run on two
threads that meet after every step (below, a step is shorter than the threads' meeting)."""


def row_parts(indptr: NDArray[Any], m: int) -> list[tuple[int, int]]:
    """The row ranges of one step: one, or two of about equal non-zeros (ROW_SPLIT_WORK).

    They depend on the matrix only, not on the threads, so neither do the rank-one sums.
    """
    n, nnz = indptr.size - 1, int(indptr[-1])
    if nnz * m < ROW_SPLIT_WORK or n < 2:
        return [(0, n)]
    cut = int(np.clip(np.searchsorted(indptr, nnz // 2), 1, n - 1))
    return [(0, cut), (cut, n)]


@dataclass(frozen=True)
class _Parts:
    """What the threads of :func:`_split_products` share: the matrix, buffers and slots."""

    kernel: Any
    indptr: NDArray[Any]
    indices: NDArray[Any]
    data: NDArray[np.float64]
    spread: NDArray[np.float64]
    weights: NDArray[np.float64]
    rank_one: bool
    start: NDArray[np.float64]
    steps: int
    record: NDArray[np.float64] | None
    bufs: tuple[NDArray[np.float64], NDArray[np.float64]]
    parts: list[tuple[int, int]]
    held: list[tuple[NDArray[np.int64], NDArray[np.int64]]]
    counts: NDArray[np.int64]
    sums: NDArray[np.float64]
    first_dots: NDArray[np.float64]
    barrier: threading.Barrier | None
    done: list[int]


def _split_products(kernel: Any, problem: _Products) -> NDArray[np.float64]:
    """The steps of :func:`csr_products` on numba: each part of the rows on its own thread.

    The threads meet at a barrier after every step: a futex wait, which a busy core wakes
    promptly, where numba's own parallel loops wait far longer between short steps
    (``benchmarks/kernels.py`` compares them).
    Every thread reads the parts' counts and rank-one sums after the barrier, from the slot
    of that step's parity, so a thread already in the next step writes the other slot.
    """
    csr, start, reset, steps = problem.csr, problem.start, problem.reset, problem.steps
    m = start.shape[1]
    parts = row_parts(csr.indptr, m)
    rows, cols = (np.asarray(v, dtype=np.int64) for v in np.nonzero(reset))  # sorted by row
    cuts = np.searchsorted(rows, [a for a, _ in parts] + [len(reset)])
    threads = min(len(parts), dispatch.thread_cap())
    shared = _Parts(
        kernel=kernel,
        indptr=_unsigned(csr.indptr),
        indices=_unsigned(csr.indices),
        data=csr.data,
        spread=np.ascontiguousarray(problem.spread, dtype=np.float64),
        weights=np.ascontiguousarray(problem.weights, dtype=np.float64),
        rank_one=problem.rank_one,
        start=start,
        steps=steps,
        record=problem.record,
        bufs=(np.array(start), np.empty_like(start)),
        parts=parts,
        held=[(rows[i:j], cols[i:j]) for i, j in pairwise(cuts)],
        counts=np.zeros((2, len(parts)), dtype=np.int64),
        sums=np.zeros((2, len(parts), m)),
        first_dots=problem.weights @ start if problem.rank_one else np.zeros(m),
        barrier=threading.Barrier(threads) if threads > 1 else None,
        done=[steps],
    )
    if len(parts) == 1:  # one part: the steps in compiled calls of CALL_WORK each
        shared.done[0] = _one_part(shared, (int(csr.nnz) + csr.shape[0]) * m)
    elif shared.barrier is None:
        _run_parts(shared, list(range(len(parts))))
    else:
        other = thread_pool(os.getpid()).submit(_guarded_parts, shared, [1])
        try:
            _guarded_parts(shared, [0])
        except threading.BrokenBarrierError:
            pass  # the other part failed: its error is the one raised below
        finally:
            failed = other.exception()  # waits for it, whatever happened here
        if failed is not None:
            raise failed
    return np.array(shared.bufs[shared.done[0] % 2])


CALL_WORK = 10**8
"""Multiply-adds one compiled call of a one-part loop runs at most (about a tenth of a second):
a longer loop is cut into such calls, between which Python sees Ctrl-C and signals."""


def _one_part(shared: _Parts, step_work: int) -> int:
    """The steps of an unsplit loop, :data:`CALL_WORK` at a time: returns the steps done.

    Each call continues where the last one stopped (its latest iterate first, the rank-one
    dot products carried over), so the result and the record are those of one call.
    """
    loop = _compiled_loop()
    rows, cols = shared.held[0]
    x, y = shared.bufs
    dots, sums = np.array(shared.first_dots), np.zeros(shared.start.shape[1])
    per_call = max(1, CALL_WORK // max(1, step_work))
    empty = np.empty((0, *shared.start.shape))
    done = 0
    while done < shared.steps:
        k = min(per_call, shared.steps - done)
        record = shared.record[done : done + k + 1] if shared.record is not None else empty
        ran = int(
            loop(
                shared.indptr,
                shared.indices,
                shared.data,
                shared.spread,
                shared.weights,
                shared.rank_one,
                x,
                y,
                shared.start,
                rows,
                cols,
                dots,
                sums,
                k,
                record,
                shared.record is not None,
            )
        )
        if ran % 2:
            x, y = y, x  # ``x`` holds the latest iterate again
        done += ran
        if ran < k:  # an exact fixed point: every later iterate is the same
            if shared.record is not None:
                shared.record[done + 1 :] = x
            break
    return done


def _run_parts(shared: _Parts, mine: list[int]) -> None:
    """The steps on the row parts ``mine``, meeting the other thread after each."""
    sh = shared
    dots = np.array(sh.first_dots)
    for step in range(sh.steps):
        x, y, slot = sh.bufs[step % 2], sh.bufs[(step + 1) % 2], step % 2
        for k in mine:
            a, b = sh.parts[k]
            held_rows, held_cols = sh.held[k]
            sh.counts[slot, k] = sh.kernel(
                sh.indptr,
                sh.indices,
                sh.data,
                sh.spread,
                sh.weights,
                sh.rank_one,
                x,
                y,
                sh.start,
                held_rows,
                held_cols,
                dots,
                sh.sums[slot, k],
                a,
                b,
            )
            if sh.record is not None:
                sh.record[step + 1, a:b] = y[a:b]
        if sh.barrier is not None:
            sh.barrier.wait()
        if sh.rank_one:
            dots = sh.sums[slot].sum(axis=0)
        if not sh.counts[slot].any():  # an exact fixed point: every later iterate is the same
            if sh.record is not None:
                for k in mine:
                    a, b = sh.parts[k]
                    sh.record[step + 2 :, a:b] = y[a:b]
            sh.done[0] = step + 1
            return


def _guarded_parts(shared: _Parts, mine: list[int]) -> None:
    """:func:`_run_parts`, releasing the other thread from the barrier if this one fails."""
    try:
        _run_parts(shared, mine)
    except BaseException:
        if shared.barrier is not None:
            shared.barrier.abort()  # the other thread leaves its wait (BrokenBarrierError)
        raise


@cache
def thread_pool(pid: int) -> ThreadPoolExecutor:
    """The worker threads the products share, one pool of two per process (``pid``).

    Keyed by process so that a forked child, which inherits the pool but not its threads,
    makes its own.
    """
    return ThreadPoolExecutor(max_workers=2, thread_name_prefix=f"save-odd-spmv-{pid}")


def _unsigned(index: NDArray[Any]) -> NDArray[Any]:
    """An index array viewed as unsigned (its entries are >= 0): no wrap-around checks."""
    return index.view(np.uint32 if index.dtype.itemsize == 4 else np.uint64)


def _scipy_products(problem: _Products) -> NDArray[np.float64]:
    """The numba kernel's loop on scipy: ``S @ X`` plus ``outer(u, v @ X)`` per step."""
    record = problem.record
    where = np.flatnonzero(problem.reset)
    values = problem.start.ravel()[where]
    x = np.array(problem.start)
    for i in range(problem.steps):
        y = np.asarray(problem.csr @ x, dtype=np.float64)
        if problem.rank_one:
            y += np.outer(problem.spread, problem.weights @ x)
        y.ravel()[where] = values
        if record is not None:
            record[i + 1] = y
        if np.array_equal(y, x):  # an exact fixed point
            if record is not None:
                record[i + 2 :] = y
            break
        x = y
    return x


def _step(
    indptr: Any,
    indices: Any,
    data: Any,
    spread: Any,
    weights: Any,
    rank_one: bool,
    x: Any,
    y: Any,
    start: Any,
    held_rows: Any,
    held_cols: Any,
    dots: Any,
    sums: Any,
    first: int,
    last: int,
) -> int:  # pragma: no cover - compiled by numba (the tests run it through csr_products)
    """One step on rows ``first:last``: ``y = P x`` (+ ``u (v . x)``), held entries back.

    ``indptr`` and ``indices`` are unsigned views (no negative-index checks in the gathers).
    The rows are read once for each group of four, two or one columns, each column with its
    own accumulator summed in the order of the row's entries, as scipy does. The row loop
    has no branch on held entries: it counts the entries that moved, then the held entries
    of these rows (``held_rows``/``held_cols``) go back to their start value, uncounted.
    ``sums`` receives these rows' part of the next ``v . x`` (``dots`` is this one's).
    Returns the number of entries that moved.

    The helpers take the rows' arrays and the columns' buffers as two tuples, ``rows`` and
    ``columns``, unpacked in the same order.
    """
    rows = (indptr, indices, data, spread, weights, rank_one, first, last)
    columns = (x, y, dots, sums)
    m = x.shape[1]
    count = 0
    j = 0
    while j < m:
        if m - j >= 4:
            count += _four_columns(rows, columns, j)
            j += 4
        elif m - j >= 2:
            count += _two_columns(rows, columns, j)
            j += 2
        else:
            count += _one_column(rows, columns, j)
            j += 1
    return count - _held_moves(rows, columns, (start, held_rows, held_cols))


def _four_columns(rows: Any, columns: Any, j: int) -> int:  # pragma: no cover - numba
    """Columns ``j`` to ``j + 3`` of :func:`_step`; returns how many of their entries moved."""
    indptr, indices, data, spread, weights, rank_one, first, last = rows
    x, y, dots, sums = columns
    count = 0
    d0, d1, d2, d3 = dots[j], dots[j + 1], dots[j + 2], dots[j + 3]
    s0 = s1 = s2 = s3 = 0.0
    for i in range(first, last):
        a0 = a1 = a2 = a3 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            col = indices[p]
            v = data[p]
            a0 += v * x[col, j]
            a1 += v * x[col, j + 1]
            a2 += v * x[col, j + 2]
            a3 += v * x[col, j + 3]
        if rank_one:
            u = spread[i]
            a0 += u * d0
            a1 += u * d1
            a2 += u * d2
            a3 += u * d3
            w = weights[i]
            s0 += w * a0
            s1 += w * a1
            s2 += w * a2
            s3 += w * a3
        count += (a0 != x[i, j]) + (a1 != x[i, j + 1])
        count += (a2 != x[i, j + 2]) + (a3 != x[i, j + 3])
        y[i, j] = a0
        y[i, j + 1] = a1
        y[i, j + 2] = a2
        y[i, j + 3] = a3
    sums[j], sums[j + 1], sums[j + 2], sums[j + 3] = s0, s1, s2, s3
    return count


def _two_columns(rows: Any, columns: Any, j: int) -> int:  # pragma: no cover - numba
    """Columns ``j`` and ``j + 1`` of :func:`_step`, as :func:`_four_columns` does four."""
    indptr, indices, data, spread, weights, rank_one, first, last = rows
    x, y, dots, sums = columns
    count = 0
    d0, d1 = dots[j], dots[j + 1]
    s0 = s1 = 0.0
    for i in range(first, last):
        a0 = a1 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            col = indices[p]
            v = data[p]
            a0 += v * x[col, j]
            a1 += v * x[col, j + 1]
        if rank_one:
            u = spread[i]
            a0 += u * d0
            a1 += u * d1
            w = weights[i]
            s0 += w * a0
            s1 += w * a1
        count += (a0 != x[i, j]) + (a1 != x[i, j + 1])
        y[i, j] = a0
        y[i, j + 1] = a1
    sums[j], sums[j + 1] = s0, s1
    return count


def _one_column(rows: Any, columns: Any, j: int) -> int:  # pragma: no cover - numba
    """Column ``j`` of :func:`_step`, as :func:`_four_columns` does four."""
    indptr, indices, data, spread, weights, rank_one, first, last = rows
    x, y, dots, sums = columns
    count = 0
    d0 = dots[j]
    s0 = 0.0
    for i in range(first, last):
        a0 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            a0 += data[p] * x[indices[p], j]
        if rank_one:
            a0 += spread[i] * d0
            s0 += weights[i] * a0
        count += a0 != x[i, j]
        y[i, j] = a0
    sums[j] = s0
    return count


def _held_moves(rows: Any, columns: Any, held: Any) -> int:  # pragma: no cover - numba
    """The held entries back to their start value; returns how many the row loop counted.

    ``held`` is ``(start, held_rows, held_cols)``. ``x`` holds the start value there, so an
    entry counted as moved did not move; ``sums`` loses what the row loop added for it.
    """
    weights, rank_one = rows[4], rows[5]
    x, y, _, sums = columns
    start, held_rows, held_cols = held
    moved = 0
    for h in range(held_rows.size):
        i = held_rows[h]
        j = held_cols[h]
        value = y[i, j]
        moved += value != x[i, j]
        if rank_one:
            sums[j] += weights[i] * (start[i, j] - value)
        y[i, j] = start[i, j]
    return moved


def _all_steps(
    indptr: Any,
    indices: Any,
    data: Any,
    spread: Any,
    weights: Any,
    rank_one: bool,
    first: Any,
    second: Any,
    start: Any,
    held_rows: Any,
    held_cols: Any,
    dots: Any,
    sums: Any,
    steps: int,
    record: Any,
    recording: bool,
) -> int:  # pragma: no cover - compiled by numba (the tests run it through csr_products)
    """Every step of a one-part loop (:func:`_run_parts` with no split) in one compiled call.

    The Python loop's per-step call and slot bookkeeping cost more than a step of a model of a
    few thousand non-zeros; here each step is the same :func:`_step` on all rows, so the bits
    are the same. ``first`` holds ``x_0``; after ``k`` steps ``x_k`` is in ``first`` for even
    ``k``, ``second`` for odd. Returns the steps done (fewer at an exact fixed point).
    """
    n = first.shape[0]
    x, y = first, second
    for step in range(steps):
        moved = _step(
            indptr,
            indices,
            data,
            spread,
            weights,
            rank_one,
            x,
            y,
            start,
            held_rows,
            held_cols,
            dots,
            sums,
            0,
            n,
        )
        if recording:
            record[step + 1] = y
        if rank_one:
            dots[:] = sums
        if moved == 0:  # an exact fixed point: every later iterate is the same
            if recording:
                for k in range(step + 2, steps + 1):
                    record[k] = y
            return step + 1
        x, y = y, x
    return steps


_STEP_HELPERS = (_four_columns, _two_columns, _one_column, _held_moves)
"""What :func:`_step` calls: made callable from compiled code before it compiles.

Plain calls, not numba's IR inlining: the calls cost nothing measurable, and numba 0.68
inlining them (``inline="always"``) got the rank-one sums wrong.
"""


@cache
def _compiled() -> Any:
    """The numba-compiled :func:`_step` and its helpers (cached on disk), or None without numba.

    Serial and ``nogil``: :func:`csr_products` runs it on Python threads, so no numba
    threading layer is involved and a forked child can call it.
    """
    numba = dispatch.load_numba()
    if numba is None:
        return None
    from numba.extending import register_jitable

    for helper in _STEP_HELPERS:
        register_jitable(helper)
    return numba.njit(cache=True, fastmath=False, nogil=True)(_step)


@cache
def _compiled_loop() -> Any:
    """The numba-compiled :func:`_all_steps` (cached on disk); needs :func:`_compiled` first."""
    numba = dispatch.load_numba()
    if numba is None or _compiled() is None:
        return None
    from numba.extending import register_jitable

    register_jitable(_step)
    return numba.njit(cache=True, fastmath=False, nogil=True)(_all_steps)
