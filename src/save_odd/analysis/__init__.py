"""SAVE's analysis: criticality, synthesis by sinking, controller selection, explanations."""

from __future__ import annotations

from save_odd.analysis.criticality import (
    AGGREGATIONS,
    Aggregation,
    aggregate,
    criticality,
    most_critical,
    violation_degrees,
)
from save_odd.analysis.data_needed import DataNeeded, data_needed
from save_odd.analysis.explain import Explanation, explain
from save_odd.analysis.selection import (
    EFFICIENCY_MARGIN,
    RISK_MARGIN,
    Candidate,
    Selection,
    escape_property,
    most_cautious,
    risk,
    select,
    select_robust,
)
from save_odd.analysis.synthesis import Iteration, SynthesisResult, synthesise

__all__ = [
    "AGGREGATIONS",
    "EFFICIENCY_MARGIN",
    "RISK_MARGIN",
    "Aggregation",
    "Candidate",
    "DataNeeded",
    "Explanation",
    "Iteration",
    "Selection",
    "SynthesisResult",
    "aggregate",
    "criticality",
    "data_needed",
    "escape_property",
    "explain",
    "most_cautious",
    "most_critical",
    "risk",
    "select",
    "select_robust",
    "synthesise",
    "violation_degrees",
]
