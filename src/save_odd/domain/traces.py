"""Trace tables from any domain's :class:`~save_odd.domain.protocol.Simulator`.

The one trace loop of SAVE: a domain's ``simulate_traces`` is :func:`record_traces` on its own
simulator (with its batch size), unless it has a faster path of its own. The table is what
``AugmentedSCG.from_traces`` learns from: ``episode``, ``step``, the domain's observations,
``failure``; a failure ends a trace episode and the scene that follows starts the next one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.defaults import MAX_EPISODES, batch_seed, check_steps
from save_odd.domain.protocol import Design, Domain, DomainScenario, FleetStep, Perturbation
from save_odd.engine.budget import require_memory
from save_odd.errors import ScenarioError

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "HOURS_ATTR",
    "PROGRESS_ATTR",
    "TRACE_BATCH",
    "check_episodes",
    "record_traces",
    "trace_frame",
    "trace_row_bytes",
]

PROGRESS_ATTR = "progress_m"
"""``DataFrame.attrs`` key of a trace table's progress to goal, summed over its episodes (the
simulator's ``progress_m``; absent when the simulator does not report progress)."""

HOURS_ATTR = "episode_hours"
"""``DataFrame.attrs`` key of the simulated episode-hours behind :data:`PROGRESS_ATTR`."""

TRACE_BATCH = 256
"""Episodes one simulator steps together while recording traces, unless the domain says."""


def trace_row_bytes(observations: Sequence[str]) -> int:
    """Memory of one trace row in the table: 8 bytes a column and 16 more for the label.

    Columns are ``episode``, ``step``, the observations and ``failure`` (an object pointer and
    its share of the label strings): 64 bytes for the three maritime observations.
    """
    return 8 * (len(observations) + 3) + 16


def check_episodes(episodes: int, limit: int = MAX_EPISODES) -> int:
    """``episodes`` if it is 1 to ``limit`` (one line otherwise).

    Raises:
        ScenarioError: ``episodes`` is outside 1..``limit``.
    """
    if episodes < 1:
        raise ScenarioError(f"episodes must be >= 1, got {episodes}")
    if episodes > limit:
        raise ScenarioError(
            f"{episodes} episodes are more than the limit of {limit} (MAX_EPISODES)"
        )
    return episodes


def trace_frame(
    columns: Mapping[str, NDArray[Any]],
    failure: NDArray[np.integer[Any]],
    failure_names: Sequence[str],
    *,
    first_episode: int = 0,
) -> pd.DataFrame:
    """The trace table of one run: ``columns[name]`` and ``failure`` shaped ``(steps, episodes)``.

    Rows are episode-major (all steps of the run's episode 0 first); a failure ends a trace
    episode and the next row starts another, so episode ids are consecutive from
    ``first_episode`` and ``step`` restarts at 0 in each. Integer columns become ``int64``,
    the others ``float64``.

    Examples:
        >>> import numpy as np
        >>> fail = np.array([[0], [1], [0]], np.int8)
        >>> t = trace_frame({"x": np.zeros((3, 1), np.int16)}, fail, ("", "f1"))
        >>> t.to_dict("list")
        {'episode': [0, 0, 1], 'step': [0, 1, 0], 'x': [0, 0, 0], 'failure': ['', 'f1', '']}
    """
    import pandas as pd

    fail = np.asarray(failure).T.ravel()
    t = int(np.shape(failure)[0])
    k = np.arange(fail.size)
    new = (k % max(t, 1) == 0) | (np.roll(fail, 1) > 0)
    episode = np.cumsum(new) - 1 + first_episode
    start = np.maximum.accumulate(np.where(new, k, 0)) if k.size else k
    data: dict[str, Any] = {
        "episode": episode.astype(np.int64),
        "step": (k - start).astype(np.int64),
    }
    for name, column in columns.items():
        values = np.asarray(column).T.ravel()
        integer = np.issubdtype(values.dtype, np.integer)
        data[name] = values.astype(np.int64 if integer else np.float64)
    data["failure"] = np.array(failure_names, dtype=object)[fail]
    return pd.DataFrame(data, index=pd.RangeIndex(fail.size))


