"""The driving portfolio and stress worlds that ``--designs auto`` studies (the domain's own).

Apart from :mod:`save_odd.driving.controller` so that the choice of designs reads as one table.
"""

from __future__ import annotations

__all__ = ["DRIVER_PORTFOLIO", "STRESS_PERTURBATIONS"]

DRIVER_PORTFOLIO: tuple[str, ...] = (
    "1.5,5,2,28,0,0.2",
    "1,5,2,30,0,0.1",
    "1.5,6,2,26,0,0.2",
    "2,3,1.5,24,0.5,0.3",
    "2,6,1.5,24,0.5,0.3",
    "2,6,1,22,1,0.6",
    "2.5,6,1.5,24,0.5,0.4",
    "1.8,6,1.5,26,0.3,0.6",
)
"""A portfolio spanning the driver's design space (labels ``GAP,DECEL,ACCEL,SPEED,POLITENESS,
GAIN`` of :class:`~save_odd.driving.controller.DrivingDesign`), from efficient to cautious:
highway-env's IDM/MOBIL, a fast short-gap driver, the IDM with the hardest braking, long-gap
designs with soft and with hard braking, a slow, polite one that rarely changes lanes, the
longest gap, and a lane-keeping one: what a driver would vary against denser, faster, more
aggressive traffic (time gap, braking, speed, lane changes; see docs/driving.md)."""

STRESS_PERTURBATIONS: tuple[tuple[str, ...], ...] = (
    ("traffic:4@0",),
    ("aggressive:0.25@0",),
    ("faster:1.35@0", "traffic:3@0"),
)
"""Held-out stress worlds of the design study (never a deployment drift of the protocol: no
``traffic:6``, no ``faster:1.2``, no ``aggressive:0.5``), so that rows of dense, fast and
aggressive traffic have design-time data: the driving domain's ``stress_worlds``."""
