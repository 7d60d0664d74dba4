"""Counts in range as a mixture of two seas: calm most of the time, crowded now and then.

Real counts are overdispersed (most own-ship rows see no vessel within range, harbour rows see
dozens); a sea with one fixed count per type gives near-Poisson counts and cannot hold both,
and on the shipped sample no pair of Poisson means comes nearer the ODD's joint density bins
than a total variation of 0.150. Two regimes, each episode in one of them (the scenario's
``regimes``), each a pair of independent Poisson means, fitted to the same bins by the same
criterion (minimum total variation), hold both.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["RegimeFit", "fit_regimes", "mixture_bins", "poisson_bins"]

FloatArray = npt.NDArray[np.float64]

_STARTS = tuple(itertools.product((0.05,), (0.1, 0.5), (0.3, 2.0), (2.0, 8.0), (0.5, 0.8, 0.95)))
"""Starting points (means A, B of the calm and the crowded regime, calm share) of the search."""
_SIMPLEX = {"maxiter": 2000, "xatol": 1e-5, "fatol": 1e-8}
"""Nelder-Mead's limits per search."""
_RESTARTS = 8
"""At most this many fresh searches from the best point, while each still improves it."""


def poisson_bins(
    m: npt.ArrayLike, edges: FloatArray, top: float, *, given_top: bool = True
) -> FloatArray:
    """P(count in each bin), (len(m), bins), of Poisson(``m``) counts up to ``top``.

    Bin ``i`` holds ``edges[i-1] <= x < edges[i]``, the last runs to ``top`` (the ODD's
    ``out_of_odd`` bound). ``given_top``: conditioned on ``count <= top`` (rows sum to 1), else
    the plain masses (rows sum to ``P(count <= top)``).

    >>> [round(float(p), 3) for p in poisson_bins([1.0], np.array([1.0, 4.0]), 10.0)[0]]
    [0.368, 0.613, 0.019]
    >>> [round(float(p), 3) for p in poisson_bins([1.0], np.array([1.0, 4.0]), math.inf)[0]]
    [0.368, 0.613, 0.019]
    """
    p = _Bins(np.asarray(edges, dtype=float), top).masses(np.asarray(m, dtype=float))
    return p / p.sum(axis=1, keepdims=True) if given_top else p


class _Bins:
    """The bins of one count, set up once: Poisson masses by summed pmfs.

    No scipy per call: a fit evaluates them thousands of times on a few small counts.
    """

    def __init__(self, edges: FloatArray, top: float) -> None:
        from scipy.special import gammaln

        last = np.floor(top) if math.isfinite(top) else math.inf
        upper = np.ceil(np.append(edges, last + 1.0)) - 1.0  # largest count of each bin
        self.open_top = not math.isfinite(float(upper[-1]))
        finite = upper[np.isfinite(upper)]
        self.k = np.arange(int(finite.max(initial=0.0)) + 1, dtype=float)
        self.log_factorial = gammaln(self.k + 1.0)
        self.upper = np.clip(finite, -1, None).astype(int)
        self.nonempty = (self.upper >= 0).astype(float)

    def masses(self, m: FloatArray) -> FloatArray:
        """Masses ``(len(m), bins)`` of each bin (the counts above ``top`` left out)."""
        mean = np.atleast_1d(m)[:, None]
        log_mean = np.log(np.maximum(mean, 1e-300))  # a mean of 0: all mass on count 0
        cum = np.cumsum(np.exp(self.k * log_mean - mean - self.log_factorial), axis=1)
        cdf = cum[:, np.maximum(self.upper, 0)] * self.nonempty
        if self.open_top:
            cdf = np.hstack([cdf, np.ones((len(mean), 1))])
        out: FloatArray = cdf.copy()
        out[:, 1:] -= cdf[:, :-1]
        return out


@dataclass(frozen=True)
class RegimeFit:
    """Two regimes fitted to a joint table of binned counts.

    Attributes:
        shares: Share of episodes in the calm and in the crowded regime (sum 1).
        means: Poisson means in range ``(A, B)`` of each regime, calm first.
        tv: Total variation between the fitted bins and the table.
    """

    shares: tuple[float, float]
    means: tuple[tuple[float, float], tuple[float, float]]
    tv: float


