from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.engine import CheckMethod, CheckResult, check
from save_odd.errors import (
    OptionError,
    PropertyParseError,
    SaveOddError,
    UnknownLabelError,
    UnknownStateError,
)
from save_odd.pctl import parse_property
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import random_scg


def test_result_shape_and_fields(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ['P<0.2 [ F<=2 "f1" ]', 'P<0.95 [ F<=50 "f2" ]'])
    assert isinstance(r, CheckResult)
    assert r.situations == ("s1", "s2", "s3")
    assert r.values.shape == r.violated.shape == r.degrees.shape == (3, 2)
    assert r.criticality.shape == (3,)
    assert r.state_values.shape == (5, 2)
    assert r.values.dtype == np.float64 and r.violated.dtype == bool
    assert r.engine == "native" and r.seconds >= 0.0
    assert [str(p) for p in r.properties] == ['P<0.2 [ F<=2 "f1" ]', 'P<0.95 [ F<=50 "f2" ]']
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.engine = "storm"  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        r.values[0, 0] = 1.0


def test_violations_degrees_and_ranking(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ['P<0.2 [ F<=2 "f1" ]', 'P<=0.1 [ F "f2" ]'])
    # s1: F<=2 f1 = 0.27 > 0.2; F f2 = 0.4 * 0.4 / 0.5 = 0.32 ; s2: 0.3 + 0.15 = 0.45; F f2 0.4
    assert r.values[0] == pytest.approx([0.27, 0.32])
    assert r.values[1] == pytest.approx([0.45, 0.4])
    assert r.violated.tolist() == [[True, True], [True, True], [False, False]]
    assert r.degrees[0] == pytest.approx([0.07, 0.22])
    assert r.criticality == pytest.approx([0.22, 0.3, 0.0])
    assert r.ranking() == ["s2", "s1"]
    assert r.criticality_by("sum") == pytest.approx([0.29, 0.55, 0.0])
    assert r.any_violated


def test_ranking_ties_and_zero_degree_violations() -> None:
    P = np.eye(4)
    P[0] = [0.25, 0.0, 0.0, 0.75]
    P[1] = [0.0, 0.25, 0.0, 0.75]
    scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "s3", "f1"], failures=["f1"])
    # s1 and s2 tie at 0.75 > 0.5; s3 never fails; strict bound '<0' on s3 is violated at degree 0
    r = check(scg, ['P<0.5 [ F<=1 "f1" ]', 'P<0 [ F<=1 "f1" ]'])
    assert r.values[:, 0].tolist() == [0.75, 0.75, 0.0]
    assert r.violated[2, 1] and r.degrees[2, 1] == 0.0
    assert r.ranking() == ["s1", "s2", "s3"]


def test_query_without_bound_is_never_violated(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, 'P=? [ F "f1" ]')
    assert not r.violated.any() and r.ranking() == [] and not r.any_violated


def test_bounds_list_applies(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ["P=?[F<50 s=f1]", "P=?[F<50 s=f2]"], bounds=[("<", 0.5), ("<", 0.99)])
    assert [p.op for p in r.properties] == ["<", "<"]
    assert r.violated[:, 0].tolist() == [True, True, False]
    with pytest.raises(PropertyParseError, match="1 bounds"):
        check(small_scg, ["P=?[F<50 s=f1]", "P=?[F<50 s=f2]"], bounds=[("<", 0.5)])


def test_parsed_properties_accepted(small_scg: AugmentedSCG) -> None:
    p = parse_property('P>=0.5 [ G<=3 !"f1" ]')
    r = check(small_scg, [p, 'P=? [ X "ttc=short" ]'])
    assert r.properties[0] is p


