"""Engine dispatch: which loop runs a bounded product, on how many threads, in which blocks.

The only module that decides. :func:`save_odd.engine.native.held_products` asks
:func:`strategy` and runs what it answers:

* ``fused``: the numba kernel of :mod:`save_odd.engine.kernels` (CSR or sparse plus rank one),
  every column in one pass over the rows per step. Importing numba costs more than it saves
  on small loops, so it runs from :data:`NUMBA_WORK` multiply-adds where numba is loaded, and
  from :data:`NUMBA_START_WORK` where it would have to be imported first (or once the loops
  this process ran on scipy add up to that: :func:`ran_on_scipy`). Where numba is loaded, a
  loop of small steps (:data:`ONE_CALL_STEP_WORK`) runs fused too: all its steps are one
  compiled call, without the per-step cost that scipy's products have.
* ``stacked`` / ``rank-one``: scipy's single-vector product on the block-diagonal stack of the
  columns (plus ``u (v . x)`` per column for the rank-one form), split over
  :func:`sparse_threads` threads.
* ``columns``: one gemv per column of a dense matrix that fits in cache (OpenBLAS is slow on
  thin matrix products).
* ``blocks``: a dense matrix larger than the cache, up to four columns: one pass over it per
  step, row block by row block (:func:`row_blocks`), every column multiplied while the block
  is in cache.
* ``gemm``: more columns on a dense matrix: one matrix product per step and row block
  (:func:`save_odd.engine.kernels.dense_products`).

Threads: :func:`cpu_count` is the CPUs this process may use, worked out once;
:func:`thread_cap` caps it by ``SAVE_ODD_NUM_THREADS``; :func:`limit_worker_threads` is what a
worker process of a campaign runs first, so that its BLAS pool and the engine's threads share
the machine with the other workers instead of each taking every core.
"""

from __future__ import annotations

import importlib
import os
import sys
from functools import cache
from types import ModuleType
from typing import Any, Literal

import numpy as np

from save_odd.lazy import issparse
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = [
    "BLOCK_BYTES",
    "GEMV_CACHE_BYTES",
    "KERNEL_VARIABLE",
    "NUMBA_START_WORK",
    "NUMBA_WORK",
    "ONE_CALL_STEP_WORK",
    "THREADS_VARIABLE",
    "THREAD_NNZ",
    "Strategy",
    "cpu_count",
    "fused",
    "limit_worker_threads",
    "load_numba",
    "numba_allowed",
    "ran_on_scipy",
    "reads_per_column",
    "row_blocks",
    "sparse_threads",
    "strategy",
    "thread_cap",
    "worker_threads",
]

Strategy = Literal["fused", "stacked", "rank-one", "columns", "blocks", "gemm"]
"""How :func:`save_odd.engine.native.held_products` runs ``m`` columns (module docstring)."""

THREADS_VARIABLE = "SAVE_ODD_NUM_THREADS"
"""Environment variable capping the engine's threads (``1`` keeps every kernel on one)."""
KERNEL_VARIABLE = "SAVE_ODD_KERNEL"
"""``scipy`` keeps every CSR and rank-one loop off the numba kernel; otherwise (unset, or
``numba``) the work thresholds decide, where numba is installed."""

NUMBA_WORK = 5 * 10**7
"""Multiply-adds (non-zeros + rows, times columns and steps) from which a CSR or rank-one loop
runs fused once numba is loaded in the process (about 0.1 s of scipy work)."""
NUMBA_START_WORK = 2 * 10**9
"""Multiply-adds from which a loop is worth importing numba and loading its cached kernel
first (that import costs about what the fused kernel saves on one check of a million
states; ``benchmarks/kernels.py`` and ``benchmarks/scale.py`` measure both)."""

ONE_CALL_STEP_WORK = 8_000
"""Multiply-adds of one step (non-zeros + rows, times columns) up to which a loop runs fused
wherever numba is loaded, whatever its length: such a loop is one compiled call (no row
split), 3.8-12 times as fast as scipy's per-step products at 30-200 states, 1-2 columns
(``benchmarks/small_loops.py``); at 2,000 states and one column (16,000 a step) the two were
close on a CSR matrix (scipy at 0.8 of the compiled call's speed in one run, 1.3 in another)
and on its rank-one form (1.45-1.7), at two columns (32,000) scipy was slower (2.2-3.6), so the
bound sits below all of them."""
BLOCK_BYTES = 4 * 2**20
"""Bytes of dense matrix rows per block in the one-pass dense loops (``blocks`` and ``gemm``):
large enough that each BLAS thread gets many rows, small enough to stay in cache while every
column is multiplied with it (``benchmarks/kernels.py`` compares block sizes)."""
GEMV_CACHE_BYTES = 16 * 2**20
"""Dense matrices up to this size are multiplied one column at a time for up to 4 columns."""
THREAD_NNZ = 50_000
"""CSR matrices with at least this many non-zeros split their columns over two threads (below
it, the threads' start-up costs more than they save: ``benchmarks/engine.py``)."""

_SCIPY_WORK = [0]
"""Multiply-adds of this process's big loops that ran on scipy (see :func:`ran_on_scipy`)."""


