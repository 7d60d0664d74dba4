from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from save_odd.errors import AisError
from save_odd.maritime.ais.projection import LocalProjection, ecef, enu_offsets
from save_odd.maritime.ais.traces import to_traces
from save_odd.maritime.ais.tracks import (
    MAX_STEPS,
    MIN_STEP_S,
    check_step,
    resample_tracks,
    split_tracks,
)


def _reports(
    mmsi: list[int],
    t: list[float],
    lat: list[float],
    lon: list[float],
    sog: list[float] | None = None,
    cog: list[float] | None = None,
) -> pd.DataFrame:
    n = len(t)
    return pd.DataFrame(
        {
            "mmsi": mmsi,
            "t_s": t,
            "lat": lat,
            "lon": lon,
            "sog": sog or [0.0] * n,
            "cog": cog or [0.0] * n,
            "ship_type": [70.0] * n,
        }
    )


def test_split_at_gaps_and_jumps() -> None:
    df = _reports(
        [1, 1, 1, 1, 1, 2],
        [0, 60, 1000, 1060, 1120, 0],
        [0.0, 0.001, 0.002, 0.003, 1.0, 5.0],
        [0.0] * 6,
    )
    tr = split_tracks(df, max_gap_s=600)
    assert tr.frame["track"].tolist() == [0, 0, 1, 1, 2, 3]
    assert (tr.report.vessels, tr.report.tracks) == (2, 4)
    assert (tr.report.split_gap, tr.report.split_jump) == (1, 1)


def test_resample_interpolates_position_and_velocity() -> None:
    # 10 kn east then 10 kn north, reports at 0 and 120 s
    df = _reports([7, 7], [0.0, 120.0], [10.0, 10.01], [20.0, 20.02], [10.0, 10.0], [90.0, 0.0])
    steps, rep = resample_tracks(split_tracks(df), 60.0)
    assert steps["k"].tolist() == [0, 1, 2] and rep.steps == 3
    mid = steps.iloc[1]
    assert (mid["lat"], mid["lon"]) == pytest.approx((10.005, 20.01))
    assert mid["cog"] == pytest.approx(45.0)  # velocity components turn the short way
    assert mid["sog"] == pytest.approx(10.0 / np.sqrt(2))


def test_dead_reckoning_at_the_ends_and_single_reports() -> None:
    kn = 1852.0 / 3600.0
    df = _reports([1, 2], [50.0, 200.0], [0.0, 1.0], [0.0, 1.0], [10.0, 0.0], [0.0, 0.0])
    steps, rep = resample_tracks(split_tracks(df), 60.0)
    one = steps[steps["mmsi"] == 1].iloc[0]
    assert one["k"] == 1  # t = 60 s, 10 s after its only report
    assert len(steps[steps["mmsi"] == 1]) == 1
    assert one["lat"] == pytest.approx(np.degrees(10 * kn * 10 / 6_371_008.8))
    assert steps[steps["mmsi"] == 2]["k"].tolist() == [3]  # 200 s: the step at 180 s
    assert rep.tracks_without_step == 0
    steps, rep = resample_tracks(split_tracks(df), 60.0, extrapolate_s=15.0)
    assert steps["mmsi"].tolist() == [1] and rep.tracks_without_step == 1


def test_antimeridian() -> None:
    df = _reports([1, 1], [0.0, 120.0], [0.0, 0.0], [179.999, -179.999])
    steps, _ = resample_tracks(split_tracks(df, max_speed_kn=1e9), 60.0)
    assert steps["lon"].iloc[1] == pytest.approx(-180.0, abs=1e-9) or steps["lon"].iloc[
        1
    ] == pytest.approx(180.0, abs=1e-9)
    a, b = ecef([0.0, 0.0], [179.999, -179.999])
    east = enu_offsets([0.0], [179.999], (b - a)[None])[0]
    assert east[0] == pytest.approx(222.6, abs=0.5) and abs(east[1]) < 1e-6


def test_local_projection_round_trip() -> None:
    proj = LocalProjection.around([50.0, 50.2], [-4.0, -3.8])
    x, y = proj.forward([50.1], [-3.9])
    lat, lon = proj.inverse(x, y)
    assert (float(lat[0]), float(lon[0])) == pytest.approx((50.1, -3.9), abs=1e-9)


def test_to_traces_breaks_on_step_gaps_and_keeps_order() -> None:
    obs = pd.DataFrame(
        {"track": [3, 3, 3, 5, 5], "k": [1, 2, 5, 1, 2], "failure": ["", "", "", "f2", "f2"]}
    )
    t = to_traces(obs)
    assert t["episode"].tolist() == [0, 0, 1, 2]
    assert t["step"].tolist() == [0, 1, 0, 0]
    assert t["failure"].tolist() == ["", "", "", "f2"]


@pytest.mark.parametrize(
    ("step", "match"),
    [
        (0.001, "at least 1 s"),
        (0.0, "at least 1 s"),
        (-60.0, "at least 1 s"),
        (float("inf"), "finite"),
        (float("-inf"), "finite"),
        (float("nan"), "finite"),
        ("sixty", "a number of seconds"),
    ],
)
def test_bad_steps_are_rejected_by_name(step: object, match: str) -> None:
    df = _reports([1, 1], [0.0, 600.0], [0.0, 0.0], [0.0, 0.01])
    with pytest.raises(AisError, match=f"^step must be .*{match}"):
        resample_tracks(split_tracks(df), step)  # type: ignore[arg-type]
    with pytest.raises(AisError, match=f"^--step must be .*{match}"):
        check_step(step, "--step")  # type: ignore[arg-type]


def test_the_minimum_step_is_allowed() -> None:
    df = _reports([1, 1], [0.0, 10.0], [0.0, 0.0], [0.0, 0.0001])
    steps, rep = resample_tracks(split_tracks(df, max_speed_kn=1e9), MIN_STEP_S)
    assert steps["k"].tolist() == list(range(0, 11)) and rep.steps == 11


def test_too_many_steps_fail_before_building_them() -> None:
    # one vessel for a day: 1441 steps of 60 s, 86401 of 1 s
    df = _reports([1, 1], [0.0, 86400.0], [0.0, 0.0], [0.0, 0.1])
    tracks = split_tracks(df, max_gap_s=1e9)
    steps, _ = resample_tracks(tracks, 60.0, max_steps=1441)
    assert len(steps) == 1441
    with pytest.raises(AisError) as info:
        resample_tracks(tracks, 1.0, max_steps=10_000)
    message = str(info.value)
    assert message.startswith("step 1 s would resample 86,401 positions")
    assert message.endswith("use a step of at least 9 s")
    assert len(resample_tracks(tracks, 9.0, max_steps=10_000)[0]) <= 10_000
    assert MAX_STEPS >= 1_000_000
