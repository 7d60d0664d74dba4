"""Explanations: the most probable paths to the target and the sensitivity to each transition."""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.budget import format_bytes, require_memory, step_allowance, steps_refused
from save_odd.engine.check import PropertyLike, normalise_properties
from save_odd.engine.graph import backward_reachable, prob01, transition_graph
from save_odd.engine.native import unbounded_until
from save_odd.errors import LimitError, OptionError
from save_odd.lazy import issparse, lazy_module
from save_odd.pctl.ast import Next, Property
from save_odd.pctl.evaluate import state_mask, until_masks
from save_odd.scg import AugmentedSCG
from save_odd.scg.lowrank import SparsePlusRankOne

if TYPE_CHECKING:
    import scipy.sparse as sp
else:
    sp = lazy_module("scipy.sparse")

__all__ = [
    "MAX_EXPANSIONS",
    "MAX_ITERATE_BYTES",
    "Explanation",
    "PathShare",
    "Transition",
    "best_paths",
    "explain",
    "sensitivity",
]

MAX_EXPANSIONS = 200_000
"""Prefixes the best-first path search extends at most (it stops early beyond this)."""
MAX_ITERATE_BYTES = 256 * 2**20
"""The most memory a bounded explanation's stored iterates (one per horizon) may take."""
_BLOCK = 256
"""Forward and backward vectors multiplied together per block of the bounded gradient."""


@dataclass(frozen=True)
class PathShare:
    """One path from the situation to the target.

    Attributes:
        states: The states visited, the situation first and a target state last.
        probability: The path's probability (product of its transitions).
        share: Its share of the explained event's probability (``probability / event``).
    """

    states: tuple[str, ...]
    probability: float
    share: float


@dataclass(frozen=True)
class Transition:
    """One transition's effect on the value.

    Attributes:
        source: The state the transition leaves.
        target: The state it enters.
        probability: Its current probability.
        derivative: d value / d p(source, target) (that entry alone, row not renormalised).
        change: ``"decrease"`` or ``"increase"``: the direction that helps the property.
        shift: d value / d eps for moving mass eps of the source's row onto the target,
            ``P[i] <- (1 - eps) P[i] + eps e_j`` (rows stay stochastic): the derivative minus
            its probability-weighted row mean. This is what ``helpful`` ranks by.
    """

    source: str
    target: str
    probability: float
    derivative: float
    change: str
    shift: float = 0.0


@dataclass(frozen=True, eq=False)
class Explanation:
    """Why a situation has the value it has for one property.

    For ``F``/``U``/``X`` the explained event is reaching the target; for ``G φ`` it is
    reaching ``!φ`` (the value is one minus its probability, the sensitivity is that of the
    value itself).

    Attributes:
        property: The property.
        situation: The situation id.
        value: The property's value from the situation.
        event: The probability of the explained event (the value, or ``1 - value`` for G).
        paths: The most probable paths to the event's target, most probable first.
        states: The state names (rows and columns of ``sensitivity``).
        matrix: The model's transition matrix (dense).
        sensitivity: (n, n) d value / d P[i, j], each entry perturbed freely (the row is not
            renormalised).
    """

    property: Property
    situation: str
    value: float
    event: float
    paths: tuple[PathShare, ...]
    states: tuple[str, ...]
    matrix: NDArray[np.float64] = field(repr=False)
    sensitivity: NDArray[np.float64] = field(repr=False)

    def helpful(self, count: int = 5) -> list[Transition]:
        """The existing transitions whose change would help the property most.

        Ranked by ``|shift|``, the effect of moving a little of the row's mass onto that
        transition while the row stays stochastic (the raw derivatives are all positive for a
        reachability target, so they cannot tell which transitions to make rarer), over the
        transitions with positive probability. The change that helps lowers the value for an
        upper bound (``<``, ``<=``, and ``P=?``, read as a failure probability) and raises it
        for a lower bound.

        Args:
            count: How many to list.

        Returns:
            The transitions, most helpful first (ties in row-major order).
        """
        lower_is_better = self.property.op not in (">", ">=")
        row_mean = (self.matrix * self.sensitivity).sum(axis=1, keepdims=True)
        centred = self.sensitivity - row_mean
        rows, cols = np.nonzero((self.matrix > 0) & (np.abs(centred) > 1e-15))
        shift = centred[rows, cols]
        order = np.lexsort((cols, rows, -np.abs(shift)))[:count]
        out = []
        for k in order:
            c = float(shift[k])
            helps_by_decrease = (c > 0) == lower_is_better
            out.append(
                Transition(
                    source=self.states[rows[k]],
                    target=self.states[cols[k]],
                    probability=float(self.matrix[rows[k], cols[k]]),
                    derivative=float(self.sensitivity[rows[k], cols[k]]),
                    change="decrease" if helps_by_decrease else "increase",
                    shift=c,
                )
            )
        return out

    def to_dict(self, transitions: int = 10) -> dict[str, Any]:
        """Plain data: value, paths and the ``transitions`` most helpful transitions."""
        return {
            "property": str(self.property),
            "situation": self.situation,
            "value": self.value,
            "event": self.event,
            "paths": [
                {"states": list(p.states), "probability": p.probability, "share": p.share}
                for p in self.paths
            ],
            "helpful": [t.__dict__ for t in self.helpful(transitions)],
        }


