"""The augmented Situation Coverage Grid: situations plus absorbing failure states."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from save_odd.errors import (
    ModelError,
    ObservationError,
    OptionError,
    UnknownLabelError,
    UnknownStateError,
)
from save_odd.odd import ODD
from save_odd.scg.estimators import (
    STOCHASTIC_TOLERANCE,
    EstimatorConfig,
    EstimatorName,
    Matrix,
    UnseenPolicy,
    estimate,
    estimate_rows,
    pseudo_counts,
    validate_stochastic,
)
from save_odd.scg.intervals import Simultaneity, transition_intervals

if TYPE_CHECKING:
    import pandas as pd

    from save_odd.scg.traces import CountMode

__all__ = [
    "DENSE_DENSITY",
    "DENSE_STATES",
    "AugmentedSCG",
    "Layout",
    "choose_storage",
    "storage_layout",
]

Layout = Literal["dense", "sparse"]
"""How a transition matrix is stored and multiplied: numpy (BLAS) or scipy CSR."""

DENSE_STATES = 256
"""Models with at most this many states are always dense."""
DENSE_DENSITY = 0.2
"""Larger models at or above this fraction of non-zeros are dense, those below it CSR."""


def storage_layout(matrix: Any) -> Layout:
    """The one dense-or-sparse rule: the model's storage and the engine's ``auto`` layout.

    Dense (numpy, BLAS) for models with at most :data:`DENSE_STATES` states or at least
    :data:`DENSE_DENSITY` non-zeros, CSR otherwise: the thresholds the native kernels were
    tuned with (``benchmarks/engine.py``; README, engine section). Stored zeros of a sparse
    matrix do not count.

    Args:
        matrix: A square matrix (ndarray, nested sequence or any scipy.sparse array).

    Returns:
        ``"dense"`` or ``"sparse"``.

    Example:
        >>> storage_layout(np.eye(300)), storage_layout(np.ones((300, 300)))
        ('sparse', 'dense')
    """
    n = int(matrix.shape[0] if sp.issparse(matrix) else np.shape(matrix)[0])
    if n <= DENSE_STATES:
        return "dense"
    nnz = int(matrix.count_nonzero()) if sp.issparse(matrix) else int(np.count_nonzero(matrix))
    return "dense" if nnz >= DENSE_DENSITY * n * n else "sparse"


def choose_storage(matrix: Matrix) -> Matrix:
    """The matrix stored as :func:`storage_layout` says: float64 C-contiguous ndarray or CSR.

    Args:
        matrix: A square transition matrix (ndarray or scipy.sparse).

    Returns:
        The same matrix when it is already stored that way, a converted copy otherwise.
    """
    if storage_layout(matrix) == "sparse":
        if isinstance(matrix, sp.csr_array) and matrix.dtype == np.float64:
            return matrix
        return sp.csr_array(matrix, dtype=np.float64)
    if not isinstance(matrix, np.ndarray):
        return np.asarray(matrix.toarray(), dtype=np.float64)
    return np.ascontiguousarray(matrix, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class AugmentedSCG:
    """An augmented SCG: a DTMC over situations (grid order) then failures (declared order).

    Failure states are absorbing. Every situation's DTMC is this matrix with that situation as
    the initial state. Operations that change the model (``observe``, ``with_sinks``) return a
    new one.

    Attributes:
        situations: situation ids, e.g. ``("s1", ..., "sN")``.
        failures: failure names, e.g. ``("f1", "f2")``.
        matrix: row-stochastic transition matrix over ``states`` (numpy or scipy CSR).
        counts: observed transition counts (dense, float for forgetting), or None.
        names: human-readable situation names (``attr=value,...``), same order as situations.
        extra_labels: named sets of states beyond the built-in ones (e.g. ``out_of_odd``).
        sinks: situations made absorbing by synthesis, in the order they were sunk.
        estimator: how ``counts`` became ``matrix`` (None when built from probabilities).
        unseen: situations never left in the data (their row follows ``estimator.unseen``).
        odd: the ODD the situations come from, when known (adds attribute labels).
        prior: informative prior matrix for a Bayesian estimator, when used.
        out_of_odd_rows: trace rows that fell outside the ODD when learning.
    """

    situations: tuple[str, ...]
    failures: tuple[str, ...]
    matrix: Matrix = field(repr=False)
    counts: npt.NDArray[np.float64] | None = field(default=None, repr=False)
    names: tuple[str, ...] = ()
    extra_labels: Mapping[str, frozenset[str]] = field(default_factory=dict)
    sinks: tuple[str, ...] = ()
    estimator: EstimatorConfig | None = None
    unseen: tuple[str, ...] = ()
    odd: ODD | None = field(default=None, repr=False)
    prior: npt.NDArray[np.float64] | None = field(default=None, repr=False)
    out_of_odd_rows: int = 0

    def __post_init__(self) -> None:
        states = self.states
        if len(set(states)) != len(states):
            dup = sorted({s for s in states if states.count(s) > 1})
            raise ModelError(f"state names must be unique, repeated: {dup}")
        if self.matrix.shape != (len(states), len(states)):
            raise ModelError(
                f"matrix has shape {self.matrix.shape}, expected {(len(states), len(states))}"
            )
        # Every model, however made (and every copy with sinks or observations), is stored as
        # the engine multiplies it: the engine's auto layout never converts a model's matrix.
        object.__setattr__(self, "matrix", choose_storage(self.matrix))
        for arr in (self.matrix, self.counts, self.prior):
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)  # frozen model: changes go through new models
        if not self.names:
            object.__setattr__(self, "names", self.situations)
        elif len(self.names) != len(self.situations):
            raise ModelError("names must give one name per situation")
        for label, members in self.extra_labels.items():
            unknown = sorted(set(members) - set(states))
            if unknown:
                raise UnknownStateError(f"label {label!r} names unknown states {unknown}")
        _check_names(self)
        _check_absorbing(self)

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
        matrix: Matrix = (
            sp.csr_array(P, dtype=np.float64) if sp.issparse(P) else np.array(P, dtype=np.float64)
        )
        if matrix.ndim != 2 or matrix.shape != (len(states_t), len(states_t)):
            raise ModelError(
                f"matrix has shape {matrix.shape}, expected {(len(states_t), len(states_t))}"
            )
        if order != states_t:  # reorder so failures come last
            perm = np.array([states_t.index(s) for s in order])
            matrix = matrix[perm][:, perm]
        validate_stochastic(matrix[: len(situations)], order)
        matrix = _absorbing_failures(matrix, len(situations))
        return cls(
            situations=situations,
            failures=failures_t,
            matrix=matrix,
            names=tuple(names) if names is not None else (),
            extra_labels={k: frozenset(v) for k, v in (labels or {}).items()},
            odd=odd,
        )

    @classmethod
    def from_counts(
        cls,
        counts: npt.ArrayLike,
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
    ) -> AugmentedSCG:
        """Estimate the model from a (states x states) count matrix."""
        c = np.array(counts, dtype=np.float64)
        n_sit = len(situations)
        n_states = n_sit + len(failures)
        if c.shape != (n_states, n_states):
            raise ModelError(f"counts have shape {c.shape}, expected {(n_states, n_states)}")
        if not (c >= 0).all() or not np.isfinite(c).all():
            raise ModelError("counts must be finite non-negative numbers")
        with np.errstate(over="ignore"):
            overflow = np.flatnonzero(~np.isfinite(c.sum(axis=1)))
        if overflow.size:
            state = (tuple(situations) + tuple(failures))[int(overflow[0])]
            raise ModelError(f"the counts out of {state!r} overflow when summed")
        config = EstimatorConfig(estimator, alpha, prior_weight, unseen)
        prior_m = None
        if prior is not None:
            if prior.states != tuple(situations) + tuple(failures):
                raise ModelError("prior SCG must have the same states in the same order")
            prior_m = np.asarray(prior.dense_matrix()[:n_sit], dtype=np.float64)
        states = tuple(situations) + tuple(failures)
        P, unseen_idx = estimate(c, n_sit, config, prior=prior_m, state_names=states)
        return cls(
            situations=tuple(situations),
            failures=tuple(failures),
            matrix=P,
            counts=c,
            names=tuple(names) if names is not None else (),
            extra_labels={k: frozenset(v) for k, v in (labels or {}).items()},
            estimator=config,
            unseen=tuple(situations[i] for i in unseen_idx),
            odd=odd,
            prior=prior_m,
            out_of_odd_rows=out_of_odd_rows,
        )

    @classmethod
    def from_traces(
        cls,
        odd: ODD,
        traces: str | Path | pd.DataFrame,
        *,
        estimator: EstimatorName = "bayes",
        alpha: float = 1.0,
        count: CountMode = "ticks",
        unseen: UnseenPolicy = "self-loop",
        prior: AugmentedSCG | None = None,
        prior_weight: float | None = None,
    ) -> AugmentedSCG:
        """Learn from trace rows (CSV, Parquet or a DataFrame) of the ODD's situations."""
        from save_odd.scg.traces import count_transitions, read_traces

        table = read_traces(traces) if isinstance(traces, str | Path) else traces
        source = str(traces) if isinstance(traces, str | Path) else "<DataFrame>"
        counted = count_transitions(odd, table, count=count, source=source)
        return cls.from_counts(
            counted.counts,
            situations=[s.id for s in odd.situations],
            failures=odd.failures,
            estimator=estimator,
            alpha=alpha,
            unseen=unseen,
            prior=prior,
            prior_weight=prior_weight,
            names=[s.name for s in odd.situations],
            odd=odd,
            out_of_odd_rows=counted.out_of_odd_rows,
        )

    @classmethod
    def from_csv(cls, path: str | Path) -> AugmentedSCG:
        """Read the authors' ``Situation,Next,Probability`` or count-matrix CSV."""
        from save_odd.scg.formats import read_authors_csv

        return read_authors_csv(path)

    @classmethod
    def load(cls, path: str | Path) -> AugmentedSCG:
        """Read our versioned format: binary when the name ends in ``.npz``, JSON otherwise."""
        from save_odd.scg.formats import read_scg

        return read_scg(path)

    def save(self, path: str | Path) -> None:
        """Write our versioned format by the name: ``.npz`` binary, JSON otherwise (exact)."""
        from save_odd.scg.formats import write_scg

        write_scg(self, path)

    # -- shape and lookup ------------------------------------------------------------------------
    @property
    def states(self) -> tuple[str, ...]:
        """Situations then failures."""
        return self.situations + self.failures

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
        """Whether the matrix is stored as scipy CSR."""
        return not isinstance(self.matrix, np.ndarray)

    @property
    def n_transitions(self) -> int:
        """Non-zero entries of the matrix."""
        if isinstance(self.matrix, np.ndarray):
            return int(np.count_nonzero(self.matrix))
        return int(self.matrix.nnz)

    @cached_property
    def _index(self) -> dict[str, int]:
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
        """The transition matrix as a dense, read-only array (converted when stored sparse)."""
        if isinstance(self.matrix, np.ndarray):
            return self.matrix
        return np.asarray(self.matrix.toarray(), dtype=np.float64)

    def main_transitions(self, count: int) -> list[list[tuple[int, float]]]:
        """Each situation's ``count`` most probable transitions, read row by row (no dense copy).

        Args:
            count: Transitions per situation (at most).

        Returns:
            Per situation, ``(target index, probability)`` pairs with probability > 0, most
            probable first, ties by target index.
        """
        out: list[list[tuple[int, float]]] = []
        matrix = self.matrix
        csr = None if isinstance(matrix, np.ndarray) else sp.csr_array(matrix)
        for i in range(self.n_situations):
            if csr is None:
                targets = np.flatnonzero(matrix[i] > 0.0)
                values = np.asarray(matrix[i, targets], dtype=np.float64)
            else:
                lo, hi = int(csr.indptr[i]), int(csr.indptr[i + 1])
                targets, values = np.asarray(csr.indices[lo:hi]), np.asarray(csr.data[lo:hi])
                keep = values > 0.0
                targets, values = targets[keep], values[keep]
            order = np.lexsort((targets, -values))[: max(0, count)]
            out.append([(int(targets[k]), float(values[k])) for k in order])
        return out

    # -- labels ----------------------------------------------------------------------------------
    @cached_property
    def labels(self) -> Mapping[str, npt.NDArray[np.bool_]]:
        """Every label as a boolean mask over the states.

        Built in: each failure name, ``failure`` (any failure), each situation id, ``situation``,
        ``sink`` (situations sunk), ``out_of_odd`` (empty unless given), the ODD's attribute
        predicates ``attr=value``, then any extra labels.
        """
        n, k = self.n_states, self.n_situations
        out: dict[str, npt.NDArray[np.bool_]] = {}

        def mask(idx: Iterable[int]) -> npt.NDArray[np.bool_]:
            m = np.zeros(n, dtype=bool)
            m[list(idx)] = True
            return m

        for j, f in enumerate(self.failures):
            out[f] = mask([k + j])
        out["failure"] = mask(range(k, n))
        out["situation"] = mask(range(k))
        for i, s in enumerate(self.situations):
            out[s] = mask([i])
        out["sink"] = mask(self.index(s) for s in self.sinks)
        out["out_of_odd"] = np.zeros(n, dtype=bool)
        if self.odd is not None and self.n_situations == len(self.odd.situations):
            for name, sit_mask in self.odd.labels().items():
                full = np.zeros(n, dtype=bool)
                full[:k] = sit_mask
                out[name] = full
        for name, members in self.extra_labels.items():
            out[name] = mask(self.index(s) for s in members)
        return out

    def label(self, name: str) -> npt.NDArray[np.bool_]:
        """One label's mask; an unknown label is an error listing the known ones."""
        if name in ("true", "false"):
            return np.full(self.n_states, name == "true")
        if "labels" not in self.__dict__:  # answer single states without building every mask
            k = self._index.get(name)
            if k is not None and name in self.states and name not in self.extra_labels:
                single = np.zeros(self.n_states, dtype=bool)
                single[k] = True
                return single
        try:
            return self.labels[name]
        except KeyError:
            known = sorted(k for k in self.labels if k not in self.situations)
            raise UnknownLabelError(
                f"unknown label {name!r}; known labels: {', '.join(known)} "
                f"and situation ids {_preview(self.situations)}"
            ) from None

    # -- derived models --------------------------------------------------------------------------
    def with_sinks(self, sinks: Iterable[str]) -> AugmentedSCG:
        """A copy where the given situations are sinks: outgoing mass removed, self-loop of 1."""
        new = tuple(dict.fromkeys([*self.sinks, *sinks]))
        for s in new:
            if self.index(s) >= self.n_situations:
                raise OptionError(f"only situations can be sunk, {s!r} is a failure")
        idx = np.array([self.index(s) for s in new if s not in self.sinks], dtype=np.int64)
        matrix = _make_absorbing(self.matrix, idx)
        out = replace(self, matrix=matrix, sinks=new)
        if "_index" in self.__dict__:  # the states do not change: share the lookup table
            out.__dict__["_index"] = self.__dict__["_index"]
        return out

    def observe(
        self, src: str, dst: str, n: float = 1.0, *, forgetting: float = 1.0
    ) -> AugmentedSCG:
        """A copy with ``n`` more observed transitions ``src -> dst``, re-estimating ``src``'s row.

        With ``forgetting`` lambda in (0, 1], the row's earlier counts are first multiplied by
        lambda, so old evidence fades geometrically when the world drifts.
        """
        if not 0 < forgetting <= 1:
            raise OptionError(f"forgetting factor must be in (0, 1], got {forgetting}")
        if not n >= 0:
            raise ObservationError(f"observation count must be >= 0, got {n}")
        i, j = self.index(src), self.index(dst)
        if i >= self.n_situations:
            raise ObservationError(f"{src!r} is a failure state: failures are absorbing")
        config = self.estimator or EstimatorConfig("mle")
        counts = (
            np.array(self.counts, dtype=np.float64)
            if self.counts is not None
            else np.zeros((self.n_states, self.n_states))
        )
        counts[i] *= forgetting
        counts[i, j] += n
        pseudo = pseudo_counts(self.n_situations, self.n_states, config, self.prior)
        pseudo_row = pseudo[i : i + 1] if isinstance(pseudo, np.ndarray) else pseudo
        P_row, unseen_row = estimate_rows(
            counts[i : i + 1], np.array([i], dtype=np.int64), config, pseudo=pseudo_row
        )
        unseen = bool(unseen_row[0])
        matrix: Matrix
        if isinstance(self.matrix, np.ndarray):
            matrix = np.array(self.matrix)
            matrix[i] = P_row[0]
        else:
            lil = self.matrix.tolil()
            lil[i] = P_row[0][None, :]
            matrix = sp.csr_array(lil)
        if self.situations[i] in self.sinks:
            matrix = _make_absorbing(matrix, np.array([i]))
        unseen_set = set(self.unseen) - {self.situations[i]}
        if unseen:
            unseen_set.add(self.situations[i])
        return replace(
            self,
            matrix=matrix,
            counts=counts,
            estimator=config,
            unseen=tuple(s for s in self.situations if s in unseen_set),
        )

    def intervals(
        self,
        confidence: float = 0.95,
        *,
        simultaneous: Simultaneity = "none",
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Lower and upper bounds of each transition probability from the data.

        Beta marginals of the Dirichlet posterior (bayes) or Clopper-Pearson (mle), equal-tailed
        at ``confidence`` per entry, per row or over the whole model (Bonferroni, see
        :func:`save_odd.scg.intervals.per_entry_delta`). Without counts the point values are
        returned as degenerate intervals.
        """
        if self.counts is None:
            dense = self.dense_matrix()
            return dense.copy(), dense.copy()
        sinks = np.array([self.index(s) for s in self.sinks], dtype=np.int64)
        return transition_intervals(
            self.counts,
            self.n_situations,
            self.estimator or EstimatorConfig("mle"),
            confidence=confidence,
            simultaneous=simultaneous,
            prior=self.prior,
            sinks=sinks,
        )

    def row_totals(self) -> npt.NDArray[np.float64]:
        """Observed transitions out of each situation (zeros without counts)."""
        if self.counts is None:
            return np.zeros(self.n_situations)
        return np.asarray(self.counts[: self.n_situations].sum(axis=1))

    def describe(self) -> dict[str, Any]:
        """A short summary: sizes, storage, estimator, unseen situations."""
        return {
            "situations": self.n_situations,
            "failures": list(self.failures),
            "states": self.n_states,
            "transitions": self.n_transitions,
            "storage": "csr" if self.is_sparse else "dense",
            "estimator": None if self.estimator is None else self.estimator.name,
            "unseen": list(self.unseen),
            "sinks": list(self.sinks),
        }


_BUILTIN_NAMES = frozenset({"true", "false", "failure", "situation", "sink", "out_of_odd"})
"""Labels every model has; no state or extra label may take these names (but ``out_of_odd``)."""


def _odd_labels(scg: AugmentedSCG) -> set[str]:
    """The ODD's attribute labels ``attr=value`` when they apply to this model."""
    if scg.odd is None or scg.n_situations != len(scg.odd.situations):
        return set()
    return {f"{a.name}={v}" for a in scg.odd.attributes for v in a.values}


def _check_names(scg: AugmentedSCG) -> None:
    """States, situation names and labels must each mean one thing, whatever the order."""
    states = set(scg.states)
    builtin = (_BUILTIN_NAMES & states) | (_BUILTIN_NAMES & set(scg.extra_labels) - {"out_of_odd"})
    if builtin:
        raise ModelError(f"{min(builtin)!r} is a built-in label and cannot name a state or label")
    own_names = scg.names == scg.situations  # the default: ids are already unique states
    names: set[str] = set() if own_names else set(scg.names)
    if not own_names:
        if len(names) != len(scg.names):
            first: dict[str, str] = {}
            for sid, name in zip(scg.situations, scg.names, strict=True):
                if name in first:
                    raise ModelError(
                        f"situations {first[name]!r} and {sid!r} have the same name {name!r}"
                    )
                first[name] = sid
        for name in sorted(names & states):
            sid = scg.situations[scg.names.index(name)]
            if name != sid:
                raise ModelError(f"situation {sid!r} is named {name!r}, which is also a state id")
    odd_labels = _odd_labels(scg)
    for f in scg.failures:
        if f in odd_labels or f in names:
            raise ModelError(f"failure {f!r} has the name of an ODD attribute label or situation")
    clash = odd_labels & set(scg.situations) if odd_labels else set()
    if clash:
        raise ModelError(f"situation id {min(clash)!r} has the name of an ODD attribute label")
    for label in scg.extra_labels:
        if label in states or label in names or label in odd_labels:
            raise ModelError(
                f"label {label!r} has the name of a state, situation or ODD attribute label"
            )


def _row_entries(
    matrix: Matrix, rows: Sequence[int]
) -> list[tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]]:
    """Columns and values of the non-zero entries of each row."""
    if isinstance(matrix, np.ndarray):
        out = []
        for i in rows:
            cols = np.flatnonzero(matrix[i])
            out.append((cols, matrix[i, cols]))
        return out
    csr = sp.csr_array(matrix)
    out = []
    for i in rows:
        lo, hi = int(csr.indptr[i]), int(csr.indptr[i + 1])
        keep = csr.data[lo:hi] != 0
        out.append((csr.indices[lo:hi][keep].astype(np.int64), csr.data[lo:hi][keep]))
    return out


