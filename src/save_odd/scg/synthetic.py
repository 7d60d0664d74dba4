"""Random augmented SCGs with awkward features, for tests and benchmarks."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar, overload

import numpy as np
from numpy.typing import NDArray

from save_odd.errors import OptionError
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.model import AugmentedSCG

__all__ = ["RankOneModel", "counted_scg", "random_scg", "rank_one_scg"]

_T = TypeVar("_T")


def random_scg(
    seed: int,
    n: int,
    *,
    failures: int = 2,
    sparse: bool = False,
    successors: int = 10,
    density: float = 0.7,
    failure_weight: float = 0.1,
    failure_rates: tuple[float, ...] | None = None,
    sinks: int = 0,
    unreachable: int = 0,
    self_loops: int = 0,
    no_failure_rows: int = 0,
    attributes: bool = True,
) -> AugmentedSCG:
    """A random augmented SCG with ``n`` situations ``s1..sn`` and failures ``f1..``.

    Args:
        seed: Random seed (the model is a pure function of the arguments).
        n: Number of situations (>= 1).
        failures: Number of failure states.
        sparse: About ``successors`` non-zeros per row instead of a dense matrix.
        successors: Successors per situation in the sparse variant.
        density: Fraction of non-zero entries in the dense variant.
        failure_weight: Scale of the (unnormalised) weights towards failures.
        failure_rates: If given (one per failure, summing to below 2/3), every situation but
            the self-loop and no-failure ones moves to failure ``j`` with probability
            ``failure_rates[j]`` times a uniform factor in [0.5, 1.5] (overrides
            ``failure_weight``); its situation successors share the rest, or, where it has
            none, the rest is a self-loop.
        sinks: Situations made sinks with ``with_sinks``.
        unreachable: Situations no other situation moves to.
        self_loops: Situations whose row is a self-loop with probability 1.
        no_failure_rows: Situations with probability 0 towards every failure.
        attributes: Add labels ``ttc=short`` (about 30 %) and ``out_of_odd`` (about 10 %).

    Returns:
        The model (dense or CSR storage as :meth:`AugmentedSCG.from_matrix` chooses).

    Raises:
        OptionError: ``failure_rates`` has not one rate per failure, or rates that could
            leave a row with negative mass.

    Example:
        >>> random_scg(0, 3).n_states
        5
    """
    _check_failure_rates(failure_rates, failures)
    rng = np.random.default_rng(seed)
    size = n + failures
    if sparse:
        rows, cols = _observed_successors(rng, n, failures, min(size, successors), None)
        vals = rng.random(rows.size) + 0.01
        P = sp.coo_array((vals, (rows, cols)), shape=(size, size)).toarray()
    else:
        P = rng.random((size, size))
        P[rng.random((size, size)) >= density] = 0.0
    P[:, n:] *= failure_weight
    picks = rng.permutation(n)
    groups = np.split(picks, np.cumsum([unreachable, self_loops, no_failure_rows]))
    P[:n, groups[0]] = 0.0
    P[groups[1]] = 0.0
    P[groups[1], groups[1]] = 1.0
    P[groups[2], n:] = 0.0
    empty = np.flatnonzero(P[:n].sum(axis=1) == 0.0)
    P[empty, empty] = 1.0
    P[:n] /= P[:n].sum(axis=1, keepdims=True)
    if failure_rates is not None:
        fixed = np.concatenate([groups[1], groups[2]])
        _set_failure_rates(P, n, np.asarray(failure_rates, dtype=np.float64), fixed, rng)
    states = [f"s{i + 1}" for i in range(n)] + [f"f{j + 1}" for j in range(failures)]
    labels = _random_labels(rng, states, n) if attributes else None
    matrix = sp.csr_array(P) if sparse else P
    scg = AugmentedSCG.from_matrix(matrix, states=states, failures=states[n:], labels=labels)
    if sinks:
        chosen = rng.choice(n, size=min(sinks, n), replace=False)
        scg = scg.with_sinks([states[i] for i in chosen])
    return scg


def _random_labels(rng: np.random.Generator, states: list[str], n: int) -> dict[str, list[str]]:
    """Labels ``ttc=short`` on about 30 % of the ``n`` situations, ``out_of_odd`` on 10 %."""
    return {
        "ttc=short": [states[i] for i in np.flatnonzero(rng.random(n) < 0.3)],
        "out_of_odd": [states[i] for i in np.flatnonzero(rng.random(n) < 0.1)],
    }


def _check_failure_rates(failure_rates: tuple[float, ...] | None, failures: int) -> None:
    """One rate per failure, none negative, summing to below 2/3 (None: nothing to check)."""
    if failure_rates is not None and (
        len(failure_rates) != failures
        or min(failure_rates, default=0.0) < 0.0
        or 1.5 * sum(failure_rates) >= 1.0
    ):
        raise OptionError(
            f"failure_rates must be {failures} rates >= 0 summing to below 2/3, "
            f"got {failure_rates!r}"
        )


def _set_failure_rates(
    P: NDArray[np.float64],
    n: int,
    rates: NDArray[np.float64],
    fixed: NDArray[np.int64],
    rng: np.random.Generator,
) -> None:
    """Each situation but ``fixed`` moves to failure ``j`` with ``rates[j]`` times U(0.5, 1.5).

    Its situation successors share the rest, in proportion; a row whose weights all went to
    failures keeps the rest on itself. ``P`` is changed in place.
    """
    scaled = rates[None, :] * rng.uniform(0.5, 1.5, size=(n, rates.size))
    moving = np.ones(n, dtype=bool)
    moving[fixed] = False  # absorbing situations stay absorbing, failure-free ones free
    mass = P[:n, :n].sum(axis=1, keepdims=True)
    rest = np.where(mass > 0.0, P[:n, :n] / np.where(mass > 0.0, mass, 1.0), np.eye(n))
    P[:n, :n] = np.where(
        moving[:, None], rest * (1.0 - scaled.sum(axis=1, keepdims=True)), P[:n, :n]
    )
    P[:n, n:] = np.where(moving[:, None], scaled, 0.0)


def counted_scg(seed: int, n: int, estimator: str = "bayes", scale: int = 40) -> AugmentedSCG:
    """A model learnt from counts proportional to a random SCG's rows (it has intervals).

    Args:
        seed: Random seed (the model is a pure function of the arguments).
        n: Number of situations (>= 1).
        estimator: ``bayes`` or ``mle``.
        scale: Rows have between 3 and ``scale - 1`` observed transitions.

    Returns:
        The model, with counts, a ``ttc=short`` label and some self-loop, failure-free and
        unreachable situations.

    Example:
        >>> counted_scg(0, 3).counts is not None
        True
    """
    base = random_scg(seed, n, self_loops=seed % 2, no_failure_rows=seed % 3, unreachable=1)
    rng = np.random.default_rng(seed)
    totals = rng.integers(3, scale, size=(base.n_states, 1))
    counts = np.round(base.dense_matrix() * totals)
    counts[base.n_situations :] = 0.0
    labels = {
        k: [base.states[int(i)] for i in np.flatnonzero(base.label(k))] for k in ["ttc=short"]
    }
    return AugmentedSCG.from_counts(
        counts,
        situations=base.situations,
        failures=base.failures,
        estimator="mle" if estimator == "mle" else "bayes",
        labels=labels,
    )


class _FromBase(Generic[_T]):
    """A read-only attribute of a :class:`RankOneModel` that is its base's of the same name."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, model: None, owner: type) -> _FromBase[_T]: ...

    @overload
    def __get__(self, model: RankOneModel, owner: type | None = None) -> _T: ...

    def __get__(self, model: RankOneModel | None, owner: type | None = None) -> _T | _FromBase[_T]:
        if model is None:  # on the class: the descriptor itself
            return self
        value: _T = getattr(model.base, self.name)
        return value


