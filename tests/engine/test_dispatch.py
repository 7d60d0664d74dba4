"""The one place that decides how the engine runs: strategies, threads, blocks, worker caps."""

from __future__ import annotations

import multiprocessing
import os
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

from save_odd.engine import dispatch
from save_odd.scg.lowrank import SparsePlusRankOne


def _csr(n: int, per_row: int) -> sp.csr_array:
    rows = np.repeat(np.arange(n), per_row)
    cols = (rows + np.tile(np.arange(per_row), n)) % n
    return sp.csr_array((np.full(n * per_row, 1.0 / per_row), (rows, cols)), shape=(n, n))


def test_each_matrix_kind_gets_its_strategy(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(dispatch.KERNEL_VARIABLE, "scipy")  # no fused kernel in this test
    csr = _csr(50, 3)
    rank_one = SparsePlusRankOne(csr, np.full(50, 0.01), np.full(50, 1 / 50))
    assert dispatch.strategy(csr, 3, 10) == "stacked"
    assert dispatch.strategy(rank_one, 3, 10) == "rank-one"
    assert dispatch.strategy(np.eye(10), 4, 10) == "columns"
    assert dispatch.strategy(np.eye(10), 5, 10) == "gemm"
    monkeypatch.setattr(dispatch, "GEMV_CACHE_BYTES", 0)
    assert dispatch.strategy(np.eye(10), 4, 10) == "blocks"
    assert dispatch.reads_per_column(np.eye(10), 4) is False
    monkeypatch.setattr(dispatch, "GEMV_CACHE_BYTES", 10**9)
    assert dispatch.reads_per_column(np.eye(10), 4) is True


def test_the_fused_kernel_only_for_big_sparse_loops(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(dispatch.KERNEL_VARIABLE, raising=False)
    monkeypatch.setattr(dispatch, "load_numba", lambda: object())  # as if installed and loaded
    monkeypatch.setattr(dispatch, "NUMBA_WORK", 0)
    monkeypatch.setattr(dispatch, "NUMBA_START_WORK", 0)
    assert dispatch.strategy(_csr(20, 2), 2, 5) == "fused"
    assert dispatch.strategy(np.eye(20), 2, 5) == "columns"  # never for a dense matrix
    monkeypatch.setenv(dispatch.KERNEL_VARIABLE, "scipy")
    assert dispatch.strategy(_csr(20, 2), 2, 5) == "stacked"


@pytest.mark.parametrize("n", [1, 7, 100, 3000])
def test_row_blocks_cover_the_rows_once(monkeypatch: pytest.MonkeyPatch, n: int) -> None:
    monkeypatch.setattr(dispatch, "BLOCK_BYTES", 8 * 64 * 10)  # 10 rows of 64 columns
    blocks = dispatch.row_blocks(n)
    covered = np.concatenate([np.arange(a, b) for a, b in blocks])
    np.testing.assert_array_equal(covered, np.arange(n))
    assert all(b - a >= min(8, n) for a, b in blocks[:-1])


def test_threads_follow_the_cap(monkeypatch: pytest.MonkeyPatch) -> None:
    cpus = dispatch.cpu_count()
    assert cpus == len(os.sched_getaffinity(0))
    monkeypatch.setenv(dispatch.THREADS_VARIABLE, "1")
    assert dispatch.thread_cap() == 1
    assert dispatch.sparse_threads(_csr(dispatch.THREAD_NNZ, 1), 2) == 1
    monkeypatch.setenv(dispatch.THREADS_VARIABLE, "nonsense")
    assert dispatch.thread_cap() == cpus
    assert dispatch.sparse_threads(_csr(dispatch.THREAD_NNZ, 1), 2) == min(2, cpus)
    assert dispatch.sparse_threads(_csr(dispatch.THREAD_NNZ, 1), 1) == 1  # one column
    assert dispatch.sparse_threads(_csr(100, 1), 2) == 1  # small: one thread
    assert dispatch.worker_threads(cpus) == 1
    assert dispatch.worker_threads(1) == cpus


def _limits_in_child(queue: Any) -> None:
    from threadpoolctl import threadpool_info

    os.environ.pop(dispatch.THREADS_VARIABLE, None)
    dispatch.limit_worker_threads(10**6)
    blas = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    queue.put((os.environ[dispatch.THREADS_VARIABLE], blas))


def test_a_worker_caps_its_blas_and_engine_threads() -> None:
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    child = context.Process(target=_limits_in_child, args=(queue,))
    child.start()
    threads, blas = queue.get(timeout=120)
    child.join(timeout=60)
    assert threads == "1"
    assert blas and set(blas) == {1}
