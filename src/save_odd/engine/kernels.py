"""Fused kernels: every column of a bounded horizon in one pass over the matrix per step.

:func:`held_products` runs the loop of :func:`save_odd.engine.native.held_products`
(``x <- P x``, held entries back to their start value, an exact fixed point stops it, every
iterate optionally recorded) for all ``m`` columns at once:

* CSR and :class:`~save_odd.scg.lowrank.SparsePlusRankOne` matrices: a numba kernel reads
  each row once per step for every column, adds the rank-one term ``u (v . x)`` on the fly
  (the next step's ``v . x`` is summed while the rows are written), sets the held entries
  back and notes whether anything moved, all in one pass over the rows, split over threads.
  No fast-math: every entry is summed in scipy's order, so values equal scipy's to rounding
  of the rank-one dot product (1e-15). numba is imported only for loops big enough
  (:data:`NUMBA_START_WORK`, then :data:`NUMBA_WORK`) and only if installed; without it the
  same loop runs on scipy.
* dense matrices: one matrix product ``P @ X`` of the whole ``(n, m)`` block per step, row
  block by row block (each block in L2 while it multiplies every column), so the matrix is
  read once per step, not once per property.
"""

from __future__ import annotations

import importlib
import os
import sys
import threading
from functools import cache
from types import ModuleType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from save_odd.lazy import lazy_module
from save_odd.scg.lowrank import SparsePlusRankOne

if TYPE_CHECKING:
    import scipy.sparse as sp
else:
    sp = lazy_module("scipy.sparse")

__all__ = [
    "BLOCK_BYTES",
    "CHUNK_ROWS",
    "KERNEL_VARIABLE",
    "NUMBA_START_WORK",
    "NUMBA_WORK",
    "Backend",
    "backend_for",
    "csr_products",
    "dense_products",
    "held_products",
    "kernel_threads",
    "load_numba",
    "takes",
]

Backend = Literal["numba", "scipy", "dense"]
"""How :func:`held_products` runs: the numba CSR kernel, its scipy fallback, or BLAS."""

KERNEL_VARIABLE = "SAVE_ODD_KERNEL"
"""``numba`` opts in to the fused numba kernel for CSR and rank-one loops above the thresholds.

Off by default: on the quiet machine (``benchmarks/kernels.py``, 21:19 UTC) it ran 0.35-0.86x
the speed of native's own stacked loop at 10^4 and 1.2 x 10^5 states, and its import and cached
compile cost 1.6 s a process; under heavy load it had measured faster (README, Large ODDs).
"""

NUMBA_WORK = 5 * 10**7
"""Multiply-adds (non-zeros + rows, times columns and steps) from which a CSR product loop
uses numba once numba is loaded in the process (0.1 s of scipy work and up)."""
NUMBA_START_WORK = 2 * 10**9
"""Multiply-adds from which a loop loads numba first: importing it and loading the cached
kernel took 0.74 s + 0.84 s in a fresh process (compiling it, once per install, 27 s;
``benchmarks/kernels.py``, a loaded 2-core machine), more than the fused kernel saves on
one check of 10^5 states (0.35 s against 0.73 s); a long-lived process that has loaded it
(synthesis of a big model, the runtime loop, the service) uses it from NUMBA_WORK up."""
CHUNK_ROWS = 2048
"""Rows per work item of the numba kernel (the threads take chunks; sums are per chunk,
so the values do not depend on the number of threads)."""
BLOCK_BYTES = 512 * 2**10
"""Rows of a dense matrix per block: 512 KB blocks stay in L2 while OpenBLAS packs and
multiplies them (CPU time, one BLAS thread: 1.9x faster than one gemv per column at
N = 1000, m = 2, 3.5x at m = 4, 1.6-2.7x at N = 2000; faster than 128 KB and 2 MB blocks;
the one-pass check against per-property gemv is in benchmarks/kernels.py)."""
_THREADS_VARIABLE = "SAVE_ODD_NUM_THREADS"  # the cap of save_odd.engine.native, shared

