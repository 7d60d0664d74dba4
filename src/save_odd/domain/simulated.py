"""An optional base for a domain: its simulator, trace table and managed fleet, written once.

A domain that subclasses :class:`SimulatedDomain` writes its vocabulary and its readers, and
names its own simulator class (:attr:`~SimulatedDomain.simulation`) with the scenario class it
simulates; :meth:`~SimulatedDomain.simulator` is then that class on the arguments narrowed to
the domain (seen through :attr:`~SimulatedDomain.simulator_view` where the domain's own
simulator is not the interface's), :meth:`~SimulatedDomain.simulate_traces` the generic
recorder (:func:`~save_odd.domain.traces.record_traces`) and :meth:`~SimulatedDomain.fleet` its
:attr:`~SimulatedDomain.fleet_class` (a :class:`~save_odd.domain.fleet.ManagedSimulatorFleet`
with the domain's prediction) over :meth:`~SimulatedDomain.fleet_simulator`. A domain may
write ``simulator`` itself instead of naming a class, and override either of the others with a
faster path; the :class:`~save_odd.domain.protocol.Domain` protocol itself asks for no base.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar

from save_odd.domain.defaults import MAX_EPISODES
from save_odd.domain.fleet import ManagedSimulatorFleet
from save_odd.domain.protocol import Design, DomainScenario, Perturbation
from save_odd.domain.traces import TRACE_BATCH, record_traces
from save_odd.errors import ScenarioError

if TYPE_CHECKING:
    from save_odd.odd import ODD

__all__ = ["EpisodeBatch", "SimulatedDomain"]

S = TypeVar("S", bound=DomainScenario)


class EpisodeBatch(Generic[S]):
    """What a domain's simulator says of itself: ``n_episodes`` episodes of ``scenario``.

    The :class:`~save_odd.domain.protocol.Simulator` protocol's size and step, for a simulator
    of one scenario: its episodes, and the scenario's time step as its own.

    Args:
        scenario: The scenario simulated.
        n_episodes: Episodes stepped together.
    """

    def __init__(self, scenario: S, n_episodes: int) -> None:
        self.scenario = scenario
        self._n = int(n_episodes)

    @property
    def n_episodes(self) -> int:
        """Episodes stepped together."""
        return self._n

    @property
    def dt(self) -> float:
        """Seconds per step (the scenario's time step)."""
        return float(self.scenario.time_step_s)


class SimulatedDomain:
    """The generic ``simulator``, ``simulate_traces`` and ``fleet`` of a domain with a simulator.

    Attributes:
        name: The domain's name (its scenario file's ``domain:``; for messages).
        trace_batch: Episodes one simulator steps together while recording traces.
        max_episodes: The most episodes one trace table simulates.
        fleet_class: The domain's managed fleet.
        simulation: The domain's own simulator class, called ``(scenario, design, episodes,
            seed, perturbations=...)`` with the arguments narrowed to the domain (None: the
            domain writes :meth:`simulator` itself).
        simulator_view: The class that wraps an instance of :attr:`simulation` as the
            interface's :class:`~save_odd.domain.protocol.Simulator` (None: it is one already).
        scenario_class: The scenarios :attr:`simulation` takes (:meth:`own_scenario`).
    """

    name: str
    trace_batch: ClassVar[int] = TRACE_BATCH
    max_episodes: ClassVar[int] = MAX_EPISODES
    fleet_class: ClassVar[type[ManagedSimulatorFleet]] = ManagedSimulatorFleet
    simulation: ClassVar[type[Any] | None] = None
    simulator_view: ClassVar[type[Any] | None] = None
    scenario_class: ClassVar[type[Any]] = object
    replays: ClassVar[tuple[tuple[type[Any], type[Any]], ...]] = ()
    """(scenario class, simulator class) pairs for scenarios the domain replays from scripted
    cases (an encounter set) instead of simulating: such a simulator is the interface's
    ``Simulator`` itself, called ``(scenario, design, episodes, seed, perturbations)`` with the
    design narrowed (:meth:`own_design`), and no deployment runs on it."""

    def own_scenario(self, scenario: DomainScenario) -> Any:
        """``scenario`` as one of the domain's (one line when it belongs to another domain)."""
        if not isinstance(scenario, self.scenario_class):
            raise ScenarioError(f"scenario {scenario.name!r} is not a {self.name} scenario")
        return scenario

    def _replay(self, scenario: DomainScenario) -> type[Any] | None:
        """The simulator class :attr:`replays` names for ``scenario`` (None: it is simulated)."""
        return next((sim for kind, sim in self.replays if isinstance(scenario, kind)), None)

    def own_design(self, design: Design) -> Any:
        """``design`` as :attr:`simulation` takes it (as given, unless the domain narrows it)."""
        return design

    def own_perturbations(self, perturbations: Sequence[Perturbation] | None) -> Any:
        """``perturbations`` as :attr:`simulation` takes them (as given, unless narrowed)."""
        return perturbations

    def simulator(
        self,
        scenario: DomainScenario,
        design: Design,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> Any:
        """A vectorised simulator of ``episodes`` episodes (None: the scenario's perturbations).

        The domain's :attr:`simulation` (:meth:`fleet_simulator`), through its
        :attr:`simulator_view` if it has one; for a scenario :attr:`replays` names, its player.
        """
        player = self._replay(scenario)
        if player is not None:
            return player(scenario, self.own_design(design), episodes, seed, perturbations)
        if self.simulation is None:
            raise NotImplementedError(f"domain {self.name!r} names no simulation class")
        sim = self.fleet_simulator(scenario, design, episodes, seed, perturbations)
        return sim if self.simulator_view is None else self.simulator_view(sim)

    simulate_traces = record_traces
    """The trace table: :func:`~save_odd.domain.traces.record_traces` on this domain, in batches
    of :attr:`trace_batch` and at most :attr:`max_episodes` episodes."""

    def fleet_simulator(
        self,
        scenario: DomainScenario,
        design: Design,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None,
    ) -> Any:
        """The simulator a fleet steps: the domain's :attr:`simulation` (else :meth:`simulator`).

        The arguments are narrowed to the domain by :meth:`own_scenario`, :meth:`own_design` and
        :meth:`own_perturbations`.
        """
        if self._replay(scenario) is not None:
            raise ScenarioError(
                f"scenario {scenario.name!r} replays scripted cases: it runs in design, "
                "simulate and trial, not in a deployment"
            )
        if self.simulation is None:
            return self.simulator(scenario, design, episodes, seed, perturbations)
        return self.simulation(
            self.own_scenario(scenario),
            self.own_design(design),
            episodes,
            seed,
            perturbations=self.own_perturbations(perturbations),
        )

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
    ) -> ManagedSimulatorFleet:
        """The managed fleet of a deployment arm, running ``designs[initial]`` at first."""
        if initial not in designs:
            raise ScenarioError(f"initial controller {initial!r} is not among the designs")
        sim = self.fleet_simulator(scenario, designs[initial], episodes, seed, perturbations)
        return self.fleet_class(
            sim, designs, initial, mitigation=mitigation, odd=odd, lookahead_s=lookahead_s
        )
