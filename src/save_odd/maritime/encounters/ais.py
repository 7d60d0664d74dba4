"""Real encounters from AIS: pairs of moving vessels that came close, as judgeable tracks.

From resampled AIS steps (:func:`save_odd.maritime.ais.pipeline.resampled_steps`) every
``probe_s`` seconds the vessels making at least ``min_speed_kn`` are put in a k-d tree of local
metres; pairs nearer than ``max_cpa_m`` that are closing at least ``min_closing_ms`` become
candidate encounters. Each pair (the lower track id is own ship) keeps its closest probe; the
``max_pairs`` closest pairs become :class:`~save_odd.maritime.judge.EncounterTracks` over
``window_s`` either side of that moment, at the steps' own time step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from save_odd.maritime.ais.projection import local_offsets
from save_odd.maritime.ais.tracks import KNOT_MS
from save_odd.maritime.judge import EncounterTracks

__all__ = ["AisEncounter", "ais_encounters"]


@dataclass(frozen=True)
class AisEncounter:
    """One real encounter: own ship's and the target's tracks around their closest approach."""

    name: str
    own_mmsi: int
    target_mmsi: int
    closest_m: float
    tracks: EncounterTracks


def _candidates(
    steps: pd.DataFrame,
    probe_s: float,
    min_speed_kn: float,
    max_cpa_m: float,
    min_closing_ms: float,
) -> pd.DataFrame:
    from scipy.spatial import cKDTree

    lat0, lon0 = float(steps["lat"].median()), float(steps["lon"].median())
    t0 = float(steps["t_s"].min())
    moving = steps[(steps["sog"] >= min_speed_kn) & (((steps["t_s"] - t0) % probe_s) < 1e-6)]
    xy = local_offsets(moving["lat"].to_numpy(), moving["lon"].to_numpy(), lat0, lon0)
    ve, vn = moving["ve"].to_numpy(), moving["vn"].to_numpy()
    tracks, times = moving["track"].to_numpy(), moving["t_s"].to_numpy()
    rows = []
    for t in np.unique(times):
        sel = np.flatnonzero(times == t)
        if sel.size < 2:
            continue
        pairs = cKDTree(xy[sel]).query_pairs(max_cpa_m, output_type="ndarray")
        if pairs.size == 0:
            continue
        i, j = sel[pairs[:, 0]], sel[pairs[:, 1]]
        r = xy[j] - xy[i]
        v = np.stack([ve[j] - ve[i], vn[j] - vn[i]], -1) * KNOT_MS
        d = np.hypot(r[:, 0], r[:, 1])
        closing = -(r * v).sum(-1) / np.maximum(d, 1e-9)
        ok = (np.abs(closing) >= min_closing_ms) | (np.hypot(v[:, 0], v[:, 1]) >= min_closing_ms)
        ok &= tracks[i] != tracks[j]
        for a, b, dist in zip(i[ok], j[ok], d[ok], strict=True):
            lo, hi = sorted((int(tracks[a]), int(tracks[b])))
            rows.append((lo, hi, float(t), float(dist)))
    frame = pd.DataFrame(rows, columns=["own", "target", "t_s", "d_m"])
    return frame.sort_values("d_m").drop_duplicates(["own", "target"]).reset_index(drop=True)


def ais_encounters(
    steps: pd.DataFrame,
    *,
    max_pairs: int = 24,
    probe_s: float = 60.0,
    min_speed_kn: float = 3.0,
    max_cpa_m: float = 500.0,
    min_closing_ms: float = 1.0,
    window_s: float = 600.0,
) -> list[AisEncounter]:
    """The ``max_pairs`` closest real encounters of ``steps`` (see the module).

    Args:
        steps: Resampled AIS steps (``track, mmsi, t_s, lat, lon, sog, cog``, ``ve``/``vn``).
        max_pairs: Most encounters returned (closest first).
        probe_s: Seconds between the moments probed for close pairs.
        min_speed_kn: Both vessels make at least this much at the probe.
        max_cpa_m: Pairs nearer than this at a probe are candidates.
        min_closing_ms: Relative speed at least this (excludes vessels moored side by side).
        window_s: Seconds kept either side of the closest probe.
    """
    found = _candidates(steps, probe_s, min_speed_kn, max_cpa_m, min_closing_ms)
    out: list[AisEncounter] = []
    by_track = {int(str(k)): g for k, g in steps.groupby("track", sort=False)}
    columns = (found[c].to_numpy() for c in ("own", "target", "t_s", "d_m"))
    for own_id, target_id, t_close, d_close in zip(*columns, strict=True):
        if len(out) >= max_pairs:
            break
        t = float(t_close)
        own = by_track[int(own_id)]
        tgt = by_track[int(target_id)]
        own = own[(own["t_s"] >= t - window_s) & (own["t_s"] <= t + window_s)]
        tgt = tgt[(tgt["t_s"] >= t - window_s) & (tgt["t_s"] <= t + window_s)]
        both = own.merge(tgt, on="t_s", suffixes=("_o", "_t")).sort_values("t_s")
        if len(both) < 10:
            continue
        lat0, lon0 = float(both["lat_o"].to_numpy()[0]), float(both["lon_o"].to_numpy()[0])
        po = local_offsets(both["lat_o"].to_numpy(), both["lon_o"].to_numpy(), lat0, lon0)
        pt = local_offsets(both["lat_t"].to_numpy(), both["lon_t"].to_numpy(), lat0, lon0)
        cog = np.radians(np.stack([both["cog_o"], both["cog_t"]], 1).astype(float))
        sog = np.stack([both["sog_o"], both["sog_t"]], 1).astype(float) * KNOT_MS
        mmsi_o, mmsi_t = int(both["mmsi_o"].to_numpy()[0]), int(both["mmsi_t"].to_numpy()[0])
        tracks = EncounterTracks(
            t=both["t_s"].to_numpy(dtype=np.float64) - float(both["t_s"].to_numpy()[0]),
            x=np.stack([po[:, 0], pt[:, 0]], 1),
            y=np.stack([po[:, 1], pt[:, 1]], 1),
            heading=cog % (2 * math.pi),
            speed=sog,
            length=np.array([30.0, 30.0]),
            names=(str(mmsi_o), str(mmsi_t)),
        )
        out.append(AisEncounter(f"ais {mmsi_o}-{mmsi_t}", mmsi_o, mmsi_t, float(d_close), tracks))
    return out
