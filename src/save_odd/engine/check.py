"""``check``: every property for every situation as the initial state, in one pass."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeAlias

import numpy as np
from numpy.typing import NDArray

from save_odd.engine.degrees import Aggregation, aggregate, violation_degrees
from save_odd.engine.method import DEFAULT_METHOD, CheckMethod, EngineName
from save_odd.engine.native import bounded_until, next_step, prepared_matrix, unbounded_until
from save_odd.errors import (
    LimitError,
    OptionError,
    PropertyParseError,
    UnknownLabelError,
    UnknownStateError,
)
from save_odd.pctl.ast import BoundOp, Next, Property
from save_odd.pctl.evaluate import LabelledModel, state_mask, until_form
from save_odd.pctl.parser import apply_bounds, parse_property
from save_odd.scg.states import frozen, positions

__all__ = [
    "CheckResult",
    "CheckableModel",
    "EngineName",
    "PropertyLike",
    "check",
    "graded",
    "native_state_values",
    "normalise_properties",
    "path_masks",
    "result_from_values",
    "sink_index",
    "sink_mask",
]

PropertyLike: TypeAlias = str | Property


class CheckableModel(Protocol):
    """What :func:`check` needs from a model (satisfied by :class:`save_odd.scg.AugmentedSCG`)."""

    @property
    def situations(self) -> Sequence[str]:
        """Situation ids; they are the first states."""
        ...

    @property
    def n_states(self) -> int:
        """Number of states."""
        ...

    @property
    def matrix(self) -> Any:
        """The row-stochastic transition matrix (ndarray, CSR or ``SparsePlusRankOne``)."""
        ...

    def label(self, name: str) -> NDArray[np.bool_]:
        """A label's mask over the states."""
        ...


@dataclass(frozen=True, eq=False)
class CheckResult:
    """The values of m properties for each of n situations (and every state).

    Attributes:
        properties: The parsed properties, in the order given.
        situations: The situation ids, in model order.
        values: (n_situations, m) probabilities, float64.
        violated: (n_situations, m) whether the property's bound is violated.
        degrees: (n_situations, m) violation degrees (0 when satisfied).
        criticality: (n_situations,) degrees aggregated over properties (``aggregation``).
        state_values: (n_states, m) probabilities for every state, failures included.
        method: How the values were checked (its ``engine`` is also :attr:`engine`).
        seconds: Wall time of the computation.
        aggregation: How ``criticality`` aggregates degrees: max, sum or normalised.
        names: Human-readable situation names (the ids when the model has none).
    """

    properties: tuple[Property, ...]
    situations: Sequence[str]
    values: NDArray[np.float64] = field(repr=False)
    violated: NDArray[np.bool_] = field(repr=False)
    degrees: NDArray[np.float64] = field(repr=False)
    criticality: NDArray[np.float64] = field(repr=False)
    state_values: NDArray[np.float64] = field(repr=False)
    method: CheckMethod = DEFAULT_METHOD
    seconds: float = 0.0
    aggregation: Aggregation = "max"
    names: Sequence[str] = ()

    def __post_init__(self) -> None:
        for array in (
            self.values,
            self.violated,
            self.degrees,
            self.criticality,
            self.state_values,
        ):
            array.setflags(write=False)
        if not self.names:
            object.__setattr__(self, "names", self.situations)

    @property
    def engine(self) -> EngineName:
        """The engine that computed the values, ``native`` or ``storm`` (``method.engine``)."""
        return self.method.engine

    @property
    def any_violated(self) -> bool:
        """Whether some situation violates some property."""
        return bool(self.violated.any())

    def criticality_by(self, how: Aggregation) -> NDArray[np.float64]:
        """Criticality under another aggregation (``max``, ``sum`` or ``normalised``)."""
        return aggregate(
            self.degrees,
            how,
            ops=[p.op for p in self.properties],
            bounds=[p.bound for p in self.properties],
        )

    def ranking(self) -> list[str]:
        """Critical situation ids by decreasing criticality (ties in model order).

        Only situations with criticality above 0 or some violation are listed.
        """
        critical = (self.criticality > 0.0) | self.violated.any(axis=1)
        index = np.flatnonzero(critical)
        order = index[np.lexsort((index, -self.criticality[index]))]
        return [self.situations[i] for i in order]

    def value(self, situation: str, prop: int = 0) -> float:
        """The value of property number ``prop`` from one situation."""
        return float(self.values[self.situations.index(situation), prop])

    def to_dict(self) -> dict[str, Any]:
        """The JSON form ``{"properties", "situations": [{id, name, values, ...}], "ranking"}``."""
        return {
            "properties": [str(p) for p in self.properties],
            "engine": self.engine,
            "method": self.method.to_dict(),
            "aggregation": self.aggregation,
            "situations": [
                {
                    "id": sid,
                    "name": self.names[i],
                    "values": [float(v) for v in self.values[i]],
                    "violated": [bool(v) for v in self.violated[i]],
                    "criticality": float(self.criticality[i]),
                }
                for i, sid in enumerate(self.situations)
            ],
            "ranking": self.ranking(),
        }


