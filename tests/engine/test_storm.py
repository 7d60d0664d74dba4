from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.engine import check
from save_odd.engine.check import normalise_properties
from save_odd.engine.storm import (
    build_storm_model,
    check_per_situation,
    require_stormpy,
    storm_state_values,
)
from save_odd.errors import DependencyNotInstalled, LimitError, UnknownLabelError
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import random_scg, rank_one_scg

pytest.importorskip("stormpy")

BOUNDED = [
    'P<0.99 [ F<=50 "f1" ]',
    'P<0.95 [ F<=50 "f2" ]',
    'P>=0.5 [ G<=20 !"f1" ]',
    'P=? [ "ttc=short" U<=10 "f1" | "f2" ]',
    'P=? [ X "s1" ]',
    'P=? [ F<=0 "f1" ]',
    'P=? [ F<7 "out_of_odd" ]',
]
UNBOUNDED = [
    'P=? [ F "f1" ]',
    'P>=0.1 [ G !"f2" ]',
    'P=? [ !"ttc=short" U "f2" ]',
    'P=? [ F "s1" | "sink" ]',
]
AGREE = 1e-9

models = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 2**31),
        "sparse": st.booleans(),
        "failures": st.integers(1, 3),
        "sinks": st.integers(0, 3),
        "unreachable": st.integers(0, 3),
        "self_loops": st.integers(0, 2),
        "no_failure_rows": st.integers(0, 3),
    }
)


def _scg(n: int, options: dict[str, int | bool]) -> AugmentedSCG:
    cap = max(0, n // 4)
    kw = {
        k: min(int(v), cap) if k in ("sinks", "unreachable", "self_loops", "no_failure_rows") else v
        for k, v in options.items()
    }
    return random_scg(n=n, **kw)  # type: ignore[arg-type]


def _props(scg: AugmentedSCG, texts: list[str]) -> list[str]:
    # f2/f3 only exist when there are enough failures
    return [t.replace('"f2"', f'"f{len(scg.failures)}"') for t in texts]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 500), options=models)
def test_bounded_agree_with_storm(n: int, options: dict[str, int | bool]) -> None:
    scg = _scg(n, options)
    props = _props(scg, BOUNDED)
    native = check(scg, props)
    layout = check(scg, props, layout="sparse")
    storm = check(scg, props, engine="storm")
    np.testing.assert_allclose(native.state_values, storm.state_values, atol=AGREE, rtol=0)
    np.testing.assert_allclose(layout.state_values, storm.state_values, atol=AGREE, rtol=0)
    assert storm.engine == "storm"


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 40), options=models)
def test_unbounded_agree_with_storm_exact(n: int, options: dict[str, int | bool]) -> None:
    scg = _scg(n, options)
    props = _props(scg, UNBOUNDED)
    native = check(scg, props)
    storm = check(scg, props, engine="storm")
    np.testing.assert_allclose(native.state_values, storm.state_values, atol=AGREE, rtol=0)
    np.testing.assert_array_equal(native.violated, storm.violated)


def test_large_sparse_unbounded_agree() -> None:
    scg = random_scg(3, 150, sparse=True, successors=5, sinks=2, self_loops=2, unreachable=3)
    props = normalise_properties(['P=? [ F "f1" ]', 'P=? [ "ttc=short" U "f2" ]'])
    native = check(scg, props, layout="sparse").state_values
    np.testing.assert_allclose(native, storm_state_values(scg, props), atol=AGREE, rtol=0)


def test_per_situation_scheme_matches() -> None:
    scg = random_scg(8, 30, sinks=2)
    props = normalise_properties(['P<0.99 [ F<=50 "f1" ]', 'P>=0.9 [ G<=50 !"f2" ]'])
    native = check(scg, props)
    per = check_per_situation(scg, props, limit=6)
    np.testing.assert_allclose(per, native.values[:6], atol=AGREE, rtol=0)


def test_storm_model_rejects_unknown_label() -> None:
    scg = random_scg(0, 5)
    with pytest.raises(UnknownLabelError, match="'nope'"):
        build_storm_model(scg, normalise_properties(['P=? [ F "nope" ]']))


