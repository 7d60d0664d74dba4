"""Per-transition probability intervals from counts: Beta posterior marginals or Clopper-Pearson."""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from save_odd.errors import OptionError
from save_odd.scg.estimators import EstimatorConfig, pseudo_counts

__all__ = ["Simultaneity", "per_entry_delta", "transition_intervals"]

Simultaneity = Literal["none", "row", "model"]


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


def transition_intervals(
    counts: npt.NDArray[np.float64],
    n_situations: int,
    config: EstimatorConfig,
    *,
    confidence: float = 0.95,
    simultaneous: Simultaneity = "none",
    prior: npt.NDArray[np.float64] | None = None,
    sinks: npt.NDArray[np.int64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Lower and upper bounds of every transition probability, equal-tailed.

    Bayes: quantiles of the Beta marginal Beta(c_ij + a_ij, A_i - c_ij - a_ij) of the Dirichlet
    posterior. MLE: Clopper-Pearson exact binomial intervals; a row with no data gets [0, 1].
    Failure rows and sinks are known exactly (a self-loop of probability 1).

    >>> lo, hi = transition_intervals(np.array([[5.0, 5.0], [0.0, 0.0]]), 1,
    ...                                EstimatorConfig("mle"), confidence=0.95)
    >>> [round(float(x), 4) for x in (lo[0, 0], hi[0, 0])]
    [0.1871, 0.8129]
    """
    if not 0 < confidence < 1:
        raise OptionError(f"confidence must be in (0, 1), got {confidence}")
    from scipy.stats import beta  # scipy.stats costs 0.4 s to import: only where it is used

    n_states = counts.shape[0]
    delta = per_entry_delta(1.0 - confidence, n_states, n_situations, simultaneous)
    rows = counts[:n_situations]
    n = rows.sum(axis=1, keepdims=True)
    lo = np.zeros((n_states, n_states))
    hi = np.zeros((n_states, n_states))
    if config.name == "bayes":
        pseudo = np.broadcast_to(
            np.asarray(pseudo_counts(n_situations, n_states, config, prior), dtype=float),
            rows.shape,
        )
        a = rows + pseudo
        b = (n + pseudo.sum(axis=1, keepdims=True)) - a
        with np.errstate(invalid="ignore"):
            lo_s = np.where(
                a > 0, beta.ppf(delta / 2, np.maximum(a, 1e-300), np.maximum(b, 1e-300)), 0.0
            )
            hi_s = np.where(
                a > 0,
                np.where(
                    b > 0,
                    beta.ppf(1 - delta / 2, np.maximum(a, 1e-300), np.maximum(b, 1e-300)),
                    1.0,
                ),
                0.0,
            )
        no_info = a.sum(axis=1) <= 0
        lo_s[no_info] = 0.0
        hi_s[no_info] = 1.0
    else:
        x = rows
        nn = np.broadcast_to(n, rows.shape)
        with np.errstate(invalid="ignore", divide="ignore"):
            lo_s = np.where(x > 0, beta.ppf(delta / 2, np.maximum(x, 1), nn - x + 1), 0.0)
            hi_s = np.where(x < nn, beta.ppf(1 - delta / 2, x + 1, np.maximum(nn - x, 1)), 1.0)
        empty = n.ravel() <= 0
        lo_s[empty] = 0.0
        hi_s[empty] = 1.0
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
