"""Tracks: split each vessel's reports at gaps and jumps, resample them to a fixed time step."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.errors import AisError
from save_odd.maritime.ais.clean import (
    DEFAULT_MAX_SPEED_KN,
    StageCounts,
    StageOutput,
    implied_speed_kn,
)

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "KNOT_MS",
    "MAX_STEPS",
    "MIN_STEP_S",
    "TrackReport",
    "Tracks",
    "check_step",
    "resample_tracks",
    "split_tracks",
]

KNOT_MS = 1852.0 / 3600.0
DEFAULT_MAX_GAP_S = 600.0
"""A vessel silent for longer than this (10 minutes) starts a new track."""
EARTH_RADIUS_M = 6_371_008.8
MIN_STEP_S = 1.0
"""The finest resampling step, seconds: AIS positions are stamped to the second and a Class A
vessel reports at most every 2 s, so a finer grid would only interpolate."""
MAX_STEPS = 5_000_000
"""The most resampled positions (track x step) one run may make, checked before any is built.
Memory grows with them: the 2022-01-03 MarineCadastre sample makes 1.1 million at a 10 s step
(0.7 GB peak for ``save-odd ais``) and 3.6 million at 3 s (1.6 GB), so this bounds a run near
2 GB; its 1 s step (10.9 million) is refused with the step that would fit."""


@dataclass(frozen=True)
class TrackReport(StageCounts):
    """How the cleaned reports became tracks and resampled steps.

    Attributes:
        vessels: Distinct MMSIs.
        tracks: Tracks (runs of one vessel without a long gap or an impossible jump).
        split_gap: Track breaks at a silence longer than ``max_gap_s``.
        split_jump: Track breaks at a move faster than ``max_speed_kn`` (two runs far apart).
        steps: Resampled vessel positions (track x time step).
        tracks_without_step: Tracks too short to reach any time step (no resampled position).
    """

    vessels: int
    tracks: int
    split_gap: int
    split_jump: int
    steps: int = 0
    tracks_without_step: int = 0


@dataclass(frozen=True)
class Tracks(StageOutput[TrackReport]):
    """Reports labelled with a ``track`` id (0..n-1, ordered by MMSI then time)."""


def split_tracks(
    frame: pd.DataFrame,
    *,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    max_speed_kn: float = DEFAULT_MAX_SPEED_KN,
) -> Tracks:
    """Label each cleaned report (sorted by MMSI, then ``t_s``) with its track.

    Examples:
        >>> import pandas as pd
        >>> df = pd.DataFrame({"mmsi": [1, 1, 1, 2], "t_s": [0.0, 60.0, 1000.0, 0.0],
        ...                    "lat": [0.0, 0.0, 0.0, 1.0], "lon": [0.0, 0.001, 0.002, 1.0]})
        >>> t = split_tracks(df)
        >>> t.frame["track"].tolist(), t.report.split_gap
        ([0, 0, 1, 2], 1)
    """
    mmsi = frame["mmsi"].to_numpy(dtype=np.int64)
    t = frame["t_s"].to_numpy(dtype=np.float64)
    n = len(mmsi)
    new_vessel = np.ones(n, dtype=bool)
    gap = np.zeros(n, dtype=bool)
    jump = np.zeros(n, dtype=bool)
    if n:
        new_vessel[1:] = mmsi[1:] != mmsi[:-1]
        gap[1:] = ~new_vessel[1:] & (np.diff(t) > max_gap_s)
        speed = implied_speed_kn(
            mmsi, t, frame["lat"].to_numpy(float), frame["lon"].to_numpy(float)
        )
        jump = ~new_vessel & ~gap & (speed > max_speed_kn)
    track = np.cumsum(new_vessel | gap | jump) - 1
    out = frame.assign(track=track.astype(np.int64))
    report = TrackReport(
        vessels=int(new_vessel.sum()),
        tracks=int(track[-1] + 1) if n else 0,
        split_gap=int(gap.sum()),
        split_jump=int(jump.sum()),
    )
    return Tracks(out, report)


def _wrap_lon(lon: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    out: npt.NDArray[np.float64] = (lon + 180.0) % 360.0 - 180.0
    return out


def check_step(step_s: float, name: str = "step") -> float:
    """``step_s`` as a float, if it is a finite number of seconds of at least :data:`MIN_STEP_S`.

    Args:
        step_s: The resampling step, seconds.
        name: What the message calls it (the CLI passes its option, ``--step``).

    Raises:
        AisError: The step is not a number, infinite, or below :data:`MIN_STEP_S`.

    >>> check_step(60)
    60.0
    """
    try:
        step = float(step_s)
    except (TypeError, ValueError):
        raise AisError(f"{name} must be a number of seconds, got {step_s!r}") from None
    if not math.isfinite(step):
        raise AisError(f"{name} must be a finite number of seconds, got {step_s!r}")
    if step < MIN_STEP_S:
        raise AisError(
            f"{name} must be at least {MIN_STEP_S:g} s (AIS positions are stamped to the "
            f"second), got {step_s!r}"
        )
    return step


_STEP_COLUMNS = ("track", "mmsi", "k", "t_s", "lat", "lon", "sog", "cog", "ve", "vn", "ship_type")
"""The columns of :func:`resample_tracks`'s steps, in order."""


