"""The model-checking engine: native kernels, graph precomputation, Storm adapter, PRISM export."""

from __future__ import annotations

from save_odd.engine.check import (
    CheckableModel,
    CheckResult,
    EngineName,
    PropertyLike,
    check,
    native_state_values,
    normalise_properties,
)
from save_odd.engine.degrees import (
    AGGREGATIONS,
    Aggregation,
    aggregate,
    normalised_degrees,
    violation_degrees,
)
from save_odd.engine.graph import backward_reachable, prob0, prob01, prob1, transition_graph
from save_odd.engine.method import DEFAULT_METHOD, CheckMethod
from save_odd.engine.native import (
    absorbing_states,
    bounded_until,
    next_step,
    prepare_matrix,
    unbounded_until,
)
from save_odd.engine.prism import export_prism, label_identifiers, prism_model, prism_properties

__all__ = [
    "AGGREGATIONS",
    "DEFAULT_METHOD",
    "Aggregation",
    "CheckMethod",
    "CheckResult",
    "CheckableModel",
    "EngineName",
    "PropertyLike",
    "absorbing_states",
    "aggregate",
    "backward_reachable",
    "bounded_until",
    "check",
    "export_prism",
    "label_identifiers",
    "native_state_values",
    "next_step",
    "normalise_properties",
    "normalised_degrees",
    "prepare_matrix",
    "prism_model",
    "prism_properties",
    "prob0",
    "prob01",
    "prob1",
    "transition_graph",
    "unbounded_until",
    "violation_degrees",
]
