"""``DRIVING``: the automated-driving case study as a :class:`~save_odd.domain.Domain`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from save_odd.domain.defaults import DRIVING_LOOKAHEAD_S, DRIVING_PROPERTIES, DRIVING_SELECTION
from save_odd.domain.protocol import Design, Domain, DomainScenario, Perturbation
from save_odd.domain.simulated import SimulatedDomain
from save_odd.driving.controller import DrivingDesign, parse_design, sample_designs
from save_odd.driving.fleet import DEFAULT_MITIGATION, MITIGATIONS, DrivingFleet
from save_odd.driving.observe import OBSERVATIONS
from save_odd.driving.perturbations import DEFAULT_PERTURBATIONS, parse_perturbation
from save_odd.driving.portfolio import DRIVER_PORTFOLIO, STRESS_PERTURBATIONS
from save_odd.driving.scenario import DrivingScenario, read_scenario
from save_odd.driving.scene import ACTIONS
from save_odd.driving.simulator import FAILURE_NAMES, MAX_EPISODES, DrivingSim

__all__ = ["DEFAULT_PROPERTIES", "DRIVING", "DrivingDomain"]

DEFAULT_PROPERTIES: tuple[str, ...] = DRIVING_PROPERTIES
"""The requirements of a driving design study whose scenario names none
(:data:`~save_odd.domain.defaults.DRIVING_PROPERTIES`)."""


@dataclass
class DrivingDomain(SimulatedDomain):
    """highway-env's highway with an IDM/MOBIL ego (see ``docs/driving.md``).

    Not frozen: :class:`~save_odd.domain.Domain` declares its attributes as plain (settable)
    members, which a frozen dataclass does not satisfy for mypy.

    Attributes:
        name: ``driving`` (a scenario file's ``domain:``).
        failure_names: ``("", "f1", "f2")``: f1 time headway below the threshold, f2 collision.
        observations: The trace's observation columns.
        actions: What a step can tell the ego (0: the controller alone).
        mitigations: What ``deploy --mitigation`` accepts.
        default_mitigation: ``larger-gap``.
        default_perturbations: More, faster and aggressive traffic from 10 s on (deployment.yaml).
        default_design: highway-env's own IDM/MOBIL parameters (time gap 1.5 s, ...).
        default_properties: f1 and f2 within ten steps, the example scenario's requirements.
        default_lookahead_s: How far ahead a deployment predicts (3 s at constant velocities).
        default_selection: ``robust`` (:data:`~save_odd.domain.defaults.DRIVING_SELECTION`: the
            twin is too slow on highway-env).
    """

    name: str = "driving"
    failure_names: tuple[str, ...] = FAILURE_NAMES
    observations: tuple[str, ...] = OBSERVATIONS
    actions: tuple[str, ...] = ACTIONS
    mitigations: tuple[str, ...] = MITIGATIONS
    default_mitigation: str = DEFAULT_MITIGATION
    default_perturbations: tuple[str, ...] = DEFAULT_PERTURBATIONS
    default_design: str = DrivingDesign().label
    default_properties: tuple[str, ...] = DEFAULT_PROPERTIES
    default_lookahead_s: float = DRIVING_LOOKAHEAD_S
    default_selection: str = DRIVING_SELECTION
    portfolio: tuple[str, ...] = DRIVER_PORTFOLIO
    stress_worlds: tuple[tuple[str, ...], ...] = STRESS_PERTURBATIONS
    agent: str = "vehicle"
    trace_batch = 64
    max_episodes = MAX_EPISODES
    fleet_class = DrivingFleet
    simulation = DrivingSim
    scenario_class = DrivingScenario

    def read_scenario(self, path: Path) -> DrivingScenario:
        """The driving scenario file (one line naming file, line and field when wrong)."""
        return read_scenario(path)

    def parse_design(self, text: str) -> Design:
        """A design from its label ``GAP,DECEL,ACCEL,SPEED,POLITENESS,GAIN``."""
        return parse_design(text)

    def sample_designs(self, n: int, rng: np.random.Generator) -> list[Design]:
        """``n`` designs drawn uniformly from the design space."""
        return list(sample_designs(n, rng))

    parse_perturbation = staticmethod(parse_perturbation)

    def world_perturbations(
        self, scenario: DomainScenario, world: Mapping[str, float]
    ) -> tuple[Perturbation, ...]:
        """``faster``, ``traffic`` and ``aggressive`` from t = 0 reproducing ``world`` (the twin).

        ``world`` holds means of :data:`~save_odd.driving.world.WORLD_QUANTITIES`; see
        :func:`save_odd.driving.twin.world_perturbations` for the estimators.
        """
        from save_odd.driving.twin import world_perturbations

        return world_perturbations(self.own_scenario(scenario), world)


DRIVING: Domain = DrivingDomain()
"""The driving domain (entry point ``save_odd.driving.domain:DRIVING``)."""
