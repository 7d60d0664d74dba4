"""Real encounters from AIS steps: close, closing pairs of moving vessels, closest first."""

from __future__ import annotations

import numpy as np
import pandas as pd

from save_odd.maritime.encounters.ais import ais_encounters

_DEG_M = 111_320.0


def _steps() -> pd.DataFrame:
    """Three vessels for 30 min at 10 s: 1 and 2 meet head-on (CPA ~50 m), 3 is far away."""
    t = np.arange(0.0, 1800.0, 10.0)
    rows = []
    v = 5.0  # m/s
    for track, mmsi, lon0, north, cog in ((1, 111, 0.0, 1, 0.0), (2, 222, 0.00045, -1, 180.0),
                                          (3, 333, 1.0, 1, 0.0)):  # fmt: skip
        y = north * (v * t - 4500.0)
        for k, (ti, yi) in enumerate(zip(t, y, strict=True)):
            rows.append((track, mmsi, k, 1.6e9 + ti, yi / _DEG_M, lon0, v / 0.514444, cog,
                         0.0, north * v / 0.514444))  # fmt: skip
    return pd.DataFrame(rows, columns=["track", "mmsi", "k", "t_s", "lat", "lon", "sog", "cog",
                                       "ve", "vn"])  # fmt: skip


def test_the_head_on_pair_is_found_and_the_far_vessel_is_not() -> None:
    found = ais_encounters(_steps(), max_pairs=5)
    assert [(e.own_mmsi, e.target_mmsi) for e in found] == [(111, 222)]
    enc = found[0]
    assert enc.closest_m < 500.0
    tr = enc.tracks
    d = np.hypot(tr.x[:, 1] - tr.x[:, 0], tr.y[:, 1] - tr.y[:, 0])
    assert 30.0 < d.min() < 80.0  # 0.00045 deg of longitude at the equator: ~50 m
    assert tr.names == ("111", "222") and tr.t[0] == 0.0
