"""Own-ship observations to traces in the foundations format (episodes that a failure ends)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.maritime.ais.situations import OBSERVATION_COLUMNS

__all__ = ["TRACE_COLUMNS", "failure_continues", "to_traces"]

TRACE_COLUMNS: tuple[str, ...] = (
    "episode",
    "step",
    "count_a",
    "count_b",
    "ttc_s",
    "mmsi",
    "track",
    "time",
    "lat",
    "lon",
    "sog",
    "cog",
    "own_class",
    "count_unknown",
    "dcpa_m",
    "tcpa_s",
    "urgent_mmsi",
    *OBSERVATION_COLUMNS[OBSERVATION_COLUMNS.index("nearest_mmsi") :],
)
"""Trace columns: ``episode``, ``step``, the ODD's observations ``count_a``, ``count_b``,
``ttc_s``; extras (own MMSI, track, UTC time as ISO 8601 text, position, speed, course, class,
unknown-type vessels in range, DCPA/TCPA of the most urgent target, then the observation's own
last columns as they are: nearest target and its COLREGs encounter, number of encounters, and
``failure`` last)."""


def failure_continues(
    track: npt.NDArray[np.int64], k: npt.NDArray[np.int64] | None, failed: npt.NDArray[np.bool_]
) -> npt.NDArray[np.bool_]:
    """Rows that continue the close-quarters event of the row before (same track, next step).

    Rows are sorted by track then step ``k`` (None: consecutive rows are consecutive steps).
    A failure right after a failure of the same track is the same event, not a new one.

    >>> import numpy as np
    >>> failure_continues(np.array([0, 0, 0]), np.array([1, 2, 4]),
    ...                   np.array([True, True, True])).tolist()
    [False, True, False]
    """
    n = len(track)
    new_track = np.ones(n, dtype=bool)
    new_track[1:] = track[1:] != track[:-1]
    if k is not None:
        new_track[1:] |= k[1:] != k[:-1] + 1
    cont = np.zeros(n, dtype=bool)
    cont[1:] = failed[1:] & failed[:-1] & ~new_track[1:]
    return cont


def to_traces(observations: pd.DataFrame) -> pd.DataFrame:
    """Cut own-ship tracks into episodes: a failure ends an episode.

    Rows of a track that continue the same close-quarters event (a failure right after a
    failure) are dropped, so each event is one failure; the track then continues as a new
    episode from its first row clear of the event. Episode ids are 0, 1, ... in track order;
    ``step`` counts from 0 within each episode.

    Examples:
        >>> import numpy as np, pandas as pd
        >>> obs = pd.DataFrame({"track": [0, 0, 0, 0, 0, 1], "k": [1, 2, 3, 4, 5, 1],
        ...     "failure": ["", "f1", "f1", "", "", ""]})
        >>> t = to_traces(obs)
        >>> t[["episode", "step", "failure"]].values.tolist()
        [[0, 0, ''], [0, 1, 'f1'], [1, 0, ''], [1, 1, ''], [2, 0, '']]
    """
    obs = observations.sort_values(["track", "k"], kind="stable")
    track = obs["track"].to_numpy(dtype=np.int64)
    fail = obs["failure"].to_numpy(dtype=object) != ""
    n = len(obs)
    new_track = np.ones(n, dtype=bool)
    new_track[1:] = track[1:] != track[:-1]
    k = obs["k"].to_numpy(dtype=np.int64) if "k" in obs else None
    if k is not None:
        new_track[1:] |= k[1:] != k[:-1] + 1
    cont = failure_continues(track, k, fail)
    obs = obs.loc[~cont]
    track_kept = new_track[~cont]
    fail_kept = fail[~cont]
    start = track_kept.copy()
    start[1:] |= fail_kept[:-1]
    if len(start):
        start[0] = True
    episode = np.cumsum(start) - 1
    first = np.flatnonzero(start)
    step = np.arange(len(episode)) - first[episode] if len(first) else episode
    out = obs.assign(episode=episode.astype(np.int64), step=step.astype(np.int64))
    if "t_s" in out and "time" not in out:
        times = pd.to_datetime(out["t_s"].to_numpy(), unit="s", utc=True)
        out = out.assign(time=times.strftime("%Y-%m-%dT%H:%M:%SZ"))
    cols = [c for c in TRACE_COLUMNS if c in out.columns]
    return out[cols].reset_index(drop=True)
