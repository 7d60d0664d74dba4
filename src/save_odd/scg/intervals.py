"""Per-transition probability intervals from counts: Beta posterior marginals or Clopper-Pearson.

Dense counts give dense ``(lower, upper)`` arrays. Sparse counts give two :class:`SparseBound`
matrices: the explicit entries of the observed (and prior) successors plus one constant per
row on every other state, since every unobserved entry of a row has the same marginal (for
the uniform Dirichlet prior ``Beta(alpha, n_i + alpha (N - 1))``): never ``N^2`` entries.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, TypeAlias, overload

import numpy as np
import numpy.typing as npt

from save_odd.errors import ModelError, OptionError
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.estimators import EstimatorConfig, pseudo_counts
from save_odd.scg.lowrank import SparsePlusRankOne

__all__ = [
    "IntervalBound",
    "Simultaneity",
    "SparseBound",
    "bounds_of_matrix",
    "per_entry_delta",
    "transition_intervals",
]

Simultaneity = Literal["none", "row", "model"]


def _canonical_csr(
    rows: npt.NDArray[np.int64],
    cols: npt.NDArray[np.int64],
    data: npt.NDArray[np.float64],
    n: int,
) -> sp.csr_array:
    """CSR from distinct ``(row, col)`` triplets, sorted, keeping explicit zeros."""
    order = np.lexsort((cols, rows))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    out = sp.csr_array(
        (np.asarray(data, dtype=np.float64)[order], cols[order].astype(np.int64), indptr),
        shape=(n, n),
    )
    out.has_sorted_indices = True
    return out


@dataclass(frozen=True, eq=False)
class SparseBound:
    """A bound matrix held as explicit entries plus one value per row on every other state.

    Entry ``(i, j)`` is ``explicit[i, j]`` when ``j`` is stored in row ``i`` of ``explicit``
    (a stored zero counts as explicit), and ``rest[i]`` otherwise. Lower and upper bounds of
    one model share one pattern. ``n_states + nnz`` numbers, never ``N^2``.

    Attributes:
        explicit: (n, n) CSR float64, sorted indices, stored zeros kept.
        rest: (n,) the value of every entry of row ``i`` outside its explicit pattern.

    Example:
        >>> b = SparseBound(sp.csr_array(np.array([[0.5, 0.0], [0.0, 1.0]])), np.array([0.1, 0]))
        >>> b.toarray().tolist(), (b @ np.array([1.0, 2.0])).tolist()
        ([[0.5, 0.1], [0.0, 1.0]], [0.7, 2.0])
    """

    explicit: sp.csr_array
    rest: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        csr = sp.csr_array(self.explicit, dtype=np.float64)
        if csr.ndim != 2 or csr.shape[0] != csr.shape[1]:
            raise ModelError(f"a bound matrix must be square, got shape {csr.shape}")
        if not csr.has_canonical_format:
            csr = csr.copy()  # the caller's arrays stay as they are
            csr.sum_duplicates()  # sorts the indices; stored zeros stay explicit
        rest = np.array(self.rest, dtype=np.float64).reshape(-1)
        if rest.shape != (csr.shape[0],):
            raise ModelError(f"rest has {rest.size} entries, expected {csr.shape[0]}")
        rest.setflags(write=False)
        object.__setattr__(self, "explicit", csr)
        object.__setattr__(self, "rest", rest)

    @classmethod
    def of_dense(cls, matrix: Any) -> SparseBound:
        """The non-zeros of a dense (or scipy.sparse) matrix as explicit entries, rest 0."""
        csr = sp.csr_array(matrix, dtype=np.float64)
        csr.eliminate_zeros()
        return cls(csr, np.zeros(csr.shape[0]))

    @property
    def shape(self) -> tuple[int, int]:
        """(n, n)."""
        n = int(self.explicit.shape[0])
        return (n, n)

    def column(self, j: int) -> npt.NDArray[np.float64]:
        """(n,) column ``j``: each row's explicit entry there, or its ``rest`` value."""
        out = np.array(self.rest)
        col = sp.csc_array(self.explicit[:, [j]])
        out[col.indices] = col.data
        return out

    @property
    def n_explicit(self) -> npt.NDArray[np.int64]:
        """(n,) explicit entries per row."""
        return np.asarray(np.diff(self.explicit.indptr), dtype=np.int64)

    @property
    def n_rest(self) -> npt.NDArray[np.int64]:
        """(n,) entries per row that take the row's ``rest`` value."""
        return self.shape[0] - self.n_explicit

    def pattern(self) -> sp.csr_array:
        """(n, n) CSR of ones on the explicit pattern."""
        csr = self.explicit
        return sp.csr_array(
            (np.ones(csr.indices.size), csr.indices, csr.indptr), shape=csr.shape, copy=False
        )

    def row_sums(self) -> npt.NDArray[np.float64]:
        """Each row's sum, without forming it."""
        explicit = np.asarray(self.explicit.sum(axis=1), dtype=np.float64).ravel()
        return explicit + self.rest * self.n_rest

    def __matmul__(self, other: Any) -> npt.NDArray[np.float64]:
        """``B @ x`` for a vector (n,) or a block (n, m): O(nnz + n) per column."""
        x = np.asarray(other, dtype=np.float64)
        pattern = self.pattern()
        inside = np.asarray(pattern @ x, dtype=np.float64)
        out = np.asarray(self.explicit @ x, dtype=np.float64)
        if x.ndim == 1:
            return np.asarray(out + self.rest * (float(x.sum()) - inside), dtype=np.float64)
        return np.asarray(
            out + self.rest[:, None] * (x.sum(axis=0)[None, :] - inside), dtype=np.float64
        )

    def row(self, i: int) -> npt.NDArray[np.float64]:
        """Row ``i`` as a dense vector (n entries)."""
        out = np.full(self.shape[0], self.rest[i])
        lo, hi = int(self.explicit.indptr[i]), int(self.explicit.indptr[i + 1])
        out[self.explicit.indices[lo:hi]] = self.explicit.data[lo:hi]
        return out

    def toarray(self) -> npt.NDArray[np.float64]:
        """The full dense matrix (n^2 floats: callers check the memory first)."""
        n = self.shape[0]
        out = np.repeat(self.rest[:, None], n, axis=1)
        csr = self.explicit
        rows = np.repeat(np.arange(n), np.diff(csr.indptr))
        out[rows, csr.indices] = csr.data
        return out

    def entries(self) -> int:
        """Entries of the full matrix that are > 0, counted without forming it."""
        return int(np.count_nonzero(self.explicit.data > 0.0)) + int(
            self.n_rest[self.rest > 0.0].sum()
        )

    def with_exact(self, index: npt.ArrayLike, value: float = 1.0) -> SparseBound:
        """A copy whose rows ``index`` are exactly one self-loop of ``value`` (rest 0)."""
        idx = np.unique(np.asarray(index, dtype=np.int64).reshape(-1))
        n = self.shape[0]
        csr = self.explicit
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(csr.indptr))
        keep = ~np.isin(rows, idx)
        out = _canonical_csr(
            np.concatenate([rows[keep], idx]),
            np.concatenate([csr.indices[keep].astype(np.int64), idx]),
            np.concatenate([csr.data[keep], np.full(idx.size, value)]),
            n,
        )
        rest = np.array(self.rest)
        rest[idx] = 0.0
        return SparseBound(out, rest)


