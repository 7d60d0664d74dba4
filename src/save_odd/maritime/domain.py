"""The maritime case study behind the domain interface (:data:`MARITIME`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.defaults import MARITIME_LOOKAHEAD_S, PAPER_PROPERTIES
from save_odd.domain.protocol import Design, DomainScenario, FleetStep, Perturbation
from save_odd.domain.simulated import SimulatedDomain
from save_odd.errors import ScenarioError
from save_odd.io.yaml_lines import read_located_yaml
from save_odd.maritime.controller import ControllerDesign, parse_controller, sample_designs
from save_odd.maritime.deploy import DEFAULT_MITIGATION, DEPLOY_MITIGATIONS, FleetSystem
from save_odd.maritime.encounters.study import EncounterScenario, EncounterSimulator
from save_odd.maritime.geometry import FAILURE_NAMES
from save_odd.maritime.manoeuvres import MANOEUVRES
from save_odd.maritime.perturbations import DEFAULT_PERTURBATIONS, parse_perturbation
from save_odd.maritime.perturbations import Perturbation as MaritimePerturbation
from save_odd.maritime.portfolio import SEAMAN_PORTFOLIO, STRESS_PERTURBATIONS
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MAX_EPISODES, MaritimeSim
from save_odd.maritime.steps import MaritimeStep, fleet_step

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


def as_scenario(scenario: DomainScenario) -> Scenario:
    """``scenario`` as a maritime one (one line when it belongs to another domain)."""
    own: Scenario = MARITIME.own_scenario(scenario)
    return own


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

    @property
    def progress_m(self) -> NDArray[np.float64]:
        """Metres each episode's MASS has come closer to its goal so far."""
        return np.asarray(self.sim.progress_m, dtype=np.float64)

    def reset(self, *, seed: int | None = None) -> FleetStep:
        """Start every episode (seeded: the same seed gives the same episodes)."""
        return fleet_step(self.sim.reset(seed=seed))

    def step(self, action: NDArray[np.int8] | None = None) -> FleetStep:
        """Observe, then advance every episode by one step (see ``MaritimeSim.step``)."""
        return fleet_step(self.sim.step(manoeuvre=action))

    def set_controller(self, design: Design) -> None:
        """Every MASS's controller from the next step on."""
        self.sim.set_controller(as_controller(design))


class MaritimeDomain(SimulatedDomain):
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
    default_lookahead_s: float = MARITIME_LOOKAHEAD_S
    portfolio: tuple[str, ...] = SEAMAN_PORTFOLIO
    stress_worlds: tuple[tuple[str, ...], ...] = STRESS_PERTURBATIONS
    agent: str = "ship"
    trace_batch = 256
    max_episodes = MAX_EPISODES
    fleet_class = FleetSystem
    simulation = MaritimeSim
    simulator_view = MaritimeSimulator
    scenario_class = Scenario
    replays = ((EncounterScenario, EncounterSimulator),)

    def __reduce__(self) -> str:
        """Pickled by name: the one :data:`MARITIME` of the process that loads it."""
        return "MARITIME"

    def read_scenario(self, path: Path) -> DomainScenario:
        """The maritime scenario file (one line naming the file, line and field when wrong).

        A file with ``encounters:`` is an encounter set
        (:class:`~save_odd.maritime.encounters.study.EncounterScenario`), any other one random
        traffic (:class:`~save_odd.maritime.scenario.Scenario`).
        """
        located = read_located_yaml(path, what="scenario file", error=ScenarioError)
        if isinstance(located.data, dict) and "encounters" in located.data:
            return EncounterScenario.from_located(located)
        return Scenario.from_located(located)

    def parse_design(self, text: str) -> Design:
        """A controller from ``WA,WB,WG`` or ``WA,WB,WG,crash``."""
        return parse_controller(text)

    def sample_designs(self, n: int, rng: np.random.Generator) -> list[Design]:
        """``n`` controllers, weights uniform in [0, 3], without crash stop (the paper's)."""
        return list(sample_designs(n, rng=rng, crash_stop=False))

    parse_perturbation = staticmethod(parse_perturbation)

    def own_design(self, design: Design) -> ControllerDesign:
        """``design`` as a MASS controller (:func:`as_controller`)."""
        return as_controller(design)

    def own_perturbations(
        self, perturbations: Sequence[Perturbation] | None
    ) -> list[MaritimePerturbation] | None:
        """The maritime perturbations among ``perturbations`` (:func:`as_perturbations`)."""
        return as_perturbations(perturbations)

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
