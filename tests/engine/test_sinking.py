from __future__ import annotations

import contextlib
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.engine import check
from save_odd.engine.sinking import SinkChecker
from save_odd.errors import SaveOddError, UnknownStateError
from save_odd.scg.synthetic import random_scg, rank_one_scg

PROPS = [  # forced tracking: five held patterns, a pair with h = 1, a single; the rest recomputed
    'P<0.5 [ F<=12 "f1" ]',
    'P<0.5 [ F<=12 "f2" ]',
    'P>=0.5 [ G<=12 !"f1" ]',
    'P=? [ "ttc=short" U<=12 "f1" ]',
    'P=? [ !"s2" U<=12 "f2" | "s3" ]',
    'P=? [ F<=1 "f1" ]',
    'P=? [ F<=1 "f2" ]',
    'P=? [ G<=7 !"f2" ]',
    'P=? [ F<=0 "f1" ]',
    'P=? [ X "s1" | "f1" ]',
    'P=? [ F<=5 "sink" | "f1" ]',
    'P=? [ F "f1" ]',
]


ALWAYS_TRACK = mock.patch("save_odd.engine.sinking.tracking_pays", lambda *args: True)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(3, 250),
    sparse=st.booleans(),
    before=st.integers(0, 2),
    picks=st.lists(st.integers(0, 10**6), min_size=1, max_size=5),
)
def test_each_sink_equals_checking_the_sunk_model(
    seed: int, n: int, sparse: bool, before: int, picks: list[int]
) -> None:
    scg = random_scg(seed, n, sparse=sparse, sinks=min(before, n - 1), self_loops=1)
    with ALWAYS_TRACK:  # exercise the update on every model, whatever it costs
        checker = SinkChecker(scg, PROPS)
    assert sorted(len(t) for t in checker.tracked) == [1, 2, 5]
    np.testing.assert_allclose(
        checker.result.state_values, check(scg, PROPS).state_values, rtol=0, atol=1e-13
    )
    order = [s for s in dict.fromkeys(scg.situations[p % n] for p in picks) if s not in scg.sinks]
    for k, situation in enumerate(order, start=1):
        got = checker.sink(situation)
        expected = check(scg.with_sinks(order[:k]), PROPS)
        np.testing.assert_allclose(got.state_values, expected.state_values, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(got.criticality > 0, expected.criticality > 0)
    assert checker.sinks == tuple(order)


def test_groups_too_big_to_store_are_recomputed(monkeypatch: pytest.MonkeyPatch) -> None:
    import save_odd.engine.sinking as sinking

    monkeypatch.setattr(sinking, "_RECORD_BYTES", 0)
    scg = random_scg(3, 40)
    checker = SinkChecker(scg, PROPS[:3])
    got = checker.sink("s5")
    expected = check(scg.with_sinks(["s5"]), PROPS[:3])
    np.testing.assert_allclose(got.state_values, expected.state_values, rtol=0, atol=1e-13)


@pytest.mark.parametrize("threads", [False, True])
def test_csr_models(monkeypatch: pytest.MonkeyPatch, threads: bool) -> None:
    import save_odd.engine.sinking as sinking
    from save_odd.engine import dispatch
    from save_odd.engine.native import prepared_matrix

    if threads:  # two columns on two threads: recomputed instead of tracked
        monkeypatch.setattr(dispatch, "THREAD_NNZ", 0)
    scg = random_scg(5, 400, sparse=True, sinks=1)
    assert not isinstance(prepared_matrix(scg.matrix)[0], np.ndarray)
    monkeypatch.setattr(
        sinking, "tracking_pays", lambda nnz, n, columns, horizon, vectors: vectors > 1
    )
    checker = SinkChecker(scg, PROPS)
    tracked = sorted(len(t) for t in checker.tracked)
    assert tracked == ([5] if threads else [2, 5])
    order = ["s7", "s300", "s12"]
    for k, situation in enumerate(order, start=1):
        got = checker.sink(situation)
        expected = check(scg.with_sinks(order[:k]), PROPS)
        np.testing.assert_allclose(got.state_values, expected.state_values, rtol=0, atol=1e-12)


def test_tracking_only_where_it_pays() -> None:
    props = ['P<0.5 [ F<=50 "f1" ]', 'P<0.5 [ F<=50 "f2" ]']
    dense = SinkChecker(random_scg(1, 300, density=1.0), props)
    assert [len(t) for t in dense.tracked] == [2]  # 2 x 50 x 302 << 302^2
    long = [p.replace("<=50", "<=2000") for p in props]  # Toeplitz products dominate
    assert SinkChecker(random_scg(1, 300, density=1.0), long).tracked == ()
    few = SinkChecker(random_scg(1, 400, sparse=True), props)  # 10 successors per row
    assert few.tracked == ()
    np.testing.assert_allclose(
        few.sink("s3").state_values,
        check(random_scg(1, 400, sparse=True).with_sinks(["s3"]), props).state_values,
        rtol=0,
        atol=1e-12,
    )


def test_bad_sinks() -> None:
    scg = random_scg(1, 6, sinks=1)
    checker = SinkChecker(scg, PROPS[:1])
    with pytest.raises(UnknownStateError):
        checker.sink("f1")
    with pytest.raises(SaveOddError, match="already a sink"):
        checker.sink(scg.sinks[0])
    checker.sink("s6" if scg.sinks[0] != "s6" else "s5")
    with pytest.raises(SaveOddError, match="already a sink"):
        checker.sink(checker.sinks[0])


@pytest.mark.parametrize("track", [False, True])
def test_huge_bound_sinks_without_allocating_k_iterates(track: bool) -> None:
    scg = random_scg(8, 30, failure_rates=(0.05, 0.05))
    props = ['P<0.5 [ F<=1000000000000 "f1" ]', 'P>=0.5 [ G<=1000000000000 !"f2" ]']
    with ALWAYS_TRACK if track else contextlib.nullcontext():
        checker = SinkChecker(scg, props)  # (10**12 + 1) x n iterates would not fit: recomputed
        checker.sink("s3")
        result = checker.sink("s5")
    expected = check(
        scg.with_sinks(["s3", "s5"]), [p.replace("1000000000000", "20000") for p in props]
    )
    np.testing.assert_array_equal(result.state_values, expected.state_values)


def test_long_tracked_horizon_stops_at_the_fixed_point() -> None:
    scg = random_scg(9, 20, failure_rates=(0.1, 0.1))
    props = ['P<0.5 [ F<=3000 "f1" ]', 'P<0.5 [ F<=3000 "f2" ]']
    with ALWAYS_TRACK:
        checker = SinkChecker(scg, props)
        result = checker.sink("s2")
    expected = check(scg.with_sinks(["s2"]), props)
    np.testing.assert_allclose(result.state_values, expected.state_values, atol=1e-13)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rank_one_models_sink_incrementally_as_checked_afresh(seed: int) -> None:
    # Many columns of one horizon: the incremental path pays and updates rows with a prior.
    props = [
        'P<0.3 [ F<=5 "f1" ]',
        'P<0.3 [ F<=5 "f2" ]',
        'P>=0.5 [ G<=5 !"failure" ]',
        'P<0.3 [ !"ttc=short" U<=5 "f1" ]',
        'P<0.2 [ X "f1" ]',
        'P<0.3 [ F "f1" ]',
    ]
    model = rank_one_scg(seed, 300, successors=8, alpha=0.05, unseen=3, sinks=seed % 2)
    checker = SinkChecker(model, props)
    assert checker.tracked == ((0, 1, 2, 3),)
    sunk: list[str] = []
    for situation in ("s3", "s10", "s7"):
        if situation in model.sinks:
            continue
        sunk.append(situation)
        got = checker.sink(situation).state_values
        want = check(model.with_sinks(sunk), props).state_values
        np.testing.assert_allclose(got, want, atol=1e-13, rtol=0)
