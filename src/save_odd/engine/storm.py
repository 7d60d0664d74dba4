"""The ``storm`` backend: the augmented SCG as an in-memory stormpy DTMC, checked there."""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.engine import budget
from save_odd.engine.budget import step_allowance
from save_odd.engine.explicit import explicit_matrix, require_explicit
from save_odd.errors import DependencyNotInstalled, LimitError
from save_odd.lazy import scipy_sparse as sp
from save_odd.pctl.ast import (
    And,
    Label,
    Next,
    Not,
    Or,
    PathFormula,
    Property,
    StateFormula,
    labels_in,
    state_nodes,
    write_state,
)
from save_odd.pctl.evaluate import LabelledModel, state_mask, until_form

__all__ = [
    "STORM_MAX_OPERATORS",
    "StormModel",
    "build_storm_model",
    "check_per_situation",
    "require_storm_limits",
    "require_stormpy",
    "storm_missing",
    "storm_query",
    "storm_state_values",
]

_CHUNK = 1 << 20
"""Transitions handed to Storm's matrix builder per call (bounds Python list memory)."""


_INSTALL_HINT = "the storm engine needs stormpy >= 2.0: pip install 'save-odd[storm]'"
STORM_MAX_OPERATORS = 1000
"""The most ``!``, ``&`` and ``|`` one property may have with the Storm engine (it recurses)."""


def _shown(prop: Property) -> str:
    text = str(prop)
    return text if len(text) <= 120 else f"{text[:120]}... ({len(text)} characters)"


def require_stormpy() -> Any:
    """Import stormpy or raise :class:`DependencyNotInstalled` with the install hint.

    Returns:
        The ``stormpy`` module.
    """
    try:
        return importlib.import_module("stormpy")
    except ImportError:
        raise DependencyNotInstalled(_INSTALL_HINT) from None


def storm_missing() -> str | None:
    """Why the storm engine cannot run here (the install hint), or None when stormpy imports.

    For callers that skip Storm's part of a job and say so, instead of failing half-way.
    """
    try:
        require_stormpy()
    except DependencyNotInstalled as exc:
        return str(exc)
    return None


def _state_text(formula: StateFormula, names: Mapping[str, str]) -> str:
    """The formula over Storm's label names, with the fewest parentheses (flat chains stay flat)."""
    return write_state(formula, lambda name: f'"{names[name]}"')


def storm_query(path: PathFormula, names: Mapping[str, str]) -> tuple[str, bool]:
    """Translate a path formula into a Storm ``P=?`` query over renamed labels.

    Storm's parser has no ``G<=k``, so every ``G`` is checked as ``1 - P(F !φ)``
    (:func:`save_odd.pctl.evaluate.until_form`).

    Args:
        path: The path formula.
        names: Our label name → the identifier used in the Storm model.

    Returns:
        ``(query, complement)``: the text, and whether the result is to be taken as ``1 - v``.

    Example:
        >>> from save_odd.pctl.ast import Globally
        >>> storm_query(Globally(Label("f1"), 5), {"f1": "L0"})
        ('P=? [ true U<=5 !"L0" ]', True)
    """
    if isinstance(path, Next):
        return f"P=? [ X ({_state_text(path.arg, names)}) ]", False
    form = until_form(path)
    bound = "" if form.bound is None else f"<={form.bound}"
    right = _state_text(form.right, names)
    if form.left is None:
        return f"P=? [ true U{bound} {right} ]", form.complement
    return f"P=? [ ({_state_text(form.left, names)}) U{bound} ({right}) ]", form.complement


def _tidy_csr(matrix: Any) -> sp.csr_array:
    """A float64 CSR copy without stored zeros, indices sorted (row-major entry order)."""
    csr = sp.csr_array(matrix, dtype=np.float64, copy=True)
    csr.eliminate_zeros()
    csr.sort_indices()
    return csr


def _entries(matrix: Any) -> Iterator[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[Any]]]:
    """Non-zero (row, col, value) triples in row-major order, in chunks."""
    csr = _tidy_csr(matrix)
    rows = np.repeat(np.arange(csr.shape[0]), np.diff(csr.indptr))
    for start in range(0, csr.nnz, _CHUNK):
        end = min(start + _CHUNK, csr.nnz)
        yield rows[start:end], csr.indices[start:end], csr.data[start:end]


def _rows(matrix: Any) -> Iterator[tuple[int, NDArray[np.intp], NDArray[np.float64]]]:
    """Each non-empty row's ``(row, columns, values)``, in order."""
    csr = _tidy_csr(matrix)
    for row in range(csr.shape[0]):
        a, b = int(csr.indptr[row]), int(csr.indptr[row + 1])
        if b > a:
            yield row, csr.indices[a:b], csr.data[a:b]


