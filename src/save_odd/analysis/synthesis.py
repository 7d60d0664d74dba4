"""Controller synthesis by sinking critical situations (paper §3.2, Analyse and Plan)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.analysis.criticality import most_critical
from save_odd.engine import (
    DEFAULT_METHOD,
    CheckMethod,
    CheckResult,
    PropertyLike,
    normalise_properties,
)
from save_odd.engine.degrees import Aggregation
from save_odd.engine.robust import checked
from save_odd.engine.sinking import SinkChecker
from save_odd.errors import OptionError
from save_odd.scg import AugmentedSCG

__all__ = ["Iteration", "SynthesisResult", "synthesise"]


@dataclass(frozen=True)
class Iteration:
    """One round of synthesis: the model's sinks, its scores, and the situation sunk next.

    Attributes:
        sinks: situations already sunk when this round was checked.
        criticality: per-situation criticality in this round.
        violations: number of violated (situation, property) pairs.
        worst: the highest criticality.
        chosen: the situation sunk after this round (None in the last round).
    """

    sinks: tuple[str, ...]
    criticality: tuple[float, ...]
    violations: int
    worst: float
    chosen: str | None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form."""
        return {
            "sinks": list(self.sinks),
            "criticality": list(self.criticality),
            "violations": self.violations,
            "worst": self.worst,
            "chosen": self.chosen,
        }


@dataclass(frozen=True, eq=False)
class SynthesisResult:
    """The outcome of :func:`synthesise`.

    Attributes:
        success: every property holds in every situation of the final model.
        sinks: the situations sunk by this synthesis, in order.
        iterations: one record per check, the first on the input model.
        source: the input augmented SCG.
        final: the final check.
        vacuous: every situation is a sink (success then means the system stops).
        changed: whether synthesis sank anything (False when ``current`` was already safe).
    """

    success: bool
    sinks: tuple[str, ...]
    iterations: tuple[Iteration, ...]
    source: AugmentedSCG = field(repr=False)
    final: CheckResult = field(repr=False)
    vacuous: bool
    changed: bool

    @cached_property
    def model(self) -> AugmentedSCG:
        """The final augmented SCG: the input with ``sinks`` sunk (built on first use)."""
        return self.source.with_sinks(self.sinks) if self.sinks else self.source

    @property
    def values(self) -> NDArray[np.float64]:
        """Final (situations x properties) values."""
        return self.final.values

    @property
    def worst_criticality(self) -> float:
        """The highest criticality on the input model."""
        return self.iterations[0].worst

    def to_dict(self) -> dict[str, Any]:
        """The JSON form ``{"success", "sinks", "iterations", "vacuous", ...}``."""
        return {
            "success": self.success,
            "sinks": list(self.sinks),
            "vacuous": self.vacuous,
            "changed": self.changed,
            "worst_criticality": self.worst_criticality,
            "iterations": [it.to_dict() for it in self.iterations],
            "final": self.final.to_dict(),
        }


def synthesise(
    scg: AugmentedSCG,
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    max_sinks: int | None = 4,
    current: str | None = None,
    aggregation: Aggregation = "max",
    method: CheckMethod = DEFAULT_METHOD,
) -> SynthesisResult:
    """Make critical situations sinks until every property holds or ``max_sinks`` is reached.

    If ``current`` is given and its own model already satisfies every property, nothing
    changes. Otherwise, while some situation violates a property and fewer than ``max_sinks``
    situations are sinks (existing sinks count; None = no limit), the violating situation with
    the highest criticality is sunk (ties broken by situation order) and everything is checked
    again, every time as ``method`` says. With a robust method every check is on the worst case
    over the data's intervals at its confidence (:func:`save_odd.engine.robust.robust_check`),
    so success means the worst case holds.

    >>> P = [[0.5, 0.4, 0.1], [0.0, 0.7, 0.3], [0, 0, 1]]
    >>> scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
    >>> r = synthesise(scg, ['P<0.2 [ F<=3 "f1" ]'])
    >>> r.success, r.sinks, r.vacuous
    (True, ('s2',), False)
    """
    props = normalise_properties(properties)
    if max_sinks is not None and max_sinks < 0:
        raise OptionError(f"max_sinks must be >= 0 or None, got {max_sinks}")
    incremental = method.engine == "native" and not method.robust

    # The native point check re-checks each round from the last round's iterates
    # (SinkChecker); the other methods check the sunk model itself.
    checker = SinkChecker(scg, props, aggregation=aggregation) if incremental else None

    def evaluate(sunk: Sequence[str]) -> CheckResult:
        if checker is not None:
            return checker.sink(sunk[-1]) if sunk else checker.result
        model = scg.with_sinks(sunk) if sunk else scg
        return checked(model, props, method=method, aggregation=aggregation)

    result = evaluate(())
    iterations: list[Iteration] = []
    if current is not None:
        i = scg.index(current)
        if i >= scg.n_situations:
            raise OptionError(f"current must be a situation, {current!r} is a failure")
        if not result.violated[i].any():
            iterations.append(_record(scg.sinks, result, None))
            return _finish(scg, (), result, iterations)
    sunk: list[str] = []
    while result.any_violated and (max_sinks is None or len(scg.sinks) + len(sunk) < max_sinks):
        sinks = (*scg.sinks, *sunk)
        chosen = most_critical(result, exclude=sinks)
        if chosen is None:  # only sinks violate (e.g. a label true in a sink itself)
            break
        iterations.append(_record(sinks, result, chosen))
        sunk.append(chosen)
        result = evaluate(sunk)
    iterations.append(_record((*scg.sinks, *sunk), result, None))
    return _finish(scg, tuple(sunk), result, iterations)


def _record(sinks: tuple[str, ...], result: CheckResult, chosen: str | None) -> Iteration:
    crit = result.criticality
    return Iteration(
        sinks=sinks,
        criticality=tuple(crit.tolist()),
        violations=int(result.violated.sum()),
        worst=float(crit.max()) if crit.size else 0.0,
        chosen=chosen,
    )


def _finish(
    original: AugmentedSCG,
    sunk: tuple[str, ...],
    result: CheckResult,
    iterations: list[Iteration],
) -> SynthesisResult:
    return SynthesisResult(
        success=not result.any_violated,
        sinks=sunk,
        iterations=tuple(iterations),
        source=original,
        final=result,
        vacuous=len(original.sinks) + len(sunk) == original.n_situations,
        changed=bool(sunk),
    )
