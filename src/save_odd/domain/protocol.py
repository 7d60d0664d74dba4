"""The domain interface: what a case study supplies so SAVE's commands run on it.

A domain (the maritime case study, automated driving, ...) supplies a vectorised simulator
behind a Gymnasium-like ``reset(seed)`` / ``step(action)``, the observation quantities its
ODD classifies, its failure events, its controller designs and the mitigations a blocked
situation maps to, and its perturbations. Everything that runs on any domain (the design
study, deployment, campaigns, the command line) is written against these protocols only.

The generic code drives the simulator itself: :func:`save_odd.domain.traces.record_traces`
records the trace table of any :class:`Simulator`, and
:class:`save_odd.domain.fleet.ManagedSimulatorFleet` is the managed fleet of any simulator
given the domain's situation prediction; a domain's :meth:`Domain.simulate_traces` and
:meth:`Domain.fleet` are those two unless it has a faster path (docs/domains.md).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, Self, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from save_odd.odd import ODD
from save_odd.runtime.managed import ManagedSystem

__all__ = [
    "Design",
    "Domain",
    "DomainScenario",
    "FleetStep",
    "ManagedFleet",
    "Perturbation",
    "Simulator",
]


@dataclass(frozen=True)
class FleetStep:
    """What every parallel episode observed in one step (before it acted).

    Attributes:
        step: The step index (0 after a reset).
        values: Observation quantity -> one value per episode: what the ODD's ``bins`` observe
            (the columns of a trace table besides ``episode``, ``step`` and ``failure``).
        failure: Per episode, 0 for none or ``k`` for the domain's ``failure_names[k]``; a
            failed episode continues in a new scene (a new trace episode).
        world: Per-episode quantities of the world the ODD does not classify but a twin
            calibrates from (e.g. the mean speed of the vessels in range; NaN where an episode
            has none this step; see :mod:`save_odd.domain.twin`). Empty when the domain
            measures none.
    """

    step: int
    values: Mapping[str, NDArray[Any]]
    failure: NDArray[np.int8]
    world: Mapping[str, NDArray[Any]] = field(default_factory=dict)


@runtime_checkable
class Perturbation(Protocol):
    """A deployment-time change of the world (out of the ODD), e.g. ``speedup:2@150``."""

    def spec(self) -> str:
        """The text the domain's :meth:`Domain.parse_perturbation` reads back."""
        ...


@runtime_checkable
class Design(Protocol):
    """A design-time controller: a point in the domain's controller parameter space."""

    @property
    def label(self) -> str:
        """The text the domain's :meth:`Domain.parse_design` reads back (names a controller)."""
        ...

    def params(self) -> dict[str, float | bool]:
        """The named parameters, for reports (``report.json`` keys, table columns)."""
        ...


@runtime_checkable
class DomainScenario(Protocol):
    """A scenario file of a domain: its ODD, horizon, time step, seed and properties."""

    @property
    def name(self) -> str:
        """The scenario's name (reports and run folders)."""
        ...

    @property
    def seed(self) -> int:
        """Its default simulation seed."""
        ...

    @property
    def time_step_s(self) -> float:
        """Seconds of simulated time per step (the unit of ``F<=k`` in its properties)."""
        ...

    @property
    def properties(self) -> tuple[str, ...]:
        """Its PCTL requirements (empty: the runtime's defaults)."""
        ...

    @property
    def steps(self) -> int:
        """Steps per episode."""
        ...

    def odd_path(self) -> Path:
        """The ODD YAML it names (relative to the scenario file)."""
        ...

    def perturbation_list(self) -> Sequence[Perturbation]:
        """Its perturbations, in the file's order."""
        ...

    def without_perturbations(self, names: Collection[str] | None = None) -> Self:
        """A copy without the perturbations named (None: without any)."""
        ...


@runtime_checkable
class Simulator(Protocol):
    """A vectorised simulator: ``n_episodes`` independent episodes stepped together.

    Gymnasium-like: :meth:`reset` seeds and returns the first observation, :meth:`step`
    advances every episode by one time step. An episode that fails restarts in a new scene
    on the next step, so a run of ``steps`` steps always has ``steps`` rows per episode.
    """

    @property
    def n_episodes(self) -> int:
        """Episodes stepped together."""
        ...

    @property
    def dt(self) -> float:
        """Seconds per step."""
        ...

    def reset(self, *, seed: int | None = None) -> FleetStep:
        """Start every episode (seeded: the same seed gives the same episodes)."""
        ...

    def step(self, action: NDArray[np.int8] | None = None) -> FleetStep:
        """Advance one step of every episode.

        ``action[e]`` indexes the domain's ``actions`` (0, or None for all: the controller alone).
        """
        ...

    def set_controller(self, design: Design) -> None:
        """Every episode's controller from the next step on."""
        ...


