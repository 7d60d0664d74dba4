from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from save_odd.errors import OptionError
from save_odd.scg.synthetic import counted_scg, random_scg

RATES = (0.002, 0.05)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 12),
    sparse=st.booleans(),
    loops=st.integers(0, 3),
    free=st.integers(0, 3),
)
@example(seed=323, n=2, sparse=False, loops=0, free=0)  # rows with failure weights only
def test_failure_rates_give_stochastic_rows_at_those_rates(
    seed: int, n: int, sparse: bool, loops: int, free: int
) -> None:
    loops, free = min(loops, n), min(free, n - min(loops, n))
    scg = random_scg(
        seed, n, sparse=sparse, failure_rates=RATES, self_loops=loops, no_failure_rows=free
    )
    P = scg.dense_matrix()
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(P >= 0.0)
    fail = P[:n, n:]
    moving = fail.sum(axis=1) > 0
    assert int((~moving).sum()) == loops + free
    lo, hi = 0.5 * np.asarray(RATES), 1.5 * np.asarray(RATES)
    assert np.all(fail[moving] >= lo - 1e-15) and np.all(fail[moving] <= hi + 1e-15)
    assert int((np.diag(P)[:n] == 1.0).sum()) >= loops


def test_a_row_with_failure_weights_only_keeps_the_rest_on_itself() -> None:
    scg = random_scg(323, 2, failure_rates=RATES)
    P = scg.dense_matrix()
    np.testing.assert_allclose(P[:2, :2], np.diag(1.0 - P[:2, 2:].sum(axis=1)), atol=1e-15)


@pytest.mark.parametrize("rates", [(0.1,), (0.1, 0.2, 0.3), (-0.1, 0.2), (0.4, 0.3)])
def test_bad_failure_rates_are_refused(rates: tuple[float, ...]) -> None:
    with pytest.raises(OptionError, match="failure_rates must be 2 rates"):
        random_scg(0, 3, failure_rates=rates)


def test_counted_scg_has_counts_and_intervals() -> None:
    scg = counted_scg(0, 4, "mle")
    assert scg.counts is not None
    lo, hi = scg.intervals(0.9)
    assert np.all(lo <= scg.dense_matrix() + 1e-12) and np.all(scg.dense_matrix() <= hi + 1e-12)
