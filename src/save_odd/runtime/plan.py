"""Plan: sink the critical situations, then select the controller, once per trigger."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeAlias

from save_odd.analysis import Aggregation, select, synthesise
from save_odd.engine import CheckMethod, EngineName
from save_odd.runtime.analyse import Analysis
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.knowledge import LoopState
from save_odd.scg import AugmentedSCG

__all__ = ["Plan", "PlanKind", "Planner"]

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


@dataclass(frozen=True)
class Planner:
    """Plans against an analysis: synthesis by sinking, then selection among candidates.

    Planning runs once per trigger (current situation and its violated properties) until the
    blocked set changes, so a persistent violation does not re-plan every step. The controller
    in force is judged by the online model, the other candidates by their pre-deployment SCGs,
    all with the new sinks.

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
    """

    properties: tuple[str, ...]
    candidates: Mapping[str, AugmentedSCG] = field(default_factory=dict, repr=False)
    initial_controller: str | None = None
    max_sinks: int = 4
    seed: int = 0
    engine: EngineName = "native"
    aggregation: Aggregation = "max"

    @classmethod
    def from_config(
        cls,
        config: RuntimeConfig,
        candidates: Mapping[str, AugmentedSCG] | None = None,
        initial_controller: str | None = None,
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
        )

    @staticmethod
    def needed(analysis: Analysis, state: LoopState) -> bool:
        """Whether :meth:`plan` has something to plan for (a violation not yet planned for)."""
        return bool(analysis.violated) and analysis.trigger not in state.tried

    def plan(
        self, model: AugmentedSCG, online: AugmentedSCG, analysis: Analysis, state: LoopState
    ) -> Plan | None:
        """Plan for the analysis's trigger, unless it has nothing to plan for.

        Args:
            model: The checked model: ``online`` with the blocked situations as sinks.
            online: The online model without sinks (the controller in force's SCG).
            analysis: The current situation's verdict on ``model``.
            state: The committed state (controller, blocked situations, tried triggers).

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
        blocked = (*model.sinks, *synth.sinks)
        controller = state.controller
        selection: dict[str, Any] | None = None
        if self.candidates:
            in_force = controller if controller is not None else self.initial_controller
            models = {
                name: (online if name == in_force else c).with_sinks(blocked)
                for name, c in self.candidates.items()
            }
            sel = select(
                models,
                props,
                current=current,
                seed=self.seed,
                method=CheckMethod(engine=self.engine),
            )
            selection = sel.to_dict()
            if sel.choice is not None:
                controller = sel.choice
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
