"""The Execute interface: what the loop needs from the system it manages."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

__all__ = ["ManagedSystem", "RecordingSystem"]


@runtime_checkable
class ManagedSystem(Protocol):
    """A system the MAPE-K loop adapts: it is told the controller and the blocked situations."""

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Run ``controller`` (None: keep the design-time one) and never enter the blocked ones.

        Called again with the same arguments after a restart, so it must be idempotent.
        """
        ...


@dataclass
class RecordingSystem:
    """A managed system that only records what it was told (for tests and dry runs).

    Attributes:
        calls: Every ``(controller, blocked_situations)`` applied, in order.
    """

    calls: list[tuple[str | None, tuple[str, ...]]] = field(default_factory=list)

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Record the call."""
        self.calls.append((controller, tuple(blocked_situations)))
