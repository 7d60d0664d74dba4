from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from save_odd.runtime import (
    Decision,
    MapeLoop,
    Observation,
    RecordingSystem,
)

from .stream import stream


def open_loop(tmp_path, model, other, config, name="k.sqlite"):
    managed = RecordingSystem()
    loop = MapeLoop.open(
        tmp_path / name,
        model=model,
        managed=managed,
        config=config,
        candidates={"a": model, "b": other},
        controller="a",
    )
    return loop, managed


def test_injected_violation_is_detected_and_adapted(tmp_path, model, other, config):
    loop, managed = open_loop(tmp_path, model, other, config)
    decisions = loop.run(stream())
    before = [d for d in decisions if d.seq < 120]
    assert not any(d.violated for d in before)
    adapt = [d for d in decisions if d.kind == "adapt"]
    assert adapt, "the injected violation must lead to an adaptation"
    first = adapt[0]
    assert first.violated == config.properties
    assert first.situation in first.blocked  # d=low,ttc=short is sunk
    assert first.synthesis is not None and first.synthesis["sinks"]
    assert first.selection is not None and first.selection["choice"] in ("a", "b")
    assert first.values[config.properties[0]] >= 0.5
    assert managed.calls[0] == ("a", ())  # resync at open
    assert managed.calls[-1] == (loop.state.controller, loop.state.blocked)
    assert set(first.blocked) <= set(loop.state.blocked)
    stored = loop.knowledge.decisions()
    assert [d["seq"] for d in stored] == [d.seq for d in decisions if d.kind != "keep"]
    assert Decision.from_dict(stored[0]) == next(d for d in decisions if d.kind != "keep")
    # counted: one transition per consecutive in-stream pair plus each failure
    assert loop.state.transitions == len(loop.knowledge.transitions())
    loop.close()


def test_no_violation_no_decision(tmp_path, model, other, config):
    loop, managed = open_loop(tmp_path, model, other, config)
    decisions = loop.run(stream(n=100, inject_at=10**6))
    assert {d.kind for d in decisions} == {"keep"}
    assert loop.knowledge.decisions() == []
    assert managed.calls == [("a", ())]
    loop.close()


def test_counts_follow_observe_with_forgetting(tmp_path, model, other, config):
    loop, _ = open_loop(tmp_path, model, other, config)
    obs = stream(n=40, inject_at=10**6)
    loop.run(obs)
    expected = model
    prev: dict[int, str] = {}
    for o in obs:
        s = loop.monitor.read(o, None)[0].state
        if o.stream in prev:
            expected = expected.observe(prev[o.stream], s, forgetting=0.9)
        prev[o.stream] = s
    assert np.array_equal(loop.scg.counts, expected.counts)
    assert np.array_equal(loop.knowledge.counts(), expected.counts)
    loop.close()


def test_replayed_sequence_changes_nothing(tmp_path, model, other, config):
    loop, _ = open_loop(tmp_path, model, other, config)
    obs = stream()
    decisions = loop.run(obs)
    counts = loop.scg.counts.copy()
    again = loop.run(obs[:150])
    assert all(d.replayed for d in again)
    assert [d for d in again if d.kind != "replay"] == [
        d for d in decisions[:150] if d.kind != "keep"
    ]
    assert np.array_equal(loop.scg.counts, counts)
    loop.close()


def test_out_of_odd_breaks_the_chain(tmp_path, model, other, config):
    loop, _ = open_loop(tmp_path, model, other, config)
    loop.step(Observation(1, 0.0, values={"d": "low", "ttc_s": 500.0}))
    d = loop.step(Observation(2, 1.0, values={"d": "low", "ttc_s": 5e9}))
    assert d.situation is None and d.kind == "keep"
    loop.step(Observation(3, 2.0, values={"d": "low", "ttc_s": 500.0}))
    assert loop.state.transitions == 0
    kinds = [e.kind for e in loop.knowledge.events()]
    assert kinds == ["situation", "out_of_odd", "situation"]
    assert "outside the ODD" in (loop.knowledge.events()[1].reason or "")
    loop.close()


