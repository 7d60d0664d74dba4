"""Real traffic: AIS position reports to ODD situations, failures and foundations-format traces."""

from __future__ import annotations

from save_odd.maritime.ais.clean import CleaningReport, CleanReports, clean_reports
from save_odd.maritime.ais.pipeline import AisResult, ais_to_traces, read_many, vessel_ship_types
from save_odd.maritime.ais.projection import LocalProjection, ecef, enu_offsets, local_offsets
from save_odd.maritime.ais.readers import (
    RawReports,
    detect_format,
    read_ais,
    read_dma,
    read_marinecadastre,
    read_nmea,
)
from save_odd.maritime.ais.report import Criticality, ReportFiles, check_criticality, write_report
from save_odd.maritime.ais.situations import SituationConfig, observe
from save_odd.maritime.ais.traces import TRACE_COLUMNS, to_traces
from save_odd.maritime.ais.tracks import TrackReport, Tracks, resample_tracks, split_tracks
from save_odd.maritime.ais.vessel_types import TypeCounts, count_types, vessel_class

__all__ = [
    "TRACE_COLUMNS",
    "AisResult",
    "CleanReports",
    "CleaningReport",
    "Criticality",
    "LocalProjection",
    "RawReports",
    "ReportFiles",
    "SituationConfig",
    "TrackReport",
    "Tracks",
    "TypeCounts",
    "ais_to_traces",
    "check_criticality",
    "clean_reports",
    "count_types",
    "detect_format",
    "ecef",
    "enu_offsets",
    "local_offsets",
    "observe",
    "read_ais",
    "read_dma",
    "read_many",
    "read_marinecadastre",
    "read_nmea",
    "resample_tracks",
    "split_tracks",
    "to_traces",
    "vessel_class",
    "vessel_ship_types",
    "write_report",
]