def test_errors(small_scg: AugmentedSCG) -> None:
    with pytest.raises(UnknownLabelError, match="'f9'"):
        check(small_scg, 'P<0.5 [ F "f9" ]')
    with pytest.raises(PropertyParseError):
        check(small_scg, "P<0.5 [ F ]")
    with pytest.raises(PropertyParseError, match="no properties"):
        check(small_scg, [])
    with pytest.raises(OptionError, match="unknown engine"):
        check(small_scg, 'P=? [ F "f1" ]', engine="prism")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ({"engine": "prism"}, "unknown engine 'prism'; use native or storm"),
        ({"layout": "csc"}, "unknown layout 'csc'; use auto, dense or sparse"),
        ({"aggregation": "mean"}, "unknown aggregation 'mean'; use one of max, sum, normalised"),
    ],
)
def test_bad_options_are_the_librarys_errors(
    small_scg: AugmentedSCG, option: dict[str, str], message: str
) -> None:
    with pytest.raises(OptionError) as caught:
        check(small_scg, 'P<0.5 [ F<=3 "f1" ]', **option)  # type: ignore[arg-type]
    assert isinstance(caught.value, SaveOddError) and str(caught.value) == message


def test_result_records_the_method(small_scg: AugmentedSCG) -> None:
    r = check(small_scg, ['P<0.2 [ F<=2 "f1" ]'])
    assert r.method == CheckMethod() and r.engine == "native"
    d = r.to_dict()
    assert d["engine"] == "native"
    assert d["method"] == {"engine": "native", "robust": False, "confidence": 0.95}
    with pytest.raises(OptionError, match="unknown aggregation"):
        r.criticality_by("mean")  # type: ignore[arg-type]


def test_to_dict(small_scg: AugmentedSCG) -> None:
    d = check(small_scg, ['P<0.2 [ F<=2 "f1" ]']).to_dict()
    assert set(d) >= {"properties", "situations", "ranking"}
    first = d["situations"][0]
    assert set(first) == {"id", "name", "values", "violated", "criticality"}
    assert first["id"] == "s1" and first["violated"] == [True]
    assert d["ranking"] == ["s2", "s1"]


def test_layouts_give_same_result() -> None:
    scg = random_scg(4, 120, sparse=True)
    props = ['P<0.5 [ F<=30 "f1" ]', 'P>=0.5 [ G<=30 !"f2" ]', 'P=? [ F "f1" ]']
    a = check(scg, props, layout="dense")
    b = check(scg, props, layout="sparse")
    np.testing.assert_allclose(a.state_values, b.state_values, atol=1e-12)
    assert a.ranking() == b.ranking()


def test_one_column_per_property_order_kept() -> None:
    scg = random_scg(1, 30)
    props = ['P=? [ F "f1" ]', 'P=? [ F<=5 "f1" ]', 'P=? [ X "f1" ]', 'P=? [ F<=9 "f1" ]']
    r = check(scg, props)
    for j, prop in enumerate(props):
        np.testing.assert_array_equal(r.values[:, j], check(scg, prop).values[:, 0])


SINK_PROPS = [
    'P<0.5 [ F<=12 "f1" ]',
    'P>=0.5 [ G<=8 !"f1" ]',
    'P=? [ "ttc=short" U<=6 "f1" ]',
    'P=? [ X "s1" | "f1" ]',
    'P=? [ X "sink" ]',
    'P=? [ F "f1" ]',
    'P=? [ G !"f1" ]',
    'P=? [ !"s2" U "f1" | "sink" ]',
]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(2, 300),
    sparse=st.booleans(),
    before=st.integers(0, 2),
    picks=st.lists(st.integers(0, 10**6), min_size=1, max_size=4),
)
def test_checking_with_sinks_equals_checking_the_sunk_model(
    seed: int, n: int, sparse: bool, before: int, picks: list[int]
) -> None:
    scg = random_scg(seed, n, sparse=sparse, sinks=min(before, n - 1), self_loops=1)
    sunk = list(dict.fromkeys(scg.situations[p % n] for p in picks))
    held = check(scg, SINK_PROPS, sinks=sunk)
    copied = check(scg.with_sinks(sunk), SINK_PROPS)
    np.testing.assert_allclose(held.state_values, copied.state_values, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(held.violated, copied.violated)


def test_sinks_must_be_situations() -> None:
    scg = random_scg(0, 5)
    with pytest.raises(UnknownStateError, match="f1"):
        check(scg, 'P<0.5 [ F<=3 "f1" ]', sinks=["f1"])
    with pytest.raises(UnknownStateError, match="s99"):
        check(scg, 'P<0.5 [ F<=3 "f1" ]', sinks=["s99"])