BAD = [
    ("nan value", Observation(5, 3.0, values={"d": "low", "ttc_s": math.nan}), "NaN"),
    ("nan time", Observation(5, math.nan, values={"d": "low", "ttc_s": 1.0}), "finite"),
    (
        "unknown attribute",
        Observation(5, 3.0, values={"d": "low", "ttc_s": 1.0, "wind": 3}),
        "unknown attribute",
    ),
    ("unknown value", Observation(5, 3.0, values={"d": "dense", "ttc_s": 1.0}), "unknown value"),
    ("backwards", Observation(5, 1.0, values={"d": "low", "ttc_s": 1.0}), "backwards"),
    ("unknown situation", Observation(5, 3.0, situation="s99"), "unknown situation"),
    ("unknown failure", Observation(5, 3.0, situation="s1", failure="f9"), "unknown failure"),
    ("missing attribute", Observation(5, 3.0, values={"d": "low"}), "no 'ttc'"),
]


@pytest.mark.parametrize(("what", "obs", "why"), BAD, ids=[b[0] for b in BAD])
def test_bad_observation_is_rejected_and_logged(
    tmp_path, model, other, config, caplog, what, obs, why
):
    loop, managed = open_loop(tmp_path, model, other, config)
    loop.run(stream(n=4, inject_at=10**6))
    before = (loop.scg.counts.copy(), loop.knowledge.counts(), dict(loop.state.prev))
    state = (loop.state.last_t, loop.state.transitions, loop.state.blocked)
    n_calls = len(managed.calls)
    with caplog.at_level(logging.WARNING, logger="save_odd.runtime"):
        d = loop.step(obs)
    assert d.kind == "reject" and why in (d.reason or "")
    assert why in caplog.text
    assert loop.knowledge.rejection(5) == d.reason
    assert np.array_equal(loop.scg.counts, before[0])
    assert np.array_equal(loop.knowledge.counts(), before[1])
    assert loop.state.prev == before[2]
    assert (loop.state.last_t, loop.state.transitions, loop.state.blocked) == state
    assert len(managed.calls) == n_calls
    # the next good reading continues the chain as if the bad one never came
    loop.step(Observation(6, 3.0, 0, values={"d": "none", "ttc_s": 500.0}))
    assert loop.state.transitions == state[1] + 1
    loop.close()


def test_the_stages_composed_by_hand_decide_as_the_loop(tmp_path, model, other, config):
    """Monitor -> count/learn -> Analyser -> Planner, without the knowledge base."""
    from save_odd.runtime import LoopState, count_transitions, learn

    loop, _ = open_loop(tmp_path, model, other, config)
    decisions = loop.run(stream())
    monitor, analyser, planner = loop.monitor, loop.analyser, loop.planner
    scg, state = model, LoopState(controller="a")
    got = []
    for obs in stream():
        counted = count_transitions(monitor.read(obs, state.last_t), state.prev)
        scg = learn(scg, counted.transitions, config.forgetting)
        kind, plan, analysis = "keep", None, None
        if counted.current is not None:
            checked = scg.with_sinks(state.blocked) if state.blocked else scg
            analysis = analyser.analyse(checked, counted.current, state.violated)
            plan = planner.plan(checked, scg, analysis, state)
            kind = "recovered" if analysis.held_again else "keep"
        if plan is not None:
            kind = plan.kind
            state = LoopState(controller=plan.controller, blocked=plan.blocked, tried=plan.tried)
        state.last_t, state.prev = obs.t, counted.prev
        state.violated = analysis.still_violated if analysis is not None else state.violated
        got.append((kind, state.controller, state.blocked))
    assert got == [(d.kind, d.controller, d.blocked) for d in decisions]
    assert "adapt" in {g[0] for g in got}
    assert np.array_equal(scg.counts, loop.scg.counts)
    loop.close()
