"""Simulation results as trace tables in the foundations format (what ``save-odd learn`` reads)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd  # type: ignore[import-untyped, unused-ignore]

from save_odd.engine.budget import require_memory
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.geometry import FAILURE_NAMES
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MAX_EPISODES, MaritimeSim, SimResult

__all__ = ["TRACE_COLUMNS", "simulate_traces", "to_frame", "write_traces"]

_ROW_BYTES = 64
"""Memory per trace row (episode, step, situation attributes, failure) in the table, rounded up."""

TRACE_COLUMNS = (
    *("episode", "step", "count_a", "count_b", "ttc_s", "closing_kn", "giveway_ok", "failure"),
)
"""The columns of a maritime trace table, in order."""


def to_frame(result: SimResult, *, first_episode: int = 0) -> pd.DataFrame:
    """One row per simulated step; a failure ends an episode and the reset scene starts a new one.

    Episode ids are consecutive from ``first_episode`` and unique across the table; ``step``
    restarts at 0 in each.

    Args:
        result: A simulation run.
        first_episode: The first episode id (to append several runs to one file).

    Returns:
        A DataFrame with :data:`TRACE_COLUMNS`, sorted by episode then step.

    Examples:
        >>> import numpy as np
        >>> from save_odd.maritime.simulator import SimResult
        >>> z = np.zeros((3, 1), np.int16)
        >>> r = SimResult(1.0, z, z, np.full((3, 1), np.inf), z * 1.0,
        ...               np.array([[0], [1], [0]], np.int8), 0)
        >>> to_frame(r)[["episode", "step", "failure"]].to_dict("list")
        {'episode': [0, 0, 1], 'step': [0, 1, 0], 'failure': ['', 'f1', '']}
    """
    fail = result.failure.T.ravel()  # episode-major: all steps of sim episode 0 first
    t, e = result.n_steps, result.n_episodes
    k = np.arange(fail.size)
    new = (k % t == 0) | (np.roll(fail, 1) > 0)
    episode = np.cumsum(new) - 1 + first_episode
    start = np.maximum.accumulate(np.where(new, k, 0))
    names = np.array(FAILURE_NAMES, dtype=object)
    return pd.DataFrame(
        {
            "episode": episode.astype(np.int64),
            "step": (k - start).astype(np.int64),
            "count_a": result.count_a.T.ravel().astype(np.int64),
            "count_b": result.count_b.T.ravel().astype(np.int64),
            "ttc_s": result.ttc_s.T.ravel().astype(np.float64),
            "closing_kn": (
                np.zeros(t * e) if result.closing_kn is None else result.closing_kn.T.ravel()
            ).astype(np.float64),
            "giveway_ok": (
                np.ones(t * e) if result.giveway_ok is None else result.giveway_ok.T.ravel()
            ).astype(np.float64),
            "failure": names[fail],
        },
        index=pd.RangeIndex(t * e),
    )


def write_traces(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write a trace table as Parquet (``.parquet``/``.pq``) or CSV (anything else).

    Raises:
        ScenarioError: The file cannot be written.
    """
    p = Path(path)
    try:
        if p.parent != Path():
            p.parent.mkdir(parents=True, exist_ok=True)
        if p.suffix.lower() in (".parquet", ".pq"):
            frame.to_parquet(p, index=False)
        else:
            frame.to_csv(p, index=False)
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot write traces ({exc.strerror or exc})") from None
    return p


def simulate_traces(
    scenario: Scenario,
    controller: ControllerDesign,
    *,
    episodes: int,
    seed: int,
    perturbations: Sequence[Perturbation] | None = None,
    batch: int = 256,
    steps: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> pd.DataFrame:
    """Simulate ``episodes`` episodes (in batches run in parallel) and return their traces.

    Batch ``b`` uses seed ``seed + b``, so the same seed and episode count give the same table.

    Args:
        scenario: The scenario.
        controller: The MASS controller.
        episodes: Simulated episodes (each split further at its failures).
        seed: Seed of the first batch.
        perturbations: Perturbations (None: the scenario's own).
        batch: Episodes simulated at once.
        steps: Steps per episode (None: the scenario's horizon).
        progress: Called with the number of episode-steps simulated so far.

    Returns:
        The trace table.

    Raises:
        ScenarioError: ``episodes`` is outside 1..:data:`MAX_EPISODES`, or ``steps`` is
            negative.
        LimitError: The trace table would not fit in the memory available.
    """
    if episodes < 1:
        raise ScenarioError(f"episodes must be >= 1, got {episodes}")
    if episodes > MAX_EPISODES:
        raise ScenarioError(
            f"{episodes} episodes are more than the limit of {MAX_EPISODES} (MAX_EPISODES)"
        )
    length = scenario.steps if steps is None else steps
    if length < 0:
        raise ScenarioError(f"steps must be >= 0, got {length}")
    require_memory(
        f"traces of {episodes} episodes x {length} steps", episodes * length * _ROW_BYTES
    )
    frames: list[pd.DataFrame] = []
    done, next_id = 0, 0
    for b, first in enumerate(range(0, episodes, batch)):
        n = min(batch, episodes - first)
        sim = MaritimeSim(scenario, controller, n, seed + b, perturbations=perturbations)
        base = done

        def tick(step: int, base: int = base, n: int = n) -> None:
            if progress is not None:
                progress(base + step * n)

        result = sim.run(steps, progress=tick if progress is not None else None)
        done += result.n_steps * n
        frame = to_frame(result, first_episode=next_id)
        next_id = int(frame["episode"].iloc[-1]) + 1
        frames.append(frame)
    return pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
