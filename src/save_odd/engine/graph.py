"""Graph precomputation for unbounded until: the prob0 and prob1 state sets (as PRISM and Storm)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = ["backward_reachable", "prob0", "prob01", "prob1", "transition_graph"]


def transition_graph(
    matrix: NDArray[np.float64] | sp.csr_array | SparsePlusRankOne,
) -> sp.csr_array:
    """Return the 0/1 structure of a transition matrix as a CSR array (edge u→v iff P[u, v] > 0).

    A :class:`~save_odd.scg.lowrank.SparsePlusRankOne` ``S + u v^T`` gets one extra, virtual
    node (the hub, numbered ``n``): ``S``'s edges, ``i → hub`` where ``u_i > 0`` and
    ``hub → j`` where ``v_j > 0``, so ``i`` reaches ``j`` through the hub exactly when
    ``u_i v_j > 0``, with ``nnz(S) + 2 n`` edges instead of ``n^2``. The functions below treat
    nodes past the states' masks as such hubs: always passable, never targets.

    Args:
        matrix: A dense, sparse or rank-one (n, n) transition matrix.

    Returns:
        The structure, with explicit zeros dropped: (n, n), or (n + 1, n + 1) with a hub.

    Example:
        >>> op = SparsePlusRankOne.uniform(np.diag([0.5, 0.0]), [0.25, 0.0], weights=[1, 0])
        >>> transition_graph(op).toarray().astype(int).tolist()
        [[1, 0, 1], [0, 0, 0], [1, 0, 0]]
    """
    if isinstance(matrix, SparsePlusRankOne):
        n = matrix.shape[0]
        structure = sp.coo_array(matrix.sparse)
        into = np.flatnonzero(matrix.spread > 0.0)
        out = np.flatnonzero(matrix.weights > 0.0)
        if out.size == 0:
            into = into[:0]  # u_i v_j is zero everywhere: the hub leads nowhere
        rows = np.concatenate([structure.row, into, np.full(out.size, n)])
        cols = np.concatenate([structure.col, np.full(into.size, n), out])
        hub = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n + 1, n + 1))
        hub.sum_duplicates()
        hub.data[:] = 1.0
        return hub
    graph = sp.csr_array(matrix, dtype=np.float64, copy=True)
    graph.eliminate_zeros()
    graph.data[:] = 1.0
    return graph


def backward_reachable(
    graph: sp.csr_array, targets: NDArray[np.bool_], through: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """States that reach ``targets`` along a path whose other states all lie in ``through``.

    One breadth-first search from a virtual source joined to every target, over the reversed
    edges that leave ``through`` states: O(states + transitions). Graph nodes beyond the
    masks' length are hubs (see :func:`transition_graph`): passable, never targets, and not
    part of the answer.

    Args:
        graph: The transition structure (see :func:`transition_graph`).
        targets: Where paths end.
        through: Which states a path may pass before reaching a target.

    Returns:
        The boolean set, including the targets themselves.

    Example:
        >>> g = transition_graph(np.array([[0.5, 0.5, 0], [0, 0, 1.0], [0, 0, 1.0]]))
        >>> backward_reachable(g, np.array([False, False, True]), np.ones(3, bool)).tolist()
        [True, True, True]
    """
    targets = np.asarray(targets, dtype=bool)
    n = targets.shape[0]
    nodes = graph.shape[0]  # n, or n plus hubs
    if not targets.any():
        return targets.copy()
    hubs = nodes - n
    # Reversed edges v -> u for u -> v with u allowed (and not already a target).
    allowed = np.concatenate([np.asarray(through, dtype=bool) & ~targets, np.ones(hubs, bool)])
    coo = graph.tocoo()
    keep = allowed[coo.row]
    rows = np.concatenate([coo.col[keep], np.full(int(targets.sum()), nodes)])
    cols = np.concatenate([coo.row[keep], np.flatnonzero(targets)])
    reverse = sp.csr_array(
        (np.ones(rows.shape[0]), (rows, cols)), shape=(nodes + 1, nodes + 1), dtype=np.float64
    )
    # csgraph pulls in scipy's linear algebra (a slow import): the first unbounded property loads it
    from scipy.sparse.csgraph import breadth_first_order

    order = breadth_first_order(reverse, nodes, directed=True, return_predecessors=False)
    reached = np.zeros(nodes + 1, dtype=bool)
    reached[np.asarray(order)] = True
    return reached[:n]


def prob0(
    graph: sp.csr_array, left: NDArray[np.bool_], right: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """States where ``P(left U right) = 0``: those that cannot reach ``right`` through ``left``.

    Args:
        graph: The transition structure.
        left: The states satisfying φ1.
        right: The states satisfying φ2.

    Returns:
        The boolean set.
    """
    return ~backward_reachable(graph, right, left)


def prob1(
    graph: sp.csr_array,
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    zero: NDArray[np.bool_] | None = None,
) -> NDArray[np.bool_]:
    """States where ``P(left U right) = 1``.

    A state has probability below one exactly when it can reach a prob0 state through
    ``left & ~right`` states; prob1 is the rest.

    Args:
        graph: The transition structure.
        left: The states satisfying φ1.
        right: The states satisfying φ2.
        zero: The prob0 set, if already computed.

    Returns:
        The boolean set.
    """
    zero = prob0(graph, left, right) if zero is None else zero
    return ~backward_reachable(graph, zero, np.asarray(left, dtype=bool) & ~right)


def prob01(
    graph: sp.csr_array, left: NDArray[np.bool_], right: NDArray[np.bool_]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Both precomputations at once.

    Args:
        graph: The transition structure.
        left: The states satisfying φ1.
        right: The states satisfying φ2.

    Returns:
        ``(prob0, prob1)`` boolean sets.

    Example:
        >>> g = transition_graph(np.array([[0.5, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]]))
        >>> z, o = prob01(g, np.ones(3, bool), np.array([False, True, False]))
        >>> z.tolist(), o.tolist()
        ([False, False, True], [True, True, False])
    """
    zero = prob0(graph, left, right)
    return zero, prob1(graph, left, right, zero)
