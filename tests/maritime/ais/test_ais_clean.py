from __future__ import annotations

import numpy as np
import pandas as pd
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.maritime.ais.clean import clean_reports, haversine_m
from save_odd.maritime.ais.readers import RawReports
from save_odd.maritime.ais.vessel_types import CLASS_A, CLASS_B, count_types, vessel_class


def _frame(**cols: list[object]) -> pd.DataFrame:
    n = len(next(iter(cols.values())))
    base: dict[str, object] = {
        "mmsi": [1] * n,
        "lat": [10.0] * n,
        "lon": [20.0] * n,
        "sog": [5.0] * n,
        "cog": [90.0] * n,
        "ship_type": [70.0] * n,
        "time": pd.date_range("2022-01-03", periods=n, freq="60s", tz="UTC"),
    }
    base.update(cols)
    return pd.DataFrame(base)


def test_each_reason_is_counted_and_dropped() -> None:
    # rows: ok, NaN lat, lat 91 (n/a), lon 181 (n/a), 0/0, SOG 102.3, COG 360 moving,
    # COG 360 stopped (kept), duplicate time, bad mmsi, bad time
    lat = [10.0, np.nan, 91.0, 10.0, 0.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
    lon = [20.0, 20.0, 20.0, 181.0, 0.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    sog = [5.0, 5.0, 5.0, 5.0, 5.0, 102.3, 5.0, 0.1, 5.0, 5.0, 5.0]
    cog = [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 360.0, 360.0, 90.0, 90.0, 90.0]
    time = list(pd.date_range("2022-01-03", periods=11, freq="60s", tz="UTC"))
    time[8] = time[7]
    mmsi: list[object] = [1] * 11
    mmsi[9] = -1
    t: list[object] = list(time)
    t[10] = None
    df = _frame(lat=lat, lon=lon, sog=sog, cog=cog, time=t, mmsi=mmsi)
    out = clean_reports(RawReports(df, undecodable=3, skipped=2))
    r = out.report
    assert (r.read, r.undecodable, r.not_vessel) == (11, 3, 2)
    assert (r.bad_mmsi, r.bad_time, r.bad_position) == (1, 1, 4)
    assert (r.sog_unavailable, r.cog_unavailable, r.duplicate) == (1, 1, 1)
    assert r.kept == 2 and r.dropped == 9
    assert out.frame["cog"].tolist() == [90.0, 0.0]  # stopped vessel's missing course -> 0
    assert (
        sum(
            v
            for k, v in r.as_dict().items()
            if k not in ("read", "kept", "undecodable", "not_vessel")
        )
        == r.dropped
    )


def test_isolated_jump_is_dropped_but_plausible_track_kept() -> None:
    lat = [10.0, 10.001, 10.5, 10.003, 10.004]  # the third report is 55 km away for 1 minute
    df = _frame(lat=lat, lon=[20.0] * 5)
    out = clean_reports(df)
    assert out.report.jump == 1
    assert out.frame["lat"].tolist() == [10.0, 10.001, 10.003, 10.004]


def test_first_and_last_report_outliers() -> None:
    df = _frame(lat=[11.0, 10.0, 10.001, 10.002, 12.0], lon=[20.0] * 5)
    out = clean_reports(df)
    assert out.report.jump == 2
    assert out.frame["lat"].tolist() == [10.0, 10.001, 10.002]


def test_all_bad_input_gives_empty_frame_not_error() -> None:
    df = _frame(lat=[np.nan, 200.0], lon=["x", None])
    out = clean_reports(df)
    assert out.report.kept == 0 and out.report.bad_position == 2
    assert out.frame.empty


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(allow_nan=True, allow_infinity=True, width=32),
            st.floats(allow_nan=True, allow_infinity=True, width=32),
            st.floats(-10, 200),
            st.floats(-10, 400),
        ),
        min_size=1,
        max_size=20,
    )
)
def test_never_crashes_and_counts_add_up(rows: list[tuple[float, float, float, float]]) -> None:
    lat, lon, sog, cog = (list(c) for c in zip(*rows, strict=True))
    out = clean_reports(_frame(lat=lat, lon=lon, sog=sog, cog=cog))
    r = out.report
    dropped = (
        r.bad_mmsi
        + r.bad_time
        + r.bad_position
        + r.sog_unavailable
        + r.cog_unavailable
        + r.duplicate
        + r.jump
    )
    assert r.kept == len(out.frame) == r.read - dropped
    f = out.frame
    assert ((f["lat"].abs() <= 90) & (f["lon"].abs() <= 180)).all()
    assert ((f["sog"] >= 0) & (f["sog"] <= 60)).all()


def test_haversine_one_nautical_mile() -> None:
    assert float(haversine_m(0.0, 0.0, 1 / 60, 0.0)) == pytest_approx(1853.2, 1.0)


def pytest_approx(x: float, tol: float) -> object:
    import pytest

    return pytest.approx(x, abs=tol)


def test_type_mapping_and_unknown_codes_counted_apart() -> None:
    codes = [70, 79, 80, 89, 30, 37, 52, 60, 69, 0, 20, 90, 99, 100, np.nan, 69.5]
    cls = vessel_class(codes).tolist()
    assert cls[:4] == [CLASS_A] * 4 and cls[4:9] == [CLASS_B] * 5
    assert cls[9:] == [-1] * 7
    counts = count_types(codes)
    assert (counts.a, counts.b, counts.unknown) == (4, 5, 7)
    assert dict(counts.unknown_codes) == {-1: 2, 0: 1, 20: 1, 90: 1, 99: 1, 100: 1}