def sensitivity(
    matrix: NDArray[np.float64],
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    source: int,
) -> tuple[float, NDArray[np.float64]]:
    """``P(left U<=k right)`` from ``source`` and its gradient in every ``P[i, j]``.

    Bounded, one backward pass (values ``x_t`` for every remaining horizon t) and one forward
    pass (``f_t``: the probability of being at a ``left & !right`` state at time t, target
    not yet reached): ``d v / d P[i, j] = sum_t f_t[i] x_{k-1-t}[j]``. Unbounded, with the
    prob0/prob1 sets held fixed: ``d v / d P[i, j] = z_i x_j`` for the undecided states i,
    ``z`` the expected visits solving ``(I - A)^T z = e_source``. Each entry is perturbed
    on its own, the row not renormalised; a stochastic change of row i by ``e`` has the
    effect ``e @ grad[i]``.

    Args:
        matrix: (n, n) dense transition matrix.
        left: (n,) φ1 states.
        right: (n,) φ2 states.
        steps: The horizon k, or None for unbounded.
        source: The initial state.

    Returns:
        ``(value, gradient)`` with gradient (n, n).

    Example:
        >>> P = np.array([[0.5, 0.3, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> v, g = sensitivity(P, np.ones(3, bool), np.array([False, False, True]), 2, 0)
        >>> round(v, 12), g[0].round(12).tolist()
        (0.3, [0.2, 0.0, 1.5])
    """
    n = matrix.shape[0]
    left = np.asarray(left, dtype=bool)
    right = np.asarray(right, dtype=bool)
    transient = left & ~right
    grad = np.zeros((n, n))
    held = right.astype(np.float64)
    if steps is not None:
        if steps < 0:
            raise OptionError(f"step bound must be >= 0, got {steps}")
        xs = _backward(matrix, transient, held, steps)
        value = float(xs[-1][source])
        if steps == 0 or not transient[source]:
            return value, grad
        grad = _gradient(matrix, transient, source, xs, steps)
        grad[~transient] = 0.0
        return value, grad
    x = unbounded_until(matrix, left, right)[:, 0]
    zero, one = prob01(transition_graph(matrix), left, right)
    maybe = ~zero & ~one
    value = float(x[source])
    if not maybe[source]:
        return value, grad
    index = np.flatnonzero(maybe)
    system = np.eye(index.size) - matrix[np.ix_(index, index)]
    rhs = (index == source).astype(np.float64)
    import scipy.linalg as sla  # 0.15 s to import: only where a gradient is solved

    z = sla.solve(system.T, rhs)
    grad[index] = z[:, None] * x[None, :]
    return value, grad


