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


def _head_on(turn_deg: float, start_s: float) -> EncounterTracks:
    """Own ship north, a target 6 km ahead southbound (5 m/s each, 10 s steps); own ship
    alters ``turn_deg`` (+: starboard) at 0.5 deg/s from ``start_s``."""
    t = np.arange(0.0, 700.0, 10.0)
    h = np.radians(np.clip((t - start_s) * 0.5, 0.0, abs(turn_deg)) * np.sign(turn_deg))
    s = np.full_like(t, 5.0)
    x = np.concatenate([[0.0], np.cumsum(10.0 * s[:-1] * np.sin(h[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(10.0 * s[:-1] * np.cos(h[:-1]))])
    return EncounterTracks(
        t=t,
        x=np.stack([x, np.zeros_like(t)], 1),
        y=np.stack([y, 6000.0 - 5.0 * t], 1),  # 600 s apart: no risk at the start
        heading=np.stack([h % (2 * math.pi), np.full_like(t, math.pi)], 1),
        speed=np.stack([s, s], 1),
        length=np.array([30.0, 30.0]),
        names=("own", "target"),
    )


def test_standing_on_into_a_head_on_target_breaks_rule_14() -> None:
    verdict = judge_commonocean(_head_on(0.0, 1e9))
    assert verdict.judge == COMMONOCEAN_JUDGE
    assert verdict.broken["target"] == ("rule 14",)
    assert verdict.to_dict()["violations"] == [
        {"rule": "rule 14", "target": "target", "time_s": None}
    ]


def test_a_starboard_turn_begun_before_the_head_on_situation_keeps_rule_14() -> None:
    assert judge_commonocean(_head_on(40.0, 150.0)).broken["target"] == ()


def test_a_starboard_turn_once_head_on_is_still_flagged() -> None:
    """R_G4 counts a manoeuvre only while the target stays within 5 deg of own heading, which
    a 20 deg alteration ends: the monitor's own behaviour (docs/trials.md), kept as it is."""
    assert judge_commonocean(_head_on(40.0, 200.0)).broken["target"] == ("rule 14",)
