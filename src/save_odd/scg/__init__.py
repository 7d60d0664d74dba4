"""Augmented Situation Coverage Grids: learning them from traces, estimators, file formats."""

from __future__ import annotations

from save_odd.scg.estimators import EstimatorConfig, Matrix, validate_stochastic
from save_odd.scg.formats import load_any, read_authors_csv, read_json, write_json
from save_odd.scg.intervals import transition_intervals
from save_odd.scg.model import AugmentedSCG
from save_odd.scg.traces import CountedTransitions, count_transitions, read_traces

__all__ = [
    "AugmentedSCG",
    "CountedTransitions",
    "EstimatorConfig",
    "Matrix",
    "count_transitions",
    "load_any",
    "read_authors_csv",
    "read_json",
    "read_traces",
    "transition_intervals",
    "validate_stochastic",
    "write_json",
]
