"""Estimators from transition counts to a row-stochastic matrix: frequentist and Bayesian."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from save_odd.errors import ModelError, NotStochasticError, OptionError

__all__ = [
    "EstimatorConfig",
    "EstimatorName",
    "Matrix",
    "UnseenPolicy",
    "estimate",
    "estimate_rows",
    "pseudo_counts",
    "validate_stochastic",
]

Matrix: TypeAlias = npt.NDArray[np.float64] | sp.csr_array
EstimatorName: TypeAlias = Literal["mle", "bayes"]
UnseenPolicy: TypeAlias = Literal["self-loop", "uniform", "error"]
STOCHASTIC_TOLERANCE = 1e-9


@dataclass(frozen=True)
class EstimatorConfig:
    """How counts become probabilities.

    Attributes:
        name: ``mle`` (counts / row count) or ``bayes`` (Dirichlet posterior mean).
        alpha: concentration of the symmetric Dirichlet prior per state of the row (bayes).
        prior_weight: weight ``c`` of an informative prior from an earlier SCG (bayes); when a
            prior matrix is given, the pseudo-count of ``i -> j`` is ``c * prior[i, j]``.
        unseen: row of a situation never left in the data: ``self-loop``, ``uniform``, ``error``.
    """

    name: EstimatorName = "bayes"
    alpha: float = 1.0
    prior_weight: float | None = None
    unseen: UnseenPolicy = "self-loop"

    def __post_init__(self) -> None:
        if self.name not in ("mle", "bayes"):
            raise OptionError(f"estimator must be 'mle' or 'bayes', got {self.name!r}")
        if not self.alpha >= 0:
            raise OptionError(f"alpha must be >= 0, got {self.alpha}")
        if self.prior_weight is not None and not self.prior_weight > 0:
            raise OptionError(f"prior weight must be > 0, got {self.prior_weight}")
        if self.unseen not in ("self-loop", "uniform", "error"):
            raise OptionError(f"unseen policy must be self-loop, uniform or error: {self.unseen!r}")


def pseudo_counts(
    n_situations: int,
    n_states: int,
    config: EstimatorConfig,
    prior: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64] | float:
    """The Dirichlet pseudo-counts of the situation rows (a scalar when symmetric)."""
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
    """Estimate situation rows (``rows[r]`` is state ``row_index[r]``) and flag unseen ones."""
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


def estimate(
    counts: npt.NDArray[np.float64],
    n_situations: int,
    config: EstimatorConfig,
    *,
    prior: npt.NDArray[np.float64] | None = None,
    state_names: tuple[str, ...] | None = None,
) -> tuple[npt.NDArray[np.float64], tuple[int, ...]]:
    """Estimate the probability matrix from dense counts; failures (rows >= n_situations) absorb.

    Returns the matrix and the indices of situations never left in the data.

    >>> c = np.array([[3.0, 1.0], [0.0, 0.0]])
    >>> P, unseen = estimate(c, 1, EstimatorConfig("mle"))
    >>> P.tolist(), unseen
    ([[0.75, 0.25], [0.0, 1.0]], ())
    >>> estimate(c, 1, EstimatorConfig("bayes", alpha=1.0))[0][0].tolist()
    [0.6666666666666666, 0.3333333333333333]
    """
    n_states = counts.shape[0]
    pseudo = pseudo_counts(n_situations, n_states, config, prior)
    rows = counts[:n_situations]
    unseen_idx = np.flatnonzero(rows.sum(axis=1) <= 0)
    if unseen_idx.size and config.unseen == "error":
        names = state_names or tuple(f"#{i}" for i in range(n_states))
        listed = ", ".join(names[i] for i in unseen_idx[:10])
        raise NotStochasticError(f"situations never left in the data (policy 'error'): {listed}")
    P = np.zeros((n_states, n_states))
    P[:n_situations], _ = estimate_rows(
        rows, np.arange(n_situations, dtype=np.int64), config, pseudo=pseudo
    )
    fail = np.arange(n_situations, n_states)
    P[fail, fail] = 1.0
    return P, tuple(int(i) for i in unseen_idx)


def validate_stochastic(matrix: Matrix, states: tuple[str, ...]) -> None:
    """Raise :class:`NotStochasticError` naming the first bad row."""
    if isinstance(matrix, sp.csr_array | sp.csr_matrix):
        data = matrix.data
        if data.size and (np.isnan(data).any() or data.min() < 0):
            bad_entry = int(np.flatnonzero(np.isnan(data) | (data < 0))[0])
            row = int(np.searchsorted(matrix.indptr, bad_entry, side="right") - 1)
            raise NotStochasticError(f"row for state {states[row]!r} has a negative or NaN entry")
        sums = np.asarray(matrix.sum(axis=1)).ravel()
    else:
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