@dataclass(frozen=True, eq=False)
class _SinkLabels:
    """A model's labels as they read once ``mask`` is sunk: ``sink`` then covers those too."""

    base: LabelledModel
    mask: NDArray[np.bool_]

    @property
    def n_states(self) -> int:
        return self.base.n_states

    def label(self, name: str) -> NDArray[np.bool_]:
        if name != "sink":
            return self.base.label(name)
        try:
            own = np.asarray(self.base.label("sink"), dtype=bool)
        except UnknownLabelError:
            own = np.zeros(self.base.n_states, dtype=bool)
        return np.asarray(own | self.mask, dtype=bool)


def sink_index(index: Mapping[str, int], situation: str) -> int:
    """The position of a situation to sink in ``index`` (situation id -> state number).

    Raises:
        UnknownStateError: ``situation`` is a failure or not a state at all.
    """
    if situation not in index:
        raise UnknownStateError(f"only situations can be sunk, {situation!r} is not one")
    return index[situation]


def sink_mask(model: CheckableModel, sinks: Sequence[str]) -> NDArray[np.bool_]:
    """The (n_states,) mask of the situations ``sinks``; failures and unknown ids are errors."""
    mask = np.zeros(model.n_states, dtype=bool)
    index = positions(model.situations)
    for sid in sinks:
        mask[sink_index(index, sid)] = True
    return mask


def normalise_properties(
    properties: PropertyLike | Sequence[PropertyLike],
    bounds: Sequence[tuple[BoundOp, float]] | None = None,
) -> tuple[Property, ...]:
    """Parse strings, keep parsed properties, and apply a bounds list if given.

    Args:
        properties: One property or a sequence of them (text or parsed).
        bounds: Optional bounds, one per property (the authors' ``prop_bounds.txt``).

    Returns:
        The parsed properties.

    Raises:
        PropertyParseError: A property does not parse, or the bounds do not match in number.
    """
    items = [properties] if isinstance(properties, str | Property) else list(properties)
    parsed = [p if isinstance(p, Property) else parse_property(p) for p in items]
    if not parsed:
        raise PropertyParseError("no properties given")
    if bounds is not None:
        parsed = apply_bounds(parsed, bounds)
    return tuple(parsed)


PathMasks: TypeAlias = tuple[
    NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_], dict[tuple[str, int], list[int]]
]


