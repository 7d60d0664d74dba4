"""Observations from the managed system and the Monitor's timestamped events."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, Generic, Literal, TypeAlias, TypeVar

__all__ = ["EventKind", "MonitorEvent", "Observation", "ObservationRecord"]

EventKind: TypeAlias = Literal["situation", "failure", "out_of_odd", "rejected"]
_Kind = TypeVar("_Kind", bound=str)


@dataclass(frozen=True)
class Observation:
    """One reading of the managed system, numbered by it.

    Give either ``situation`` (an id or name, when the system classifies itself) or ``values``
    (raw attribute observations, classified by the ODD). ``failure`` names a failure that ended
    the reading's episode (its situation is then the one the failure happened in).

    Attributes:
        seq: Observation sequence number, strictly increasing over the whole run; a reading with
            a number already processed is a replay and changes nothing.
        t: Timestamp (seconds); it must never decrease.
        stream: Which episode or vessel the reading belongs to (transitions are counted within
            a stream).
        situation: The situation, when the system classifies itself.
        values: Raw observations, e.g. ``{"count_a": 2, "count_b": 0, "ttc_s": 80.0}``.
        failure: A failure name, e.g. ``"f1"``.
    """

    seq: int
    t: float
    stream: int = 0
    situation: str | None = None
    values: Mapping[str, object] | None = field(default=None, compare=False)
    failure: str | None = None


@dataclass(frozen=True)
class ObservationRecord(Generic[_Kind]):
    """What the loop made of one observation, keyed by the observation's number, time and stream.

    The first fields of both such records: the Monitor's :class:`MonitorEvent` and the loop's
    :class:`~save_odd.runtime.decision.Decision`.

    Attributes:
        seq: The observation's sequence number.
        t: The observation's timestamp.
        stream: The observation's stream.
        kind: What was made of it (each record has its own kinds).
    """

    seq: int
    t: float
    stream: int
    kind: _Kind


@dataclass(frozen=True)
class MonitorEvent(ObservationRecord[EventKind]):
    """What the Monitor made of an observation.

    Attributes:
        seq: The observation's sequence number.
        t: The observation's timestamp.
        stream: The observation's stream.
        kind: ``situation``, ``failure``, ``out_of_odd`` or ``rejected``.
        state: The situation id or failure name (None otherwise).
        reason: Why it is out of the ODD or rejected (None otherwise).
    """

    state: str | None = None
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data: every field by its name (all are plain values already)."""
        return asdict(self)
