"""The maritime case study behind the domain interface (:data:`MARITIME`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.protocol import Design, DomainScenario, FleetStep, Perturbation
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.deploy import DEFAULT_MITIGATION, DEPLOY_MITIGATIONS, FleetSystem
from save_odd.maritime.designs import PAPER_PROPERTIES
from save_odd.maritime.geometry import FAILURE_NAMES, StepResult, odd_columns
from save_odd.maritime.manoeuvres import MANOEUVRES
from save_odd.maritime.perturbations import DEFAULT_PERTURBATIONS
from save_odd.maritime.perturbations import Perturbation as MaritimePerturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.world import giveway_ok

if TYPE_CHECKING:
    import pandas as pd  # type: ignore[import-untyped, unused-ignore]

    from save_odd.maritime.simulator import MaritimeSim
    from save_odd.odd import ODD

__all__ = [
    "MARITIME",
    "OBSERVATIONS",
    "MaritimeDomain",
    "MaritimeSimulator",
    "MaritimeStep",
    "as_controller",
    "as_perturbations",
    "as_scenario",
    "fleet_step",
]

OBSERVATIONS: tuple[str, ...] = ("count_a", "count_b", "ttc_s", "closing_kn", "giveway_ok")
"""What a maritime ODD classifies: type A and B vessels perceived, smallest TTC (s) (the
paper's), and the fastest closing speed (knots) and whether the give-way vessels in range
keep out (1) or not (0) (the drift-aware example ``odd-drift.yaml``)."""


@dataclass(frozen=True)
class MaritimeStep(FleetStep):
    """The interface's fleet step that reads like a :class:`~save_odd.maritime.geometry.StepResult`.

    ``count_a``, ``count_b`` and ``ttc_s`` are its ``values``; ``min_gap_m`` is the smallest
    hull-to-hull separation (what ``MaritimeSim.step`` returns besides).
    """

    min_gap_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def count_a(self) -> NDArray[Any]:
        """Type A vessels perceived, per episode."""
        return self.values["count_a"]

    @property
    def count_b(self) -> NDArray[Any]:
        """Type B vessels perceived, per episode."""
        return self.values["count_b"]

    @property
    def ttc_s(self) -> NDArray[Any]:
        """Smallest time to collision, per episode (s)."""
        return self.values["ttc_s"]


def fleet_step(obs: StepResult) -> MaritimeStep:
    """A :class:`~save_odd.maritime.geometry.StepResult` as the interface's fleet step."""
    values = odd_columns(obs, giveway_ok(obs.world, int(obs.ttc_s.shape[0])))
    return MaritimeStep(
        step=int(obs.step),
        values=values,
        failure=obs.failure,
        world=obs.world,
        min_gap_m=obs.min_gap_m,
    )


def as_scenario(scenario: DomainScenario) -> Scenario:
    """``scenario`` as a maritime one (one line when it belongs to another domain)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario {scenario.name!r} is not a maritime scenario")
    return scenario


def as_controller(design: Design) -> ControllerDesign:
    """``design`` as a MASS controller (one line when it belongs to another domain)."""
    if not isinstance(design, ControllerDesign):
        raise ScenarioError(f"design {design.label!r} is not a maritime controller design")
    return design


def as_perturbations(
    perturbations: Sequence[Perturbation] | None,
) -> list[MaritimePerturbation] | None:
    """The maritime perturbations among ``perturbations`` (None stays None)."""
    if perturbations is None:
        return None
    out = []
    for p in perturbations:
        if not isinstance(p, MaritimePerturbation):
            raise ScenarioError(f"perturbation {p.spec()!r} is not a maritime perturbation")
        out.append(p)
    return out


class MaritimeSimulator:
    """The interface's vectorised simulator over :class:`~save_odd.maritime.simulator.MaritimeSim`.

    ``step(action)`` takes one code of :data:`~save_odd.maritime.manoeuvres.MANOEUVRES` per
    episode (the domain's ``actions``; 0 or None: the controller alone).
    """

    def __init__(self, sim: MaritimeSim) -> None:
        self.sim = sim

    @property
    def n_episodes(self) -> int:
        """Episodes stepped together."""
        return int(self.sim.n_episodes)

    @property
    def dt(self) -> float:
        """Seconds per step."""
        return float(self.sim.dt)

    def reset(self, *, seed: int | None = None) -> FleetStep:
        """Start every episode (seeded: the same seed gives the same episodes)."""
        return fleet_step(self.sim.reset(seed=seed))

    def step(self, action: NDArray[np.int8] | None = None) -> FleetStep:
        """Observe, then advance every episode by one step (see ``MaritimeSim.step``)."""
        return fleet_step(self.sim.step(manoeuvre=action))

    def set_controller(self, design: Design) -> None:
        """Every MASS's controller from the next step on."""
        self.sim.set_controller(as_controller(design))


class MaritimeDomain:
    """The maritime case study: a MASS among crewed vessels under COLREGs.

    Its designs are potential-field controllers (``WA,WB,WG[,crash]``), its failures ``f1``
    (TTC below the reaction time) and ``f2`` (near collision), its mitigations those of
    :data:`~save_odd.maritime.deploy.DEPLOY_MITIGATIONS`.
    """

    name: str = "maritime"
    failure_names: tuple[str, ...] = FAILURE_NAMES
    observations: tuple[str, ...] = OBSERVATIONS
    actions: tuple[str, ...] = MANOEUVRES
    mitigations: tuple[str, ...] = DEPLOY_MITIGATIONS
    default_mitigation: str = DEFAULT_MITIGATION
    default_perturbations: tuple[str, ...] = DEFAULT_PERTURBATIONS
    default_design: str = "1,1,1"
    default_properties: tuple[str, ...] = PAPER_PROPERTIES

    def __reduce__(self) -> str:
        """Pickled by name: the one :data:`MARITIME` of the process that loads it."""
        return "MARITIME"

    def read_scenario(self, path: Path) -> DomainScenario:
        """The maritime scenario file (one line naming the file, line and field when wrong)."""
        from save_odd.maritime.scenario import read_scenario

        return read_scenario(path)

    def parse_design(self, text: str) -> Design:
        """A controller from ``WA,WB,WG`` or ``WA,WB,WG,crash``."""
        from save_odd.maritime.controller import parse_controller

        return parse_controller(text)

    def sample_designs(self, n: int, rng: np.random.Generator) -> list[Design]:
        """``n`` controllers, weights uniform in [0, 3], without crash stop (the paper's)."""
        from save_odd.maritime.controller import sample_designs

        return list(sample_designs(n, rng=rng, crash_stop=False))

    def parse_perturbation(self, text: str) -> Perturbation:
        """A perturbation from ``NAME:FACTOR@TIME``."""
        from save_odd.maritime.perturbations import parse_perturbation

        return parse_perturbation(text)

    def make_sim(
        self,
        scenario: DomainScenario,
        design: Design,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> MaritimeSim:
        """The maritime simulator itself (what :meth:`simulator` wraps)."""
        from save_odd.maritime.simulator import MaritimeSim

        return MaritimeSim(
            as_scenario(scenario),
            as_controller(design),
            episodes,
            seed,
            perturbations=as_perturbations(perturbations),
        )

    def simulator(
        self,
        scenario: DomainScenario,
        design: Design,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> MaritimeSimulator:
        """A vectorised simulator of ``episodes`` episodes (None: the scenario's perturbations)."""
        return MaritimeSimulator(self.make_sim(scenario, design, episodes, seed, perturbations))

    def simulate_traces(
        self,
        scenario: DomainScenario,
        design: Design,
        *,
        episodes: int,
        seed: int,
        perturbations: Sequence[Perturbation] | None = None,
        progress: Callable[[int], None] | None = None,
        batch: int = 256,
        steps: int | None = None,
    ) -> pd.DataFrame:
        """The trace table (:func:`~save_odd.maritime.traces.simulate_traces`)."""
        from save_odd.maritime.traces import simulate_traces

        return simulate_traces(
            as_scenario(scenario),
            as_controller(design),
            episodes=episodes,
            seed=seed,
            perturbations=as_perturbations(perturbations),
            batch=batch,
            steps=steps,
            progress=progress,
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
    ) -> FleetSystem:
        """The MASS of every episode (:class:`~save_odd.maritime.deploy.FleetSystem`)."""
        controllers = {name: as_controller(d) for name, d in designs.items()}
        sim = self.make_sim(scenario, controllers[initial], episodes, seed, perturbations)
        fleet = FleetSystem(sim, controllers, mitigation, odd=odd, lookahead_s=lookahead_s)
        fleet.controller = initial
        return fleet

    def world_perturbations(
        self, scenario: DomainScenario, world: Mapping[str, float]
    ) -> tuple[Perturbation, ...]:
        """``speedup``, ``crowd`` and ``reckless`` from t = 0 reproducing ``world`` (the twin).

        ``world`` holds means of :data:`~save_odd.maritime.world.WORLD_QUANTITIES`; see
        :func:`save_odd.maritime.twin.world_perturbations` for the estimators.
        """
        from save_odd.maritime.twin import world_perturbations

        return world_perturbations(as_scenario(scenario), world)


MARITIME = MaritimeDomain()
"""The maritime domain (registered as ``maritime``; a scenario without ``domain:`` is one)."""

if TYPE_CHECKING:  # mypy checks here that MARITIME is a Domain of the interface
    from save_odd.domain.protocol import Domain

    _INTERFACE: Domain = MARITIME
