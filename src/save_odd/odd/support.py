"""Which situations can follow which in one step, as the ODD's spec says (a sparse pattern)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from save_odd.io.memory import require_memory
from save_odd.lazy import scipy_sparse as sp

if TYPE_CHECKING:
    from save_odd.odd.spec import AttributeSpec, OddSpec


__all__ = ["attribute_moves", "possible_transitions", "valid_grid"]

_BYTES_PER_ENTRY = 13
"""A boolean CSR entry: one byte of data and an int64 column (the index arrays dominate)."""


def attribute_moves(attribute: AttributeSpec) -> sp.csr_array:
    """The value changes of one attribute possible in one step, staying excluded.

    Args:
        attribute: The attribute: ``ordered`` (to a neighbour), ``transitions`` (the pairs
            listed) or neither (to any other value).

    Returns:
        (values x values) int8 CSR with a 1 for each possible change ``from -> to``.

    Example:
        >>> from save_odd.odd.spec import AttributeSpec
        >>> a = AttributeSpec(name="sea", values=("calm", "rough", "high"), ordered=True)
        >>> attribute_moves(a).toarray().tolist()
        [[0, 1, 0], [1, 0, 1], [0, 1, 0]]
    """
    n = len(attribute.values)
    if attribute.transitions is not None:
        pos = {v: i for i, v in enumerate(attribute.values)}
        rows = np.array([pos[a] for a, _ in attribute.transitions], dtype=np.int64)
        cols = np.array([pos[b] for _, b in attribute.transitions], dtype=np.int64)
    elif attribute.ordered:
        left = np.arange(1, n, dtype=np.int64)
        rows = np.concatenate([left, left - 1])
        cols = np.concatenate([left - 1, left])
    else:
        full = np.ones((n, n), dtype=bool) & ~np.eye(n, dtype=bool)
        rows, cols = (x.astype(np.int64) for x in np.nonzero(full))
    out = sp.csr_array((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n, n))
    out.sort_indices()
    return out


def valid_grid(spec: OddSpec) -> np.ndarray:
    """Which cells of the full grid (row-major, last attribute fastest) are situations."""
    shape = tuple(len(a.values) for a in spec.attributes)
    excluded = np.zeros(shape, dtype=bool)
    names = [a.name for a in spec.attributes]
    for entry in spec.exclude:
        where = tuple(
            spec.attributes[k].values.index(entry[name]) if name in entry else slice(None)
            for k, name in enumerate(names)
        )
        excluded[where] = True
    return np.asarray(~excluded.ravel())


def possible_transitions(spec: OddSpec) -> sp.csr_array:
    """Situation ``i -> j`` is possible when each attribute's change is and few enough change.

    Every situation may stay where it is. The pattern is built as sums of Kronecker products of
    the attributes' move matrices (one per number of changes up to ``max_changes``), so the work
    and memory are those of the possible transitions themselves, never situations squared; its
    size is checked against the memory available first.

    Args:
        spec: The ODD specification.

    Returns:
        (situations x situations) boolean CSR, situations in grid order.

    Raises:
        LimitError: The pattern would not fit in the memory available.
    """
    attrs = spec.attributes
    sizes = [len(a.values) for a in attrs]
    moves = [attribute_moves(a) for a in attrs]
    limit = len(attrs) if spec.max_changes is None else min(spec.max_changes, len(attrs))
    # entries[j]: cells reachable with exactly j changes among the attributes so far (counts).
    entries = [1] + [0] * limit
    for size, move in zip(sizes, moves, strict=True):
        entries = [
            entries[j] * size + (entries[j - 1] * move.nnz if j else 0) for j in range(limit + 1)
        ]
    total = sum(entries)
    require_memory(
        f"the possible transitions of ODD {spec.name!r} ({total:,} pairs of grid cells)",
        total * _BYTES_PER_ENTRY,
    )
    terms: list[sp.csr_array | None] = [sp.csr_array(np.ones((1, 1), dtype=np.int8))]
    terms += [None] * limit
    for size, move in zip(sizes, moves, strict=True):
        eye = sp.identity(size, dtype=np.int8, format="csr")
        new: list[sp.csr_array | None] = []
        for j in range(limit + 1):
            parts = []
            if terms[j] is not None:
                parts.append(sp.kron(terms[j], eye, format="csr"))
            if j and terms[j - 1] is not None and move.nnz:
                parts.append(sp.kron(terms[j - 1], move, format="csr"))
            new.append(sp.csr_array(sum(parts[1:], parts[0])) if parts else None)
        terms = new
    present = [t for t in terms if t is not None]
    full = sp.csr_array(sum(present[1:], present[0]), dtype=bool)
    valid = valid_grid(spec)
    if not valid.all():
        keep = np.flatnonzero(valid)
        full = sp.csr_array(full[keep][:, keep])
    full.sort_indices()
    return full
