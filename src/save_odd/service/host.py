"""The loop behind the service: one MapeLoop, one writer lock, the reads the endpoints serve."""

from __future__ import annotations

import hashlib
import json
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from save_odd.engine import CheckResult
from save_odd.odd import ODD
from save_odd.runtime import Analyser, Decision, MapeLoop, Observation, RuntimeConfig
from save_odd.runtime.decision import DecisionKind
from save_odd.runtime.knowledge import Receipt
from save_odd.scg import AugmentedSCG
from save_odd.scg.formats import scg_to_dict
from save_odd.service.limits import Limits

__all__ = ["LatestSystem", "LoopHost", "ServiceSetup", "TimedAnalyser", "content_digest"]


def content_digest(obs: Observation) -> str:
    """A digest of what an observation says (time, situation or values, failure)."""
    what = [obs.t, obs.situation, None if obs.values is None else dict(obs.values), obs.failure]
    text = json.dumps(what, sort_keys=True, allow_nan=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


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
        efficiency: Progress per hour of each candidate in its design study (``rank:
            efficient``).
    """

    knowledge: Path
    model: AugmentedSCG = field(repr=False)
    config: RuntimeConfig = field(default_factory=RuntimeConfig)
    odd: ODD | None = field(default=None, repr=False)
    candidates: Mapping[str, AugmentedSCG] = field(default_factory=dict, repr=False)
    controller: str | None = None
    efficiency: Mapping[str, float] = field(default_factory=dict, repr=False)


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
        limits: Limits | None = None,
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
            efficiency=setup.efficiency,
        )
        cfg = self.loop.config
        self.loop.analyser = TimedAnalyser(
            cfg.properties, cfg.engine, cfg.aggregation, on_check=on_check
        )
        self.limits = limits or Limits()
        self._lock = threading.Lock()
        self._streams: dict[int, int] = self.loop.knowledge.last_received()
        self._criticality: tuple[int, dict[str, Any]] | None = None
        self._closed = False

    def observe(self, observations: Sequence[Observation]) -> list[Decision]:
        """Take ``observations`` through the loop in order, under the lock, in one transaction.

        Sequence numbers are the client's, per stream: each new one must exceed the stream's
        last (by at most ``max_seq_step``). The loop numbers what it processes itself, so
        clients on different streams never take each other's numbers. An observation
        already received comes back ``replayed`` when it is the same, ``conflict`` when its
        content differs; a number at or below the stream's last that was never received is
        ``out_of_order``; a number or time too far ahead is a ``reject``. None of these is
        stored or changes anything; the others are stored, every decision returned is
        committed: the batch is stored whole before this returns, or (when it raises) not at
        all.
        """
        with self._lock:
            kb = self.loop.knowledge
            answers: list[Decision | None] = []
            fresh: list[Observation] = []
            receipts: list[Receipt] = []
            last = dict(self._streams)
            taken: dict[tuple[int, int], Receipt] = {}
            last_t = self.loop.state.last_t
            next_seq = self.loop.state.last_seq + 1
            for obs in observations:
                digest = content_digest(obs)
                key = (obs.stream, obs.seq)
                seen = taken.get(key) or kb.receipt(*key)
                verdict = self._screen(obs, digest, seen, last.get(obs.stream, 0), last_t)
                if verdict is not None or seen is not None:
                    answers.append(verdict or self._replay(obs, seen))
                    continue
                receipt = Receipt(obs.stream, obs.seq, next_seq, digest)
                taken[key] = receipt
                receipts.append(receipt)
                fresh.append(replace(obs, seq=next_seq))
                last[obs.stream] = obs.seq
                last_t = obs.t if last_t is None else max(last_t, obs.t)
                next_seq += 1
                answers.append(None)
            if fresh:
                kb.stage_receipts(receipts)
                done = iter(self.loop.run_batch(fresh))
                self._streams = last
            else:
                done = iter(())
            out: list[Decision] = []
            for obs, answer in zip(observations, answers, strict=True):
                out.append(answer if answer is not None else replace(next(done), seq=obs.seq))
            return out

    def _screen(
        self,
        obs: Observation,
        digest: str,
        seen: Receipt | None,
        last_seq: int,
        last_t: float | None,
    ) -> Decision | None:
        """The answer to an observation the loop must not see (None: it may, or a replay)."""
        st = self.loop.state

        def status(kind: DecisionKind, reason: str) -> Decision:
            return Decision(
                obs.seq,
                obs.t,
                obs.stream,
                kind,
                controller=st.controller,
                blocked=st.blocked,
                reason=reason,
            )

        where = f"stream {obs.stream} seq {obs.seq}"
        if seen is not None:
            if seen.digest and seen.digest != digest:
                return status("conflict", f"{where}: already received with other content")
            return None
        if obs.seq <= last_seq:
            return status("out_of_order", f"{where}: at or below the stream's last seq {last_seq}")
        step = self.limits.max_seq_step
        if obs.seq > last_seq + step:
            return status(
                "reject", f"{where}: more than {step} past the stream's last seq {last_seq}"
            )
        t_step = self.limits.max_t_step_s
        if last_t is not None and obs.t > last_t + t_step:
            return status(
                "reject", f"{where}: t {obs.t:g} is more than {t_step:g} s past {last_t:g}"
            )
        return None

    def _replay(self, obs: Observation, seen: Receipt | None) -> Decision:
        """The stored answer to an observation received before (same content)."""
        assert seen is not None
        return self.loop.answer_again(obs, seen.loop_seq)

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
        """Stored decisions (every kind but ``keep``) after the loop's sequence number ``since``.

        Each carries the client's own ``seq`` (of its ``stream``) and the loop's as
        ``loop_seq``, the order in which they were processed.
        """
        with self._lock:
            kb = self.loop.knowledge
            rows = kb.decisions(since, limit)
            client = kb.client_seqs([int(d["seq"]) for d in rows])
        return [
            {**d, "seq": client.get(int(d["seq"]), int(d["seq"])), "loop_seq": int(d["seq"])}
            for d in rows
        ]

    def model(self) -> dict[str, Any]:
        """The current augmented SCG (blocked situations as sinks) in the project's format."""
        with self._lock:
            return scg_to_dict(self.loop.model)

    def criticality(self) -> dict[str, Any]:
        """Every situation's values, violations and criticality on the model last checked.

        The check the loop's last decisions were judged on (``checked_seq``, ``checked_t``:
        the observation it was made at), so the answer agrees with them and costs no check;
        before any check, the current model is checked (``checked_seq`` null).
        """
        with self._lock:
            seq = self.loop.state.last_seq
            if self._criticality is not None and self._criticality[0] == seq:
                return self._criticality[1]
            blocked = set(self.loop.state.blocked)
            point = self.loop.checked
            result = (
                point.result if point is not None else self.loop.analyser.check(self.loop.model)
            )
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
                "checked_seq": None if point is None else point.seq,
                "checked_t": None if point is None else point.t,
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
