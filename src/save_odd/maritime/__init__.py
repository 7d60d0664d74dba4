"""Maritime case study: a vectorised COLREGs traffic simulator for an autonomous surface ship."""

from __future__ import annotations

from save_odd.maritime.colregs import (
    KIND_NAMES,
    ROLE_NAMES,
    Encounter,
    classify_encounter,
    classify_encounters,
    encounter_codes,
    project_latlon,
    velocity_from_course,
)
from save_odd.maritime.controller import ControllerDesign, parse_controller, sample_designs
from save_odd.maritime.cpa import cpa, time_to_collision
from save_odd.maritime.designs import (
    PAPER_PROPERTIES,
    DesignOutcome,
    DesignReport,
    evaluate_design,
    run_designs,
    write_report,
)
from save_odd.maritime.geometry import FAILURE_NAMES, StepResult
from save_odd.maritime.perturbations import Perturbation, parse_perturbation
from save_odd.maritime.pictures import animate_episode, plot_trajectories, record_episode
from save_odd.maritime.scenario import Scenario, load_scenario_string, read_scenario
from save_odd.maritime.simulator import MaritimeSim, Recording, SimResult
from save_odd.maritime.traces import TRACE_COLUMNS, simulate_traces, to_frame, write_traces

__all__ = [
    "FAILURE_NAMES",
    "KIND_NAMES",
    "PAPER_PROPERTIES",
    "ROLE_NAMES",
    "TRACE_COLUMNS",
    "ControllerDesign",
    "DesignOutcome",
    "DesignReport",
    "Encounter",
    "MaritimeSim",
    "Perturbation",
    "Recording",
    "Scenario",
    "SimResult",
    "StepResult",
    "animate_episode",
    "classify_encounter",
    "classify_encounters",
    "cpa",
    "encounter_codes",
    "evaluate_design",
    "load_scenario_string",
    "parse_controller",
    "parse_perturbation",
    "plot_trajectories",
    "project_latlon",
    "read_scenario",
    "record_episode",
    "run_designs",
    "sample_designs",
    "simulate_traces",
    "time_to_collision",
    "to_frame",
    "velocity_from_course",
    "write_report",
    "write_traces",
]
