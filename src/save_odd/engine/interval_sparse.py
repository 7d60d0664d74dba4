"""The robust step and robust until on bounds held as sparse entries plus a per-row constant.

The intervals of a sparse or rank-one model (:class:`save_odd.scg.intervals.SparseBound`) give
each row ``i`` explicit entries and one interval ``[a_i, b_i]`` shared by every other state. The
greedy of :func:`save_odd.engine.interval_step.resolve` gives the successors, in order of value,
their width until the row's budget ``1 - sum(lower)`` is spent. Here the states are sorted once
per step; per row the order splits into the explicit entries (sorted by their position) and the
runs of shared-bound states between them, each run a contiguous stretch of the sorted order
whose values sum by prefix sums. A step costs O(nnz + N log N), never N^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.budget import step_allowance, steps_refused
from save_odd.engine.interval_step import FEASIBILITY_TOLERANCE, check_row_sums
from save_odd.errors import LimitError, ModelError, NotStochasticError, OptionError
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.intervals import SparseBound

__all__ = [
    "ExtremalPlan",
    "SparseIntervals",
    "apply_plan",
    "greedy_plan",
    "sparse_robust_step",
    "sparse_robust_until",
]

Resolution: TypeAlias = Literal["max", "min"]

_VI_TOLERANCE = 1e-10
_VI_MAX_ITERATIONS = 1_000_000
_FIXED_POINT_TOLERANCE = 1e-12
_FIRST_POLISH = 16
_POLICY_ROUNDS = 8
_SETTLED = 1e-13
"""A policy whose values move by less than this under the robust step is taken at once; one
within :data:`_FIXED_POINT_TOLERANCE` only when a further improvement no longer halves it."""
"""Value iteration tries the exact evaluation of its policy after 16, 32, 64, ... sweeps."""
_ACCUMULATOR = np.longdouble  # prefix sums over all rows at once: extended precision where any


def _aligned(lower: SparseBound, upper: SparseBound) -> tuple[SparseBound, SparseBound]:
    """Both bounds on the union of their explicit patterns (a state outside one takes its rest)."""
    a, b = lower.explicit, upper.explicit
    if np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices):
        return lower, upper
    n = lower.shape[0]
    union = sp.csr_array(lower.pattern() + upper.pattern())
    union.sum_duplicates()
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(union.indptr))
    keys = rows * n + union.indices

    def on_union(bound: SparseBound) -> SparseBound:
        csr = bound.explicit
        own = np.repeat(np.arange(n, dtype=np.int64), np.diff(csr.indptr)) * n + csr.indices
        at = np.minimum(np.searchsorted(own, keys), max(own.size - 1, 0))
        found = own[at] == keys if own.size else np.zeros(keys.size, dtype=bool)
        data = np.where(found, csr.data[at] if own.size else 0.0, bound.rest[rows])
        explicit = sp.csr_array((data, union.indices, union.indptr), shape=(n, n))
        return SparseBound(explicit, bound.rest)

    return on_union(lower), on_union(upper)


@dataclass(frozen=True, eq=False)
class SparseIntervals:
    """Validated interval bounds on one explicit pattern, prepared for the robust step.

    Attributes:
        lower: The lower bounds.
        upper: The upper bounds (same explicit pattern).
        row_of: (nnz,) the row of each explicit entry.
        width: (nnz,) ``upper - lower`` of each explicit entry.
        rest_width: (n,) ``b_i - a_i`` of the shared-bound states of each row.
        budget: (n,) ``1 - sum(lower)`` per row: the mass the greedy hands out.
    """

    lower: SparseBound
    upper: SparseBound
    row_of: NDArray[np.int64]
    width: NDArray[np.float64]
    rest_width: NDArray[np.float64]
    budget: NDArray[np.float64]

    @classmethod
    def of(cls, lower: SparseBound, upper: SparseBound) -> SparseIntervals:
        """Check and prepare ``(lower, upper)``.

        Args:
            lower: Lower bounds.
            upper: Upper bounds.

        Returns:
            The prepared intervals.

        Raises:
            ModelError: The shapes differ.
            NotStochasticError: A bound outside [0, 1], a lower bound above its upper bound,
                or a row whose intervals admit no distribution.
        """
        if lower.shape != upper.shape:
            raise ModelError(f"lower bounds {lower.shape} and upper bounds {upper.shape} differ")
        lower, upper = _aligned(lower, upper)
        n = lower.shape[0]
        for name, bound in (("lower", lower), ("upper", upper)):
            values = np.concatenate([bound.explicit.data, bound.rest[bound.n_rest > 0]])
            if not np.logical_and(values >= 0.0, values <= 1.0).all():
                raise NotStochasticError(f"{name} bounds must be probabilities in [0, 1]")
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(lower.explicit.indptr))
        width = upper.explicit.data - lower.explicit.data
        rest_width = upper.rest - lower.rest
        if (width < 0).any():
            e = int(np.flatnonzero(width < 0)[0])
            i, j = int(rows[e]), int(lower.explicit.indices[e])
            raise NotStochasticError(f"lower bound above upper bound at ({i}, {j})")
        if ((rest_width < 0) & (lower.n_rest > 0)).any():
            i = int(np.flatnonzero((rest_width < 0) & (lower.n_rest > 0))[0])
            raise NotStochasticError(f"lower bound above upper bound in row {i}")
        low_sum, high_sum = lower.row_sums(), upper.row_sums()
        check_row_sums(low_sum, high_sum)
        return cls(
            lower=lower,
            upper=upper,
            row_of=rows,
            width=width,
            rest_width=np.where(lower.n_rest > 0, rest_width, 0.0),
            budget=1.0 - low_sum,
        )

    @property
    def n_states(self) -> int:
        """Number of states."""
        return self.lower.shape[0]

    @property
    def work(self) -> int:
        """Multiply-adds of one step (about ten passes over entries and states)."""
        return 10 * (int(self.width.size) + self.n_states)

    def reach(self, frontier: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """States with a possible transition (upper bound > 0) into ``frontier``."""
        f = frontier.astype(np.float64)
        upper = self.upper
        possible = sp.csr_array(
            (
                (upper.explicit.data > 0.0).astype(np.float64),
                upper.explicit.indices,
                upper.explicit.indptr,
            ),
            shape=upper.shape,
        )
        outside = float(f.sum()) - np.asarray(upper.pattern() @ f)
        return np.asarray(
            np.asarray(possible @ f > 0.0) | ((upper.rest > 0.0) & (outside > 0.5)), dtype=bool
        )


@dataclass(frozen=True, eq=False)
class ExtremalPlan:
    """The greedy's choice for one order of the states: an extremal matrix, never formed.

    Attributes:
        order: (n,) the states by preference.
        assigned: (nnz,) mass above the lower bound of each explicit entry.
        run_start: (nnz + n,) first position (in ``order``) of each run of shared-bound states:
            ``nnz`` runs before the explicit entries, then one after the last entry of each row.
        run_full: (nnz + n,) states of the run given their whole width.
        run_partial: (nnz + n,) mass given to the next state of the run.
        run_row: (nnz + n,) the row of each run.
    """

    order: NDArray[np.intp]
    assigned: NDArray[np.float64]
    run_start: NDArray[np.int64]
    run_full: NDArray[np.int64]
    run_partial: NDArray[np.float64]
    run_row: NDArray[np.int64]


def _order(values: NDArray[np.float64], how: Resolution) -> NDArray[np.intp]:
    key = -values if how == "max" else values
    return np.argsort(key, kind="stable")


def _runs(
    bounds: SparseIntervals, pos: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Each row's explicit entries in order of preference, and the runs of implicit ones.

    ``pos`` is each state's position in the order. Returns the explicit entry at each
    sorted slot, then each run's first position, length and row: one run before every
    explicit entry, one after a row's last.
    """
    n = bounds.n_states
    csr = bounds.lower.explicit
    nnz = int(csr.indices.size)
    # Explicit entries of each row sorted by their position in the order (scipy sorts per row).
    by_pos = sp.csr_array(
        (np.arange(nnz, dtype=np.float64), pos[csr.indices], csr.indptr), shape=(n, n)
    )
    by_pos.has_sorted_indices = False
    by_pos.sort_indices()
    entry = by_pos.data.astype(np.int64)  # explicit entry at each sorted slot
    q = by_pos.indices.astype(np.int64)  # its position in the order
    rows = bounds.row_of
    first = np.ones(nnz, dtype=bool)
    first[1:] = rows[1:] != rows[:-1]
    previous = np.where(first, -1, np.concatenate([[-1], q[:-1]]))
    last = np.full(n, -1, dtype=np.int64)
    has = np.diff(csr.indptr) > 0
    last[has] = q[csr.indptr[1:][has] - 1]
    run_start = np.concatenate([previous + 1, last + 1])
    run_len = np.concatenate([q - previous - 1, n - 1 - last])
    run_row = np.concatenate([rows, np.arange(n, dtype=np.int64)])
    return entry, run_start, run_len, run_row


