"""SAVE's analysis: criticality scores, synthesis by sinking situations, controller selection."""

from __future__ import annotations

from save_odd.analysis.criticality import (
    AGGREGATIONS,
    Aggregation,
    aggregate,
    criticality,
    most_critical,
    violation_degrees,
)
from save_odd.analysis.selection import Candidate, Selection, escape_property, select
from save_odd.analysis.synthesis import Iteration, SynthesisResult, synthesise

__all__ = [
    "AGGREGATIONS",
    "Aggregation",
    "Candidate",
    "Iteration",
    "Selection",
    "SynthesisResult",
    "aggregate",
    "criticality",
    "escape_property",
    "most_critical",
    "select",
    "synthesise",
    "violation_degrees",
]
