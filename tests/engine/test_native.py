from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.engine import (
    absorbing_states,
    bounded_until,
    check,
    native_state_values,
    next_step,
    prepare_matrix,
    unbounded_until,
)
from save_odd.engine.check import normalise_properties
from save_odd.errors import LimitError
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import random_scg, rank_one_scg


def brute_force_bounded(P: np.ndarray, left: np.ndarray, right: np.ndarray, k: int) -> np.ndarray:
    """P(left U<=k right) by the textbook recursion, one state at a time."""
    n = P.shape[0]
    x = right.astype(float)
    for _ in range(k):
        y = np.zeros(n)
        for s in range(n):
            if right[s]:
                y[s] = 1.0
            elif left[s]:
                y[s] = sum(P[s, t] * x[t] for t in range(n))
        x = y
    return x


def test_small_chain_closed_form(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ['P=? [ F<=1 "f1" ]', 'P=? [ F<=2 "f1" ]', 'P=? [ F "f1" ]'])
    s1, s2, s3 = r.values
    assert s1[0] == pytest.approx(0.1)
    assert s1[1] == pytest.approx(0.1 + 0.5 * 0.1 + 0.4 * 0.3)
    # unbounded from s2: 0.3 / 0.5 = 0.6; from s1: (0.1 + 0.4 * 0.6) / 0.5 = 0.68
    assert s2[2] == pytest.approx(0.6, abs=1e-14)
    assert s1[2] == pytest.approx(0.68, abs=1e-14)
    assert s3.tolist() == [0.0, 0.0, 0.0]
    assert r.state_values[3].tolist() == [1.0, 1.0, 1.0]  # f1 itself
    assert r.state_values[4].tolist() == [0.0, 0.0, 0.0]


def test_step_zero_counts_and_strict_bound(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ['P=? [ F<=0 "s2" ]', 'P=? [ F<1 "s2" ]', 'P=? [ F<2 "f1" ]'])
    assert r.values[:, 0].tolist() == [0.0, 1.0, 0.0]
    assert np.array_equal(r.values[:, 0], r.values[:, 1])
    assert r.values[0, 2] == pytest.approx(0.1)


def test_globally_is_complement(small_scg: AugmentedSCG) -> None:
    r = check(
        small_scg,
        ['P=? [ G<=7 !"f1" ]', 'P=? [ F<=7 "f1" ]', 'P=? [ G !"f1" ]', 'P=? [ F "f1" ]'],
    )
    np.testing.assert_allclose(r.state_values[:, 0], 1 - r.state_values[:, 1], atol=1e-15)
    np.testing.assert_allclose(r.state_values[:, 2], 1 - r.state_values[:, 3], atol=1e-15)


def test_next(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ['P=? [ X "f1" ]', 'P=? [ X "ttc=short" ]'])
    np.testing.assert_allclose(r.values[:, 0], [0.1, 0.3, 0.0])
    np.testing.assert_allclose(r.values[:, 1], [0.4, 0.5, 0.0])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("layout", ["dense", "sparse"])
def test_bounded_until_matches_brute_force(seed: int, layout: str) -> None:
    scg = random_scg(seed, 12, sinks=1, self_loops=1, unreachable=1)
    P = scg.dense_matrix()
    rng = np.random.default_rng(seed)
    left = rng.random(scg.n_states) < 0.7
    right = rng.random(scg.n_states) < 0.2
    got = bounded_until(prepare_matrix(scg.matrix, layout), left, right, 6)[:, 0]
    np.testing.assert_allclose(got, brute_force_bounded(P, left, right, 6), atol=1e-14)


