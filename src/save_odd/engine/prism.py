"""Export an augmented SCG as a plain PRISM DTMC (one step per transition) and its properties."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.engine.explicit import explicit_matrix, require_explicit
from save_odd.errors import UnknownStateError
from save_odd.pctl.ast import (
    BoundOp,
    Next,
    Property,
    StateFormula,
    labels_in,
    write_state,
)
from save_odd.pctl.evaluate import until_form

__all__ = [
    "INITIAL_CONSTANT",
    "export_prism",
    "label_identifiers",
    "prism_model",
    "prism_properties",
    "prism_property",
]

INITIAL_CONSTANT = "init_situation"
"""The model constant holding the initial state's index (a situation's position)."""
_FLIP: dict[BoundOp, BoundOp] = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}


def label_identifiers(names: Iterable[str]) -> dict[str, str]:
    """Map label names to PRISM-safe identifiers (``ttc=short`` → ``ttc_short``), kept unique.

    Args:
        names: Our label names.

    Returns:
        Name → identifier, in the given order.

    Example:
        >>> label_identifiers(["f1", "ttc=short", "ttc_short"])
        {'f1': 'f1', 'ttc=short': 'ttc_short', 'ttc_short': 'ttc_short_2'}
    """
    out: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "label"
        if ident[0].isdigit():
            ident = "l_" + ident
        if ident in ("init", "deadlock"):
            ident += "_label"
        base, count = ident, 1
        while ident in used:
            count += 1
            ident = f"{base}_{count}"
        used.add(ident)
        out[name] = ident
    return out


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
    state's row, so every transition is one step. The initial state is the constant
    :data:`INITIAL_CONSTANT` (the first situation unless ``initial`` names another).

    Args:
        scg: The augmented SCG.
        initial: The initial situation id (default: the first situation).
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
    start = 0
    if initial is not None:
        if initial not in situations:
            raise UnknownStateError(f"initial situation {initial!r} is not a situation")
        start = situations.index(initial)
    n = len(states)
    csr = explicit_matrix(scg.matrix, "PRISM export")
    lines = [
        "// SAVE-ODD augmented SCG as a plain DTMC: one step per transition.",
        f"// s=0..{len(situations) - 1}: situations {situations[0]}..{situations[-1]}"
        if situations
        else "// no situations",
        f"// s={len(situations)}..{n - 1}: failures {', '.join(scg.failures)} (absorbing)",
        "dtmc",
        "",
        f"const int {INITIAL_CONSTANT} = {start}; // {situations[start] if situations else ''}",
        "",
        "module scg",
        f"  s : [0..{n - 1}] init {INITIAL_CONSTANT};",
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
    names = list(scg.labels) if labels is None else list(labels)
    idents = label_identifiers(names)
    for name in names:
        mask = np.asarray(scg.label(name), dtype=bool)
        comment = "" if idents[name] == name else f" // {name}"
        lines.append(f'label "{idents[name]}" = {_ranges(np.flatnonzero(mask))};{comment}')
    return "\n".join(lines) + "\n"


def _state(formula: StateFormula, idents: Mapping[str, str]) -> str:
    return write_state(formula, lambda name: f'"{idents[name]}"', parenthesise=True)


def prism_property(prop: Property, idents: Mapping[str, str], name: str = "") -> str:
    """One property in syntax both PRISM and Storm accept, ended by ``;``.

    ``F<=k`` is written as is; ``G φ`` (which Storm's parser lacks) becomes ``F !φ`` with the bound
    flipped (``P>=b [G φ]`` ≡ ``P<=1-b [F !φ]``); a ``P=? [G φ]`` query is written as
    ``P=? [F !φ]`` and named ``<name>_complement``: its value is 1 minus the one asked for.

    Args:
        prop: The property.
        idents: Label name → exported identifier.
        name: Optional property name (written as ``"name": ...``).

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
    return f"{label}{head} [ {body} ];{note}"


def prism_properties(properties: Sequence[Property], idents: Mapping[str, str]) -> str:
    """A properties file for the exported model: ``"p1": ...;`` one per line.

    Args:
        properties: The properties.
        idents: Label name → exported identifier (see :func:`label_identifiers`).

    Returns:
        The file text (PRISM and Storm read it; Storm needs the ``;`` terminators).
    """
    lines = ["// SAVE-ODD properties: one step of the model is one situation transition."]
    lines += [prism_property(p, idents, f"p{j + 1}") for j, p in enumerate(properties)]
    return "\n".join(lines) + "\n"


def export_prism(
    scg: Any,
    model_path: str | Path | None,
    properties: Sequence[Property] = (),
    props_path: str | Path | None = None,
    *,
    initial: str | None = None,
) -> dict[str, str]:
    """Write the model (and properties) for PRISM or Storm.

    Args:
        scg: The augmented SCG.
        model_path: Where to write the ``.pm`` model (None: do not write it).
        properties: The properties to write.
        props_path: Where to write the ``.pctl`` properties (None: do not write them).
        initial: The initial situation id (default: the first situation).

    Returns:
        Label name → identifier used in the files.

    Raises:
        UnknownLabelError: A property names a label the model lacks.
        LimitError: The model has more transitions than an explicit file takes (refused
            before any file is written).
    """
    if model_path is not None:
        require_explicit(scg.matrix, "PRISM export")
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
        Path(props_path).write_text(prism_properties(properties, idents))
    return idents
