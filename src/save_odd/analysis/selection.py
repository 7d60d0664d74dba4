"""Controller selection (paper §3.2): among safe candidates, the one least likely to leave."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from save_odd.engine import DEFAULT_METHOD, CheckMethod, PropertyLike, normalise_properties
from save_odd.engine.robust import checked
from save_odd.errors import OptionError
from save_odd.pctl.ast import Next, Property
from save_odd.scg import AugmentedSCG

__all__ = [
    "EFFICIENCY_MARGIN",
    "RISK_MARGIN",
    "Candidate",
    "Selection",
    "escape_property",
    "most_cautious",
    "risk",
    "select",
    "select_robust",
]

TIE_TOLERANCE = 1e-12
"""Escape probabilities closer than this are a tie, broken at random with the seed."""

RISK_MARGIN = 0.05
"""Risks within this fraction of the least one are a tie: the controller in force stays among
them, else the paper's escape rule chooses, so a controller is not switched for a difference
the twin's sampling noise could make."""
EFFICIENCY_MARGIN = 0.25
"""With efficiencies, a controller that must change goes to the most efficient candidate whose
risk is within this fraction of the least: about the relative standard error of a failure
rate estimated from the 10-40 failures a 128-episode twin sees per candidate (1/sqrt(20))."""


@dataclass(frozen=True)
class Candidate:
    """One candidate controller's figures.

    Attributes:
        name: the candidate's name (its key, or its position as text).
        admissible: no (situation, property) pair is violated.
        violations: number of violated (situation, property) pairs.
        current_violations: properties violated from ``current``.
        escape: probability of reaching an out-of-ODD or sunk situation from ``current``.
        worst_criticality: highest criticality over the situations.
        risk: the candidate's :func:`risk` when selection ranked by it, else None.
    """

    name: str
    admissible: bool
    violations: int
    current_violations: int
    escape: float
    worst_criticality: float
    risk: float | None = None