@pytest.mark.parametrize("layout", ["dense", "sparse"])
def test_multi_column_equals_single_columns(layout: str) -> None:
    scg = random_scg(3, 40, sinks=2)
    props = normalise_properties(
        [
            'P=? [ F<=20 "f1" ]',
            'P=? [ F<=20 "f2" ]',
            'P=? [ "ttc=short" U<=20 "f1" ]',
            'P=? [ G<=20 !"out_of_odd" ]',
            'P=? [ !"s3" U<=20 "s4" ]',
        ]
    )
    together = native_state_values(scg, props, layout)
    for j, prop in enumerate(props):
        alone = native_state_values(scg, [prop], layout)
        np.testing.assert_allclose(together[:, j], alone[:, 0], atol=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_dense_and_sparse_layouts_agree(seed: int) -> None:
    scg = random_scg(seed, 300, sparse=True, sinks=3, unreachable=5, self_loops=3)
    props = normalise_properties(
        ['P=? [ F<=50 "f1" ]', 'P=? [ F "f2" ]', 'P=? [ X "s2" ]', 'P=? [ "ttc=short" U "f1" ]']
    )
    dense = native_state_values(scg, props, "dense")
    sparse = native_state_values(scg, props, "sparse")
    np.testing.assert_allclose(dense, sparse, atol=1e-12)


def test_unbounded_is_limit_of_bounded() -> None:
    scg = random_scg(5, 30, self_loops=2)
    r = check(scg, ['P=? [ F "f1" ]', 'P=? [ F<=20000 "f1" ]'])
    np.testing.assert_allclose(r.state_values[:, 0], r.state_values[:, 1], atol=1e-10)


def test_unbounded_residual_is_tiny() -> None:
    scg = random_scg(7, 200)
    P = scg.dense_matrix()
    x = unbounded_until(P, np.ones(scg.n_states, bool), scg.label("f1"))[:, 0]
    maybe = (x > 0) & (x < 1)
    residual = (P @ x - x)[maybe]
    assert np.abs(residual).max() < 1e-13


def test_unbounded_prob1_states_exact() -> None:
    P = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    x = unbounded_until(P, np.ones(3, bool), np.array([False, False, True]))[:, 0]
    assert x.tolist() == [1.0, 1.0, 1.0]


def test_sinks_stop_mass() -> None:
    scg = random_scg(2, 20)
    sunk = scg.with_sinks(["s1"])
    r = check(sunk, ['P=? [ F<=50 "f1" ]', 'P=? [ F "f1" ]', 'P=? [ G<=50 "s1" ]'])
    assert r.value("s1", 0) == 0.0
    assert r.value("s1", 1) == 0.0
    assert r.value("s1", 2) == 1.0


def test_prepare_matrix_choice_and_no_mutation() -> None:
    assert isinstance(prepare_matrix(np.eye(3)), np.ndarray)
    big = sp.random_array((1000, 1000), density=0.01, format="csr", rng=0) + sp.eye_array(1000)
    assert sp.issparse(prepare_matrix(big))
    assert isinstance(prepare_matrix(np.ones((400, 400)) / 400), np.ndarray)
    with_zero = sp.csr_array(
        (np.array([0.0, 1.0, 1.0]), np.array([1, 0, 1]), np.array([0, 2, 3])), shape=(2, 2)
    )
    out = prepare_matrix(with_zero, "sparse")
    assert with_zero.nnz == 3 and out.nnz == 2
    with pytest.raises(ValueError, match="square"):
        prepare_matrix(np.ones((2, 3)))
    with pytest.raises(ValueError, match="layout"):
        prepare_matrix(np.eye(2), "blocked")


def test_kernels_input_checks() -> None:
    P = np.eye(2)
    with pytest.raises(ValueError, match=">= 0"):
        bounded_until(P, np.ones(2, bool), np.ones(2, bool), -1)
    with pytest.raises(ValueError, match="2 rows"):
        next_step(P, np.ones(3, bool))
    assert absorbing_states(P).all()


def test_wide_group_uses_gemm_and_agrees() -> None:
    scg = random_scg(11, 60)
    props = normalise_properties([f'P=? [ F<=15 "s{i}" | "f1" ]' for i in range(1, 9)])
    together = native_state_values(scg, props, "dense")
    for j, prop in enumerate(props):
        np.testing.assert_allclose(
            together[:, j], native_state_values(scg, [prop], "dense")[:, 0], atol=1e-15
        )


@pytest.mark.parametrize("m", [1, 2, 3, 4, 6])
def test_every_product_strategy_agrees(monkeypatch: pytest.MonkeyPatch, m: int) -> None:
    from save_odd.engine import dispatch

    scg = random_scg(12, 90, sinks=2, self_loops=2)
    rng = np.random.default_rng(m)
    left = rng.random((scg.n_states, m)) < 0.9
    right = rng.random((scg.n_states, m)) < 0.05
    dense = prepare_matrix(scg.matrix, "dense")
    expected = np.stack(
        [brute_force_bounded(dense, left[:, j], right[:, j], 7) for j in range(m)], axis=1
    )
    csr = prepare_matrix(scg.matrix, "sparse")
    results = {"sparse": bounded_until(csr, left, right, 7)}
    results["dense"] = bounded_until(dense, left, right, 7)
    monkeypatch.setattr(dispatch, "THREAD_NNZ", 0)  # columns split over two threads
    results["sparse threads"] = bounded_until(csr, left, right, 7)
    monkeypatch.setattr(dispatch, "GEMV_CACHE_BYTES", 0)  # force row blocks (m <= 4)
    monkeypatch.setattr(dispatch, "BLOCK_BYTES", 8 * 8 * dense.shape[0])
    results["blocks"] = bounded_until(dense, left, right, 7)
    for name, got in results.items():
        np.testing.assert_allclose(got, expected, atol=1e-14, err_msg=name)


def _two_failure_columns() -> np.ndarray:
    """``P(F<=5 f1)`` and ``P(F<=5 f2)`` on a small CSR model (two columns: two threads)."""
    scg = random_scg(2, 80)
    m = prepare_matrix(scg.matrix, "sparse")
    right = np.zeros((scg.n_states, 2), dtype=bool)
    right[-2:, :] = np.eye(2, dtype=bool)
    return bounded_until(m, np.ones_like(right), right, 5)


def _threaded_products_in_child(queue: Any) -> None:
    queue.put(_two_failure_columns())


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_threaded_products_work_in_a_forked_child(monkeypatch: pytest.MonkeyPatch) -> None:
    import multiprocessing

    from save_odd.engine import dispatch

    # two threads wherever there are two columns: the parent's pool exists before the fork
    monkeypatch.setattr(dispatch, "sparse_threads", lambda matrix, m: 2 if m > 1 else 1)
    expected = _two_failure_columns()
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_threaded_products_in_child, args=(queue,))
    child.start()
    got = queue.get(timeout=60)
    child.join(timeout=60)
    np.testing.assert_allclose(got, expected, atol=0)


