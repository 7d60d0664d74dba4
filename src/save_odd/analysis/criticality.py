"""Criticality scores (paper §3.1 B): how far each situation lies beyond its requirements."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from save_odd.engine import DEFAULT_METHOD, CheckableModel, CheckMethod, CheckResult, PropertyLike
from save_odd.engine.degrees import AGGREGATIONS, Aggregation, aggregate, violation_degrees
from save_odd.engine.robust import checked

__all__ = [
    "AGGREGATIONS",
    "Aggregation",
    "aggregate",
    "criticality",
    "most_critical",
    "violation_degrees",
]


def criticality(
    scg: CheckableModel,
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    aggregation: Aggregation = "max",
    method: CheckMethod = DEFAULT_METHOD,
) -> NDArray[np.float64]:
    """The criticality of every situation: violation degrees aggregated over properties.

    The properties are checked as ``method`` says; with a robust method the degrees are those
    of the worst case over the data's intervals.

    >>> from save_odd.scg import AugmentedSCG
    >>> P = [[0.5, 0.5, 0.0], [0.0, 0.9, 0.1], [0, 0, 1]]
    >>> scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
    >>> [round(float(c), 6) for c in criticality(scg, ['P<0.05 [ X "f1" ]'])]
    [0.0, 0.05]
    """
    return checked(scg, properties, method=method, aggregation=aggregation).criticality


def most_critical(result: CheckResult, *, exclude: Sequence[str] = ()) -> str | None:
    """The situation to sink next: highest criticality, ties broken by situation order.

    Only situations that violate some property are candidates (a violation exactly on a strict
    bound has degree 0 but still counts); ``exclude`` (e.g. existing sinks) are skipped.
    Returns None when no candidate is left.
    """
    violating = np.array(result.violated.any(axis=1), dtype=bool)
    for sid in exclude:
        if sid in result.situations:
            violating[result.situations.index(sid)] = False
    if not violating.any():
        return None
    scores = np.where(violating, result.criticality, -np.inf)
    return result.situations[int(np.argmax(scores))]  # argmax takes the first of equal maxima
