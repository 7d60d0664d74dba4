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
    from scipy.spatial import cKDTree

    from save_odd.maritime.colregs import KIND_NAMES, ROLE_NAMES, classify_encounters
    from save_odd.maritime.cpa import cpa, time_to_collision

    cfg = config or SituationConfig()
    if own_mmsi is None:
        own_tracks = moving_tracks(steps, cfg.own_min_speed_kn)
        is_own_all = np.isin(steps["track"].to_numpy(), own_tracks)
    else:
        own = np.fromiter((int(m) for m in own_mmsi), dtype=np.int64)
        is_own_all = np.isin(steps["mmsi"].to_numpy(dtype=np.int64), own)
    k_all = steps["k"].to_numpy(dtype=np.int64)
    xyz_all = ecef(steps["lat"].to_numpy(), steps["lon"].to_numpy())
    cls_all = vessel_class(steps["ship_type"].to_numpy(dtype=np.float64))
    lat_all, lon_all = steps["lat"].to_numpy(), steps["lon"].to_numpy()
    vel_all = np.column_stack([steps["ve"].to_numpy(), steps["vn"].to_numpy()])
    sog_all, cog_all = steps["sog"].to_numpy(), steps["cog"].to_numpy()
    mmsi_all = steps["mmsi"].to_numpy(dtype=np.int64)
    bounds = np.flatnonzero(np.diff(k_all)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(k_all)]])
    parts: list[dict[str, npt.NDArray[np.generic]]] = []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        own = np.flatnonzero(is_own_all[a:b]) + a
        if len(own) == 0:
            continue
        tree_all = cKDTree(xyz_all[a:b])
        tree_own = cKDTree(xyz_all[own])
        pairs = tree_own.sparse_distance_matrix(
            tree_all, cfg.perception_range_m, output_type="ndarray"
        )
        oi = pairs["i"].astype(np.int64)  # index into own
        tj = pairs["j"].astype(np.int64) + a  # index into steps
        oo = own[oi]
        keep = mmsi_all[tj] != mmsi_all[oo]
        oi, tj, oo = oi[keep], tj[keep], oo[keep]
        n_own = len(own)
        cls_t = cls_all[tj]
        count_a = np.bincount(oi[cls_t == CLASS_A], minlength=n_own)
        count_b = np.bincount(oi[cls_t == CLASS_B], minlength=n_own)
        count_u = np.bincount(oi[cls_t == CLASS_UNKNOWN], minlength=n_own)
        target = cls_t != CLASS_UNKNOWN if not cfg.include_unknown else np.ones(len(tj), bool)
        oi, tj, oo = oi[target], tj[target], oo[target]
        r = enu_offsets(lat_all[oo], lon_all[oo], xyz_all[tj] - xyz_all[oo])
        v = vel_all[tj] - vel_all[oo]
        tcpa, dcpa = cpa(r, v)
        ttc = time_to_collision(r, v, cfg.collision_distance_m)
        dist = np.hypot(r[:, 0], r[:, 1])
        kind, role = classify_encounters(
            np.zeros(2),
            sog_all[oo] * KNOT_MS,
            cog_all[oo],
            r,
            sog_all[tj] * KNOT_MS,
            cog_all[tj],
            max_range=cfg.perception_range_m,
        )
        underway = sog_all[tj] >= cfg.failure_min_speed_kn
        f2 = underway & (dist < cfg.f2_range_m)
        f1 = underway & (tcpa >= 0) & (tcpa <= cfg.f1_tcpa_s) & (dcpa < cfg.f1_dcpa_m)
        has_f2 = np.bincount(oi[f2], minlength=n_own) > 0
        has_f1 = np.bincount(oi[f1], minlength=n_own) > 0
        n_enc = np.bincount(oi[kind > 0], minlength=n_own)
        approach = np.where(tcpa >= 0, dcpa, np.inf)
        ttc_o = np.full(n_own, np.inf)
        urgent_mmsi = np.full(n_own, -1, dtype=np.int64)
        dcpa_o = np.full(n_own, np.nan)
        tcpa_o = np.full(n_own, np.nan)
        near_mmsi = np.full(n_own, -1, dtype=np.int64)
        range_o = np.full(n_own, np.inf)
        kind_o = np.zeros(n_own, dtype=np.int8)
        role_o = np.zeros(n_own, dtype=np.int8)
        if len(oi):
            g, u = _first_per_group(oi, ttc, approach, dist)
            ttc_o[g], urgent_mmsi[g] = ttc[u], mmsi_all[tj[u]]
            dcpa_o[g], tcpa_o[g] = dcpa[u], tcpa[u]
            g, nidx = _first_per_group(oi, dist)
            near_mmsi[g], range_o[g] = mmsi_all[tj[nidx]], dist[nidx]
            kind_o[g], role_o[g] = kind[nidx], role[nidx]
        failure = np.where(has_f2, 2, np.where(has_f1, 1, 0)).astype(np.int8)
        parts.append(
            {
                "row": own,
                "count_a": count_a,
                "count_b": count_b,
                "count_unknown": count_u,
                "ttc_s": ttc_o,
                "urgent_mmsi": urgent_mmsi,
                "dcpa_m": dcpa_o,
                "tcpa_s": tcpa_o,
                "nearest_mmsi": near_mmsi,
                "range_m": range_o,
                "kind": kind_o,
                "role": role_o,
                "encounters": n_enc,
                "failure": failure,
            }
        )
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in OBSERVATION_COLUMNS})
    cols = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    row = np.asarray(cols.pop("row"), dtype=np.intp)
    kind_names = np.array(KIND_NAMES, dtype=object)
    role_names = np.array(["" if r is None else r for r in ROLE_NAMES], dtype=object)
    out = pd.DataFrame(
        {
            "track": steps["track"].to_numpy()[row],
            "mmsi": mmsi_all[row],
            "k": k_all[row],
            "t_s": steps["t_s"].to_numpy()[row],
            "lat": lat_all[row],
            "lon": lon_all[row],
            "sog": sog_all[row],
            "cog": cog_all[row],
            "own_class": np.array(["unknown", "a", "b"], dtype=object)[cls_all[row] + 1],
            "count_a": cols["count_a"],
            "count_b": cols["count_b"],
            "count_unknown": cols["count_unknown"],
            "ttc_s": cols["ttc_s"],
            "urgent_mmsi": cols["urgent_mmsi"],
            "dcpa_m": cols["dcpa_m"],
            "tcpa_s": cols["tcpa_s"],
            "nearest_mmsi": cols["nearest_mmsi"],
            "range_m": cols["range_m"],
            "encounter": kind_names[np.asarray(cols["kind"], dtype=np.intp)],
            "role": role_names[np.asarray(cols["role"], dtype=np.intp)],
            "encounters": cols["encounters"],
            "failure": np.array(["", "f1", "f2"], dtype=object)[
                np.asarray(cols["failure"], dtype=np.intp)
            ],
        }
    )
    return out.sort_values(["track", "k"], kind="stable").reset_index(drop=True)
