"""Re-checking as situations are sunk one at a time, from the previous check's trajectory.

Synthesis sinks one situation per round and checks everything again. For a bounded until the
change has a closed form: sinking ``s`` only changes row ``s`` of the step operator, so the new
iterates are the old ones plus ``d_i = sum_{j<i} delta_j B^(i-1-j) e_s``, where
``delta_j = x_0[s] - x_(j+1)[s]`` is read off the old iterates and ``B`` is the transition
matrix with the held rows (and row ``s``) zeroed. One vector's products per held set then
replace one per property, where a cost model says that pays. ``X`` and unbounded properties,
and any that mention the ``sink`` label, are simply computed again.

A rank-one matrix ``S + u v^T`` (:class:`~save_odd.scg.lowrank.SparsePlusRankOne`) is used as
it is: holding row ``s`` zeroes its sparse part and its rank-one part ``u_s v`` alike, ``B e_s``
is ``S e_s + u v_s``, and a product costs ``nnz(S) + 2 n``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.check import (
    CheckableModel,
    CheckResult,
    PropertyLike,
    native_state_values,
    normalise_properties,
    path_masks,
    result_from_values,
    sink_index,
)
from save_odd.engine.degrees import Aggregation
from save_odd.engine.dispatch import sparse_threads
from save_odd.engine.native import held_products, prepared_matrix
from save_odd.errors import OptionError
from save_odd.pctl.ast import labels_in
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.states import positions

__all__ = ["SinkChecker", "tracking_pays"]

_RECORD_BYTES = 256 * 2**20
"""The most memory one group's stored iterates may take; larger groups are recomputed."""


def tracking_pays(nnz: int, n: int, columns: int, horizon: int, vectors: int) -> bool:
    """Whether updating a bounded group each round costs less than recomputing it.

    Costs are counted per product step, in matrix entries touched: an update is one vector's
    product (``nnz``) plus ``columns`` Toeplitz products (``horizon * n`` each); recomputing is
    ``vectors`` products (the columns per thread).

    Args:
        nnz: Non-zeros of the matrix (``n * n`` when dense).
        n: States.
        columns: Property columns in the group.
        horizon: Their step bound.
        vectors: Vectors a thread multiplies when the group is recomputed.

    Returns:
        True where tracking the group pays.

    Example:
        >>> tracking_pays(nnz=300 * 300, n=300, columns=2, horizon=50, vectors=2)
        True
        >>> tracking_pays(nnz=300 * 300, n=300, columns=2, horizon=2000, vectors=2)
        False
    """
    return nnz + columns * horizon * n < vectors * nnz


@dataclass
class _Track:
    """One bounded group kept incrementally: its columns, held rows and every iterate."""

    columns: NDArray[np.int64]
    horizon: int
    reset: NDArray[np.bool_]  # (n, c) rows held at their start value after each product
    iterates: NDArray[np.float64]  # (c, horizon + 1, n): x_0 .. x_horizon per column


