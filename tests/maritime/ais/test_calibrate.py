from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import poisson

from save_odd.errors import AisError
from save_odd.maritime.ais.calibrate import (
    Calibration,
    estimate,
    fit_intensities,
    split_by_vessel,
    wilson,
)
from save_odd.maritime.ais.calibrated_scenario import (
    COUNT_TARGET,
    calibrated_scenario,
    default_base,
    scenario_yaml,
)
from save_odd.maritime.scenario import load_scenario_string
from save_odd.odd import ODD

from .conftest import ODD_FILE

M_A, M_B = 0.3, 1.2
SPEED_A, SPEED_B = 12.0, 6.0
RANGE_M = 3704.0


@pytest.fixture(scope="module")
def odd() -> ODD:
    return ODD.from_yaml(ODD_FILE)


def _bins(m: float) -> list[float]:
    return [poisson.pmf(0, m), poisson.cdf(3, m) - poisson.pmf(0, m), poisson.sf(3, m)]


@settings(deadline=None, max_examples=25)
@given(st.floats(0.02, 5.0), st.floats(0.02, 5.0))
def test_fit_intensities_recovers_exact_tables(m_a: float, m_b: float) -> None:
    table = 1e6 * np.outer(_bins(m_a), _bins(m_b))
    a, b = fit_intensities(table, ([1, 4], [1, 4]), (math.inf, math.inf))
    assert a == pytest.approx(m_a, rel=0.06) and b == pytest.approx(m_b, rel=0.06)


def _synthetic(seed: int = 1) -> tuple[pd.DataFrame, pd.DataFrame]:
    """200 own ships x 40 rows with Poisson counts of known means; 300 A and 700 B targets."""
    rng = np.random.default_rng(seed)
    n_own, n_rows = 200, 40
    mmsi = np.repeat(np.arange(n_own) + 1000, n_rows)
    traces = pd.DataFrame(
        {
            "episode": mmsi - 1000,
            "step": np.tile(np.arange(n_rows), n_own),
            "mmsi": mmsi,
            "track": mmsi - 1000,
            "count_a": rng.poisson(M_A, n_own * n_rows),
            "count_b": rng.poisson(M_B, n_own * n_rows),
            "ttc_s": np.where(rng.random(n_own * n_rows) < 0.05, 50.0, np.inf),
            "encounters": (rng.random(n_own * n_rows) < 0.2).astype(int),
            "role": "",
            "cog": np.tile(np.r_[np.zeros(20), np.full(20, 90.0)], n_own),
        }
    )
    n_a, n_b = 300, 700
    steps = pd.DataFrame(
        {
            "mmsi": np.arange(n_a + n_b) + 5000,
            "ship_type": np.r_[np.full(n_a, 70.0), np.full(n_b, 37.0)],
            "sog": np.r_[rng.normal(SPEED_A, 2.0, n_a), rng.normal(SPEED_B, 1.5, n_b)],
        }
    )
    return traces, steps


@pytest.fixture(scope="module")
def calibration(odd: ODD) -> Calibration:
    traces, steps = _synthetic()
    return estimate(traces, steps, odd, range_m=RANGE_M, step_s=60.0, seed=3, regimes=1)


CALM, CROWD, CALM_SHARE = (0.04, 0.2), (0.6, 5.4), 0.8


@pytest.fixture(scope="module")
def mixed(odd: ODD) -> Calibration:
    """Own ships in a calm sea (80 %) or a crowded one (20 %): the AIS sample's shape."""
    traces, steps = _synthetic(seed=2)
    rng = np.random.default_rng(4)
    crowded = np.repeat(rng.random(200) >= CALM_SHARE, 40)
    for k, col in enumerate(("count_a", "count_b")):
        m = np.where(crowded, CROWD[k], CALM[k])
        traces[col] = rng.poisson(m)
    return estimate(traces, steps, odd, range_m=RANGE_M, step_s=60.0, seed=3)


def test_estimates_land_in_their_intervals(calibration: Calibration) -> None:
    a, b = calibration.types["A"], calibration.types["B"]
    for est, m, speed in ((a, M_A, SPEED_A), (b, M_B, SPEED_B)):
        assert est.intensity.low <= m <= est.intensity.high
        assert est.mean_in_range.low <= m <= est.mean_in_range.high
        assert est.speed_kn is not None and est.speed_kn.low <= speed <= est.speed_kn.high
        area = math.pi * (RANGE_M / 1000) ** 2
        assert est.density_per_km2.value == pytest.approx(est.mean_in_range.value / area)
    assert calibration.share_a.low <= 0.3 <= calibration.share_a.high
    assert calibration.encounter_share.low <= 0.2 <= calibration.encounter_share.high
    assert calibration.ttc_short_share is not None
    assert calibration.ttc_short_share.low <= 0.05 <= calibration.ttc_short_share.high
    # one onset per row with an encounter after a row without: 0.2 * 0.8 per minute
    assert calibration.encounters_per_hour.low <= 60 * 0.16 * 39 / 40 * 1.1
    assert calibration.give_way.rows == 0 and calibration.give_way.altered is None
    # every own ship turns 90 degrees once, at row 20: rows 15-19 see it within 5 minutes
    assert calibration.give_way.baseline is not None
    assert calibration.give_way.baseline.value == pytest.approx(5 / 39, abs=0.03)
    assert calibration.as_dict()["level"] == 0.95