def path_masks(
    model: CheckableModel, properties: Sequence[Property], sinks: NDArray[np.bool_] | None = None
) -> PathMasks:
    """Each property as an until: ``(left, right, complement, groups)``.

    ``left``/``right`` are (n_states, m) masks of φ1/φ2 (:func:`save_odd.pctl.evaluate.until_form`:
    ``F φ`` is ``true U φ``, ``G φ`` the complement of ``F !φ``, marked in ``complement``; ``X φ``
    has ``right`` φ); ``groups`` maps ``("next", 1)`` or
    ``("until", horizon)`` (-1 when unbounded) to the property columns computed together.
    ``sinks`` leave φ1, as :func:`native_state_values` explains.

    Raises:
        UnknownLabelError: A property names a label the model lacks.
    """
    n = model.n_states
    m = len(properties)
    labelled: LabelledModel = model if sinks is None else _SinkLabels(model, sinks)
    left = np.ones((n, m), dtype=bool)
    right = np.zeros((n, m), dtype=bool)
    complement = np.zeros(m, dtype=bool)
    groups: dict[tuple[str, int], list[int]] = {}
    for j, prop in enumerate(properties):
        path = prop.path
        if isinstance(path, Next):
            right[:, j] = state_mask(path.arg, labelled)
            key = ("next", 1)
        else:
            form = until_form(path)
            if form.left is not None:
                left[:, j] = state_mask(form.left, labelled)
            right[:, j] = state_mask(form.right, labelled)
            complement[j] = form.complement
            key = ("until", -1 if form.bound is None else form.bound)
        groups.setdefault(key, []).append(j)
    if sinks is not None:
        left[sinks] = False
    return left, right, complement, groups


