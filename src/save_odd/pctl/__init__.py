"""PCTL properties: syntax tree, parser (PRISM/Storm syntax) and state-formula evaluation."""

from __future__ import annotations

from save_odd.pctl.ast import (
    And,
    BoolConst,
    BoundOp,
    Eventually,
    Globally,
    Label,
    Next,
    Not,
    Or,
    PathFormula,
    Property,
    StateFormula,
    Until,
    format_state,
    labels_in,
)
from save_odd.pctl.evaluate import LabelledModel, state_mask
from save_odd.pctl.parser import (
    apply_bounds,
    parse_bound,
    parse_bounds,
    parse_properties,
    parse_property,
    parse_state_formula,
)

__all__ = [
    "And",
    "BoolConst",
    "BoundOp",
    "Eventually",
    "Globally",
    "Label",
    "LabelledModel",
    "Next",
    "Not",
    "Or",
    "PathFormula",
    "Property",
    "StateFormula",
    "Until",
    "apply_bounds",
    "format_state",
    "labels_in",
    "parse_bound",
    "parse_bounds",
    "parse_properties",
    "parse_property",
    "parse_state_formula",
    "state_mask",
]
