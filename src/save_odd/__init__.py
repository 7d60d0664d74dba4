"""SAVE-ODD: situation-aware verification and control synthesis for ODD-resilient systems."""

from __future__ import annotations

from save_odd.analysis import SynthesisResult, criticality, explain, select, synthesise
from save_odd.engine import CheckMethod, CheckResult, check
from save_odd.engine.robust import RobustResult, robust_check
from save_odd.errors import (
    DependencyNotInstalled,
    NotStochasticError,
    OddSpecError,
    PropertyParseError,
    SaveOddError,
    TraceError,
    UnknownLabelError,
    UnknownStateError,
)
from save_odd.odd import ODD, OutOfOdd, Situation
from save_odd.scg import AugmentedSCG, load_any

__version__ = "0.1.0"

__all__ = [
    "ODD",
    "AugmentedSCG",
    "CheckMethod",
    "CheckResult",
    "DependencyNotInstalled",
    "NotStochasticError",
    "OddSpecError",
    "OutOfOdd",
    "PropertyParseError",
    "RobustResult",
    "SaveOddError",
    "Situation",
    "SynthesisResult",
    "TraceError",
    "UnknownLabelError",
    "UnknownStateError",
    "__version__",
    "check",
    "criticality",
    "explain",
    "load_any",
    "robust_check",
    "select",
    "synthesise",
]
