"""The whole AIS pipeline: reports -> cleaned -> tracks -> resampled steps -> traces."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from save_odd.errors import AisError
from save_odd.maritime.ais.clean import DEFAULT_MAX_SPEED_KN, CleaningReport, clean_reports
from save_odd.maritime.ais.readers import AisFormat, RawReports, concat_reports, read_ais
from save_odd.maritime.ais.situations import SituationConfig, observe
from save_odd.maritime.ais.traces import to_traces
from save_odd.maritime.ais.tracks import (
    DEFAULT_MAX_GAP_S,
    TrackReport,
    resample_tracks,
    split_tracks,
)
from save_odd.maritime.ais.vessel_types import TypeCounts, count_types

__all__ = [
    "MAX_RESAMPLED_STEPS",
    "AisResult",
    "ais_to_traces",
    "read_many",
    "resampled_positions",
    "vessel_ship_types",
]


MAX_RESAMPLED_STEPS = 20_000_000
"""The most resampled positions (all tracks together) the pipeline builds (a few GB)."""


def resampled_positions(frame: pd.DataFrame, step_s: float) -> float:
    """About how many positions resampling at ``step_s`` gives: per track, its span over the step.

    Args:
        frame: Reports with ``track`` and ``t_s`` columns (a :class:`Tracks` frame).
        step_s: The step, seconds (> 0).

    Returns:
        An upper estimate (as a float: it may be huge), without building anything.

    Example:
        >>> df = pd.DataFrame({"track": [0, 0, 1], "t_s": [0.0, 600.0, 50.0]})
        >>> resampled_positions(df, 60.0)
        14.0
    """
    if len(frame) == 0:
        return 0.0
    spans = frame.groupby("track")["t_s"].agg(["min", "max"])
    durations = spans["max"].to_numpy(dtype=np.float64) - spans["min"].to_numpy(dtype=np.float64)
    return float(np.sum(durations / step_s + 2.0))


@dataclass(frozen=True)
class AisResult:
    """Everything the pipeline produced and counted.

    Attributes:
        traces: Foundations-format traces (:data:`save_odd.maritime.ais.traces.TRACE_COLUMNS`).
        steps: Resampled positions of every vessel (own ships and targets).
        cleaning: Reports dropped per reason.
        tracks: Track splitting and resampling counts.
        types: Vessels per class (over the cleaned reports).
        config: Perception range and failure thresholds used.
        step_s: Time step, seconds.
    """

    traces: pd.DataFrame
    steps: pd.DataFrame
    cleaning: CleaningReport
    tracks: TrackReport
    types: TypeCounts
    config: SituationConfig
    step_s: float

    def summary(self) -> dict[str, Any]:
        """The headline numbers, as plain data for JSON."""
        t = self.traces
        fail = t["failure"].astype(str) if len(t) else pd.Series(dtype=str)
        return {
            "step_s": self.step_s,
            "vessels": self.tracks.vessels,
            "tracks": self.tracks.tracks,
            "own_ship_tracks": int(t["track"].nunique()) if len(t) else 0,
            "own_ship_vessels": int(t["mmsi"].nunique()) if len(t) else 0,
            "episodes": int(t["episode"].nunique()) if len(t) else 0,
            "rows": len(t),
            "failures": {f: int((fail == f).sum()) for f in ("f1", "f2")},
            "cleaning": self.cleaning.as_dict(),
            "track_report": self.tracks.as_dict(),
            "types": self.types.as_dict(),
            "config": self.config.as_dict(),
        }


def vessel_ship_types(frame: pd.DataFrame) -> pd.Series:
    """Each report's vessel type: the most frequent known code of its MMSI (NaN if none)."""
    known = frame.loc[frame["ship_type"].notna(), ["mmsi", "ship_type"]]
    if known.empty:
        return pd.Series(np.nan, index=frame.index, dtype=float)
    mode = (
        known.groupby(["mmsi", "ship_type"])
        .size()
        .reset_index(name="n")
        .sort_values(["mmsi", "n"], ascending=[True, False], kind="stable")
        .drop_duplicates("mmsi")
        .set_index("mmsi")["ship_type"]
    )
    return frame["mmsi"].map(mode).astype(float)


def read_many(
    paths: Sequence[str | Path],
    fmt: AisFormat | None = None,
    progress: Callable[[Path], None] | None = None,
) -> RawReports:
    """Read and join several AIS files (``progress`` is called after each file)."""
    if not paths:
        raise AisError("no AIS input files given")
    parts = []
    for path in paths:
        parts.append(read_ais(path, fmt))
        if progress is not None:
            progress(Path(path))
    return concat_reports(parts)


def ais_to_traces(
    raw: RawReports | pd.DataFrame,
    *,
    step_s: float = 60.0,
    config: SituationConfig | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    max_speed_kn: float = DEFAULT_MAX_SPEED_KN,
) -> AisResult:
    """Clean, split, resample and observe: AIS reports to foundations-format traces.

    Raises:
        AisError: ``step_s`` is not a positive finite number, or it would resample the tracks
            into more than :data:`MAX_RESAMPLED_STEPS` positions.
    """
    if not step_s > 0:
        raise AisError(f"step must be > 0 seconds, got {step_s}")
    if not math.isfinite(step_s):
        raise AisError(f"step must be a finite number of seconds, got {step_s}")
    cfg = config or SituationConfig()
    cleaned = clean_reports(raw, max_speed_kn=max_speed_kn)
    frame = cleaned.frame
    frame = frame.assign(ship_type=vessel_ship_types(frame))
    types = count_types(frame.drop_duplicates("mmsi")["ship_type"].to_numpy(dtype=float))
    tracks = split_tracks(frame, max_gap_s=max_gap_s, max_speed_kn=max_speed_kn)
    positions = resampled_positions(tracks.frame, step_s)
    if positions > MAX_RESAMPLED_STEPS:
        raise AisError(
            f"a step of {step_s:g} s resamples the tracks into about {positions:.3g} positions, "
            f"above the limit of {MAX_RESAMPLED_STEPS} (MAX_RESAMPLED_STEPS); use a longer step"
        )
    steps, report = resample_tracks(tracks, step_s)
    observations = observe(steps, cfg)
    traces = to_traces(observations)
    return AisResult(
        traces=traces,
        steps=steps,
        cleaning=cleaned.report,
        tracks=report,
        types=types,
        config=cfg,
        step_s=float(step_s),
    )