class SinkChecker:
    """Check a model, then the same model with more and more situations sunk (native engine).

    ``SinkChecker(scg, props).result`` is ``check(scg, props)``; after ``sink("s3")`` and
    ``sink("s7")`` it is ``check(scg.with_sinks(["s3", "s7"]), props)`` to rounding (about
    1e-15), without copying the matrix and with one vector's products per round for the bounded
    properties that share their held states (all of them, for failure targets).

    >>> from save_odd.scg import AugmentedSCG
    >>> P = [[0.5, 0.4, 0.1], [0.0, 0.7, 0.3], [0, 0, 1]]
    >>> scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
    >>> checker = SinkChecker(scg, ['P<0.2 [ F<=3 "f1" ]'])
    >>> round(float(checker.result.value("s1")), 6)
    0.439
    >>> round(float(checker.sink("s2").value("s1")), 6)
    0.175
    """

    def __init__(
        self,
        scg: CheckableModel,
        properties: PropertyLike | Sequence[PropertyLike],
        *,
        aggregation: Aggregation = "max",
    ) -> None:
        start = time.perf_counter()
        self._model = scg
        self._props = normalise_properties(properties)
        self._aggregation: Aggregation = aggregation
        self._sunk: list[str] = []
        self._mask = np.zeros(scg.n_states, dtype=bool)
        self._index = positions(scg.situations)  # a grid model's: arithmetic, no dict of N ids
        self._matrix, self._absorbing = prepared_matrix(scg.matrix)
        left, right, self._complement, groups = path_masks(scg, self._props)
        n = scg.n_states
        self._tracks: list[_Track] = []
        other: list[int] = []
        for (kind, horizon), columns in groups.items():
            tracked = [
                j
                for j in columns
                if kind == "until" and horizon > 0 and "sink" not in labels_in(self._props[j])
            ]
            other += [j for j in columns if j not in tracked]
            if not tracked:
                continue
            cols = np.asarray(tracked, dtype=np.int64)
            if not self._worth_tracking(cols.size, horizon):
                other += tracked
                continue
            held = right[:, cols] | ~left[:, cols]
            reset = held & ~self._absorbing[:, None]
            iterates = np.empty((cols.size, horizon + 1, n))
            start_values = right[:, cols].astype(np.float64)
            held_products(self._matrix, start_values, reset, horizon, iterates.transpose(1, 2, 0))
            self._tracks.append(_Track(cols, horizon, reset, iterates))
        self._other = np.asarray(sorted(other), dtype=np.int64)
        self.result = self._finish(start)

    def _worth_tracking(self, columns: int, horizon: int) -> bool:
        """Whether updating ``columns`` columns each round beats recomputing them.

        A round then costs one vector's ``horizon`` products plus ``columns`` Toeplitz products
        of ``horizon**2 * n`` multiply-adds, against ``ceil(columns / threads)`` vectors'
        products (one thread for dense matrices, up to two for CSR). This keeps long horizons
        and few successors per row (where the Toeplitz products dominate) off the incremental
        path, and the iterates must fit in :data:`_RECORD_BYTES`.
        """
        n = self._model.n_states
        if (horizon + 1) * n * columns * 8 > _RECORD_BYTES:
            return False
        matrix = self._matrix
        if isinstance(matrix, np.ndarray):
            nnz, threads = n * n, 1
        elif isinstance(matrix, SparsePlusRankOne):  # its nnz counts the two vectors too
            nnz, threads = int(matrix.nnz), sparse_threads(matrix.sparse, columns)
        else:
            nnz, threads = int(matrix.nnz), sparse_threads(matrix, columns)
        return tracking_pays(nnz, n, columns, horizon, -(-columns // threads))

    @property
    def tracked(self) -> tuple[tuple[int, ...], ...]:
        """The property columns updated incrementally, one tuple per bounded group.

        The other properties are computed again every round.
        """
        return tuple(tuple(int(j) for j in track.columns) for track in self._tracks)

    @property
    def sinks(self) -> tuple[str, ...]:
        """The situations sunk so far, in order."""
        return tuple(self._sunk)

    def sink(self, situation: str) -> CheckResult:
        """Sink one more situation and return the check of the model with every sink so far.

        Raises:
            UnknownStateError: ``situation`` is not a situation of the model.
            SaveOddError: It is already sunk.
        """
        start = time.perf_counter()
        i = sink_index(self._index, situation)
        if self._mask[i] or situation in getattr(self._model, "sinks", ()):
            raise OptionError(f"{situation!r} is already a sink")
        self._mask[i] = True
        self._sunk.append(situation)
        for track in self._tracks:
            self._update(track, i)
        self.result = self._finish(start)
        return self.result

    def _update(self, track: _Track, i: int) -> None:
        """Add ``d_1 .. d_h`` of sinking state ``i`` to a group's iterates (module docstring)."""
        h, x = track.horizon, track.iterates
        deltas = x[:, 0, i][:, None] - x[:, 1:, i]  # (c, h); zero where i is already held
        moved = np.flatnonzero(deltas.any(axis=1))
        patterns: dict[bytes, list[int]] = {}
        for column in moved.tolist():
            key = np.packbits(track.reset[:, column]).tobytes()
            patterns.setdefault(key, []).append(column)
        n = x.shape[2]
        import scipy.linalg as sla  # a slow import: only where a round is tracked

        for cols in patterns.values():
            reset = track.reset[:, cols[0]].copy()
            reset[i] = True
            powers = np.zeros((h, n))  # B^t e_i for t = 0 .. h-1
            powers[0, i] = 1.0
            if h > 1:
                if isinstance(self._matrix, np.ndarray):
                    first = self._matrix[:, i].copy()
                else:  # CSR, or rank-one: column i is S e_i + u v_i
                    first = np.asarray(self._matrix @ powers[0], dtype=np.float64).ravel()
                first[reset] = 0.0
                record = powers[1:, :, None]
                held_products(self._matrix, first[:, None], reset[:, None], h - 2, record)
            for c in cols:
                weights = sla.toeplitz(deltas[c], np.zeros(h))  # weights[a, b] = delta[a - b]
                x[c, 1:] += weights @ powers
        track.reset[i] = True  # held from now on in every column, moved or not

    def _finish(self, start: float) -> CheckResult:
        n, m = self._model.n_states, len(self._props)
        values = np.empty((n, m))
        for track in self._tracks:
            values[:, track.columns] = track.iterates[:, track.horizon].T
        if self._other.size:
            sinks = self._mask if self._mask.any() else None
            props = [self._props[j] for j in self._other]
            values[:, self._other] = native_state_values(self._model, props, sinks=sinks)
        complement = self._complement & np.isin(np.arange(m), self._other, invert=True)
        values[:, complement] = 1.0 - values[:, complement]
        seconds = time.perf_counter() - start
        return result_from_values(
            self._model, self._props, values, "native", seconds, self._aggregation
        )