def _record(
    sim: Any, observations: Sequence[str], steps: int, tick: Callable[[int], None] | None
) -> tuple[dict[str, NDArray[Any]], NDArray[np.int8]]:
    """``steps`` steps of ``sim`` as ``(steps, episodes)`` arrays, filled in place."""
    n = int(sim.n_episodes)
    columns: dict[str, NDArray[Any]] = {}
    failure = np.zeros((steps, n), dtype=np.int8)
    for t in range(steps):
        obs: FleetStep = sim.step()
        for name in observations:
            value = np.asarray(obs.values[name])
            if t == 0:
                columns[name] = np.zeros((steps, n), dtype=value.dtype)
            columns[name][t] = value
        failure[t] = obs.failure
        if tick is not None:
            tick(t + 1)
    return columns, failure


def _recorded_batch(
    sim: Any, observations: Sequence[str], steps: int, tick: Callable[[int], None]
) -> tuple[dict[str, NDArray[Any]], NDArray[np.int8], float | None]:
    """:func:`_record` of one batch, its summed ``progress_m`` (None: none), ``sim`` closed."""
    try:
        columns, failure = _record(sim, observations, steps, tick)
        done = getattr(sim, "progress_m", None)
        return columns, failure, None if done is None else float(np.sum(done))
    finally:
        close = getattr(sim, "close", None)
        if callable(close):
            close()


def record_traces(
    domain: Domain,
    scenario: DomainScenario,
    design: Design,
    *,
    episodes: int,
    seed: int,
    perturbations: Sequence[Perturbation] | None = None,
    progress: Callable[[int], None] | None = None,
    batch: int | None = None,
    steps: int | None = None,
    max_episodes: int | None = None,
) -> pd.DataFrame:
    """Simulate ``episodes`` episodes on ``domain.simulator`` and return their trace table.

    The episodes run in batches of ``batch``; batch ``b`` is seeded
    :func:`~save_odd.domain.defaults.batch_seed` ``(seed, b)``, so the same seed and episode
    count give the same table. A simulator with a ``close()`` is closed after its batch.

    Args:
        domain: The scenario's domain.
        scenario: The scenario.
        design: The controller.
        episodes: Simulated episodes (each split further at its failures).
        seed: Seed of the first batch.
        perturbations: Perturbations (None: the scenario's own).
        progress: Called with the number of episode-steps simulated so far.
        batch: Episodes simulated together (None: the domain's ``trace_batch`` if it has one,
            else :data:`TRACE_BATCH`).
        steps: Steps per episode (None: the scenario's horizon).
        max_episodes: The most episodes the domain allows (None: its ``max_episodes`` if it
            has one, else :data:`~save_odd.domain.defaults.MAX_EPISODES`).

    Returns:
        The trace table (``episode``, ``step``, the domain's observations, ``failure``); where
        the simulator has a ``progress_m`` (per episode), ``attrs`` holds its sum
        (:data:`PROGRESS_ATTR`) and the episode-hours (:data:`HOURS_ATTR`): the efficiency.

    Raises:
        ScenarioError: ``episodes`` is outside 1..``max_episodes``, or ``steps`` outside 1 to
            the scenario's step limit.
        LimitError: The trace table would not fit in the memory available.
    """
    import pandas as pd

    if max_episodes is None:
        max_episodes = int(getattr(domain, "max_episodes", MAX_EPISODES))
    check_episodes(episodes, max_episodes)
    length = check_steps(scenario, scenario.steps if steps is None else int(steps))
    row = trace_row_bytes(domain.observations)
    require_memory(f"traces of {episodes} episodes x {length} steps", episodes * length * row)
    frames: list[pd.DataFrame] = []
    next_id = 0
    progress_m: float | None = 0.0
    size = max(1, int(getattr(domain, "trace_batch", TRACE_BATCH) if batch is None else batch))
    for b, first in enumerate(range(0, episodes, size)):
        n = min(size, episodes - first)
        sim = domain.simulator(scenario, design, n, batch_seed(seed, b), perturbations)

        def tick(done: int, base: int = first * length, n: int = n) -> None:
            if progress is not None:
                progress(base + done * n)

        columns, failure, done = _recorded_batch(sim, domain.observations, length, tick)
        progress_m = None if done is None or progress_m is None else progress_m + done
        frame = trace_frame(columns, failure, domain.failure_names, first_episode=next_id)
        next_id = int(frame["episode"].iloc[-1]) + 1
        frames.append(frame)
    table = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    if progress_m is not None:
        table.attrs[PROGRESS_ATTR] = progress_m
        table.attrs[HOURS_ATTR] = episodes * length * float(scenario.time_step_s) / 3600.0
    return table
