"""Storm's interval DTMCs (stormpy, imported lazily): the reference for the robust check."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.storm import require_stormpy, storm_query
from save_odd.errors import OptionError
from save_odd.pctl.ast import Label, Next, Property, labels_in
from save_odd.pctl.evaluate import state_mask

__all__ = ["STORM_PRECISION", "StormIntervalModel", "storm_interval_values"]

STORM_PRECISION = "1e-13"
"""Absolute termination precision of Storm's robust value iteration (unbounded operators)."""


class StormIntervalModel:
    """An interval DTMC (``SparseDtmc[Interval]``) built once from lower and upper bounds.

    Every entry with ``upper > 0`` becomes a transition with interval ``[lower, upper]``.

    Attributes:
        model: The stormpy interval DTMC.
        names: Our label name → the label identifier inside the Storm model.
    """

    def __init__(
        self,
        source: Any,
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        labels: Sequence[str],
    ) -> None:
        stormpy = require_stormpy()
        self._stormpy = stormpy
        interval = stormpy.Interval
        n = int(lower.shape[0])
        self.n_states = n
        rows, cols = np.nonzero(upper > 0.0)  # row-major order, as the builder needs
        builder = stormpy.datastructures.SparseMatrixBuilder[interval](
            rows=n, columns=n, entries=int(rows.size)
        )
        lo, hi = lower[rows, cols].tolist(), upper[rows, cols].tolist()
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


def storm_interval_values(
    scg: Any,
    properties: Sequence[Property],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimum and maximum of every property from every state, computed by Storm.

    Args:
        scg: The model (for its labels and number of states).
        properties: The parsed properties.
        lower: (n, n) lower bounds.
        upper: (n, n) upper bounds.

    Returns:
        ``(minimum, maximum)``, each (n_states, m).

    Raises:
        DependencyNotInstalled: stormpy is not installed.
        UnknownLabelError: A property names a label the model lacks.
        SaveOddError: A property uses ``X``, or an unbounded one meets a transition whose
            interval includes 0: Storm checks unbounded until on interval models only when they
            are graph-preserving (every possible transition has a positive lower bound).
    """
    unbounded = any(not p.is_bounded_path for p in properties)
    if unbounded and ((upper > 0.0) & (lower <= 0.0)).any():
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
