"""Sinks that hold, or say so: time spent in blocked situations and failures out of them.

A blocked situation is a sink in the checked model: a model whose failures were sunk away
would be called safe by construction. The ledger counts what the sinks hide (the loop also
checks the model without sinks, :class:`~save_odd.runtime.analyse.CheckPoint`), and names the
blocks that were not kept.

The escalation rule (one, applied by the loop): a block is **not kept** when a failure is
counted out of a blocked situation. At that observation the loop escalates once per failure:
it selects among the candidate controllers on their models *without* sinks; when another
controller is admissible there it switches to it and lifts the blocks that were not kept;
otherwise it lifts those blocks and never blocks them again in this run (a block the managed
system cannot keep only hides failures).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from save_odd.errors import KnowledgeError
from save_odd.runtime.events import MonitorEvent

__all__ = ["SinkLedger"]


@dataclass
class SinkLedger:
    """What the blocked situations did not prevent (observation time, per run).

    Attributes:
        blocked_s: Stream-seconds spent in a blocked situation (from an observation in one to
            the stream's next observation).
        blocked_visits: Observations whose situation was blocked.
        blocked_failures: Failures counted out of a blocked situation.
        not_kept: Failures out of each blocked situation, by situation.
        unkeepable: Situations whose block was lifted because it was not kept (never blocked
            again).
    """

    blocked_s: float = 0.0
    blocked_visits: int = 0
    blocked_failures: int = 0
    not_kept: dict[str, int] = field(default_factory=dict)
    unkeepable: set[str] = field(default_factory=set)
    _last: dict[int, tuple[float, str | None]] = field(default_factory=dict, repr=False)

    def copy(self) -> SinkLedger:
        """An independent copy (a batch that fails puts it back)."""
        return SinkLedger(
            self.blocked_s,
            self.blocked_visits,
            self.blocked_failures,
            dict(self.not_kept),
            set(self.unkeepable),
            dict(self._last),
        )

    def observe(self, events: Iterable[MonitorEvent], blocked: Collection[str]) -> tuple[str, ...]:
        """Take one observation's events; return the blocked situations a failure came out of.

        Args:
            events: The observation's Monitor events (a situation or out-of-ODD event, then
                any failure).
            blocked: The situations blocked when it was made.
        """
        failed_from: list[str] = []
        current: str | None = None
        for e in events:
            if e.kind in ("situation", "out_of_odd"):
                last = self._last.get(e.stream)
                if last is not None and last[1] is not None and last[1] in blocked:
                    self.blocked_s += max(e.t - last[0], 0.0)
                current = e.state if e.kind == "situation" else None
                self._last[e.stream] = (e.t, current)
                if current is not None and current in blocked:
                    self.blocked_visits += 1
            elif e.kind == "failure" and current is not None and current in blocked:
                self.blocked_failures += 1
                self.not_kept[current] = self.not_kept.get(current, 0) + 1
                failed_from.append(current)
                self._last[e.stream] = (e.t, None)  # the episode ends
        return tuple(failed_from)

    def state(self) -> dict[str, Any]:
        """Everything it holds, as plain JSON data (a restart's resume point)."""
        return {
            **self.to_dict(),
            "last": [[stream, t, sit] for stream, (t, sit) in sorted(self._last.items())],
        }

    @classmethod
    def from_state(cls, data: Mapping[str, Any]) -> SinkLedger:
        """The ledger :meth:`state` describes.

        Raises:
            KnowledgeError, KeyError, TypeError, ValueError: ``data`` is not such a description.
        """
        last = {int(a): (float(t), None if sit is None else str(sit)) for a, t, sit in data["last"]}
        numbers = [float(data["blocked_s"]), *(t for t, _ in last.values())]
        if not all(math.isfinite(x) for x in numbers):
            raise KnowledgeError("a non-finite time")
        return cls(
            float(data["blocked_s"]),
            int(data["blocked_visits"]),
            int(data["blocked_failures"]),
            {str(k): int(v) for k, v in dict(data["not_kept"]).items()},
            {str(x) for x in data["unkeepable"]},
            last,
        )

    def to_dict(self) -> dict[str, object]:
        """Plain data for reports."""
        return {
            "blocked_s": self.blocked_s,
            "blocked_visits": self.blocked_visits,
            "blocked_failures": self.blocked_failures,
            "not_kept": dict(sorted(self.not_kept.items())),
            "unkeepable": sorted(self.unkeepable),
        }
