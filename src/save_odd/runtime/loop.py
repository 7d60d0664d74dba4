"""The MAPE-K loop: Monitor, Analyse, Plan, Execute over a persistent Knowledge base."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from save_odd.errors import KnowledgeError, ModelError, ObservationError, OptionError
from save_odd.io.closing import Closing
from save_odd.lazy import scipy_sparse as sp
from save_odd.odd import ODD
from save_odd.runtime.analyse import (
    Analyser,
    Analysis,
    Cadence,
    CheckPoint,
    Counted,
    count_transitions,
)
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.counts import OnlineCounts
from save_odd.runtime.decision import Decision, DecisionKind
from save_odd.runtime.events import MonitorEvent, Observation
from save_odd.runtime.evidence import (
    Evidence,
    EvidenceUndo,
    OnlineModel,
    SavedCount,
    runtime_estimator,
)
from save_odd.runtime.execute import Outcome, execute
from save_odd.runtime.knowledge import Knowledge, LoopState, ResumePoint, Transition
from save_odd.runtime.managed import ManagedSystem
from save_odd.runtime.monitor import Monitor
from save_odd.runtime.plan import CandidateSource, Plan, Planner
from save_odd.runtime.sinks import SinkLedger
from save_odd.runtime.watch import WorldChange, WorldWatch
from save_odd.scg import AugmentedSCG
from save_odd.scg.model import Counts, count_storage
from save_odd.scg.storage import checked_counts

__all__ = ["RESUME_EVERY", "RESUME_FORMAT", "Decision", "DecisionKind", "MapeLoop"]

RESUME_EVERY = 10_000
"""Observations between two resume points (each written at the first check after that many):
a restart replays at most about this many, whatever the log's length."""
RESUME_FORMAT = "save-odd-resume/1"
"""Version tag of a resume point's payload (another: the whole log is replayed)."""

log = logging.getLogger("save_odd.runtime")


