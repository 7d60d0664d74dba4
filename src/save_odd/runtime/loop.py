"""The MAPE-K loop: Monitor, Analyse, Plan, Execute over a persistent Knowledge base."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from save_odd.engine import CheckResult
from save_odd.errors import ObservationError, OptionError
from save_odd.odd import ODD
from save_odd.runtime.analyse import Analyser, Analysis, Counted, count_transitions, learn
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.decision import Decision, DecisionKind
from save_odd.runtime.events import MonitorEvent, Observation
from save_odd.runtime.execute import Outcome, execute
from save_odd.runtime.knowledge import Knowledge, LoopState
from save_odd.runtime.managed import ManagedSystem
from save_odd.runtime.monitor import Monitor
from save_odd.runtime.plan import Plan, Planner
from save_odd.scg import AugmentedSCG

__all__ = ["Decision", "DecisionKind", "MapeLoop"]

log = logging.getLogger("save_odd.runtime")


class MapeLoop:
    """A step-driven, deterministic MAPE-K loop around an augmented SCG.

    Each :meth:`step` takes one observation through four stages, each a unit of its own:

    * **Monitor** (:class:`Monitor`): :class:`Observation` in, :class:`MonitorEvent` list out
      (an :class:`ObservationError` rejects a bad one, logged with the reason);
    * **Analyse** (:func:`count_transitions`, :func:`learn`, :class:`Analyser`): the stream's
      transitions (:class:`Counted`) are counted into the online SCG (estimator and forgetting
      from the configuration), the properties are checked in every situation and the current
      one is judged (:class:`Analysis`);
    * **Plan** (:class:`Planner`): sinks critical situations
      (:func:`~save_odd.analysis.synthesise`, at most ``max_sinks``) and selects among the
      candidate controllers (:func:`~save_odd.analysis.select`), once per trigger (current
      situation and its violated properties) until the blocked set changes (:class:`Plan`);
    * **Execute** (:func:`execute`): stores the :class:`Outcome` in the :class:`Knowledge`
      base in one transaction and, inside it, tells the managed system
      ``apply(controller, blocked_situations)``.

    Use :meth:`open`.

    Attributes:
        knowledge: The knowledge base.
        config: Its configuration.
        scg: The online model (without sinks).
        managed: The managed system.
        monitor: The Monitor stage.
        analyser: The Analyse stage's checker.
        planner: The Plan stage (it holds the candidates).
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
        self.analyser = Analyser.from_config(self.config)
        self.planner = Planner.from_config(self.config, dict(candidates), initial_controller)
        self._result: CheckResult | None = None

    @property
    def candidates(self) -> Mapping[str, AugmentedSCG]:
        """Pre-deployment SCGs of the candidate controllers, by name."""
        return self.planner.candidates

    @property
    def initial_controller(self) -> str | None:
        """The design-time controller."""
        return self.planner.initial_controller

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
                raise OptionError(f"candidate {name!r} has other states than the model")
        if controller is not None and cands and controller not in cands:
            raise OptionError(f"controller {controller!r} is not among the candidates")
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
        obs, st = observation, self.knowledge.state
        if obs.seq <= st.last_seq:
            return self._replay(obs, st)
        try:
            events = self.monitor.read(obs, st.last_t)  # Monitor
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
        counted = count_transitions(events, st.prev)  # Analyse: the model
        scg = learn(self.scg, counted.transitions, self.config.forgetting)
        cached = None if counted.transitions else self._result
        analysis: Analysis | None = None
        plan: Plan | None = None
        if counted.current is not None:
            model = scg.with_sinks(st.blocked) if st.blocked else scg
            analysis = self.analyser.analyse(model, counted.current, st.violated, result=cached)
            cached = analysis.result
            plan = self.planner.plan(model, scg, analysis, st)  # Plan
            if plan is not None and plan.kind == "adapt":
                cached = None  # the blocked situations change the checked model
        outcome = _outcome(events, st, counted, analysis, plan, scg)
        execute(self.knowledge, self.managed, outcome)  # Execute
        self.scg, self._result = scg, cached
        return replace(outcome.decision, latency_s=time.perf_counter() - start)

    def _replay(self, obs: Observation, st: LoopState) -> Decision:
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

    def run(self, observations: Iterable[Observation]) -> list[Decision]:
        """:meth:`step` through ``observations``; return every decision."""
        return [self.step(o) for o in observations]


def _outcome(
    events: list[MonitorEvent],
    st: LoopState,
    counted: Counted,
    analysis: Analysis | None,
    plan: Plan | None,
    scg: AugmentedSCG,
) -> Outcome:
    """Compose the stages' outputs into the decision and the new state."""
    first = events[0]
    kind: DecisionKind = "keep"
    controller, blocked, tried, still = st.controller, st.blocked, st.tried, st.violated
    if analysis is not None:
        still = analysis.still_violated
        if analysis.held_again:
            kind = "recovered"
    if plan is not None:
        kind, controller, blocked, tried = plan.kind, plan.controller, plan.blocked, plan.tried
    new = LoopState(
        last_seq=first.seq,
        last_t=first.t,
        controller=controller,
        blocked=blocked,
        violated=still,
        tried=tried,
        prev=counted.prev,
        transitions=st.transitions + len(counted.transitions),
    )
    decision = Decision(
        first.seq,
        first.t,
        first.stream,
        kind,
        situation=counted.current,
        controller=controller,
        blocked=blocked,
        violated=() if analysis is None else analysis.violated,
        held_again=() if analysis is None else analysis.held_again,
        values={} if analysis is None else dict(analysis.values),
        synthesis=None if plan is None else dict(plan.synthesis),
        selection=None if plan is None or plan.selection is None else dict(plan.selection),
    )
    return Outcome(new, tuple(events), counted.transitions, decision, scg.counts)
