"""The automated-driving case study on highway-env, behind the domain interface.

highway-env and gymnasium (``pip install 'save-odd[driving]'``) are imported only when a
simulation runs; see ``docs/driving.md``.
"""

from __future__ import annotations

from save_odd.driving.controller import DrivingDesign, parse_design, sample_designs
from save_odd.driving.domain import DRIVING, DrivingDomain
from save_odd.driving.perturbations import DrivingPerturbation, parse_perturbation
from save_odd.driving.scenario import DrivingScenario, read_scenario

__all__ = [
    "DRIVING",
    "DrivingDesign",
    "DrivingDomain",
    "DrivingPerturbation",
    "DrivingScenario",
    "parse_design",
    "parse_perturbation",
    "read_scenario",
    "sample_designs",
]