def _stochastic(values: NDArray[np.float64]) -> list[Any]:
    """A row's float64 entries as exact rationals divided by their exact sum.

    Float rows sum to 1 only to rounding; solved exactly as given, a nearly absorbing row
    (``[1e-17, 1.0]``) is not stochastic and gives nonsense (a probability of -1/3 was seen).
    Divided by its sum the row is exactly stochastic, which is also how the native solve reads
    it (exit mass from the off-diagonal entries), so the two engines agree there too.
    """
    stormpy = require_stormpy()
    exact = [Fraction(v) for v in values.tolist()]
    total = sum(exact, Fraction(0))
    if total == 1:
        return [stormpy.Rational(v) for v in values.tolist()]
    # stormpy.Rational rounds big integers through doubles; its string form is exact.
    return [stormpy.Rational(f"{(f / total).numerator}/{(f / total).denominator}") for f in exact]


class StormModel:
    """An augmented SCG built once as a stormpy sparse DTMC, ready for repeated checks.

    Attributes:
        model: The stormpy ``SparseDtmc`` (float or exact rational values).
        names: Our label name → the label identifier inside the Storm model.
        exact: Whether the values are exact rationals (checked in Storm's exact environment).
    """

    def __init__(
        self,
        source: LabelledModel,
        matrix: Any,
        labels: Sequence[str],
        *,
        exact: bool = False,
        initial: int | None = None,
    ) -> None:
        stormpy = require_stormpy()
        self._stormpy = stormpy
        self.exact = exact
        value_type = stormpy.Rational if exact else float
        matrix = explicit_matrix(matrix, "the storm engine")  # a rank-one part written out
        n = int(matrix.shape[0])
        self.n_states = n
        builder = stormpy.datastructures.SparseMatrixBuilder[value_type](
            rows=n, columns=n, entries=int(matrix.nnz)
        )
        if exact:
            for row, cols, vals in _rows(matrix):
                builder.add_next_values([row] * len(cols), cols.tolist(), _stochastic(vals))
        else:
            for rows, cols, vals in _entries(matrix):
                builder.add_next_values(rows.tolist(), cols.tolist(), vals.tolist())
        self._matrix = builder.build()
        self.names = {name: f"L{i}" for i, name in enumerate(sorted(set(labels)))}
        self._masks = {name: state_mask(Label(name), source) for name in self.names}
        self._value_type = value_type
        self.model = self._with_initial(initial)

    def _with_initial(self, initial: int | None) -> Any:
        models = self._stormpy.models
        labeling = models.StateLabeling(self.n_states)
        bitvector = self._stormpy.datastructures.BitVector
        for name, ident in self.names.items():
            labeling.add_label(ident)
            members = np.flatnonzero(self._masks[name]).tolist()
            labeling.set_states(ident, bitvector(self.n_states, members))
        if initial is not None:
            labeling.add_label("init")
            labeling.set_states("init", bitvector(self.n_states, [initial]))
        components = models.SparseModelComponents[self._value_type](
            transition_matrix=self._matrix, state_labeling=labeling
        )
        return models.SparseDtmc[self._value_type](components)

    def _environment(self) -> Any:
        envs = self._stormpy.environments
        return envs.exact() if self.exact else envs.sound()

    def state_values(self, prop: Property) -> NDArray[np.float64]:
        """Check one property for all states.

        Args:
            prop: The property.

        Returns:
            (n_states,) probabilities.
        """
        query, complement = storm_query(prop.path, self.names)
        formula = self._stormpy.parse_property(query)
        result = self._stormpy.model_checking(
            self.model, formula, only_initial_states=False, environment=self._environment()
        )
        values = np.array([float(v) for v in result.get_value_vector()], dtype=np.float64)
        return 1.0 - values if complement else values

    def initial_value(self, prop: Property, initial: int) -> float:
        """Check one property from one initial state only (the authors' per-situation scheme).

        The model is re-assembled with that initial state (the matrix is reused) and Storm is
        asked for the initial state's value only.

        Args:
            prop: The property.
            initial: The initial state's index.

        Returns:
            The probability from that state.
        """
        model = self._with_initial(initial)
        query, complement = storm_query(prop.path, self.names)
        formula = self._stormpy.parse_property(query)
        result = self._stormpy.model_checking(
            model, formula, only_initial_states=True, environment=self._environment()
        )
        value = float(result.get_value(initial))
        return 1.0 - value if complement else value


