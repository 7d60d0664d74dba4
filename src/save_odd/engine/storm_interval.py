"""Storm's interval DTMCs (stormpy, imported lazily): the reference for the robust check."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.budget import require_memory
from save_odd.engine.interval_sparse import SparseIntervals
from save_odd.engine.storm import require_stormpy, storm_query
from save_odd.errors import LimitError, OptionError
from save_odd.pctl.ast import Label, Next, Property, labels_in
from save_odd.pctl.evaluate import state_mask
from save_odd.scg.intervals import IntervalBound, SparseBound

__all__ = [
    "STORM_INTERVAL_BYTES",
    "STORM_INTERVAL_TRANSITIONS",
    "STORM_PRECISION",
    "StormIntervalModel",
    "interval_entries",
    "storm_interval_values",
]

STORM_PRECISION = "1e-13"
"""Absolute termination precision of Storm's robust value iteration (unbounded operators)."""

STORM_INTERVAL_TRANSITIONS = 20_000_000
"""Most transitions handed to Storm's interval models: each goes through one Python object
(``stormpy.Interval``), about a microsecond and 200 bytes apiece while the model is built."""

STORM_INTERVAL_BYTES = 200
"""Bytes per transition while a Storm interval model is built (Python objects, lists, Storm)."""


def _dense_entries(
    lower: NDArray[np.float64], upper: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    rows, cols = np.nonzero(upper > 0.0)  # row-major order, as the builder needs
    return rows.astype(np.int64), cols.astype(np.int64), lower[rows, cols], upper[rows, cols]


def interval_entries(
    lower: IntervalBound, upper: IntervalBound
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Every transition with upper bound > 0, in row-major order: ``(rows, cols, lo, hi)``.

    Refuses, before building anything, a model with more than
    :data:`STORM_INTERVAL_TRANSITIONS` of them (a rank-one part makes its rows full).

    Args:
        lower: Lower bounds (dense or :class:`SparseBound`).
        upper: Upper bounds (dense or :class:`SparseBound`).

    Returns:
        Four arrays of one entry per transition.

    Raises:
        LimitError: Too many transitions for Storm, or not enough memory to build them.
    """
    n = int(lower.shape[0])
    if isinstance(lower, SparseBound) or isinstance(upper, SparseBound):
        lo_b, hi_b = _aligned(lower, upper)
        _require_storm_size(hi_b.entries(), n)
        return _sparse_entries(lo_b, hi_b)
    _require_storm_size(int(np.count_nonzero(upper > 0.0)), n)
    return _dense_entries(lower, upper)


def _aligned(lower: IntervalBound, upper: IntervalBound) -> tuple[SparseBound, SparseBound]:
    """Both bounds as validated :class:`SparseBound` on one pattern."""
    prepared = SparseIntervals.of(
        lower if isinstance(lower, SparseBound) else SparseBound.of_dense(lower),
        upper if isinstance(upper, SparseBound) else SparseBound.of_dense(upper),
    )
    return prepared.lower, prepared.upper


def _require_storm_size(count: int, n: int) -> None:
    """Refuse more transitions than Storm's interval models take, or memory cannot hold."""
    if count > STORM_INTERVAL_TRANSITIONS:
        raise LimitError(
            f"Storm's interval models take at most {STORM_INTERVAL_TRANSITIONS:,} transitions; "
            f"this one has {count:,} ({n:,} states): use the native robust check"
        )
    require_memory(
        f"a Storm interval model of {count:,} transitions ({n:,} states)",
        STORM_INTERVAL_BYTES * count,
    )


def _sparse_entries(
    lower: SparseBound, upper: SparseBound
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`interval_entries` of aligned sparse bounds (rows with a shared part are full)."""
    n = lower.shape[0]
    csr = upper.explicit
    full = (upper.rest > 0.0) & (upper.n_rest > 0)
    per_row = np.where(full, n, upper.n_explicit)
    offset = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(per_row, out=offset[1:])
    total = int(offset[-1])
    rows = np.repeat(np.arange(n, dtype=np.int64), per_row)
    local = np.arange(total, dtype=np.int64) - offset[rows]
    cols = local.copy()  # full rows: every column in order
    lo = lower.rest[rows].copy()
    hi = upper.rest[rows].copy()
    entry_rows = np.repeat(np.arange(n, dtype=np.int64), upper.n_explicit)
    local_entry = np.arange(csr.indices.size, dtype=np.int64) - csr.indptr[entry_rows]
    at = offset[entry_rows] + np.where(full[entry_rows], csr.indices, local_entry)
    cols[at] = csr.indices
    lo[at] = lower.explicit.data
    hi[at] = csr.data
    keep = hi > 0.0
    return rows[keep], cols[keep], lo[keep], hi[keep]


class StormIntervalModel:
    """An interval DTMC (``SparseDtmc[Interval]``) built once from lower and upper bounds.

    Every entry with ``upper > 0`` becomes a transition with interval ``[lower, upper]``; dense
    or :class:`SparseBound` bounds, refused (:class:`LimitError`, naming the size) above
    :data:`STORM_INTERVAL_TRANSITIONS` transitions before anything is built.

    Attributes:
        model: The stormpy interval DTMC.
        names: Our label name → the label identifier inside the Storm model.
    """

    def __init__(
        self,
        source: Any,
        lower: IntervalBound,
        upper: IntervalBound,
        labels: Sequence[str],
    ) -> None:
        entry_rows, entry_cols, entry_lo, entry_hi = interval_entries(lower, upper)
        stormpy = require_stormpy()
        self._stormpy = stormpy
        interval = stormpy.Interval
        n = int(lower.shape[0])
        self.n_states = n
        rows, cols = entry_rows, entry_cols
        builder = stormpy.datastructures.SparseMatrixBuilder[interval](
            rows=n, columns=n, entries=int(rows.size)
        )
        lo, hi = entry_lo.tolist(), entry_hi.tolist()
        values = [interval(a, b) for a, b in zip(lo, hi, strict=True)]
        builder.add_next_values(rows.tolist(), cols.tolist(), values)
        labeling = stormpy.models.StateLabeling(n)
        self.names = {name: f"L{i}" for i, name in enumerate(sorted(set(labels)))}
        for name, ident in self.names.items():
            labeling.add_label(ident)
            members = np.flatnonzero(state_mask(Label(name), source)).tolist()
            labeling.set_states(ident, stormpy.datastructures.BitVector(n, members))
        components = stormpy.models.SparseModelComponents[interval](
            transition_matrix=builder.build(), state_labeling=labeling
        )
        self.model = stormpy.models.SparseDtmc[interval](components)

    def _environment(self) -> Any:
        env = self._stormpy.environments.Environment()
        minmax = env.solver().min_max()
        minmax.precision = self._stormpy.Rational(STORM_PRECISION)
        minmax.relative_termination_criterion = False
        minmax.maximal_number_of_iterations = 10**7
        return env

    def state_values(self, prop: Property, maximise: bool) -> NDArray[np.float64]:
        """The max (or min) of one property from every state over the intervals.

        ``G`` is checked as ``1 - F !φ`` with the opposite resolution.

        Args:
            prop: The property.
            maximise: Resolve the uncertainty to maximise (else minimise) the property.

        Returns:
            (n_states,) probabilities.

        Raises:
            SaveOddError: ``X`` (Storm 1.x/2.0 has no next operator on interval models).
        """
        if isinstance(prop.path, Next):
            raise OptionError("Storm does not check X on interval models")
        query, complement = storm_query(prop.path, self.names)
        modes = self._stormpy.UncertaintyResolutionMode
        mode = modes.MAXIMIZE if maximise != complement else modes.MINIMIZE
        result = self._stormpy.model_checking(
            self.model,
            self._stormpy.parse_property(query),
            only_initial_states=False,
            uncertainty_resolution_mode=mode,
            environment=self._environment(),
        )
        values = np.array([float(v) for v in result.get_value_vector()], dtype=np.float64)
        return 1.0 - values if complement else values


def _graph_preserving(lower: IntervalBound, upper: IntervalBound) -> bool:
    """Whether every transition with upper bound > 0 has a lower bound > 0."""
    if isinstance(lower, SparseBound) or isinstance(upper, SparseBound):
        lo, hi = _aligned(lower, upper)
        shared = (hi.rest > 0.0) & (lo.rest <= 0.0) & (hi.n_rest > 0)
        explicit = (hi.explicit.data > 0.0) & (lo.explicit.data <= 0.0)
        return not (shared.any() or explicit.any())
    return not ((upper > 0.0) & (lower <= 0.0)).any()


def storm_interval_values(
    scg: Any,
    properties: Sequence[Property],
    lower: IntervalBound,
    upper: IntervalBound,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimum and maximum of every property from every state, computed by Storm.

    Args:
        scg: The model (for its labels and number of states).
        properties: The parsed properties.
        lower: (n, n) lower bounds, dense or :class:`SparseBound`.
        upper: (n, n) upper bounds, dense or :class:`SparseBound`.

    Returns:
        ``(minimum, maximum)``, each (n_states, m).

    Raises:
        DependencyNotInstalled: stormpy is not installed.
        UnknownLabelError: A property names a label the model lacks.
        SaveOddError: A property uses ``X``, or an unbounded one meets a transition whose
            interval includes 0: Storm checks unbounded until on interval models only when they
            are graph-preserving (every possible transition has a positive lower bound).
        LimitError: More transitions than Storm's interval models take
            (:data:`STORM_INTERVAL_TRANSITIONS`), before anything is built.
    """
    unbounded = any(not p.is_bounded_path for p in properties)
    if unbounded and not _graph_preserving(lower, upper):
        raise OptionError(
            "Storm checks unbounded properties on interval models only when every transition "
            "with upper bound > 0 has a lower bound > 0 (graph-preserving)"
        )
    labels: set[str] = set()
    for prop in properties:
        labels |= labels_in(prop)
    for name in labels:
        scg.label(name)
    model = StormIntervalModel(scg, lower, upper, sorted(labels))
    n = int(scg.n_states)
    low = np.empty((n, len(properties)))
    high = np.empty((n, len(properties)))
    for j, prop in enumerate(properties):
        low[:, j] = model.state_values(prop, maximise=False)
        high[:, j] = model.state_values(prop, maximise=True)
    return low, high