def resample_tracks(
    tracks: Tracks,
    step_s: float,
    *,
    extrapolate_s: float | None = None,
    max_steps: int = MAX_STEPS,
) -> tuple[pd.DataFrame, TrackReport]:
    """Positions and velocities of every track at the times ``k * step_s`` (Unix time).

    Between two reports, position and velocity are interpolated linearly (longitude across the
    antimeridian, velocity as east/north components so courses turn the short way). Up to
    ``extrapolate_s`` (default half a step) before the first or after the last report of a
    track, the vessel is dead-reckoned from that report, so a vessel that reported once still
    appears at the nearest step.

    Args:
        tracks: The tracks (:func:`split_tracks`).
        step_s: Time step, seconds (see :func:`check_step`).
        extrapolate_s: How far to dead-reckon beyond a track's ends, seconds.
        max_steps: The most resampled positions to make (:data:`MAX_STEPS`).

    Returns:
        The steps — columns ``track``, ``mmsi``, ``k`` (step index), ``t_s``, ``lat``, ``lon``,
        ``sog`` (knots), ``cog`` (degrees), ``ve``, ``vn`` (m/s east/north) and ``ship_type`` —
        sorted by ``k`` then ``track``; and the track report with ``steps`` filled in.

    Raises:
        AisError: The step is not valid, or would make more than ``max_steps`` positions.
    """
    step_s = check_step(step_s)
    ext = step_s / 2.0 if extrapolate_s is None else extrapolate_s
    df = tracks.frame
    track = df["track"].to_numpy(dtype=np.int64)
    t = df["t_s"].to_numpy(dtype=np.float64)
    lat = df["lat"].to_numpy(dtype=np.float64)
    lon = df["lon"].to_numpy(dtype=np.float64)
    c = np.radians(df["cog"].to_numpy(dtype=np.float64))
    sog = df["sog"].to_numpy(dtype=np.float64) * KNOT_MS
    ve, vn = sog * np.sin(c), sog * np.cos(c)
    n_tracks = tracks.report.tracks
    if len(t) == 0:
        return pd.DataFrame({k: np.empty(0) for k in _STEP_COLUMNS}), tracks.report
    grid = _step_grid(track, t, n_tracks, step_s, ext, max_steps)
    g_track, g_k, g_t, s_g = grid.track, grid.k, grid.t, grid.start
    g_lat, g_lon, g_ve, g_vn = _positions(grid, (track, t, lat, lon, ve, vn), ext + step_s)
    mmsi = df["mmsi"].to_numpy(dtype=np.int64)
    ship_type = (
        df["ship_type"].to_numpy(dtype=np.float64)
        if "ship_type" in df
        else np.full(len(df), np.nan)
    )
    out = pd.DataFrame(
        {
            "track": g_track,
            "mmsi": mmsi[s_g],
            "k": g_k,
            "t_s": g_t,
            "lat": np.clip(g_lat, -90.0, 90.0),
            "lon": _wrap_lon(g_lon),
            "sog": np.hypot(g_ve, g_vn) / KNOT_MS,
            "cog": np.degrees(np.arctan2(g_ve, g_vn)) % 360.0,
            "ve": g_ve,
            "vn": g_vn,
            "ship_type": ship_type[s_g],
        }
    )
    out = out.sort_values(["k", "track"], kind="stable").reset_index(drop=True)
    report = TrackReport(
        **(
            tracks.report.as_dict()
            | {"steps": len(out), "tracks_without_step": int((grid.n_k == 0).sum())}
        )
    )
    return out, report


