"""What a simulation run returns: its observations and the recorded positions of a few episodes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Recording", "SimResult"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Recording:
    """Positions of a few recorded episodes, for pictures. Axes: step, episode, slot."""

    episodes: tuple[int, ...]
    kind: NDArray[np.int8]
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    length: FloatArray
    active: BoolArray
    encounter: NDArray[np.int8]
    goal: FloatArray
    failure: NDArray[np.int8]


@dataclass(frozen=True)
class SimResult:
    """Observations of a run: arrays of shape (steps, episodes).

    ``closing_kn`` and ``giveway_ok`` are the drift-aware ODD's observations (None: a result
    made without them; the trace table then has closing speed 0 and give-way kept).
    """

    dt: float
    count_a: NDArray[np.int16]
    count_b: NDArray[np.int16]
    ttc_s: FloatArray
    min_gap_m: FloatArray
    failure: NDArray[np.int8]
    vessel_steps: int
    recording: Recording | None = None
    closing_kn: FloatArray | None = None
    giveway_ok: FloatArray | None = None

    @property
    def n_steps(self) -> int:
        """Steps simulated."""
        return int(self.failure.shape[0])

    @property
    def n_episodes(self) -> int:
        """Parallel episodes."""
        return int(self.failure.shape[1])
