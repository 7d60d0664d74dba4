"""The fused kernels against a plain scipy loop, with and without numba."""

from __future__ import annotations

import os
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.engine import dispatch, kernels
from save_odd.engine.check import check
from save_odd.engine.native import held_products, prepare_matrix
from save_odd.scg import AugmentedSCG
from save_odd.scg.lowrank import SparsePlusRankOne


def reference(
    matrix: Any,
    start: np.ndarray,
    reset: np.ndarray,
    steps: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The contract, written plainly: products, held entries back, stop at a fixed point."""
    x = start.copy()
    record = np.empty((steps + 1, *start.shape))
    record[0] = x
    for i in range(steps):
        y = np.asarray(matrix @ x, dtype=np.float64)
        y[reset] = start[reset]
        record[i + 1] = y
        if np.array_equal(y, x):
            record[i + 2 :] = y
            break
        x = y
    return x, record


def random_csr(rng: np.random.Generator, n: int, per_row: int, absorbing: int) -> sp.csr_array:
    """A row-stochastic CSR matrix with ``absorbing`` absorbing rows."""
    cols = rng.integers(0, n, size=(n, per_row))
    rows = np.repeat(np.arange(n), per_row)
    matrix = sp.csr_array((rng.random(n * per_row) + 0.01, (rows, cols.ravel())), shape=(n, n))
    dense_rows = np.asarray(matrix.sum(axis=1)).ravel()
    matrix = sp.csr_array(sp.diags_array(1.0 / dense_rows) @ matrix)
    loops = rng.choice(n, size=min(absorbing, n), replace=False)
    keep = np.ones(n)
    keep[loops] = 0.0
    eye = sp.csr_array((np.ones(loops.size), (loops, loops)), shape=(n, n))
    out = sp.csr_array(sp.diags_array(keep) @ matrix + eye)
    out.sort_indices()
    return out


def rank_one(rng: np.random.Generator, csr: sp.csr_array, alpha: float) -> SparsePlusRankOne:
    """``diag(w) C + alpha w 1^T`` as the uniform Dirichlet prior makes it (failures explicit)."""
    n = csr.shape[0]
    counts = sp.csr_array(csr * rng.integers(1, 20, size=(n, 1)))
    w = 1.0 / (np.asarray(counts.sum(axis=1)).ravel() + alpha * n)
    spread = alpha * w
    spread[-2:] = 0.0  # two failure rows: explicit self-loops
    sparse = sp.lil_array(sp.diags_array(w) @ counts)
    sparse[-2:] = 0.0
    sparse[n - 2, n - 2] = 1.0
    sparse[n - 1, n - 1] = 1.0
    return SparsePlusRankOne.uniform(sp.csr_array(sparse), spread)


@st.composite
def problems(draw: st.DrawFn) -> dict[str, Any]:
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(3, 40))
    m = draw(st.integers(1, 9))
    csr = random_csr(rng, n, draw(st.integers(1, 5)), draw(st.integers(0, 3)))
    matrix: Any = rank_one(rng, csr, draw(st.floats(0.01, 2.0))) if draw(st.booleans()) else csr
    kind = draw(st.sampled_from(["random", "indicator", "stationary"]))
    if kind == "random":
        start = rng.random((n, m))
    elif kind == "indicator":
        start = (rng.random((n, m)) < 0.2).astype(np.float64)
    else:  # every product leaves it as it is: a fixed point at the first step
        start = np.ones((n, m)) if draw(st.booleans()) else np.zeros((n, m))
    reset = rng.random((n, m)) < draw(st.sampled_from([0.0, 0.1, 0.5, 1.0]))
    return {
        "matrix": matrix,
        "start": start,
        "reset": reset,
        "steps": draw(st.integers(0, 25)),
        "split": draw(st.booleans()),  # the rows in two parts on two threads, or in one
    }


@settings(deadline=None, max_examples=150)
@given(problem=problems(), backend=st.sampled_from(["numba", "scipy"]))
def test_the_kernel_equals_scipy(problem: dict[str, Any], backend: kernels.Backend) -> None:
    matrix, start, reset, steps = (problem[k] for k in ("matrix", "start", "reset", "steps"))
    expected, expected_record = reference(matrix, start, reset, steps)
    record = np.full((steps + 1, *start.shape), np.nan)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(kernels, "ROW_SPLIT_WORK", 0 if problem["split"] else 10**12)
        got = kernels.backend_products(matrix, start, reset, steps, record, backend=backend)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(record, expected_record, rtol=0, atol=1e-12)
    if isinstance(matrix, sp.csr_array):  # summed in scipy's order: the very same numbers
        np.testing.assert_array_equal(got, expected)


@settings(deadline=None, max_examples=25)
@given(problem=problems())
def test_without_numba_the_same_loop_runs_on_scipy(problem: dict[str, Any]) -> None:
    matrix, start, reset, steps = (problem[k] for k in ("matrix", "start", "reset", "steps"))
    expected, _ = reference(matrix, start, reset, steps)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(dispatch, "load_numba", lambda: None)
        patch.setattr(dispatch, "NUMBA_WORK", 0)
        assert not dispatch.fused(matrix, start.shape[1], steps)  # native's own loop
        got = kernels.backend_products(matrix, start, reset, steps, backend="numba")  # falls back
        native = held_products(matrix, start, reset, steps)  # the dispatch of the engine
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(native, expected, rtol=0, atol=1e-12)


@settings(deadline=None, max_examples=60)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 200),
    m=st.integers(1, 6),
    steps=st.integers(0, 20),
    block=st.sampled_from([64, 4096, 512 * 2**10]),
)
def test_dense_products_equal_a_plain_loop(
    seed: int, n: int, m: int, steps: int, block: int
) -> None:
    rng = np.random.default_rng(seed)
    matrix = rng.random((n, n)) * (rng.random((n, n)) < 0.5)
    matrix[np.arange(n), np.arange(n)] += 1e-3
    matrix /= matrix.sum(axis=1, keepdims=True)
    absorbing = rng.random(n) < 0.2
    matrix[absorbing] = 0.0
    matrix[absorbing, absorbing] = 1.0
    start = (rng.random((n, m)) < 0.3).astype(np.float64)
    reset = rng.random((n, m)) < 0.2
    expected, expected_record = reference(matrix, start, reset, steps)
    record = np.full((steps + 1, n, m), np.nan)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(dispatch, "BLOCK_BYTES", block)  # a few rows per block up to one block
        got = kernels.backend_products(np.ascontiguousarray(matrix), start, reset, steps, record)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)
    np.testing.assert_allclose(record, expected_record, rtol=0, atol=1e-13)


def test_a_strided_record_like_synthesis_passes_it() -> None:
    rng = np.random.default_rng(4)
    csr = random_csr(rng, 300, 4, 5)
    start = (rng.random((300, 3)) < 0.1).astype(np.float64)
    reset = rng.random((300, 3)) < 0.05
    iterates = np.empty((3, 9, 300))  # (columns, steps + 1, n), written through a transpose
    kernels.backend_products(csr, start, reset, 8, iterates.transpose(1, 2, 0), backend="numba")
    _, expected = reference(csr, start, reset, 8)
    np.testing.assert_array_equal(iterates.transpose(1, 2, 0), expected)


def test_the_result_does_not_depend_on_the_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    op = rank_one(rng, random_csr(rng, 5000, 6, 10), 0.5)
    start = (rng.random((5000, 2)) < 0.01).astype(np.float64)
    reset = np.zeros((5000, 2), dtype=bool)
    results = []
    monkeypatch.setattr(kernels, "ROW_SPLIT_WORK", 0)  # two parts of the rows at this size
    for threads in ("1", "2"):
        monkeypatch.setenv("SAVE_ODD_NUM_THREADS", threads)
        results.append(kernels.backend_products(op, start, reset, 30, backend="numba"))
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_allclose(results[0], reference(op, start, reset, 30)[0], atol=1e-12)


class _FailingRecord(np.ndarray):  # type: ignore[type-arg]
    """A record whose second half of the rows cannot be written after step 3."""

    def __setitem__(self, key: Any, value: Any) -> None:
        later = isinstance(key, tuple) and isinstance(key[0], int) and key[0] > 3
        if later and isinstance(key[1], slice) and (key[1].start or 0) > 0:
            raise RuntimeError("record refused")
        super().__setitem__(key, value)


def test_a_failing_part_stops_both_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("numba")
    rng = np.random.default_rng(9)
    csr = random_csr(rng, 2000, 4, 0)
    start, reset = np.ones((2000, 2)), np.zeros((2000, 2), dtype=bool)
    record = np.zeros((51, 2000, 2)).view(_FailingRecord)
    monkeypatch.setattr(kernels, "ROW_SPLIT_WORK", 0)
    monkeypatch.setenv("SAVE_ODD_NUM_THREADS", "2")
    with pytest.raises(RuntimeError, match="record refused"):  # raised, not a wait forever
        kernels.backend_products(csr, start, reset, 50, record, backend="numba")
    assert record[3].all() and not record[5:].any()  # both stopped (the first at step 2 or 3)


@pytest.mark.parametrize(
    ("cap", "expected"),
    [("1", 1), ("64", None), ("", None), ("zero", None), ("0", None)],
)
def test_kernel_threads_follow_the_cap(
    monkeypatch: pytest.MonkeyPatch, cap: str, expected: int | None
) -> None:
    monkeypatch.setenv("SAVE_ODD_NUM_THREADS", cap)
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert dispatch.thread_cap() == (expected if expected is not None else cpus)


def test_numba_runs_unless_scipy_is_asked_for(monkeypatch: pytest.MonkeyPatch) -> None:
    big = sp.csr_array((np.ones(10), (np.arange(10), np.arange(10))), shape=(10, 10))
    dispatch.load_numba()
    monkeypatch.delenv(dispatch.KERNEL_VARIABLE, raising=False)
    assert dispatch.fused(big, 2, 10**9)  # on by default for big loops
    monkeypatch.setenv(dispatch.KERNEL_VARIABLE, "scipy")
    assert not dispatch.fused(big, 2, 10**9)
    monkeypatch.setattr(dispatch, "load_numba", lambda: None)
    monkeypatch.delenv(dispatch.KERNEL_VARIABLE)
    assert not dispatch.fused(big, 2, 10**9)  # not installed: scipy's loop


def test_backend_choice(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(dispatch.KERNEL_VARIABLE, raising=False)
    rng = np.random.default_rng(6)
    small = random_csr(rng, 100, 3, 0)
    low_rank = rank_one(rng, small, 1.0)
    with pytest.MonkeyPatch.context() as patch:
        patch.delitem(sys.modules, "numba", raising=False)  # a process that has not loaded it
        assert dispatch.strategy(small, 2, 50) == "stacked"  # native's own loop, no import
        assert dispatch.strategy(low_rank, 2, 50) == "rank-one"  # native, rank-one term
    dispatch.load_numba()
    assert dispatch.strategy(small, 2, 50) == "fused"  # small steps: one compiled call
    assert dispatch.strategy(low_rank, 2, 50) == "fused"
    assert dispatch.strategy(np.eye(4), 1, 50) == "columns"
    assert dispatch.strategy(np.eye(4), 2, 50) == "columns"  # one gemv per column
    assert dispatch.strategy(np.eye(4), 5, 50) == "gemm"  # one matrix product per step
    big = sp.csr_array(sp.eye_array(20_000, format="csr"))
    per_step = (big.nnz + big.shape[0]) * 2
    assert per_step > dispatch.ONE_CALL_STEP_WORK
    assert dispatch.fused(big, 2, 1) is False  # bigger steps: from NUMBA_WORK on
    assert not dispatch.fused(big, 2, dispatch.NUMBA_WORK // per_step - 1)
    assert dispatch.fused(big, 2, dispatch.NUMBA_WORK // per_step)  # numba loaded already
    with pytest.MonkeyPatch.context() as patch:
        patch.delitem(sys.modules, "numba")
        assert not dispatch.fused(big, 2, dispatch.NUMBA_WORK // per_step)
        assert dispatch.fused(big, 2, dispatch.NUMBA_START_WORK // per_step)


def test_big_loops_on_scipy_add_up_to_loading_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(dispatch.KERNEL_VARIABLE, raising=False)
    monkeypatch.setattr(dispatch, "_SCIPY_WORK", [0])
    big = sp.csr_array((np.ones(10), (np.arange(10), np.arange(10))), shape=(10, 10))
    per_step = (big.nnz + 10) * 2
    steps = dispatch.NUMBA_WORK // per_step  # one loop of NUMBA_WORK
    dispatch.load_numba()
    with pytest.MonkeyPatch.context() as patch:
        patch.delitem(sys.modules, "numba")  # as in a process that has not loaded it
        dispatch.ran_on_scipy(big, 2, steps - 1)  # smaller loops do not count
        assert not dispatch.fused(big, 2, steps)
        loops = -(-dispatch.NUMBA_START_WORK // (per_step * steps))
        for _ in range(loops - 1):
            dispatch.ran_on_scipy(big, 2, steps)
        assert not dispatch.fused(big, 2, steps)
        dispatch.ran_on_scipy(big, 2, steps)
        assert dispatch.fused(big, 2, steps)  # the import is paid for: numba from here


def _model(n: int, seed: int) -> AugmentedSCG:
    """``n`` situations with 9 successors each and small rates to two failures."""
    rng = np.random.default_rng(seed)
    rates = rng.uniform(0.001, 0.02, size=(n, 2))
    vals = rng.random((n, 9)) + 0.01
    vals *= ((1.0 - rates.sum(axis=1)) / vals.sum(axis=1))[:, None]
    rows = np.concatenate([np.repeat(np.arange(n), 9), np.repeat(np.arange(n), 2), [n, n + 1]])
    cols = np.concatenate([rng.integers(0, n, size=9 * n), np.tile([n, n + 1], n), [n, n + 1]])
    data = np.concatenate([vals.ravel(), rates.ravel(), [1.0, 1.0]])
    matrix = sp.csr_array((data, (rows, cols)), shape=(n + 2, n + 2))
    states = [f"s{i}" for i in range(n)] + ["f1", "f2"]
    return AugmentedSCG.from_matrix(
        matrix, states=states, failures=["f1", "f2"], labels={"low": states[::7]}
    )


def test_a_ten_thousand_situation_check_agrees_with_storm(monkeypatch: pytest.MonkeyPatch) -> None:
    stormpy = pytest.importorskip("stormpy")
    del stormpy
    scg = _model(10_000, 7)
    props = ['P=? [ F<=50 "f1" ]', 'P=? [ !"low" U<=40 "f2" ]']
    dispatch.load_numba()
    monkeypatch.setattr(dispatch, "NUMBA_WORK", 0)  # the fused kernel at this size
    monkeypatch.setenv(dispatch.KERNEL_VARIABLE, "numba")
    native = check(scg, props).state_values
    monkeypatch.setattr(dispatch, "load_numba", lambda: None)
    fallback = check(scg, props).state_values
    storm = check(scg, props, engine="storm").state_values
    csr = prepare_matrix(scg.matrix)
    assert isinstance(csr, sp.csr_array)
    start = np.zeros((scg.n_states, 1))
    start[scg.states.index("f1")] = 1.0
    plain, _ = reference(csr, start, np.zeros_like(start, dtype=bool), 50)
    np.testing.assert_allclose(native[:, 0], plain[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(native, fallback, rtol=0, atol=1e-12)
    np.testing.assert_allclose(native, storm, rtol=0, atol=1e-9)


def test_a_small_check_does_not_import_numba() -> None:
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from save_odd.engine import check\n"
        "from save_odd.scg.synthetic import random_scg\n"
        "check(random_scg(1, 300, sparse=True), ['P<0.9 [ F<=50 \"f1\" ]', "
        "'P<0.9 [ F<=50 \"f2\" ]'])\n"
        "print('numba' in sys.modules)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert out.stdout.strip() == "False"


def _in_child(queue: Any, op: Any, start: np.ndarray, reset: np.ndarray) -> None:
    queue.put(kernels.backend_products(op, start, reset, 20, backend="numba"))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_the_kernel_runs_in_a_forked_child_after_the_parent() -> None:
    import multiprocessing

    rng = np.random.default_rng(8)
    op = random_csr(rng, 4000, 5, 3)
    start = (rng.random((4000, 2)) < 0.02).astype(np.float64)
    reset = rng.random((4000, 2)) < 0.01
    expected = kernels.backend_products(op, start, reset, 20, backend="numba")  # parent first
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_in_child, args=(queue, op, start, reset))
    child.start()
    got = queue.get(timeout=120)
    child.join(timeout=60)
    assert child.exitcode == 0
    np.testing.assert_array_equal(got, expected)


def test_warm_loads_the_compiled_loop_and_leaves_results_alone() -> None:
    pytest.importorskip("numba")
    rng = np.random.default_rng(8)
    op = rank_one(rng, random_csr(rng, 40, 3, 1), 0.5)
    start, reset = (rng.random((40, 2)) < 0.2).astype(np.float64), np.zeros((40, 2), dtype=bool)
    assert kernels.warm() is True and kernels.warm() is True  # loaded once, then a no-op
    got = kernels.backend_products(op, start, reset, 7, backend="numba")
    np.testing.assert_allclose(got, reference(op, start, reset, 7)[0], rtol=0, atol=1e-12)


@settings(deadline=None, max_examples=60)
@given(problem=problems())
def test_a_loop_cut_into_calls_is_the_loop_in_one(problem: dict[str, Any]) -> None:
    """One step a compiled call (CALL_WORK 1) gives the same bits and record as one call."""
    pytest.importorskip("numba")
    matrix, start, reset, steps = (problem[k] for k in ("matrix", "start", "reset", "steps"))
    outs = []
    for call_work in (10**12, 1):
        record = np.full((steps + 1, *start.shape), np.nan)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(kernels, "CALL_WORK", call_work)
            patch.setattr(kernels, "ROW_SPLIT_WORK", 10**12)  # one part of the rows
            got = kernels.backend_products(matrix, start, reset, steps, record, backend="numba")
        outs.append((got, record))
    np.testing.assert_array_equal(outs[0][0], outs[1][0])
    np.testing.assert_array_equal(outs[0][1], outs[1][1])