_prange: Any = range  # numba.prange once numba is loaded (see _compiled)
_LOCK = threading.Lock()
"""One kernel call at a time: numba's fork-safe workqueue layer is not thread-safe."""


@cache
def load_numba() -> ModuleType | None:
    """numba, imported on first use, or None when it is not installed."""
    try:
        return importlib.import_module("numba")
    except ImportError:
        return None


def kernel_threads() -> int:
    """Threads of the numba kernel: the CPUs this process may use, capped by the environment.

    ``SAVE_ODD_NUM_THREADS`` (also the cap of the native scipy kernels) limits them.
    """
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cap = os.environ.get(_THREADS_VARIABLE, "").strip()
    limit = int(cap) if cap.isdigit() and int(cap) > 0 else cpus or 1
    return max(1, min(cpus or 1, limit))


def _work(matrix: Any, m: int, steps: int) -> int:
    nnz = int(matrix.sparse.nnz if isinstance(matrix, SparsePlusRankOne) else matrix.nnz)
    n = int(matrix.shape[0])
    return (nnz + n) * m * max(steps, 1)


def backend_for(matrix: Any, m: int, steps: int) -> Backend | None:
    """Which kernel :func:`held_products` would use, or None where native's own loop is best.

    Args:
        matrix: The prepared matrix (ndarray, CSR or SparsePlusRankOne).
        m: The number of value columns.
        steps: The number of products.

    Returns:
        ``"numba"`` for a CSR or rank-one matrix with at least :data:`NUMBA_WORK` multiply-adds
        when numba is loaded (:data:`NUMBA_START_WORK` when it is not, but installed),
        ``"dense"`` for a dense matrix and at least two columns, None otherwise: a smaller CSR
        or rank-one matrix (native's stacked loop, its columns on two threads, adds the
        rank-one term itself: 0.12 against 0.23 s for 117,649 situations and 2 columns,
        measured with benchmarks/scale.py) or one dense column (one gemv is already one pass).
    """
    if isinstance(matrix, np.ndarray):
        return "dense" if m >= 2 else None
    if os.environ.get(KERNEL_VARIABLE, "").strip().lower() != "numba":
        return None  # native's stacked loop: measured faster here (see KERNEL_VARIABLE)
    threshold = NUMBA_WORK if "numba" in sys.modules else NUMBA_START_WORK
    if _work(matrix, m, steps) >= threshold and load_numba() is not None:
        return "numba"
    return None


def takes(matrix: Any, m: int, steps: int) -> bool:
    """Whether :func:`held_products` should run this loop (the dispatch of the native engine)."""
    return backend_for(matrix, m, steps) is not None


def held_products(
    matrix: Any,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None = None,
    backend: Backend | None = None,
) -> NDArray[np.float64]:
    """``steps`` times: ``x <- P x``, then the entries marked in ``reset`` back to ``start``.

    The contract of :func:`save_odd.engine.native.held_products`: an iterate equal to the one
    before is an exact fixed point, where the loop stops and the rest of ``record`` is
    filled with it.

    Args:
        matrix: The (n, n) matrix: C-contiguous float64 ndarray, CSR (sorted indices) or
            :class:`~save_odd.scg.lowrank.SparsePlusRankOne`.
        start: (n, m) initial values ``x_0``.
        reset: (n, m) entries held at their ``start`` value.
        steps: The number of products (>= 0).
        record: Optional ``(steps + 1, n, m)`` array (any strides) receiving every ``x_i``.
        backend: Force a kernel (``"numba"``, ``"scipy"`` or ``"dense"``); by default
            :func:`backend_for` chooses (``"scipy"`` where it would leave the loop to native).

    Returns:
        (n, m) ``x_steps``, float64.
    """
    start = np.ascontiguousarray(start, dtype=np.float64)
    reset = np.ascontiguousarray(reset, dtype=np.bool_)
    if record is not None:
        record[0] = start
    if backend is None:
        backend = backend_for(matrix, start.shape[1], steps)
        if backend is None:
            backend = "dense" if isinstance(matrix, np.ndarray) else "scipy"
    if backend == "dense":
        return dense_products(np.asarray(matrix), start, reset, steps, record)
    return csr_products(matrix, start, reset, steps, record, numba=backend == "numba")


