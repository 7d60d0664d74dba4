"""The two-regime fit of counts in range: exact tables recovered, bins as scipy's Poisson."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import poisson

from save_odd.maritime.ais.regimes import fit_regimes, mixture_bins, poisson_bins

EDGES = (np.array([1.0, 4.0]), np.array([1.0, 4.0]))
TOPS = (10.0, 10.0)


@settings(deadline=None, max_examples=40)
@given(
    st.floats(0.0, 30.0),
    st.lists(st.integers(0, 12), min_size=1, max_size=3, unique=True),
    st.sampled_from([10.0, 3.0, math.inf]),
)
def test_poisson_bins_are_scipys(m: float, edges: list[int], top: float) -> None:
    e = np.array(sorted(edges), dtype=float)
    if math.isfinite(top) and e.max() > top:
        top = float(e.max())
    last = math.floor(top) if math.isfinite(top) else math.inf
    upper = [*(e - 1), last]
    cdf = [poisson.cdf(u, m) if math.isfinite(u) else 1.0 for u in upper]
    plain = np.diff([0.0, *cdf])
    got = poisson_bins([m], e, top, given_top=False)[0]
    assert got == pytest.approx(plain, abs=1e-12)
    if cdf[-1] > 0:
        assert poisson_bins([m], e, top)[0] == pytest.approx(plain / cdf[-1], abs=1e-9)


@settings(deadline=None, max_examples=6)
@given(
    st.floats(0.6, 0.95),
    st.floats(0.01, 0.3),
    st.floats(0.05, 0.6),
    st.floats(0.5, 3.0),
    st.floats(3.0, 8.0),
)
def test_fit_regimes_recovers_exact_mixtures(
    share: float, a0: float, b0: float, a1: float, b1: float
) -> None:
    truth = mixture_bins([share, 1 - share], [[a0, b0], [a1, b1]], EDGES, TOPS)
    fit = fit_regimes(1e6 * truth, EDGES, TOPS)
    back = mixture_bins(fit.shares, fit.means, EDGES, TOPS)
    assert fit.tv < 0.01
    assert 0.5 * np.abs(back - truth).sum() == pytest.approx(fit.tv, abs=1e-9)
    assert sum(fit.shares) == pytest.approx(1.0)
    assert sum(fit.means[0]) <= sum(fit.means[1])  # the calm regime first


def test_fit_regimes_beats_one_sea_on_an_overdispersed_table() -> None:
    truth = mixture_bins([0.8, 0.2], [[0.04, 0.2], [0.6, 5.4]], EDGES, TOPS)
    pa, pb = poisson_bins([0.08], EDGES[0], TOPS[0]), poisson_bins([0.4], EDGES[1], TOPS[1])
    one = 0.5 * np.abs(np.outer(pa[0], pb[0]) - truth).sum()
    fit = fit_regimes(truth, EDGES, TOPS)
    assert one > 0.1 and fit.tv < 0.01
    again = fit_regimes(truth * 1.5, EDGES, TOPS, start=fit)  # a resample starts from a fit
    assert again.tv <= fit.tv + 1e-6


def test_an_empty_table_fits_nothing() -> None:
    fit = fit_regimes(np.zeros((3, 3)), EDGES, TOPS)
    assert math.isnan(fit.tv) and all(math.isnan(s) for s in fit.shares)
