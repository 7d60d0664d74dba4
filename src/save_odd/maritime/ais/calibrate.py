"""Estimate from AIS traffic what a maritime scenario sets by hand, with 95 % intervals.

What is estimated (:func:`estimate`), per vessel type A and B:

* the **mean count in range**: vessels of the type within the perception range of an own
  ship, averaged over own-ship rows (and as a density, per km²);
* the **fitted intensity** the scenario uses: the means of independent Poisson counts fitted
  (minimum total variation) to how the ODD bins the in-ODD rows (``none``/``low``/``high`` of A
  and B jointly). The simulator's
  sea is homogeneous (a fixed number of vessels spread uniformly), so its counts are near
  Poisson; the real counts are not (empty sea most of the time, crowded harbours now and
  then), and the mean alone would put the simulator in the crowd. The fit matches what the
  ODD sees instead;
* the **regimes** the scenario uses by default: two such seas, calm and crowded, each episode
  in one of them, fitted to the same bins (:mod:`~save_odd.maritime.ais.regimes`): the share
  of each and its two means, which hold an empty sea and a crowd at once;
* **speeds** of underway vessels (median speed of each vessel at 1 kn or more): mean,
  10th / 50th / 90th percentiles;
* the **type mix** (share of A among the vessels of known class A or B);
* **encounter rates**: the share of own-ship rows with a COLREGs encounter, encounter onsets
  per own-ship hour, the share of rows with a short TTC;
* **give way**: the share of give-way rows followed by a course alteration of at least
  :data:`ALTERATION_DEG` within :data:`ALTERATION_S`, against the same share in rows with no
  encounter (the course changes that happen anyway).

Intervals are 95 % percentile bootstrap intervals over own-ship vessels (rows of one vessel
are not independent), or over vessels for speeds; the type mix has a Wilson interval.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.errors import AisError
from save_odd.maritime.ais.regimes import RegimeFit, fit_regimes, poisson_bins
from save_odd.maritime.ais.vessel_types import CLASS_A, CLASS_B, vessel_class
from save_odd.odd import ODD

__all__ = [
    "ALTERATION_DEG",
    "ALTERATION_S",
    "LEVEL",
    "REGIME_RESAMPLES",
    "RESAMPLES",
    "UNDERWAY_KN",
    "Calibration",
    "GiveWay",
    "Interval",
    "RegimeEstimate",
    "TypeEstimate",
    "estimate",
    "fit_intensities",
    "split_by_vessel",
    "wilson",
]

LEVEL = 0.95
"""Coverage of every interval."""
RESAMPLES = 400
REGIME_RESAMPLES = 100
"""Bootstrap resamples of the regimes' fit (a five-parameter search each: about 0.15 s)."""
"""Bootstrap resamples."""
UNDERWAY_KN = 1.0
"""A vessel whose median speed is below this is moored or anchored: no speed sample."""
ALTERATION_DEG = 10.0
"""A course change at least this large counts as an alteration."""
ALTERATION_S = 300.0
"""How soon after a give-way row the alteration must come."""

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Interval:
    """An estimate and its 95 % interval ``[low, high]``."""

    value: float
    low: float
    high: float

    def as_dict(self) -> dict[str, float]:
        """Plain data for JSON."""
        return {"value": self.value, "low": self.low, "high": self.high}

    def scaled(self, factor: float) -> Interval:
        """The same interval in other units (``factor`` > 0)."""
        return Interval(self.value * factor, self.low * factor, self.high * factor)


