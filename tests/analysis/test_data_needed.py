from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from save_odd.analysis.data_needed import data_needed, first_guess
from save_odd.engine.robust import robust_check
from save_odd.errors import SaveOddError
from save_odd.scg import AugmentedSCG

PROP = ['P<0.4 [ X "f1" ]']


def one_row(c_stay: float, c_fail: float, estimator: str = "mle") -> AugmentedSCG:
    return AugmentedSCG.from_counts(
        [[c_stay, c_fail], [0.0, 0.0]],
        situations=["s1"],
        failures=["f1"],
        estimator=estimator,  # type: ignore[arg-type]
    )


def scaled(scg: AugmentedSCG, row: int, extra: float) -> AugmentedSCG:
    assert scg.counts is not None
    counts = np.array(scg.counts)
    counts[row] *= (counts[row].sum() + extra) / counts[row].sum()
    return replace(scg, counts=counts)


@pytest.mark.parametrize("estimator", ["mle", "bayes"])
def test_the_estimate_decides_and_is_nearly_minimal(estimator: str) -> None:
    scg = one_row(30, 10, estimator)
    d = data_needed(scg, PROP)
    extra = float(d.additional[0, 0])
    assert 0 < extra < math.inf and d.undecided() == ["s1"]
    assert d.expected.tolist() == [[True]] and d.observed.tolist() == [40.0]
    assert not robust_check(scaled(scg, 0, extra), PROP).undecided.any()
    assert robust_check(scaled(scg, 0, 0.95 * extra), PROP).undecided.any()


def test_decided_verdicts_need_nothing() -> None:
    safe = one_row(3000, 100)
    bad = one_row(300, 700)
    assert data_needed(safe, PROP).additional.tolist() == [[0.0]]
    assert data_needed(bad, PROP).additional.tolist() == [[0.0]]
    assert data_needed(safe, PROP).undecided() == []


def test_point_on_the_bound_is_never_decided() -> None:
    d = data_needed(one_row(30, 10), ['P<0.25 [ X "f1" ]'])
    assert d.additional[0, 0] == math.inf
    assert d.to_dict()["situations"][0]["additional"] == [None]


def test_uncertainty_elsewhere_is_not_decided_by_this_situation() -> None:
    # s1 goes to s2 (well known); s2's failure rate is what is uncertain.
    counts = np.array(
        [
            [0.0, 10_000.0, 0.0],
            [20.0, 0.0, 5.0],
            [0.0, 0.0, 0.0],
        ]
    )
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2"], failures=["f1"], estimator="mle"
    )
    prop = ['P<0.3 [ F<=2 "f1" ]']
    d = data_needed(scg, prop, limit=1e6)
    assert d.additional[0, 0] == math.inf  # more s1 data cannot decide s1
    assert 0 < d.additional[1, 0] < math.inf
    assert d.per_situation()[0] == math.inf


def test_first_guess_follows_the_square_root_law() -> None:
    assert first_guess(100, 0.5, 0.7, 0.6) == pytest.approx(300.0)
    assert first_guess(100, 0.5, 0.7, 0.5) == math.inf
    assert first_guess(0, 0.5, 0.51, 0.6) == 1.0


def test_result_must_match() -> None:
    scg = one_row(30, 10)
    other = robust_check(scg, ['P<0.3 [ X "f1" ]'])
    with pytest.raises(SaveOddError, match="other properties"):
        data_needed(scg, PROP, result=other)
    same = robust_check(scg, PROP, 0.9)
    assert data_needed(scg, PROP, 0.9, result=same).additional[0, 0] > 0
