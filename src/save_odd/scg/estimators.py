"""Estimators from transition counts to a row-stochastic matrix: frequentist and Bayesian."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, TypeAlias, cast

import numpy as np
import numpy.typing as npt

from save_odd.errors import ModelError, NotStochasticError, OptionError
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.storage import DENSE_STATES, Matrix, storage_layout

if TYPE_CHECKING:
    from save_odd.odd import ODD


__all__ = [
    "Estimate",
    "EstimatorConfig",
    "EstimatorName",
    "Matrix",
    "PriorSupport",
    "PseudoCounts",
    "UnseenPolicy",
    "estimate",
    "estimate_matrix",
    "estimate_row",
    "estimate_rows",
    "make_pseudo_counts",
    "observed_support",
    "possible_support",
    "pseudo_counts",
    "validate_stochastic",
    "with_failures",
]

EstimatorName: TypeAlias = Literal["mle", "bayes"]
UnseenPolicy: TypeAlias = Literal["self-loop", "uniform", "error"]
PriorSupport: TypeAlias = Literal["all", "possible", "observed"]
STOCHASTIC_TOLERANCE = 1e-9


@dataclass(frozen=True)
class EstimatorConfig:
    """How counts become probabilities.

    Attributes:
        name: ``mle`` (counts / row count) or ``bayes`` (Dirichlet posterior mean).
        alpha: concentration of the symmetric Dirichlet prior per state of its support (bayes).
        prior_weight: weight ``c`` of an informative prior from an earlier SCG (bayes); when a
            prior matrix is given, the pseudo-count of ``i -> j`` is ``c * prior[i, j]``.
        unseen: row of a situation never left in the data: ``self-loop``, ``uniform``, ``error``.
        support: the states the symmetric prior puts ``alpha`` on, per row: ``all`` states,
            the ``possible`` successors (as the ODD says) plus the failures, or the
            ``observed`` successors plus the failures.
    """

    name: EstimatorName = "bayes"
    alpha: float = 1.0
    prior_weight: float | None = None
    unseen: UnseenPolicy = "self-loop"
    support: PriorSupport = "all"

    def __post_init__(self) -> None:
        if self.name not in ("mle", "bayes"):
            raise OptionError(f"estimator must be 'mle' or 'bayes', got {self.name!r}")
        if not self.alpha >= 0:
            raise OptionError(f"alpha must be >= 0, got {self.alpha}")
        if self.prior_weight is not None and not self.prior_weight > 0:
            raise OptionError(f"prior weight must be > 0, got {self.prior_weight}")
        if self.unseen not in ("self-loop", "uniform", "error"):
            raise OptionError(f"unseen policy must be self-loop, uniform or error: {self.unseen!r}")
        if self.support not in ("all", "possible", "observed"):
            raise OptionError(
                f"prior support must be all, possible or observed, got {self.support!r}"
            )
        if self.support != "all" and self.name != "bayes":
            raise OptionError(f"prior support {self.support!r} needs the bayes estimator")


@dataclass(frozen=True, eq=False)
class PseudoCounts:
    """The Dirichlet pseudo-counts of the situation rows: ``explicit[i] + spread[i] * weights``.

    Attributes:
        explicit: (situations, states) pseudo-counts held explicitly (dense or CSR), or None.
        spread: (situations,) coefficient of the rank-one part of each row.
        weights: (states,) the rank-one part's row vector (ones for the uniform prior).
    """

    explicit: npt.NDArray[np.float64] | sp.csr_array | None
    spread: npt.NDArray[np.float64]
    weights: npt.NDArray[np.float64]

    @property
    def n_situations(self) -> int:
        """Rows covered."""
        return int(self.spread.shape[0])

    def mass(self) -> npt.NDArray[np.float64]:
        """Each row's total pseudo-count (the prior's weight against the row's data)."""
        out = self.spread * float(self.weights.sum())
        if self.explicit is not None:
            out = out + np.asarray(self.explicit.sum(axis=1), dtype=np.float64).ravel()
        return np.asarray(out, dtype=np.float64)

    def row_entries(self, i: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """Columns and values of row ``i``'s explicit part (no rank-one part)."""
        e = self.explicit
        if e is None:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        if isinstance(e, np.ndarray):
            cols = np.flatnonzero(e[i])
            return cols.astype(np.int64), np.asarray(e[i, cols], dtype=np.float64)
        lo, hi = int(e.indptr[i]), int(e.indptr[i + 1])
        return e.indices[lo:hi].astype(np.int64), np.asarray(e.data[lo:hi], dtype=np.float64)

    def dense(self) -> npt.NDArray[np.float64] | float:
        """The pseudo-counts as a dense (situations, states) array, or a scalar when uniform.

        Only for models stored dense (the caller has the memory for it).
        """
        uniform = bool((self.weights == 1.0).all()) and np.unique(self.spread).size <= 1
        if self.explicit is None and uniform:
            return float(self.spread[0]) if self.spread.size else 0.0
        out = np.outer(self.spread, self.weights)
        if self.explicit is not None:
            e = self.explicit
            out += e if isinstance(e, np.ndarray) else e.toarray()
        return out


def make_pseudo_counts(
    n_situations: int,
    n_states: int,
    config: EstimatorConfig,
    *,
    prior: Matrix | None = None,
    support: sp.csr_array | None = None,
) -> PseudoCounts:
    """The pseudo-counts of an estimator, in the storage of the prior or support they come from.

    Args:
        n_situations: Rows to estimate.
        n_states: States (columns).
        config: The estimator.
        prior: Informative prior: its situation rows as an ndarray or CSR (situations x states),
            or a square :class:`SparsePlusRankOne` whose situation rows are used.
        support: (situations x states) boolean pattern where the symmetric prior puts ``alpha``
            (support ``possible`` or ``observed``, failures included); None for all states.

    Returns:
        The pseudo-counts; all zero for ``mle``.
    """
    ones = np.ones(n_states)
    zero = np.zeros(n_situations)
    if config.name == "mle":
        return PseudoCounts(None, zero, ones)
    if prior is not None:
        weight = config.prior_weight if config.prior_weight is not None else 1.0
        if isinstance(prior, SparsePlusRankOne):
            if prior.shape != (n_states, n_states):
                raise ModelError(f"prior SCG has shape {prior.shape}, expected {(n_states,) * 2}")
            part = sp.csr_array(prior.sparse[:n_situations]) * weight
            return PseudoCounts(part, weight * prior.spread[:n_situations], prior.weights)
        if prior.shape != (n_situations, n_states):
            raise ModelError(
                f"prior SCG has shape {prior.shape}, expected {(n_situations, n_states)}"
            )
        if isinstance(prior, np.ndarray):
            return PseudoCounts(weight * prior, zero, ones)
        return PseudoCounts(sp.csr_array(prior * weight), zero, ones)
    if support is not None:
        pattern = sp.csr_array(support, dtype=np.float64)
        pattern.data[:] = config.alpha
        pattern.eliminate_zeros()
        return PseudoCounts(pattern, zero, ones)
    return PseudoCounts(None, np.full(n_situations, float(config.alpha)), ones)


def pseudo_counts(
    n_situations: int,
    n_states: int,
    config: EstimatorConfig,
    prior: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64] | float:
    """The Dirichlet pseudo-counts of the situation rows as a dense array (a scalar when symmetric).

    For models stored dense; :func:`make_pseudo_counts` keeps any storage.
    """
    if config.name == "mle":
        return 0.0
    if prior is not None:
        if prior.shape != (n_situations, n_states):
            raise ModelError(
                f"prior SCG has shape {prior.shape}, expected {(n_situations, n_states)}"
            )
        weight = config.prior_weight if config.prior_weight is not None else 1.0
        return weight * prior
    return config.alpha


def estimate_rows(
    rows: npt.NDArray[np.float64],
    row_index: npt.NDArray[np.int64],
    config: EstimatorConfig,
    *,
    pseudo: npt.NDArray[np.float64] | float = 0.0,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Estimate dense situation rows (``rows[r]`` is state ``row_index[r]``), flag unseen ones."""
    n_states = rows.shape[1]
    unseen = rows.sum(axis=1) <= 0
    post = rows + pseudo
    total = post.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(total > 0, post / np.where(total > 0, total, 1.0), 0.0)
    if unseen.any():
        if config.unseen == "self-loop":
            out[unseen] = 0.0
            out[np.flatnonzero(unseen), row_index[unseen]] = 1.0
        else:  # uniform over all states (also the choice under policy "error", checked earlier)
            out[unseen] = 1.0 / n_states
    return out, unseen


@dataclass(frozen=True, eq=False)
class Estimate:
    """An estimated model: its matrix, the situations never left, the rows the prior outweighs.

    Attributes:
        matrix: dense, CSR or sparse plus rank-one (failures absorbing).
        unseen: indices of situations never left in the data.
        prior_dominated: indices of seen situations whose pseudo-mass exceeds their count.
    """

    matrix: Matrix
    unseen: tuple[int, ...]
    prior_dominated: tuple[int, ...]


def _uniform_spread(weights: npt.NDArray[np.float64], n_states: int) -> float | None:
    """The rank-one coefficient making a row uniform, when ``weights`` is constant."""
    if weights.size and float(weights.min()) == float(weights.max()) > 0:
        return 1.0 / (n_states * float(weights[0]))
    return None


def _csr(counts: Any, n_states: int) -> sp.csr_array:
    """Counts as CSR float64 without stored zeros, sorted (the caller's array is not changed)."""
    csr = sp.csr_array(counts, dtype=np.float64, shape=(n_states, n_states), copy=True)
    csr.sum_duplicates()
    csr.eliminate_zeros()
    csr.sort_indices()
    return csr


def estimate_matrix(
    counts: npt.NDArray[np.float64] | sp.sparray | sp.spmatrix,
    n_situations: int,
    config: EstimatorConfig,
    *,
    pseudo: PseudoCounts | None = None,
    state_names: Sequence[str] | None = None,
    layout: Literal["dense", "sparse"] | None = None,
) -> Estimate:
    """Estimate the matrix from dense or sparse counts into the storage the layout rule says.

    The explicit part (counts and explicit pseudo-counts, failure self-loops) decides: dense by
    :func:`save_odd.scg.storage.storage_layout` gives the dense estimate exactly as for small
    models; sparse gives CSR, or :class:`SparsePlusRankOne` when rows have a rank-one part (the
    uniform prior over all states, or unseen rows under policy ``uniform``). No dense
    (states x states) array is made on the sparse path.

    Args:
        counts: (states x states) non-negative counts, ndarray or any scipy.sparse.
        n_situations: The first rows are situations; the others are failures (absorbing).
        config: The estimator.
        pseudo: The pseudo-counts (:func:`make_pseudo_counts`); from ``config`` when None.
        state_names: Names for the error under policy ``error``.
        layout: Force ``dense`` or ``sparse`` storage (None: the layout rule).

    Returns:
        The estimate.

    Raises:
        NotStochasticError: Unseen situations under policy ``error``.
    """
    n_states = int(counts.shape[0])
    pseudo = pseudo or make_pseudo_counts(n_situations, n_states, config)
    csr = _csr(counts, n_states)
    rows = sp.csr_array(csr[:n_situations])
    n = np.asarray(rows.sum(axis=1), dtype=np.float64).ravel()
    unseen_mask = n <= 0
    unseen_idx = np.flatnonzero(unseen_mask)
    if unseen_idx.size and config.unseen == "error":
        names = state_names or tuple(f"#{i}" for i in range(n_states))
        listed = ", ".join(names[i] for i in unseen_idx[:10])
        raise NotStochasticError(f"situations never left in the data (policy 'error'): {listed}")
    mass = pseudo.mass()
    dominated = tuple(int(i) for i in np.flatnonzero(~unseen_mask & (mass > n)))
    unseen = tuple(int(i) for i in unseen_idx)
    if layout == "dense" or (layout is None and n_states <= DENSE_STATES):  # the rule, early
        return Estimate(_dense_estimate(csr, n_situations, config, pseudo), unseen, dominated)
    sparse, spread = _sparse_estimate(rows, n_states, config, pseudo, unseen_mask)
    if layout is None and storage_layout(sparse) == "dense":
        return Estimate(_dense_estimate(csr, n_situations, config, pseudo), unseen, dominated)
    if (spread > 0).any():
        return Estimate(SparsePlusRankOne(sparse, spread, pseudo.weights), unseen, dominated)
    return Estimate(sparse, unseen, dominated)


def _sparse_estimate(
    rows: sp.csr_array,
    n_states: int,
    config: EstimatorConfig,
    pseudo: PseudoCounts,
    unseen_mask: npt.NDArray[np.bool_],
) -> tuple[sp.csr_array, npt.NDArray[np.float64]]:
    """The explicit part (CSR) and the rank-one spread of the estimate of the situations' rows.

    Seen rows are posterior means; unseen rows follow ``config.unseen`` (a self-loop, the
    uniform row as rank-one spread, or explicit rows of 1/N where the weights are not
    uniform); failure rows are self-loops.
    """
    n_situations = int(rows.shape[0])
    unseen_idx = np.flatnonzero(unseen_mask)
    post = rows if pseudo.explicit is None else sp.csr_array(rows + sp.csr_array(pseudo.explicit))
    post.sum_duplicates()
    post.eliminate_zeros()
    total = np.asarray(post.sum(axis=1), dtype=np.float64).ravel()
    total += pseudo.spread * float(pseudo.weights.sum())
    safe = np.where(total > 0, total, 1.0)
    row_of = np.repeat(np.arange(n_situations), np.diff(post.indptr))
    keep = ~unseen_mask[row_of]
    data = post.data[keep] / safe[row_of[keep]]
    r_parts = [row_of[keep]]
    c_parts = [post.indices[keep].astype(np.int64)]
    d_parts = [data]
    spread = np.zeros(n_states)
    spread[:n_situations] = np.where(unseen_mask | (total <= 0), 0.0, pseudo.spread / safe)
    if unseen_idx.size:
        uniform_u = _uniform_spread(pseudo.weights, n_states)
        if config.unseen == "self-loop":
            r_parts.append(unseen_idx)
            c_parts.append(unseen_idx)
            d_parts.append(np.ones(unseen_idx.size))
        elif uniform_u is not None:
            spread[unseen_idx] = uniform_u
        else:  # a rank-one part that cannot be made uniform: explicit rows of 1/N
            r_parts.append(np.repeat(unseen_idx, n_states))
            c_parts.append(np.tile(np.arange(n_states), unseen_idx.size))
            d_parts.append(np.full(unseen_idx.size * n_states, 1.0 / n_states))
    fail = np.arange(n_situations, n_states, dtype=np.int64)
    r_parts.append(fail)
    c_parts.append(fail)
    d_parts.append(np.ones(fail.size))
    sparse = sp.csr_array(
        (np.concatenate(d_parts), (np.concatenate(r_parts), np.concatenate(c_parts))),
        shape=(n_states, n_states),
    )
    sparse.sort_indices()
    return sparse, spread


def _dense_estimate(
    csr: sp.csr_array, n_situations: int, config: EstimatorConfig, pseudo: PseudoCounts
) -> npt.NDArray[np.float64]:
    """The dense estimate, computed exactly as small models always were."""
    n_states = int(csr.shape[0])
    rows = np.asarray(csr[:n_situations].toarray(), dtype=np.float64)
    P = np.zeros((n_states, n_states))
    P[:n_situations], _ = estimate_rows(
        rows, np.arange(n_situations, dtype=np.int64), config, pseudo=pseudo.dense()
    )
    fail = np.arange(n_situations, n_states)
    P[fail, fail] = 1.0
    return P


def estimate_row(
    i: int,
    cols: npt.NDArray[np.int64],
    vals: npt.NDArray[np.float64],
    n_states: int,
    config: EstimatorConfig,
    pseudo_cols: npt.NDArray[np.int64],
    pseudo_vals: npt.NDArray[np.float64],
    spread: float,
    weights: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], float, bool]:
    """One situation row of a sparse estimate (as :func:`estimate_matrix` makes it).

    Args:
        i: The row's state index (its self-loop when unseen).
        cols: Columns of the row's counts, sorted and distinct (as
            :func:`~save_odd.scg.storage.count_row` gives them).
        vals: The counts.
        n_states: States.
        config: The estimator.
        pseudo_cols: Columns of the row's explicit pseudo-counts.
        pseudo_vals: Their values.
        spread: The row's rank-one pseudo-count coefficient.
        weights: The rank-one part's vector.

    Returns:
        Columns and values of the row's explicit part, its rank-one coefficient, and whether the
        row is unseen (it then follows the policy ``config.unseen``).
    """
    n = float(vals.sum())
    if n <= 0:
        if config.unseen == "self-loop":
            return np.array([i], dtype=np.int64), np.ones(1), 0.0, True
        uniform_u = _uniform_spread(weights, n_states)
        if uniform_u is not None:
            return np.zeros(0, dtype=np.int64), np.zeros(0), uniform_u, True
        return np.arange(n_states, dtype=np.int64), np.full(n_states, 1.0 / n_states), 0.0, True
    if pseudo_cols.size:
        all_cols = np.concatenate([cols, pseudo_cols])
        all_vals = np.concatenate([vals, pseudo_vals])
        out_cols, inverse = np.unique(all_cols, return_inverse=True)
        post = np.zeros(out_cols.size)
        np.add.at(post, inverse, all_vals)
    else:  # the symmetric prior's rows: the counts' own sorted columns, the same sums
        out_cols, post = cols, np.array(vals, dtype=np.float64)
    keep = post != 0
    out_cols, post = out_cols[keep], post[keep]
    total = float(post.sum()) + spread * float(weights.sum())
    return out_cols.astype(np.int64), post / total, spread / total, False


def estimate(
    counts: npt.NDArray[np.float64],
    n_situations: int,
    config: EstimatorConfig,
    *,
    prior: npt.NDArray[np.float64] | None = None,
    state_names: Sequence[str] | None = None,
) -> tuple[Matrix, tuple[int, ...]]:
    """Estimate the probability matrix from counts; failures (rows >= n_situations) absorb.

    Returns the matrix (stored as :func:`estimate_matrix` decides) and the indices of
    situations never left in the data.

    >>> c = np.array([[3.0, 1.0], [0.0, 0.0]])
    >>> P, unseen = estimate(c, 1, EstimatorConfig("mle"))
    >>> P.tolist(), unseen
    ([[0.75, 0.25], [0.0, 1.0]], ())
    >>> estimate(c, 1, EstimatorConfig("bayes", alpha=1.0))[0][0].tolist()
    [0.6666666666666666, 0.3333333333333333]
    """
    n_states = counts.shape[0]
    pseudo = make_pseudo_counts(n_situations, n_states, config, prior=prior)
    out = estimate_matrix(counts, n_situations, config, pseudo=pseudo, state_names=state_names)
    return out.matrix, out.unseen


def validate_stochastic(
    matrix: Matrix, states: Sequence[str], *, n_rows: int | None = None
) -> None:
    """Raise :class:`NotStochasticError` naming the first bad row (of the first ``n_rows``)."""
    rows = matrix.shape[0] if n_rows is None else n_rows
    if isinstance(matrix, SparsePlusRankOne) or issparse(matrix):
        csr = (
            matrix.sparse if isinstance(matrix, SparsePlusRankOne) else cast("sp.csr_array", matrix)
        )
        data = csr.data[: int(csr.indptr[rows])]
        if data.size and (np.isnan(data).any() or data.min() < 0):
            bad_entry = int(np.flatnonzero(np.isnan(data) | (data < 0))[0])
            row = int(np.searchsorted(csr.indptr, bad_entry, side="right") - 1)
            raise NotStochasticError(f"row for state {states[row]!r} has a negative or NaN entry")
        if isinstance(matrix, SparsePlusRankOne):
            sums = matrix.row_sums()[:rows]
        else:
            sums = np.asarray(sp.csr_array(csr[:rows]).sum(axis=1)).ravel()
    else:
        matrix = matrix[:rows]
        bad = np.isnan(matrix).any(axis=1) | (matrix < 0).any(axis=1)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            col = int(np.flatnonzero(np.isnan(matrix[row]) | (matrix[row] < 0))[0])
            raise NotStochasticError(
                f"row for state {states[row]!r} has entry {float(matrix[row, col])!r} "
                f"towards {states[col]!r}; probabilities must be >= 0"
            )
        sums = matrix.sum(axis=1)
    off = np.abs(sums - 1.0) > STOCHASTIC_TOLERANCE
    if off.any():
        row = int(np.flatnonzero(off)[0])
        raise NotStochasticError(
            f"row for state {states[row]!r} sums to {sums[row]:.12g}, "
            f"expected 1 +- {STOCHASTIC_TOLERANCE:g}"
        )


def possible_support(odd: ODD | None, n_situations: int) -> sp.csr_array:
    """The ODD's possible situation changes, for prior support ``possible``."""
    if odd is None:
        raise OptionError("prior support 'possible' needs the ODD (its possible transitions)")
    possible = odd.possible_transitions()
    if possible.shape != (n_situations, n_situations):
        raise ModelError(
            f"the ODD has {possible.shape[0]} situations, the model {n_situations}: "
            "prior support 'possible' needs the model of that ODD"
        )
    return possible


def with_failures(possible: sp.csr_array, n_states: int) -> sp.csr_array:
    """A (situations x situations) pattern widened to every state, each failure included."""
    n_sit = possible.shape[0]
    n_fail = n_states - n_sit
    fails = sp.csr_array(
        (
            np.ones(n_sit * n_fail, dtype=bool),
            np.tile(np.arange(n_sit, n_states, dtype=np.int64), n_sit),
            np.arange(0, n_sit * n_fail + 1, max(n_fail, 1), dtype=np.int64)
            if n_fail
            else np.zeros(n_sit + 1, dtype=np.int64),
        ),
        shape=(n_sit, n_states),
    )
    wide = sp.csr_array((possible.data, possible.indices, possible.indptr), shape=(n_sit, n_states))
    out = sp.csr_array(wide.astype(bool) + fails, dtype=bool)
    out.sort_indices()
    return out


def observed_support(counts: Any, n_situations: int, n_states: int) -> sp.csr_array:
    """Where the counts of each situation row are positive, plus every failure."""
    rows = sp.csr_array(counts[:n_situations], dtype=np.float64)
    rows.eliminate_zeros()
    seen = sp.csr_array((rows.data > 0, rows.indices, rows.indptr), shape=rows.shape)
    no_fail = sp.csr_array((n_situations, n_situations), dtype=bool)
    return with_failures(no_fail, n_states) + seen if n_states > n_situations else seen
