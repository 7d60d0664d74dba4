from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from save_odd.runtime import Decision
from save_odd.runtime.client import decision_from_json
from save_odd.service.schemas import MAX_VALUES, DecisionOut, ObservationIn, decision_json

names = st.text(min_size=1, max_size=20)
finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e9, max_value=1e9)


@settings(deadline=None, max_examples=60)
@given(
    seq=st.integers(1, 2**53),
    t=finite,
    stream=st.integers(0, 2**40),
    situation=st.none() | names,
    values=st.none() | st.dictionaries(names, st.integers() | finite | st.booleans(), max_size=5),
    failure=st.none() | names,
)
def test_observation_round_trip(seq, t, stream, situation, values, failure):
    obs = ObservationIn(
        seq=seq, t=t, stream=stream, situation=situation, values=values, failure=failure
    ).to_observation()
    assert (obs.seq, obs.t, obs.stream, obs.situation, obs.failure) == (
        seq,
        t,
        stream,
        situation,
        failure,
    )
    assert obs.values == values


@pytest.mark.parametrize(
    "bad",
    [
        {"seq": 1, "t": math.inf},
        {"seq": 1, "t": math.nan},
        {"seq": 2**53 + 1, "t": 0.0},
        {"seq": 1, "t": 2.0**60},
        {"seq": 1, "t": 0.0, "values": {f"v{i}": 1 for i in range(MAX_VALUES + 1)}},
        {"seq": 1, "t": 0.0, "failure": "x" * 201},
    ],
)
def test_bad_observations(bad):
    with pytest.raises(ValidationError):
        ObservationIn.model_validate(bad)


@settings(deadline=None, max_examples=60)
@given(
    kind=st.sampled_from(["keep", "adapt", "unresolved", "recovered", "reject", "replay"]),
    blocked=st.lists(names, max_size=3).map(tuple),
    values=st.dictionaries(names, st.floats(0, 1), max_size=3),
    latency=st.floats(0, 1),
    replayed=st.booleans(),
)
def test_decision_round_trip(kind, blocked, values, latency, replayed):
    d = Decision(
        3,
        1.5,
        2,
        kind,
        situation="s1",
        controller="c",
        blocked=blocked,
        values=values,
        synthesis={"sinks": list(blocked)},
        latency_s=latency,
        replayed=replayed,
    )
    data = decision_json(d)
    DecisionOut.model_validate(data)  # the documented schema
    back = decision_from_json(data)
    assert back == d and back.latency_s == latency and back.replayed is replayed
