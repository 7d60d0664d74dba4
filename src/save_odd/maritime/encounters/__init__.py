"""Standard encounter sets as trials, run with the MASS in own ship's slot.

colav-simulator scenarios (Imazu's 22 problems) and DNV traffic situations, read by content.
"""

from __future__ import annotations

from save_odd.maritime.encounters.case import EncounterCase, GeoOrigin, ShipPlan
from save_odd.maritime.encounters.colav import COLAV_FORMAT, read_colav, write_colav
from save_odd.maritime.encounters.dnv import DNV_FORMAT, read_dnv, situation_output
from save_odd.maritime.encounters.files import encounter_files, read_encounter
from save_odd.maritime.encounters.run import CaseRun, run_case

__all__ = [
    "COLAV_FORMAT",
    "DNV_FORMAT",
    "CaseRun",
    "EncounterCase",
    "GeoOrigin",
    "ShipPlan",
    "encounter_files",
    "read_colav",
    "read_dnv",
    "read_encounter",
    "run_case",
    "situation_output",
    "write_colav",
]
