"""SAVE at runtime: a deterministic, persistent MAPE-K loop over the augmented SCG."""

from __future__ import annotations

from save_odd.runtime.analyse import Analyser, Analysis, Counted, count_transitions, learn
from save_odd.runtime.config import (
    DEFAULT_PROPERTIES,
    PRECURSOR,
    RuntimeConfig,
    SelectionMethod,
    SelectionRank,
)
from save_odd.runtime.decision import Decision, DecisionKind
from save_odd.runtime.events import EventKind, MonitorEvent, Observation
from save_odd.runtime.evidence import Evidence, OnlineModel, row_factor, runtime_estimator
from save_odd.runtime.execute import Outcome, execute
from save_odd.runtime.knowledge import FORMAT, Knowledge, LoopState, Transition
from save_odd.runtime.loop import MapeLoop
from save_odd.runtime.managed import ManagedSystem, RecordingSystem
from save_odd.runtime.monitor import Monitor
from save_odd.runtime.plan import CandidateSource, Plan, PlanKind, Planner
from save_odd.runtime.sinks import SinkLedger

__all__ = [
    "DEFAULT_PROPERTIES",
    "FORMAT",
    "PRECURSOR",
    "Analyser",
    "Analysis",
    "CandidateSource",
    "Counted",
    "Decision",
    "DecisionKind",
    "EventKind",
    "Evidence",
    "Knowledge",
    "LoopState",
    "ManagedSystem",
    "MapeLoop",
    "Monitor",
    "MonitorEvent",
    "Observation",
    "OnlineModel",
    "Outcome",
    "Plan",
    "PlanKind",
    "Planner",
    "RecordingSystem",
    "RuntimeConfig",
    "SelectionMethod",
    "SelectionRank",
    "SinkLedger",
    "Transition",
    "count_transitions",
    "execute",
    "learn",
    "row_factor",
    "runtime_estimator",
]
