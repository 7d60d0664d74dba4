"""Export an augmented SCG as a plain PRISM DTMC (one step per transition) and its properties."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.engine.explicit import explicit_matrix, require_explicit
from save_odd.errors import OptionError, UnknownStateError
from save_odd.pctl.ast import (
    BoundOp,
    Next,
    Property,
    StateFormula,
    labels_in,
    write_state,
)
from save_odd.pctl.evaluate import until_form
from save_odd.scg.labels import label_identifiers

__all__ = [
    "FILTER_OPS",
    "INITIAL_CONSTANT",
    "export_prism",
    "label_identifiers",
    "prism_model",
    "prism_properties",
    "prism_property",
]

INITIAL_CONSTANT = "init_situation"
"""The model constant holding the initial state's index (a situation's position)."""
FILTER_OPS = {"prism": "printall", "storm": "values"}
"""The filter that asks each tool for every situation's value: PRISM prints them all, Storm
returns them all (PRISM has no ``values``, Storm no ``printall``)."""
_FLIP: dict[BoundOp, BoundOp] = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}


def _ranges(indices: np.ndarray[Any, Any]) -> str:
    if indices.size == 0:
        return "false"
    breaks = np.flatnonzero(np.diff(indices) != 1)
    starts = np.concatenate([indices[:1], indices[breaks + 1]])
    ends = np.concatenate([indices[breaks], indices[-1:]])
    parts = [
        f"s={a}" if a == b else f"(s>={a} & s<={b})"
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True)
    ]
    return " | ".join(parts)


def prism_model(
    scg: Any, *, initial: str | None = None, labels: Sequence[str] | None = None
) -> str:
    """The SCG as a PRISM DTMC: one module, variable ``s``, one command per state.

    Situations are ``s=0..N-1`` in model order, failures follow; each command's update is that
    state's row, so every transition is one step. Every situation is an initial state (an
    ``init s<=N-1 endinit`` block), so PRISM and Storm build the whole model and one run gives
    every situation's value; with ``initial`` the one initial state is instead the constant
    :data:`INITIAL_CONSTANT`, that situation's position.

    Args:
        scg: The augmented SCG.
        initial: One initial situation id (default: every situation is initial).
        labels: Label names to export (default: every label of the model).

    Returns:
        The model text.

    Raises:
        UnknownStateError: ``initial`` is not a situation.
        LimitError: The model has more transitions than an explicit file takes
            (:data:`~save_odd.engine.explicit.MAX_EXPLICIT_TRANSITIONS`).
    """
    states = tuple(scg.states)
    situations = tuple(scg.situations)
    start: int | None = None
    if initial is not None:
        if initial not in situations:
            raise UnknownStateError(f"initial situation {initial!r} is not a situation")
        start = situations.index(initial)
    n = len(states)
    k = len(situations)
    if start is None:
        head = ["// every situation is an initial state (the init block below)", ""]
        declaration = f"  s : [0..{n - 1}];"
    else:
        head = [f"const int {INITIAL_CONSTANT} = {start}; // {situations[start]}", ""]
        declaration = f"  s : [0..{n - 1}] init {INITIAL_CONSTANT};"
    csr = explicit_matrix(scg.matrix, "PRISM export")
    lines = [
        "// SAVE-ODD augmented SCG as a plain DTMC: one step per transition.",
        f"// s=0..{len(situations) - 1}: situations {situations[0]}..{situations[-1]}"
        if situations
        else "// no situations",
        f"// s={len(situations)}..{n - 1}: failures {', '.join(scg.failures)} (absorbing)",
        "dtmc",
        "",
        *head,
        "module scg",
        declaration,
        "",
    ]
    for i in range(n):
        lo, hi = csr.indptr[i], csr.indptr[i + 1]
        cols, vals = csr.indices[lo:hi], csr.data[lo:hi]
        keep = vals != 0.0
        updates = " + ".join(
            f"{float(v)!r}:(s'={int(c)})" for c, v in zip(cols[keep], vals[keep], strict=True)
        )
        updates = updates or f"1.0:(s'={i})"
        lines.append(f"  [] s={i} -> {updates}; // {states[i]}")
    lines += ["endmodule", ""]
    if start is None:
        lines += [f"init s<={k - 1} endinit", ""]
    names = list(scg.labels) if labels is None else list(labels)
    idents = label_identifiers(names)
    for name in names:
        mask = np.asarray(scg.label(name), dtype=bool)
        comment = "" if idents[name] == name else f" // {name}"
        lines.append(f'label "{idents[name]}" = {_ranges(np.flatnonzero(mask))};{comment}')
    return "\n".join(lines) + "\n"


def _state(formula: StateFormula, idents: Mapping[str, str]) -> str:
    return write_state(formula, lambda name: f'"{idents[name]}"', parenthesise=True)


def prism_property(
    prop: Property, idents: Mapping[str, str], name: str = "", *, every: str | None = None
) -> str:
    """One property in syntax both PRISM and Storm accept, ended by ``;``.

    ``F<=k`` is written as is; ``G φ`` (which Storm's parser lacks) becomes ``F !φ`` with the bound
    flipped (``P>=b [G φ]`` ≡ ``P<=1-b [F !φ]``); a ``P=? [G φ]`` query is written as
    ``P=? [F !φ]`` and named ``<name>_complement``: its value is 1 minus the one asked for.

    Args:
        prop: The property.
        idents: Label name → exported identifier.
        name: Optional property name (written as ``"name": ...``).
        every: ``"prism"`` or ``"storm"``: ask that tool for the value of every situation in
            one run (``filter(printall|values, ..., "situation")``); None: the initial state's.

    Returns:
        The property text, followed by a ``//`` comment with the original where rewritten.

    Example:
        >>> from save_odd.pctl import parse_property
        >>> prism_property(parse_property('P>=0.96 [ G<=50 !"f1" ]'), {"f1": "f1"})
        'P<=0.04 [ F<=50 "f1" ]; // rewritten from P>=0.96 [ G<=50 !"f1" ]'
    """
    path = prop.path
    op, level, note = prop.op, prop.bound, ""
    if isinstance(path, Next):
        body = f"X {_state(path.arg, idents)}"
    else:
        form = until_form(path)  # G φ is 1 - P(F !φ)
        bound = "" if form.bound is None else f"<={form.bound}"
        right = _state(form.right, idents)
        if form.left is None:
            body = f"F{bound} {right}"
        else:
            body = f"({_state(form.left, idents)}) U{bound} ({right})"
        if form.complement:
            note = f" // rewritten from {prop}"
            if op is not None and level is not None:
                op, level = _FLIP[op], float(f"{1.0 - level:.15g}")
            else:
                name = f"{name or 'value'}_complement"
                note = f" // value = 1 - this, rewritten from {prop}"
    head = "P=?" if op is None else f"P{op}{level!r}"
    label = f'"{name}": ' if name else ""
    text = f"{head} [ {body} ]"
    if every is not None:
        situation = idents.get("situation", "situation")
        text = f'filter({FILTER_OPS[every]}, {text}, "{situation}")'
    return f"{label}{text};{note}"


def prism_properties(
    properties: Sequence[Property], idents: Mapping[str, str], *, every: str | None = None
) -> str:
    """A properties file for the exported model: ``"p1": ...;`` one per line.

    Args:
        properties: The properties.
        idents: Label name → exported identifier (see :func:`label_identifiers`).
        every: ``"prism"`` or ``"storm"``: each property asks that tool for every situation's
            value (:func:`prism_property`); None: plain properties both tools read.

    Returns:
        The file text (Storm needs the ``;`` terminators).
    """
    lines = ["// SAVE-ODD properties: one step of the model is one situation transition."]
    if every is not None:
        lines.append(f"// every situation's value in one {every.upper()} run (filter)")
    lines += [prism_property(p, idents, f"p{j + 1}", every=every) for j, p in enumerate(properties)]
    return "\n".join(lines) + "\n"


def export_prism(
    scg: Any,
    model_path: str | Path | None,
    properties: Sequence[Property] = (),
    props_path: str | Path | None = None,
    *,
    initial: str | None = None,
    every: str | None = "prism",
) -> dict[str, str]:
    """Write the model (and properties) for PRISM or Storm.

    Args:
        scg: The augmented SCG.
        model_path: Where to write the ``.pm`` model (None: do not write it).
        properties: The properties to write.
        props_path: Where to write the ``.pctl`` properties (None: do not write them).
        initial: One initial situation id (default: every situation is initial).
        every: Whose filter asks for every situation's value (``"prism"``, ``"storm"``), or
            None for plain properties (the initial state's value; with ``initial``).

    Returns:
        Label name → identifier used in the files.

    Raises:
        UnknownLabelError: A property names a label the model lacks.
        LimitError: The model has more transitions than an explicit file takes (refused
            before any file is written).
    """
    if model_path is not None:
        require_explicit(scg.matrix, "PRISM export")
    if every is not None and every not in FILTER_OPS:
        raise OptionError(f"every must be one of {', '.join(FILTER_OPS)}; got {every!r}")
    names = list(scg.labels)
    for prop in properties:
        for name in sorted(labels_in(prop)):
            scg.label(name)
            if name not in names:
                names.append(name)
    idents = label_identifiers(names)
    if model_path is not None:
        Path(model_path).write_text(prism_model(scg, initial=initial, labels=names))
    if props_path is not None:
        Path(props_path).write_text(prism_properties(properties, idents, every=every))
    return idents
