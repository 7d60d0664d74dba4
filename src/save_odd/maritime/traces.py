"""Simulation results as trace tables in the foundations format (what ``save-odd learn`` reads)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd  # type: ignore[import-untyped, unused-ignore]
from numpy.typing import NDArray

from save_odd.domain.traces import trace_frame
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.geometry import FAILURE_NAMES
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import SimResult

__all__ = ["TRACE_COLUMNS", "simulate_traces", "to_frame", "write_traces"]

TRACE_COLUMNS = (
    *("episode", "step", "count_a", "count_b", "ttc_s", "closing_kn", "giveway_ok", "failure"),
)
"""The columns of a maritime trace table, in order."""


def to_frame(result: SimResult, *, first_episode: int = 0) -> pd.DataFrame:
    """One row per simulated step; a failure ends an episode and the reset scene starts a new one.

    Episode ids are consecutive from ``first_episode`` and unique across the table; ``step``
    restarts at 0 in each (:func:`~save_odd.domain.traces.trace_frame`).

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
    t, e = result.n_steps, result.n_episodes
    columns: dict[str, NDArray[Any]] = {
        "count_a": result.count_a,
        "count_b": result.count_b,
        "ttc_s": result.ttc_s,
        "closing_kn": (np.zeros((t, e)) if result.closing_kn is None else result.closing_kn).astype(
            np.float64
        ),
        "giveway_ok": (np.ones((t, e)) if result.giveway_ok is None else result.giveway_ok).astype(
            np.float64
        ),
    }
    return trace_frame(columns, result.failure, FAILURE_NAMES, first_episode=first_episode)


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
    """The traces of ``episodes`` maritime episodes (:meth:`MaritimeDomain.simulate_traces`).

    Raises:
        ScenarioError: ``episodes`` or ``steps`` is out of range.
        LimitError: The trace table would not fit in the memory available.
    """
    return MARITIME.simulate_traces(
        scenario,
        controller,
        episodes=episodes,
        seed=seed,
        perturbations=perturbations,
        batch=batch,
        steps=steps,
        progress=progress,
    )