def dense_products(
    matrix: NDArray[np.float64],
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """:func:`held_products` on a dense matrix: one ``P @ X`` per step for every column.

    The matrix goes row block by row block (:data:`BLOCK_BYTES`), every column with each.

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
    rows = max(8, BLOCK_BYTES // (8 * n))
    blocks = [(a, min(a + rows, n)) for a in range(0, n, rows)]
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
    """:func:`held_products` on a CSR or sparse-plus-rank-one matrix, all columns per pass.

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
    start = np.ascontiguousarray(start, dtype=np.float64)
    reset = np.ascontiguousarray(reset, dtype=np.bool_)
    kernel = _compiled() if numba else None
    if kernel is None:
        return _scipy_products(csr, spread, weights, rank_one, start, reset, steps, record)
    compiled, set_threads, most = kernel
    n = start.shape[0]
    bounds = np.arange(0, n + CHUNK_ROWS, CHUNK_ROWS, dtype=np.int64)
    bounds[-1] = n
    out = np.array(start)
    sink = record if record is not None else np.empty((1, 1, 1))
    with _LOCK:
        set_threads(min(kernel_threads(), most))
        _run(compiled, csr, spread, weights, rank_one, out, start, reset, steps, sink, bounds)
    return out


def _run(
    kernel: Any,
    csr: sp.csr_array,
    spread: Any,
    weights: Any,
    rank_one: bool,
    out: Any,
    start: Any,
    reset: Any,
    steps: int,
    sink: Any,
    bounds: Any,
) -> None:
    """Call the compiled kernel (``sink`` is the record, or a dummy when not recording)."""
    kernel(
        _unsigned(csr.indptr),
        _unsigned(csr.indices),
        csr.data,
        np.ascontiguousarray(spread, dtype=np.float64),
        np.ascontiguousarray(weights, dtype=np.float64),
        rank_one,
        out,
        start,
        reset,
        steps,
        sink,
        sink.shape[0] > 1,
        bounds,
    )


def _unsigned(index: NDArray[Any]) -> NDArray[Any]:
    """An index array viewed as unsigned (its entries are >= 0): no wrap-around checks."""
    return index.view(np.uint32 if index.dtype.itemsize == 4 else np.uint64)


def _scipy_products(
    csr: sp.csr_array,
    spread: NDArray[np.float64],
    weights: NDArray[np.float64],
    rank_one: bool,
    start: NDArray[np.float64],
    reset: NDArray[np.bool_],
    steps: int,
    record: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """The numba kernel's loop on scipy: ``S @ X`` plus ``outer(u, v @ X)`` per step."""
    where = np.flatnonzero(reset)
    values = start.ravel()[where]
    x = np.array(start)
    for i in range(steps):
        y = np.asarray(csr @ x, dtype=np.float64)
        if rank_one:
            y += np.outer(spread, weights @ x)
        y.ravel()[where] = values
        if record is not None:
            record[i + 1] = y
        if np.array_equal(y, x):  # an exact fixed point
            if record is not None:
                record[i + 2 :] = y
            break
        x = y
    return x


def _fused(
    indptr: Any,
    indices: Any,
    data: Any,
    spread: Any,
    weights: Any,
    rank_one: bool,
    x: Any,
    start: Any,
    reset: Any,
    steps: int,
    record: Any,
    recording: bool,
    bounds: Any,
) -> int:  # pragma: no cover - compiled by numba (the tests run it through csr_products)
    """The numba kernel: ``steps`` fused steps on ``x``, written back in place.

    ``indptr`` and ``indices`` are unsigned views (no negative-index checks in the gathers).
    The rows go in chunks of :data:`CHUNK_ROWS` (a work item of the threads); a chunk's
    rows are read once per group of four, two or one columns, each column with its own
    accumulator summed in the order of the row's entries, as scipy does. A chunk stays in L2
    between its groups, so the matrix streams from memory once per step for all columns.
    Returns the number of steps run (fewer at an exact fixed point).
    """
    n, m = x.shape
    chunks = bounds.size - 1
    out = x
    x = out.copy()
    y = np.empty_like(x)
    dots = np.zeros(m)
    partial = np.zeros((chunks, m))
    moved = np.zeros(chunks, dtype=np.bool_)
    held = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        for j in range(m):
            if reset[i, j]:
                held[i] = True
            if rank_one:
                dots[j] += weights[i] * x[i, j]
    done = 0
    for step in range(steps):
        for c in _prange(chunks):
            first = bounds[c]
            last = bounds[c + 1]
            j = 0
            while j < m:  # the chunk's rows (in L2) once per group of columns
                if m - j >= 4:
                    for i in range(first, last):
                        a0 = 0.0
                        a1 = 0.0
                        a2 = 0.0
                        a3 = 0.0
                        for p in range(indptr[i], indptr[i + 1]):
                            col = indices[p]
                            d = data[p]
                            a0 += d * x[col, j]
                            a1 += d * x[col, j + 1]
                            a2 += d * x[col, j + 2]
                            a3 += d * x[col, j + 3]
                        y[i, j] = a0
                        y[i, j + 1] = a1
                        y[i, j + 2] = a2
                        y[i, j + 3] = a3
                    j += 4
                elif m - j >= 2:
                    for i in range(first, last):
                        a0 = 0.0
                        a1 = 0.0
                        for p in range(indptr[i], indptr[i + 1]):
                            col = indices[p]
                            d = data[p]
                            a0 += d * x[col, j]
                            a1 += d * x[col, j + 1]
                        y[i, j] = a0
                        y[i, j + 1] = a1
                    j += 2
                else:
                    for i in range(first, last):
                        a0 = 0.0
                        for p in range(indptr[i], indptr[i + 1]):
                            a0 += data[p] * x[indices[p], j]
                        y[i, j] = a0
                    j += 1
            changed = False
            sums = np.zeros(m)
            for i in range(first, last):
                if rank_one or held[i]:
                    for j in range(m):
                        value = y[i, j]
                        if rank_one:
                            value += spread[i] * dots[j]
                        if held[i] and reset[i, j]:
                            value = start[i, j]
                        y[i, j] = value
                        if rank_one:
                            sums[j] += weights[i] * value
                for j in range(m):
                    changed |= y[i, j] != x[i, j]
            moved[c] = changed
            for j in range(m):
                partial[c, j] = sums[j]
        done = step + 1
        if recording:
            record[step + 1] = y
        x, y = y, x
        if rank_one:
            for j in range(m):
                total = 0.0
                for c in range(chunks):
                    total += partial[c, j]
                dots[j] = total
        if not moved.any():
            if recording:
                for later in range(step + 2, record.shape[0]):
                    record[later] = x
            break
    out[:] = x
    return done


@cache
def _compiled() -> tuple[Any, Any, int] | None:
    """The numba-compiled :func:`_fused` (cached on disk), its thread setter and most threads.

    None without numba. Unless ``NUMBA_THREADING_LAYER`` says otherwise, numba's fork-safe
    layer runs it (campaigns fork workers; GNU OpenMP aborts in a forked child).
    """
    numba = load_numba()
    if numba is None:
        return None
    global _prange
    _prange = numba.prange
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "forksafe"
    kernel = numba.njit(cache=True, parallel=True, fastmath=False, nogil=True)(_fused)
    return kernel, numba.set_num_threads, int(numba.config.NUMBA_NUM_THREADS)
