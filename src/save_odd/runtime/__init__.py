"""SAVE at runtime: a deterministic, persistent MAPE-K loop over the augmented SCG."""

from __future__ import annotations

from save_odd.runtime.config import DEFAULT_PROPERTIES, RuntimeConfig
from save_odd.runtime.events import EventKind, MonitorEvent, Observation
from save_odd.runtime.knowledge import FORMAT, Knowledge, LoopState, Transition
from save_odd.runtime.loop import Decision, DecisionKind, MapeLoop
from save_odd.runtime.managed import ManagedSystem, RecordingSystem
from save_odd.runtime.monitor import Monitor

__all__ = [
    "DEFAULT_PROPERTIES",
    "FORMAT",
    "Decision",
    "DecisionKind",
    "EventKind",
    "Knowledge",
    "LoopState",
    "ManagedSystem",
    "MapeLoop",
    "Monitor",
    "MonitorEvent",
    "Observation",
    "RecordingSystem",
    "RuntimeConfig",
    "Transition",
]
