"""Own-ship observations at every step: vessels by class in range, TTC, encounters, failures."""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.maritime.ais.projection import ecef, enu_offsets
from save_odd.maritime.ais.tracks import KNOT_MS
from save_odd.maritime.ais.vessel_types import CLASS_A, CLASS_B, CLASS_UNKNOWN, vessel_class

__all__ = [
    "OBSERVATION_COLUMNS",
    "SituationConfig",
    "moving_tracks",
    "observe",
]

NM = 1852.0

OBSERVATION_COLUMNS: tuple[str, ...] = (
    "track",
    "mmsi",
    "k",
    "t_s",
    "lat",
    "lon",
    "sog",
    "cog",
    "own_class",
    "count_a",
    "count_b",
    "count_unknown",
    "ttc_s",
    "urgent_mmsi",
    "dcpa_m",
    "tcpa_s",
    "nearest_mmsi",
    "range_m",
    "encounter",
    "role",
    "encounters",
    "failure",
)
"""Columns of :func:`observe`: own track/MMSI/step/time/position/speed/course/class; vessels of
each class in range; TTC, DCPA and TCPA of the most urgent target; the nearest target, its
range and its COLREGs encounter and own role; how many targets are in an encounter; and the
failure (``""``, ``f1`` or ``f2``)."""


@dataclass(frozen=True)
class SituationConfig:
    """Perception and the close-quarters thresholds that count as failures.

    Attributes:
        perception_range_m: Targets farther away are not perceived (2 nm).
        collision_distance_m: Separation counted as collision for the TTC (0.1 nm): ``ttc_s``
            is the time until a target on its present course comes this close.
        f1_dcpa_m: f1 (time to collision too short to react) when a target's DCPA is below
            this (0.1 nm) ...
        f1_tcpa_s: ... and its TCPA lies in ``[0, f1_tcpa_s]`` (60 s).
        f2_range_m: f2 (near collision) when a target is closer than this (50 m).
        failure_min_speed_kn: Only targets moving at least this fast can cause a failure
            (1 kn): boats moored at a quay that own ship passes are not close-quarters events.
        own_min_speed_kn: A track is an own ship when its median speed is at least this (2 kn).
        include_unknown: Whether vessels of unknown type count as targets for TTC, encounters
            and failures (they are never counted as type A or B).
    """

    perception_range_m: float = 2.0 * NM
    collision_distance_m: float = 0.1 * NM
    f1_dcpa_m: float = 0.1 * NM
    f1_tcpa_s: float = 60.0
    f2_range_m: float = 50.0
    failure_min_speed_kn: float = 1.0
    own_min_speed_kn: float = 2.0
    include_unknown: bool = False

    def as_dict(self) -> dict[str, float | bool]:
        """Plain data for JSON."""
        return asdict(self)


def moving_tracks(steps: pd.DataFrame, min_speed_kn: float) -> npt.NDArray[np.int64]:
    """Tracks whose median resampled speed is at least ``min_speed_kn``."""
    med = steps.groupby("track", sort=True)["sog"].median()
    return med.index.to_numpy(dtype=np.int64)[med.to_numpy() >= min_speed_kn]


