"""The MAPE-K loop: Monitor, Analyse, Plan, Execute over a persistent Knowledge base."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TypeAlias

import numpy as np

from save_odd.analysis import select, synthesise
from save_odd.engine import CheckMethod, CheckResult, check
from save_odd.errors import ObservationError, SaveOddError
from save_odd.odd import ODD
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.events import Observation
from save_odd.runtime.knowledge import Knowledge, LoopState, Transition
from save_odd.runtime.managed import ManagedSystem
from save_odd.runtime.monitor import Monitor
from save_odd.scg import AugmentedSCG

__all__ = ["Decision", "DecisionKind", "MapeLoop"]

log = logging.getLogger("save_odd.runtime")

DecisionKind: TypeAlias = Literal["keep", "adapt", "unresolved", "recovered", "reject", "replay"]


@dataclass(frozen=True)
class Decision:
    """What one loop iteration decided, with the verified values behind it.

    Attributes:
        seq: The observation's sequence number.
        t: Its timestamp.
        stream: Its stream.
        kind: ``keep`` (nothing to do), ``adapt`` (new controller or blocked situations
            applied), ``unresolved`` (a violation that planning could not reduce), ``recovered``
            (a property detected violated holds again in every situation), ``reject`` (a bad
            observation), ``replay`` (a sequence number already processed).
        situation: The current situation (None out of the ODD or when rejected).
        controller: The controller in force after the decision.
        blocked: The blocked situations after the decision.
        violated: Properties violated in the current situation's model (before planning).
        held_again: Properties that hold again in every situation, from this observation on.
        values: Each property's value in the current situation (before planning).
        synthesis: :meth:`SynthesisResult.to_dict` when planning ran.
        selection: :meth:`Selection.to_dict` when a controller was selected.
        reason: Why an observation was rejected.
        latency_s: Wall time of the iteration (not stored).
        replayed: Read back from the knowledge base instead of computed (not stored).
    """

    seq: int
    t: float
    stream: int
    kind: DecisionKind
    situation: str | None = None
    controller: str | None = None
    blocked: tuple[str, ...] = ()
    violated: tuple[str, ...] = ()
    held_again: tuple[str, ...] = ()
    values: Mapping[str, float] = field(default_factory=dict)
    synthesis: Mapping[str, Any] | None = field(default=None, repr=False)
    selection: Mapping[str, Any] | None = field(default=None, repr=False)
    reason: str | None = None
    latency_s: float = field(default=0.0, compare=False)
    replayed: bool = field(default=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The stored form (everything but ``latency_s`` and ``replayed``)."""
        return {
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

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Decision:
        """Read back :meth:`to_dict`."""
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
        )


