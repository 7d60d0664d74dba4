"""The whole AIS pipeline: reports -> cleaned -> tracks -> resampled steps -> traces."""

from __future__ import annotations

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
    check_step,
    resample_tracks,
    split_tracks,
)
from save_odd.maritime.ais.vessel_types import TypeCounts, count_types

__all__ = [
    "AisResult",
    "ResampledSteps",
    "ais_to_traces",
    "read_many",
    "resampled_steps",
    "vessel_ship_types",
]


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
        AisError: ``step_s`` is not finite or below
            :data:`save_odd.maritime.ais.tracks.MIN_STEP_S`, or would resample more than
            :data:`save_odd.maritime.ais.tracks.MAX_STEPS` positions.
    """
    step_s = check_step(step_s)
    cfg = config or SituationConfig()
    prepared = resampled_steps(raw, step_s=step_s, max_gap_s=max_gap_s, max_speed_kn=max_speed_kn)
    observations = observe(prepared.steps, cfg)
    traces = to_traces(observations)
    return AisResult(
        traces=traces,
        steps=prepared.steps,
        cleaning=prepared.cleaning,
        tracks=prepared.tracks,
        types=prepared.types,
        config=cfg,
        step_s=float(step_s),
    )


@dataclass(frozen=True)
class ResampledSteps:
    """Reports made ready for :func:`~save_odd.maritime.ais.situations.observe`.

    Attributes:
        steps: Resampled positions of every track.
        cleaning: Reports dropped per reason.
        tracks: Track splitting and resampling counts.
        types: Vessels per class.
    """

    steps: pd.DataFrame
    cleaning: CleaningReport
    tracks: TrackReport
    types: TypeCounts


def resampled_steps(
    raw: RawReports | pd.DataFrame,
    *,
    step_s: float,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    max_speed_kn: float = DEFAULT_MAX_SPEED_KN,
) -> ResampledSteps:
    """Clean, type, split and resample: the pipeline up to the observations.

    The offline pipeline (:func:`ais_to_traces`) and the live monitor
    (:mod:`save_odd.maritime.ais.live`) both take this one path.
    """
    cleaned = clean_reports(raw, max_speed_kn=max_speed_kn)
    frame = cleaned.frame
    frame = frame.assign(ship_type=vessel_ship_types(frame))
    types = count_types(frame.drop_duplicates("mmsi")["ship_type"].to_numpy(dtype=float))
    tracks = split_tracks(frame, max_gap_s=max_gap_s, max_speed_kn=max_speed_kn)
    steps, report = resample_tracks(tracks, step_s)
    return ResampledSteps(steps, cleaned.report, report, types)