@dataclass(frozen=True)
class Selection:
    """The chosen controller and the figures that justify the choice.

    Attributes:
        choice: the chosen candidate's name, or None when no candidate is admissible
            (and selection did not rank by risk).
        candidates: every candidate's figures, in input order.
        escape_property: the property whose value is minimised.
        current: the situation the choice is made from.
        seed: the seed of the random tie-break (the one drawn when none was given), so
            ``select(..., seed=selection.seed)`` repeats the choice.
        tied: candidates tied at the minimum (the choice is one of them).
    """

    choice: str | None
    candidates: tuple[Candidate, ...]
    escape_property: str
    current: str
    seed: int
    tied: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form."""
        return {
            "choice": self.choice,
            "current": self.current,
            "seed": self.seed,
            "escape_property": self.escape_property,
            "tied": list(self.tied),
            "candidates": [c.__dict__ for c in self.candidates],
        }


def escape_property(properties: Sequence[Property]) -> str:
    """``P=? [ F<=h ("out_of_odd" | "sink") ]`` with h the longest horizon among ``properties``.

    Unbounded when no property has a step bound.
    """
    horizons = [1 if isinstance(p.path, Next) else p.path.bound for p in properties]
    bounded = [h for h in horizons if h is not None]
    step = f"<={max(bounded)}" if bounded and len(bounded) == len(horizons) else ""
    return f'P=? [ F{step} ("out_of_odd" | "sink") ]'


def risk(
    scg: AugmentedSCG,
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    method: CheckMethod = DEFAULT_METHOD,
) -> float:
    """How near its requirements the controller of ``scg`` keeps the system where it goes.

    Each property's value, as a fraction of the way to its bound (``v / b`` for an upper
    bound, ``(1 - v) / (1 - b)`` for a lower one), is averaged over the situations weighted by
    how often ``scg``'s counts visit them (uniformly without counts), and the largest such
    average over the properties is the risk: 1 means the requirement's bound is met on
    average with no margin. Unlike the violations, which look at each situation alone, it
    says how much failure probability the controller meets in the world its evidence comes
    from; properties without a bound are left out (0 when none has one).

    >>> m = AugmentedSCG.from_counts([[8, 1, 1, 0], [4, 4, 0, 2], [0, 0, 0, 0], [0, 0, 0, 0]],
    ...     situations=["s1", "s2"], failures=["f1", "f2"], estimator="mle")
    >>> round(risk(m, ['P<=0.5 [ X "f2" ]']), 3)  # s2 half the visits, 0.2 / 0.5 from it
    0.2
    """
    props = [p for p in normalise_properties(properties) if p.bound is not None]
    if not props:
        return 0.0
    values = checked(scg, props, method=method).values
    n = scg.n_situations
    counts = scg.counts
    visits = (
        np.asarray(counts.sum(axis=1), dtype=np.float64).ravel()[:n]
        if counts is not None
        else np.zeros(n)
    )
    weights = visits if visits.sum() > 0 else np.ones(n)
    weights = weights / weights.sum()
    worst = 0.0
    for j, p in enumerate(props):
        b = float(p.bound)  # type: ignore[arg-type]
        v = values[:, j]
        worst = max(worst, float(weights @ _use(v, b, upper=p.is_upper)))
    return worst


def _use(values: NDArray[np.float64], bound: float, *, upper: bool) -> NDArray[np.float64]:
    """How much of the way to ``bound`` each value goes (the bound itself: 1)."""
    if upper:
        return values / bound if bound > 0 else values
    return (1.0 - values) / (1.0 - bound) if bound < 1 else 1.0 - values


def select(
    candidates: Mapping[str, AugmentedSCG] | Sequence[AugmentedSCG],
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    current: str,
    seed: int | None = None,
    method: CheckMethod = DEFAULT_METHOD,
    in_force: str | None = None,
    risks: Mapping[str, float] | None = None,
    efficiency: Mapping[str, float] | None = None,
) -> Selection:
    """Choose a controller: no violation, then least probability of escaping from ``current``.

    Candidates are augmented SCGs of the same ODD, one per controller design. Those with no
    violated (situation, property) pair are admissible; among them the one with the least
    probability of reaching an out-of-ODD (or sunk) situation within the properties' horizon
    from ``current`` is chosen, ties (within 1e-12) kept with ``in_force`` when it is among
    them (no switch on no difference), else broken at random with ``seed``; without one, a seed
    is drawn from the operating system's entropy (:class:`numpy.random.SeedSequence`) and
    recorded in the result, so every choice can be repeated. Every candidate is checked as
    ``method`` says; with a robust method, admissibility and the escape probability are worst
    cases over the data's intervals.

    With ``risks`` (each candidate's :func:`risk`, computed by the caller on the models it
    trusts), the admissible candidates are first narrowed to those within
    :data:`RISK_MARGIN` of the least risk: ``in_force`` is kept when it is among them, else
    the rule above chooses among them. When none is admissible the same is done over all
    candidates, so the least risky one is still chosen (``choice`` is None only without
    ``risks``). With ``efficiency`` too (progress per hour of each candidate; a candidate
    without one is never preferred for it), a controller that is not kept goes to the most
    efficient of those within :data:`EFFICIENCY_MARGIN` of the least risk (ties by the rule
    above).

    >>> a = AugmentedSCG.from_matrix([[0.9, 0.1, 0], [0.5, 0.4, 0.1], [0, 0, 1]],
    ...     states=["s1", "s2", "f1"], failures=["f1"], labels={"out_of_odd": ["s2"]})
    >>> b = AugmentedSCG.from_matrix([[0.99, 0.01, 0], [0.5, 0.4, 0.1], [0, 0, 1]],
    ...     states=["s1", "s2", "f1"], failures=["f1"], labels={"out_of_odd": ["s2"]})
    >>> select({"a": a, "b": b}, ['P<0.5 [ F<=5 "f1" ]'], current="s1", seed=0).choice
    'b'
    """
    props = normalise_properties(properties)
    named = _named(candidates)
    used = _draw_seed() if seed is None else seed
    escape = escape_property(props)
    figures = [
        _figures(name, scg, props, escape, current, method, None if risks is None else risks[name])
        for name, scg in named
    ]
    admissible = [c for c in figures if c.admissible]
    if risks is not None:
        ranked = admissible or figures
        admissible = _least_risky(ranked)
        pool = tuple(c.name for c in admissible)
        if in_force in pool:  # within the margin of the least risk: no switch
            return Selection(str(in_force), tuple(figures), escape, current, used, pool)
        if efficiency is not None:
            admissible = _most_efficient(_least_risky(ranked, EFFICIENCY_MARGIN), efficiency)
    if not admissible:
        return Selection(None, tuple(figures), escape, current, used, ())
    best = min(c.escape for c in admissible)
    tied = [c.name for c in admissible if c.escape <= best + TIE_TOLERANCE]
    rng = np.random.default_rng(used)
    if in_force in tied:
        choice = str(in_force)
    else:
        choice = tied[int(rng.integers(len(tied)))] if len(tied) > 1 else tied[0]
    return Selection(choice, tuple(figures), escape, current, used, tuple(tied))


def _named(
    candidates: Mapping[str, AugmentedSCG] | Sequence[AugmentedSCG],
) -> list[tuple[str, AugmentedSCG]]:
    """The candidates by name (a sequence's by position), checked to share their states."""
    named = (
        list(candidates.items())
        if isinstance(candidates, Mapping)
        else [(str(i), c) for i, c in enumerate(candidates)]
    )
    if not named:
        raise OptionError("select needs at least one candidate controller")
    states = named[0][1].states
    for name, scg in named[1:]:
        if scg.states != states:
            raise OptionError(f"candidate {name!r} has other states than {named[0][0]!r}")
    return named


def _figures(
    name: str,
    scg: AugmentedSCG,
    props: Sequence[Property],
    escape: str,
    current: str,
    method: CheckMethod,
    risk_value: float | None,
) -> Candidate:
    """One candidate's figures: its violations, its escape from ``current``, its risk."""
    i = scg.index(current)
    result = checked(scg, props, method=method)
    esc = checked(scg, [escape], method=method).values[i, 0]
    return Candidate(
        name=name,
        admissible=not result.any_violated,
        violations=int(result.violated.sum()),
        current_violations=int(result.violated[i].sum()),
        escape=float(esc),
        worst_criticality=float(result.criticality.max()),
        risk=None if risk_value is None else float(risk_value),
    )


def _least_risky(figures: Sequence[Candidate], margin: float = RISK_MARGIN) -> list[Candidate]:
    """The candidates whose risk is within ``margin`` (a fraction) of the least."""
    least = min(float(c.risk or 0.0) for c in figures)
    top = least * (1.0 + margin) + TIE_TOLERANCE
    return [c for c in figures if float(c.risk or 0.0) <= top]


def _most_efficient(
    figures: Sequence[Candidate], efficiency: Mapping[str, float]
) -> list[Candidate]:
    """The candidates of the highest ``efficiency`` (none known: all of them)."""
    value = {c.name: float(efficiency.get(c.name, -math.inf)) for c in figures}
    best = max(value.values())
    if best == -math.inf:
        return list(figures)
    return [c for c in figures if value[c.name] >= best]


def _data_model(scg: AugmentedSCG) -> AugmentedSCG:
    """``scg``'s counts as an MLE model with its sinks: intervals from the data alone.

    Clopper-Pearson intervals give a row with no data ``[0, 1]`` everywhere, so a row never
    visited can go anywhere in the worst case (a prior's pseudo-counts are not data). A model
    without counts has no data at all: every row of it is such a row.
    """
    counts = scg.counts
    if counts is None:
        import scipy.sparse as sp

        counts = sp.csr_array((scg.n_states, scg.n_states), dtype=np.float64)
    data = AugmentedSCG.from_counts(
        counts,
        situations=scg.situations,
        failures=scg.failures,
        estimator="mle",
        unseen="self-loop",
        names=scg.names,
        labels=scg.extra_labels,
        odd=scg.odd,
    )
    return data.with_sinks(scg.sinks) if scg.sinks else data


def select_robust(
    candidates: Mapping[str, AugmentedSCG],
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    current: str,
    seed: int | None = None,
    in_force: str | None = None,
    confidence: float = 0.95,
    risks: Mapping[str, float] | None = None,
    efficiency: Mapping[str, float] | None = None,
) -> Selection:
    """Select on the worst case of each candidate's own data: little data counts as risk.

    Each candidate is checked robustly (:func:`~save_odd.engine.robust.checked`, worst case
    over the Clopper-Pearson intervals of its counts at ``confidence``; a row never visited
    is ``[0, 1]``, never evidence of safety). Candidates admissible in the worst case are
    chosen among as :func:`select` does (least worst-case escape, a tie kept with
    ``in_force`` when it is among them, else broken at random with ``seed``). When none is,
    the candidate with the fewest worst-case violated (situation, property) pairs over the
    whole model, then the least worst-case criticality anywhere, is chosen only if it is
    strictly better than ``in_force`` (which is kept otherwise: no switch on no evidence).
    The fallback judges the whole model, not the situation of the trigger: a fleet with one
    controller for every ship would otherwise be pulled to and fro by ships in different
    situations. The figures are those of the worst case. With ``risks`` (and
    ``efficiency``), :func:`select`'s risk rule applies (over the worst-case admissible ones,
    else over all) and this fallback is not used.

    Raises:
        OptionError: No candidates, or candidates of different states.
    """
    if not candidates:
        raise OptionError("select needs at least one candidate controller")
    data = {name: _data_model(scg) for name, scg in candidates.items()}
    method = CheckMethod(robust=True, confidence=confidence)
    sel = select(
        data,
        properties,
        current=current,
        seed=seed,
        method=method,
        in_force=in_force,
        risks=risks,
        efficiency=efficiency,
    )
    if sel.choice is not None:
        return sel
    score = {c.name: (c.violations, c.worst_criticality) for c in sel.candidates}
    best = min(score.values())
    leaders = [n for n in data if score[n] == best]
    if in_force is not None and in_force in score and score[in_force] <= best:
        return replace(sel, choice=in_force, tied=tuple(leaders))
    rng = np.random.default_rng(sel.seed)
    choice = leaders[int(rng.integers(len(leaders)))] if len(leaders) > 1 else leaders[0]
    return replace(sel, choice=choice, tied=tuple(leaders))


def most_cautious(
    candidates: Mapping[str, AugmentedSCG],
    properties: PropertyLike | Sequence[PropertyLike],
    *,
    efficiency: Mapping[str, float] | None = None,
    method: CheckMethod = DEFAULT_METHOD,
) -> str:
    """The most cautious design: lowest worst failure probability at design time.

    The one definition of "most cautious" (the ``cautious`` arm of a campaign): among the
    admissible (safe) candidates, else all, the one whose highest value of any property over
    all situations is lowest; ties by lower ``efficiency`` (the more cautious), then by name.

    Raises:
        OptionError: No candidates.
    """
    if not candidates:
        raise OptionError("most_cautious needs at least one candidate")
    props = normalise_properties(properties)
    rows: list[tuple[bool, float, float, str]] = []
    for name, scg in candidates.items():
        result = checked(scg, props, method=method)
        worst = float(np.max(result.values)) if result.values.size else 0.0
        eff = float((efficiency or {}).get(name, 0.0))
        rows.append((not result.any_violated, worst, eff, name))
    safe = [r for r in rows if r[0]] or rows
    return min(safe, key=lambda r: (r[1], r[2], r[3]))[3]


def _draw_seed() -> int:
    """A fresh seed from the operating system's entropy (a 128-bit integer).

    ``numpy.random.default_rng(seed)`` then draws as an unseeded ``default_rng()`` would, but
    the seed is known and can be recorded.
    """
    return cast(int, np.random.SeedSequence().entropy)