@dataclass(frozen=True)
class TypeEstimate:
    """What the AIS data say about one vessel type.

    Attributes:
        mean_in_range: Vessels of the type within range of an own ship, mean over rows.
        density_per_km2: ``mean_in_range`` over the area of the perception disc.
        intensity: Poisson mean in range fitted to the ODD's bins (in-ODD rows).
        speed_kn: Mean median speed of the type's underway vessels, knots.
        speed_quantiles_kn: 10th, 50th and 90th percentile of those speeds.
        vessels: Vessels of the type in the data.
        underway: Of them, with a median speed of at least :data:`UNDERWAY_KN`.
    """

    mean_in_range: Interval
    density_per_km2: Interval
    intensity: Interval
    speed_kn: Interval | None
    speed_quantiles_kn: tuple[float, float, float] | None
    vessels: int
    underway: int

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {
            "mean_in_range": self.mean_in_range.as_dict(),
            "density_per_km2": self.density_per_km2.as_dict(),
            "intensity": self.intensity.as_dict(),
            "speed_kn": None if self.speed_kn is None else self.speed_kn.as_dict(),
            "speed_quantiles_kn": (
                None if self.speed_quantiles_kn is None else list(self.speed_quantiles_kn)
            ),
            "vessels": self.vessels,
            "underway": self.underway,
        }


@dataclass(frozen=True)
class RegimeEstimate:
    """One traffic regime fitted to the AIS counts (the scenario's ``regimes`` entry).

    Attributes:
        share: Share of own-ship rows (of episodes, in the simulator) in the regime.
        intensity: Poisson mean in range per type (``"A"``, ``"B"``).
    """

    share: Interval
    intensity: Mapping[str, Interval]

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {
            "share": self.share.as_dict(),
            "intensity": {k: v.as_dict() for k, v in self.intensity.items()},
        }


@dataclass(frozen=True)
class GiveWay:
    """How often a give-way own ship alters course soon after (None: no such row).

    Attributes:
        rows: Own-ship rows in the give-way role with a next row in time.
        altered: Share of them followed by an alteration (:data:`ALTERATION_DEG` within
            :data:`ALTERATION_S`).
        baseline: The same share over rows with no encounter.
    """

    rows: int
    altered: Interval | None
    baseline: Interval | None

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {
            "rows": self.rows,
            "altered": None if self.altered is None else self.altered.as_dict(),
            "baseline": None if self.baseline is None else self.baseline.as_dict(),
            "alteration_deg": ALTERATION_DEG,
            "within_s": ALTERATION_S,
        }


@dataclass(frozen=True)
class Calibration:
    """Everything :func:`estimate` found.

    Attributes:
        range_m: Perception range the counts were taken in.
        rows: Own-ship rows used; ``own_vessels`` the vessels they belong to.
        types: Estimates of type ``"A"`` and ``"B"``.
        share_a: Share of type A among the vessels of class A or B (Wilson interval).
        encounter_share: Share of own-ship rows with at least one COLREGs encounter.
        encounters_per_hour: Encounter onsets per own-ship hour.
        ttc_short_share: Share of rows whose TTC is below the ODD's first TTC edge.
        give_way: Course alterations of give-way own ships.
        regimes: The calm and the crowded regime (None: not fitted, one homogeneous sea),
            with the total variation of their fit on the density bins (``regimes_tv``) beside
            the homogeneous fit's (``homogeneous_tv``).
    """

    range_m: float
    rows: int
    own_vessels: int
    types: Mapping[str, TypeEstimate]
    share_a: Interval
    encounter_share: Interval
    encounters_per_hour: Interval
    ttc_short_share: Interval | None
    give_way: GiveWay
    regimes: tuple[RegimeEstimate, ...] | None = None
    regimes_tv: float | None = None
    homogeneous_tv: float | None = None

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {
            "range_m": self.range_m,
            "rows": self.rows,
            "own_vessels": self.own_vessels,
            "types": {k: v.as_dict() for k, v in self.types.items()},
            "share_a": self.share_a.as_dict(),
            "encounter_share": self.encounter_share.as_dict(),
            "encounters_per_hour": self.encounters_per_hour.as_dict(),
            "ttc_short_share": None
            if self.ttc_short_share is None
            else self.ttc_short_share.as_dict(),
            "give_way": self.give_way.as_dict(),
            "regimes": None if self.regimes is None else [r.as_dict() for r in self.regimes],
            "density_fit_tv": {"homogeneous": self.homogeneous_tv, "regimes": self.regimes_tv},
            "level": LEVEL,
        }


