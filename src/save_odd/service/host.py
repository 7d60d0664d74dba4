"""The loop behind the service: one MapeLoop, one writer lock, the reads the endpoints serve."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from save_odd.engine import CheckResult
from save_odd.odd import ODD
from save_odd.runtime import Analyser, Decision, MapeLoop, Observation, RuntimeConfig
from save_odd.scg import AugmentedSCG
from save_odd.scg.formats import scg_to_dict

__all__ = ["LatestSystem", "LoopHost", "ServiceSetup", "TimedAnalyser"]


@dataclass(frozen=True)
class ServiceSetup:
    """What the service runs: the loop's knowledge base, models and configuration.

    The same pieces ``save-odd deploy`` gives :meth:`MapeLoop.open`; the command line builds
    them from a scenario and a design folder, a test from anything.

    Attributes:
        knowledge: The SQLite knowledge base (created, or resumed when it exists).
        model: The design-time SCG of the controller in force.
        config: The runtime configuration.
        odd: The ODD that classifies raw observations (default: the model's).
        candidates: Pre-deployment SCGs of the candidate controllers, by name.
        controller: The design-time controller among ``candidates``.
    """

    knowledge: Path
    model: AugmentedSCG = field(repr=False)
    config: RuntimeConfig = field(default_factory=RuntimeConfig)
    odd: ODD | None = field(default=None, repr=False)
    candidates: Mapping[str, AugmentedSCG] = field(default_factory=dict, repr=False)
    controller: str | None = None


class LatestSystem:
    """The managed system of a service: it runs elsewhere, so only the last order is kept.

    Attributes:
        controller: The controller last applied.
        blocked: The blocked situations last applied.
        applied: How many times the loop applied an order (restarts included).
    """

    def __init__(self) -> None:
        self.controller: str | None = None
        self.blocked: tuple[str, ...] = ()
        self.applied = 0

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Keep the order (the remote system reads it from the decisions)."""
        self.controller, self.blocked = controller, tuple(blocked_situations)
        self.applied += 1


@dataclass(frozen=True)
class TimedAnalyser(Analyser):
    """An :class:`Analyser` that reports each model check's wall time to ``on_check``."""

    on_check: Callable[[float], None] | None = field(default=None, compare=False)

    def check(self, model: AugmentedSCG) -> CheckResult:
        """Check ``model`` and report the time taken."""
        start = time.perf_counter()
        result = super().check(model)
        if self.on_check is not None:
            self.on_check(time.perf_counter() - start)
        return result


class LoopHost:
    """The service's one writer: every access to the loop and its knowledge base is locked.

    Observations of a batch are processed in order while holding the lock, so requests from
    several clients never interleave inside an observation (nor inside a batch), and stored
    in one transaction (:meth:`MapeLoop.run_batch`): a batch is stored whole or not at all.

    Attributes:
        loop: The MAPE-K loop.
        managed: Its managed system.
    """

    def __init__(
        self,
        setup: ServiceSetup,
        *,
        on_check: Callable[[float], None] | None = None,
    ) -> None:
        self.managed = LatestSystem()
        self.loop = MapeLoop.open(
            setup.knowledge,
            model=setup.model,
            managed=self.managed,
            config=setup.config,
            odd=setup.odd,
            candidates=setup.candidates,
            controller=setup.controller,
        )
        cfg = self.loop.config
        self.loop.analyser = TimedAnalyser(
            cfg.properties, cfg.engine, cfg.aggregation, on_check=on_check
        )
        self._lock = threading.Lock()
        self._streams: dict[int, int] = {}
        for event in self.loop.knowledge.events():
            self._streams[event.stream] = max(self._streams.get(event.stream, 0), event.seq)
        self._criticality: tuple[int, dict[str, Any]] | None = None
        self._closed = False

    def observe(self, observations: Sequence[Observation]) -> list[Decision]:
        """Take ``observations`` through the loop in order, under the lock, in one transaction.

        Every decision returned is committed: the batch is stored whole before this returns,
        or (when it raises) not at all.
        """
        with self._lock:
            out = self.loop.run_batch(observations)
            for obs, decision in zip(observations, out, strict=True):
                if not decision.replayed:
                    self._streams[obs.stream] = obs.seq
            return out

    def state(self) -> dict[str, Any]:
        """Controller, blocked situations, violated properties, last seq of each stream."""
        with self._lock:
            st = self.loop.state
            return {
                "controller": st.controller,
                "blocked": list(st.blocked),
                "violated": list(st.violated),
                "last_seq": st.last_seq,
                "last_t": st.last_t,
                "transitions": st.transitions,
                "streams": {str(k): v for k, v in sorted(self._streams.items())},
            }

    def decisions(self, since: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        """Stored decisions (every kind but ``keep``) with a sequence number above ``since``."""
        with self._lock:
            rows = [d for d in self.loop.knowledge.decisions() if int(d["seq"]) > since]
        return rows if limit is None else rows[:limit]

    def model(self) -> dict[str, Any]:
        """The current augmented SCG (blocked situations as sinks) in the project's format."""
        with self._lock:
            return scg_to_dict(self.loop.model)

    def criticality(self) -> dict[str, Any]:
        """Every situation's values, violations and criticality on the current model."""
        with self._lock:
            seq = self.loop.state.last_seq
            if self._criticality is not None and self._criticality[0] == seq:
                return self._criticality[1]
            model = self.loop.model
            blocked = set(self.loop.state.blocked)
            result = self.loop.analyser.check(model)
            props = list(self.loop.config.properties)
            rows = [
                {
                    "id": sid,
                    "name": result.names[i],
                    "values": {p: float(result.values[i, j]) for j, p in enumerate(props)},
                    "violated": [p for j, p in enumerate(props) if result.violated[i, j]],
                    "criticality": float(result.criticality[i]),
                    "blocked": sid in blocked,
                }
                for i, sid in enumerate(result.situations)
            ]
            data = {
                "last_seq": seq,
                "properties": props,
                "aggregation": result.aggregation,
                "seconds": result.seconds,
                "situations": rows,
            }
            self._criticality = (seq, data)
            return data

    def close(self) -> None:
        """Close the knowledge base (again: nothing happens)."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self.loop.close()
