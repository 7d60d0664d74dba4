"""The project's COLREGs judge on made-up tracks whose right answer is known."""

from __future__ import annotations

import math

import numpy as np

from save_odd.maritime.judge import EncounterTracks, judge_tracks


def _tracks(
    own_turn_deg: float, *, target: str = "head-on", at_s: float = 100.0
) -> EncounterTracks:
    """Own ship north at 5 m/s, turning ``own_turn_deg`` (+ starboard) at ``at_s``."""
    t = np.arange(0.0, 600.0)
    h0 = np.zeros_like(t)
    turn = np.clip((t - at_s) / 10.0, 0.0, 1.0) * math.radians(own_turn_deg)
    h = h0 + turn
    s = np.full_like(t, 5.0)
    x = np.concatenate([[0.0], np.cumsum(s[:-1] * np.sin(h[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(s[:-1] * np.cos(h[:-1]))])
    if target == "head-on":
        tx, ty, th = np.zeros_like(t), 3000.0 - 5.0 * t, np.full_like(t, math.pi)
    else:  # crossing from starboard, heading west: own ship gives way
        tx, ty, th = 1500.0 - 5.0 * t, np.full_like(t, 1500.0), np.full_like(t, 1.5 * math.pi)
    return EncounterTracks(
        t=t,
        x=np.stack([x, tx], 1),
        y=np.stack([y, ty], 1),
        heading=np.stack([h % (2 * math.pi), th], 1),
        speed=np.stack([s, np.full_like(t, 5.0)], 1),
        length=np.array([30.0, 30.0]),
        names=("own", "target"),
    )


def test_head_on_without_action_is_a_rule_14_breach() -> None:
    v = judge_tracks(_tracks(0.0))
    assert [(x.rule, x.target) for x in v.violations] == [("rule 14", "target")]
    assert v.encounters[0].kind == "head-on" and v.encounters[0].role == "give-way"


def test_head_on_with_an_early_starboard_turn_is_kept() -> None:
    v = judge_tracks(_tracks(35.0, at_s=70.0))
    assert v.encounters and not v.violations


def test_a_port_turn_in_a_head_on_encounter_is_a_breach() -> None:
    v = judge_tracks(_tracks(-35.0, at_s=70.0))
    assert v.violations and v.violations[0].detail == "altered course to port"


def test_crossing_give_way_without_action_is_a_rule_15_breach() -> None:
    v = judge_tracks(_tracks(0.0, target="crossing"))
    assert [x.rule for x in v.violations] == ["rule 15"]
    assert v.to_dict()["violations"][0]["encounter"] == "crossing give-way"


def test_far_or_diverging_targets_are_no_encounter() -> None:
    tr = _tracks(0.0)
    far = EncounterTracks(tr.t, tr.x + np.array([0.0, 5000.0]), tr.y, tr.heading, tr.speed,
                          tr.length, tr.names)  # fmt: skip
    assert judge_tracks(far).encounters == ()
