"""The maritime observation of one step as the domain interface's fleet step."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.protocol import FleetStep
from save_odd.maritime.geometry import StepResult, odd_columns
from save_odd.maritime.world import giveway_ok

__all__ = ["MaritimeStep", "fleet_step"]


@dataclass(frozen=True)
class MaritimeStep(FleetStep):
    """The interface's fleet step that reads like a :class:`~save_odd.maritime.geometry.StepResult`.

    ``count_a``, ``count_b`` and ``ttc_s`` are its ``values``; ``min_gap_m`` is the smallest
    hull-to-hull separation (what ``MaritimeSim.step`` returns besides).
    """

    min_gap_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def count_a(self) -> NDArray[Any]:
        """Type A vessels perceived, per episode."""
        return self.values["count_a"]

    @property
    def count_b(self) -> NDArray[Any]:
        """Type B vessels perceived, per episode."""
        return self.values["count_b"]

    @property
    def ttc_s(self) -> NDArray[Any]:
        """Smallest time to collision, per episode (s)."""
        return self.values["ttc_s"]


def fleet_step(obs: StepResult) -> MaritimeStep:
    """A :class:`~save_odd.maritime.geometry.StepResult` as the interface's fleet step."""
    values = odd_columns(obs, giveway_ok(obs.world, int(obs.ttc_s.shape[0])))
    return MaritimeStep(
        step=int(obs.step),
        values=values,
        failure=obs.failure,
        world=obs.world,
        min_gap_m=obs.min_gap_m,
    )
