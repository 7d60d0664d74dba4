"""The most probable paths to a target: a best-first search in memory linear in its budget."""

from __future__ import annotations

import heapq
import math
from array import array
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.graph import backward_reachable, transition_graph
from save_odd.lazy import issparse
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = ["MAX_EXPANSIONS", "SUCCESSOR_CACHE", "PathSearch", "search_paths"]

MAX_EXPANSIONS = 200_000
"""Prefixes the best-first path search extends at most (it stops early beyond this).

The search keeps at most two prefixes per prefix it takes off its heap, each a state and a
link to its parent (a few dozen bytes), so this also bounds its memory (tens of MB).
"""
SUCCESSOR_CACHE = 2**22
"""Successors kept sorted at most (over all the states expanded): the cache is then cleared."""


@dataclass(frozen=True)
class PathSearch:
    """What the path search found.

    Attributes:
        paths: ``(path, probability)`` pairs (state indices), most probable first.
        expansions: The prefixes it extended.
        complete: False when it stopped at its budget (``max_expansions``) before finding the
            paths asked for: more paths may exist, and some may be more probable than none.
    """

    paths: tuple[tuple[tuple[int, ...], float], ...]
    expansions: int
    complete: bool


class _Successors:
    """Each state's successors in the order of decreasing probability (ties by state).

    Sparse rows (CSR, a rank-one model's sparse part) are sorted all at once per mask;
    dense rows one state at a time (kept up to :data:`SUCCESSOR_CACHE` entries). A rank-one
    row ``S_i + u_i v`` is merged lazily: its sparse part sorted, and the other columns in
    the one global order of ``v``, so a row of ``n`` entries costs only the successors taken.
    """

    def __init__(self, matrix: Any, masks: list[NDArray[np.bool_]]) -> None:
        self.matrix = matrix
        self.masks = masks
        self.cache: dict[tuple[int, int], tuple[NDArray[np.intp], NDArray[np.float64]]] = {}
        self.cached = 0
        self.rank_one = isinstance(matrix, SparsePlusRankOne)
        self.sorted: dict[int, tuple[Any, Any, Any]] = {}
        self.csr = matrix.sparse if self.rank_one else (matrix if issparse(matrix) else None)
        if self.rank_one:
            weights = matrix.weights
            order = np.lexsort((np.arange(weights.size), -weights))
            order = order[weights[order] > 0.0]
            self.by_weight = [order[mask[order]] for mask in masks]
            self.spread = matrix.spread
            self.weights = weights
            self.indptr = matrix.sparse.indptr
            self.indices = matrix.sparse.indices

    def _sorted_sparse(self, which: int) -> tuple[Any, Any, Any]:
        """``(indptr, cols, probs)``: every sparse row's allowed entries, sorted, at once."""
        got = self.sorted.get(which)
        if got is not None:
            return got
        csr, mask = self.csr, self.masks[which]
        assert csr is not None
        n = csr.shape[0]
        rows = np.repeat(np.arange(n), np.diff(csr.indptr))
        cols = np.asarray(csr.indices, dtype=np.intp)
        probs = np.asarray(csr.data, dtype=np.float64)
        if self.rank_one:
            probs = self.spread[rows] * self.weights[cols] + probs
        keep = (probs > 0.0) & mask[cols]
        rows, cols, probs = rows[keep], cols[keep], probs[keep]
        order = np.lexsort((cols, -probs, rows))
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        got = (indptr, cols[order], probs[order])
        self.sorted[which] = got
        return got

    def _dense_row(self, state: int, which: int) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        """A dense row's allowed successors, sorted (cached)."""
        key = (state, which)
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        row = np.asarray(self.matrix[state], dtype=np.float64)
        cols = np.flatnonzero((row > 0.0) & self.masks[which])
        probs = row[cols]
        order = np.lexsort((cols, -probs))
        hit = (cols[order], probs[order])
        if self.cached + cols.size > SUCCESSOR_CACHE:
            self.cache.clear()
            self.cached = 0
        self.cache[key] = hit
        self.cached += int(cols.size)
        return hit

    def at(self, state: int, which: int, a: int, b: int) -> tuple[int, float, int, int] | None:
        """The successor at cursor ``(a, b)``: ``(column, probability, next a, next b)``.

        ``a`` indexes the sorted explicit successors, ``b`` the global order of the rank-one
        part (which skips the explicit columns); without a rank-one part ``b`` stays 0.
        """
        if self.csr is None:
            cols, probs = self._dense_row(state, which)
            if a >= cols.size:
                return None
            return int(cols[a]), float(probs[a]), a + 1, b
        indptr, cols, probs = self._sorted_sparse(which)
        at = int(indptr[state]) + a
        first = at < int(indptr[state + 1])
        if not self.rank_one or self.spread[state] <= 0.0:
            return (int(cols[at]), float(probs[at]), a + 1, b) if first else None
        glob = self.by_weight[which]
        lo, hi = int(self.indptr[state]), int(self.indptr[state + 1])
        explicit = self.indices[lo:hi]
        while b < glob.size:  # skip the columns the sparse part holds
            col = int(glob[b])
            k = int(explicit.searchsorted(col))
            if k < explicit.size and int(explicit[k]) == col:
                b += 1
                continue
            break
        if b >= glob.size:
            return (int(cols[at]), float(probs[at]), a + 1, b) if first else None
        col = int(glob[b])
        low = float(self.spread[state] * self.weights[col])
        if first:
            top, p = int(cols[at]), float(probs[at])
            if p > low or (p == low and top < col):
                return top, p, a + 1, b
        return col, low, a, b + 1


