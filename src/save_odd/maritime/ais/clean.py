"""Cleaning AIS reports: invalid fields, unavailable speed or course, duplicates, jumps."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.errors import AisError
from save_odd.maritime.ais.readers import RawReports

__all__ = [
    "COG_NOT_AVAILABLE",
    "DEFAULT_MAX_SPEED_KN",
    "SOG_NOT_AVAILABLE",
    "STATIONARY_KN",
    "CleanReports",
    "CleaningReport",
    "StageCounts",
    "StageOutput",
    "clean_reports",
    "haversine_m",
    "implied_speed_kn",
]

SOG_NOT_AVAILABLE = 102.3
"""AIS speed 1023 (tenths of a knot): not available."""
COG_NOT_AVAILABLE = 360.0
"""AIS course 3600 (tenths of a degree): not available."""
DEFAULT_MAX_SPEED_KN = 60.0
"""Faster than any ship in the data (high-speed craft included): a jump, not a voyage."""
STATIONARY_KN = 0.5
"""Below this speed a missing course does not matter: the vessel is taken as stopped."""
EARTH_RADIUS_M = 6_371_008.8


@dataclass(frozen=True)
class StageCounts:
    """What a stage of the AIS pipeline counted (a frozen dataclass of integers, one a field)."""

    def as_dict(self) -> dict[str, int]:
        """Plain data for JSON."""
        return asdict(self)


CountsT = TypeVar("CountsT", bound=StageCounts)


@dataclass(frozen=True)
class StageOutput(Generic[CountsT]):
    """What a stage of the AIS pipeline hands on: its reports, and the counts of what it did.

    Attributes:
        frame: The reports (one row each).
        report: The stage's counts.
    """

    frame: pd.DataFrame
    report: CountsT


@dataclass(frozen=True)
class CleaningReport(StageCounts):
    """How many reports each cleaning rule dropped, in the order the rules apply.

    Attributes:
        read: Reports read (all files).
        undecodable: Lines no decoder could read (NMEA; not in ``read``).
        not_vessel: Records that are not vessel positions (base stations, static messages).
        bad_mmsi: MMSI missing or not a positive number.
        bad_time: Time missing or unparsable.
        bad_position: Latitude/longitude missing, out of range, 91/181 (not available) or 0, 0.
        sog_unavailable: Speed missing, 102.3 (not available), negative or above
            ``max_speed_kn``.
        cog_unavailable: Course missing or 360 (not available) while moving at or above
            :data:`STATIONARY_KN` (a stopped vessel keeps its report, course set to 0).
        duplicate: Same MMSI and time as an earlier report.
        jump: Isolated positions the vessel could not have reached (faster than
            ``max_speed_kn`` both in and out).
        kept: Reports left.
    """

    read: int
    undecodable: int
    not_vessel: int
    bad_mmsi: int
    bad_time: int
    bad_position: int
    sog_unavailable: int
    cog_unavailable: int
    duplicate: int
    jump: int
    kept: int

    @property
    def dropped(self) -> int:
        """Reports read but not kept."""
        return self.read - self.kept


@dataclass(frozen=True)
class CleanReports(StageOutput[CleaningReport]):
    """Cleaned reports, sorted by MMSI then time, and the report of what was dropped."""


def haversine_m(
    lat1: npt.ArrayLike, lon1: npt.ArrayLike, lat2: npt.ArrayLike, lon2: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """Great-circle distance in metres on the mean Earth sphere.

    >>> round(float(haversine_m(0.0, 0.0, 0.0, 1.0)))
    111195
    """
    p1, p2 = np.radians(np.asarray(lat1, float)), np.radians(np.asarray(lat2, float))
    dl = np.radians(np.asarray(lon2, float) - np.asarray(lon1, float))
    h = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    out: npt.NDArray[np.float64] = 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0, 1)))
    return out


def implied_speed_kn(
    mmsi: npt.NDArray[np.int64],
    t_s: npt.NDArray[np.float64],
    lat: npt.NDArray[np.float64],
    lon: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Speed (knots) needed to reach each report from the previous one of the same vessel.

    Rows must be sorted by MMSI then time; the first report of a vessel gets 0.
    """
    n = len(mmsi)
    out = np.zeros(n)
    if n < 2:
        return out
    same = mmsi[1:] == mmsi[:-1]
    d = haversine_m(lat[:-1], lon[:-1], lat[1:], lon[1:])
    dt = t_s[1:] - t_s[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(dt > 0, d / np.where(dt > 0, dt, 1.0), np.where(d > 0, np.inf, 0.0))
    out[1:] = np.where(same, v / (1852.0 / 3600.0), 0.0)
    return out


def _spikes(frame: pd.DataFrame, max_speed_kn: float) -> npt.NDArray[np.bool_]:
    """Isolated outliers: reports reached too fast and left too fast.

    A vessel's first (last) report counts when it is left (reached) too fast from (after) a
    plausible pair of reports.
    """
    mmsi = frame["mmsi"].to_numpy()
    t = frame["t_s"].to_numpy()
    lat, lon = frame["lat"].to_numpy(), frame["lon"].to_numpy()
    v_in = implied_speed_kn(mmsi, t, lat, lon)
    n = len(mmsi)
    v_out = np.zeros(n)
    v_out[:-1] = v_in[1:]
    first = np.ones(n, dtype=bool)
    first[1:] = mmsi[1:] != mmsi[:-1]
    last = np.ones(n, dtype=bool)
    last[:-1] = mmsi[1:] != mmsi[:-1]
    fast_in, fast_out = v_in > max_speed_kn, v_out > max_speed_kn
    # a vessel's first (last) report is an outlier if it jumps to (from) a pair that agrees
    v_in2 = np.zeros(n)
    v_in2[:-2] = v_in[2:]
    agree_next = ~np.roll(last, -1) & (v_in2 <= max_speed_kn)
    spike = fast_in & fast_out
    spike |= first & fast_out & ~last & agree_next
    v_prev = np.zeros(n)
    v_prev[1:] = v_in[:-1]
    prev_first = np.zeros(n, dtype=bool)
    prev_first[1:] = first[:-1]
    spike |= last & fast_in & ~first & ~prev_first & (v_prev <= max_speed_kn)
    return spike


def clean_reports(
    raw: RawReports | pd.DataFrame,
    *,
    max_speed_kn: float = DEFAULT_MAX_SPEED_KN,
) -> CleanReports:
    """Drop invalid reports and count each reason (never raises on bad values).

    Adds ``t_s`` (seconds since the Unix epoch) and sorts by MMSI then time. A report with a
    missing course while stopped keeps course 0. Jumps that are not isolated spikes (two
    plausible runs far apart) are kept here and split into separate tracks later.

    Examples:
        >>> import pandas as pd
        >>> df = pd.DataFrame({"mmsi": [1, 1, 1], "lat": [10.0, 95.0, 10.001],
        ...     "lon": [5.0, 5.0, 5.0], "sog": [5.0, 5.0, 102.3], "cog": [0.0, 0.0, 0.0],
        ...     "time": pd.to_datetime(["2022-01-01T00:00", "2022-01-01T00:01",
        ...                             "2022-01-01T00:02"], utc=True)})
        >>> r = clean_reports(df).report
        >>> r.bad_position, r.sog_unavailable, r.kept
        (1, 1, 1)

    Raises:
        AisError: A required column is missing altogether.
    """
    frame = raw.frame if isinstance(raw, RawReports) else raw
    undecodable = raw.undecodable if isinstance(raw, RawReports) else 0
    skipped = raw.skipped if isinstance(raw, RawReports) else 0
    missing = [c for c in ("mmsi", "time", "lat", "lon", "sog", "cog") if c not in frame]
    if missing:
        raise AisError(f"AIS reports lack columns {missing} (have {list(frame.columns)})")
    df = frame.copy()
    for col in ("heading", "ship_type"):
        if col not in df:
            df[col] = np.nan
    for col in ("lat", "lon", "sog", "cog", "ship_type"):
        df[col] = pd.to_numeric(df[col], errors="coerce").astype(np.float64)
    n_read = len(df)
    df, counts = _drop_invalid(df, max_speed_kn)
    epoch = pd.Timestamp(0, tz="UTC")
    df["t_s"] = ((df["time"] - epoch) / pd.Timedelta(seconds=1)).astype(np.float64)
    df = df.sort_values(["mmsi", "t_s"], kind="stable")
    dup = df.duplicated(["mmsi", "t_s"], keep="first").to_numpy()
    counts["duplicate"] = int(dup.sum())
    if counts["duplicate"]:
        df = df.loc[~dup]
    jumps = 0
    for _ in range(3):  # an isolated spike can hide another one next to it
        spikes = _spikes(df, max_speed_kn)
        if not spikes.any():
            break
        jumps += int(spikes.sum())
        df = df.loc[~spikes]
    counts["jump"] = jumps
    df = df.reset_index(drop=True)
    report = CleaningReport(
        read=n_read, undecodable=undecodable, not_vessel=skipped, kept=len(df), **counts
    )
    return CleanReports(df, report)


def _drop_invalid(df: pd.DataFrame, max_speed_kn: float) -> tuple[pd.DataFrame, dict[str, int]]:
    """``df`` without the reports of a bad MMSI, time, position, speed or course; the counts."""
    counts: dict[str, int] = {}

    def drop(mask: npt.NDArray[np.bool_], reason: str) -> None:
        nonlocal df
        counts[reason] = int(mask.sum())
        if counts[reason]:
            df = df.loc[~mask]

    mmsi = pd.to_numeric(df["mmsi"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    drop(~(np.isfinite(mmsi) & (mmsi > 0)), "bad_mmsi")
    df["mmsi"] = df["mmsi"].astype(np.int64)
    time = pd.to_datetime(df["time"], utc=True, errors="coerce")
    df["time"] = time
    drop(time.isna().to_numpy(), "bad_time")
    lat = df["lat"].to_numpy(dtype=float, na_value=np.nan)
    lon = df["lon"].to_numpy(dtype=float, na_value=np.nan)
    bad = ~(np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180))
    drop(bad | ((lat == 0) & (lon == 0)), "bad_position")
    sog = df["sog"].to_numpy(dtype=float, na_value=np.nan)
    drop(
        ~(
            np.isfinite(sog)
            & (sog >= 0)
            & (sog <= max_speed_kn)
            & ~np.isclose(sog, SOG_NOT_AVAILABLE)
        ),
        "sog_unavailable",
    )
    sog = df["sog"].to_numpy(dtype=float, na_value=np.nan)
    cog = df["cog"].to_numpy(dtype=float, na_value=np.nan)
    no_cog = ~(np.isfinite(cog) & (cog >= 0) & (cog < COG_NOT_AVAILABLE))
    drop(no_cog & (sog >= STATIONARY_KN), "cog_unavailable")
    cog = df["cog"].to_numpy(dtype=float, na_value=np.nan)
    df["cog"] = np.where(np.isfinite(cog) & (cog >= 0) & (cog < COG_NOT_AVAILABLE), cog, 0.0)
    return df, counts