def test_estimate_rejects_no_rows(odd: ODD) -> None:
    traces, steps = _synthetic()
    with pytest.raises(AisError, match="no own-ship rows"):
        estimate(traces.iloc[:0], steps, odd, range_m=RANGE_M, step_s=60.0)


def test_calibrated_scenario_maps_densities_and_speeds(calibration: Calibration) -> None:
    sc = calibrated_scenario(default_base(), calibration, odd="odd.yaml")
    disc = math.pi * RANGE_M**2
    assert sc.mass.perception_m == pytest.approx(RANGE_M)
    assert sc.vessels["B"].count == COUNT_TARGET  # B is the denser type
    for name in ("A", "B"):
        m = calibration.types[name].intensity.value
        assert sc.vessels[name].count == round(m * sc.world_m**2 / disc)
        lo, hi = sc.vessels[name].max_speed_ms
        cruise = 0.5 * (lo + hi) * np.mean(sc.vessels[name].cruise_fraction) / 0.514444
        assert cruise == pytest.approx(calibration.types[name].speed_kn.value, rel=0.15)  # type: ignore[union-attr]
    again = load_scenario_string(scenario_yaml(sc, header="a\nb"))
    assert again == sc.model_copy(update={"source": again.source})


@settings(deadline=None, max_examples=20)
@given(st.floats(0.0, 0.9), st.integers(0, 2**31))
def test_split_by_vessel_partitions(fraction: float, seed: int) -> None:
    traces, _ = _synthetic()
    fit, held = split_by_vessel(traces, fraction, seed=seed)
    assert len(fit) + len(held) == len(traces)
    assert not set(fit["mmsi"]) & set(held["mmsi"])


def test_split_by_vessel_rejects_fraction() -> None:
    traces, _ = _synthetic()
    with pytest.raises(AisError, match="--holdout"):
        split_by_vessel(traces, 1.0)


def test_wilson_by_hand() -> None:
    w = wilson(0, 10)
    assert w.value == 0.0 and w.low == 0.0 and w.high == pytest.approx(0.2775, abs=1e-3)
    assert math.isnan(wilson(0, 0).value)


def test_regimes_are_fitted_with_intervals_and_beat_one_sea(mixed: Calibration) -> None:
    assert mixed.regimes is not None and len(mixed.regimes) == 2
    calm, crowd = mixed.regimes
    assert calm.share.low <= CALM_SHARE <= calm.share.high
    assert calm.share.value + crowd.share.value == pytest.approx(1.0)
    for k, name in enumerate(("A", "B")):
        assert crowd.intensity[name].low <= CROWD[k] <= crowd.intensity[name].high
        assert calm.intensity[name].low <= CALM[k] <= calm.intensity[name].high
    assert mixed.regimes_tv is not None and mixed.homogeneous_tv is not None
    assert mixed.regimes_tv < 0.03 < mixed.homogeneous_tv
    data = mixed.as_dict()
    assert data["density_fit_tv"] == {
        "homogeneous": mixed.homogeneous_tv,
        "regimes": mixed.regimes_tv,
    }
    assert len(data["regimes"]) == 2  # type: ignore[arg-type]


def test_one_sea_fits_no_regimes(calibration: Calibration, odd: ODD) -> None:
    assert calibration.regimes is None and calibration.regimes_tv is None
    assert calibration.homogeneous_tv is not None and calibration.homogeneous_tv < 0.05
    traces, steps = _synthetic()
    with pytest.raises(AisError, match="--regimes must be 1 or 2"):
        estimate(traces, steps, odd, range_m=RANGE_M, step_s=60.0, regimes=3)


def test_calibrated_scenario_carries_the_regimes(mixed: Calibration) -> None:
    sc = calibrated_scenario(default_base(), mixed, odd="odd.yaml")
    assert mixed.regimes is not None
    disc = math.pi * RANGE_M**2
    crowd_b = mixed.regimes[1].intensity["B"].value
    assert crowd_b * sc.world_m**2 / disc == pytest.approx(COUNT_TARGET, rel=1e-3)
    shares, counts = sc.regime_counts()
    assert sum(shares) == pytest.approx(1.0, abs=1e-9)
    assert shares[0] == pytest.approx(mixed.regimes[0].share.value, abs=1e-4)
    for r, regime in enumerate(mixed.regimes):
        for k, name in enumerate(("A", "B")):
            want = regime.intensity[name].value * sc.world_m**2 / disc
            assert counts[r][k] == pytest.approx(want, abs=0.006)
    for k, name in enumerate(("A", "B")):
        assert sc.vessels[name].count == math.ceil(max(c[k] for c in counts))
    again = load_scenario_string(scenario_yaml(sc))
    assert again == sc.model_copy(update={"source": again.source})


def test_a_regime_with_no_share_is_left_out(mixed: Calibration) -> None:
    from dataclasses import replace

    from save_odd.maritime.ais.calibrate import Interval

    assert mixed.regimes is not None
    calm = replace(mixed.regimes[0], share=Interval(1.0, 0.9, 1.0))
    crowd = replace(mixed.regimes[1], share=Interval(0.0, 0.0, 0.1))
    sc = calibrated_scenario(default_base(), replace(mixed, regimes=(calm, crowd)), odd="o.yaml")
    assert [g.share for g in sc.regimes] == [1.0]
    assert sc.vessels["B"].count == math.ceil(sc.regimes[0].counts["B"])