def build_storm_model(
    scg: Any, properties: Sequence[Property], *, exact: bool = False
) -> StormModel:
    """Build the SCG as a stormpy DTMC labelled with every label the properties use.

    Args:
        scg: The augmented SCG (``matrix``, ``n_states``, ``label``).
        properties: The properties to be checked (their labels are added to the model).
        exact: Use exact rational values (needed for Storm's exact environment).

    Returns:
        The :class:`StormModel`.

    Raises:
        DependencyNotInstalled: stormpy is not installed.
        UnknownLabelError: A property names a label the model lacks.
    """
    labels: set[str] = set()
    for prop in properties:
        labels |= labels_in(prop)
    for name in labels:  # fail on unknown labels before any building work
        scg.label(name)
    return StormModel(scg, scg.matrix, sorted(labels), exact=exact)


def require_storm_limits(scg: Any, properties: Sequence[Property], runs: int = 1) -> None:
    """Refuse, before building anything, step bounds whose Storm iterations exceed the limit.

    Storm runs all k matrix-vector products of a bounded until (it does not stop at a fixed
    point), so ``runs * k * nnz`` must fit :data:`~save_odd.engine.budget.MAX_ITERATION_WORK`;
    the native engine, which stops at exact fixed points, computes such bounds.

    Storm's expression parser also recurses over a chain of ``&``/``|`` (it crashes the
    process somewhere between 3,000 and 10,000 terms), so a property may have at most
    :data:`STORM_MAX_OPERATORS` operators.

    Storm needs every transition explicitly: a model with more than
    :data:`~save_odd.engine.explicit.MAX_EXPLICIT_TRANSITIONS` of them (the uniform prior's
    rank-one form over a big model) is refused first.

    Raises:
        LimitError: A bound, a formula or the model's size is past its limit (the message
            names the property or the size, and the limit).
    """
    nnz = max(1, require_explicit(scg.matrix, "the storm engine"))
    for prop in properties:
        operators = sum(1 for node in state_nodes(prop) if isinstance(node, Not | And | Or))
        if operators > STORM_MAX_OPERATORS:
            raise LimitError(
                f"{_shown(prop)}: {operators} operators are more than the Storm engine's limit "
                f"of {STORM_MAX_OPERATORS} (STORM_MAX_OPERATORS); use --engine native"
            )
        path = prop.path
        steps = 0 if isinstance(path, Next) or path.bound is None else path.bound
        if steps and step_allowance(steps, nnz * runs) < steps:
            raise LimitError(
                f"{_shown(prop)}: step bound {steps} on {nnz} transitions is past the Storm "
                f"engine's work limit of {budget.MAX_ITERATION_WORK:.3g} multiply-adds "
                "(save_odd.engine.budget.MAX_ITERATION_WORK); use --engine native, which stops "
                "at the exact fixed point"
            )


def storm_state_values(scg: Any, properties: Sequence[Property]) -> NDArray[np.float64]:
    """Check every property for every state with Storm.

    Bounded and next properties use a float64 model in Storm's sound environment (they are
    plain matrix-vector products); unbounded ones use an exact rational model in Storm's exact
    environment.

    Args:
        scg: The augmented SCG.
        properties: The parsed properties.

    Returns:
        (n_states, m) probabilities.

    Raises:
        DependencyNotInstalled: stormpy is not installed.
        LimitError: A step bound is past the work limit (Storm runs every one of its steps).
    """
    require_stormpy()
    require_storm_limits(scg, properties)
    out = np.empty((scg.n_states, len(properties)), dtype=np.float64)
    bounded = [j for j, p in enumerate(properties) if p.is_bounded_path]
    unbounded = [j for j, p in enumerate(properties) if not p.is_bounded_path]
    for columns, exact in ((bounded, False), (unbounded, True)):
        if columns:
            model = build_storm_model(scg, [properties[j] for j in columns], exact=exact)
            for j in columns:
                out[:, j] = model.state_values(properties[j])
    return out


def check_per_situation(scg: Any, properties: Sequence[Property], limit: int | None = None) -> Any:
    """The authors' scheme: one Storm check per situation as the initial state.

    Args:
        scg: The augmented SCG.
        properties: The parsed properties (bounded ones are checked with float values).
        limit: Check only the first ``limit`` situations (for timing on big models).

    Returns:
        (n, m) values for the situations checked.
    """
    count = len(scg.situations) if limit is None else min(limit, len(scg.situations))
    require_storm_limits(scg, properties, runs=count)
    exact = any(not p.is_bounded_path for p in properties)
    model = build_storm_model(scg, properties, exact=exact)
    out = np.empty((count, len(properties)), dtype=np.float64)
    for i in range(count):
        for j, prop in enumerate(properties):
            out[i, j] = model.initial_value(prop, i)
    return out