class _PrefixTree:
    """The prefixes of :func:`search_paths`, in flat integer arrays (no object per prefix).

    Each is a state, its parent's node, its depth and the cursor of its next sibling.
    """

    def __init__(self, succ: _Successors, steps: int | None, exact_steps: bool) -> None:
        self.succ, self.steps, self.exact_steps = succ, steps, exact_steps
        self.states = array("q")
        self.parents = array("q")
        self.depths = array("q")
        self.cursors_a = array("q")
        self.cursors_b = array("q")

    def add(self, state: int, parent: int, a: int, b: int) -> int:
        """A new prefix: ``parent``'s path then ``state``; its sibling at cursor ``(a, b)``."""
        self.states.append(state)
        self.parents.append(parent)
        self.depths.append(self.depths[parent] + 1 if parent >= 0 else 0)
        self.cursors_a.append(a)
        self.cursors_b.append(b)
        return len(self.states) - 1

    def mask_for(self, depth: int) -> int | None:
        """Which successors a prefix of ``depth`` transitions may end in (None: none)."""
        steps = self.steps
        if self.exact_steps:
            assert steps is not None
            return 1 if depth == steps else (2 if depth < steps else None)
        if steps is None or depth < steps:
            return 0
        return 1 if depth == steps else None

    def path_of(self, node: int) -> tuple[int, ...]:
        """The states of the prefix ``node``, from the source."""
        out = []
        while node >= 0:
            out.append(self.states[node])
            node = self.parents[node]
        return tuple(reversed(out))

    def child(self, parent: int, a: int, b: int) -> tuple[int, float] | None:
        """The node of ``parent``'s successor at cursor ``(a, b)`` and its step's probability."""
        which = self.mask_for(self.depths[parent] + 1)
        if which is None:
            return None
        found = self.succ.at(self.states[parent], which, a, b)
        if found is None:
            return None
        col, prob, next_a, next_b = found
        return self.add(col, parent, next_a, next_b), prob


class _Prefix:
    """A heap entry's node, ordered by its path when two costs tie."""

    __slots__ = ("node", "tree")

    def __init__(self, tree: _PrefixTree, node: int) -> None:
        self.tree, self.node = tree, node

    def __lt__(self, other: _Prefix) -> bool:
        return self.tree.path_of(self.node) < self.tree.path_of(other.node)


def search_paths(
    matrix: Any,
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    source: int,
    count: int = 5,
    *,
    exact_steps: bool = False,
    max_expansions: int = MAX_EXPANSIONS,
) -> PathSearch:
    """The ``count`` most probable paths from ``source`` that reach ``right`` through ``left``.

    Best-first search on ``-log p`` (a path ends at its first ``right`` state; it passes
    only through states that can still reach ``right``). Extending a prefix never raises its
    probability, so the paths come out in order of decreasing probability (ties by path
    order). Each prefix taken off the heap puts back at most two (its most probable extension
    and its next sibling), so heap and prefix tree grow with the prefixes taken, never with
    out-degrees. The search stops after ``max_expansions`` extensions and says so
    (:attr:`PathSearch.complete`).

    Args:
        matrix: (n, n) transition matrix: dense, CSR or
            :class:`~save_odd.scg.lowrank.SparsePlusRankOne` (never densified).
        left: (n,) states a path may pass through.
        right: (n,) target states.
        steps: At most this many transitions (None: any number).
        source: The initial state.
        count: How many paths.
        exact_steps: Paths have exactly ``steps`` transitions and the start is never a target
            (``X``).
        max_expansions: The search's budget.

    Returns:
        The :class:`PathSearch`.

    Example:
        >>> P = np.array([[0.5, 0.3, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> found = search_paths(P, np.ones(3, bool), np.array([False, False, True]), None, 0, 2)
        >>> [(path, round(p, 12)) for path, p in found.paths]
        [((0, 2), 0.2), ((0, 0, 2), 0.1)]
    """
    if count <= 0:
        return PathSearch((), 0, True)
    right = np.asarray(right, dtype=bool)
    through = np.asarray(left, dtype=bool) & ~right
    passable = through & backward_reachable(transition_graph(matrix), right, through)
    # Successors worth a push, by the depth they would have: 0 ends or passes, 1 only ends,
    # 2 only passes (X before its last step).
    tree = _PrefixTree(_Successors(matrix, [right | passable, right, passable]), steps, exact_steps)
    tree.add(source, -1, 0, 0)
    costs: list[float] = [0.0]
    heap: list[tuple[float, _Prefix]] = [(0.0, _Prefix(tree, 0))]
    found: list[tuple[tuple[int, ...], float]] = []
    expansions = 0
    while heap and len(found) < count and expansions < max_expansions:
        cost, entry = heapq.heappop(heap)
        node = entry.node
        parent = tree.parents[node]
        if parent >= 0:  # the next sibling takes this one's place
            sibling = tree.child(parent, tree.cursors_a[node], tree.cursors_b[node])
            if sibling is not None:
                costs.append(costs[parent] - math.log(sibling[1]))
                heapq.heappush(heap, (costs[-1], _Prefix(tree, sibling[0])))
        state, depth = tree.states[node], tree.depths[node]
        is_end = bool(right[state]) and (depth == steps if exact_steps else True)
        if is_end and not (exact_steps and depth == 0):
            found.append((tree.path_of(node), math.exp(-cost)))
            continue
        if steps is not None and depth >= steps:
            continue
        if not passable[state] and (depth > 0 or not exact_steps):
            continue
        expansions += 1
        first = tree.child(node, 0, 0)
        if first is not None:
            costs.append(cost - math.log(first[1]))
            heapq.heappush(heap, (costs[-1], _Prefix(tree, first[0])))
    complete = len(found) >= count or not heap
    return PathSearch(tuple(found), expansions, complete)
