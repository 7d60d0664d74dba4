"""Explanations: the most probable paths to the target and the sensitivity to each transition."""

from __future__ import annotations

import builtins
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from save_odd.analysis.gradient import BLOCK_ENTRIES, LowRankGradient, top_transitions
from save_odd.analysis.paths import MAX_EXPANSIONS, PathSearch, search_paths
from save_odd.engine.budget import format_bytes, require_memory, step_allowance, steps_refused
from save_odd.engine.check import PropertyLike, normalise_properties
from save_odd.engine.graph import prob01, transition_graph
from save_odd.engine.native import expected_visits, step_work, unbounded_until
from save_odd.errors import LimitError, OptionError
from save_odd.pctl.ast import Next, Property
from save_odd.pctl.evaluate import state_mask, until_masks
from save_odd.scg import AugmentedSCG

if TYPE_CHECKING:
    from save_odd.engine.native import Matrix

__all__ = [
    "MAX_EXPANSIONS",
    "MAX_ITERATE_BYTES",
    "Explanation",
    "LowRankGradient",
    "PathShare",
    "Transition",
    "explain",
    "sensitivity_factors",
]

MAX_ITERATE_BYTES = 256 * 2**20
"""The most memory a bounded explanation's stored iterates (one per horizon) may take."""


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
        states: The state names (rows and columns of the sensitivity).
        matrix: The model's transition matrix, in its own storage (dense, CSR or rank-one).
        gradient: d value / d P[i, j] as low-rank factors (each entry perturbed freely, the
            row not renormalised); :attr:`sensitivity` is its dense form.
        paths_complete: False when the path search stopped at its budget before finding
            the paths asked for (more probable paths than those listed, or any, may exist).
        expansions: The prefixes the path search extended.
    """

    property: Property
    situation: str
    value: float
    event: float
    paths: tuple[PathShare, ...]
    states: Sequence[str]
    matrix: Any = field(repr=False)
    gradient: LowRankGradient = field(repr=False)
    paths_complete: bool = True
    expansions: int = 0

    @builtins.property  # ``property`` is a field here
    def sensitivity(self) -> NDArray[np.float64]:
        """(n, n) d value / d P[i, j], dense (checked against the memory first)."""
        return self.gradient.toarray()

    def helpful(self, count: int = 5) -> list[Transition]:
        """The existing transitions whose change would help the property most.

        Ranked by ``|shift|``, the effect of moving a little of the row's mass onto that
        transition while the row stays stochastic (the raw derivatives are all positive for a
        reachability target, so they cannot tell which transitions to make rarer), over the
        transitions with positive probability. The change that helps lowers the value for an
        upper bound (``<``, ``<=``, and ``P=?``, read as a failure probability) and raises it
        for a lower bound. The gradient is never formed: see
        :func:`~save_odd.analysis.gradient.top_transitions`.

        Args:
            count: How many to list.

        Returns:
            The transitions, most helpful first (ties in row-major order).
        """
        lower_is_better = self.property.op not in (">", ">=")
        out = []
        for t in top_transitions(self.matrix, self.gradient, count):
            helps_by_decrease = (t.shift > 0) == lower_is_better
            out.append(
                Transition(
                    source=self.states[t.source],
                    target=self.states[t.target],
                    probability=t.probability,
                    derivative=t.derivative,
                    change="decrease" if helps_by_decrease else "increase",
                    shift=t.shift,
                )
            )
        return out

    def to_dict(self, transitions: int = 10) -> dict[str, Any]:
        """Plain data: value, paths, whether their search completed, the helpful transitions.

        Args:
            transitions: How many of the most helpful transitions to list.

        Returns:
            A JSON-ready dict.
        """
        return {
            "property": str(self.property),
            "situation": self.situation,
            "value": self.value,
            "event": self.event,
            "paths": [
                {"states": list(p.states), "probability": p.probability, "share": p.share}
                for p in self.paths
            ],
            "paths_complete": self.paths_complete,
            "path_expansions": self.expansions,
            "helpful": [t.__dict__ for t in self.helpful(transitions)],
        }


def sensitivity_factors(
    matrix: Matrix,
    left: NDArray[np.bool_],
    right: NDArray[np.bool_],
    steps: int | None,
    source: int,
) -> tuple[float, LowRankGradient]:
    """``P(left U<=k right)`` from ``source`` and its gradient in every ``P[i, j]``, as factors.

    Bounded, one backward pass (values ``x_t`` for every remaining horizon t) and one forward
    pass (``f_t``: the probability of being at a ``left & !right`` state at time t, target
    not yet reached): ``d v / d P[i, j] = sum_t f_t[i] x_{k-1-t}[j]``, so the factors are
    the pairs ``(f_t, x_{k-1-t})`` (fewer past the fixed points, see :func:`_gradient`).
    Unbounded, with the prob0/prob1 sets held fixed: ``d v / d P[i, j] = z_i x_j`` for the
    undecided states i, ``z`` the expected visits solving ``(I - A)^T z = e_source``: rank
    one. Each entry is perturbed on its own, the row not renormalised; a stochastic change of
    row i by ``e`` has the effect ``e @ grad[i]``. The matrix is used in its own storage (a
    rank-one model's included) and never densified.

    Args:
        matrix: (n, n) transition matrix: dense, CSR or rank-one.
        left: (n,) φ1 states.
        right: (n,) φ2 states.
        steps: The horizon k, or None for unbounded.
        source: The initial state.

    Returns:
        ``(value, gradient)``; ``gradient.toarray()`` is the dense (n, n) gradient (its
        memory checked first).

    Example:
        >>> P = np.array([[0.5, 0.3, 0.2], [0, 1, 0], [0, 0, 1]])
        >>> v, g = sensitivity_factors(P, np.ones(3, bool), np.array([False, False, True]), 2, 0)
        >>> round(v, 12), g.toarray()[0].round(12).tolist()
        (0.3, [0.2, 0.0, 1.5])
    """
    n = matrix.shape[0]
    left = np.asarray(left, dtype=bool)
    right = np.asarray(right, dtype=bool)
    transient = left & ~right
    held = right.astype(np.float64)
    if steps is not None:
        if steps < 0:
            raise OptionError(f"step bound must be >= 0, got {steps}")
        xs = _backward(matrix, transient, held, steps)
        value = float(xs[-1][source])
        if steps == 0 or not transient[source]:
            return value, LowRankGradient.zeros(n)
        factors = _gradient(matrix, transient, source, xs, steps)
        factors.left[:, ~transient] = 0.0
        return value, factors
    x = unbounded_until(matrix, left, right)[:, 0]
    zero, one = prob01(transition_graph(matrix), left, right)
    maybe = ~zero & ~one
    value = float(x[source])
    if not maybe[source]:
        return value, LowRankGradient.zeros(n)
    index = np.flatnonzero(maybe)
    z = np.zeros((1, n))
    z[0, index] = expected_visits(matrix, index, source)
    return value, LowRankGradient(z, x[None, :].copy())


def _backward(
    matrix: Matrix, transient: NDArray[np.bool_], held: NDArray[np.float64], steps: int
) -> list[NDArray[np.float64]]:
    """``x_0 .. x_T``: the values for horizons 0 to ``steps``, or to an exact fixed point ``T``.

    Where ``x_T`` equals ``x_(T-1)`` the list stops: every later horizon has that value.
    """
    work = step_work(matrix, 1)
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
    matrix: Matrix,
    transient: NDArray[np.bool_],
    source: int,
    xs: list[NDArray[np.float64]],
    steps: int,
) -> LowRankGradient:
    """``sum_t f_t x_(k-1-t)^T`` over ``t < k`` (``f_t`` the forward mass), as factor pairs.

    ``x_j`` is ``xs[min(j, T)]``; the terms whose ``x`` is the fixed point ``xs[T]`` sum their
    ``f_t`` first (one pair), and once ``f`` itself stops changing (often at exactly 0) the
    rest of the sum is counted rather than iterated (one more pair), so a huge ``k`` costs no
    more than the steps to the two fixed points, and the pairs are at most ``T + 2``.
    """
    n = matrix.shape[0]
    last = len(xs) - 1  # x_j = xs[min(j, last)]
    head = steps - last  # t < head pair with xs[last] (none when no fixed point came)
    total = np.zeros(n)  # sum of f_t over t < head
    rows: list[NDArray[np.float64]] = []
    cols: list[NDArray[np.float64]] = []
    f = np.zeros(n)
    f[source] = 1.0
    work = step_work(matrix, 1)
    allowed = step_allowance(steps, work)
    t = 0
    while t < steps:
        if t < head:
            total += f
        else:
            rows.append(f)
            cols.append(xs[steps - 1 - t])
        if t + 1 == steps:
            break
        if t + 1 >= allowed:
            raise steps_refused("explain (forward mass)", steps, allowed, work)
        new = np.where(transient, f @ matrix, 0.0)
        t += 1
        if np.array_equal(new, f):  # f_t = f for every later t: count the remaining terms
            total += max(0, head - t) * f
            first = max(t, head)  # the first remaining t pairing with a stored x
            if first < steps:
                rows.append(f)
                cols.append(np.sum(xs[: steps - first], axis=0))  # x_(k-1-t), t = first .. k-1
            break
        f = new
    if head > 0:
        rows.append(total)
        cols.append(xs[last])
    if not rows:
        return LowRankGradient.zeros(n)
    return LowRankGradient(np.stack(rows), np.stack(cols))


def _required_bytes(n: int, steps: int | None, work: int) -> int:
    """What :func:`explain` allocates at most besides the model: iterates, factors, blocks."""
    if steps is None:
        vectors = 16
    else:
        cap = max(1, MAX_ITERATE_BYTES // (8 * max(1, n)))
        vectors = 3 * (min(steps, cap, step_allowance(steps, work)) + 3)
    return 8 * n * vectors + 6 * 8 * min(n * n, BLOCK_ENTRIES)


def _asked(
    scg: AugmentedSCG, property: PropertyLike, situation: str, paths: int
) -> tuple[Property, int]:
    """The one property :func:`explain` is asked about and the index of its situation."""
    props = normalise_properties(property)
    if len(props) != 1:
        raise OptionError(f"explain takes one property, got {len(props)}")
    if paths < 0:
        raise OptionError(f"paths must be >= 0, got {paths}")
    source = scg.index(situation)
    if source >= scg.n_situations:
        raise OptionError(f"{situation!r} is a failure state, not a situation")
    return props[0], source


def _explain_next(
    scg: AugmentedSCG, path: Next, source: int, paths: int
) -> tuple[float, float, LowRankGradient, PathSearch]:
    """``X φ`` from ``source``: value, event, gradient (one row: ``source``'s) and paths."""
    n, matrix = scg.n_states, scg.matrix
    target = state_mask(path.arg, scg)
    event = float((matrix @ target.astype(np.float64))[source])
    unit = np.zeros((1, n))
    unit[0, source] = 1.0
    gradient = LowRankGradient(unit, target.astype(np.float64)[None, :])
    search = search_paths(
        matrix, np.ones(n, dtype=bool), target, 1, source, paths, exact_steps=True
    )
    return event, event, gradient, search


def _explain_until(
    scg: AugmentedSCG, prop: Property, source: int, paths: int, max_expansions: int
) -> tuple[float, float, LowRankGradient, PathSearch]:
    """An until (or its complement, ``G``) from ``source``: value, event, gradient and paths."""
    matrix = scg.matrix
    left, right, steps, complement = until_masks(prop, scg)
    event, gradient = sensitivity_factors(matrix, left, right, steps, source)
    search = search_paths(matrix, left, right, steps, source, paths, max_expansions=max_expansions)
    if complement:
        return 1.0 - event, event, gradient.negated(), search
    return event, event, gradient, search


def explain(
    scg: AugmentedSCG,
    property: PropertyLike,
    situation: str,
    paths: int = 5,
    *,
    max_expansions: int = MAX_EXPANSIONS,
) -> Explanation:
    """Explain one situation's value: its most probable paths and its sensitivities.

    The model's matrix is used in its own storage (dense, CSR or rank-one, never
    densified), the sensitivities kept as low-rank factors (:class:`LowRankGradient`), so
    memory grows with the states times the horizon's iterates, not with their square; it is
    checked before anything is allocated. The path search is bounded by ``max_expansions``
    (its memory too) and says when it stopped there (:attr:`Explanation.paths_complete`).

    Args:
        scg: The augmented SCG.
        property: One property (text or parsed).
        situation: The situation (id or name).
        paths: How many paths to list.
        max_expansions: Budget of the path search (see :func:`search_paths`).

    Returns:
        The :class:`Explanation`.

    Raises:
        SaveOddError: More than one property, a negative ``paths``, or a failure state given
            as the situation.
        UnknownStateError: The situation is not in the model.
        LimitError: More memory than is available, or a step bound past the work limit.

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
    prop, source = _asked(scg, property, situation, paths)
    n = scg.n_states
    matrix = scg.matrix
    bound = None if isinstance(prop.path, Next) else until_masks(prop, scg)[2]
    require_memory(
        f"explain on {n} states (iterates, gradient factors and ranking blocks)",
        _required_bytes(n, bound, step_work(matrix, 1)),
    )
    if isinstance(prop.path, Next):
        value, event, gradient, search = _explain_next(scg, prop.path, source, paths)
    else:
        value, event, gradient, search = _explain_until(scg, prop, source, paths, max_expansions)
    names = scg.states
    shares = tuple(
        PathShare(
            states=tuple(names[i] for i in path),
            probability=prob,
            share=prob / event if event > 0 else 0.0,
        )
        for path, prob in search.paths
    )
    return Explanation(
        property=prop,
        situation=scg.situations[source],
        value=value,
        event=event,
        paths=shares,
        states=names,
        matrix=matrix,
        gradient=gradient,
        paths_complete=search.complete,
        expansions=search.expansions,
    )
