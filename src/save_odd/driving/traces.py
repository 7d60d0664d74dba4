"""Driving simulation runs as trace tables (what ``AugmentedSCG.from_traces`` learns from)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.defaults import batch_seed
from save_odd.domain.protocol import Design, FleetStep, Perturbation
from save_odd.driving.observe import OBSERVATIONS
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.simulator import FAILURE_NAMES, MAX_EPISODES, DrivingSim
from save_odd.errors import ScenarioError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["TRACE_COLUMNS", "simulate_traces", "to_frame"]

TRACE_COLUMNS: tuple[str, ...] = ("episode", "step", *OBSERVATIONS, "failure")
"""The columns of a driving trace table, in order."""


def to_frame(steps: Sequence[FleetStep], *, first_episode: int = 0) -> pd.DataFrame:
    """One row per episode and step; a failure ends a trace episode, the new scene starts another.

    Args:
        steps: The fleet steps of one run, in order (each with the same episodes).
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
    import pandas as pd

    t = len(steps)
    e = len(steps[0].failure) if t else 0

    def column(name: str) -> NDArray[Any]:
        return np.stack([np.asarray(s.values[name]) for s in steps]).T.ravel()

    fail = np.stack([s.failure for s in steps]).T.ravel() if t else np.zeros(0, np.int8)
    k = np.arange(fail.size)
    new = (k % max(t, 1) == 0) | (np.roll(fail, 1) > 0)
    episode = np.cumsum(new) - 1 + first_episode
    start = np.maximum.accumulate(np.where(new, k, 0)) if k.size else k
    names = np.array(FAILURE_NAMES, dtype=object)
    data: dict[str, Any] = {
        "episode": episode.astype(np.int64),
        "step": (k - start).astype(np.int64),
    }
    for name in OBSERVATIONS:
        col = column(name) if t else np.zeros(0)
        data[name] = col.astype(np.int64 if name in ("vehicles", "lane_index") else np.float64)
    data["failure"] = names[fail]
    return pd.DataFrame(data, index=pd.RangeIndex(t * e))


def simulate_traces(
    scenario: DrivingScenario,
    design: Design,
    *,
    episodes: int,
    seed: int,
    perturbations: Sequence[Perturbation] | None = None,
    progress: Callable[[int], None] | None = None,
    batch: int = 64,
    steps: int | None = None,
) -> pd.DataFrame:
    """Simulate ``episodes`` episodes (batches of ``batch``) and return their trace table.

    Batch ``b`` uses :func:`~save_odd.domain.defaults.batch_seed` ``(seed, b)``, so the same
    seed and episode count give the same table.

    Args:
        scenario: The scenario.
        design: The ego's controller.
        episodes: Episodes simulated (each split further at its failures).
        seed: Seed of the first batch.
        perturbations: Perturbations (None: the scenario's own).
        progress: Called with the episode-steps simulated so far.
        batch: Episodes simulated together.
        steps: Steps per episode (None: the scenario's horizon).

    Returns:
        The trace table (:data:`TRACE_COLUMNS`).

    Raises:
        ScenarioError: ``episodes`` is outside 1..:data:`MAX_EPISODES`, or ``steps`` < 1.
    """
    import pandas as pd

    if not 1 <= episodes <= MAX_EPISODES:
        raise ScenarioError(f"episodes must be 1 to {MAX_EPISODES}, got {episodes}")
    length = scenario.steps if steps is None else steps
    if length < 1:
        raise ScenarioError(f"steps must be >= 1, got {length}")
    frames: list[pd.DataFrame] = []
    done, next_id = 0, 0
    for b, first in enumerate(range(0, episodes, max(1, batch))):
        n = min(batch, episodes - first)
        sim = DrivingSim(scenario, design, n, batch_seed(seed, b), perturbations=perturbations)
        run: list[FleetStep] = []
        for _ in range(length):
            run.append(sim.step())
            done += n
            if progress is not None:
                progress(done)
        sim.close()
        frame = to_frame(run, first_episode=next_id)
        next_id = int(frame["episode"].iloc[-1]) + 1
        frames.append(frame)
    return pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
