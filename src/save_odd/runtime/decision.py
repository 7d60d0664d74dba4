"""The loop's verdict on one observation: a Decision, its kind and the values behind it."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeAlias

from save_odd.runtime.events import ObservationRecord

__all__ = ["Decision", "DecisionKind"]

DecisionKind: TypeAlias = Literal[
    "keep", "adapt", "unresolved", "recovered", "reject", "replay", "conflict", "out_of_order"
]


@dataclass(frozen=True)
class Decision(ObservationRecord[DecisionKind]):
    """What one loop iteration decided, with the verified values behind it.

    Attributes:
        seq: The observation's sequence number.
        t: Its timestamp.
        stream: Its stream.
        kind: ``keep`` (nothing to do), ``adapt`` (new controller or blocked situations
            applied), ``unresolved`` (a violation that planning could not reduce), ``recovered``
            (a property detected violated holds again in every situation), ``reject`` (a bad
            observation), ``replay`` (a sequence number already processed), and two the
            service answers before the loop sees the observation: ``conflict`` (a sequence
            number already received with other content) and ``out_of_order`` (older than its
            stream's last).
        situation: The current situation (None out of the ODD or when rejected).
        controller: The controller in force after the decision.
        blocked: The blocked situations after the decision.
        violated: Properties violated in the current situation's model (before planning).
        held_again: Properties that hold again in every situation, from this observation on.
        values: Each property's value in the current situation (before planning).
        synthesis: :meth:`SynthesisResult.to_dict` when planning ran.
        selection: :meth:`Selection.to_dict` when a controller was selected.
        reason: Why an observation was rejected, or why the loop escalated.
        unsunk_violated: Properties violated in the current situation's model without the
            blocked situations as sinks (what the sinks hide).
        latency_s: Wall time of the iteration (not stored).
        replayed: Read back from the knowledge base instead of computed (not stored).
    """

    situation: str | None = None
    controller: str | None = None
    blocked: tuple[str, ...] = ()
    violated: tuple[str, ...] = ()
    held_again: tuple[str, ...] = ()
    values: Mapping[str, float] = field(default_factory=dict)
    synthesis: Mapping[str, Any] | None = field(default=None, repr=False)
    selection: Mapping[str, Any] | None = field(default=None, repr=False)
    reason: str | None = None
    unsunk_violated: tuple[str, ...] = ()
    latency_s: float = field(default=0.0, compare=False)
    replayed: bool = field(default=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The stored form (everything but ``latency_s`` and ``replayed``).

        ``unsunk_violated`` is stored only when there is one.
        """
        out = {
            "seq": self.seq,
            "t": self.t,
            "stream": self.stream,
            "kind": self.kind,
            "situation": self.situation,
            "controller": self.controller,
            "blocked": list(self.blocked),
            "violated": list(self.violated),
            "held_again": list(self.held_again),
            "values": dict(self.values),
            "synthesis": None if self.synthesis is None else dict(self.synthesis),
            "selection": None if self.selection is None else dict(self.selection),
            "reason": self.reason,
        }
        if self.unsunk_violated:
            out["unsunk_violated"] = list(self.unsunk_violated)
        return out

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, latency_s: float = 0.0, replayed: bool = False
    ) -> Decision:
        """Read back :meth:`to_dict` (with the two fields it leaves out, when known)."""
        return cls(
            seq=int(data["seq"]),
            t=float(data["t"]),
            stream=int(data["stream"]),
            kind=data["kind"],
            situation=data.get("situation"),
            controller=data.get("controller"),
            blocked=tuple(data.get("blocked", ())),
            violated=tuple(data.get("violated", ())),
            held_again=tuple(data.get("held_again", ())),
            values=dict(data.get("values", {})),
            synthesis=data.get("synthesis"),
            selection=data.get("selection"),
            reason=data.get("reason"),
            unsunk_violated=tuple(data.get("unsunk_violated", ())),
            latency_s=latency_s,
            replayed=replayed,
        )
