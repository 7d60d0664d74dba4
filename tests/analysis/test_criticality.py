from __future__ import annotations

import numpy as np
import pytest

from save_odd import AugmentedSCG
from save_odd.analysis import criticality, most_critical, violation_degrees
from save_odd.engine import check


@pytest.mark.parametrize(("value", "degree"), [(0.85, 0.11), (0.94, 0.02), (0.97, 0.0)])
def test_paper_example(value: float, degree: float) -> None:
    d, _ = violation_degrees(np.array([[value]]), [">="], [0.96])
    assert d[0, 0] == pytest.approx(degree, abs=1e-12)


def test_most_critical_skips_sinks_and_safe() -> None:
    P = [[0.2, 0.0, 0.8], [0.0, 0.4, 0.6], [0, 0, 1]]
    scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
    r = check(scg, ['P<0.5 [ X "f1" ]'])
    assert criticality(scg, ['P<0.5 [ X "f1" ]']).tolist() == pytest.approx([0.3, 0.1])
    assert most_critical(r) == "s1"
    assert most_critical(r, exclude=["s1"]) == "s2"
    assert most_critical(r, exclude=["s1", "s2"]) is None


def test_criticality_follows_the_method() -> None:
    from save_odd.engine import CheckMethod
    from save_odd.engine.robust import robust_check

    counts = [[30, 5, 5], [4, 30, 6], [0, 0, 0]]
    scg = AugmentedSCG.from_counts(counts, situations=["s1", "s2"], failures=["f1"])
    props = ['P<0.2 [ X "f1" ]', 'P<0.5 [ F<=4 "f1" ]']
    point = criticality(scg, props, aggregation="sum")
    assert point.tolist() == check(scg, props, aggregation="sum").criticality.tolist()
    method = CheckMethod(robust=True, confidence=0.9)
    robust = criticality(scg, props, aggregation="sum", method=method)
    want = robust_check(scg, props, 0.9, aggregation="sum").criticality
    assert robust.tolist() == want.tolist()
    assert np.all(robust >= point) and robust.max() > point.max()  # the worst case is worse


def test_storm_criticality_agrees_with_native() -> None:
    pytest.importorskip("stormpy")
    from save_odd.engine import CheckMethod
    from save_odd.scg.synthetic import random_scg

    scg = random_scg(3, 40, failure_rates=(0.01, 0.05))
    props = ['P<0.3 [ F<=15 "f1" ]', 'P>=0.7 [ G<=15 !"f2" ]', 'P<0.5 [ F "f2" ]']
    native = criticality(scg, props, aggregation="normalised")
    storm = criticality(scg, props, aggregation="normalised", method=CheckMethod(engine="storm"))
    assert native.max() > 0.0
    np.testing.assert_allclose(storm, native, rtol=0, atol=1e-9)