@pytest.mark.parametrize("eps", [1e-17, 1e-12, 1e-9])
@pytest.mark.parametrize("layout", ["dense", "sparse"])
def test_nearly_absorbing_rows_keep_their_digits(
    monkeypatch: pytest.MonkeyPatch, eps: float, layout: str
) -> None:
    """s2 leaves only to s1, with probability eps: every s2 run comes back, so x2 = x1 = 0.5.

    With the exit mass written as 1 - P[s2, s2] the answer was off by 0.5 at eps = 1e-17,
    2.8e-5 at 1e-12 and 3.5e-8 at 1e-9; summed from the off-diagonal entries it is exact.
    """
    import save_odd.engine.native as native

    monkeypatch.setattr(native, "_DENSE_SOLVE", 0)  # the sparse layout takes the sparse solve
    P = np.array(
        [
            [0.5, 0.3, 0.1, 0.1],
            [eps, 1.0 - eps, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    right = np.array([False, False, True, False])
    got = unbounded_until(prepare_matrix(P, layout), np.ones(4, bool), right)[:, 0]
    np.testing.assert_allclose(got, [0.5, 0.5, 1.0, 0.0], rtol=0, atol=1e-12)


# -- huge step bounds: exact fixed points ------------------------------------------------------
HUGE = 10**12


def huge_props(k: int) -> list[str]:
    return [
        f'P=? [ F<={k} "f1" ]',
        f'P=? [ G<={k} !"f2" ]',
        f'P=? [ !"ttc=short" U<={k} "f1" ]',
        f'P=? [ F<={k} "f1" | "out_of_odd" ]',
    ]


@pytest.mark.parametrize(
    ("sparse", "layout"), [(False, "dense"), (False, "auto"), (True, "sparse"), (True, "dense")]
)
def test_huge_bound_is_the_fixed_point(sparse: bool, layout: str) -> None:
    scg = random_scg(
        3, 400 if sparse else 60, sparse=sparse, failure_rates=(0.02, 0.03), self_loops=2
    )
    past = native_state_values(scg, normalise_properties(huge_props(20_000)), layout)
    huge = native_state_values(scg, normalise_properties(huge_props(HUGE)), layout)
    np.testing.assert_array_equal(huge, past)
    unbounded = native_state_values(
        scg, normalise_properties([p.replace(f"<={HUGE}", "") for p in huge_props(HUGE)]), layout
    )
    np.testing.assert_allclose(huge, unbounded, atol=1e-12)


def test_huge_bound_on_threaded_columns(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SAVE_ODD_NUM_THREADS", "2")
    scg = random_scg(4, 3000, sparse=True, successors=20, failure_rates=(0.02, 0.02))
    P = prepare_matrix(scg.matrix, "sparse")
    assert P.nnz >= 50_000  # two threads, one column each
    left = np.ones((scg.n_states, 2), bool)
    right = np.stack([scg.label("f1"), scg.label("f2")], axis=1)
    huge = bounded_until(P, left, right, HUGE)
    np.testing.assert_array_equal(huge, bounded_until(P, left, right, 50_000))


def test_fixed_point_stop_keeps_values_exact_below_it() -> None:
    scg = random_scg(6, 40, failure_rates=(0.05, 0.05))
    P = scg.dense_matrix()
    left, right = np.ones(scg.n_states, bool), scg.label("f1")
    for k in (0, 1, 7, 30):
        expected = brute_force_bounded(P, left, right, k)
        np.testing.assert_allclose(bounded_until(P, left, right, k)[:, 0], expected, atol=1e-14)


def test_huge_bound_without_fixed_point_is_refused() -> None:
    # Mass leaves s1 at 1e-9 a step: no fixed point within the limit, and squaring the
    # 4 x 4 augmented matrix (about 5,000 multiply-adds) is past a limit of 1,000 too.
    P = np.array([[1 - 1e-9, 1e-9, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    left, right = np.ones(3, bool), np.array([False, True, False])
    with pytest.raises(LimitError, match=r"step bound 1000000000000 reaches no fixed point"):
        bounded_until(P, left, right, HUGE, work_limit=1000)
    # Within the limit the same chain computes, by squaring past the fixed-point search.
    x = bounded_until(P, left, right, HUGE, work_limit=10**6)
    assert x[:, 0].tolist() == [1.0, 1.0, 0.0]


@pytest.mark.parametrize("k", [10**5, 10**7, 12_345_678])
def test_slow_chains_square_instead_of_iterating(k: int) -> None:
    rate = 1e-6
    P = np.array([[1 - rate, rate, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 0.0]])
    left, right = np.ones(3, bool), np.array([False, True, False])
    x = bounded_until(P, left, right, k, work_limit=10**6)  # 100 steps, then squaring
    closed = 1.0 - (1.0 - rate) ** k
    np.testing.assert_allclose(
        x[:, 0], [closed, 1.0, 0.5 + 0.5 * (1.0 - (1.0 - rate) ** (k - 1))], rtol=1e-9
    )


@pytest.mark.parametrize("sparse", [False, True])
def test_squaring_equals_iterating(sparse: bool) -> None:
    scg = random_scg(2, 40, sparse=sparse, successors=5, failure_rates=(0.002, 0.002), self_loops=1)
    P = prepare_matrix(scg.matrix, "sparse" if sparse else "dense")
    left = np.stack([np.ones(scg.n_states, bool), ~scg.label("ttc=short")], axis=1)
    right = np.stack([scg.label("f1"), scg.label("f1") | scg.label("f2")], axis=1)
    iterated = bounded_until(P, left, right, 777)
    assert not np.array_equal(bounded_until(P, left, right, 776), iterated)  # no fixed point
    # 500 steps fit a limit of 5e6 and squaring two 43 x 43 matrices 10 times (3.2e6) does:
    # without squaring this would be refused.
    squared = bounded_until(P, left, right, 777, work_limit=5 * 10**6)
    np.testing.assert_allclose(squared, iterated, atol=1e-13)
    with pytest.raises(LimitError):
        bounded_until(P, left, right, 777, work_limit=3 * 10**6)  # squaring does not fit


def test_check_names_the_refused_property(small_scg: AugmentedSCG) -> None:
    from save_odd.engine import budget

    slow = AugmentedSCG.from_matrix(
        np.array([[1 - 1e-9, 0.0, 1e-9], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        states=["s1", "f2", "f1"],
        failures=["f1", "f2"],
    )
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(budget, "MAX_ITERATION_WORK", 1000)
        with pytest.raises(
            LimitError, match=r'^P=\? \[ F<=1000000000000 "f1" \]: .*work limit 1e\+03'
        ):
            check(slow, [f'P=? [ F<={HUGE} "f1" ]'])
    assert check(small_scg, [f'P=? [ F<={HUGE} "f1" ]']).value("s1") == pytest.approx(
        check(small_scg, ['P=? [ F "f1" ]']).value("s1"), abs=1e-15
    )


def test_dense_layout_of_a_sparse_matrix_checks_memory_first(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from save_odd.io import memory

    csr = sp.csr_array(sp.eye_array(400))
    monkeypatch.setattr(memory, "available_memory", lambda: 400 * 400 * 8 - 1)
    with pytest.raises(LimitError, match=r"a dense 400 x 400 transition matrix needs 1\.2 MiB"):
        prepare_matrix(csr, "dense")
    assert sp.issparse(prepare_matrix(csr, "sparse"))


# -- rank-one matrices (SparsePlusRankOne): the kernels use S + u v^T without forming it --------

RANK_ONE_PROPS = [
    'P<0.3 [ F<=5 "f1" ]',
    'P=? [ F "f1" ]',
    'P>=0.5 [ G<=4 !"failure" ]',
    'P>=0.5 [ G !"f2" ]',
    'P<0.2 [ X "f1" | "sink" ]',
    'P<0.5 [ !"ttc=short" U<=6 "failure" ]',
    'P<0.5 [ !"ttc=short" U ("failure" | "sink") ]',
    'P=? [ F<=3 "sink" ]',
    'P=? [ F "out_of_odd" ]',
]


def _dense_twin(model: Any) -> AugmentedSCG:
    """The same model with its rank-one matrix written out densely."""
    twin = AugmentedSCG.from_matrix(
        model.matrix.toarray(),
        states=model.states,
        failures=model.failures,
        labels={
            k: [model.states[i] for i in np.flatnonzero(model.label(k))]
            for k in ("ttc=short", "out_of_odd")
        },
    )
    return twin.with_sinks(model.sinks) if model.sinks else twin


@settings(max_examples=40)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 30),
    unseen=st.integers(0, 3),
    sinks=st.integers(0, 3),
    support=st.one_of(st.none(), st.integers(2, 10)),
    prior_rows=st.sampled_from([0.0, 0.5, 1.0]),
    alpha=st.sampled_from([1e-3, 0.5, 2.0]),
)
def test_rank_one_equals_its_dense_twin_on_every_property_kind(
    seed: int,
    n: int,
    unseen: int,
    sinks: int,
    support: int | None,
    prior_rows: float,
    alpha: float,
) -> None:
    model = rank_one_scg(
        seed,
        n,
        unseen=min(unseen, n),
        sinks=min(sinks, n - 1),
        support=support,
        prior_rows=prior_rows,
        alpha=alpha,
    )
    assert prepare_matrix(model.matrix) is model.matrix  # auto keeps the rank-one form
    twin = _dense_twin(model)
    props = normalise_properties(RANK_ONE_PROPS)
    values = native_state_values(model, props)
    np.testing.assert_allclose(values, native_state_values(twin, props), atol=1e-12, rtol=0)
    # Sinks held on the same matrix (synthesis's re-check) equal the sunk dense model.
    extra = [s for s in model.situations[:2] if s not in model.sinks]
    held = check(model, RANK_ONE_PROPS, sinks=extra).state_values
    dense = check(twin.with_sinks(extra), RANK_ONE_PROPS).state_values
    np.testing.assert_allclose(held, dense, atol=1e-12, rtol=0)


def test_rank_one_layouts_and_absorbing_states() -> None:
    model = rank_one_scg(4, 12, unseen=2, sinks=2)
    op, dense = model.matrix, model.matrix.toarray()
    assert prepare_matrix(op, "sparse") is op
    np.testing.assert_array_equal(prepare_matrix(op, "dense"), dense)
    np.testing.assert_array_equal(absorbing_states(op), absorbing_states(dense))
    assert absorbing_states(op).sum() == 2 + 2  # two failures, two sinks
    right = np.zeros((op.shape[0], 2), dtype=bool)
    right[-1, 0] = right[3, 1] = True
    np.testing.assert_allclose(next_step(op, right), next_step(dense, right), atol=1e-15)
    left = np.ones(op.shape[0], dtype=bool)
    for k in (0, 1, 7):
        np.testing.assert_allclose(
            bounded_until(op, left, right, k), bounded_until(dense, left, right, k), atol=1e-15
        )
    np.testing.assert_allclose(
        unbounded_until(op, left, right), unbounded_until(dense, left, right), atol=1e-13
    )


def test_rank_one_dense_layout_checks_memory_first(monkeypatch: pytest.MonkeyPatch) -> None:
    from save_odd.io import memory

    model = rank_one_scg(0, 40)
    monkeypatch.setattr(memory, "available_memory", lambda: 1000)
    with pytest.raises(LimitError, match=r"dense 42 x 42 transition matrix needs 13\.8 KiB"):
        prepare_matrix(model.matrix, "dense")


def test_rank_one_huge_bound_squares_or_stops_at_the_fixed_point() -> None:
    # A slow chain with a prior: no exact fixed point within the work limit, so it squares.
    model = rank_one_scg(2, 6, alpha=1e-6, unseen=0)
    op, dense = model.matrix, model.matrix.toarray()
    left = np.ones(op.shape[0], dtype=bool)
    right = np.zeros(op.shape[0], dtype=bool)
    right[-1] = True
    k = 10**9
    np.testing.assert_allclose(
        bounded_until(op, left, right, k, work_limit=10**6),
        bounded_until(dense, left, right, k, work_limit=10**6),
        atol=1e-12,
    )


def test_ten_thousand_situations_with_the_prior_on_every_state_never_form_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """10^8 implicit entries: every kernel runs on S + u v^T and agrees with plain scipy."""
    from save_odd.scg.lowrank import SparsePlusRankOne

    model = rank_one_scg(5, 10_000, successors=6, alpha=0.3, band=15, unseen=20, sinks=2)
    op = model.matrix

    def refuse(self: Any) -> None:
        raise AssertionError("the N^2 matrix was formed")

    monkeypatch.setattr(SparsePlusRankOne, "toarray", refuse)
    monkeypatch.setattr(SparsePlusRankOne, "tocsr", refuse)
    props = ['P=? [ F<=30 "f1" ]', 'P=? [ X "f2" ]', 'P=? [ F "f1" ]', 'P>=0.9 [ G !"f2" ]']
    values = check(model, props).state_values
    S, u, v = op.sparse, op.spread, op.weights
    f1 = np.asarray(model.label("f1"), dtype=np.float64)
    f2 = np.asarray(model.label("f2"), dtype=np.float64)
    absorbing = np.asarray(model.label("failure") | model.label("sink"))
    # Plain scipy: thirty products for F<=30, one for X.
    x = f1.copy()
    for _ in range(30):
        x = np.where(f1 > 0, 1.0, S @ x + u * (v @ x))
    np.testing.assert_allclose(values[:, 0], x, atol=1e-12, rtol=0)
    np.testing.assert_allclose(values[:, 1], S @ f2 + u * (v @ f2), atol=1e-12, rtol=0)
    # Unbounded: every non-absorbing state T has the prior, so x = S_T x + u_T (v_T . x) + b
    # there; with c = v_T . x that is x = y + c z, (I - S_T) y = b, (I - S_T) z = u_T, by
    # scipy's spsolve.
    import scipy.sparse.linalg as spla

    idx = np.flatnonzero(~absorbing)
    system = sp.csc_array(sp.eye_array(idx.size) - S[idx][:, idx])
    z = spla.spsolve(system, u[idx])
    for column, target in ((2, f1), (3, f2)):
        y = spla.spsolve(system, (S @ target)[idx] + u[idx] * (v @ target))
        c = (v[idx] @ y) / (1.0 - v[idx] @ z)
        expected = target.copy()
        expected[idx] = y + c * z
        got = values[:, column] if column == 2 else 1.0 - values[:, column]
        np.testing.assert_allclose(got, expected, atol=1e-10, rtol=0)


@pytest.mark.parametrize("storage", ["dense", "csr", "rank-one"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expected_visits_solve_the_transposed_system(storage: str, seed: int) -> None:
    from save_odd.engine.graph import prob01, transition_graph
    from save_odd.engine.native import expected_visits

    model = rank_one_scg(seed, 40, unseen=2, sinks=1)
    dense = model.matrix.toarray()
    matrix: Any = {"dense": dense, "csr": sp.csr_array(dense), "rank-one": model.matrix}[storage]
    right = np.zeros(dense.shape[0], dtype=bool)
    right[-1] = True
    zero, one = prob01(transition_graph(dense), np.ones_like(right), right)
    index = np.flatnonzero(~zero & ~one)
    source = int(index[seed % index.size])
    z = expected_visits(matrix, index, source)
    block = dense[np.ix_(index, index)]
    want = np.linalg.solve((np.eye(index.size) - block).T, (index == source).astype(float))
    np.testing.assert_allclose(z, want, rtol=1e-10, atol=1e-12)


@settings(deadline=None, max_examples=60)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 30),
    m=st.integers(1, 4),
    steps=st.integers(0, 40),
    fixed_at=st.integers(0, 20),
    by_blocks=st.booleans(),
)
def test_column_loop_stops_at_fixed_points_as_the_plain_loop_does(
    seed: int, n: int, m: int, steps: int, fixed_at: int, by_blocks: bool
) -> None:
    # A chain that empties into absorbing states within ``fixed_at`` steps reaches an exact
    # fixed point there, at any step, not only where the loop tests for one.
    from save_odd.engine import dispatch, native

    rng = np.random.default_rng(seed)
    P = np.zeros((n, n))
    depth = min(fixed_at, n - 1)
    for i in range(n):
        if i < depth:  # a nilpotent ladder: i -> i + 1 (and a little to the absorbing end)
            P[i, i + 1], P[i, n - 1] = 0.75, 0.25
        else:
            P[i, i] = 1.0
    start = rng.random((n, m))
    reset = rng.random((n, m)) < 0.1
    plain = start.copy()
    expected = np.empty((steps + 1, n, m))
    expected[0] = plain
    for i in range(steps):
        plain = P @ plain
        plain[reset] = start[reset]
        expected[i + 1] = plain
    record = np.full((steps + 1, n, m), np.nan)
    with pytest.MonkeyPatch.context() as patch:
        if by_blocks:  # row blocks of 8 rows (m <= 4)
            patch.setattr(dispatch, "GEMV_CACHE_BYTES", 0)
            patch.setattr(dispatch, "BLOCK_BYTES", 8 * 8 * n)
        m_strategy = dispatch.strategy(P, m, steps)
        got = native.held_products(P, start, reset, steps, record)
    assert m_strategy == ("blocks" if by_blocks else "columns")
    np.testing.assert_allclose(got, plain, rtol=0, atol=1e-15)
    np.testing.assert_allclose(record, expected, rtol=0, atol=1e-15)