def _check_absorbing(scg: AugmentedSCG) -> None:
    """Failures and sinks must be absorbing; sinks and unseen must be situations."""
    k = scg.n_situations
    pos = dict(zip(scg.situations, range(k), strict=True)) if scg.sinks or scg.unseen else {}
    for what, names in (("sink", scg.sinks), ("unseen situation", scg.unseen)):
        for s in names:
            if s not in pos:
                raise UnknownStateError(f"{what} {s!r} is not a situation of the model")
    if len(set(scg.sinks)) != len(scg.sinks):
        raise ModelError(f"sinks {list(scg.sinks)} name a situation twice")
    rows = [(k + j, "failure") for j in range(len(scg.failures))]
    rows += [(pos[s], "sink") for s in scg.sinks]
    entries = _row_entries(scg.matrix, [i for i, _ in rows])
    for (i, what), (cols, vals) in zip(rows, entries, strict=True):
        if cols.size != 1 or cols[0] != i or abs(float(vals[0]) - 1.0) > STOCHASTIC_TOLERANCE:
            others = [(scg.states[c], float(v)) for c, v in zip(cols, vals, strict=True) if c != i]
            to = (
                f"moves to {others[0][0]!r} with probability {others[0][1]!r}"
                if others
                else ("has no self-loop of 1")
            )
            raise ModelError(f"{what} {scg.states[i]!r} is not absorbing: its row {to}")


def _preview(items: Sequence[str], limit: int = 6) -> str:
    if len(items) <= limit:
        return ", ".join(items)
    return f"{items[0]}..{items[-1]}"


def _make_absorbing(matrix: Matrix, idx: npt.NDArray[np.int64]) -> Matrix:
    if idx.size == 0:
        return matrix
    if sp.issparse(matrix):
        keep = np.ones(matrix.shape[0])
        keep[idx] = 0.0
        diag = np.zeros(matrix.shape[0])
        diag[idx] = 1.0
        out = sp.diags_array(keep) @ matrix + sp.diags_array(diag)
        out = sp.csr_array(out)
        out.eliminate_zeros()
        return out
    out = np.array(matrix)
    out[idx] = 0.0
    out[idx, idx] = 1.0
    return out


def _absorbing_failures(matrix: Matrix, n_situations: int) -> Matrix:
    idx = np.arange(n_situations, matrix.shape[0], dtype=np.int64)
    return _make_absorbing(matrix, idx)