def wilson(k: int, n: int, level: float = LEVEL) -> Interval:
    """Share ``k / n`` with its Wilson score interval.

    >>> w = wilson(5, 10)
    >>> round(w.value, 3), round(w.low, 3), round(w.high, 3)
    (0.5, 0.237, 0.763)
    """
    from scipy.stats import norm

    if n <= 0:
        return Interval(math.nan, 0.0, 1.0)
    z = float(norm.ppf(0.5 + level / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half))


def fit_intensities(
    table: npt.ArrayLike,
    edges: tuple[npt.ArrayLike, npt.ArrayLike],
    tops: tuple[float, float],
) -> tuple[float, float]:
    """The two Poisson means whose binned counts come nearest ``table`` in total variation.

    ``table[i, j]`` counts rows whose first count (type A) is in bin ``i`` and second (type
    B) in bin ``j``; bins are those of the ODD's attributes (bin ``i`` holds
    ``edges[i-1] <= x < edges[i]``, the last runs to ``top``, the ``out_of_odd`` bound). The
    model is the simulator's sea: independent counts, near Poisson. A minimum-distance fit
    rather than maximum likelihood, because the model is wrong in a known way (real counts
    are overdispersed) and the distance is what the calibration is judged by.

    >>> from scipy.stats import poisson
    >>> p = lambda m: [poisson.pmf(0, m), poisson.cdf(3, m) - poisson.pmf(0, m), poisson.sf(3, m)]
    >>> t = 10_000 * np.outer(p(0.3), p(1.5))
    >>> [round(m, 2) for m in fit_intensities(t, ([1, 4], [1, 4]), (np.inf, np.inf))]
    [0.3, 1.5]
    """
    n = np.asarray(table, dtype=float)
    if n.sum() <= 0:
        return math.nan, math.nan
    target = n / n.sum()
    ea, eb = (np.asarray(e, dtype=float) for e in edges)
    a, b = _fit_grid(target[None], ea, eb, tops)
    return float(a[0]), float(b[0])


_GRID = np.concatenate([[0.0], np.geomspace(1e-3, 40.0, 160)])
"""Poisson means the fit searches first; it then refines between the best point's neighbours."""
_FINE = 17
"""Points per mean of the refining search."""


def _best(pa: FloatArray, pb: FloatArray, t: FloatArray) -> tuple[int, int]:
    """Indices of the pair of means whose joint bin probabilities are nearest ``t`` in TV."""
    tv = np.abs(pa[:, None, :, None] * pb[None, :, None, :] - t[None, None]).sum(axis=(2, 3))
    i, j = np.unravel_index(int(np.argmin(tv)), tv.shape)
    return int(i), int(j)


def _fit_grid(
    targets: FloatArray, ea: FloatArray, eb: FloatArray, tops: tuple[float, float]
) -> tuple[FloatArray, FloatArray]:
    """Best means for each of ``targets`` (k, bins A, bins B), by total variation."""
    pa, pb = poisson_bins(_GRID, ea, tops[0]), poisson_bins(_GRID, eb, tops[1])
    out_a, out_b = np.empty(len(targets)), np.empty(len(targets))
    last = len(_GRID) - 1
    for k, t in enumerate(targets):
        i, j = _best(pa, pb, t)
        fa = np.linspace(_GRID[max(i - 1, 0)], _GRID[min(i + 1, last)], _FINE)
        fb = np.linspace(_GRID[max(j - 1, 0)], _GRID[min(j + 1, last)], _FINE)
        u, v = _best(poisson_bins(fa, ea, tops[0]), poisson_bins(fb, eb, tops[1]), t)
        out_a[k], out_b[k] = fa[u], fb[v]
    return out_a, out_b