@dataclass(frozen=True, eq=False)
class RankOneModel:
    """A model over a :class:`~save_odd.scg.lowrank.SparsePlusRankOne` matrix, for tests.

    The states, names, labels and sinks are those of ``base`` (an augmented SCG on the same
    states whose own matrix is not used); ``matrix`` is the transition matrix. It has what
    the engine's checks, :class:`~save_odd.engine.sinking.SinkChecker` and synthesis read
    from a model, so the rank-one kernels can be tested on models of any size.

    Attributes:
        base: The states, labels and sinks.
        matrix: The transition matrix ``S + u v^T`` (failures and sinks absorbing).
    """

    base: AugmentedSCG
    matrix: SparsePlusRankOne

    situations = _FromBase[Sequence[str]]()
    """Situation ids."""
    failures = _FromBase[tuple[str, ...]]()
    """Failure names."""
    states = _FromBase[Sequence[str]]()
    """Situations then failures."""
    n_states = _FromBase[int]()
    """Number of states."""
    n_situations = _FromBase[int]()
    """Number of situations."""
    names = _FromBase[Sequence[str]]()
    """Situation names."""
    sinks = _FromBase[tuple[str, ...]]()
    """Situations sunk."""
    labels = _FromBase[Mapping[str, NDArray[np.bool_]]]()
    """Every label's mask."""

    def label(self, name: str) -> NDArray[np.bool_]:
        """One label's mask."""
        return self.base.label(name)

    def index(self, state: str) -> int:
        """A state's index by id or name."""
        return self.base.index(state)

    def with_sinks(self, sinks: Iterable[str]) -> RankOneModel:
        """A copy with more situations sunk (their rows made self-loops of 1)."""
        base = self.base.with_sinks(sinks)
        new = [self.index(s) for s in base.sinks if s not in self.base.sinks]
        return RankOneModel(base, self.matrix.with_absorbing(np.asarray(new, dtype=np.int64)))


