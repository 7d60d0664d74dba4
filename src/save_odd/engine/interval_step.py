"""The robust step of an interval DTMC: greedy resolution, an incremental stepper, robust until.

Per row the standard greedy: every successor at its lower bound, the remaining mass to the
successors with the highest (or lowest) value first; vectorised over rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.budget import step_allowance, steps_refused
from save_odd.engine.graph import backward_reachable, transition_graph
from save_odd.engine.native import unbounded_until
from save_odd.errors import LimitError, NotStochasticError, OptionError

__all__ = [
    "FEASIBILITY_TOLERANCE",
    "ROBUST_STEP_WORK",
    "Resolution",
    "RobustStepper",
    "TransposedBounds",
    "check_row_sums",
    "resolve",
    "robust_step",
    "robust_until",
    "robust_until_bounds",
]

Resolution: TypeAlias = Literal["max", "min"]
"""How the uncertainty is resolved: the distribution maximising or minimising the value."""

FEASIBILITY_TOLERANCE = 1e-9
"""Rows must satisfy ``sum(lower) <= 1 + tol`` and ``sum(upper) >= 1 - tol``."""


def check_row_sums(low_sum: NDArray[np.float64], high_sum: NDArray[np.float64]) -> None:
    """Refuse interval bounds under which some row admits no distribution.

    Raises:
        NotStochasticError: The first row whose lower bounds sum above 1 or whose upper
            bounds sum below 1 (beyond :data:`FEASIBILITY_TOLERANCE`), with both sums.
    """
    bad = np.flatnonzero(
        (low_sum > 1.0 + FEASIBILITY_TOLERANCE) | (high_sum < 1.0 - FEASIBILITY_TOLERANCE)
    )
    if bad.size:
        i = int(bad[0])
        raise NotStochasticError(
            f"row {i} admits no distribution: lower bounds sum to {low_sum[i]:.6g}, "
            f"upper bounds to {high_sum[i]:.6g}"
        )


_VI_TOLERANCE = 1e-10
_VI_MAX_ITERATIONS = 1_000_000

ROBUST_STEP_WORK = 10**6
"""The least work one robust step counts for in the work limit: a step sorts every row's
successors and fills its intervals greedily, 6 us to 1 ms even on a tiny model (19 states:
6 us; 2 states with point intervals: 0.14 ms quiet, 1 ms on a loaded machine), a hundred
times a plain step's ``STEP_OVERHEAD``. A bound of 10^12 then runs at most 2 * 10^4 steps,
and as many sweeps of the unbounded value, before it is answered (the iterates are within
``_VI_TOLERANCE`` of the unbounded value) or refused."""
_FIXED_POINT_TOLERANCE = 1e-12


# -- the robust backward step ------------------------------------------------------------------
def _order(values: NDArray[np.float64], how: Resolution) -> NDArray[np.intp]:
    """States sorted by value: highest first to maximise, lowest first to minimise (stable)."""
    key = -values if how == "max" else values
    return np.argsort(key, kind="stable")


def _residue(n: int) -> float:
    """Mass left in a row of ``n`` entries below which it is rounding of the cumulative sums."""
    return 4.0 * float(np.finfo(np.float64).eps) * max(n, 1)


def resolve(
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    values: NDArray[np.float64],
    how: Resolution = "max",
    order: NDArray[np.intp] | None = None,
) -> NDArray[np.float64]:
    """The extremal transition matrix inside the intervals for one value vector.

    Per row the standard greedy: every successor at its lower bound, then the remaining mass
    ``1 - sum(lower)`` to the successors in order of value (highest first to maximise, lowest
    first to minimise), each up to its upper bound. The states are sorted once, shared by all
    rows; the mass is assigned by cumulative sums of ``upper - lower`` in that order, so the
    whole matrix costs O(n^2) with no loop over rows. Once a row's mass is spent, what
    ``1 - sum(lower)`` minus the widths leaves is rounding (about 1e-17, as lower and upper
    bounds are computed apart); it is dropped rather than given to the next successor, so that
    the matrix has no transition the greedy does not choose (an edge of 1e-17 changes the
    graph, and a nearly closed class leaking 1e-17 makes a reachability value ill-posed).

    Args:
        lower: (n, n) lower bounds.
        upper: (n, n) upper bounds.
        values: (n,) the successor values.
        how: ``"max"`` or ``"min"``.
        order: The order of preference of the successors, if not by ``values`` (ties).

    Returns:
        (n, n) a row-stochastic matrix with ``lower <= P <= upper`` that maximises (minimises)
        ``P @ values`` in every row at once.

    Example:
        >>> lo = np.array([[0.3, 0.2, 0.1], [0, 1, 0], [0, 0, 1]])
        >>> hi = np.array([[0.6, 0.5, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> resolve(lo, hi, np.array([0.0, 0.0, 1.0]), "max")[0].round(12).tolist()
        [0.6, 0.2, 0.2]
    """
    if order is None:
        order = _order(values, how)
    width = (upper - lower)[:, order]
    budget = 1.0 - lower.sum(axis=1)
    before = np.cumsum(width, axis=1)
    before -= width
    np.subtract(budget[:, None], before, out=before)
    assigned = np.clip(before, 0.0, width, out=before)
    assigned[assigned <= _residue(lower.shape[1])] = 0.0
    out = np.array(lower, dtype=np.float64, copy=True)
    out[:, order] += assigned
    return out


def robust_step(
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    values: NDArray[np.float64],
    how: Resolution = "max",
) -> NDArray[np.float64]:
    """One robust backward step: per row the max (min) of ``p @ values`` over the intervals.

    Args:
        lower: (n, n) lower bounds.
        upper: (n, n) upper bounds.
        values: (n,) or (n, m) successor values, one column per property.
        how: ``"max"`` or ``"min"``.

    Returns:
        Shaped like ``values``.

    Example:
        >>> lo = np.array([[0.3, 0.2, 0.1], [0, 1, 0], [0, 0, 1]])
        >>> hi = np.array([[0.6, 0.5, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> v = np.array([0.0, 0.0, 1.0])
        >>> robust_step(lo, hi, v, "max").round(12).tolist()
        [0.2, 0.0, 1.0]
        >>> float(robust_step(lo, hi, v, "min")[0])
        0.1
    """
    vals = np.asarray(values, dtype=np.float64)
    columns = vals[:, None] if vals.ndim == 1 else vals
    out = np.empty_like(columns)
    for j in range(columns.shape[1]):
        out[:, j] = resolve(lower, upper, columns[:, j], how) @ columns[:, j]
    return out[:, 0] if vals.ndim == 1 else out


def _accumulate(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cumulative sums down the first axis, in place.

    One vector addition over all columns per position: numpy's strided ``cumsum(axis=0)``
    is about five times slower on C-ordered arrays.
    """
    for r in range(1, rows.shape[0]):
        np.add(rows[r], rows[r - 1], out=rows[r])
    return rows


@dataclass(frozen=True, eq=False)
class TransposedBounds:
    """The interval matrices stored by successor (row j = column j), shared by the steppers.

    ``target`` is the budget of every row that has some width, and -inf for a row whose
    intervals are points (its greedy assigns nothing, so it never needs a successor).
    Build it once with :meth:`of` and pass it to :func:`robust_until_bounds` or
    :class:`RobustStepper` for every property of the same model.

    Attributes:
        lower: (n, n) lower bounds.
        upper: (n, n) upper bounds.
        lower_t: ``lower`` transposed, C-contiguous.
        width_t: ``upper - lower`` transposed, C-contiguous.
        budget: (n,) ``1 - sum(lower)`` per row: the mass the greedy hands out.
        target: (n,) ``budget`` for rows with some width, -inf for point rows.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    lower_t: NDArray[np.float64]
    width_t: NDArray[np.float64]
    budget: NDArray[np.float64]
    target: NDArray[np.float64]

    @classmethod
    def of(cls, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> TransposedBounds:
        """Store validated ``(lower, upper)`` matrices by successor.

        Args:
            lower: (n, n) lower bounds.
            upper: (n, n) upper bounds.

        Returns:
            The stored bounds.
        """
        width_t = np.ascontiguousarray((upper - lower).T)
        budget = 1.0 - lower.sum(axis=1)
        return cls(
            lower=lower,
            upper=upper,
            lower_t=np.ascontiguousarray(lower.T),
            width_t=width_t,
            budget=budget,
            target=np.where(width_t.max(axis=0, initial=0.0) > 0.0, budget, -np.inf),
        )


class RobustStepper:
    """The robust step for one value column, updating the extremal matrix incrementally.

    Per row the greedy gives the successors in order of value their whole width until the
    budget is spent, and nothing after. So the extremal matrix depends on the order only
    through its first ``k`` successors, ``k`` the position where the last row's budget runs
    out (often a small fraction of n): a change of order behind position ``k`` leaves the
    matrix as it is, and a change at position ``f < k`` recomputes positions ``f`` to the new
    ``k`` only, from the kept cumulative widths ``cum[r]`` of the first r + 1 successors.
    When some row never spends its budget (``k = n``), the positions whose prefix set changed
    (and those whose successor changed) are patched instead, O(n) each; a large change
    rebuilds everything in O(n^2). The step itself is one matrix-vector product with the
    extremal matrix (kept transposed), like the point check's.
    """

    _REBUILD = 0.25
    """Rebuild from scratch when more than this fraction of positions change (``k = n``)."""

    _CHUNK = 64
    """Positions accumulated at once when looking for the end of the budget (then doubled)."""

    def __init__(self, bounds: TransposedBounds, how: Resolution) -> None:
        self.bounds = bounds
        self.how: Resolution = how
        self._order: NDArray[np.intp] | None = None
        self._k = 0
        self._cum = np.empty((0, 0))
        self._matrix_t = np.empty((0, 0))

    @property
    def lower(self) -> NDArray[np.float64]:
        """The lower bounds."""
        return self.bounds.lower

    @property
    def upper(self) -> NDArray[np.float64]:
        """The upper bounds."""
        return self.bounds.upper

    def _rebuild(self, order: NDArray[np.intp]) -> None:
        n = order.size
        if self._cum.shape != (n, n):
            self._cum = np.empty((n, n))
        self._matrix_t = self.bounds.lower_t.copy()
        self._fill(order, 0)

    def _fill(self, order: NDArray[np.intp], start: int) -> None:
        """Assign positions ``start`` onwards of ``order`` until every budget is spent.

        ``cum[:start]`` must hold the cumulative widths of ``order[:start]``, and the matrix
        rows of ``order[start:]`` their lower bounds. Sets ``k``.
        """
        b, cum, matrix_t = self.bounds, self._cum, self._matrix_t
        n = order.size
        chunk = max(self._CHUNK, self._k - start + self._CHUNK // 4)
        a = start
        while a < n:
            end = min(n, a + chunk)
            succ = order[a:end]
            width = b.width_t[succ]
            rows = cum[a:end]
            rows[...] = width
            if a:
                rows[0] += cum[a - 1]
            _accumulate(rows)
            before = rows - width  # cum[p - 1], the mass given before position p
            # Positions still receiving mass in some row form a prefix (cum only grows).
            live = int((before < b.target[None, :]).sum(axis=0).max(initial=0))
            assigned = np.subtract(b.budget[None, :], before[:live], out=before[:live])
            np.clip(assigned, 0.0, width[:live], out=assigned)
            assigned += b.lower_t[succ[:live]]
            matrix_t[succ[:live]] = assigned
            if live < end - a:
                self._k = a + live
                return
            a = end
            chunk *= 2
        self._k = n

    def _few_levels(self, values: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The step by level sets when ``values`` take at most 8 distinct values, else None.

        Mass goes to the best level up to its total width, then the next (one small product
        ``width @ indicators``): cheap for the 0/1 start vector, whose order says little.
        """
        levels = np.unique(values)
        if levels.size > 8:
            return None
        if self.how == "max":
            levels = levels[::-1]
        b = self.bounds
        members = (values[:, None] == levels[None, :]).astype(np.float64)
        capacity = members.T @ b.width_t  # (levels, rows): width into each level
        before = np.cumsum(capacity, axis=0) - capacity
        assigned = np.clip(b.budget[None, :] - before, 0.0, capacity)
        return np.asarray(values @ b.lower_t + levels @ assigned, dtype=np.float64)

    def _update(self, old: NDArray[np.intp], new: NDArray[np.intp]) -> bool:
        """Patch the first ``k`` positions from order ``old`` to ``new``; False to redo them.

        A position is recomputed when its successor changed or the set of successors up to
        it did (then its cumulative width is stale); successors leaving the first ``k`` get
        their lower bounds back, and the budgets that the first ``k`` no longer spend are
        assigned further on. False when this would touch more than a quarter of the
        positions (with ``k = n``) or more than recomputing from the first moved position.
        """
        n, k = new.size, self._k
        position = np.full(n, n, dtype=np.intp)
        position[old[:k]] = np.arange(k)
        reach = np.maximum.accumulate(position[new[:k]])
        stale = reach != np.arange(k)
        touched = stale | (new[:k] != old[:k])
        where = np.flatnonzero(touched)
        if not where.size:
            return True
        limit = self._REBUILD * n if k == n else (k - int(where[0])) / 2
        if where.size > limit:
            return False
        b, cum = self.bounds, self._cum
        index = np.flatnonzero(stale)
        if index.size:
            rows = b.width_t[new[index]]
            partial = _accumulate(rows)
            first = np.ones(index.size, dtype=bool)
            first[1:] = index[1:] != index[:-1] + 1
            starts = np.flatnonzero(first)
            before = np.zeros((starts.size, n))
            has_prefix = index[starts] > 0
            before[has_prefix] = cum[index[starts][has_prefix] - 1]
            before[1:] -= partial[starts[1:] - 1]
            cum[index] = partial + before[np.cumsum(first) - 1]
        succ = new[where]
        width = b.width_t[succ]
        assigned = np.subtract(b.budget[None, :], cum[where] - width)
        np.clip(assigned, 0.0, width, out=assigned)
        self._matrix_t[succ] = b.lower_t[succ] + assigned
        if k < n and stale[-1]:  # another set of k successors
            inside = np.zeros(n, dtype=bool)
            inside[new[:k]] = True
            gone = old[:k][~inside[old[:k]]]
            self._matrix_t[gone] = b.lower_t[gone]
            if (cum[k - 1] < b.target).any():
                self._fill(new, k)
        return True

    def _advance(self, old: NDArray[np.intp], new: NDArray[np.intp]) -> None:
        """Bring the extremal matrix from order ``old`` to order ``new``."""
        k = self._k
        if k == new.size:
            if not np.array_equal(new, old) and not self._update(old, new):
                self._rebuild(new)
            return
        moved = np.flatnonzero(new[:k] != old[:k])
        if not moved.size:
            return  # the same first k successors: the same matrix
        if self._update(old, new):
            return
        f = int(moved[0])
        if f == 0:
            self._rebuild(new)
            return
        gone = old[f:k]
        self._matrix_t[gone] = self.bounds.lower_t[gone]
        self._fill(new, f)

    def __call__(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """One robust step: :func:`robust_step` of ``values``, reusing the last order.

        Args:
            values: (n,) values of the successors.

        Returns:
            (n,) the extremal expectation from every state.
        """
        if self._order is None:
            few = self._few_levels(values)
            if few is not None:
                return few
        order = _order(values, self.how)
        old = self._order
        if old is None:
            self._rebuild(order)
        else:
            self._advance(old, order)
        self._order = order
        return np.asarray(values @ self._matrix_t, dtype=np.float64)


# -- robust until ------------------------------------------------------------------------------
def _min_zero(
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    transient: NDArray[np.bool_],
    zero: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """States from which some resolution avoids the target forever (the min prob0 set).

    Greatest fixed point: a transient state stays when all its forced successors (lower > 0)
    stay and the upper bounds into the set leave room for a whole distribution.
    """
    inside = zero | transient
    while True:
        outside = (~inside).astype(np.float64)
        forced_out = (lower @ outside) > 0.0
        room = upper @ inside.astype(np.float64) >= 1.0 - FEASIBILITY_TOLERANCE
        keep = zero | (transient & ~forced_out & room)
        if np.array_equal(keep, inside):
            return inside
        inside = keep


def robust_until(
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    how: Resolution = "max",
) -> NDArray[np.float64]:
    """Max (min) of ``P(left U<=k right)`` over the interval DTMC, from every state.

    Bounded: k robust backward steps, stopping at an exact fixed point (a step that changes
    no value, after which none does: the extremal matrix depends only on the values), which
    is then the answer for any larger k; past the work limit of
    :mod:`save_odd.engine.budget` without one, the bound is refused. Unbounded: the graph
    precomputation (prob0 over the possible edges ``upper > 0`` to maximise; the greatest set
    some resolution keeps away from the target to minimise), robust value iteration from 0
    until no value moves by more than 1e-10, then one policy evaluation of the extremal matrix
    by a direct solve, kept when it is a fixed point of the robust operator (to 1e-12), which
    makes it exact.

    Args:
        lower: (n, n) lower bounds.
        upper: (n, n) upper bounds.
        left: (n,) φ1 states.
        right: (n,) φ2 states.
        steps: The horizon k, or None for unbounded.
        how: ``"max"`` or ``"min"``.

    Returns:
        (n,) probabilities.

    Raises:
        LimitError: ``steps`` is past the work limit and no fixed point comes within it.

    Example:
        >>> lo = np.array([[0.3, 0.2, 0.1], [0, 1, 0], [0, 0, 1]])
        >>> hi = np.array([[0.6, 0.5, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> left, right = np.ones(3, bool), np.array([False, False, True])
        >>> round(float(robust_until(lo, hi, left, right, None, "max")[0]), 9)
        0.5
        >>> round(float(robust_until(lo, hi, left, right, None, "min")[0]), 9)
        0.166666667
    """
    return robust_until_bounds(TransposedBounds.of(lower, upper), left, right, steps, how)


def robust_until_bounds(
    bounds: TransposedBounds,
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    how: Resolution,
    iterations: int = _VI_MAX_ITERATIONS,
) -> NDArray[np.float64]:
    """:func:`robust_until` on intervals already stored by successor (shared by the calls).

    Args:
        bounds: The intervals (:meth:`TransposedBounds.of`).
        left: (n,) φ1 states.
        right: (n,) φ2 states.
        steps: The horizon k, or None for unbounded.
        how: ``"max"`` or ``"min"``.
        iterations: Most value-iteration sweeps of an unbounded until.

    Returns:
        (n,) probabilities.
    """
    lower, upper = bounds.lower, bounds.upper
    left = np.asarray(left, dtype=bool)
    right = np.asarray(right, dtype=bool)
    transient = left & ~right
    start = right.astype(np.float64)
    step = RobustStepper(bounds, how)
    if steps is not None:
        if steps < 0:
            raise OptionError(f"step bound must be >= 0, got {steps}")
        work = max(lower.size, ROBUST_STEP_WORK)
        allowed = step_allowance(steps, work)
        x = start
        for _ in range(allowed):
            new = np.where(transient, step(x), start)
            if np.array_equal(new, x):  # an exact fixed point: every later step gives it
                return x
            x = new
        if allowed < steps and not np.array_equal(np.where(transient, step(x), start), x):
            # The iterates rise monotonically to the unbounded value (x_j <= x_k <= x_inf
            # for j <= k): within _VI_TOLERANCE of it, x_j answers every k >= j too.
            try:  # within the same work limit as the steps
                limit = robust_until_bounds(bounds, left, right, None, how, allowed)
            except LimitError:
                limit = np.full_like(x, np.inf)
            if float(np.max(limit - x, initial=0.0)) > _VI_TOLERANCE:
                raise steps_refused(f"robust {how} until", steps, allowed, work)
        return x
    possible = transition_graph(upper)
    can_reach = backward_reachable(possible, right, left)
    distance = _distance(possible, right, left)
    zero = ~can_reach
    if how == "min":
        zero = _min_zero(lower, upper, transient & can_reach, ~transient & ~right) | zero
    active = transient & ~zero
    x = start.copy()
    for _ in range(iterations):
        new = np.where(active, step(x), start)
        delta = float(np.max(np.abs(new - x))) if new.size else 0.0
        x = new
        if delta < _VI_TOLERANCE:
            break
    else:  # pragma: no cover - 1e6 sweeps only for pathological intervals
        raise LimitError("robust value iteration did not converge")
    return _polish(step, x, left, right, active, start, distance)


def _distance(graph: Any, right: NDArray[np.bool_], left: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Steps from each state to ``right`` through ``left`` states over possible edges (inf)."""
    n = graph.shape[0]
    distance = np.full(n, np.inf)
    frontier = np.asarray(right, dtype=bool).copy()
    level = 0
    while frontier.any():
        distance[frontier] = level
        level += 1
        reach = np.asarray(graph @ frontier.astype(np.float64)).ravel() > 0.0
        frontier = reach & left & np.isinf(distance)
    return distance


def _polish(
    step: RobustStepper,
    x: NDArray[np.float64],
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    active: NDArray[np.bool_],
    start: NDArray[np.float64],
    distance: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Evaluate an extremal matrix of ``x`` exactly; keep it if it is a robust fixed point.

    Values equal to 1e-10 are ordered by distance to the target, nearest first, so that a
    maximising matrix does not pick a trap (an end component) among equally valued states.
    """
    if not active.any():
        return x
    rounded = np.round(x, 10)
    if step.how == "max":
        order = np.lexsort((distance, -rounded))
    else:
        order = np.lexsort((-distance, rounded))
    matrix = resolve(step.lower, step.upper, x, step.how, order=order)
    exact = unbounded_until(matrix, left, right)[:, 0]
    exact = np.where(active, exact, start)
    residual = np.where(active, step(exact), start) - exact
    if float(np.max(np.abs(residual))) <= _FIXED_POINT_TOLERANCE:
        return exact
    return x


# -- properties --------------------------------------------------------------------------------