def test_missing_stormpy_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib

    real = importlib.import_module

    def fake(name: str, *args: object) -> object:
        if name == "stormpy":
            raise ImportError("no stormpy")
        return real(name, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(importlib, "import_module", fake)
    with pytest.raises(DependencyNotInstalled, match="stormpy"):
        require_stormpy()
    with pytest.raises(DependencyNotInstalled):
        check(random_scg(0, 3), 'P=? [ F "f1" ]', engine="storm")


@pytest.mark.parametrize("eps", [1e-17, 1e-12, 1e-9])
def test_nearly_absorbing_rows_agree_with_storm(eps: float) -> None:
    """s2 leaves only to s1, with probability eps; its float row sums to 1 only to rounding.

    Storm's exact engine used to solve the literal floats (at eps = 1e-17, F "f1" came out 0 from
    s1 and -1/3 from s2); both engines now read each row as exactly stochastic: 0.5.
    """
    P = np.array(
        [
            [0.5, 0.3, 0.1, 0.1],
            [eps, 1.0 - eps, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1", "f2"], failures=["f1", "f2"])
    props = ['P=? [ F "f1" ]', 'P=? [ G !"f2" ]', 'P=? [ F<=40 "f1" ]']
    native = check(scg, props).values
    storm = check(scg, props, engine="storm").values
    np.testing.assert_allclose(native, storm, rtol=0, atol=AGREE)
    np.testing.assert_allclose(native[:, :2], 0.5, rtol=0, atol=1e-12)


def test_storm_agrees_with_the_fixed_point_at_a_moderate_bound() -> None:
    scg = random_scg(12, 40, failure_rates=(0.05, 0.05))
    moderate = ['P=? [ F<=800 "f1" ]', 'P=? [ G<=800 !"f2" ]', 'P=? [ !"ttc=short" U<=800 "f1" ]']
    huge = [p.replace("800", "1000000000000") for p in moderate]
    storm = check(scg, moderate, engine="storm").state_values
    native = check(scg, huge).state_values
    np.testing.assert_allclose(native, storm, atol=1e-9)
    np.testing.assert_array_equal(native, check(scg, moderate).state_values)


@pytest.mark.parametrize("engine_call", ["check", "per_situation"])
def test_storm_refuses_a_huge_bound_before_building(engine_call: str) -> None:
    scg = random_scg(12, 10)
    props = normalise_properties(['P=? [ F<=1000000000000 "f1" ]'])
    with pytest.raises(LimitError, match=r"step bound 1000000000000 .* Storm engine's work limit"):
        if engine_call == "check":
            check(scg, props, engine="storm")
        else:
            check_per_situation(scg, props)


def _explicit_twin(model: Any) -> AugmentedSCG:
    """The rank-one model with its matrix written out as CSR."""
    twin = AugmentedSCG.from_matrix(
        model.matrix.tocsr(),
        states=model.states,
        failures=model.failures,
        labels={
            k: [model.states[i] for i in np.flatnonzero(model.label(k))]
            for k in ("ttc=short", "out_of_odd")
        },
    )
    return twin.with_sinks(model.sinks) if model.sinks else twin


RANK_ONE_BOUNDED = [
    'P<0.99 [ F<=50 "f1" ]',
    'P>=0.5 [ G<=20 !"f1" ]',
    'P=? [ "ttc=short" U<=10 "f1" | "f2" ]',
    'P=? [ X "f1" | "sink" ]',
    'P=? [ F<=5 "sink" ]',
]
RANK_ONE_UNBOUNDED = [
    'P=? [ F "f1" ]',
    'P>=0.1 [ G !"f2" ]',
    'P=? [ !"ttc=short" U "f2" | "sink" ]',
]


def test_rank_one_model_of_ten_thousand_states_agrees_with_storm() -> None:
    """Built both ways: native on S + u v^T, native on its CSR twin, Storm on tocsr()."""
    model = rank_one_scg(
        1, 10_000, successors=6, alpha=0.2, support=20, band=15, unseen=50, sinks=3
    )
    twin = _explicit_twin(model)
    props = normalise_properties(RANK_ONE_BOUNDED)
    native = check(model, props).state_values
    np.testing.assert_allclose(native, check(twin, props).state_values, atol=AGREE, rtol=0)
    storm = storm_state_values(model, props)  # Storm is handed the explicit matrix
    np.testing.assert_allclose(native, storm, atol=AGREE, rtol=0)


def test_rank_one_unbounded_agrees_with_its_csr_twin_and_storm_exact() -> None:
    # 10^4 states against scipy's sparse LU of the explicit twin; Storm's exact rational
    # solver only where it is quick (a few dozen states, as the other exact tests).
    model = rank_one_scg(
        2, 10_000, successors=6, alpha=0.5, support=15, band=10, unseen=10, sinks=2
    )
    props = normalise_properties(RANK_ONE_UNBOUNDED)
    native = check(model, props).state_values
    twin = check(_explicit_twin(model), props, layout="sparse").state_values
    np.testing.assert_allclose(native, twin, atol=AGREE, rtol=0)
    small = rank_one_scg(3, 30, successors=4, alpha=0.5, support=8, unseen=2, sinks=2)
    np.testing.assert_allclose(
        check(small, props).state_values, storm_state_values(small, props), atol=AGREE, rtol=0
    )


def test_storm_refuses_a_rank_one_model_too_big_to_write_out() -> None:
    model = rank_one_scg(0, 10_000, successors=3)  # the prior on every state: 10^8 entries
    with pytest.raises(LimitError) as caught:
        check(model, ['P<0.5 [ F<=5 "f1" ]'], engine="storm")
    message = str(caught.value)
    assert "\n" not in message
    assert "10002-state model has 100,020,002 of them" in message
    assert "MAX_EXPLICIT_TRANSITIONS" in message