@runtime_checkable
class ManagedFleet(ManagedSystem, Protocol):
    """The Execute side of a deployment: the simulated fleet the MAPE-K loop adapts.

    :meth:`~save_odd.runtime.managed.ManagedSystem.apply` switches the controller and sets the
    blocked situations; :meth:`step` advances one step, every episode kept out of the blocked
    situations by the deployment's mitigation (the domain's own decision, e.g. predicting its
    next situation with its own kinematics). A fleet never told a blocked situation runs its
    controller alone: the deployment's baseline arm is such a fleet.
    """

    def step(self) -> FleetStep:
        """One step of every episode, mitigating where a blocked situation is ahead."""
        ...

    def statistics(self) -> dict[str, Any]:
        """What the mitigation did (at least ``mitigation_steps`` and ``controller_switches``).

        A domain that can say how far its episodes got adds ``progress``: the progress to
        goal summed over every episode of the run, in the domain's unit (metres towards the
        goal, say); a campaign's efficiency is it per ship-hour (absent: efficiency unknown).
        """
        ...


@runtime_checkable
class Domain(Protocol):
    """A case study SAVE runs on: the one object the generic commands are given.

    Attributes:
        name: The name a scenario file's ``domain:`` gives (``maritime``, ``driving``).
        failure_names: ``failure_names[code]`` is the trace label of failure code ``code``
            (``failure_names[0] == ""``: none).
        observations: The observation quantities of :attr:`FleetStep.values`, in trace order.
        actions: What :meth:`Simulator.step` can be told per episode (``actions[0]``: the
            controller alone).
        mitigations: The deployment mitigations ``deploy --mitigation`` accepts.
        default_mitigation: The one used when none is given.
        default_perturbations: Perturbation texts used when a deployment names none.
        default_design: The :attr:`Design.label` ``simulate`` runs when no controller is given.
        default_properties: The PCTL requirements of a design study whose scenario names none
            (``failure_names[k]`` guarded by ``default_properties[k - 1]``).

    Optional: ``default_lookahead_s`` (how far ahead a deployment predicts; else
    :data:`~save_odd.domain.defaults.DEFAULT_LOOKAHEAD_S`), ``default_selection`` (how a
    deployment judges candidates; else :data:`~save_odd.domain.deploy.DEPLOY_SELECTION`), a
    scenario class's ``max_steps`` (:func:`~save_odd.domain.defaults.step_limit`),
    ``portfolio`` (the design labels ``--designs auto`` studies, spanning the design space;
    else sampled designs) and
    ``stress_worlds`` (held-out perturbation worlds the study also simulates every design in:
    :func:`~save_odd.domain.defaults.portfolio`, :func:`~save_odd.domain.defaults.stress_worlds`)
    and ``agent`` (what one system is called in reports, ``ship`` or ``vehicle``:
    :func:`~save_odd.domain.defaults.agent_noun`).
    """

    name: str
    failure_names: tuple[str, ...]
    observations: tuple[str, ...]
    actions: tuple[str, ...]
    mitigations: tuple[str, ...]
    default_mitigation: str
    default_perturbations: tuple[str, ...]
    default_design: str
    default_properties: tuple[str, ...]

    def read_scenario(self, path: Path) -> DomainScenario:
        """The scenario file (one line naming the file, line and field when it is wrong)."""
        ...

    def parse_design(self, text: str) -> Design:
        """A design from its :attr:`Design.label`."""
        ...

    def sample_designs(self, n: int, rng: np.random.Generator) -> list[Design]:
        """``n`` designs drawn from the domain's design space (the design study's sample)."""
        ...

    def parse_perturbation(self, text: str) -> Perturbation:
        """A perturbation from its :meth:`Perturbation.spec`."""
        ...

    def simulator(
        self,
        scenario: DomainScenario,
        design: Design,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> Simulator:
        """A vectorised simulator of ``episodes`` episodes (None: the scenario's perturbations)."""
        ...

    def simulate_traces(
        self,
        scenario: DomainScenario,
        design: Design,
        *,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> Any:
        """A trace table (pandas): ``episode``, ``step``, :attr:`observations`, ``failure``.

        ``progress`` is called with the episode-steps simulated so far. Usually
        :func:`~save_odd.domain.traces.record_traces` on :meth:`simulator`.
        """
        ...

    def fleet(
        self,
        scenario: DomainScenario,
        designs: Mapping[str, Design],
        initial: str,
        *,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation],
        mitigation: str,
        odd: ODD,
        lookahead_s: float,
    ) -> ManagedFleet:
        """The managed fleet of a deployment arm, running ``designs[initial]`` at first.

        Usually a :class:`~save_odd.domain.fleet.ManagedSimulatorFleet` with the domain's
        ``predicted_situations``.
        """
        ...

    def world_perturbations(
        self, scenario: DomainScenario, world: Mapping[str, float]
    ) -> tuple[Perturbation, ...]:
        """Perturbations, all from t = 0, that set the scenario's simulator to ``world``.

        ``world`` holds the world's summary statistics: the means of FleetStep.world's
        quantities over what the Monitor saw, NaNs ignored; a quantity missing or NaN: no
        change for it. The scenario's own perturbations are not used; none comes back when
        the world looks like the scenario's own.
        """
        ...