def greedy_plan(
    bounds: SparseIntervals,
    values: NDArray[np.float64],
    how: Resolution,
    order: NDArray[np.intp] | None = None,
) -> ExtremalPlan:
    """The greedy resolution of every row for ``values`` (or an explicit order of preference).

    Args:
        bounds: The intervals.
        values: (n,) the successor values.
        how: ``"max"`` or ``"min"``.
        order: The preference order, if not by ``values`` (ties).

    Returns:
        The plan: O(nnz + n) numbers.
    """
    n = bounds.n_states
    if order is None:
        order = _order(values, how)
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n, dtype=np.int64)
    csr = bounds.lower.explicit
    nnz = int(csr.indices.size)
    rows = bounds.row_of  # rows are unchanged by sorting within rows
    entry, run_start, run_len, run_row = _runs(bounds, pos)
    # Segments of each row in order: run, entry, run, entry, ..., final run. Slot of the run
    # before sorted entry s is 2 s + row; of the entry 2 s + row + 1; final run 2 indptr + row.
    slots = 2 * nnz + n
    run_slot = np.concatenate(
        [
            2 * np.arange(nnz, dtype=np.int64) + rows,
            2 * csr.indptr[1:].astype(np.int64) + np.arange(n, dtype=np.int64),
        ]
    )
    entry_slot = 2 * np.arange(nnz, dtype=np.int64) + rows + 1
    capacity = np.zeros(slots, dtype=_ACCUMULATOR)
    width = bounds.rest_width[run_row]
    capacity[run_slot] = run_len * width
    capacity[entry_slot] = bounds.width[entry]
    total = np.cumsum(capacity)
    row_first = 2 * csr.indptr[:-1].astype(np.int64) + np.arange(n, dtype=np.int64)
    row_base = total[row_first] - capacity[row_first]
    slot_row = np.empty(slots, dtype=np.int64)
    slot_row[run_slot] = run_row
    slot_row[entry_slot] = rows
    before = (total - capacity - row_base[slot_row]).astype(np.float64)
    mass = np.clip(bounds.budget[slot_row] - before, 0.0, capacity.astype(np.float64))
    mass[mass <= 4.0 * float(np.finfo(np.float64).eps) * max(n, 1)] = 0.0
    assigned = np.zeros(nnz)
    assigned[entry] = mass[entry_slot]
    run_mass = mass[run_slot]
    with np.errstate(divide="ignore", invalid="ignore"):
        full = np.where(width > 0.0, np.floor(run_mass / np.where(width > 0, width, 1.0)), 0.0)
    full = np.minimum(full, run_len).astype(np.int64)
    partial = np.where(full < run_len, np.clip(run_mass - full * width, 0.0, width), 0.0)
    return ExtremalPlan(
        order=order,
        assigned=assigned,
        run_start=run_start,
        run_full=full,
        run_partial=partial,
        run_row=run_row,
    )