IntervalBound: TypeAlias = npt.NDArray[np.float64] | SparseBound
"""One bound matrix: a dense array (dense models) or a :class:`SparseBound`."""


def bounds_of_matrix(matrix: Any) -> tuple[SparseBound, SparseBound]:
    """Degenerate intervals ``[P, P]`` of a CSR or :class:`SparsePlusRankOne` matrix.

    A rank-one part with equal weights on every state is a per-row constant (``rest``).

    Args:
        matrix: A scipy.sparse or :class:`SparsePlusRankOne` transition matrix.

    Returns:
        ``(lower, upper)``, the same :class:`SparseBound` twice.

    Raises:
        ModelError: A rank-one part whose weights differ between states.
    """
    if isinstance(matrix, SparsePlusRankOne):
        w = matrix.weights
        if w.size and not np.all(w == w[0]):
            raise ModelError("intervals of a rank-one matrix need equal weights on every state")
        spread = matrix.spread * (float(w[0]) if w.size else 0.0)
        csr = matrix.sparse
        rows = np.repeat(np.arange(csr.shape[0]), np.diff(csr.indptr))
        explicit = sp.csr_array((csr.data + spread[rows], csr.indices, csr.indptr), shape=csr.shape)
        bound = SparseBound(explicit, spread)
    else:
        bound = SparseBound.of_dense(matrix)
    return bound, bound