@cache
def cpu_count() -> int:
    """The CPUs this process may use (its affinity where the platform has one), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)  # pragma: no cover - not on Linux


def thread_cap() -> int:
    """The engine's threads: :func:`cpu_count`, capped by ``SAVE_ODD_NUM_THREADS`` when set.

    A value that is not a positive integer is ignored (the CPUs decide).

    Example:
        >>> thread_cap() >= 1
        True
    """
    cap = os.environ.get(THREADS_VARIABLE, "").strip()
    cpus = cpu_count()
    return min(cpus, int(cap)) if cap.isdigit() and int(cap) > 0 else cpus


def worker_threads(workers: int) -> int:
    """Threads each of ``workers`` processes may use: an equal share of :func:`thread_cap`.

    Example:
        >>> worker_threads(10**6)
        1
    """
    return max(1, thread_cap() // max(1, workers))


def limit_worker_threads(workers: int) -> None:
    """Cap this worker process's BLAS pool and engine threads at :func:`worker_threads`.

    Run first in each of ``workers`` processes started side by side: without it every worker's
    OpenBLAS starts one thread per core and the workers oversubscribe the machine. The cap of
    the engine (``SAVE_ODD_NUM_THREADS``) is set for the process unless the user set it.
    """
    from threadpoolctl import threadpool_limits

    threads = worker_threads(workers)
    os.environ.setdefault(THREADS_VARIABLE, str(threads))
    threadpool_limits(limits=threads, user_api="blas")


def row_blocks(n: int) -> list[tuple[int, int]]:
    """Row ranges ``[a, b)`` of an ``(n, n)`` float64 matrix of :data:`BLOCK_BYTES` each.

    The one block rule of the dense one-pass loops (at least 8 rows a block).

    Example:
        >>> row_blocks(3)
        [(0, 3)]
    """
    rows = max(8, BLOCK_BYTES // (8 * max(n, 1)))
    return [(a, min(a + rows, n)) for a in range(0, n, rows)]


@cache
def load_numba() -> ModuleType | None:
    """numba, imported on first use, or None when it is not installed."""
    try:
        return importlib.import_module("numba")
    except ImportError:
        return None


def _work(matrix: Any, m: int, steps: int) -> int:
    nnz = int(matrix.sparse.nnz if isinstance(matrix, SparsePlusRankOne) else matrix.nnz)
    return (nnz + int(matrix.shape[0])) * m * max(steps, 1)


def numba_allowed() -> bool:
    """False where ``SAVE_ODD_KERNEL=scipy`` keeps every loop off the numba kernel."""
    return os.environ.get(KERNEL_VARIABLE, "").strip().lower() != "scipy"


def fused(matrix: Any, m: int, steps: int) -> bool:
    """Whether a loop of ``steps`` products on ``m`` columns runs on the numba kernel.

    Never for a dense matrix, with ``SAVE_ODD_KERNEL=scipy`` or without numba; for a CSR or
    rank-one matrix from :data:`NUMBA_WORK` multiply-adds (or steps of at most
    :data:`ONE_CALL_STEP_WORK`) where numba is loaded, and from :data:`NUMBA_START_WORK` (or
    NUMBA_WORK once such loops ran NUMBA_START_WORK on scipy: :func:`ran_on_scipy`) where it
    would be imported first.
    """
    if isinstance(matrix, np.ndarray):
        return False
    if not numba_allowed():
        return False
    work = _work(matrix, m, steps)
    if "numba" in sys.modules:
        due = work >= NUMBA_WORK or _work(matrix, m, 1) <= ONE_CALL_STEP_WORK
    else:  # one big loop, or enough loops of NUMBA_WORK on scipy, pay for loading it
        due = work >= NUMBA_START_WORK or (
            work >= NUMBA_WORK and _SCIPY_WORK[0] >= NUMBA_START_WORK
        )
    return due and load_numba() is not None


def ran_on_scipy(matrix: Any, m: int, steps: int) -> None:
    """Count a CSR or rank-one loop of at least :data:`NUMBA_WORK` that ran on scipy.

    Once such loops add up to :data:`NUMBA_START_WORK` in a process (a service or a runtime
    loop checking a big model again and again), the next one loads numba: from there the
    process has paid the import it would have paid at the start.
    """
    work = _work(matrix, m, steps)
    if work >= NUMBA_WORK:
        _SCIPY_WORK[0] += work


def strategy(matrix: Any, m: int, steps: int) -> Strategy:
    """How ``steps`` products on ``m`` columns of the prepared ``matrix`` run (module docstring).

    Args:
        matrix: The prepared matrix: C-contiguous float64 ndarray, CSR or SparsePlusRankOne.
        m: The number of value columns.
        steps: The number of products.

    Returns:
        The strategy :func:`save_odd.engine.native.held_products` runs.

    Example:
        >>> strategy(np.eye(3), 2, 10), strategy(np.eye(3), 6, 10)
        ('columns', 'gemm')
    """
    if fused(matrix, m, steps):
        return "fused"
    if isinstance(matrix, SparsePlusRankOne):
        return "rank-one"
    if issparse(matrix):
        return "stacked"
    if m <= 4 and matrix.nbytes > GEMV_CACHE_BYTES:
        return "blocks"
    if m <= 4:
        return "columns"
    return "gemm"


def reads_per_column(matrix: Any, m: int) -> bool:
    """Whether the products read a dense matrix once per column and step (``columns``).

    The benchmark's memory-traffic bound counts ``m`` passes over the matrix per step then,
    one otherwise.
    """
    return isinstance(matrix, np.ndarray) and strategy(matrix, m, 1) == "columns"


def sparse_threads(matrix: Any, m: int) -> int:
    """Threads for ``m`` columns on a CSR matrix: two from :data:`THREAD_NNZ` non-zeros.

    One where there is one column, the matrix is small, or :func:`thread_cap` is 1.

    Args:
        matrix: The CSR matrix.
        m: The number of value columns.

    Returns:
        1 or 2: the stacked loop splits the columns over this many threads.
    """
    if m < 2 or matrix.nnz < THREAD_NNZ:
        return 1
    return min(2, thread_cap())
