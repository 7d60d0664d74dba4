"""The augmented Situation Coverage Grid: situations plus absorbing failure states."""

from __future__ import annotations

from collections.abc import Callable, Container, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from save_odd.errors import (
    ModelError,
    ObservationError,
    OptionError,
    UnknownLabelError,
    UnknownStateError,
)
from save_odd.io.memory import require_memory
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.odd import ODD
from save_odd.scg.estimators import (
    STOCHASTIC_TOLERANCE,
    EstimatorConfig,
    EstimatorName,
    Matrix,
    PriorSupport,
    PseudoCounts,
    UnseenPolicy,
    estimate_matrix,
    estimate_row,
    estimate_rows,
    make_pseudo_counts,
    observed_support,
    possible_support,
    validate_stochastic,
    with_failures,
)
from save_odd.scg.intervals import IntervalBound, Simultaneity, transition_intervals
from save_odd.scg.labels import LabelMasks
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.states import (
    GridStates,
    StateIndex,
    chained,
    fast_members,
    on_grid,
    repeated,
)
from save_odd.scg.storage import (
    DENSE_DENSITY,
    DENSE_STATES,
    Counts,
    Layout,
    checked_counts,
    choose_storage,
    count_row,
    count_storage,
    make_absorbing,
    replace_count_row,
    replace_csr_rows,
    row_entries,
    storage_layout,
    top_transitions,
)

if TYPE_CHECKING:
    import pandas as pd


__all__ = [
    "DENSE_DENSITY",
    "DENSE_STATES",
    "PRIOR_DOMINATED_SHOWN",
    "AugmentedSCG",
    "Counts",
    "Layout",
    "choose_storage",
    "count_storage",
    "register_io",
    "storage_layout",
]

PRIOR_DOMINATED_SHOWN = 5
"""How many prior-dominated situations a summary names (the count covers them all)."""

_READERS_AND_WRITERS: dict[str, Callable[..., Any]] = {}
"""The free functions behind the model's I/O delegates (``load``, ``save``, ``from_csv``,
``from_traces``), by name. The model does no I/O and imports no reader or writer: the modules
that define them register them here (:func:`register_io`) when imported, which
:mod:`save_odd.scg` does before any of its modules can be used, so that no module of the
package both imports the model and is imported by it."""


def register_io(function: Callable[..., Any]) -> None:
    """Back the model's I/O delegate of the same name with ``function`` (a reader or writer)."""
    _READERS_AND_WRITERS[function.__name__] = function


def _delegate(name: str) -> Callable[..., Any]:
    try:
        return _READERS_AND_WRITERS[name]
    except KeyError:  # pragma: no cover - save_odd.scg registers every one on import
        raise ModelError(f"no {name} registered: import save_odd.scg first") from None


