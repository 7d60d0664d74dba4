"""A deterministic observation stream with an injected violation (shared by tests and child)."""

from __future__ import annotations

import numpy as np

from save_odd.runtime import Observation


def stream(n: int = 300, inject_at: int = 120, seed: int = 3) -> list[Observation]:
    """Random readings of two streams; from ``inject_at`` on, d=low,ttc=short always fails."""
    rng = np.random.default_rng(seed)
    out = []
    for seq in range(1, n + 1):
        stream_id = seq % 2
        d = "low" if rng.random() < 0.5 else "none"
        ttc = float(rng.choice([20.0, 500.0]))
        failure = None
        if seq >= inject_at and d == "low" and ttc < 100:
            failure = "f1"
        out.append(
            Observation(seq, seq * 0.5, stream_id, values={"d": d, "ttc_s": ttc}, failure=failure)
        )
    return out