def _percentile(values: FloatArray, value: float) -> Interval:
    """``value`` with the percentile interval of its bootstrap ``values``."""
    finite = values[np.isfinite(values)]
    if not len(finite):
        return Interval(value, math.nan, math.nan)
    lo, hi = np.quantile(finite, [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
    return Interval(float(value), float(lo), float(hi))


def _cluster_draws(n_clusters: int, rng: np.random.Generator) -> npt.NDArray[np.int64]:
    """How often each cluster is drawn in each resample, (RESAMPLES, n_clusters)."""
    picks = rng.integers(0, n_clusters, size=(RESAMPLES, n_clusters))
    return np.stack([np.bincount(p, minlength=n_clusters) for p in picks])


def _ratio(num_: npt.ArrayLike, den_: npt.ArrayLike, w: npt.NDArray[np.int64]) -> Interval:
    """Ratio of sums over clusters (``num / den``), bootstrapped with cluster weights ``w``."""
    num, den = np.asarray(num_, dtype=float), np.asarray(den_, dtype=float)
    value = num.sum() / den.sum() if den.sum() > 0 else math.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        boot = (w @ num) / (w @ den)
    return _percentile(np.asarray(boot, dtype=float), value)


def _count_bins(odd: ODD, column: str) -> tuple[FloatArray, float]:
    """The edges the ODD bins ``column`` with, and its ``out_of_odd`` top (inf if none)."""
    for a in odd.attributes:
        if a.bins is not None and a.bins.observe == column:
            lo_hi = odd.spec.out_of_odd.get(column)
            top = float(lo_hi[1]) if lo_hi is not None else math.inf
            return np.asarray(a.bins.edges, dtype=float), top
    raise AisError(f"ODD {odd.name!r} does not bin {column!r}: it cannot be calibrated from AIS")


def _speeds(steps: pd.DataFrame) -> pd.DataFrame:
    """Per vessel: class and median speed (knots) over its resampled positions."""
    per = steps.groupby("mmsi", sort=True).agg(
        sog=("sog", "median"), ship_type=("ship_type", "first")
    )
    per["cls"] = vessel_class(per["ship_type"].to_numpy(dtype=float))
    return per


def _density_tables(
    traces: pd.DataFrame,
    in_odd: npt.NDArray[np.bool_],
    cluster: npt.NDArray[np.int64],
    w: npt.NDArray[np.int64],
    odd: ODD,
) -> tuple[FloatArray, tuple[FloatArray, FloatArray], tuple[float, float]]:
    """The in-ODD rows' joint density bins: ``(tables, edges, tops)``.

    ``tables[0]`` is the data's share of rows per (bin of A, bin of B), ``tables[1:]`` each
    bootstrap resample's (over own-ship vessels); ``edges`` and ``tops`` are the ODD's.
    """
    (ea, ta), (eb, tb) = _count_bins(odd, "count_a"), _count_bins(odd, "count_b")
    ca = traces["count_a"].to_numpy(dtype=float)[in_odd]
    cb = traces["count_b"].to_numpy(dtype=float)[in_odd]
    ta = ta if math.isfinite(ta) else float(ca.max(initial=0.0))
    tb = tb if math.isfinite(tb) else float(cb.max(initial=0.0))
    ia, ib = np.searchsorted(ea, ca, side="right"), np.searchsorted(eb, cb, side="right")
    shape = (len(ea) + 1, len(eb) + 1)
    per = np.zeros((w.shape[1], *shape))
    np.add.at(per, (cluster[in_odd], ia, ib), 1.0)
    tables = np.concatenate([per.sum(axis=0)[None], np.einsum("rc,cij->rij", w, per)])
    sums = tables.sum(axis=(1, 2), keepdims=True)
    if sums[0, 0, 0] <= 0:
        raise AisError("no own-ship row inside the ODD: nothing to fit the densities to")
    return tables / np.maximum(sums, 1.0), (ea, eb), (ta, tb)


def _intensities(
    tables: FloatArray, edges: tuple[FloatArray, FloatArray], tops: tuple[float, float]
) -> tuple[Interval, Interval, float]:
    """The fitted Poisson means of A and B in range, and the total variation of that fit."""
    fa, fb = _fit_grid(tables, edges[0], edges[1], tops)
    pa, pb = poisson_bins(fa[:1], edges[0], tops[0]), poisson_bins(fb[:1], edges[1], tops[1])
    tv = 0.5 * float(np.abs(np.outer(pa[0], pb[0]) - tables[0]).sum())
    return _percentile(fa[1:], float(fa[0])), _percentile(fb[1:], float(fb[0])), tv


def _regimes(
    tables: FloatArray, edges: tuple[FloatArray, FloatArray], tops: tuple[float, float]
) -> tuple[tuple[RegimeEstimate, ...], float]:
    """The calm and the crowded regime with intervals, and the total variation of their fit.

    The resamples (the first :data:`REGIME_RESAMPLES`) start from the data's fit.
    """
    point = fit_regimes(tables[0], edges, tops)
    boots: list[RegimeFit] = [
        fit_regimes(t, edges, tops, start=point) for t in tables[1 : 1 + REGIME_RESAMPLES]
    ]
    out = []
    for r in range(2):
        share = np.array([b.shares[r] for b in boots])
        means = {
            name: _percentile(np.array([b.means[r][k] for b in boots]), point.means[r][k])
            for k, name in enumerate(("A", "B"))
        }
        out.append(RegimeEstimate(_percentile(share, point.shares[r]), means))
    return tuple(out), point.tv


def _type_estimate(
    cls: int,
    count: FloatArray,
    intensity: Interval,
    cluster: npt.NDArray[np.int64],
    w: npt.NDArray[np.int64],
    speeds: pd.DataFrame,
    area_km2: float,
    rng: np.random.Generator,
) -> TypeEstimate:
    n_clusters = w.shape[1]
    ones = np.bincount(cluster, minlength=n_clusters).astype(float)
    mean = _ratio(np.bincount(cluster, weights=count, minlength=n_clusters), ones, w)
    mine = speeds[speeds["cls"] == cls]
    moving = mine["sog"].to_numpy(dtype=float)
    moving = moving[moving >= UNDERWAY_KN]
    speed: Interval | None = None
    quantiles: tuple[float, float, float] | None = None
    if len(moving):
        draws = rng.integers(0, len(moving), size=(RESAMPLES, len(moving)))
        speed = _percentile(moving[draws].mean(axis=1), float(moving.mean()))
        q = np.quantile(moving, [0.1, 0.5, 0.9])
        quantiles = (float(q[0]), float(q[1]), float(q[2]))
    return TypeEstimate(
        mean_in_range=mean,
        density_per_km2=mean.scaled(1.0 / area_km2),
        intensity=intensity,
        speed_kn=speed,
        speed_quantiles_kn=quantiles,
        vessels=len(mine),
        underway=len(moving),
    )


def _turn_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    """Smallest angle between two courses, degrees."""
    d = np.abs((b - a + 180.0) % 360.0 - 180.0)
    out: FloatArray = d
    return out


def _alterations(traces: pd.DataFrame, step_s: float) -> npt.NDArray[np.bool_]:
    """Per row: whether its track alters course by :data:`ALTERATION_DEG` within the window."""
    t = traces.sort_values(["track", "episode", "step"], kind="stable")
    track = t["track"].to_numpy()
    cog = t["cog"].to_numpy(dtype=float)
    out = np.zeros(len(t), dtype=bool)
    ahead = max(1, round(ALTERATION_S / step_s))
    for lag in range(1, ahead + 1):
        same = np.zeros(len(t), dtype=bool)
        same[:-lag] = track[lag:] == track[:-lag]
        turn = np.zeros(len(t))
        turn[:-lag] = _turn_deg(cog[:-lag], cog[lag:])
        out |= same & (turn >= ALTERATION_DEG)
    result = np.zeros(len(t), dtype=bool)
    result[t.index.to_numpy()] = out
    return result


def _has_next(traces: pd.DataFrame) -> npt.NDArray[np.bool_]:
    """Per row: whether a later row of the same track follows."""
    out: npt.NDArray[np.bool_] = (traces.groupby("track").cumcount(ascending=False) > 0).to_numpy()
    return out


def _onsets_per_hour(
    track: npt.NDArray[Any],
    enc: npt.NDArray[np.bool_],
    cluster: npt.NDArray[np.int64],
    w: npt.NDArray[np.int64],
    hours: npt.NDArray[np.float64],
) -> Interval:
    """Encounter onsets (a row in an encounter whose track's row before was not) per hour."""
    onset = enc.copy()
    onset[1:] &= ~(enc[:-1] & (track[1:] == track[:-1]))
    counts = np.bincount(cluster, weights=onset.astype(float), minlength=hours.size)
    return _ratio(counts, hours, w)


def estimate(
    traces: pd.DataFrame,
    steps: pd.DataFrame,
    odd: ODD,
    *,
    range_m: float,
    step_s: float,
    seed: int | None = 0,
    regimes: int = 2,
) -> Calibration:
    """Estimate densities, speeds, type mix, encounter and give-way rates from AIS traces.

    Args:
        traces: Own-ship rows of :func:`~save_odd.maritime.ais.pipeline.ais_to_traces`.
        steps: Every vessel's resampled positions (``AisResult.steps``) for speeds.
        odd: The ODD whose bins the intensities are fitted to (it bins ``count_a``,
            ``count_b`` and ``ttc_s``).
        range_m: The perception range the counts were taken in (for densities).
        step_s: The resampling step of the traces.
        seed: Seed of the bootstrap.
        regimes: 2 (default): also fit the calm and the crowded regime; 1: one homogeneous
            sea only (the intensities).

    Raises:
        AisError: No own-ship row, the ODD does not bin the counts, or ``regimes`` is not 1
            or 2.
    """
    if regimes not in (1, 2):
        raise AisError(f"--regimes must be 1 or 2, got {regimes!r}")
    if not len(traces):
        raise AisError("no own-ship rows: the AIS reports give no moving vessel to observe from")
    traces = traces.reset_index(drop=True)
    rng = np.random.default_rng(seed)
    mmsi = traces["mmsi"].to_numpy(dtype=np.int64)
    own, cluster = np.unique(mmsi, return_inverse=True)
    cluster = cluster.astype(np.int64)
    w = _cluster_draws(len(own), rng)
    idx = odd.classify_columns(
        {c: traces[c].to_numpy() for c in ("count_a", "count_b", "ttc_s")}
    ).index
    in_odd = np.asarray(idx >= 0)
    area_km2 = math.pi * (range_m / 1000.0) ** 2
    speeds = _speeds(steps)
    tables, edges, tops = _density_tables(traces, in_odd, cluster, w, odd)
    fit_a, fit_b, homogeneous_tv = _intensities(tables, edges, tops)
    fitted = {"A": fit_a, "B": fit_b}
    fitted_regimes, regimes_tv = _regimes(tables, edges, tops) if regimes == 2 else (None, None)
    types = {
        name: _type_estimate(
            cls,
            traces[col].to_numpy(dtype=float),
            fitted[name],
            cluster,
            w,
            speeds,
            area_km2,
            rng,
        )
        for name, cls, col in (("A", CLASS_A, "count_a"), ("B", CLASS_B, "count_b"))
    }
    n_a, n_b = int((speeds["cls"] == CLASS_A).sum()), int((speeds["cls"] == CLASS_B).sum())
    rates = _encounter_rates(traces, odd, (cluster, w, len(own)), step_s)
    return Calibration(
        range_m=float(range_m),
        rows=len(traces),
        own_vessels=len(own),
        types=types,
        share_a=wilson(n_a, n_a + n_b),
        encounter_share=rates.share,
        encounters_per_hour=rates.per_hour,
        ttc_short_share=rates.ttc_short,
        give_way=rates.give_way,
        regimes=fitted_regimes,
        regimes_tv=regimes_tv,
        homogeneous_tv=homogeneous_tv,
    )


@dataclass(frozen=True)
class _Rates:
    """The encounter side of a :class:`Calibration`, bootstrapped over own-ship vessels."""

    share: Interval
    per_hour: Interval
    ttc_short: Interval | None
    give_way: GiveWay


def _encounter_rates(
    traces: pd.DataFrame,
    odd: ODD,
    clusters: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], int],
    step_s: float,
) -> _Rates:
    """Share of rows in an encounter, onsets per hour, short-TTC share and give-way response.

    ``clusters`` is ``(vessel of each row, bootstrap draws, number of vessels)``.
    """
    cluster, w, vessels = clusters
    ones = np.bincount(cluster, minlength=vessels).astype(float)

    def share(mask: npt.NDArray[np.bool_]) -> Interval:
        return _ratio(np.bincount(cluster, weights=mask.astype(float), minlength=vessels), ones, w)

    enc = traces["encounters"].to_numpy(dtype=float) > 0
    ttc_edges, _ = _ttc_edges(odd)
    return _Rates(
        share=share(enc),
        per_hour=_onsets_per_hour(
            traces["track"].to_numpy(), enc, cluster, w, ones * step_s / 3600
        ),
        ttc_short=(
            share(traces["ttc_s"].to_numpy(dtype=float) < ttc_edges[0]) if len(ttc_edges) else None
        ),
        give_way=_give_way(traces, enc, step_s, cluster, w),
    )


