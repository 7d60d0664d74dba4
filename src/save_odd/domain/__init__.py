"""What runs on any case study: the domain interface (:mod:`save_odd.domain.protocol`).

Sits above :mod:`save_odd.runtime` and below the domains (``maritime``, ``driving``), which
implement it; the library below imports no domain.
"""

from __future__ import annotations

from save_odd.domain.protocol import (
    Design,
    Domain,
    DomainScenario,
    FleetStep,
    ManagedFleet,
    Perturbation,
    Simulator,
)

__all__ = [
    "Design",
    "Domain",
    "DomainScenario",
    "FleetStep",
    "ManagedFleet",
    "Perturbation",
    "Simulator",
]
