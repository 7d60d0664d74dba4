from __future__ import annotations

import itertools
import logging
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.runtime import (
    Analyser,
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
    # the stream keeps failing out of the blocked s3 (nothing keeps it out): the block is not
    # kept, so the loop escalates and lifts it, and never blocks it again
    lifted = [d for d in decisions if d.reason and "block not kept" in d.reason]
    assert lifted and "s3" not in lifted[0].blocked
    assert "s3" in loop.sinks.unkeepable and loop.sinks.blocked_failures >= 1
    assert "s3" not in loop.state.blocked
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
    from save_odd.runtime import LoopState, SinkLedger, count_transitions, learn

    loop, _ = open_loop(tmp_path, model, other, config)
    decisions = loop.run(stream())
    monitor, analyser, planner = loop.monitor, loop.analyser, loop.planner
    scgs, state, ledger = {"a": model, "b": other}, LoopState(controller="a"), SinkLedger()
    got = []
    for obs in stream():
        events = monitor.read(obs, state.last_t)
        counted = count_transitions(events, state.prev)
        c = state.controller
        scgs[c] = learn(scgs[c], counted.transitions, config.forgetting)  # its own evidence
        failed_from = ledger.observe(events, state.blocked)
        not_kept = tuple(s for s in failed_from if s not in ledger.unkeepable)
        kind, plan, analysis = "keep", None, None
        if counted.current is not None:
            scg = scgs[c]
            checked = scg.with_sinks(state.blocked) if state.blocked else scg
            analysis = analyser.analyse(checked, counted.current, state.violated)
            if not_kept:
                plan = planner.escalate(state, not_kept, counted.current, dict(scgs))
                ledger.unkeepable.update(not_kept)
            else:
                plan = planner.plan(checked, scg, analysis, state, dict(scgs), ledger.unkeepable)
            kind = "recovered" if analysis.held_again else "keep"
        if plan is not None:
            kind = plan.kind
            state = LoopState(controller=plan.controller, blocked=plan.blocked, tried=plan.tried)
        state.last_t, state.prev = obs.t, counted.prev
        state.violated = analysis.still_violated if analysis is not None else state.violated
        got.append((kind, state.controller, state.blocked))
    assert got == [(d.kind, d.controller, d.blocked) for d in decisions]
    assert "adapt" in {g[0] for g in got}
    assert np.array_equal(scgs[state.controller].counts, loop.scg.counts)
    loop.close()


# -- cadence: check_every ---------------------------------------------------------------------


def checked_at(loop, observations):
    """Step through ``observations``; the decisions and the seqs where the model was checked."""
    decisions, seqs = [], []
    for obs in observations:
        decisions.append(loop.step(obs))
        if loop.checked is not None and loop.checked.seq == obs.seq:
            seqs.append(obs.seq)
    return decisions, seqs


def expected_checks(loop, observations, decisions, every):
    """The cadence's rule, written out once more: first, failure, after adapt, every ``every``.

    Only a model changed since the last check (a counted transition, an adaptation) is checked.
    """
    counted = {x.seq for x in loop.knowledge.transitions()}
    seqs, last, forced, stale = [], None, False, False
    for obs, d in zip(observations, decisions, strict=True):
        stale = stale or obs.seq in counted
        if d.situation is None:
            continue
        failed = obs.failure is not None and obs.seq in counted
        if last is None or (stale and (failed or forced or obs.t - last >= every)):
            seqs.append(obs.seq)
            last, forced, stale = obs.t, False, False
        if d.kind == "adapt":
            forced = stale = True
    return seqs


def test_check_every_zero_checks_after_every_change(tmp_path, model, other, config):
    loop, _ = open_loop(tmp_path, model, other, config)
    obs = stream()
    decisions, seqs = checked_at(loop, obs)
    counted = {x.seq for x in loop.knowledge.transitions()}
    adapted = {d.seq for d in decisions if d.kind == "adapt"}
    # the first reading, then every one that counted a transition or follows an adaptation
    assert seqs == [o.seq for o in obs if o.seq == 1 or o.seq in counted or o.seq - 1 in adapted]
    assert len(seqs) > 250 and adapted
    loop.close()


@pytest.mark.parametrize("every", [1.0, 2.0, 7.5])
def test_check_every_checks_on_its_cadence(tmp_path, model, other, config, every):
    cfg = config.model_copy(update={"check_every": every})
    loop, _ = open_loop(tmp_path, model, other, cfg)
    obs = stream()
    decisions, seqs = checked_at(loop, obs)
    assert seqs == expected_checks(loop, obs, decisions, every)
    assert len(seqs) < len(obs) / (2 * every) + sum(o.failure is not None for o in obs) + 10
    assert "adapt" in {d.kind for d in decisions}, "the violation is still detected"
    loop.close()


def test_between_checks_the_last_check_judges(tmp_path, model, other, config):
    cfg = config.model_copy(update={"check_every": 5.0})
    loop, _ = open_loop(tmp_path, model, other, cfg)
    judged = 0
    for obs in stream(n=100, inject_at=10**6):
        d = loop.step(obs)
        assert loop.checked is not None
        result = loop.checked.result
        i = result.situations.index(d.situation)
        assert d.values == {p: float(result.values[i, j]) for j, p in enumerate(cfg.properties)}
        judged += loop.checked.seq != obs.seq
    assert judged > 70  # most readings were judged on an earlier check
    loop.close()


def test_a_failure_and_an_adaptation_force_a_check(tmp_path, model, other, config):
    cfg = config.model_copy(update={"check_every": 1e6})
    loop, _ = open_loop(tmp_path, model, other, cfg)
    obs = stream()
    decisions, seqs = checked_at(loop, obs)
    failures = [o.seq for o in obs if o.failure is not None]
    assert failures and set(failures) <= set(seqs)
    adapted = [d.seq for d in decisions if d.kind == "adapt"]
    assert adapted
    for seq in adapted:  # the next reading with a situation is checked
        assert min(s for s in seqs if s > seq) == seq + 1
    assert seqs == expected_checks(loop, obs, decisions, 1e6)
    loop.close()


@pytest.mark.parametrize("cut", [1, 57, 119, 121, 122, 123, 200, 299])
def test_a_restart_anywhere_makes_the_same_decisions(tmp_path, model, other, config, cut):
    cfg = config.model_copy(update={"check_every": 3.0})
    obs = stream()
    ref, _ = open_loop(tmp_path, model, other, cfg, name="ref.sqlite")
    expected = ref.run(obs)
    loop, _ = open_loop(tmp_path, model, other, cfg)
    got = loop.run(obs[:cut])
    loop.close()
    loop, _ = open_loop(tmp_path, model, other, cfg)
    got += loop.run(obs[cut:])
    assert got == expected
    assert loop.knowledge.decisions() == ref.knowledge.decisions()
    assert loop.state == ref.state
    assert loop.checked == ref.checked
    assert np.array_equal(loop.checked.result.values, ref.checked.result.values)
    assert {d.kind for d in expected} >= {"adapt", "keep"}
    loop.close()
    ref.close()


def test_a_restart_restores_the_last_check(tmp_path, model, other, config):
    cfg = config.model_copy(update={"check_every": 3.0})
    obs = stream()
    loop, _ = open_loop(tmp_path, model, other, cfg)
    for o in obs[:130]:
        loop.step(o)
    before = loop.checked
    assert before is not None and before.seq < 130  # the restart falls between checks
    loop.close()
    again, _ = open_loop(tmp_path, model, other, cfg)
    assert again.checked == before
    assert np.array_equal(again.checked.result.values, before.result.values)
    assert np.array_equal(again.checked.result.violated, before.result.violated)
    again.close()


def test_resuming_with_other_design_counts_is_one_line(tmp_path, model, other, config):
    from save_odd.errors import KnowledgeError

    cfg = config.model_copy(update={"check_every": 3.0})
    loop, _ = open_loop(tmp_path, model, other, cfg)
    loop.run(stream(n=20))
    loop.close()
    with pytest.raises(KnowledgeError) as info:
        open_loop(tmp_path, other, model, cfg)
    assert "design-time counts differ" in str(info.value)
    assert len(str(info.value).splitlines()) == 1


def test_another_check_every_is_another_configuration(tmp_path, model, other, config):
    from save_odd.errors import KnowledgeError

    loop, _ = open_loop(tmp_path, model, other, config)
    loop.run(stream(n=10))
    loop.close()
    with pytest.raises(KnowledgeError, match="another configuration"):
        open_loop(tmp_path, model, other, config.model_copy(update={"check_every": 1.0}))


def test_a_failed_execute_takes_the_counts_back(tmp_path, model, other, config):
    cfg = config.model_copy(update={"check_every": 3.0})

    class Refusing(RecordingSystem):
        def apply(self, controller, blocked_situations):
            if blocked_situations:
                raise RuntimeError("actuator down")
            super().apply(controller, blocked_situations)

    loop = MapeLoop.open(
        tmp_path / "k.sqlite",
        model=model,
        managed=Refusing(),
        config=cfg,
        candidates={"a": model, "b": other},
        controller="a",
    )
    obs = stream()
    failed = None
    for o in obs:
        try:
            loop.step(o)
        except RuntimeError:
            failed = o
            break
    assert failed is not None
    assert np.array_equal(loop.scg.counts, loop.knowledge.counts())
    fresh, _ = open_loop(tmp_path / "fresh", model, other, cfg)
    fresh.run([o for o in obs if o.seq < failed.seq])
    assert np.array_equal(loop.scg.counts, fresh.scg.counts)
    assert loop.checked == fresh.checked
    loop.close()
    fresh.close()


# -- batches: one transaction, the same decisions ----------------------------------------------


@pytest.mark.parametrize("every", [0.0, 3.0])
@pytest.mark.parametrize("size", [1, 7, 50, 300])
def test_batches_decide_as_one_by_one(tmp_path, model, other, config, every, size):
    cfg = config.model_copy(update={"check_every": every})
    obs = stream()
    ref, ref_managed = open_loop(tmp_path, model, other, cfg, name="ref.sqlite")
    expected = ref.run(obs)
    loop, managed = open_loop(tmp_path, model, other, cfg)
    got = []
    for i in range(0, len(obs), size):
        got += loop.run_batch(obs[i : i + size])
    assert got == expected and {d.kind for d in expected} >= {"adapt", "keep"}
    assert loop.knowledge.decisions() == ref.knowledge.decisions()
    assert loop.state == ref.state and loop.checked == ref.checked
    assert np.array_equal(loop.knowledge.counts(), ref.knowledge.counts())
    assert managed.calls == ref_managed.calls
    assert loop.run_batch(obs[100:140]) == ref.run(obs[100:140])  # replays alike
    loop.close()
    ref.close()


@settings(
    deadline=None, max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cuts=st.lists(st.integers(1, 299), max_size=6), every=st.sampled_from([0.0, 3.0]))
def test_any_batching_with_restarts_decides_as_one_by_one(model, other, config, cuts, every):
    cfg = config.model_copy(update={"check_every": every})
    obs = stream()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ref, _ = open_loop(tmp, model, other, cfg, name="ref.sqlite")
        expected = ref.run(obs)
        got = []
        bounds = [0, *sorted(set(cuts)), len(obs)]
        for k, (a, b) in enumerate(itertools.pairwise(bounds)):
            loop, _ = open_loop(tmp, model, other, cfg)  # a restart before every batch
            got += loop.run_batch(obs[a:b]) if k % 2 == 0 else loop.run(obs[a:b])
            state, checked = loop.state, loop.checked
            loop.close()
        assert got == expected
        assert state == ref.state and checked == ref.checked
        ref.close()


def test_a_failing_batch_leaves_the_loop_as_before(tmp_path, model, other, config):
    """A check fails after an adaptation inside the batch: nothing of the batch remains."""
    cfg = config.model_copy(update={"check_every": 3.0})
    obs = stream()
    ref, _ = open_loop(tmp_path, model, other, cfg, name="ref.sqlite")
    expected = ref.run(obs)
    first = next(d.seq for d in expected if d.kind == "adapt")

    @dataclass(frozen=True)
    class Failing(Analyser):
        armed: list[bool] = field(default_factory=lambda: [True])

        def check(self, scg):
            if self.armed[0] and scg.sinks:  # the first check after the adaptation
                raise RuntimeError("checker crashed")
            return super().check(scg)

    loop, managed = open_loop(tmp_path, model, other, cfg)
    failing = Failing(cfg.properties, cfg.engine, cfg.aggregation)
    loop.analyser = failing
    got = loop.run_batch(obs[: first - 20])
    before = (loop.state, loop.checked, loop.knowledge.decisions(), loop.knowledge.events())
    counts = loop.knowledge.counts()
    with pytest.raises(RuntimeError, match="checker crashed"):
        loop.run_batch(obs[first - 20 : first + 30])
    assert (loop.state, loop.checked) == before[:2]
    assert (loop.knowledge.decisions(), loop.knowledge.events()) == before[2:]
    assert np.array_equal(loop.knowledge.counts(), counts)
    assert np.array_equal(loop.scg.counts, counts)
    assert managed.calls[-2][1] and managed.calls[-1] == (before[0].controller, before[0].blocked)
    failing.armed[0] = False  # the same batch resent, then the rest
    got += loop.run_batch(obs[first - 20 : first + 30]) + loop.run_batch(obs[first + 30 :])
    assert got == expected
    assert loop.state == ref.state and loop.checked == ref.checked
    assert loop.knowledge.decisions() == ref.knowledge.decisions()
    loop.close()
    ref.close()


def test_time_runs_per_stream(tmp_path, model, other, config):
    # Two vessels whose clocks are 5 s apart: both accepted; each is held to its own clock.
    loop, _ = open_loop(tmp_path, model, other, config)
    ok = {"d": "low", "ttc_s": 500.0}
    assert loop.step(Observation(1, 10.0, 0, values=ok)).kind != "reject"
    assert loop.step(Observation(2, 5.0, 1, values=ok)).kind != "reject"  # its own clock
    assert loop.step(Observation(3, 6.0, 1, values=ok)).kind != "reject"
    late = loop.step(Observation(4, 9.0, 0, values=ok))  # behind stream 0's own 10 s
    assert late.kind == "reject" and "backwards on stream 0 (9 < 10)" in (late.reason or "")
    assert loop.state.clock == {0: 10.0, 1: 6.0} and loop.state.last_t == 10.0
    loop.close()
    again, _ = open_loop(tmp_path, model, other, config)  # the clocks survive a restart
    try:
        assert again.state.clock == {0: 10.0, 1: 6.0}
        back = again.step(Observation(5, 5.5, 1, values=ok))
        assert back.kind == "reject" and "on stream 1 (5.5 < 6)" in (back.reason or "")
        assert again.step(Observation(6, 6.0, 1, values=ok)).kind != "reject"
    finally:
        again.close()