@dataclass(frozen=True)
class _StepGrid:
    """Each step's track, index, time; its track's first and last report row, steps per track."""

    track: npt.NDArray[np.int64]
    k: npt.NDArray[np.int64]
    t: npt.NDArray[np.float64]
    start: npt.NDArray[np.int64]
    end: npt.NDArray[np.int64]
    n_k: npt.NDArray[np.int64]


def _step_grid(
    track: npt.NDArray[np.int64],
    t: npt.NDArray[np.float64],
    n_tracks: int,
    step_s: float,
    ext: float,
    max_steps: int,
) -> _StepGrid:
    """The steps ``k * step_s`` within ``ext`` of each track's reports (refused past the limit)."""
    start = np.searchsorted(track, np.arange(n_tracks), side="left")
    end = np.searchsorted(track, np.arange(n_tracks), side="right") - 1
    k0 = np.ceil((t[start] - ext) / step_s).astype(np.int64)
    k1 = np.floor((t[end] + ext) / step_s).astype(np.int64)
    n_k = np.maximum(k1 - k0 + 1, 0)
    total = int(n_k.sum())
    if total > max_steps:
        least = math.ceil(step_s * total / max_steps)
        raise AisError(
            f"step {step_s:g} s would resample {total:,} positions, more than the limit "
            f"{max_steps:,}: use a step of at least {least:g} s"
        )
    g_track = np.repeat(np.arange(n_tracks), n_k)
    offsets = np.arange(len(g_track)) - np.repeat(np.cumsum(n_k) - n_k, n_k)
    g_k = np.repeat(k0, n_k) + offsets
    return _StepGrid(g_track, g_k, g_k * step_s, start[g_track], end[g_track], n_k)


def _positions(
    grid: _StepGrid,
    reports: tuple[npt.NDArray[Any], ...],
    reach_s: float,
) -> tuple[npt.NDArray[np.float64], ...]:
    """Latitude, longitude, east and north velocity at every step of ``grid``.

    ``reports`` are the report rows' track, time, lat, lon, ve and vn; a step is interpolated
    between the reports around it and dead-reckoned beyond a track's ends (``reach_s``: the
    extrapolation plus one step, how far a step may lie from its track's reports).
    """
    track, t, lat, lon, ve, vn = reports
    g_t, s_g, e_g = grid.t, grid.start, grid.end
    # last report at or before each grid time, within its track (searchsorted on track, time)
    span = float(t.max() - t.min()) + 4.0 * reach_s + 1.0
    base = t.min() - 2.0 * reach_s
    key_r = track * span + (t - base)
    key_g = grid.track * span + (g_t - base)
    j = np.searchsorted(key_r, key_g, side="right") - 1
    before = g_t < t[s_g]
    after = g_t >= t[e_g]
    inside = ~before & ~after
    j = np.clip(j, s_g, np.maximum(e_g - 1, s_g))
    j1 = np.minimum(j + 1, e_g)
    dt = t[j1] - t[j]
    w = np.where(inside & (dt > 0), (g_t - t[j]) / np.where(dt > 0, dt, 1.0), 0.0)
    dlon = _wrap_lon(lon[j1] - lon[j])
    g_lat = lat[j] + w * (lat[j1] - lat[j])
    g_lon = lon[j] + w * dlon
    g_ve = ve[j] + w * (ve[j1] - ve[j])
    g_vn = vn[j] + w * (vn[j1] - vn[j])
    for mask, idx in ((before, s_g), (after, e_g)):  # dead reckoning beyond the ends
        dtr = np.where(mask, g_t - t[idx], 0.0)
        r_lat = lat[idx] + np.degrees(vn[idx] * dtr / EARTH_RADIUS_M)
        coslat = np.maximum(np.cos(np.radians(lat[idx])), 1e-6)
        r_lon = lon[idx] + np.degrees(ve[idx] * dtr / (EARTH_RADIUS_M * coslat))
        g_lat = np.where(mask, r_lat, g_lat)
        g_lon = np.where(mask, r_lon, g_lon)
        g_ve = np.where(mask, ve[idx], g_ve)
        g_vn = np.where(mask, vn[idx], g_vn)
    return g_lat, g_lon, g_ve, g_vn
