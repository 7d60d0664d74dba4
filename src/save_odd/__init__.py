"""SAVE-ODD: situation-aware verification and control synthesis for ODD-resilient systems.

The public names load on first use (PEP 562), so ``import save_odd`` and ``save-odd --help``
stay fast: numpy and scipy load with the first model, pandas with the first trace file.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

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
from save_odd.lazy import lazy_exports

if TYPE_CHECKING:
    from save_odd.analysis import SynthesisResult, criticality, explain, select, synthesise
    from save_odd.engine import CheckMethod, CheckResult, check
    from save_odd.engine.robust import RobustResult, robust_check
    from save_odd.odd import ODD, OutOfOdd, Situation
    from save_odd.scg import AugmentedSCG, load_any

__version__ = "0.1.0"

_LAZY = {
    "ODD": "save_odd.odd",
    "AugmentedSCG": "save_odd.scg",
    "CheckMethod": "save_odd.engine",
    "CheckResult": "save_odd.engine",
    "OutOfOdd": "save_odd.odd",
    "RobustResult": "save_odd.engine.robust",
    "Situation": "save_odd.odd",
    "SynthesisResult": "save_odd.analysis",
    "check": "save_odd.engine",
    "criticality": "save_odd.analysis",
    "explain": "save_odd.analysis",
    "load_any": "save_odd.scg",
    "robust_check": "save_odd.engine.robust",
    "select": "save_odd.analysis",
    "synthesise": "save_odd.analysis",
}
"""Public name -> the module that defines it, imported when the name is first used."""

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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals(), __all__)
del lazy_exports  # the loader is no name of this package