def _observed_successors(
    rng: np.random.Generator, n: int, failures: int, k: int, band: int | None
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Rows and columns of ``k`` observed successors per situation (``band``: near ones)."""
    size = n + failures
    if band is None:
        cols = np.concatenate([rng.choice(size, size=k, replace=False) for _ in range(n)])
        return np.repeat(np.arange(n), k), cols
    width = min(n, 2 * band + 1)
    k = min(k, width + 1)
    near = [
        min(max(0, i - band), n - width) + rng.choice(width, size=k - 1, replace=False)
        for i in range(n)
    ]
    far = n + rng.integers(0, max(1, failures), size=(n, 1 if failures else 0))
    cols = np.concatenate([np.stack(near), far], axis=1).ravel()
    return np.repeat(np.arange(n), cols.size // max(1, n)), cols


def rank_one_scg(
    seed: int,
    n: int,
    *,
    failures: int = 2,
    successors: int = 5,
    alpha: float = 0.5,
    support: int | None = None,
    prior_rows: float = 1.0,
    unseen: int = 0,
    sinks: int = 0,
    band: int | None = None,
) -> RankOneModel:
    """A random Bayes-estimated model in its rank-one form ``diag(w) C + (alpha w) v^T``.

    Row ``i`` of a situation is ``(c_i + alpha v) / (n_i + alpha |v|)``: random counts ``c_i``
    on about ``successors`` states, the prior's ``alpha`` on every state in the support ``v``
    (the first ``support`` states after a random permutation, all of them when None, every
    failure included). Failure rows are self-loops.

    Args:
        seed: Random seed (the model is a pure function of the arguments).
        n: Situations ``s1..sn``.
        failures: Failures ``f1..``.
        successors: Observed successors per situation (at most).
        alpha: The prior's weight per state.
        support: States the prior covers (None: all), failures always among them.
        prior_rows: Fraction of situations with the prior (the others are counts only).
        unseen: Situations with no counts (their row is the prior alone).
        sinks: Situations sunk (with ``with_sinks``).
        band: Observed successors of ``s_i`` among ``s_(i-band) .. s_(i+band)`` and one
            failure (as an ODD of ordered attributes has them; a sparse LU of such a model
            stays sparse), instead of anywhere.

    Returns:
        The model; ``model.matrix.toarray()`` is its dense twin.

    Example:
        >>> m = rank_one_scg(0, 4)
        >>> bool(np.allclose(m.matrix.row_sums(), 1.0))
        True
    """
    rng = np.random.default_rng(seed)
    size = n + failures
    rows, cols = _observed_successors(rng, n, failures, min(size, successors), band)
    counts = sp.csr_array(
        (rng.integers(1, 20, size=rows.size).astype(np.float64), (rows, cols)), shape=(size, size)
    )
    empty = rng.permutation(n)[: min(unseen, n)]
    counts = sp.csr_array(
        sp.diags_array(np.isin(np.arange(size), empty, invert=True).astype(np.float64)) @ counts
    )
    weights = np.ones(size)
    if support is not None:  # the first states of a random order, and every failure
        weights[:n] = 0.0
        weights[rng.permutation(n)[: max(0, support - failures)]] = 1.0
    with_prior = np.zeros(size, dtype=bool)
    with_prior[:n] = rng.random(n) < prior_rows
    with_prior[empty] = True
    totals = np.asarray(counts.sum(axis=1)).ravel()
    mass = totals + np.where(with_prior, alpha * weights.sum(), 0.0)
    w = np.divide(1.0, mass, out=np.zeros(size), where=mass > 0.0)
    loops = sp.csr_array(
        (np.ones(failures), (np.arange(n, size), np.arange(n, size))), shape=(size, size)
    )
    op = SparsePlusRankOne.uniform(
        sp.diags_array(w) @ counts + loops, np.where(with_prior, alpha * w, 0.0), weights=weights
    )
    states = [f"s{i + 1}" for i in range(n)] + [f"f{j + 1}" for j in range(failures)]
    labels = _random_labels(rng, states, n)
    identity = sp.eye_array(size, format="csr")
    base = AugmentedSCG.from_matrix(identity, states=states, failures=states[n:], labels=labels)
    model = RankOneModel(base, op)
    if sinks:
        model = model.with_sinks(
            [states[i] for i in rng.choice(n, size=min(sinks, n), replace=False)]
        )
    return model
