"""Plan: sink the critical situations, then select the controller, once per trigger."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, TypeAlias, runtime_checkable

from save_odd.analysis import Aggregation, risk, select, select_robust, synthesise
from save_odd.engine import CheckMethod, EngineName
from save_odd.runtime.analyse import Analysis
from save_odd.runtime.config import RuntimeConfig, SelectionMethod, SelectionRank
from save_odd.runtime.knowledge import LoopState
from save_odd.scg import AugmentedSCG

__all__ = ["CandidateSource", "Plan", "PlanKind", "Planner"]


@runtime_checkable
class CandidateSource(Protocol):
    """Where Plan gets candidate SCGs re-estimated in the world the Monitor saw (the twin).

    The runtime never imports a domain; a deployment injects this (the domain's twin,
    :class:`save_odd.domain.twin.Twin`), and Plan calls it once per plan in ``twin`` selection.
    """

    def candidates(self) -> Mapping[str, AugmentedSCG] | None:
        """Every candidate's SCG in the world seen so far (None: no world seen yet)."""
        ...

    def candidate(self, name: str) -> AugmentedSCG | None:
        """One candidate's SCG in the world seen so far (None: no world seen yet)."""
        ...

    def world(self) -> Mapping[str, float] | None:
        """The world seen so far: each quantity's mean (None: none seen yet)."""
        ...

    def world_key(self) -> tuple[str, ...] | None:
        """The world seen so far as the twin's simulator is set for it (None: none seen yet).

        Worlds with one key get the same candidate SCGs; ``()``: the simulator unperturbed.
        """
        ...


PlanKind: TypeAlias = Literal["adapt", "unresolved"]


@dataclass(frozen=True)
class Plan:
    """What planning decided for one trigger.

    Attributes:
        kind: ``adapt`` (the controller or the blocked situations change) or ``unresolved``
            (planning could not change anything).
        controller: The controller in force after the plan.
        blocked: The blocked situations after the plan.
        tried: The triggers planned for since the blocked situations last changed, this one
            included (only this one after an adaptation).
        synthesis: :meth:`SynthesisResult.to_dict`.
        selection: :meth:`Selection.to_dict` (None without candidates).
    """

    kind: PlanKind
    controller: str | None
    blocked: tuple[str, ...]
    tried: tuple[str, ...]
    synthesis: Mapping[str, Any] = field(repr=False)
    selection: Mapping[str, Any] | None = field(default=None, repr=False)
    reason: str | None = None