def _first_per_group(
    group: npt.NDArray[np.int64], *keys: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """For each distinct ``group``, the position of its row with the smallest ``keys``."""
    order = np.lexsort((*reversed(keys), group))
    uniq, first = np.unique(group[order], return_index=True)
    return uniq, order[first]


def observe(
    steps: pd.DataFrame,
    config: SituationConfig | None = None,
    *,
    own_mmsi: Collection[int] | None = None,
) -> pd.DataFrame:
    """What every moving vessel (or each vessel named), as own ship, observes at every step.

    Vectorised per time step: one k-d tree over the Earth-centred positions of all vessels
    at the step, one sparse neighbour query for all own ships, then array operations over the
    (own, target) pairs — no Python loop per vessel or pair. Relative positions are taken in
    each own ship's local east/north plane; velocities from SOG/COG.

    Args:
        steps: Resampled tracks (:func:`save_odd.maritime.ais.tracks.resample_tracks`),
            sorted by ``k``.
        config: Perception range and thresholds (defaults: :class:`SituationConfig`).
        own_mmsi: The own ships, by MMSI (every track of each, moving or not); by default
            every track whose median speed is at least ``own_min_speed_kn``
            (:func:`moving_tracks`). The live monitor names its one own ship.

    Returns:
        One row per own ship and step, columns :data:`OBSERVATION_COLUMNS`, sorted by track
        then step. ``ttc_s`` is +inf when no target is on a collision course.
    """
    cfg = config or SituationConfig()
    if own_mmsi is None:
        own_tracks = moving_tracks(steps, cfg.own_min_speed_kn)
        is_own_all = np.isin(steps["track"].to_numpy(), own_tracks)
    else:
        own = np.fromiter((int(m) for m in own_mmsi), dtype=np.int64)
        is_own_all = np.isin(steps["mmsi"].to_numpy(dtype=np.int64), own)
    cols = _StepColumns.of(steps)
    bounds = np.flatnonzero(np.diff(cols.k)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(cols.k)]])
    parts: list[dict[str, npt.NDArray[np.generic]]] = []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        own = np.flatnonzero(is_own_all[a:b]) + a
        if len(own):
            parts.append(_observe_step(cols, own, a, b, cfg))
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in OBSERVATION_COLUMNS})
    return _observation_frame(steps, cols, parts)


@dataclass(frozen=True)
class _StepColumns:
    """The columns of the resampled tracks that :func:`observe` reads, as arrays."""

    k: npt.NDArray[np.int64]
    xyz: npt.NDArray[np.float64]
    cls: npt.NDArray[np.int8]
    lat: npt.NDArray[np.float64]
    lon: npt.NDArray[np.float64]
    vel: npt.NDArray[np.float64]
    sog: npt.NDArray[np.float64]
    cog: npt.NDArray[np.float64]
    mmsi: npt.NDArray[np.int64]

    @classmethod
    def of(cls, steps: pd.DataFrame) -> _StepColumns:
        lat, lon = steps["lat"].to_numpy(), steps["lon"].to_numpy()
        return cls(
            k=steps["k"].to_numpy(dtype=np.int64),
            xyz=ecef(lat, lon),
            cls=vessel_class(steps["ship_type"].to_numpy(dtype=np.float64)),
            lat=lat,
            lon=lon,
            vel=np.column_stack([steps["ve"].to_numpy(), steps["vn"].to_numpy()]),
            sog=steps["sog"].to_numpy(),
            cog=steps["cog"].to_numpy(),
            mmsi=steps["mmsi"].to_numpy(dtype=np.int64),
        )