def mixture_bins(
    shares: npt.ArrayLike,
    means: npt.ArrayLike,
    edges: tuple[FloatArray, FloatArray],
    tops: tuple[float, float],
) -> FloatArray:
    """Joint bin probabilities (bins A, bins B) of the regimes, given both counts in the ODD.

    >>> e = (np.array([1.0, 4.0]), np.array([1.0, 4.0]))
    >>> t = mixture_bins([1.0], [[0.5, 2.0]], e, (10.0, 10.0))
    >>> round(float(t.sum()), 6), t.shape
    (1.0, (3, 3))
    """
    bins = (
        _Bins(np.asarray(edges[0], float), tops[0]),
        _Bins(np.asarray(edges[1], float), tops[1]),
    )
    return _mixture(bins, np.asarray(shares, dtype=float), np.asarray(means, dtype=float))


def _mixture(bins: tuple[_Bins, _Bins], w: FloatArray, means: FloatArray) -> FloatArray:
    m = means.reshape(len(w), 2)
    pa, pb = bins[0].masses(m[:, 0]), bins[1].masses(m[:, 1])
    joint: FloatArray = (w[:, None] * pa).T @ pb
    out: FloatArray = joint / joint.sum()
    return out


def _unpack(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    share = 1.0 / (1.0 + math.exp(-float(np.clip(x[4], -30.0, 30.0))))
    means = np.exp(np.clip(x[:4], -12.0, 4.0)).reshape(2, 2)
    return np.array([share, 1.0 - share]), means


def fit_regimes(
    table: npt.ArrayLike,
    edges: tuple[npt.ArrayLike, npt.ArrayLike],
    tops: tuple[float, float],
    *,
    start: RegimeFit | None = None,
) -> RegimeFit:
    """The two regimes whose joint bins come nearest ``table`` in total variation.

    ``table[i, j]`` counts in-ODD rows with count A in bin ``i`` and count B in bin ``j`` (as
    for :func:`~save_odd.maritime.ais.calibrate.fit_intensities`). A Nelder-Mead search in log
    means and logit share from a small grid of starts, or from ``start`` alone (a bootstrap
    resample starts from the full data's fit), beside a least-squares fit from each grid start,
    then restarted from the best point while that still improves it (a simplex stalls on the
    kinks of a TV). The calmer regime comes first.

    >>> e = (np.array([1.0, 4.0]), np.array([1.0, 4.0]))
    >>> t = 10_000 * mixture_bins([0.8, 0.2], [[0.05, 0.2], [0.5, 6.0]], e, (10.0, 10.0))
    >>> f = fit_regimes(t, e, (10.0, 10.0))
    >>> f.tv < 0.01, round(f.shares[0], 1), round(f.means[1][1])
    (True, 0.8, 6)
    """
    from scipy.optimize import least_squares, minimize

    n = np.asarray(table, dtype=float)
    if n.sum() <= 0:
        return RegimeFit(
            (math.nan, math.nan), ((math.nan, math.nan), (math.nan, math.nan)), math.nan
        )
    target = n / n.sum()
    ea, eb = (np.asarray(e, dtype=float) for e in edges)

    bins = (_Bins(ea, tops[0]), _Bins(eb, tops[1]))

    def residuals(x: FloatArray) -> FloatArray:
        w, m = _unpack(x)
        out: FloatArray = (_mixture(bins, w, m) - target).ravel()
        return out

    def tv(x: FloatArray) -> float:
        return 0.5 * float(np.abs(residuals(x)).sum())

    if start is not None:
        starts = [(*start.means[0], *start.means[1], start.shares[0])]
    else:
        starts = list(_STARTS)
    best: tuple[float, FloatArray] | None = None
    for a0, b0, a1, b1, s in starts:
        s = min(max(s, 1e-6), 1 - 1e-6)
        x0 = np.log(np.maximum([a0, b0, a1, b1], 1e-6))
        x0 = np.append(x0, math.log(s / (1 - s)))
        found = [np.asarray(minimize(tv, x0, method="Nelder-Mead", options=_SIMPLEX).x)]
        if start is None:  # least squares is smooth: it walks valleys where |.| traps a simplex
            found.append(np.asarray(least_squares(residuals, x0).x))
        for x in found:
            value = tv(x)
            if best is None or value < best[0]:
                best = (value, np.asarray(x, dtype=float))
    assert best is not None
    for _ in range(_RESTARTS):  # a simplex shrunk onto a kink of |.| stalls; a fresh one moves on
        res = minimize(tv, best[1], method="Nelder-Mead", options=_SIMPLEX)
        if not res.fun < best[0] - 1e-12:
            break
        best = (float(res.fun), np.asarray(res.x, dtype=float))
    w, m = _unpack(best[1])
    order = np.argsort(m.sum(axis=1), kind="stable")
    w, m = w[order], m[order]
    return RegimeFit(
        shares=(float(w[0]), float(w[1])),
        means=((float(m[0, 0]), float(m[0, 1])), (float(m[1, 0]), float(m[1, 1]))),
        tv=best[0],
    )
