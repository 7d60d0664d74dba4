"""Tests of save_odd.scg.intervals: Clopper-Pearson and Beta-marginal intervals, Bonferroni."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from save_odd import AugmentedSCG
from save_odd.errors import SaveOddError
from save_odd.scg.estimators import EstimatorConfig
from save_odd.scg.intervals import Simultaneity, per_entry_delta, transition_intervals

MLE = EstimatorConfig("mle")
BAYES = EstimatorConfig("bayes", alpha=1.0)


@pytest.mark.parametrize(
    ("simultaneous", "expected"),
    [("none", 0.05), ("row", 0.05 / 4), ("model", 0.05 / 12)],
)
def test_per_entry_delta(simultaneous: str, expected: float) -> None:
    assert per_entry_delta(0.05, 4, 3, simultaneous) == pytest.approx(expected)  # type: ignore[arg-type]
    assert per_entry_delta(0.05, 4, 0, "model") == pytest.approx(0.05 / 4)  # no uncertain rows


def test_bad_simultaneity() -> None:
    with pytest.raises(SaveOddError, match="simultaneous must be none, row or model, got 'all'"):
        per_entry_delta(0.05, 4, 3, "all")  # type: ignore[arg-type]


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.1, float("nan")])
def test_bad_confidence(confidence: float) -> None:
    with pytest.raises(SaveOddError, match="confidence must be in"):
        transition_intervals(np.array([[1.0, 1.0], [0, 0]]), 1, MLE, confidence=confidence)


def test_clopper_pearson_by_hand() -> None:
    """With no successes the bounds have closed forms: [0, 1 - (delta/2)^(1/n)]."""
    counts = np.array([[10.0, 0.0], [0.0, 0.0]])
    lo, hi = transition_intervals(counts, 1, MLE, confidence=0.95)
    assert lo[0, 1] == 0.0 and hi[0, 1] == pytest.approx(1 - 0.025 ** (1 / 10), abs=1e-12)
    assert lo[0, 0] == pytest.approx(0.025 ** (1 / 10), abs=1e-12) and hi[0, 0] == 1.0
    assert lo[1].tolist() == hi[1].tolist() == [0.0, 1.0]  # the failure row is exact


def test_beta_marginal_by_hand() -> None:
    """Counts [3, 1, 0] with alpha 1: the unseen entry's marginal is Beta(1, 6), whose
    quantile is 1 - (1 - q)^(1/6)."""
    counts = np.array([[3.0, 1.0, 0.0], [0, 0, 0], [0, 0, 0]])
    lo, hi = transition_intervals(counts, 2, BAYES, confidence=0.9)
    assert lo[0, 2] == pytest.approx(1 - 0.95 ** (1 / 6), abs=1e-12)
    assert hi[0, 2] == pytest.approx(1 - 0.05 ** (1 / 6), abs=1e-12)
    # s2 was never left: only the prior, Dirichlet(1, 1, 1), whose marginals are Beta(1, 2).
    assert lo[1, 0] == pytest.approx(1 - 0.95**0.5, abs=1e-12)
    assert hi[1, 0] == pytest.approx(1 - 0.05**0.5, abs=1e-12)


def test_rows_without_information_are_unit_intervals() -> None:
    counts = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0, 0, 0]])
    for config in (MLE, EstimatorConfig("bayes", alpha=0.0)):
        lo, hi = transition_intervals(counts, 2, config)
        assert lo[0].tolist() == [0.0, 0.0, 0.0] and hi[0].tolist() == [1.0, 1.0, 1.0]


def test_sinks_and_failures_are_exact() -> None:
    counts = np.array([[2.0, 2.0, 1.0], [1.0, 3.0, 1.0], [0, 0, 0]])
    lo, hi = transition_intervals(counts, 2, BAYES, sinks=np.array([1], dtype=np.int64))
    for row in (1, 2):
        assert lo[row].tolist() == hi[row].tolist() == np.eye(3)[row].tolist()
    assert (lo[0] < hi[0]).all()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 60), st.integers(1, 60), st.floats(0.5, 0.999))
def test_clopper_pearson_is_symmetric(successes: int, trials: int, confidence: float) -> None:
    """The interval of ``x`` successes is one minus that of ``n - x`` (two outcomes)."""
    x = min(successes, trials)
    counts = np.array([[float(x), float(trials - x)], [0.0, 0.0]])
    lo, hi = transition_intervals(counts, 1, MLE, confidence=confidence)
    assert lo[0, 0] == pytest.approx(1.0 - hi[0, 1], abs=1e-12)
    assert hi[0, 0] == pytest.approx(1.0 - lo[0, 1], abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float64, (4, 4), elements=st.floats(0, 50).map(round)),
    st.sampled_from([MLE, BAYES]),
    st.floats(0.5, 0.98),
)
def test_more_confidence_and_simultaneity_widen(
    counts: np.ndarray, config: EstimatorConfig, confidence: float
) -> None:
    """Nested: per entry inside per row inside per model, and inside a higher confidence."""
    steps: list[tuple[float, Simultaneity]] = [
        (confidence, "none"),
        (confidence, "row"),
        (confidence, "model"),
        (confidence + 0.01, "model"),
    ]
    widths = [
        transition_intervals(counts, 3, config, confidence=conf, simultaneous=how)
        for conf, how in steps
    ]
    for (lo_a, hi_a), (lo_b, hi_b) in itertools.pairwise(widths):
        assert (lo_b <= lo_a + 1e-12).all() and (hi_b >= hi_a - 1e-12).all()
    lo, hi = widths[0]
    assert ((lo >= 0) & (lo <= hi + 1e-15) & (hi <= 1)).all()


@given(
    hnp.arrays(np.float64, (4, 4), elements=st.floats(0, 50).map(round)),
    st.sampled_from(["mle", "bayes"]),
    st.floats(0.5, 0.999),
)
@settings(max_examples=80, deadline=None)
def test_intervals_contain_estimate(c: np.ndarray, est: str, conf: float) -> None:
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2", "s3"], failures=["f1"], estimator=est, unseen="uniform"
    )  # type: ignore[arg-type]
    lo, hi = scg.intervals(conf)
    P = scg.dense_matrix()
    seen = c[:3].sum(axis=1) > 0
    assert (lo <= hi + 1e-15).all()
    assert ((lo[:3][seen] <= P[:3][seen] + 1e-12) & (P[:3][seen] <= hi[:3][seen] + 1e-12)).all()
    lo_m, hi_m = scg.intervals(conf, simultaneous="model")
    assert (lo_m <= lo + 1e-12).all() and (hi_m >= hi - 1e-12).all()
