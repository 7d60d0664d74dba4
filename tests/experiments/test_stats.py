from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from save_odd.errors import OptionError
from save_odd.experiments.stats import mean_interval, paired_test

values = st.lists(
    st.floats(min_value=-100, max_value=100, allow_nan=False), min_size=2, max_size=40
)


@settings(deadline=None, max_examples=60)
@given(values)
def test_interval_is_scipys_t_interval(xs: list[float]) -> None:
    i = mean_interval(xs)
    assert i.n == len(xs)
    assert i.low is not None and i.high is not None
    assert i.low <= i.value <= i.high
    sem = stats.sem(xs)
    if sem > 0:
        lo, hi = stats.t.interval(0.95, len(xs) - 1, loc=sum(xs) / len(xs), scale=sem)
        assert i.low == pytest.approx(lo, abs=1e-9) and i.high == pytest.approx(hi, abs=1e-9)


def test_interval_of_one_or_none() -> None:
    assert mean_interval([3.0]).ci is None and mean_interval([3.0]).value == 3.0
    assert math.isnan(mean_interval([]).value)


@settings(deadline=None, max_examples=60)
@given(st.lists(st.tuples(st.integers(0, 9), st.integers(0, 9)), min_size=2, max_size=30))
def test_paired_test_is_ttest_rel(pairs: list[tuple[int, int]]) -> None:
    a = [float(x) for x, _ in pairs]
    b = [float(y) for _, y in pairs]
    t = paired_test(a, b)
    diffs = [y - x for x, y in zip(a, b, strict=True)]
    assert t.difference.value == pytest.approx(sum(diffs) / len(diffs), abs=1e-12)
    if len(set(diffs)) > 1:
        assert t.p_value == pytest.approx(stats.ttest_rel(b, a).pvalue, abs=1e-9)
        assert t.difference.ci is not None
        # the 95 % interval excludes 0 exactly when the two-sided p is below 0.05
        lo, hi = t.difference.ci
        assert (lo > 0 or hi < 0) == (t.p_value < 0.05)


@pytest.mark.parametrize(
    ("a", "b", "p", "w"),
    [
        ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 1.0, None),  # no difference at all
        ([1.0, 2.0, 3.0], [2.0, 3.0, 4.0], 0.0, 0.25),  # the same nonzero difference
        ([1.0], [2.0], None, None),  # one pair: no test
    ],
)
def test_paired_test_degenerate(a: list[float], b: list[float], p: object, w: object) -> None:
    t = paired_test(a, b)
    assert t.p_value == p
    assert t.wilcoxon_p == w if w is None else t.wilcoxon_p == pytest.approx(w)


def test_paired_test_lengths() -> None:
    with pytest.raises(OptionError, match="differ in length"):
        paired_test([1.0, 2.0], [1.0])