def _backward(
    matrix: NDArray[np.float64], transient: NDArray[np.bool_], held: NDArray[np.float64], steps: int
) -> list[NDArray[np.float64]]:
    """``x_0 .. x_T``: the values for horizons 0 to ``steps``, or to an exact fixed point ``T``.

    Where ``x_T`` equals ``x_(T-1)`` the list stops: every later horizon has that value.
    """
    work = int(matrix.size)
    allowed = step_allowance(steps, work)
    cap = max(1, MAX_ITERATE_BYTES // (8 * max(1, matrix.shape[0])))
    xs = [held]
    for _ in range(allowed):
        new = np.where(transient, matrix @ xs[-1], held)
        if np.array_equal(new, xs[-1]):
            return xs
        if len(xs) >= cap:
            raise LimitError(
                f"explain: step bound {steps} keeps more than {len(xs)} iterates of "
                f"{matrix.shape[0]} states before a fixed point, past the limit of "
                f"{format_bytes(MAX_ITERATE_BYTES)} (MAX_ITERATE_BYTES)"
            )
        xs.append(new)
    if allowed < steps and not np.array_equal(np.where(transient, matrix @ xs[-1], held), xs[-1]):
        raise steps_refused("explain", steps, allowed, work)
    return xs


def _gradient(
    matrix: NDArray[np.float64],
    transient: NDArray[np.bool_],
    source: int,
    xs: list[NDArray[np.float64]],
    steps: int,
) -> NDArray[np.float64]:
    """``sum_t f_t x_(k-1-t)^T`` over ``t < k`` (``f_t`` the forward mass), in bounded memory.

    ``x_j`` is ``xs[min(j, T)]``; the terms whose ``x`` is the fixed point ``xs[T]`` sum their
    ``f_t`` first, and once ``f`` itself stops changing (often at exactly 0) the rest of the
    sum is counted rather than iterated, so a huge ``k`` costs no more than the steps to
    the two fixed points. Pairs are multiplied in blocks of :data:`_BLOCK` rows.
    """
    n = matrix.shape[0]
    last = len(xs) - 1  # x_j = xs[min(j, last)]
    head = steps - last  # t < head pair with xs[last] (none when no fixed point came)
    total = np.zeros(n)  # sum of f_t over t < head
    grad = np.zeros((n, n))
    rows: list[NDArray[np.float64]] = []
    cols: list[NDArray[np.float64]] = []

    def flush() -> None:
        if rows:
            grad[...] += np.stack(rows).T @ np.stack(cols)
            rows.clear()
            cols.clear()

    f = np.zeros(n)
    f[source] = 1.0
    allowed = step_allowance(steps, int(matrix.size))
    t = 0
    while t < steps:
        if t < head:
            total += f
        else:
            rows.append(f)
            cols.append(xs[steps - 1 - t])
            if len(rows) == _BLOCK:
                flush()
        if t + 1 == steps:
            break
        if t + 1 >= allowed:
            raise steps_refused("explain (forward mass)", steps, allowed, int(matrix.size))
        new = np.where(transient, f @ matrix, 0.0)
        t += 1
        if np.array_equal(new, f):  # f_t = f for every later t: count the remaining terms
            total += max(0, head - t) * f
            first = max(t, head)  # the first remaining t pairing with a stored x
            if first < steps:
                rest = np.sum(xs[: steps - first], axis=0)  # x_(k-1-t) for t = first .. k-1
                flush()
                grad += np.outer(f, rest)
            break
        f = new
    flush()
    if head > 0:
        grad += np.outer(total, xs[last])
    return grad


def best_paths(
    matrix: NDArray[np.float64],
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    source: int,
    count: int = 5,
    *,
    exact_steps: bool = False,
    max_expansions: int = MAX_EXPANSIONS,
) -> list[tuple[tuple[int, ...], float]]:
    """The ``count`` most probable paths from ``source`` that reach ``right`` through ``left``.

    Best-first search on ``-log p`` (a heap of prefixes; a path ends at its first ``right``
    state; it passes only through states that can still reach ``right``). Extending a prefix
    never raises its probability, so the paths come out in order
    of decreasing probability; the search stops after ``max_expansions`` extensions.

    Args:
        matrix: (n, n) dense transition matrix.
        left: (n,) states a path may pass through.
        right: (n,) target states.
        steps: At most this many transitions (None: any number).
        source: The initial state.
        count: How many paths.
        exact_steps: Paths have exactly ``steps`` transitions and the start is never a target
            (``X``).
        max_expansions: The search's budget.

    Returns:
        ``(path, probability)`` pairs, most probable first (ties by path order).

    Example:
        >>> P = np.array([[0.5, 0.3, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> found = best_paths(P, np.ones(3, bool), np.array([False, False, True]), None, 0, 2)
        >>> [(path, round(p, 12)) for path, p in found]
        [((0, 2), 0.2), ((0, 0, 2), 0.1)]
    """
    if count <= 0:
        return []
    right = np.asarray(right, dtype=bool)
    through = np.asarray(left, dtype=bool) & ~right
    graph = transition_graph(matrix)
    passable = through & backward_reachable(graph, right, through)
    found: list[tuple[tuple[int, ...], float]] = []
    heap: list[tuple[float, tuple[int, ...]]] = [(0.0, (source,))]
    expansions = 0
    while heap and len(found) < count and expansions < max_expansions:
        cost, path = heapq.heappop(heap)
        state, length = path[-1], len(path) - 1
        is_end = bool(right[state]) and (length == steps if exact_steps else True)
        if is_end and not (exact_steps and length == 0):
            found.append((path, math.exp(-cost)))
            continue
        if steps is not None and length >= steps:
            continue
        if length > 0 and not passable[state]:
            continue
        if length == 0 and not exact_steps and not passable[state]:
            continue
        expansions += 1
        row = matrix[state]
        for nxt in np.flatnonzero(row > 0.0):
            heapq.heappush(heap, (cost - math.log(float(row[nxt])), (*path, int(nxt))))
    return found


def _dense_copy(matrix: Any) -> NDArray[np.float64]:
    """A writable dense float64 copy of a model's matrix (ndarray, CSR or rank-one).

    The caller has checked the memory: the sensitivities are dense (n, n) arrays anyway.
    """
    if isinstance(matrix, SparsePlusRankOne) or issparse(matrix):
        return np.asarray(matrix.toarray(), dtype=np.float64)
    return np.array(matrix, dtype=np.float64)


def explain(
    scg: AugmentedSCG,
    property: PropertyLike,
    situation: str,
    paths: int = 5,
    *,
    max_expansions: int = MAX_EXPANSIONS,
) -> Explanation:
    """Explain one situation's value: its most probable paths and its sensitivities.

    The sensitivities are dense (n, n) arrays, so the model's matrix is made dense here,
    whatever its storage (a rank-one model's included), after checking the memory.

    Args:
        scg: The augmented SCG.
        property: One property (text or parsed).
        situation: The situation (id or name).
        paths: How many paths to list.
        max_expansions: Budget of the path search (see :func:`best_paths`).

    Returns:
        The :class:`Explanation`.

    Raises:
        SaveOddError: More than one property, a negative ``paths``, or a failure state given
            as the situation.
        UnknownStateError: The situation is not in the model.

    Example:
        >>> P = [[0.6, 0.3, 0.1], [0.2, 0.5, 0.3], [0, 0, 1]]
        >>> scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
        >>> e = explain(scg, 'P<0.2 [ F<=2 "f1" ]', "s1", paths=2)
        >>> round(e.value, 6), [(p.states, round(p.probability, 6)) for p in e.paths]
        (0.25, [(('s1', 'f1'), 0.1), (('s1', 's2', 'f1'), 0.09)])
        >>> t = e.helpful(1)[0]
        >>> (t.source, t.target, round(t.derivative, 6), round(t.shift, 6), t.change)
        ('s1', 'f1', 1.6, 1.29, 'decrease')
    """
    props = normalise_properties(property)
    if len(props) != 1:
        raise OptionError(f"explain takes one property, got {len(props)}")
    if paths < 0:
        raise OptionError(f"paths must be >= 0, got {paths}")
    prop = props[0]
    source = scg.index(situation)
    if source >= scg.n_situations:
        raise OptionError(f"{situation!r} is a failure state, not a situation")
    n = scg.n_states
    # The dense matrix, the gradient and the two (n, n) arrays ``helpful`` ranks with.
    require_memory(f"explain on {n} states ({n} x {n} dense arrays, four of them)", 4 * 8 * n * n)
    matrix = _dense_copy(scg.matrix)
    if isinstance(prop.path, Next):
        target = state_mask(prop.path.arg, scg)
        event = float(matrix[source] @ target)
        grad = np.zeros((n, n))
        grad[source] = target
        found = best_paths(
            matrix, np.ones(n, dtype=bool), target, 1, source, paths, exact_steps=True
        )
        value, complement = event, False
    else:
        left, right, steps, complement = until_masks(prop, scg)
        event, grad = sensitivity(matrix, left, right, steps, source)
        found = best_paths(matrix, left, right, steps, source, paths, max_expansions=max_expansions)
        value = 1.0 - event if complement else event
        if complement:
            grad = -grad
    names = scg.states
    shares = tuple(
        PathShare(
            states=tuple(names[i] for i in path),
            probability=prob,
            share=prob / event if event > 0 else 0.0,
        )
        for path, prob in found
    )
    return Explanation(
        property=prop,
        situation=scg.situations[source],
        value=value,
        event=event,
        paths=shares,
        states=names,
        matrix=matrix,
        sensitivity=grad,
    )
