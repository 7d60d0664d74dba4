"""What runs on any case study: the domain interface (:mod:`save_odd.domain.protocol`).

Sits above :mod:`save_odd.runtime` and below the domains (``maritime``, ``driving``), which
implement it; the library below imports no domain. The design study
(:mod:`save_odd.domain.study`), the deployment (:mod:`save_odd.domain.deploy`, with its
timeline) and the registry (:mod:`save_odd.domain.registry`) are written against it only.
"""

from __future__ import annotations

from save_odd.domain.protocol import *  # noqa: F403 (the interface, as its __all__ names it)
from save_odd.domain.protocol import __all__ as _INTERFACE
from save_odd.domain.registry import get_domain, read_domain_scenario, scenario_domain

__all__ = [*_INTERFACE, "get_domain", "read_domain_scenario", "scenario_domain"]
