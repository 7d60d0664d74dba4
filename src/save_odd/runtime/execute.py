"""Execute: store one iteration in the knowledge base and apply an adaptation, atomically."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from save_odd.runtime.decision import Decision
from save_odd.runtime.events import MonitorEvent
from save_odd.runtime.knowledge import Knowledge, LoopState, Transition
from save_odd.runtime.managed import ManagedSystem
from save_odd.scg.model import Counts

__all__ = ["Outcome", "execute"]


@dataclass(frozen=True)
class Outcome:
    """Everything one accepted observation changes: what Execute stores and applies.

    Attributes:
        state: The loop's state after the observation.
        events: Its Monitor events.
        transitions: Its counted transitions.
        decision: The decision (stored unless ``keep``; applied when ``adapt``).
        counts: Gives the online counts after it (called only when a snapshot is due, every
            ``snapshot_every`` transitions, so sparse counts are not merged per observation);
            None: the model keeps no counts.
    """

    state: LoopState
    events: tuple[MonitorEvent, ...]
    transitions: tuple[Transition, ...]
    decision: Decision
    counts: Callable[[], Counts] | None = field(repr=False, compare=False)


def execute(knowledge: Knowledge, managed: ManagedSystem, outcome: Outcome) -> None:
    """Store ``outcome`` in one transaction; on ``adapt``, tell ``managed`` inside it.

    ``managed.apply(controller, blocked)`` runs before the transaction commits: if it raises,
    nothing of the observation is stored and the exception propagates. Inside an open
    :meth:`Knowledge.batch` the transaction is the batch's (then nothing of the batch is).

    Args:
        knowledge: The knowledge base (its state is the one before the observation).
        managed: The managed system.
        outcome: The iteration to store.
    """
    before, new, decision = knowledge.state, outcome.state, outcome.decision
    every = knowledge.config.snapshot_every
    snapshot = new.transitions // every > before.transitions // every
    adapt = decision.kind == "adapt"
    knowledge.commit(
        new,
        seq=decision.seq,
        events=outcome.events,
        transitions=outcome.transitions,
        decision=None if decision.kind == "keep" else decision.to_dict(),
        counts=outcome.counts() if snapshot and outcome.counts is not None else None,
        apply=(lambda: managed.apply(decision.controller, decision.blocked)) if adapt else None,
    )
