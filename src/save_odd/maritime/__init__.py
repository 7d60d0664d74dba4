"""Maritime case study: a vectorised COLREGs traffic simulator for an autonomous surface ship.

Names load with their module on first use, so the command line reads a perturbation or a
scenario without loading the simulator, pandas or matplotlib.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from save_odd.lazy import lazy_exports

if TYPE_CHECKING:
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
    from save_odd.maritime.domain import MARITIME, MaritimeDomain
    from save_odd.maritime.geometry import FAILURE_NAMES, StepResult
    from save_odd.maritime.perturbations import Perturbation, parse_perturbation
    from save_odd.maritime.pictures import animate_episode, plot_trajectories, record_episode
    from save_odd.maritime.scenario import Scenario, load_scenario_string, read_scenario
    from save_odd.maritime.simulator import MaritimeSim, Recording, SimResult
    from save_odd.maritime.traces import TRACE_COLUMNS, simulate_traces, to_frame, write_traces

__all__ = [
    "FAILURE_NAMES",
    "KIND_NAMES",
    "MARITIME",
    "PAPER_PROPERTIES",
    "ROLE_NAMES",
    "TRACE_COLUMNS",
    "ControllerDesign",
    "DesignOutcome",
    "DesignReport",
    "Encounter",
    "MaritimeDomain",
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

_LAZY = {
    "KIND_NAMES": "save_odd.maritime.colregs",
    "ROLE_NAMES": "save_odd.maritime.colregs",
    "Encounter": "save_odd.maritime.colregs",
    "classify_encounter": "save_odd.maritime.colregs",
    "classify_encounters": "save_odd.maritime.colregs",
    "encounter_codes": "save_odd.maritime.colregs",
    "project_latlon": "save_odd.maritime.colregs",
    "velocity_from_course": "save_odd.maritime.colregs",
    "ControllerDesign": "save_odd.maritime.controller",
    "parse_controller": "save_odd.maritime.controller",
    "sample_designs": "save_odd.maritime.controller",
    "cpa": "save_odd.maritime.cpa",
    "time_to_collision": "save_odd.maritime.cpa",
    "PAPER_PROPERTIES": "save_odd.maritime.designs",
    "DesignOutcome": "save_odd.maritime.designs",
    "DesignReport": "save_odd.maritime.designs",
    "evaluate_design": "save_odd.maritime.designs",
    "run_designs": "save_odd.maritime.designs",
    "write_report": "save_odd.maritime.designs",
    "MARITIME": "save_odd.maritime.domain",
    "MaritimeDomain": "save_odd.maritime.domain",
    "FAILURE_NAMES": "save_odd.maritime.geometry",
    "StepResult": "save_odd.maritime.geometry",
    "Perturbation": "save_odd.maritime.perturbations",
    "parse_perturbation": "save_odd.maritime.perturbations",
    "animate_episode": "save_odd.maritime.pictures",
    "plot_trajectories": "save_odd.maritime.pictures",
    "record_episode": "save_odd.maritime.pictures",
    "Scenario": "save_odd.maritime.scenario",
    "load_scenario_string": "save_odd.maritime.scenario",
    "read_scenario": "save_odd.maritime.scenario",
    "MaritimeSim": "save_odd.maritime.simulator",
    "Recording": "save_odd.maritime.simulator",
    "SimResult": "save_odd.maritime.simulator",
    "TRACE_COLUMNS": "save_odd.maritime.traces",
    "simulate_traces": "save_odd.maritime.traces",
    "to_frame": "save_odd.maritime.traces",
    "write_traces": "save_odd.maritime.traces",
}
"""Public name -> the module that defines it (the simulator, pandas and matplotlib load on use)."""

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals(), __all__)
del lazy_exports  # the loader is no name of this package