def apply_plan(
    bounds: SparseIntervals, chosen: ExtremalPlan, values: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``M @ values`` for the extremal matrix ``M`` of a plan: O(nnz + n).

    Args:
        bounds: The intervals the plan is of.
        chosen: The plan.
        values: (n,) any vector.

    Returns:
        (n,) the product.
    """
    x = np.asarray(values, dtype=np.float64)
    n = bounds.n_states
    sorted_x = x[chosen.order]
    prefix = np.zeros(n + 1, dtype=_ACCUMULATOR)
    np.cumsum(sorted_x, dtype=_ACCUMULATOR, out=prefix[1:])
    csr = bounds.lower.explicit
    out = np.asarray(bounds.lower @ x, dtype=np.float64)
    out += np.bincount(bounds.row_of, weights=chosen.assigned * x[csr.indices], minlength=n)
    start, full = chosen.run_start, chosen.run_full
    stretch = (prefix[start + full] - prefix[start]).astype(np.float64)
    nxt = np.minimum(start + full, n - 1)
    runs = bounds.rest_width[chosen.run_row] * stretch + chosen.run_partial * sorted_x[nxt]
    out += np.bincount(chosen.run_row, weights=runs, minlength=n)
    return out


def sparse_robust_step(
    bounds: SparseIntervals, values: NDArray[np.float64], how: Resolution = "max"
) -> NDArray[np.float64]:
    """One robust backward step: per row the max (min) of ``p @ values`` over the intervals.

    Args:
        bounds: The intervals.
        values: (n,) or (n, m) successor values, one column per property.
        how: ``"max"`` or ``"min"``.

    Returns:
        Shaped like ``values``; equal to :func:`save_odd.engine.interval_step.robust_step` on
        the dense bounds.

    Example:
        >>> lo = SparseBound(sp.csr_array(np.diag([0.5, 1.0, 1.0])),
        ...                  np.array([0.1, 0.0, 0.0]))
        >>> hi = SparseBound(sp.csr_array(np.diag([0.7, 1.0, 1.0])), np.array([0.4, 0, 0]))
        >>> b = SparseIntervals.of(lo, hi)
        >>> sparse_robust_step(b, np.array([0.0, 1.0, 0.5]), "max").round(12).tolist()
        [0.45, 1.0, 0.5]
    """
    vals = np.asarray(values, dtype=np.float64)
    columns = vals[:, None] if vals.ndim == 1 else vals
    out = np.empty_like(columns)
    for j in range(columns.shape[1]):
        out[:, j] = apply_plan(bounds, greedy_plan(bounds, columns[:, j], how), columns[:, j])
    return out[:, 0] if vals.ndim == 1 else out


# -- robust until ------------------------------------------------------------------------------
def _distance(
    bounds: SparseIntervals, right: NDArray[np.bool_], left: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """Steps from each state to ``right`` through ``left`` states over possible edges (inf)."""
    distance = np.full(bounds.n_states, np.inf)
    frontier = np.asarray(right, dtype=bool).copy()
    level = 0
    while frontier.any():
        distance[frontier] = level
        level += 1
        frontier = bounds.reach(frontier) & left & np.isinf(distance)
    return distance


def _min_zero(
    bounds: SparseIntervals,
    transient: NDArray[np.bool_],
    zero: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """States from which some resolution avoids the target forever (the min prob0 set)."""
    inside = zero | transient
    while True:
        forced_out = (bounds.lower @ (~inside).astype(np.float64)) > 0.0
        room = bounds.upper @ inside.astype(np.float64) >= 1.0 - FEASIBILITY_TOLERANCE
        keep = zero | (transient & ~forced_out & room)
        if np.array_equal(keep, inside):
            return inside
        inside = keep


def _policy_values(
    bounds: SparseIntervals,
    chosen: ExtremalPlan,
    x: NDArray[np.float64],
    active: NDArray[np.bool_],
) -> NDArray[np.float64] | None:
    """Solve ``x = M x`` on the active states for the plan's matrix ``M`` (others fixed), or None.

    Iterative refinement from ``x``: the correction solves ``(I - M_AA) d = r`` by GMRES with
    products of the plan (O(nnz + n) each); None when it does not converge.
    """
    from scipy.sparse.linalg import LinearOperator, gmres

    idx = np.flatnonzero(active)
    n = bounds.n_states

    def product(d: NDArray[np.float64]) -> NDArray[np.float64]:
        full = np.zeros(n)
        full[idx] = np.ravel(d)
        return np.asarray(np.ravel(d) - apply_plan(bounds, chosen, full)[idx], dtype=np.float64)

    system = LinearOperator((idx.size, idx.size), matvec=product, dtype=np.float64)
    current = np.array(x, dtype=np.float64)
    for _ in range(4):
        residual = (apply_plan(bounds, chosen, current) - current)[idx]
        if float(np.max(np.abs(residual), initial=0.0)) <= 1e-15:
            break
        correction, info = gmres(system, residual, rtol=1e-10, atol=0.0, restart=60, maxiter=50)
        if info != 0 or not np.isfinite(correction).all():
            return None
        current[idx] += correction
    return current


def sparse_robust_until(
    bounds: SparseIntervals,
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    how: Resolution = "max",
) -> NDArray[np.float64]:
    """Max (min) of ``P(left U<=k right)`` over the intervals, from every state.

    As :func:`save_odd.engine.interval_step.robust_until`: bounded, k steps stopping at an
    exact fixed point, within the work limit; unbounded, the graph precomputation, robust value
    iteration to 1e-10, then the extremal matrix of the result evaluated (iterative refinement,
    matrix-free) and kept when it is a fixed point of the robust operator to 1e-12. The same
    evaluation is tried after 16, 32, 64, ... sweeps and ends the iteration once it is a fixed
    point (the greedy policy usually settles long before the values converge).

    Arguments, result and errors as that function's, with ``bounds`` (the intervals, a
    :class:`SparseIntervals`) for its ``lower`` and ``upper``; a negative step bound is an
    OptionError.
    """
    left = np.asarray(left, dtype=bool)
    right = np.asarray(right, dtype=bool)
    transient = left & ~right
    start = right.astype(np.float64)

    def step(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(transient, sparse_robust_step(bounds, x, how), start)

    if steps is not None:
        if steps < 0:
            raise OptionError(f"step bound must be >= 0, got {steps}")
        allowed = step_allowance(steps, bounds.work)
        x = start
        for _ in range(allowed):
            new = step(x)
            if np.array_equal(new, x):
                return x
            x = new
        if allowed < steps and not np.array_equal(step(x), x):
            raise steps_refused(f"robust {how} until", steps, allowed, bounds.work)
        return x
    distance = _distance(bounds, right, left)
    zero = np.isinf(distance)
    if how == "min":
        zero = _min_zero(bounds, transient & ~zero, ~transient & ~right) | zero
    active = transient & ~zero
    x = start.copy()
    if not active.any():
        return x
    attempt = _FIRST_POLISH
    for iteration in range(1, _VI_MAX_ITERATIONS + 1):
        new = np.where(active, sparse_robust_step(bounds, x, how), start)
        delta = float(np.max(np.abs(new - x))) if new.size else 0.0
        x = new
        if delta < _VI_TOLERANCE:
            break
        if iteration == attempt:  # policy iteration's shortcut: the greedy policy settles early
            attempt *= 2
            exact = _polished(bounds, x, how, active, start, distance)
            if exact is not None:
                return exact
    else:  # pragma: no cover - 1e6 sweeps only for pathological intervals
        raise LimitError("robust value iteration did not converge")
    exact = _polished(bounds, x, how, active, start, distance)
    return x if exact is None else exact


def _polished(
    bounds: SparseIntervals,
    x: NDArray[np.float64],
    how: Resolution,
    active: NDArray[np.bool_],
    start: NDArray[np.float64],
    distance: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """The exact values of an extremal policy when they are a robust fixed point, else None.

    Policy iteration from the greedy policy of ``x``: its values (evaluated exactly), the
    greedy policy of those, ... at most :data:`_POLICY_ROUNDS` times. Equal values (to 1e-10
    in the first round) are ordered by distance to the target, nearest first, so that a
    maximising policy does not pick a trap (an end component) among equally valued states.
    """
    values = x
    best: tuple[float, NDArray[np.float64]] | None = None
    for round_ in range(_POLICY_ROUNDS):
        # The first policy treats values within 1e-10 as ties (as the dense polish); the next
        # ones are exact improvements of the values just evaluated.
        rounded = np.round(values, 10) if round_ == 0 else values
        if how == "max":
            order = np.lexsort((distance, -rounded))
        else:
            order = np.lexsort((-distance, rounded))
        exact = _policy_values(
            bounds, greedy_plan(bounds, values, how, order=order), values, active
        )
        if exact is None or not np.all((exact >= -1e-9) & (exact <= 1.0 + 1e-9)):
            break  # no solution, or a policy trapped in an end component
        exact = np.where(active, exact, start)
        residual = np.where(active, sparse_robust_step(bounds, exact, how), start) - exact
        size = float(np.max(np.abs(residual)))
        if size <= _SETTLED:
            return np.asarray(exact, dtype=np.float64)
        if best is not None and size > 0.5 * best[0]:
            break  # the improvements stall at rounding
        if best is None or size < best[0]:
            best = (size, exact)
        values = exact
    if best is not None and best[0] <= _FIXED_POINT_TOLERANCE:
        return np.asarray(best[1], dtype=np.float64)
    return None