@dataclass(frozen=True)
class Planner:
    """Plans against an analysis: synthesis by sinking, then selection among candidates.

    Planning runs once per trigger (current situation and its violated properties) until the
    blocked set changes, so a persistent violation does not re-plan every step. Every
    candidate is judged on its own evidence, alike (``selection``): ``point`` and ``robust`` on
    its own online counts (design-time counts plus what was seen while it was in force; the
    loop hands them in), ``robust`` taking the worst case over each one's data intervals (a row
    never visited is never evidence of safety); ``twin`` on SCGs re-estimated in the world seen
    (:class:`CandidateSource`), all with the new sinks.

    Attributes:
        properties: The PCTL properties.
        candidates: Pre-deployment SCGs of the candidate controllers, by name (empty: the
            controller never changes, only situations are blocked).
        initial_controller: The design-time controller (the one in force while the state's
            controller is None).
        max_sinks: Most situations one synthesis may sink.
        seed: Seed of the tie-break in selection.
        engine: The model checker.
        aggregation: How violation degrees become criticality.
        selection: ``point``, ``robust`` or ``twin`` (:class:`RuntimeConfig`).
        twin: The twin's candidates (``twin`` selection; without one, ``robust``).
        dwell_s: After a switch the controller is kept this long (observation seconds).
        rank: ``escape`` (the paper's rule), ``risk`` or ``efficient`` (:class:`RuntimeConfig`).
        efficiency: Progress per hour of each candidate in its design study (``efficient``
            rank; a candidate without one is never preferred for it).
    """

    properties: tuple[str, ...]
    candidates: Mapping[str, AugmentedSCG] = field(default_factory=dict, repr=False)
    initial_controller: str | None = None
    max_sinks: int = 4
    seed: int = 0
    engine: EngineName = "native"
    aggregation: Aggregation = "max"
    selection: SelectionMethod = "point"
    twin: CandidateSource | None = field(default=None, repr=False, compare=False)
    dwell_s: float = 0.0
    rank: SelectionRank = "escape"
    efficiency: Mapping[str, float] = field(default_factory=dict, repr=False)

    @classmethod
    def from_config(
        cls,
        config: RuntimeConfig,
        candidates: Mapping[str, AugmentedSCG] | None = None,
        initial_controller: str | None = None,
        *,
        twin: CandidateSource | None = None,
        efficiency: Mapping[str, float] | None = None,
    ) -> Planner:
        """The planner of a loop configuration."""
        return cls(
            config.properties,
            candidates if candidates is not None else {},
            initial_controller,
            config.max_sinks,
            config.seed,
            config.engine,
            config.aggregation,
            config.selection,
            twin,
            config.dwell_s,
            config.rank,
            dict(efficiency or {}),
        )

    def dwelling(self, state: LoopState, now: float | None) -> bool:
        """Whether the controller in force was switched to less than :attr:`dwell_s` ago."""
        if self.dwell_s <= 0 or now is None or state.switched_t is None:
            return False
        return now - state.switched_t < self.dwell_s

    def _held(self, state: LoopState, selection: dict[str, Any], now: float | None) -> str | None:
        """The controller after ``selection``: its choice, unless the dwell holds it.

        A held choice is marked ``selection["held"]``.
        """
        choice = selection["choice"]
        if choice is None or choice == state.controller:
            return state.controller
        if self.dwelling(state, now):
            selection["held"] = True
            return state.controller
        return str(choice)

    def judged(self, evidence: Mapping[str, AugmentedSCG]) -> tuple[dict[str, AugmentedSCG], str]:
        """The models every candidate is judged on, and the method that judges them.

        Args:
            evidence: Each candidate's own online SCG (without sinks).

        Returns:
            ``twin``: the twin's SCGs when it has seen a world (else each one's evidence,
            judged ``robust``); otherwise each one's evidence.
        """
        if self.selection == "twin" and self.twin is not None:
            models = self.twin.candidates()
            if models is not None:
                return {n: models.get(n, evidence[n]) for n in evidence}, "twin"
        return dict(evidence), "robust" if self.selection == "twin" else self.selection

    def choose(
        self,
        evidence: Mapping[str, AugmentedSCG],
        blocked: tuple[str, ...],
        current: str,
        in_force: str | None,
    ) -> dict[str, Any]:
        """Select among the candidates, each with ``blocked`` as sinks (:meth:`judged`).

        With ``rank: risk`` (or ``efficient``) each candidate's risk is taken on its model
        *without* the sinks (a blocked situation the system cannot keep out of still meets its
        failures); ``efficient`` adds :attr:`efficiency`.

        Returns:
            :meth:`Selection.to_dict` plus ``"method"`` (``point``, ``robust``, ``twin``) and
            ``"rank"``.
        """
        models, how = self.judged(evidence)
        sunk = {n: m.with_sinks(blocked) if blocked else m for n, m in models.items()}
        props = list(self.properties)
        point = CheckMethod(engine=self.engine)
        risks = (
            {n: risk(m, props, method=point) for n, m in models.items()}
            if self.rank in ("risk", "efficient")
            else None
        )
        rule: dict[str, Any] = {
            "current": current,
            "seed": self.seed,
            "in_force": in_force,
            "risks": risks,
            "efficiency": self.efficiency if self.rank == "efficient" else None,
        }
        if how == "robust":
            sel = select_robust(sunk, props, **rule)
        else:
            sel = select(sunk, props, method=point, **rule)
        return {**sel.to_dict(), "method": how, "rank": self.rank}

    @staticmethod
    def needed(analysis: Analysis, state: LoopState) -> bool:
        """Whether :meth:`plan` has something to plan for (a violation not yet planned for)."""
        return bool(analysis.violated) and analysis.trigger not in state.tried

    def plan(
        self,
        model: AugmentedSCG,
        online: AugmentedSCG,
        analysis: Analysis,
        state: LoopState,
        evidence: Mapping[str, AugmentedSCG] | None = None,
        unkeepable: Collection[str] = (),
        *,
        now: float | None = None,
    ) -> Plan | None:
        """Plan for the analysis's trigger, unless it has nothing to plan for.

        Args:
            model: The checked model: ``online`` with the blocked situations as sinks.
            online: The online model without sinks (the controller in force's SCG).
            analysis: The current situation's verdict on ``model``.
            state: The committed state (controller, blocked situations, tried triggers).
            evidence: Each candidate's own online SCG (None: the pre-deployment SCGs, the
                one in force replaced by ``online``).
            unkeepable: Situations never to block again (their block was not kept).
            now: Observation time of the trigger (the dwell, :meth:`dwelling`).

        Returns:
            None when the current situation violates nothing or its trigger was already
            planned for; the plan otherwise.
        """
        trigger = analysis.trigger
        if not self.needed(analysis, state):
            return None
        props = list(self.properties)
        current = analysis.current
        synth = synthesise(
            model,
            props,
            max_sinks=self.max_sinks,
            current=current,
            aggregation=self.aggregation,
            method=CheckMethod(engine=self.engine),
        )
        blocked = (*model.sinks, *(s for s in synth.sinks if s not in unkeepable))
        controller = state.controller
        selection: dict[str, Any] | None = None
        if self.candidates:
            in_force = controller if controller is not None else self.initial_controller
            own = (
                dict(evidence)
                if evidence is not None
                else {n: online if n == in_force else c for n, c in self.candidates.items()}
            )
            selection = self.choose(own, blocked, current, in_force)
            controller = self._held(state, selection, now)
        if blocked != state.blocked or controller != state.controller:
            return Plan("adapt", controller, blocked, (trigger,), synth.to_dict(), selection)
        return Plan(
            "unresolved",
            controller,
            state.blocked,
            (*state.tried, trigger),
            synth.to_dict(),
            selection,
        )

    def reselect(
        self,
        state: LoopState,
        evidence: Mapping[str, AugmentedSCG],
        current: str,
        world: tuple[str, ...],
        *,
        now: float | None = None,
    ) -> Plan | None:
        """Select again because the world changed (no violation): a switch, or None.

        Every candidate is judged as :meth:`choose` judges it (on the twin's SCGs of the world
        now, with the blocked situations as sinks); the controller in force is kept unless
        another is less risky beyond the margin, and during the dwell.

        Args:
            state: The committed state.
            evidence: Each candidate's own online SCG (without sinks).
            current: The current situation.
            world: The twin's key of the world now (recorded in the plan).
            now: Observation time (the dwell, :meth:`dwelling`).
        """
        if not self.candidates or self.dwelling(state, now):
            return None
        in_force = state.controller if state.controller is not None else self.initial_controller
        selection = self.choose(evidence, state.blocked, current, in_force)
        choice = selection["choice"]
        if choice is None or choice == in_force:
            return None
        reason = f"world changed ({', '.join(world) or 'design-time'}): {choice} less risky"
        return Plan(
            "adapt",
            str(choice),
            state.blocked,
            (),
            {"sinks": [], "world": list(world)},
            selection,
            reason,
        )

    def escalate(
        self,
        state: LoopState,
        not_kept: tuple[str, ...],
        current: str,
        evidence: Mapping[str, AugmentedSCG],
        *,
        now: float | None = None,
    ) -> Plan:
        """A block was not kept (a failure out of a blocked situation): escalate, one rule.

        Every candidate is judged on its model *without* the blocks that were not kept
        (:meth:`choose`); another admissible controller is switched to, and the blocks that
        were not kept are lifted either way (:mod:`save_odd.runtime.sinks`).

        Args:
            state: The committed state.
            not_kept: The blocked situations failures came out of.
            current: The current situation.
            evidence: Each candidate's own online SCG (without sinks).
            now: Observation time (the dwell, :meth:`dwelling`).
        """
        lifted = tuple(s for s in state.blocked if s not in not_kept)
        controller = state.controller
        selection: dict[str, Any] | None = None
        if self.candidates and evidence:
            in_force = controller if controller is not None else self.initial_controller
            selection = self.choose(evidence, lifted, current, in_force)
            controller = self._held(state, selection, now)
        reason = "block not kept: " + ", ".join(not_kept) + " lifted"
        if controller != state.controller:
            reason += f"; controller {controller}"
        return Plan(
            "adapt",
            controller,
            lifted,
            (),
            {"sinks": [], "escalation": list(not_kept)},
            selection,
            reason,
        )