def native_state_values(
    model: CheckableModel,
    properties: Sequence[Property],
    layout: str = "auto",
    sinks: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Compute every property from every state with the native kernels.

    Bounded ``F``/``U``/``G`` properties with the same horizon share one multi-column product;
    ``X`` properties share one product; unbounded ones share the graph precomputation code and
    LU factorisations where their undecided sets coincide.

    States in ``sinks`` are checked as if absorbing without touching the matrix: in an until
    a sink can no longer move, so it is exactly a state outside φ1 (held at 1 when it satisfies
    φ2, at 0 otherwise), and ``X φ`` from a sink is φ there.

    Args:
        model: The model (its matrix and labels).
        properties: The parsed properties.
        layout: ``auto``, ``dense`` or ``sparse`` (see :func:`prepare_matrix`).
        sinks: (n_states,) states to treat as sinks, or None.

    Returns:
        (n_states, m) probabilities.

    Raises:
        UnknownLabelError: A property names a label the model lacks.
        LimitError: A step bound is past the work limit with no fixed point within it.
    """
    left, right, complement, groups = path_masks(model, properties, sinks)
    matrix, absorbing = prepared_matrix(model.matrix, layout)
    out = np.empty(left.shape, dtype=np.float64)
    for (kind, horizon), columns in groups.items():
        cols = np.asarray(columns)
        if kind == "next":
            out[:, cols] = next_step(matrix, right[:, cols])
            if sinks is not None:
                out[np.ix_(sinks, cols)] = right[np.ix_(sinks, cols)]
        elif horizon < 0:
            out[:, cols] = unbounded_until(matrix, left[:, cols], right[:, cols])
        else:
            try:
                out[:, cols] = bounded_until(
                    matrix, left[:, cols], right[:, cols], horizon, absorbing
                )
            except LimitError as exc:
                texts = ", ".join(str(properties[j]) for j in columns)
                raise LimitError(f"{texts}: {exc}") from None
    out[:, complement] = 1.0 - out[:, complement]
    return out


def graded(
    scg: CheckableModel,
    values: NDArray[np.float64],
    properties: Sequence[Property],
    aggregation: Aggregation,
) -> dict[str, Any]:
    """The fields a check result and a robust one share, from (situations, properties) values.

    ``values`` are graded against the properties' bounds (``degrees``, ``violated``,
    ``criticality``); the situations and their names come from ``scg`` (a grid model's names
    stay lazy: no N strings).

    Example:
        >>> from save_odd.scg.synthetic import random_scg
        >>> g = graded(random_scg(0, 2), np.array([[0.3], [0.1]]),
        ...            normalise_properties('P<0.2 [ X "f1" ]'), "max")
        >>> g["violated"][:, 0].tolist(), np.round(g["criticality"], 12).tolist()
        ([True, False], [0.1, 0.0])
    """
    ops = [p.op for p in properties]
    levels = [p.bound for p in properties]
    degrees, violated = violation_degrees(values, ops, levels)
    names = frozen(getattr(scg, "names", ()) or ())
    return {
        "properties": properties,
        "situations": frozen(scg.situations),
        "values": values,
        "violated": violated,
        "degrees": degrees,
        "criticality": aggregate(degrees, aggregation, ops=ops, bounds=levels),
        "aggregation": aggregation,
        "names": names if len(names) == len(scg.situations) else (),
    }


def check(
    scg: CheckableModel,
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    engine: EngineName = "native",
    bounds: Sequence[tuple[BoundOp, float]] | None = None,
    aggregation: Aggregation = "max",
    layout: str = "auto",
    sinks: Sequence[str] = (),
) -> CheckResult:
    """Check properties for every situation of an augmented SCG as the initial state.

    Args:
        scg: The augmented SCG.
        properties: One property or several, as text (``'P<0.99 [ F<=50 "f1" ]'``) or parsed.
        engine: ``"native"`` (numpy/scipy) or ``"storm"`` (stormpy, in memory).
        bounds: Optional bounds applied to the properties in order (for ``P=?`` queries).
        aggregation: How criticality aggregates degrees over properties.
        layout: Native engine matrix layout: ``auto``, ``dense`` or ``sparse``.
        sinks: Situations checked as sinks, exactly as ``check(scg.with_sinks(sinks), ...)``;
            the native engine holds them absorbing on the same matrix instead of copying it
            (synthesis re-checks this way every round).

    Returns:
        The :class:`CheckResult`.

    Raises:
        PropertyParseError: A property does not parse.
        UnknownLabelError: A property names an unknown label.
        OptionError: An unknown engine, layout or aggregation.
        DependencyNotInstalled: ``engine="storm"`` without stormpy.

    Example:
        >>> from save_odd.scg import AugmentedSCG
        >>> P = [[0.9, 0.05, 0.05], [0, 1, 0], [0, 0, 1]]
        >>> scg = AugmentedSCG.from_matrix(P, states=["s1", "f1", "f2"], failures=["f1", "f2"])
        >>> r = check(scg, ['P<0.1 [ F<=2 "f1" ]'])
        >>> round(float(r.values[0, 0]), 6), r.ranking()
        (0.095, [])
    """
    method = CheckMethod(engine=engine)
    props = normalise_properties(properties, bounds)
    held = sink_mask(scg, sinks) if sinks else None
    if held is not None and method.engine == "storm":
        with_sinks = getattr(scg, "with_sinks", None)
        if with_sinks is None:
            raise OptionError("engine='storm' with sinks needs a model with with_sinks()")
        scg, held = with_sinks(sinks), None
    start = time.perf_counter()
    if method.engine == "native":
        state_values = native_state_values(scg, props, layout, held)
    else:
        from save_odd.engine.storm import storm_state_values

        state_values = storm_state_values(scg, props)
    seconds = time.perf_counter() - start
    return result_from_values(scg, props, state_values, method.engine, seconds, aggregation)


def result_from_values(
    scg: CheckableModel,
    properties: tuple[Property, ...],
    state_values: NDArray[np.float64],
    engine: EngineName,
    seconds: float,
    aggregation: Aggregation,
) -> CheckResult:
    """The :class:`CheckResult` of a point check: every state's values, verdicts and criticality.

    Args:
        scg: The model checked.
        properties: The parsed properties.
        state_values: (n_states, m) values of every property from every state.
        engine: The engine that computed them (recorded as the point ``CheckMethod``).
        seconds: Wall time of the computation.
        aggregation: How criticality aggregates degrees.

    Raises:
        OptionError: An unknown engine or aggregation.
    """
    k = len(scg.situations)
    values = np.ascontiguousarray(state_values[:k])
    return CheckResult(
        **graded(scg, values, properties, aggregation),
        state_values=state_values,
        method=CheckMethod(engine=engine),
        seconds=seconds,
    )