def _observe_step(
    cols: _StepColumns, own: npt.NDArray[np.intp], a: int, b: int, cfg: SituationConfig
) -> dict[str, npt.NDArray[np.generic]]:
    """What the own ships ``own`` (rows of the step ``a:b``) observe at that step."""
    from scipy.spatial import cKDTree

    from save_odd.maritime.colregs import classify_encounters
    from save_odd.maritime.cpa import cpa, time_to_collision

    tree_all = cKDTree(cols.xyz[a:b])
    tree_own = cKDTree(cols.xyz[own])
    pairs = tree_own.sparse_distance_matrix(tree_all, cfg.perception_range_m, output_type="ndarray")
    oi = pairs["i"].astype(np.int64)  # index into own
    tj = pairs["j"].astype(np.int64) + a  # index into steps
    oo = own[oi]
    keep = cols.mmsi[tj] != cols.mmsi[oo]
    oi, tj, oo = oi[keep], tj[keep], oo[keep]
    n_own = len(own)
    cls_t = cols.cls[tj]
    count_a = np.bincount(oi[cls_t == CLASS_A], minlength=n_own)
    count_b = np.bincount(oi[cls_t == CLASS_B], minlength=n_own)
    count_u = np.bincount(oi[cls_t == CLASS_UNKNOWN], minlength=n_own)
    target = cls_t != CLASS_UNKNOWN if not cfg.include_unknown else np.ones(len(tj), bool)
    oi, tj, oo = oi[target], tj[target], oo[target]
    r = enu_offsets(cols.lat[oo], cols.lon[oo], cols.xyz[tj] - cols.xyz[oo])
    v = cols.vel[tj] - cols.vel[oo]
    tcpa, dcpa = cpa(r, v)
    ttc = time_to_collision(r, v, cfg.collision_distance_m)
    dist = np.hypot(r[:, 0], r[:, 1])
    kind, role = classify_encounters(
        np.zeros(2),
        cols.sog[oo] * KNOT_MS,
        cols.cog[oo],
        r,
        cols.sog[tj] * KNOT_MS,
        cols.cog[tj],
        max_range=cfg.perception_range_m,
    )
    underway = cols.sog[tj] >= cfg.failure_min_speed_kn
    f2 = underway & (dist < cfg.f2_range_m)
    f1 = underway & (tcpa >= 0) & (tcpa <= cfg.f1_tcpa_s) & (dcpa < cfg.f1_dcpa_m)
    has_f2 = np.bincount(oi[f2], minlength=n_own) > 0
    has_f1 = np.bincount(oi[f1], minlength=n_own) > 0
    approach = np.where(tcpa >= 0, dcpa, np.inf)
    out: dict[str, npt.NDArray[np.generic]] = {
        "row": own,
        "count_a": count_a,
        "count_b": count_b,
        "count_unknown": count_u,
        "ttc_s": np.full(n_own, np.inf),
        "urgent_mmsi": np.full(n_own, -1, dtype=np.int64),
        "dcpa_m": np.full(n_own, np.nan),
        "tcpa_s": np.full(n_own, np.nan),
        "nearest_mmsi": np.full(n_own, -1, dtype=np.int64),
        "range_m": np.full(n_own, np.inf),
        "kind": np.zeros(n_own, dtype=np.int8),
        "role": np.zeros(n_own, dtype=np.int8),
        "encounters": np.bincount(oi[kind > 0], minlength=n_own),
        "failure": np.where(has_f2, 2, np.where(has_f1, 1, 0)).astype(np.int8),
    }
    if len(oi):
        g, u = _first_per_group(oi, ttc, approach, dist)
        out["ttc_s"][g], out["urgent_mmsi"][g] = ttc[u], cols.mmsi[tj[u]]
        out["dcpa_m"][g], out["tcpa_s"][g] = dcpa[u], tcpa[u]
        g, nidx = _first_per_group(oi, dist)
        out["nearest_mmsi"][g], out["range_m"][g] = cols.mmsi[tj[nidx]], dist[nidx]
        out["kind"][g], out["role"][g] = kind[nidx], role[nidx]
    return out


_COUNTED = OBSERVATION_COLUMNS[
    OBSERVATION_COLUMNS.index("count_a") : OBSERVATION_COLUMNS.index("range_m") + 1
]
"""The observation columns a step's work gives as they are (counts, TTC, CPA, range)."""


def _observation_frame(
    steps: pd.DataFrame, cols: _StepColumns, parts: list[dict[str, npt.NDArray[np.generic]]]
) -> pd.DataFrame:
    """:func:`observe`'s table from the steps' observations, sorted by track then step."""
    from save_odd.maritime.colregs import KIND_NAMES, ROLE_NAMES

    got = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    row = np.asarray(got.pop("row"), dtype=np.intp)
    kind_names = np.array(KIND_NAMES, dtype=object)
    role_names = np.array(["" if r is None else r for r in ROLE_NAMES], dtype=object)
    out = pd.DataFrame(
        {
            "track": steps["track"].to_numpy()[row],
            "mmsi": cols.mmsi[row],
            "k": cols.k[row],
            "t_s": steps["t_s"].to_numpy()[row],
            "lat": cols.lat[row],
            "lon": cols.lon[row],
            "sog": cols.sog[row],
            "cog": cols.cog[row],
            "own_class": np.array(["unknown", "a", "b"], dtype=object)[cols.cls[row] + 1],
            **{key: got[key] for key in _COUNTED},
            "encounter": kind_names[np.asarray(got["kind"], dtype=np.intp)],
            "role": role_names[np.asarray(got["role"], dtype=np.intp)],
            "encounters": got["encounters"],
            "failure": np.array(["", "f1", "f2"], dtype=object)[
                np.asarray(got["failure"], dtype=np.intp)
            ],
        }
    )
    return out.sort_values(["track", "k"], kind="stable").reset_index(drop=True)
