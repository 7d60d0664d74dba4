"""The maritime portfolio and stress worlds that ``--designs auto`` studies (the domain's own).

Apart from :mod:`save_odd.maritime.designs` so that the domain can name them without importing
the study (which imports the domain).
"""

from __future__ import annotations

__all__ = ["SEAMAN_PORTFOLIO", "STRESS_PERTURBATIONS"]

SEAMAN_PORTFOLIO: tuple[str, ...] = (
    "1.911,0.8094,0.1229",
    "0.5,0.5,2",
    "1,1,1",
    "3,3,0.1",
    "3,3,0.1,crash",
    "1.911,0.8094,0.1229,speed=0.6",
    "2,2,0.5,speed=0.7,look=120",
    "1.911,0.8094,0.1229,cpa=300,early=120",
    "1,1,1,speed=0.8,cpa=300,early=120",
    "3,3,0.1,cpa=500,early=300,bold=45",
    "3,3,0.1,crash,speed=0.6,cpa=500,early=300,bold=45",
    "1.911,0.8094,0.1229,crash",
    "3,3,0.1229,crash",
    "2.5,1.5,0.2,crash",
    "3,3,0.5,crash",
)
"""A portfolio spanning the seaman's design space (labels of
:class:`~save_odd.maritime.controller.ControllerDesign`), from efficient to cautious: the
campaigns' earlier design-time controller, a goal-seeker, the default, the most repulsive
weights with and without crash stop, slower and further-looking designs, evasive designs
(COLREGs evasion with passing distances 300-500 m, early and bold alterations), a slow,
evasive, crash-stop one, the earlier design-time weights with crash stop, and three crash-stop
weight triples a screen in the stress worlds put on its front (``benchmarks/portfolio_screen.py``,
docs/campaigns.md Protocol R6; appended, so that the others keep their ``design_NN`` numbers):
the maritime domain's ``portfolio``, the designs ``--designs auto`` studies (docs/maritime.md)."""

STRESS_PERTURBATIONS: tuple[tuple[str, ...], ...] = (
    ("speedup:1.5@0",),
    ("crowd:4@0",),
    ("speedup:3@0", "crowd:3@0"),
)
"""Held-out stress worlds for the design study (never a deployment drift of the protocol:
no ``speedup:2``, no ``crowd:6``, no ``reckless``), so that rows of dense, fast traffic have
design-time data: the maritime domain's ``stress_worlds``."""