class MapeLoop(Closing):
    """A step-driven, deterministic MAPE-K loop around an augmented SCG.

    Each :meth:`step` takes one observation through four stages, each a unit of its own:

    * **Monitor** (:class:`Monitor`): :class:`Observation` in, :class:`MonitorEvent` list out
      (an :class:`ObservationError` rejects a bad one, logged with the reason);
    * **Analyse** (:func:`count_transitions`, :class:`Cadence`, :class:`Analyser`): the
      stream's transitions (:class:`Counted`) are counted into the online SCG (estimator and
      forgetting from the configuration); when the cadence says a check is due the
      properties are checked in every situation (:class:`CheckPoint`), and the current
      situation is judged on the last check (:class:`Analysis`);
    * **Plan** (:class:`Planner`): sinks critical situations
      (:func:`~save_odd.analysis.synthesise`, at most ``max_sinks``) and selects among the
      candidate controllers (:func:`~save_odd.analysis.select`), once per trigger (current
      situation and its violated properties) until the blocked set changes (:class:`Plan`);
    * **Execute** (:func:`execute`): stores the :class:`Outcome` in the :class:`Knowledge`
      base in one transaction and, inside it, tells the managed system
      ``apply(controller, blocked_situations)``; :meth:`run_batch` stores a whole batch of
      observations in one transaction instead (all of them or none).

    Use :meth:`open`.

    Attributes:
        knowledge: The knowledge base.
        config: Its configuration.
        managed: The managed system.
        monitor: The Monitor stage.
        cadence: When the Analyse stage checks again (``config.check_every``).
        analyser: The Analyse stage's checker.
        planner: The Plan stage (it holds the candidates).
        checked: The last check of the model (None before the first).
        step_listeners: Called with each step's Monitor events once its outcome is stored
            (e.g. :class:`~save_odd.runtime.cod.CodWriter`).
    """

    def __init__(
        self,
        knowledge: Knowledge,
        model: AugmentedSCG,
        managed: ManagedSystem,
        monitor: Monitor,
        candidates: Mapping[str, AugmentedSCG],
        initial_controller: str | None,
        rebuild: Callable[[npt.NDArray[np.float64]], AugmentedSCG],
        twin: CandidateSource | None = None,
        design: AugmentedSCG | None = None,
        efficiency: Mapping[str, float] | None = None,
    ) -> None:
        self.knowledge = knowledge
        self.config = knowledge.config
        self.managed = managed
        self.monitor = monitor
        self.cadence = Cadence(self.config.check_every)
        self.analyser = Analyser.from_config(self.config)
        self.planner = Planner.from_config(
            self.config, dict(candidates), initial_controller, twin=twin, efficiency=efficiency
        )
        self.checked: CheckPoint | None = None
        shift = self.config.world_shift
        self.watch = (
            WorldWatch(twin, shift)
            if twin is not None and shift is not None and self.config.selection == "twin"
            else None
        )  # the world watch (runtime/watch.py): not stored; a restart judges afresh
        reselect = self.config.reselect_shift
        self.change = (
            WorldChange(twin, reselect, self.config.twin_half_life_s or 0.0)
            if twin is not None and reselect is not None and self.config.selection == "twin"
            else None
        )  # re-selection on a changed world (runtime/watch.py): not stored either
        self.step_listeners: list[Callable[[Sequence[MonitorEvent]], None]] = []
        self.sinks = SinkLedger()
        fleet_counts = model.counts if model.counts is not None else _no_counts(model)
        self._online = OnlineModel(model, fleet_counts, self.config.forgetting, None, rebuild)
        bases = dict(candidates)
        bases[self._key(None)] = design if design is not None else model
        self.evidence = Evidence(
            bases, self.config.forgetting, self.config.half_life_s, rebuild, _no_counts
        )
        self._stale = False  # the model changed since the last check
        self._forced = False  # ...by a failure or an adaptation: the next check is due at once
        self._resume_seq = 0  # the last observation of the stored resume point

    @property
    def scg(self) -> AugmentedSCG:
        """The online model of the controller in force (without sinks): its own evidence."""
        return self.evidence.scg(self._key(self.knowledge.state.controller))

    @property
    def fleet_scg(self) -> AugmentedSCG:
        """The model of every transition counted, whatever the controller.

        The knowledge base's counts: ``forgetting`` per transition.
        """
        return self._online.scg

    def _key(self, controller: str | None) -> str:
        """The evidence key of a controller (None: the design-time one)."""
        if controller is not None:
            return controller
        return self.planner.initial_controller or ""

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
        twin: CandidateSource | None = None,
        efficiency: Mapping[str, float] | None = None,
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
            twin: Where Plan gets the candidates re-estimated in the world seen
                (``selection: twin``; the domain's twin, :mod:`save_odd.domain.twin`).
            efficiency: Progress per hour of each candidate in its design study (``rank:
                efficient``).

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
        base = model.counts if model.counts is not None else _no_counts(model)
        knowledge = Knowledge.open(
            path,
            config=cfg,
            states=model.states,
            n_situations=model.n_situations,
            base_counts=base,
            controller=controller,
        )
        rebuild = runtime_estimator(model, cfg)

        the_odd = odd if odd is not None else model.odd
        monitor = Monitor(model.situations, model.failures, the_odd)
        try:
            online = rebuild(knowledge.counts())
            design = rebuild(base) if model.counts is not None else model
            loop = cls(
                knowledge,
                online,
                managed,
                monitor,
                cands,
                controller,
                rebuild,
                twin,
                design,
                efficiency,
            )
            if knowledge.state.last_seq > 0:
                loop._resume(base)
        except BaseException:
            knowledge.close()
            raise
        state = knowledge.state
        managed.apply(state.controller, state.blocked)
        return loop

    def _resume(self, base: Counts) -> None:
        """Rebuild what the loop holds besides the knowledge base from the stored run.

        Each controller's evidence and the sink ledger are replayed from the logged
        transitions and events, with the controller and blocked situations in force at each
        observation (the stored decisions). With a cadence (``check_every > 0``) the last check
        of the stored run is found by walking the observations (the cadence is a function of
        them) and made again on the evidence as it was then (a restart between checks). The
        walk starts at the stored resume point (:meth:`_save_resume`: at most about
        :data:`RESUME_EVERY` observations back), else at the first observation; a point that
        cannot be used is logged and the whole log replayed.
        """
        kb = self.knowledge
        if not OnlineCounts(base).equals(kb.first_counts()):
            raise KnowledgeError(
                f"{kb.path}: the design-time counts differ from those the knowledge base "
                "started from (resume it with the model it was made with)"
            )
        replay = _Replay(controller=self.planner.initial_controller)  # as the base was made
        point, why = kb.resume_point()
        if point is not None:
            why = self._restored(point, replay)
            if why is not None:
                replay = _Replay(controller=self.planner.initial_controller)
                self.evidence.reset()
                self.sinks = SinkLedger()
        if why is not None:
            log.warning("%s: %s; replaying the whole log", kb.path, why)
        after = replay.after
        failures = set(self.monitor.failures)
        moves: dict[int, list[Transition]] = {}
        for x in kb.transitions(after):
            moves.setdefault(x.seq, []).append(x)
        adapted = {int(d["seq"]): d for d in kb.decisions(after) if d["kind"] == "adapt"}
        events: dict[int, list[MonitorEvent]] = {}
        for e in kb.events(after):
            if e.kind != "rejected":
                events.setdefault(e.seq, []).append(e)
        ledger = self.sinks
        for seq in sorted(events):
            evs = events[seq]
            xs = moves.get(seq, [])
            self.evidence.count(self._key(replay.controller), xs)
            ledger.observe(evs, replay.blocked)
            replay.stale = replay.stale or bool(xs)
            replay.forced = replay.forced or any(x.dst in failures for x in xs)
            first = evs[0]
            if (
                self.config.check_every > 0.0
                and first.kind == "situation"
                and self.cadence.due(first.t, replay.at_t, stale=replay.stale, forced=replay.forced)
            ):
                key = self._key(replay.controller)
                replay.check_at(seq, first.t, key, self.evidence.model(key).counts.copy())
            d = adapted.get(seq)
            if d is not None:
                replay.blocked, replay.controller = tuple(d["blocked"]), d.get("controller")
                lifted = (d.get("synthesis") or {}).get("escalation")
                if lifted:
                    ledger.unkeepable.update(lifted)
                replay.stale, replay.forced = True, True
        self.sinks = ledger
        self._stale, self._forced = replay.stale, replay.forced
        self._resume_seq = replay.after
        if self.config.check_every <= 0.0 or replay.at is None or replay.then is None:
            return
        seq, t, sinks, key = replay.at
        last = self.evidence.model(key).build(replay.then.matrix())
        checked = last.with_sinks(sinks) if sinks else last
        self.checked = CheckPoint(
            seq, t, self.analyser.check(checked), self.analyser.check(last) if sinks else None
        )

    def _restored(self, point: ResumePoint, replay: _Replay) -> str | None:
        """Take the evidence, ledger and replay state from ``point``; None, or why not."""
        data = point.payload
        try:
            if data.get("format") != RESUME_FORMAT:
                return f"resume point at seq {point.seq} is of another format"
            models = dict(data["models"])
            known = set(self.evidence.bases)
            if not set(models) <= known or not set(point.counts) <= {f"model:{k}" for k in known}:
                return f"resume point at seq {point.seq} names controllers this loop lacks"
            states = self.knowledge.states
            for counts in point.counts.values():
                checked_counts(counts, len(states), states)  # shape, finite, non-negative
            for key, state in models.items():
                self.evidence.model(key).restore(point.counts[f"model:{key}"], state)
            self.sinks = SinkLedger.from_state(data["ledger"])
            replay.restore(point.seq, data["replay"], point.counts)
        except (KnowledgeError, ModelError, KeyError, TypeError, ValueError) as exc:
            return f"resume point at seq {point.seq} is damaged ({exc!r})"
        return None

    def _save_resume(self, st: LoopState, key: str) -> None:
        """Store the resume point of the observation just stored (and checked).

        Its check was made on ``key``'s evidence in state ``st``: the check's counts are
        ``key``'s counts now, stored with the others (a controller's as ``model:NAME``).
        """
        checked = self.checked
        assert checked is not None
        models = {k: self.evidence.model(k) for k in self.evidence.started()}
        counts: dict[str, Counts] = {f"model:{k}": m.counts.matrix() for k, m in models.items()}
        payload = {
            "format": RESUME_FORMAT,
            "models": {k: m.state() for k, m in models.items()},
            "ledger": self.sinks.state(),
            "replay": {
                "controller": self.knowledge.state.controller,
                "blocked": list(self.knowledge.state.blocked),
                "stale": self._stale,
                "forced": self._forced,
                "at": [checked.seq, checked.t, list(st.blocked), key],
            },
        }
        self.knowledge.save_resume(ResumePoint(checked.seq, payload, counts))
        self._resume_seq = checked.seq

    def close(self) -> None:
        """Close the knowledge base."""
        self.knowledge.close()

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
        return self._step(observation, [])

    def _step(self, observation: Observation, counted_rows: list[_Undo]) -> Decision:
        """:meth:`step`; what the counts must undo to take the observation back is appended."""
        start = time.perf_counter()
        obs, st = observation, self.knowledge.state
        if obs.seq <= st.last_seq:
            return self.answer_again(obs)
        try:
            events = self.monitor.read(obs, st.clock.get(obs.stream))  # Monitor, per stream
        except ObservationError as exc:
            return self._rejected(obs, st, str(exc), start)
        counted = count_transitions(events, st.prev)  # Analyse: the model
        online = self._online
        key = self._key(st.controller)
        undo = online.count(counted.transitions)
        evidence_undo = self.evidence.count(key, counted.transitions)
        ledger = self.sinks.copy()
        try:
            not_kept = tuple(
                s for s in ledger.observe(events, st.blocked) if s not in ledger.unkeepable
            )
            stale = self._stale or bool(counted.transitions)
            failed = any(x.dst in self.monitor.failures for x in counted.transitions)
            forced = self._forced or failed
            checked = self.checked
            analysis: Analysis | None = None
            plan: Plan | None = None
            unsunk: tuple[str, ...] = ()
            if counted.current is not None:
                last = None if checked is None else checked.t
                if self.cadence.due(obs.t, last, stale=stale, forced=forced):
                    checked, stale, forced = self._check_now(obs, key, st), False, False
                assert checked is not None  # a first check is always due
                analysis = self.analyser.judge(checked.result, counted.current, st.violated)
                unsunk = checked.unsunk_violated(counted.current, self.config.properties)
                if not_kept:  # a block was not kept: escalate (runtime/sinks.py)
                    plan = self.planner.escalate(
                        st, not_kept, counted.current, self._candidate_evidence() or {}, now=obs.t
                    )
                    ledger.unkeepable.update(not_kept)
                elif self.planner.needed(analysis, st):  # Plan
                    own = self.evidence.scg(key)
                    plan = self.planner.plan(
                        self._with_sinks(own, st.blocked),
                        own,
                        analysis,
                        st,
                        self._candidate_evidence(),
                        ledger.unkeepable,
                        now=obs.t,
                    )
                else:
                    plan = self._watched_plan(counted.current, st, ledger.unkeepable, obs.t)
                    if plan is None and checked is not self.checked:  # at a new check
                        plan = self._reselected(counted.current, st, obs.t)
                if plan is not None and plan.kind == "adapt":
                    stale = forced = True  # the blocked situations change the checked model
                    if self.change is not None and plan.controller != st.controller:
                        self.change.chosen()  # chosen in the world now (twin selection)
            outcome = _outcome(events, st, counted, analysis, plan, online.counts.matrix, unsunk)
            execute(self.knowledge, self.managed, outcome)  # Execute
        except BaseException:
            online.undo(undo)
            self.evidence.undo(evidence_undo)
            raise
        counted_rows.append((undo, evidence_undo))
        self.sinks = ledger
        new_check = checked is not self.checked
        self.checked, self._stale, self._forced = checked, stale, forced
        if new_check and obs.seq - self._resume_seq >= RESUME_EVERY:
            self._save_resume(st, key)
        for listen in self.step_listeners:
            listen(events)
        return replace(outcome.decision, latency_s=time.perf_counter() - start)

    def _rejected(self, obs: Observation, st: LoopState, reason: str, start: float) -> Decision:
        """Log and store an observation the Monitor refused; the answer says why."""
        log.warning("observation rejected: %s", reason)
        self.knowledge.reject(seq=obs.seq, t=obs.t, stream=obs.stream, reason=reason)
        return Decision(
            obs.seq,
            obs.t,
            obs.stream,
            "reject",
            controller=st.controller,
            blocked=st.blocked,
            reason=reason,
            latency_s=time.perf_counter() - start,
        )

    def _check_now(self, obs: Observation, key: str, st: LoopState) -> CheckPoint:
        """Check the model of the controller in force now (and refresh the world watch)."""
        own = self.evidence.scg(key)  # built only when it is checked
        result = self.analyser.check(self._with_sinks(own, st.blocked))
        bare = self.analyser.check(own) if st.blocked else None
        if self.watch is not None and self.planner.initial_controller is not None:
            in_force = st.controller or self.planner.initial_controller
            self.watch.refresh(in_force, st.blocked, self.analyser, obs.seq, obs.t)
        return CheckPoint(obs.seq, obs.t, result, bare)

    def _watched_plan(
        self, current: str, st: LoopState, unkeepable: Collection[str], now: float
    ) -> Plan | None:
        """Plan for a violation the twin's model of the world seen shows (the world watch)."""
        watch = self.watch
        if watch is None or watch.point is None or watch.model is None:
            return None
        if watch.blocked != st.blocked:  # checked with other sinks: wait for the next refresh
            return None
        seen = self.analyser.judge(watch.point.result, current, st.violated)
        if not self.planner.needed(seen, st):
            return None
        sunk = watch.sunk()
        assert sunk is not None
        plan = self.planner.plan(
            sunk, watch.model, seen, st, self._candidate_evidence(), unkeepable, now=now
        )
        if plan is None:
            return None
        why = f"world watch: the twin's model of the world seen violates {', '.join(seen.violated)}"
        return replace(plan, reason=why)

    def _reselected(self, current: str, st: LoopState, now: float) -> Plan | None:
        """Select again on the twin when its world changed (:class:`WorldChange`)."""
        change = self.change
        if change is None or self.planner.dwelling(st, now):
            return None
        key = change.changed(now)
        if key is None:
            return None
        change.chosen(key)
        evidence = self._candidate_evidence()
        if evidence is None:
            return None
        return self.planner.reselect(st, evidence, current, key, now=now)

    def _candidate_evidence(self) -> dict[str, AugmentedSCG] | None:
        """Each candidate's own online SCG (None without candidates)."""
        if not self.planner.candidates:
            return None
        return {name: self.evidence.scg(name) for name in self.planner.candidates}

    @staticmethod
    def _with_sinks(scg: AugmentedSCG, blocked: tuple[str, ...]) -> AugmentedSCG:
        return scg.with_sinks(blocked) if blocked else scg

    def answer_again(self, obs: Observation, loop_seq: int | None = None) -> Decision:
        """The stored answer to an observation received before: its decision or rejection.

        ``loop_seq`` is the loop's sequence number it was stored under (None: its own); the
        answer carries ``obs.seq``. One never stored (a sequence number the loop skipped) is a
        ``replay`` in the state now.
        """
        seq = obs.seq if loop_seq is None else loop_seq
        stored = self.knowledge.decision(seq)
        if stored is not None:
            return replace(Decision.from_dict(stored, replayed=True), seq=obs.seq)
        st = self.state
        reason = self.knowledge.rejection(seq)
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

    def run_batch(self, observations: Iterable[Observation]) -> list[Decision]:
        """:meth:`step` through ``observations`` in one transaction: all of them stored or none.

        The decisions are those of :meth:`run` (the same stages in the same order); only the
        knowledge base writes them together (:meth:`Knowledge.batch`), which costs one commit
        for the batch instead of one an observation. When any observation raises, nothing of
        the batch is stored, the loop is put back as it was before it (counts, last check,
        state), the managed system is told the state before the batch again if an adaptation
        of the batch was applied, and the exception propagates.

        Returns:
            One decision per observation, in order.
        """
        st = self.knowledge.state
        controller, blocked = st.controller, st.blocked
        checked, stale, forced = self.checked, self._stale, self._forced
        resume_seq = self._resume_seq
        ledger = self.sinks.copy()
        counted_rows: list[_Undo] = []
        out: list[Decision] = []
        try:
            with self.knowledge.batch():
                for obs in observations:
                    out.append(self._step(obs, counted_rows))
        except BaseException:
            for rows, evidence_rows in reversed(counted_rows):
                self._online.undo(rows)
                self.evidence.undo(evidence_rows)
            self.checked, self._stale, self._forced = checked, stale, forced
            self._resume_seq = resume_seq
            self.sinks = ledger
            if any(d.kind == "adapt" and not d.replayed for d in out):
                self.managed.apply(controller, blocked)
            raise
        return out


def _outcome(
    events: list[MonitorEvent],
    st: LoopState,
    counted: Counted,
    analysis: Analysis | None,
    plan: Plan | None,
    counts: Callable[[], Counts],
    unsunk: tuple[str, ...] = (),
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
    switched = st.switched_t if controller == st.controller else first.t
    new = LoopState(
        switched_t=switched,
        last_seq=first.seq,
        last_t=first.t if st.last_t is None else max(st.last_t, first.t),
        clock={**st.clock, first.stream: first.t},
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
        reason=None if plan is None else plan.reason,
        unsunk_violated=unsunk,
    )
    return Outcome(new, tuple(events), counted.transitions, decision, counts)


_Undo: TypeAlias = tuple[list[SavedCount], EvidenceUndo]
"""What one observation's counting must undo: the fleet counts' rows and the evidence's."""


def _no_counts(model: AugmentedSCG) -> Counts:
    """All-zero counts for a model built from probabilities, stored as its size calls for."""
    return count_storage(sp.csr_array((model.n_states, model.n_states), dtype=np.float64))


@dataclass
class _Replay:
    """Where the replay of a stored run stands (:meth:`MapeLoop._resume`).

    ``after``: the last observation already included (a resume point's; 0: none); ``at``:
    the last check found, as ``(seq, t, blocked, evidence key)``, and ``then`` its counts.
    """

    controller: str | None
    blocked: tuple[str, ...] = ()
    stale: bool = False
    forced: bool = False
    after: int = 0
    at: tuple[int, float, tuple[str, ...], str] | None = None
    then: OnlineCounts | None = None

    @property
    def at_t(self) -> float | None:
        """The time of the last check found (None: none)."""
        return None if self.at is None else self.at[1]

    def check_at(self, seq: int, t: float, key: str, counts: OnlineCounts) -> None:
        """A check was due at observation ``seq``, on ``key``'s evidence ``counts``."""
        self.at, self.then = (seq, t, self.blocked, key), counts
        self.stale = self.forced = False

    def restore(self, seq: int, data: Mapping[str, Any], counts: Mapping[str, Counts]) -> None:
        """Stand where a resume point of observation ``seq`` stood (``counts``: its counts).

        Raises:
            KnowledgeError, KeyError, TypeError, ValueError: ``data`` is not a resume point's
                replay state.
        """
        controller = data["controller"]
        at = data["at"]
        t = float(at[1])
        if not math.isfinite(t) or int(at[0]) != seq:
            raise KnowledgeError(f"a check at seq {at[0]}, t {t} for a point at seq {seq}")
        self.after = seq
        self.controller = None if controller is None else str(controller)
        self.blocked = tuple(str(x) for x in data["blocked"])
        self.stale, self.forced = bool(data["stale"]), bool(data["forced"])
        self.at = (seq, t, tuple(str(x) for x in at[2]), str(at[3]))
        self.then = OnlineCounts(counts[f"model:{self.at[3]}"])  # checked on them