def per_entry_delta(delta: float, n_states: int, n_rows: int, simultaneous: Simultaneity) -> float:
    """Bonferroni split of the error ``delta``: per entry, across a row, or across the model.

    ``row`` divides by the row's number of entries, so that with probability >= 1 - delta every
    entry of that row lies in its interval; ``model`` also divides by the number of uncertain
    rows, so that the statement holds for the whole matrix at once (union bound).
    """
    if simultaneous == "none":
        return delta
    if simultaneous == "row":
        return delta / n_states
    if simultaneous == "model":
        return delta / (n_states * max(n_rows, 1))
    raise OptionError(f"simultaneous must be none, row or model, got {simultaneous!r}")


@overload
def transition_intervals(
    counts: npt.NDArray[np.float64],
    n_situations: int,
    config: EstimatorConfig,
    *,
    confidence: float = ...,
    simultaneous: Simultaneity = ...,
    prior: Any = ...,
    sinks: npt.NDArray[np.int64] | None = ...,
    pseudo: Any = ...,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...


@overload
def transition_intervals(
    counts: sp.csr_array | sp.coo_array | sp.csc_array,
    n_situations: int,
    config: EstimatorConfig,
    *,
    confidence: float = ...,
    simultaneous: Simultaneity = ...,
    prior: Any = ...,
    sinks: npt.NDArray[np.int64] | None = ...,
    pseudo: Any = ...,
) -> tuple[SparseBound, SparseBound]: ...


def transition_intervals(
    counts: Any,
    n_situations: int,
    config: EstimatorConfig,
    *,
    confidence: float = 0.95,
    simultaneous: Simultaneity = "none",
    prior: Any = None,
    sinks: npt.NDArray[np.int64] | None = None,
    pseudo: Any = None,
) -> tuple[IntervalBound, IntervalBound]:
    """Lower and upper bounds of every transition probability, equal-tailed.

    Bayes: quantiles of the Beta marginal Beta(c_ij + a_ij, A_i - c_ij - a_ij) of the Dirichlet
    posterior. MLE: Clopper-Pearson exact binomial intervals; a row with no data gets [0, 1].
    Failure rows and sinks are known exactly (a self-loop of probability 1).

    Dense counts (an ndarray) give dense arrays; sparse counts give two :class:`SparseBound`
    with the same values, the entries no data and no prior pseudo-count touch being the
    per-row constant (so a uniform prior over ``N`` states costs ``nnz + N``, not ``N^2``).
    The prior's pseudo-counts: ``pseudo`` when given ((n_situations, n_states), dense or
    sparse: e.g. ``alpha`` on the ODD's possible successors and the failures), else the
    estimator's (``alpha`` on every state; with ``config.support == "observed"`` on the
    observed successors and the failures; ``prior_weight * prior`` for an informative prior).

    >>> lo, hi = transition_intervals(np.array([[5.0, 5.0], [0.0, 0.0]]), 1,
    ...                                EstimatorConfig("mle"), confidence=0.95)
    >>> [round(float(x), 4) for x in (lo[0, 0], hi[0, 0])]
    [0.1871, 0.8129]
    """
    if not 0 < confidence < 1:
        raise OptionError(f"confidence must be in (0, 1), got {confidence}")
    if issparse(counts):
        return _sparse_intervals(
            sp.csr_array(counts, dtype=np.float64),
            n_situations,
            config,
            confidence=confidence,
            simultaneous=simultaneous,
            prior=prior,
            sinks=sinks,
            pseudo=pseudo,
        )
    counts = np.asarray(counts, dtype=np.float64)
    n_states = counts.shape[0]
    delta = per_entry_delta(1.0 - confidence, n_states, n_situations, simultaneous)
    rows = counts[:n_situations]
    n = rows.sum(axis=1, keepdims=True)
    lo = np.zeros((n_states, n_states))
    hi = np.zeros((n_states, n_states))
    if config.name == "bayes":
        pseudo_rows = np.broadcast_to(
            _dense_pseudo(rows, n_situations, n_states, config, prior, pseudo), rows.shape
        )
        a = rows + pseudo_rows
        lo_s, hi_s = _beta_bounds(a, (n + pseudo_rows.sum(axis=1, keepdims=True)) - a, delta)
        no_info = a.sum(axis=1) <= 0
        lo_s[no_info] = 0.0
        hi_s[no_info] = 1.0
    else:
        lo_s, hi_s = _clopper_pearson(rows, np.broadcast_to(n, rows.shape), delta)
    lo[:n_situations] = np.clip(np.nan_to_num(lo_s, nan=0.0), 0.0, 1.0)
    hi[:n_situations] = np.clip(np.nan_to_num(hi_s, nan=1.0), 0.0, 1.0)
    exact = np.arange(n_situations, n_states)
    if sinks is not None and sinks.size:
        exact = np.concatenate([np.asarray(sinks, dtype=np.int64), exact])
    lo[exact] = 0.0
    hi[exact] = 0.0
    lo[exact, exact] = 1.0
    hi[exact, exact] = 1.0
    return lo, hi


def _possible_needs_pseudo() -> ModelError:
    return ModelError(
        "intervals of a prior with support 'possible' need its pseudo-counts (pseudo=): "
        "the ODD's possible transitions"
    )


def _dense_pseudo(
    rows: npt.NDArray[np.float64],
    n_situations: int,
    n_states: int,
    config: EstimatorConfig,
    prior: Any,
    pseudo: Any,
) -> npt.NDArray[np.float64]:
    """The pseudo-counts of the situation rows of a dense model (a scalar or an array)."""
    if pseudo is not None:
        dense = pseudo.toarray() if issparse(pseudo) else np.asarray(pseudo, dtype=float)
        if np.ndim(dense) and np.shape(dense) != rows.shape:
            raise ModelError(f"pseudo-counts have shape {np.shape(dense)}, expected {rows.shape}")
        return np.asarray(dense, dtype=np.float64)
    support = getattr(config, "support", "all")
    if prior is None and support == "observed":
        mask = rows > 0
        mask[:, n_situations:] = True
        return config.alpha * mask.astype(np.float64)
    if prior is None and support == "possible":
        raise _possible_needs_pseudo()
    value = pseudo_counts(n_situations, n_states, config, prior)
    if issparse(value):
        return np.asarray(value.toarray(), dtype=np.float64)  # type: ignore[union-attr]
    return np.asarray(value, dtype=np.float64)


def _sparse_pseudo(
    rows: sp.csr_array,
    n_situations: int,
    config: EstimatorConfig,
    prior: Any,
    pseudo: Any,
) -> float | sp.csr_array:
    """The pseudo-counts of the situation rows: ``alpha`` on every state, or a CSR matrix."""
    shape = rows.shape
    if pseudo is None and prior is not None:
        if tuple(prior.shape) != tuple(shape):
            raise ModelError(f"prior SCG has shape {tuple(prior.shape)}, expected {shape}")
        weight = config.prior_weight if config.prior_weight is not None else 1.0
        pseudo = sp.csr_array(prior, dtype=np.float64) * weight
    elif pseudo is None:
        support = getattr(config, "support", "all")
        if support == "possible":
            raise _possible_needs_pseudo()
        if support != "observed":
            return float(config.alpha)
        failures = sp.csr_array(np.ones((shape[0], shape[1] - n_situations)), dtype=np.float64)
        pattern = sp.csr_array(rows > 0, dtype=np.float64)
        pad = sp.csr_array((shape[0], n_situations))
        pseudo = (pattern + sp.hstack([pad, failures], format="csr") > 0) * config.alpha
    out = sp.csr_array(pseudo, dtype=np.float64)
    if out.shape != shape:
        raise ModelError(f"pseudo-counts have shape {out.shape}, expected {shape}")
    out.eliminate_zeros()
    return out


def _beta_bounds(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], delta: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Equal-tailed quantiles of Beta(a, b); [0, 0] where a = 0, upper 1 where b = 0."""
    from scipy.stats import beta  # scipy.stats costs 0.4 s to import: only where it is used

    with np.errstate(invalid="ignore"):
        safe_a, safe_b = np.maximum(a, 1e-300), np.maximum(b, 1e-300)
        lo = np.where(a > 0, beta.ppf(delta / 2, safe_a, safe_b), 0.0)
        hi = np.where(a > 0, np.where(b > 0, beta.ppf(1 - delta / 2, safe_a, safe_b), 1.0), 0.0)
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


def _clopper_pearson(
    x: npt.NDArray[np.float64], n: npt.NDArray[np.float64], delta: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Clopper-Pearson bounds of ``x`` successes in ``n`` trials."""
    from scipy.stats import beta

    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(x > 0, beta.ppf(delta / 2, np.maximum(x, 1), n - x + 1), 0.0)
        hi = np.where(x < n, beta.ppf(1 - delta / 2, x + 1, np.maximum(n - x, 1)), 1.0)
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


def _sparse_intervals(
    counts: sp.csr_array,
    n_situations: int,
    config: EstimatorConfig,
    *,
    confidence: float,
    simultaneous: Simultaneity,
    prior: Any,
    sinks: npt.NDArray[np.int64] | None,
    pseudo: Any,
) -> tuple[SparseBound, SparseBound]:
    """:func:`transition_intervals` of sparse counts, as two :class:`SparseBound`."""
    n_states = int(counts.shape[0])
    delta = per_entry_delta(1.0 - confidence, n_states, n_situations, simultaneous)
    rows = sp.csr_array(counts[:n_situations], dtype=np.float64, copy=True)
    rows.sum_duplicates()
    rows.eliminate_zeros()
    n = np.asarray(rows.sum(axis=1), dtype=np.float64).ravel()
    if config.name == "bayes":
        spread = _sparse_pseudo(rows, n_situations, config, prior, pseudo)
        if isinstance(spread, float):  # alpha on every state: unobserved entries share a marginal
            post = rows.copy()
            post.data = post.data + spread
            total = n + spread * n_states
            rest_a = np.full(n_situations, spread)
        else:
            post = sp.csr_array(rows + spread)
            post.sum_duplicates()
            total = n + np.asarray(spread.sum(axis=1), dtype=np.float64).ravel()
            rest_a = np.zeros(n_situations)
        entry_rows = np.repeat(np.arange(n_situations), np.diff(post.indptr))
        lo_e, hi_e = _beta_bounds(post.data, total[entry_rows] - post.data, delta)
        rest_lo, rest_hi = _beta_bounds(rest_a, total - rest_a, delta)
        no_info = total <= 0
        rest_lo[no_info], rest_hi[no_info] = 0.0, 1.0
        pattern = post
    else:
        entry_rows = np.repeat(np.arange(n_situations), np.diff(rows.indptr))
        lo_e, hi_e = _clopper_pearson(rows.data, n[entry_rows], delta)
        rest_lo, rest_hi = _clopper_pearson(np.zeros(n_situations), n, delta)
        pattern = rows
    indptr = np.concatenate(
        [pattern.indptr, np.full(n_states - n_situations, pattern.indptr[-1])]
    ).astype(np.int64)
    exact = np.arange(n_situations, n_states, dtype=np.int64)
    if sinks is not None and np.size(sinks):
        exact = np.concatenate([np.asarray(sinks, dtype=np.int64), exact])

    def bound(entries: npt.NDArray[np.float64], rest: npt.NDArray[np.float64]) -> SparseBound:
        clipped = np.clip(np.nan_to_num(entries, nan=0.0), 0.0, 1.0)
        csr = sp.csr_array(
            (clipped, pattern.indices.astype(np.int64), indptr), shape=(n_states, n_states)
        )
        full = np.concatenate([np.clip(rest, 0.0, 1.0), np.zeros(n_states - n_situations)])
        return SparseBound(csr, full).with_exact(exact)

    return bound(lo_e, np.nan_to_num(rest_lo, nan=0.0)), bound(
        hi_e, np.nan_to_num(rest_hi, nan=1.0)
    )
