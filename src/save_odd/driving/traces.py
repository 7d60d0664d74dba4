"""Driving simulation runs as trace tables (what ``AugmentedSCG.from_traces`` learns from)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from save_odd.domain.protocol import FleetStep
from save_odd.domain.traces import trace_frame
from save_odd.driving.observe import OBSERVATIONS
from save_odd.driving.simulator import FAILURE_NAMES

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["TRACE_COLUMNS", "to_frame"]

TRACE_COLUMNS: tuple[str, ...] = ("episode", "step", *OBSERVATIONS, "failure")
"""The columns of a driving trace table, in order."""


def to_frame(steps: Sequence[FleetStep], *, first_episode: int = 0) -> pd.DataFrame:
    """One row per episode and step; a failure ends a trace episode, the new scene starts another.

    Args:
        steps: The fleet steps of one run, in order (each with the same episodes; at least one).
        first_episode: The first episode id.

    Returns:
        A DataFrame with :data:`TRACE_COLUMNS`, sorted by episode then step.

    Examples:
        >>> import numpy as np
        >>> from save_odd.domain.protocol import FleetStep
        >>> v = {k: np.zeros(1) for k in OBSERVATIONS}
        >>> run = [FleetStep(t, v, np.array([f], np.int8)) for t, f in enumerate([0, 2, 0])]
        >>> to_frame(run)[["episode", "step", "failure"]].to_dict("list")
        {'episode': [0, 0, 1], 'step': [0, 1, 0], 'failure': ['', 'f2', '']}
    """
    columns = {name: np.stack([np.asarray(s.values[name]) for s in steps]) for name in OBSERVATIONS}
    failure = np.stack([s.failure for s in steps])
    return trace_frame(columns, failure, FAILURE_NAMES, first_episode=first_episode)