def _give_way(
    traces: pd.DataFrame,
    enc: npt.NDArray[np.bool_],
    step_s: float,
    cluster: npt.NDArray[np.int64],
    w: npt.NDArray[np.int64],
) -> GiveWay:
    """How often give-way rows are followed by an alteration, against rows with no encounter."""
    nxt = _has_next(traces)
    alter = _alterations(traces, step_s)
    role = traces["role"].astype(str).to_numpy()
    give = (role == "give-way") & nxt
    calm = ~enc & nxt
    return GiveWay(
        rows=int(give.sum()),
        altered=_masked_share(alter, give, cluster, w) if give.any() else None,
        baseline=_masked_share(alter, calm, cluster, w) if calm.any() else None,
    )


def _masked_share(
    hit: npt.NDArray[np.bool_],
    mask: npt.NDArray[np.bool_],
    cluster: npt.NDArray[np.int64],
    w: npt.NDArray[np.int64],
) -> Interval:
    """Share of ``hit`` among the rows of ``mask``, bootstrapped over clusters."""
    n = w.shape[1]
    num = np.bincount(cluster[mask], weights=hit[mask].astype(float), minlength=n)
    den = np.bincount(cluster[mask], minlength=n).astype(float)
    return _ratio(num, den, w)


def _ttc_edges(odd: ODD) -> tuple[FloatArray, float]:
    """The ODD's TTC edges (empty if it does not bin ``ttc_s``)."""
    try:
        return _count_bins(odd, "ttc_s")
    except AisError:
        return np.zeros(0), math.inf


def split_by_vessel(
    traces: pd.DataFrame, fraction: float, *, seed: int | None = 0
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Own-ship rows split by vessel: ``(fit, held_out)``, about ``fraction`` of vessels held out.

    A vessel's rows all go to one side, so the held-out rows test the fit on vessels it never
    saw (they still sail the same waters at the same hours).

    Raises:
        AisError: ``fraction`` is not in [0, 1).
    """
    if not 0 <= fraction < 1:
        raise AisError(f"--holdout must be in [0, 1), got {fraction!r}")
    own = np.unique(traces["mmsi"].to_numpy(dtype=np.int64))
    held = own[np.random.default_rng(seed).random(len(own)) < fraction]
    out = traces["mmsi"].isin(held).to_numpy()
    return traces.loc[~out].reset_index(drop=True), traces.loc[out].reset_index(drop=True)
