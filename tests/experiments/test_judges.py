"""Comparing the two COLREGs judges: trimming, agreement counts and their interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.experiments.judges import JudgeRow, agreement, one_target, trimmed, wilson_interval
from save_odd.maritime.judge import EncounterTracks


def test_agreement_counts_encounters_and_rules() -> None:
    rows = [
        JudgeRow("a", "t", (("rule 14", 10.0),), ("rule 14",), ()),
        JudgeRow("a", "u", (), (), ()),
        JudgeRow("b", "t", (("rule 15", 5.0),), ("rule 17",), ()),
        JudgeRow("c", "t", (), ("rule 17",), ()),
    ]
    out = agreement(rows)
    assert (out["encounters"], out["agree"], out["agree_rule"]) == (4, 3, 2)
    assert out["ours_breach"] == 2 and out["commonocean_breach"] == 3
    lo, hi = out["agree_ci95"]  # type: ignore[misc]
    assert lo < 0.75 < hi
    assert rows[2].to_dict()["agree"] is True and rows[2].to_dict()["agree_rule"] is False


@settings(deadline=None, max_examples=50)
@given(st.integers(0, 200), st.integers(1, 200))
def test_wilson_interval_contains_the_share(k: int, n: int) -> None:
    k = min(k, n)
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n + 1e-12 and k / n - 1e-12 <= hi <= 1.0


def test_trimmed_keeps_until_after_the_closest_approach() -> None:
    t = np.arange(0.0, 2000.0)
    x = np.stack([np.zeros_like(t), np.zeros_like(t)], 1)
    y = np.stack([5.0 * t, 5000.0 - 5.0 * t], 1)  # closest at t = 500 s
    h = np.stack([np.zeros_like(t), np.full_like(t, math.pi)], 1)
    tr = EncounterTracks(t, x, y, h, np.full_like(x, 5.0), np.array([30.0, 30.0]), ("o", "t"))
    cut = trimmed(tr, 300.0)
    assert cut.t[-1] == pytest.approx(800.0)


def test_one_target_keeps_own_ship_and_each_target_alone() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(5.0)
    x, y, h, s = (rng.random((5, 4)) for _ in range(4))
    valid = rng.random((5, 4)) < 0.7
    tr = EncounterTracks(t, x, y, h, s, np.array([30.0, 40.0, 50.0, 60.0]), ("o", "a", "b", "c"),
                         valid)  # fmt: skip
    parts = one_target(tr)
    assert [p.names for p in parts] == [("o", "a"), ("o", "b"), ("o", "c")]
    for j, part in enumerate(parts, start=1):
        for got, full in ((part.x, x), (part.y, y), (part.heading, h), (part.speed, s)):
            assert np.array_equal(got, full[:, [0, j]])
        assert part.valid is not None and np.array_equal(part.valid, valid[:, [0, j]])
        assert part.length.tolist() == [30.0, 10.0 * (j + 3)]
    assert one_target(EncounterTracks(t, x[:, :1], y[:, :1], h[:, :1], s[:, :1],
                                      np.array([30.0]), ("o",))) == []  # fmt: skip
