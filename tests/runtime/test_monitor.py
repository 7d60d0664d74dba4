from __future__ import annotations

import math

import pytest

from save_odd.errors import ObservationError, OddSpecError
from save_odd.odd import ODD
from save_odd.runtime import Monitor, MonitorEvent, Observation

IDS = ("s1", "s2", "s3", "s4")


@pytest.fixture
def monitor(odd: ODD) -> Monitor:
    return Monitor(IDS, ("f1",), odd)


def test_raw_values_are_classified(monitor):
    events = monitor.read(Observation(4, 2.5, 1, values={"d": "low", "ttc_s": 20.0}), None)
    assert events == [MonitorEvent(4, 2.5, 1, "situation", "s3")]


@pytest.mark.parametrize("key", ["s3", "d=low,ttc=short"])
def test_a_situation_by_id_or_name(monitor, key):
    assert monitor.read(Observation(1, 0.0, situation=key), None)[0].state == "s3"


def test_a_failure_follows_the_situation(monitor):
    events = monitor.read(Observation(2, 1.0, 0, situation="s3", failure="f1"), 0.5)
    assert [(e.kind, e.state) for e in events] == [("situation", "s3"), ("failure", "f1")]
    assert all((e.seq, e.t, e.stream) == (2, 1.0, 0) for e in events)


def test_outside_the_odd_is_an_event_not_a_rejection(monitor):
    (event,) = monitor.read(Observation(3, 1.0, values={"d": "low", "ttc_s": 5e9}), None)
    assert event.kind == "out_of_odd" and event.state is None
    assert "outside the ODD" in (event.reason or "")


def test_equal_times_are_accepted(monitor):
    assert monitor.read(Observation(3, 1.0, situation="s1"), 1.0)[0].t == 1.0


def test_without_an_odd_only_ids(odd):
    bare = Monitor(IDS, ("f1",))
    assert bare.read(Observation(1, 0.0, situation="s2"), None)[0].state == "s2"
    for obs, why in [
        (Observation(1, 0.0, situation="d=none,ttc=long"), "unknown situation"),
        (Observation(1, 0.0, values={"d": "low", "ttc_s": 1.0}), "need an ODD"),
    ]:
        with pytest.raises(ObservationError, match=why):
            bare.read(obs, None)


def test_the_odd_must_match_the_model(odd):
    with pytest.raises(OddSpecError, match="situations differ"):
        Monitor(("s1", "s2", "s3"), ("f1",), odd)


BAD = [
    ("nan time", Observation(5, math.nan, situation="s1"), "finite"),
    ("inf time", Observation(5, math.inf, situation="s1"), "finite"),
    ("text time", Observation(5, "3", situation="s1"), "finite"),
    ("backwards", Observation(5, 0.5, situation="s1"), "backwards"),
    ("unknown failure", Observation(5, 3.0, situation="s1", failure="f9"), "unknown failure"),
    ("neither", Observation(5, 3.0), "exactly one"),
    ("both", Observation(5, 3.0, situation="s1", values={"d": "low"}), "exactly one"),
    ("unknown situation", Observation(5, 3.0, situation="s99"), "unknown situation"),
    ("nan value", Observation(5, 3.0, values={"d": "low", "ttc_s": math.nan}), "NaN"),
    ("text number", Observation(5, 3.0, values={"d": "low", "ttc_s": "9"}), "not a number"),
    ("bool number", Observation(5, 3.0, values={"d": "low", "ttc_s": True}), "not a number"),
    ("unknown value", Observation(5, 3.0, values={"d": "dense", "ttc_s": 1.0}), "unknown value"),
    ("unknown attr", Observation(5, 3.0, values={"ttc_s": 1.0, "wind": 3}), "unknown attribute"),
    ("missing attribute", Observation(5, 3.0, values={"d": "low"}), "no 'ttc'"),
]


@pytest.mark.parametrize(("what", "obs", "why"), BAD, ids=[b[0] for b in BAD])
def test_bad_observation_is_rejected_with_its_sequence_number(monitor, what, obs, why):
    with pytest.raises(ObservationError, match=why) as info:
        monitor.read(obs, 1.0)
    message = str(info.value)
    assert message.startswith("seq 5: ") and len(message.splitlines()) == 1