@dataclass(frozen=True, eq=False)
class AugmentedSCG:
    """An augmented SCG: a DTMC over situations (grid order) then failures (declared order).

    Failure states are absorbing. Every situation's DTMC is this matrix with that situation as
    the initial state. Operations that change the model (``observe``, ``with_sinks``) return a
    new one.

    Attributes:
        situations: situation ids, e.g. ``("s1", ..., "sN")``; when they are the ODD's grid,
            a :class:`~save_odd.scg.states.GridStates` that makes each id when read.
        failures: failure names, e.g. ``("f1", "f2")``.
        matrix: row-stochastic transition matrix over ``states``: numpy, scipy CSR, or
            :class:`~save_odd.scg.lowrank.SparsePlusRankOne` (the uniform prior of a big model).
        counts: observed transition counts (float for forgetting; dense or CSR, as
            :func:`storage_layout` says), or None.
        names: human-readable situation names (``attr=value,...``), same order as situations
            (the grid's, lazily, as ``situations``).
        extra_labels: named sets of states beyond the built-in ones (e.g. ``out_of_odd``).
        sinks: situations made absorbing by synthesis, in the order they were sunk.
        estimator: how ``counts`` became ``matrix`` (None when built from probabilities).
        unseen: situations never left in the data (their row follows ``estimator.unseen``).
        odd: the ODD the situations come from, when known (adds attribute labels).
        prior: informative prior for a Bayesian estimator, when used, in its own storage: its
            situation rows (situations x states, ndarray or CSR), or the prior model's square
            sparse plus rank-one matrix (whose situation rows are used).
        out_of_odd_rows: trace rows that fell outside the ODD when learning.
    """

    situations: Sequence[str]
    failures: tuple[str, ...]
    matrix: Matrix = field(repr=False)
    counts: Counts | None = field(default=None, repr=False)
    names: Sequence[str] = ()
    extra_labels: Mapping[str, frozenset[str]] = field(default_factory=dict)
    sinks: tuple[str, ...] = ()
    estimator: EstimatorConfig | None = None
    unseen: tuple[str, ...] = ()
    odd: ODD | None = field(default=None, repr=False)
    prior: Matrix | None = field(default=None, repr=False)
    out_of_odd_rows: int = 0

    def __post_init__(self) -> None:
        grid = self.odd.grid if self.odd is not None else None
        object.__setattr__(self, "situations", on_grid(self.situations, grid, "id"))
        if self.names:
            object.__setattr__(self, "names", on_grid(self.names, grid, "name"))
        states = self.states
        dup = repeated(states)
        if dup:
            raise ModelError(f"state names must be unique, repeated: {dup}")
        if self.matrix.shape != (len(states), len(states)):
            raise ModelError(
                f"matrix has shape {self.matrix.shape}, expected {(len(states), len(states))}"
            )
        self._store()
        if not self.names:
            object.__setattr__(self, "names", self.situations)
        elif len(self.names) != len(self.situations):
            raise ModelError("names must give one name per situation")
        known = fast_members(states) if self.extra_labels else ()
        for label, members in self.extra_labels.items():
            unknown = sorted(s for s in members if s not in known)
            if unknown:
                raise UnknownStateError(f"label {label!r} names unknown states {unknown}")
        _check_names(self)
        _check_absorbing(self)

    def _store(self) -> None:
        """Store the arrays as the engine multiplies them, read-only."""
        # Every model, however made (and every copy with sinks or observations), is stored as
        # the engine multiplies it: the engine's auto layout never converts a model's matrix.
        object.__setattr__(self, "matrix", choose_storage(self.matrix))
        if self.counts is not None:
            object.__setattr__(self, "counts", count_storage(self.counts))
        for arr in (self.matrix, self.counts, self.prior):
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)  # frozen model: changes go through new models

    def _derive(self, **changes: Any) -> AugmentedSCG:
        """A copy with some fields changed but the same states, names and labels.

        The checks of those (each O(states) in Python) are not repeated; the storage and the
        absorbing rows are. The lookup and support caches are shared.
        """
        out = object.__new__(type(self))
        for f in fields(self):
            object.__setattr__(out, f.name, changes.get(f.name, getattr(self, f.name)))
        out._store()
        _share_caches(self, out, ("states", "_index", "_possible"))
        _check_absorbing(out, out._index)
        return out

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_matrix(
        cls,
        P: Matrix | Sequence[Sequence[float]],
        *,
        states: Sequence[str],
        failures: Sequence[str] = (),
        labels: Mapping[str, Iterable[str]] | None = None,
        names: Sequence[str] | None = None,
        odd: ODD | None = None,
    ) -> AugmentedSCG:
        """Build from explicit probabilities; rows must be stochastic within 1e-9.

        ``states`` lists every state; those named in ``failures`` are moved last and made
        absorbing whatever their rows say (the authors' count files leave them all zero).
        """
        states_t = tuple(str(s) for s in states)
        failures_t = tuple(str(f) for f in failures)
        missing = [f for f in failures_t if f not in states_t]
        if missing:
            raise UnknownStateError(f"failures {missing} are not among the states")
        situations = tuple(s for s in states_t if s not in failures_t)
        order = situations + failures_t
        matrix: Matrix
        if isinstance(P, SparsePlusRankOne):
            matrix = P
        elif issparse(P):
            matrix = sp.csr_array(P, dtype=np.float64)
        else:
            matrix = np.array(P, dtype=np.float64)
        if matrix.ndim != 2 or matrix.shape != (len(states_t), len(states_t)):
            raise ModelError(
                f"matrix has shape {matrix.shape}, expected {(len(states_t), len(states_t))}"
            )
        if order != states_t:  # reorder so failures come last
            position = {s: i for i, s in enumerate(states_t)}
            perm = np.array([position[s] for s in order], dtype=np.int64)
            if isinstance(matrix, SparsePlusRankOne):
                matrix = matrix.restricted(perm)
            else:
                matrix = matrix[perm][:, perm]
        validate_stochastic(matrix, order, n_rows=len(situations))
        matrix = _absorbing_failures(matrix, len(situations))
        return cls(
            situations=situations,
            failures=failures_t,
            matrix=matrix,
            names=_listed(names),
            extra_labels={k: frozenset(v) for k, v in (labels or {}).items()},
            odd=odd,
        )

    @classmethod
    def from_counts(
        cls,
        counts: npt.ArrayLike | sp.sparray | sp.spmatrix,
        *,
        situations: Sequence[str],
        failures: Sequence[str] = (),
        estimator: EstimatorName = "bayes",
        alpha: float = 1.0,
        unseen: UnseenPolicy = "self-loop",
        prior: AugmentedSCG | None = None,
        prior_weight: float | None = None,
        names: Sequence[str] | None = None,
        labels: Mapping[str, Iterable[str]] | None = None,
        odd: ODD | None = None,
        out_of_odd_rows: int = 0,
        prior_support: PriorSupport = "all",
        layout: Layout | None = None,
    ) -> AugmentedSCG:
        """Estimate the model from a (states x states) count matrix, dense or any scipy.sparse.

        Counts and matrix are stored as :func:`storage_layout` says; sparse counts are never
        made dense on the way unless the model is stored dense. ``layout="sparse"`` asks for
        the sparse estimate (sparse plus rank one for the symmetric prior) at any size, which
        is then kept from :data:`~save_odd.scg.storage.RANK_ONE_STATES` states on.
        ``prior_support`` is where the symmetric prior puts ``alpha``: ``all`` states (the
        default, ``(c_ij + alpha) / (n_i + alpha |S|)``), the ``possible`` successors of the
        ODD (``odd`` is needed) plus the failures, or the ``observed`` successors plus the
        failures.
        """
        situations = on_grid(situations, None if odd is None else odd.grid, "id")
        n_sit = len(situations)
        n_states = n_sit + len(failures)
        states = chained(situations, tuple(failures))
        c = checked_counts(counts, n_states, states)
        config = EstimatorConfig(estimator, alpha, prior_weight, unseen, prior_support)
        prior_m: Matrix | None = None
        if prior is not None:
            if prior.states != states:
                raise ModelError("prior SCG must have the same states in the same order")
            if prior_support != "all":
                raise OptionError(
                    f"prior support {prior_support!r} is for the symmetric prior (alpha); "
                    "an informative prior SCG has its own"
                )
            prior_m = _prior_rows(prior.matrix, n_sit)
        scg_support = None
        possible = None
        if prior_support == "possible":
            possible = possible_support(odd, n_sit)
            scg_support = with_failures(possible, n_states)
        elif prior_support == "observed":
            scg_support = observed_support(c, n_sit, n_states)
        pseudo = make_pseudo_counts(n_sit, n_states, config, prior=prior_m, support=scg_support)
        est = estimate_matrix(c, n_sit, config, pseudo=pseudo, state_names=states, layout=layout)
        out = cls(
            situations=situations,
            failures=tuple(failures),
            matrix=est.matrix,
            counts=c,
            names=_listed(names),
            extra_labels={k: frozenset(v) for k, v in (labels or {}).items()},
            estimator=config,
            unseen=tuple(situations[i] for i in est.unseen),
            odd=odd,
            prior=prior_m,
            out_of_odd_rows=out_of_odd_rows,
        )
        out.__dict__["prior_dominated"] = tuple(out.situations[i] for i in est.prior_dominated)
        if possible is not None:
            out.__dict__["_possible"] = possible
        return out

    @classmethod
    def from_traces(
        cls, odd: ODD, traces: str | Path | pd.DataFrame, **options: Any
    ) -> AugmentedSCG:
        """Learn from trace rows: :func:`save_odd.scg.traces.learn_scg`, whose options these are.

        ``estimator``, ``alpha``, ``count``, ``unseen``, ``prior``, ``prior_weight`` and
        ``prior_support``, as for :meth:`from_counts`.
        """
        return cast(AugmentedSCG, _delegate("learn_scg")(odd, traces, **options))

    @classmethod
    def from_csv(cls, path: str | Path) -> AugmentedSCG:
        """The authors' CSV: :func:`save_odd.scg.formats.read_authors_csv`."""
        return cast(AugmentedSCG, _delegate("read_authors_csv")(path))

    @classmethod
    def load(cls, path: str | Path) -> AugmentedSCG:
        """Our versioned format: :func:`save_odd.scg.formats.read_scg`."""
        return cast(AugmentedSCG, _delegate("read_scg")(path))

    def save(self, path: str | Path) -> None:
        """Our versioned format by the name: :func:`save_odd.scg.formats.write_scg`."""
        _delegate("write_scg")(self, path)

    # -- shape and lookup ------------------------------------------------------------------------
    @cached_property
    def states(self) -> Sequence[str]:
        """Situations then failures (lazy, as ``situations``, when those are the grid's)."""
        return chained(self.situations, self.failures)

    @property
    def n_situations(self) -> int:
        """Number of situations."""
        return len(self.situations)

    @property
    def n_states(self) -> int:
        """Number of states (situations and failures)."""
        return len(self.situations) + len(self.failures)

    @property
    def is_sparse(self) -> bool:
        """Whether the matrix is stored sparse: scipy CSR, or CSR plus a rank-one part."""
        return not isinstance(self.matrix, np.ndarray)

    @property
    def storage(self) -> str:
        """``dense``, ``csr`` or ``csr+rank-one``."""
        if isinstance(self.matrix, np.ndarray):
            return "dense"
        return "csr+rank-one" if isinstance(self.matrix, SparsePlusRankOne) else "csr"

    @property
    def n_transitions(self) -> int:
        """Non-zero entries of the matrix (counted without forming a rank-one part)."""
        if isinstance(self.matrix, np.ndarray):
            return int(np.count_nonzero(self.matrix))
        if isinstance(self.matrix, SparsePlusRankOne):
            return self.matrix.count_nonzero()
        return int(self.matrix.nnz)

    @cached_property
    def _index(self) -> Mapping[str, int]:
        """State ids then situation names -> index: by arithmetic where they are the grid's."""
        if isinstance(self.situations, GridStates) or isinstance(self.names, GridStates):
            return StateIndex(self.states, self.names)
        out = {s: i for i, s in enumerate(self.states)}
        for i, name in enumerate(self.names):
            out.setdefault(name, i)
        return out

    def index(self, state: str) -> int:
        """Index of a state by id, failure name or situation name."""
        try:
            return self._index[state]
        except KeyError:
            raise UnknownStateError(
                f"{state!r} is not a state of this SCG (situations {_preview(self.situations)}, "
                f"failures {list(self.failures)})"
            ) from None

    def dense_matrix(self) -> npt.NDArray[np.float64]:
        """The transition matrix as a dense, read-only array (converted when stored sparse).

        Raises:
            LimitError: A sparse model whose dense matrix would not fit in the memory available
                (checked before allocating; the message names the size).
        """
        if isinstance(self.matrix, np.ndarray):
            return self.matrix
        n = self.n_states
        require_memory(f"a dense {n:,} x {n:,} transition matrix", 8 * n * n)
        return np.asarray(self.matrix.toarray(), dtype=np.float64)

    def main_transitions(self, count: int) -> list[list[tuple[int, float]]]:
        """Each situation's ``count`` most probable transitions, read row by row (no dense copy).

        A rank-one part is read from the order of its row vector, computed once, so a row costs
        its explicit entries plus ``count``, never the number of states.

        Args:
            count: Transitions per situation (at most).

        Returns:
            Per situation, ``(target index, probability)`` pairs with probability > 0, most
            probable first, ties by target index.
        """
        return top_transitions(self.matrix, self.n_situations, count)

    # -- labels ----------------------------------------------------------------------------------
    @cached_property
    def labels(self) -> Mapping[str, npt.NDArray[np.bool_]]:
        """Every label as a boolean mask over the states.

        Built in: each failure name, ``failure`` (any failure), each situation id, ``situation``,
        ``sink`` (situations sunk), ``out_of_odd`` (empty unless given), the ODD's attribute
        predicates ``attr=value``, then any extra labels. A situation id's mask is made when it
        is read, so the mapping never holds states-squared booleans.
        """
        n, k = self.n_states, self.n_situations
        head: dict[str, npt.NDArray[np.bool_]] = {}
        tail: dict[str, npt.NDArray[np.bool_]] = {}

        def mask(idx: Iterable[int]) -> npt.NDArray[np.bool_]:
            m = np.zeros(n, dtype=bool)
            m[list(idx)] = True
            return m

        for j, f in enumerate(self.failures):
            head[f] = mask([k + j])
        head["failure"] = mask(range(k, n))
        head["situation"] = mask(range(k))
        tail["sink"] = mask(self.index(s) for s in self.sinks)
        tail["out_of_odd"] = np.zeros(n, dtype=bool)
        if self.odd is not None and self.n_situations == len(self.odd.situations):
            for name, sit_mask in self.odd.labels().items():
                full = np.zeros(n, dtype=bool)
                full[:k] = sit_mask
                tail[name] = full
        for name, members in self.extra_labels.items():
            tail[name] = mask(self.index(s) for s in members)
        return LabelMasks(head, self.situations, self._index, tail, n)

    def label(self, name: str) -> npt.NDArray[np.bool_]:
        """One label's mask; an unknown label is an error listing the known ones."""
        if name in ("true", "false"):
            return np.full(self.n_states, name == "true")
        if "labels" not in self.__dict__:  # answer single states without building every mask
            k = self._index.get(name)  # a state id or failure is its own state (not a name)
            if k is not None and self.states[k] == name and name not in self.extra_labels:
                single = np.zeros(self.n_states, dtype=bool)
                single[k] = True
                return single
        try:
            return self.labels[name]
        except KeyError:
            labels = self.labels
            named = labels.named if isinstance(labels, LabelMasks) else tuple(labels)
            raise UnknownLabelError(
                f"unknown label {name!r}; known labels: {', '.join(sorted(named))} "
                f"and situation ids {_preview(self.situations)}"
            ) from None

    # -- the prior -------------------------------------------------------------------------------
    @cached_property
    def _possible(self) -> sp.csr_array:
        """The ODD's possible transitions between situations (support ``possible``)."""
        return possible_support(self.odd, self.n_situations)

    def _support_row(self, i: int, count_cols: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        """Columns of row ``i``'s prior support (``possible`` or ``observed``), failures too."""
        config = self.estimator
        fail = np.arange(self.n_situations, self.n_states, dtype=np.int64)
        if config is not None and config.support == "possible":
            lo, hi = int(self._possible.indptr[i]), int(self._possible.indptr[i + 1])
            return np.union1d(self._possible.indices[lo:hi].astype(np.int64), fail)
        return np.union1d(count_cols, fail)

    def prior_pseudo_counts(self) -> PseudoCounts:
        """The Dirichlet pseudo-counts of the situation rows, in their own storage.

        All zero for ``mle`` or a model built from probabilities; ``alpha`` on every state (a
        rank-one term), on the support (CSR), or the informative prior times its weight.
        """
        config = self.estimator or EstimatorConfig("mle")
        support = None
        if config.name == "bayes" and self.prior is None and config.support != "all":
            if config.support == "possible":
                support = with_failures(self._possible, self.n_states)
            else:
                empty = sp.csr_array((self.n_states, self.n_states))
                support = observed_support(
                    self.counts if self.counts is not None else empty,
                    self.n_situations,
                    self.n_states,
                )
        return make_pseudo_counts(
            self.n_situations, self.n_states, config, prior=self.prior, support=support
        )

    @cached_property
    def prior_dominated(self) -> tuple[str, ...]:
        """Situations whose prior pseudo-mass exceeds their observed count (the prior's rows).

        The pseudo-mass of a row is ``alpha`` times its support's size (``alpha |S|`` over all
        states), or the informative prior's weight. Situations never left in the data follow
        the unseen policy instead and are not listed. Computed when estimating.
        """
        if self.counts is None or self.estimator is None or self.estimator.name == "mle":
            return ()
        mass = self.prior_pseudo_counts().mass()
        n = self.row_totals()
        unseen = set(self.unseen)
        return tuple(
            self.situations[int(i)]
            for i in np.flatnonzero((mass > n) & (n > 0))
            if self.situations[int(i)] not in unseen
        )

    # -- derived models --------------------------------------------------------------------------
    def with_sinks(self, sinks: Iterable[str]) -> AugmentedSCG:
        """A copy where the given situations are sinks: outgoing mass removed, self-loop of 1."""
        new = tuple(dict.fromkeys([*self.sinks, *sinks]))
        for s in new:
            if self.index(s) >= self.n_situations:
                raise OptionError(f"only situations can be sunk, {s!r} is a failure")
        idx = np.array([self.index(s) for s in new if s not in self.sinks], dtype=np.int64)
        out = self._derive(matrix=make_absorbing(self.matrix, idx), sinks=new)
        _share_caches(self, out, ("prior_dominated",))
        return out

    def observe(
        self, src: str, dst: str, n: float = 1.0, *, forgetting: float = 1.0
    ) -> AugmentedSCG:
        """A copy with ``n`` more observed transitions ``src -> dst``, re-estimating ``src``'s row.

        With ``forgetting`` lambda in (0, 1], the row's earlier counts are first multiplied by
        lambda, so old evidence fades geometrically when the world drifts. On a sparse model the
        work is the row's entries plus the number of states (and a copy of the arrays); nothing
        states-squared is made.
        """
        if not 0 < forgetting <= 1:
            raise OptionError(f"forgetting factor must be in (0, 1], got {forgetting}")
        if not n >= 0:
            raise ObservationError(f"observation count must be >= 0, got {n}")
        return self._counted([(src, dst, n, forgetting)])

    def observe_many(self, observed: Iterable[tuple[str, str, float]]) -> AugmentedSCG:
        """A copy with each ``(src, dst, forgetting)`` counted once, in order.

        The same bits as one :meth:`observe` per transition, for the cost of one: the counts
        and the matrix are copied once, each row touched is estimated again once from its
        final counts (a row's estimate depends on its own counts only), and the model is
        derived once. What the runtime's online models apply between two checks.
        """
        items = [(src, dst, 1.0, forgetting) for src, dst, forgetting in observed]
        for _, _, _, forgetting in items:
            if not 0 < forgetting <= 1:
                raise OptionError(f"forgetting factor must be in (0, 1], got {forgetting}")
        return self._counted(items) if items else self

    def _counted(self, observed: Sequence[tuple[str, str, float, float]]) -> AugmentedSCG:
        """:meth:`observe_many` of ``(src, dst, n, forgetting)`` items, already validated."""
        config = self.estimator or EstimatorConfig("mle")
        counts = self.counts
        if counts is None:
            shape = (self.n_states, self.n_states)
            dense_model = isinstance(self.matrix, np.ndarray)
            counts = np.zeros(shape) if dense_model else sp.csr_array(shape, dtype=np.float64)
        dense = isinstance(counts, np.ndarray)
        if dense:
            counts = np.array(counts, dtype=np.float64)  # this copy is changed in place below
        touched: dict[int, None] = {}
        for src, dst, n, forgetting in observed:
            i, j = self.index(src), self.index(dst)
            if i >= self.n_situations:
                raise ObservationError(f"{src!r} is a failure state: failures are absorbing")
            if isinstance(counts, np.ndarray):  # the arithmetic of _observed_row, in place
                counts[i] *= forgetting
                counts[i, j] += n
            else:
                cols, vals = _observed_row(counts, i, j, n, forgetting)
                counts = replace_count_row(counts, i, cols, vals)
            touched[i] = None
        with_support = config.name == "bayes" and self.prior is None and config.support != "all"
        pseudo = (
            None
            if with_support
            else make_pseudo_counts(self.n_situations, self.n_states, config, prior=self.prior)
        )
        rows = sorted(touched)
        entries = []
        for i in rows:
            cols, vals = count_row(counts, i)
            if pseudo is None:
                p_cols = self._support_row(i, cols[vals > 0])
                p_vals = np.full(p_cols.size, float(config.alpha))
                spread_i, weights = 0.0, np.ones(self.n_states)
            else:
                p_cols, p_vals = _pseudo_row(pseudo, i)
                spread_i, weights = float(pseudo.spread[i]), pseudo.weights
            entries.append(_RowCounts(i, cols, vals, p_cols, p_vals, spread_i, weights))
        explicit = with_support or self.prior is not None
        matrix, unseen_rows = self._estimated_rows(self.matrix, entries, config, explicit)
        unseen_names, dominated_names = self.unseen, self.prior_dominated
        for row, unseen in zip(entries, unseen_rows, strict=True):
            mass = float(row.p_vals.sum()) + row.spread * float(row.weights.sum())
            dominated = not unseen and config.name == "bayes" and mass > float(row.vals.sum())
            unseen_names = self._toggled(unseen_names, row.i, unseen)
            dominated_names = self._toggled(dominated_names, row.i, dominated)
        sunk = [i for i in rows if self.situations[i] in self.sinks]
        if sunk:
            matrix = make_absorbing(matrix, np.array(sunk, dtype=np.int64))
        out = self._derive(matrix=matrix, counts=counts, estimator=config, unseen=unseen_names)
        out.__dict__["prior_dominated"] = dominated_names
        return out

    def _estimated_rows(
        self,
        source: Matrix,
        rows: Sequence[_RowCounts],
        config: EstimatorConfig,
        explicit_pseudo: bool,
    ) -> tuple[Matrix, list[bool]]:
        """A copy of ``source`` with ``rows`` estimated again from their counts.

        A dense matrix estimates them in one call (each row's arithmetic is that of a row
        alone); ``explicit_pseudo`` says the pseudo-counts are per entry (a support or a
        prior), not one spread per row. Returns the matrix and whether each row is unseen.
        """
        if isinstance(source, np.ndarray):
            n = self.n_states
            counts = np.zeros((len(rows), n))
            for r, row in enumerate(rows):
                counts[r, row.cols] = row.vals
            dense_pseudo: npt.NDArray[np.float64]
            if explicit_pseudo:
                dense_pseudo = np.zeros((len(rows), n))
                for r, row in enumerate(rows):
                    dense_pseudo[r, row.p_cols] = row.p_vals
                    dense_pseudo[r] = dense_pseudo[r] + row.spread * row.weights
            else:
                dense_pseudo = np.array([[row.spread] for row in rows], dtype=np.float64)
            index = np.array([row.i for row in rows], dtype=np.int64)
            estimated, unseen_rows = estimate_rows(counts, index, config, pseudo=dense_pseudo)
            dense = np.array(source)
            dense[index] = estimated
            return dense, [bool(u) for u in unseen_rows]
        estimates = [
            estimate_row(
                row.i,
                row.cols,
                row.vals,
                self.n_states,
                config,
                row.p_cols,
                row.p_vals,
                row.spread,
                row.weights,
            )
            for row in rows
        ]
        replaced = [(row.i, est[0], est[1]) for row, est in zip(rows, estimates, strict=True)]
        unseen_list = [est[3] for est in estimates]
        if isinstance(source, SparsePlusRankOne):
            base, spread, weights = source.sparse, np.array(source.spread), source.weights
        elif any(est[2] > 0.0 for est in estimates):  # a uniform unseen row on a CSR model
            base, spread, weights = source, np.zeros(self.n_states), rows[0].weights
        else:
            return replace_csr_rows(source, replaced), unseen_list
        sparse = replace_csr_rows(base, replaced)
        for row, est in zip(rows, estimates, strict=True):
            spread[row.i] = est[2]
        return SparsePlusRankOne(sparse, spread, weights), unseen_list

    def _toggled(self, names: tuple[str, ...], i: int, member: bool) -> tuple[str, ...]:
        """``names`` (situations in model order) with situation ``i`` in or out: O(len(names))."""
        name = self.situations[i]
        if (name in names) == member:
            return names
        index = [self._index[s] for s in names if s != name] + ([i] if member else [])
        return tuple(self.situations[k] for k in sorted(index))

    def intervals(
        self,
        confidence: float = 0.95,
        *,
        simultaneous: Simultaneity = "none",
    ) -> tuple[IntervalBound, IntervalBound]:
        """Lower and upper bounds of each transition probability from the data.

        Dense arrays for dense counts; for sparse counts,
        :class:`~save_odd.scg.intervals.SparseBound` pairs (explicit entries plus one value per
        row on every other state), never N^2 entries.

        Beta marginals of the Dirichlet posterior (bayes) or Clopper-Pearson (mle), equal-tailed
        at ``confidence`` per entry, per row or over the whole model (Bonferroni, see
        :func:`save_odd.scg.intervals.per_entry_delta`). Without counts the point values are
        returned as degenerate intervals.
        """
        if self.counts is None:
            dense = self.dense_matrix()
            return dense.copy(), dense.copy()
        sinks = np.array([self.index(s) for s in self.sinks], dtype=np.int64)
        config = self.estimator or EstimatorConfig("mle")
        prior: Any = self.prior
        counts: Any = self.counts
        if isinstance(counts, np.ndarray) and config.name == "bayes":
            pseudo = self.prior_pseudo_counts().dense()
            if isinstance(pseudo, np.ndarray):  # the pseudo-counts as an explicit prior
                config = replace(config, prior_weight=None, support="all")
                prior = pseudo
        pseudo_sparse = None
        if (
            not isinstance(counts, np.ndarray)
            and config.name == "bayes"
            and self.prior is None
            and config.support == "possible"
        ):
            pseudo_sparse = self.prior_pseudo_counts().explicit  # alpha on the support only
        return transition_intervals(
            counts,
            self.n_situations,
            config,
            confidence=confidence,
            simultaneous=simultaneous,
            prior=prior,
            sinks=sinks,
            pseudo=pseudo_sparse,
        )

    def row_totals(self) -> npt.NDArray[np.float64]:
        """Observed transitions out of each situation (zeros without counts)."""
        if self.counts is None:
            return np.zeros(self.n_situations)
        if isinstance(self.counts, np.ndarray):
            return np.asarray(self.counts[: self.n_situations].sum(axis=1))
        sums = np.asarray(self.counts.sum(axis=1), dtype=np.float64).ravel()
        return sums[: self.n_situations]

    def describe(self) -> dict[str, Any]:
        """A short summary: sizes, storage, estimator, unseen and prior-dominated situations."""
        dominated = self.prior_dominated
        return {
            "situations": self.n_situations,
            "failures": list(self.failures),
            "states": self.n_states,
            "transitions": self.n_transitions,
            "storage": self.storage,
            "estimator": None if self.estimator is None else self.estimator.name,
            "prior_support": None if self.estimator is None else self.estimator.support,
            "unseen": list(self.unseen),
            "sinks": list(self.sinks),
            "prior_dominated": len(dominated),
            "prior_dominated_first": list(dominated[:PRIOR_DOMINATED_SHOWN]),
        }


_BUILTIN_NAMES = frozenset({"true", "false", "failure", "situation", "sink", "out_of_odd"})
"""Labels every model has; no state or extra label may take these names (but ``out_of_odd``)."""


def _odd_labels(scg: AugmentedSCG) -> set[str]:
    """The ODD's attribute labels ``attr=value`` when they apply to this model."""
    if scg.odd is None or scg.n_situations != len(scg.odd.situations):
        return set()
    return {f"{a.name}={v}" for a in scg.odd.attributes for v in a.values}


def _grid_names(scg: AugmentedSCG) -> bool:
    """Whether ids and names are one grid's: unique, and no name an id (names have ``=``)."""
    sits, names = scg.situations, scg.names
    return (
        isinstance(sits, GridStates)
        and isinstance(names, GridStates)
        and (sits.which, names.which) == ("id", "name")
        and not sits.tail
        and not names.tail
        and bool(names.grid.attributes)
        and (sits.grid is names.grid or sits.grid == names.grid)
    )


def _check_names(scg: AugmentedSCG) -> None:
    """States, situation names and labels must each mean one thing, whatever the order."""
    states = fast_members(scg.states)
    builtin = {b for b in _BUILTIN_NAMES if b in states} | (
        _BUILTIN_NAMES & set(scg.extra_labels) - {"out_of_odd"}
    )
    if builtin:
        raise ModelError(f"{min(builtin)!r} is a built-in label and cannot name a state or label")
    own_names = scg.names is scg.situations or scg.names == scg.situations  # ids: unique states
    names: Container[str]
    if own_names:
        names = ()
    elif _grid_names(scg):
        names = scg.names  # one grid's: unique and none a state id, by construction
    else:
        names = _check_listed_names(scg, states)
    odd_labels = _odd_labels(scg)
    for f in scg.failures:
        if f in odd_labels or f in names:
            raise ModelError(f"failure {f!r} has the name of an ODD attribute label or situation")
    situations = fast_members(scg.situations) if odd_labels else ()
    clash = {label for label in odd_labels if label in situations}
    if clash:
        raise ModelError(f"situation id {min(clash)!r} has the name of an ODD attribute label")
    for label in scg.extra_labels:
        if label in states or label in names or label in odd_labels:
            raise ModelError(
                f"label {label!r} has the name of a state, situation or ODD attribute label"
            )


def _check_listed_names(scg: AugmentedSCG, states: Container[str]) -> set[str]:
    """Listed situation names must be unique, and none another situation's id: their set."""
    names = set(scg.names)
    if len(names) != len(scg.names):
        first: dict[str, str] = {}
        for sid, name in zip(scg.situations, scg.names, strict=True):
            if name in first:
                raise ModelError(
                    f"situations {first[name]!r} and {sid!r} have the same name {name!r}"
                )
            first[name] = sid
    for name in sorted(n for n in names if n in states):
        sid = scg.situations[scg.names.index(name)]
        if name != sid:
            raise ModelError(f"situation {sid!r} is named {name!r}, which is also a state id")
    return names


def _share_caches(source: AugmentedSCG, target: AugmentedSCG, names: Sequence[str]) -> None:
    """Give a derived model the caches that do not change with it."""
    for name in names:
        if name in source.__dict__:
            target.__dict__[name] = source.__dict__[name]


def _prior_rows(matrix: Matrix, n_situations: int) -> Matrix:
    """An informative prior's situation rows, kept in the prior model's own storage."""
    if isinstance(matrix, SparsePlusRankOne):
        return matrix
    if isinstance(matrix, np.ndarray):
        return np.asarray(matrix[:n_situations], dtype=np.float64)
    return sp.csr_array(matrix[:n_situations])


@dataclass(frozen=True, eq=False)
class _RowCounts:
    """One row to estimate again: its counts and its pseudo-counts (explicit, then rank-one)."""

    i: int
    cols: npt.NDArray[np.int64]
    vals: npt.NDArray[np.float64]
    p_cols: npt.NDArray[np.int64]
    p_vals: npt.NDArray[np.float64]
    spread: float
    weights: npt.NDArray[np.float64]


def _observed_row(
    old: Any, i: int, j: int, n: float, forgetting: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Row ``i`` of the counts ``old`` faded by ``forgetting``, plus ``n`` at column ``j``.

    Returns the sorted columns and values, zeros dropped.
    """
    cols, vals = count_row(old, i)
    vals = vals * forgetting
    at = np.searchsorted(cols, j)
    if at < cols.size and cols[at] == j:
        vals[at] += n
    else:
        cols, vals = np.insert(cols, at, j), np.insert(vals, at, float(n))
    keep = vals != 0
    return cols[keep], vals[keep]


def _pseudo_row(
    pseudo: PseudoCounts, i: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Row ``i``'s explicit pseudo-counts, sorted by column."""
    cols, vals = pseudo.row_entries(i)
    order = np.argsort(cols, kind="stable")
    return cols[order], vals[order]


def _check_absorbing(scg: AugmentedSCG, index: Mapping[str, int] | None = None) -> None:
    """Failures and sinks must be absorbing; sinks and unseen must be situations."""
    k = scg.n_situations
    pos: Mapping[str, int]
    if index is not None:
        pos = index
    elif isinstance(scg.situations, GridStates):
        pos = scg._index  # by arithmetic on the grid
    else:
        pos = dict(zip(scg.situations, range(k), strict=True)) if scg.sinks or scg.unseen else {}
    for what, names in (("sink", scg.sinks), ("unseen situation", scg.unseen)):
        for s in names:
            i = pos.get(s)
            if i is None or i >= k or scg.situations[i] != s:
                raise UnknownStateError(f"{what} {s!r} is not a situation of the model")
    if len(set(scg.sinks)) != len(scg.sinks):
        raise ModelError(f"sinks {list(scg.sinks)} name a situation twice")
    rows = [(k + j, "failure") for j in range(len(scg.failures))]
    rows += [(pos[s], "sink") for s in scg.sinks]
    entries = row_entries(scg.matrix, [i for i, _ in rows])
    for (i, what), (cols, vals) in zip(rows, entries, strict=True):
        if cols.size != 1 or cols[0] != i or abs(float(vals[0]) - 1.0) > STOCHASTIC_TOLERANCE:
            others = [(scg.states[c], float(v)) for c, v in zip(cols, vals, strict=True) if c != i]
            to = (
                f"moves to {others[0][0]!r} with probability {others[0][1]!r}"
                if others
                else ("has no self-loop of 1")
            )
            raise ModelError(f"{what} {scg.states[i]!r} is not absorbing: its row {to}")


def _listed(names: Sequence[str] | None) -> Sequence[str]:
    """Given names as the model keeps them: the lazy grid form as it is, others as a tuple."""
    if names is None:
        return ()
    return names if isinstance(names, GridStates) else tuple(names)


def _preview(items: Sequence[str], limit: int = 6) -> str:
    if len(items) <= limit:
        return ", ".join(items)
    return f"{items[0]}..{items[-1]}"


def _absorbing_failures(matrix: Matrix, n_situations: int) -> Matrix:
    idx = np.arange(n_situations, matrix.shape[0], dtype=np.int64)
    return make_absorbing(matrix, idx)
