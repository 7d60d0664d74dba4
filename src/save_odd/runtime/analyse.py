"""Analyse: count an observation's transitions into the online SCG, then verify it."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from save_odd.analysis import Aggregation
from save_odd.engine import CheckResult, EngineName, check
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.events import MonitorEvent
from save_odd.runtime.knowledge import Transition
from save_odd.scg import AugmentedSCG

__all__ = ["Analyser", "Analysis", "Counted", "count_transitions", "learn"]


@dataclass(frozen=True)
class Counted:
    """What one observation's events add to the online model (Analyse, the counting half).

    Attributes:
        current: The situation observed (None out of the ODD).
        transitions: The stream's transitions to count: ``previous -> current`` when the stream
            had a situation, then ``current -> failure`` when a failure ended the episode.
        prev: Every stream's last situation afterwards (None: the chain is broken, after a
            failure or an out-of-ODD reading).
    """

    current: str | None
    transitions: tuple[Transition, ...]
    prev: dict[int, str | None]


def count_transitions(events: Sequence[MonitorEvent], prev: Mapping[int, str | None]) -> Counted:
    """The transitions of one observation's Monitor events, and each stream's last situation.

    Args:
        events: The events of one observation (:meth:`Monitor.read`): a ``situation`` or
            ``out_of_odd`` event, then any ``failure``.
        prev: Each stream's last situation before it (a stream missing: none yet).

    Returns:
        The current situation, the transitions to count, the streams' last situations after it.
    """
    first = events[0]
    seq, t, stream = first.seq, first.t, first.stream
    current = first.state if first.kind == "situation" else None
    last = prev.get(stream)
    after = dict(prev)
    transitions: list[Transition] = []
    if current is not None and last is not None:
        transitions.append(Transition(seq, t, stream, last, current))
    after[stream] = current
    if len(events) > 1:
        failure = events[1].state
        if current is not None and failure is not None:
            transitions.append(Transition(seq, t, stream, current, failure))
        after[stream] = None  # a failure ends the stream's chain (failures absorb)
    return Counted(current, tuple(transitions), after)


def learn(scg: AugmentedSCG, transitions: Iterable[Transition], forgetting: float) -> AugmentedSCG:
    """``scg`` with ``transitions`` counted in order (:meth:`AugmentedSCG.observe`)."""
    for x in transitions:
        scg = scg.observe(x.src, x.dst, forgetting=forgetting)
    return scg


@dataclass(frozen=True)
class Analysis:
    """The verdict on the current situation (Analyse, the verifying half).

    Attributes:
        current: The current situation.
        values: Each property's value in it.
        violated: The properties it violates.
        held_again: Properties detected violated before that now hold in every situation.
        still_violated: Properties detected violated that have not held again (the earlier
            ones first, then the new ones).
        result: The check of every situation (reusable while the model does not change).
    """

    current: str
    values: Mapping[str, float]
    violated: tuple[str, ...]
    held_again: tuple[str, ...]
    still_violated: tuple[str, ...]
    result: CheckResult = field(repr=False, compare=False)

    @property
    def trigger(self) -> str:
        """``situation|prop,prop``: what planning is asked to resolve (once until it changes)."""
        return f"{self.current}|{','.join(self.violated)}"


@dataclass(frozen=True)
class Analyser:
    """Checks the properties in every situation of the model and judges the current one.

    Attributes:
        properties: The PCTL properties every situation must satisfy.
        engine: The model checker.
        aggregation: How violation degrees become criticality.
    """

    properties: tuple[str, ...]
    engine: EngineName = "native"
    aggregation: Aggregation = "max"

    @classmethod
    def from_config(cls, config: RuntimeConfig) -> Analyser:
        """The analyser of a loop configuration."""
        return cls(config.properties, config.engine, config.aggregation)

    def check(self, model: AugmentedSCG) -> CheckResult:
        """Every situation of ``model`` against every property, in one pass."""
        return check(model, list(self.properties), engine=self.engine, aggregation=self.aggregation)

    def analyse(
        self,
        model: AugmentedSCG,
        current: str,
        violated_before: Sequence[str] = (),
        *,
        result: CheckResult | None = None,
    ) -> Analysis:
        """Judge the current situation of ``model``.

        Args:
            model: The online model with the blocked situations as sinks.
            current: The current situation.
            violated_before: Properties detected violated that have not held again.
            result: A check of this very model to reuse (None: check it now).

        Returns:
            The current situation's values and violations, and which properties hold again.
        """
        checked = result if result is not None else self.check(model)
        props = self.properties
        i = model.index(current)
        violated = tuple(p for j, p in enumerate(props) if checked.violated[i, j])
        values = {p: float(checked.values[i, j]) for j, p in enumerate(props)}
        held_again = tuple(
            p for p in violated_before if not bool(checked.violated[:, props.index(p)].any())
        )
        still = tuple(p for p in violated_before if p not in held_again)
        still += tuple(p for p in violated if p not in still)
        return Analysis(current, values, violated, held_again, still, checked)
