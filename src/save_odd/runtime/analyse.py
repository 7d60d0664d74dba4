"""Analyse: count an observation's transitions into the online SCG, then verify it."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

from save_odd.analysis import Aggregation
from save_odd.engine import CheckResult, EngineName, check
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.events import MonitorEvent
from save_odd.runtime.knowledge import Transition
from save_odd.scg import AugmentedSCG

if TYPE_CHECKING:
    from save_odd.pctl.ast import Property

__all__ = [
    "Analyser",
    "Analysis",
    "Cadence",
    "CheckPoint",
    "Counted",
    "count_transitions",
    "learn",
]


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
    """``scg`` with ``transitions`` counted in order (:meth:`AugmentedSCG.observe_many`)."""
    return scg.observe_many((x.src, x.dst, forgetting) for x in transitions)


@dataclass(frozen=True)
class CheckPoint:
    """The last check of the model: the observation it was made at and what it found.

    Attributes:
        seq: The observation's sequence number.
        t: Its timestamp.
        result: Every situation of the model then (with the blocked situations as sinks).
        unsunk: The same model without the sinks (None when nothing was blocked): a model is
            never called safe because its failures were sunk away.
    """

    seq: int
    t: float
    result: CheckResult = field(repr=False, compare=False)
    unsunk: CheckResult | None = field(default=None, repr=False, compare=False)

    def unsunk_violated(self, current: str, properties: Sequence[str]) -> tuple[str, ...]:
        """The properties ``current`` violates in the model without sinks."""
        checked = self.unsunk if self.unsunk is not None else self.result
        i = checked.situations.index(current)
        return tuple(p for j, p in enumerate(properties) if checked.violated[i, j])


@dataclass(frozen=True)
class Cadence:
    """When the Analyse stage checks the model again: a function of the observations only.

    A check is due at an observation with a situation when there is no check yet, or when the
    model changed since the last one (a counted transition, an adaptation) and either the
    change must be seen at once (a counted failure, an adaptation: ``forced``) or the
    observation is at least ``every`` seconds of observation time after the last check.
    Observation time, not wall time: replaying the same stream, in whatever batches and with
    restarts anywhere, checks at the same observations.

    Attributes:
        every: Seconds of observation time between checks (0: whenever the model changed).
    """

    every: float = 0.0

    def due(self, t: float, last: float | None, *, stale: bool, forced: bool) -> bool:
        """Whether an observation at ``t`` checks the model again.

        Args:
            t: The observation's timestamp.
            last: Timestamp of the last check (None: none yet).
            stale: The model changed since the last check.
            forced: A failure was counted or the loop adapted since the last check.

        Returns:
            True when the model must be checked now. Time differences are compared up to four
            units in the last place of the timestamps, so that a step of ``0.1`` s summed in
            floating point still checks at every step.
        """
        if last is None:
            return True
        if not stale:
            return False
        if forced or self.every <= 0.0:
            return True
        slack = 4.0 * math.ulp(max(abs(t), abs(last), self.every))
        return t - last >= self.every - slack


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

    @cached_property
    def parsed(self) -> tuple[Property, ...]:
        """The properties, parsed once (a check then skips the parser)."""
        from save_odd.pctl.parser import parse_property

        return tuple(parse_property(p) for p in self.properties)

    def check(self, model: AugmentedSCG) -> CheckResult:
        """Every situation of ``model`` against every property, in one pass."""
        return check(model, list(self.parsed), engine=self.engine, aggregation=self.aggregation)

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
        return self.judge(checked, current, violated_before, index=model.index(current))

    def judge(
        self,
        checked: CheckResult,
        current: str,
        violated_before: Sequence[str] = (),
        *,
        index: int | None = None,
    ) -> Analysis:
        """Judge the current situation on a check already made (the cadence's reuse).

        Args:
            checked: A check of the model (possibly made some observations ago).
            current: The current situation's id.
            violated_before: Properties detected violated that have not held again.
            index: The situation's position in the model (default: found by its id).

        Returns:
            The current situation's values and violations, and which properties hold again.
        """
        props = self.properties
        i = checked.situations.index(current) if index is None else index
        violated = tuple(p for j, p in enumerate(props) if checked.violated[i, j])
        values = {p: float(checked.values[i, j]) for j, p in enumerate(props)}
        held_again = tuple(
            p for p in violated_before if not bool(checked.violated[:, props.index(p)].any())
        )
        still = tuple(p for p in violated_before if p not in held_again)
        still += tuple(p for p in violated if p not in still)
        return Analysis(current, values, violated, held_again, still, checked)