class MapeLoop:
    """A step-driven, deterministic MAPE-K loop around an augmented SCG.

    Each :meth:`step` takes one observation and

    * **Monitor**: validates and classifies it (rejects bad ones, logged with the reason);
    * **Analyse**: counts the stream's transition into the online SCG (estimator and forgetting
      from the configuration) and checks the properties; when the current situation's model
      violates one, every situation is scored (criticality);
    * **Plan**: sinks critical situations (:func:`~save_odd.analysis.synthesise`, at most
      ``max_sinks``) and selects among the candidate controllers
      (:func:`~save_odd.analysis.select`; the controller in force is judged by the online
      model, the others by their pre-deployment SCGs, all with the new sinks);
    * **Execute**: tells the managed system ``apply(controller, blocked_situations)``;

    and stores all of it in the :class:`Knowledge` base in one transaction. Planning runs once
    per trigger (current situation and its violated properties) until the blocked set changes.

    Use :meth:`open`.
    """

    def __init__(
        self,
        knowledge: Knowledge,
        model: AugmentedSCG,
        managed: ManagedSystem,
        monitor: Monitor,
        candidates: Mapping[str, AugmentedSCG],
        initial_controller: str | None,
    ) -> None:
        self.knowledge = knowledge
        self.config = knowledge.config
        self.scg = model
        self.managed = managed
        self.monitor = monitor
        self.candidates = dict(candidates)
        self.initial_controller = initial_controller
        self._result: CheckResult | None = None

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def open(
        cls,
        path: str | Path,
        *,
        model: AugmentedSCG,
        managed: ManagedSystem,
        config: RuntimeConfig | None = None,
        odd: ODD | None = None,
        candidates: Mapping[str, AugmentedSCG] | None = None,
        controller: str | None = None,
    ) -> MapeLoop:
        """Open the loop on the knowledge base at ``path``, resuming it when it exists.

        Args:
            path: The SQLite file (e.g. ``RUN/knowledge.sqlite``).
            model: The design-time SCG of the controller in force; its counts (zeros when it
                has none) start the online model.
            managed: The managed system; it is told the stored controller and blocked
                situations at once (Execute is idempotent).
            config: The configuration (default: :class:`RuntimeConfig()`).
            odd: The ODD, to classify raw observations (default: the model's).
            candidates: Pre-deployment SCGs of the candidate controllers, by name.
            controller: Name of the design-time controller among ``candidates``.

        Raises:
            SaveOddError: The knowledge base belongs to another model or configuration, or the
                candidates do not match the model.
        """
        cfg = config or RuntimeConfig()
        cands = dict(candidates or {})
        for name, c in cands.items():
            if c.states != model.states:
                raise SaveOddError(f"candidate {name!r} has other states than the model")
        if controller is not None and cands and controller not in cands:
            raise SaveOddError(f"controller {controller!r} is not among the candidates")
        base = (
            model.counts if model.counts is not None else np.zeros((model.n_states, model.n_states))
        )
        knowledge = Knowledge.open(
            path,
            config=cfg,
            states=model.states,
            n_situations=model.n_situations,
            base_counts=base,
            controller=controller,
        )
        unseen = model.estimator.unseen if model.estimator is not None else "self-loop"
        online = AugmentedSCG.from_counts(
            knowledge.counts(),
            situations=model.situations,
            failures=model.failures,
            estimator=cfg.estimator,
            alpha=cfg.alpha,
            unseen=unseen,
            names=model.names,
            labels=model.extra_labels,
            odd=model.odd,
        )
        the_odd = odd if odd is not None else model.odd
        monitor = Monitor(model.situations, model.failures, the_odd)
        loop = cls(knowledge, online, managed, monitor, cands, controller)
        state = knowledge.state
        managed.apply(state.controller, state.blocked)
        return loop

    def close(self) -> None:
        """Close the knowledge base."""
        self.knowledge.close()

    def __enter__(self) -> MapeLoop:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- state --------------------------------------------------------------------------------
    @property
    def state(self) -> LoopState:
        """The committed state (controller, blocked situations, last sequence number...)."""
        return self.knowledge.state

    @property
    def model(self) -> AugmentedSCG:
        """The online model with the blocked situations as sinks."""
        blocked = self.state.blocked
        return self.scg.with_sinks(blocked) if blocked else self.scg

    # -- one iteration ------------------------------------------------------------------------
    def step(self, observation: Observation) -> Decision:
        """Process one observation (idempotent: a stored sequence number is only read back)."""
        start = time.perf_counter()
        obs, st, cfg = observation, self.knowledge.state, self.config
        if obs.seq <= st.last_seq:
            stored = self.knowledge.decision(obs.seq)
            if stored is not None:
                return replace(Decision.from_dict(stored), replayed=True)
            reason = self.knowledge.rejection(obs.seq)
            return Decision(
                obs.seq,
                obs.t,
                obs.stream,
                "reject" if reason is not None else "replay",
                controller=st.controller,
                blocked=st.blocked,
                reason=reason,
                replayed=True,
            )
        # Monitor
        try:
            events = self.monitor.read(obs, st.last_t)
        except ObservationError as exc:
            log.warning("observation rejected: %s", exc)
            self.knowledge.reject(seq=obs.seq, t=obs.t, stream=obs.stream, reason=str(exc))
            return Decision(
                obs.seq,
                obs.t,
                obs.stream,
                "reject",
                controller=st.controller,
                blocked=st.blocked,
                reason=str(exc),
                latency_s=time.perf_counter() - start,
            )
        # Analyse: count the transitions
        t = float(obs.t)
        prev = dict(st.prev)
        last = prev.get(obs.stream)
        current = events[0].state if events[0].kind == "situation" else None
        transitions: list[Transition] = []
        if current is not None and last is not None:
            transitions.append(Transition(obs.seq, t, obs.stream, last, current))
        prev[obs.stream] = current
        if len(events) > 1 and current is not None and events[1].state is not None:
            transitions.append(Transition(obs.seq, t, obs.stream, current, events[1].state))
            prev[obs.stream] = None  # a failure ends the stream's chain (failures absorb)
        elif len(events) > 1:
            prev[obs.stream] = None
        scg = self.scg
        for x in transitions:
            scg = scg.observe(x.src, x.dst, forgetting=cfg.forgetting)
        if transitions:
            self._result = None
        # Analyse: verify
        kind: DecisionKind = "keep"
        controller, blocked = st.controller, st.blocked
        violated_now: tuple[str, ...] = ()
        held_again: tuple[str, ...] = ()
        values: dict[str, float] = {}
        synthesis: dict[str, Any] | None = None
        selection: dict[str, Any] | None = None
        still = st.violated
        tried = st.tried
        if current is not None:
            model = scg.with_sinks(blocked) if blocked else scg
            result = self._result or check(
                model, list(cfg.properties), engine=cfg.engine, aggregation=cfg.aggregation
            )
            self._result = result
            i = model.index(current)
            props = cfg.properties
            violated_now = tuple(p for j, p in enumerate(props) if result.violated[i, j])
            values = {p: float(result.values[i, j]) for j, p in enumerate(props)}
            held_again = tuple(
                p for p in st.violated if not bool(result.violated[:, props.index(p)].any())
            )
            still = tuple(p for p in st.violated if p not in held_again)
            still += tuple(p for p in violated_now if p not in still)
            if held_again:
                kind = "recovered"
            trigger = f"{current}|{','.join(violated_now)}"
            if violated_now and trigger not in tried:
                # Plan: sink critical situations, then select a controller
                synth = synthesise(
                    model,
                    list(props),
                    max_sinks=cfg.max_sinks,
                    current=current,
                    aggregation=cfg.aggregation,
                    method=CheckMethod(engine=cfg.engine),
                )
                synthesis = synth.to_dict()
                new_blocked = (*model.sinks, *synth.sinks)
                if self.candidates:
                    in_force = controller if controller is not None else self.initial_controller
                    models = {
                        name: (scg if name == in_force else c).with_sinks(new_blocked)
                        for name, c in self.candidates.items()
                    }
                    sel = select(
                        models,
                        list(props),
                        current=current,
                        seed=cfg.seed,
                        method=CheckMethod(engine=cfg.engine),
                    )
                    selection = sel.to_dict()
                    if sel.choice is not None:
                        controller = sel.choice
                if new_blocked != blocked or controller != st.controller:
                    kind = "adapt"
                    tried = (trigger,)
                    blocked = new_blocked
                    self._result = None
                else:
                    kind = "unresolved"
                    tried = (*tried, trigger)
        new = LoopState(
            last_seq=obs.seq,
            last_t=t,
            controller=controller,
            blocked=blocked,
            violated=still,
            tried=tried,
            prev=prev,
            transitions=st.transitions + len(transitions),
        )
        decision = Decision(
            obs.seq,
            t,
            obs.stream,
            kind,
            situation=current,
            controller=controller,
            blocked=blocked,
            violated=violated_now,
            held_again=held_again,
            values=values,
            synthesis=synthesis,
            selection=selection,
        )
        every = cfg.snapshot_every
        snap = scg.counts if new.transitions // every > st.transitions // every else None
        adapt = kind == "adapt"
        self.knowledge.commit(
            new,
            seq=obs.seq,
            events=events,
            transitions=transitions,
            decision=None if kind == "keep" else decision.to_dict(),
            counts=snap,
            apply=(lambda: self.managed.apply(controller, blocked)) if adapt else None,
        )
        self.scg = scg
        return replace(decision, latency_s=time.perf_counter() - start)

    def run(self, observations: Iterable[Observation]) -> list[Decision]:
        """:meth:`step` through ``observations``; return every decision."""
        return [self.step(o) for o in observations]
