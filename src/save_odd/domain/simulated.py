"""An optional base for a domain: the trace table and the managed fleet from its simulator.

A domain that subclasses :class:`SimulatedDomain` writes its vocabulary, its readers and
``simulator``; :meth:`~SimulatedDomain.simulate_traces` is then the generic recorder
(:func:`~save_odd.domain.traces.record_traces`) and :meth:`~SimulatedDomain.fleet` its
:attr:`~SimulatedDomain.fleet_class` (a :class:`~save_odd.domain.fleet.ManagedSimulatorFleet`
with the domain's prediction) over :meth:`~SimulatedDomain.fleet_simulator`. Either may be
overridden by a faster path; the :class:`~save_odd.domain.protocol.Domain` protocol itself
asks for neither base.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

from save_odd.domain.defaults import MAX_EPISODES
from save_odd.domain.fleet import ManagedSimulatorFleet
from save_odd.domain.protocol import Design, DomainScenario, Perturbation
from save_odd.domain.traces import record_traces
from save_odd.errors import ScenarioError

if TYPE_CHECKING:
    import pandas as pd

    from save_odd.odd import ODD

__all__ = ["SimulatedDomain"]


class SimulatedDomain:
    """The generic ``simulate_traces`` and ``fleet`` of a domain with a simulator.

    Attributes:
        trace_batch: Episodes one simulator steps together while recording traces.
        max_episodes: The most episodes one trace table simulates.
        fleet_class: The domain's managed fleet.
    """

    trace_batch: ClassVar[int] = 256
    max_episodes: ClassVar[int] = MAX_EPISODES
    fleet_class: ClassVar[type[ManagedSimulatorFleet]] = ManagedSimulatorFleet

    simulator: Callable[..., Any]
    """The domain's vectorised simulator (:meth:`~save_odd.domain.protocol.Domain.simulator`)."""

    def simulate_traces(
        self,
        scenario: DomainScenario,
        design: Design,
        *,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
        progress: Callable[[int], None] | None = None,
        batch: int | None = None,
        steps: int | None = None,
    ) -> pd.DataFrame:
        """The trace table (:func:`~save_odd.domain.traces.record_traces` on :meth:`simulator`).

        ``batch`` defaults to :attr:`trace_batch`, ``steps`` to the scenario's horizon.
        """
        return record_traces(
            self,  # type: ignore[arg-type]  # a Domain once the subclass has its vocabulary
            scenario,
            design,
            episodes=episodes,
            seed=seed,
            perturbations=perturbations,
            progress=progress,
            batch=self.trace_batch if batch is None else batch,
            steps=steps,
            max_episodes=self.max_episodes,
        )

    def fleet_simulator(
        self,
        scenario: DomainScenario,
        design: Design,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None,
    ) -> Any:
        """The simulator a fleet steps (:meth:`simulator`, unless the fleet wants more)."""
        return self.simulator(scenario, design, episodes, seed, perturbations)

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
