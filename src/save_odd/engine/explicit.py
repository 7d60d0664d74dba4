"""Explicit transition lists for the tools that need them (Storm, PRISM): refused above a size."""

from __future__ import annotations

from typing import Any

import numpy as np

from save_odd.engine.budget import require_memory
from save_odd.errors import LimitError
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = [
    "EXPLICIT_BYTES_PER_TRANSITION",
    "MAX_EXPLICIT_TRANSITIONS",
    "explicit_matrix",
    "explicit_transitions",
    "require_explicit",
]

MAX_EXPLICIT_TRANSITIONS = 20_000_000
"""The most transitions a model written out explicitly (Storm's matrix, a PRISM file) may have.

Storm's builder takes a model's transitions from Python in chunks (on the order of a million
a second or two), and a PRISM file spends about 25 characters on each: 2 * 10^7 is of the
order of half a minute and half a gigabyte. The uniform prior over
every state of a 10^4-situation model has 10^8 transitions; the native engine keeps them as
one rank-one term (:class:`~save_odd.scg.lowrank.SparsePlusRankOne`).
"""
EXPLICIT_BYTES_PER_TRANSITION = 32
"""Memory one explicit transition takes while it is handed over (CSR copy plus the tool's own)."""


def explicit_transitions(matrix: Any) -> int:
    """The number of non-zero transitions of a matrix, counted without writing them out.

    Args:
        matrix: An ndarray, a scipy.sparse matrix or a
            :class:`~save_odd.scg.lowrank.SparsePlusRankOne`.

    Returns:
        The count.

    Example:
        >>> op = SparsePlusRankOne.uniform(np.eye(3) * 0.7, [0.1, 0.1, 0.1])
        >>> explicit_transitions(op)
        9
    """
    if isinstance(matrix, SparsePlusRankOne) or issparse(matrix):
        return int(matrix.count_nonzero())
    return int(np.count_nonzero(matrix))


def require_explicit(matrix: Any, what: str, limit: int | None = None) -> int:
    """Refuse, before building anything, a model too big to be written out transition by one.

    Args:
        matrix: The model's transition matrix.
        what: The tool that needs it (``"the storm engine"``, ``"PRISM export"``).
        limit: The most transitions; :data:`MAX_EXPLICIT_TRANSITIONS` when None.

    Returns:
        The number of transitions (within the limit and the memory available).

    Raises:
        LimitError: More transitions than the limit, or than fit in memory (one line that
            names the states, the transitions and the limit).
    """
    cap = MAX_EXPLICIT_TRANSITIONS if limit is None else limit
    n = int(matrix.shape[0])
    count = explicit_transitions(matrix)
    if count > cap:
        raise LimitError(
            f"{what} needs every transition written out: this {n}-state model has {count:,} "
            f"of them, more than the limit of {cap:,} "
            "(save_odd.engine.explicit.MAX_EXPLICIT_TRANSITIONS); the native engine checks it "
            "with the prior kept as one rank-one term"
        )
    require_memory(
        f"{what} on a {n}-state model with {count:,} transitions",
        EXPLICIT_BYTES_PER_TRANSITION * count,
    )
    return count


def explicit_matrix(matrix: Any, what: str, limit: int | None = None) -> sp.csr_array:
    """The matrix as explicit float64 CSR (sorted, no stored zeros), after :func:`require_explicit`.

    Args:
        matrix: The model's transition matrix (ndarray, scipy.sparse or rank-one).
        what: The tool that needs it, for the refusal.
        limit: The most transitions; :data:`MAX_EXPLICIT_TRANSITIONS` when None.

    Returns:
        A new CSR array (the caller's matrix is not touched).

    Raises:
        LimitError: The model is past the limit or the memory available.

    Example:
        >>> op = SparsePlusRankOne.uniform(np.eye(2) * 0.5, [0.25, 0.25])
        >>> explicit_matrix(op, "PRISM export").toarray().tolist()
        [[0.75, 0.25], [0.25, 0.75]]
    """
    require_explicit(matrix, what, limit)
    if isinstance(matrix, SparsePlusRankOne):
        return matrix.tocsr()
    csr = sp.csr_array(matrix, dtype=np.float64, copy=True)
    csr.eliminate_zeros()
    csr.sort_indices()
    return csr
