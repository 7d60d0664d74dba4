"""The commonocean-rules adapter: skipped, saying why, where the judge is not installed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from save_odd.maritime.judge import EncounterTracks
from save_odd.maritime.judge_commonocean import (
    COMMONOCEAN_JUDGE,
    commonocean_available,
    judge_commonocean,
)

pytestmark = pytest.mark.skipif(
    not commonocean_available(),
    reason="commonocean-rules (module `rules`) is not installed: `make judge-deps` installs it",
)


def _head_on(turn_deg: float) -> EncounterTracks:
    t = np.arange(0.0, 500.0, 10.0)
    h = np.where(t >= 60.0, math.radians(turn_deg), 0.0)
    s = np.full_like(t, 5.0)
    x = np.concatenate([[0.0], np.cumsum(10.0 * s[:-1] * np.sin(h[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(10.0 * s[:-1] * np.cos(h[:-1]))])
    return EncounterTracks(
        t=t,
        x=np.stack([x, np.zeros_like(t)], 1),
        y=np.stack([y, 3000.0 - 5.0 * t], 1),
        heading=np.stack([h % (2 * math.pi), np.full_like(t, math.pi)], 1),
        speed=np.stack([s, s], 1),
        length=np.array([30.0, 30.0]),
        names=("own", "target"),
    )


def test_standing_on_into_a_head_on_target_breaks_rule_14() -> None:
    verdict = judge_commonocean(_head_on(0.0))
    assert verdict.judge == COMMONOCEAN_JUDGE
    assert "rule 14" in verdict.broken["target"]


def test_a_bold_early_starboard_turn_keeps_rule_14() -> None:
    assert "rule 14" not in judge_commonocean(_head_on(40.0)).broken["target"]
