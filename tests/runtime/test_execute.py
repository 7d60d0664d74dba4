from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from save_odd.runtime import (
    Decision,
    Knowledge,
    LoopState,
    MonitorEvent,
    Outcome,
    RecordingSystem,
    Transition,
    execute,
)


@pytest.fixture
def kb(tmp_path, model, config):
    with Knowledge.open(
        tmp_path / "k.sqlite",
        config=config,
        states=model.states,
        n_situations=model.n_situations,
        base_counts=model.counts,
        controller="a",
    ) as k:
        yield k


def outcome(seq, kind="keep", *, transitions=0, before=None, controller="a", blocked=()):
    before = before or LoopState(controller="a")
    xs = tuple(Transition(seq, float(seq), 0, "s1", "s2") for _ in range(transitions))
    state = LoopState(
        last_seq=seq,
        last_t=float(seq),
        controller=controller,
        blocked=blocked,
        prev={0: "s2"},
        transitions=before.transitions + transitions,
    )
    events = (MonitorEvent(seq, float(seq), 0, "situation", "s2"),)
    decision = Decision(seq, float(seq), 0, kind, "s2", controller, blocked)
    return Outcome(state, events, xs, decision, lambda: np.full((5, 5), float(seq)))


def snapshots(kb):
    with sqlite3.connect(kb.path) as conn:
        return [r[0] for r in conn.execute("SELECT seq FROM snapshots ORDER BY seq")]


def test_keep_stores_the_observation_but_no_decision(kb):
    managed = RecordingSystem()
    execute(kb, managed, outcome(1, transitions=1))
    assert kb.state.last_seq == 1 and kb.state.prev == {0: "s2"}
    assert kb.decisions() == [] and managed.calls == []
    assert [e.state for e in kb.events()] == ["s2"]
    assert kb.transitions() == [Transition(1, 1.0, 0, "s1", "s2")]


@pytest.mark.parametrize("kind", ["unresolved", "recovered"])
def test_other_decisions_are_stored_not_applied(kb, kind):
    managed = RecordingSystem()
    execute(kb, managed, outcome(1, kind))
    assert [d["kind"] for d in kb.decisions()] == [kind]
    assert managed.calls == []


def test_adapt_is_applied_and_stored(kb):
    managed = RecordingSystem()
    o = outcome(1, "adapt", controller="b", blocked=("s3",))
    execute(kb, managed, o)
    assert managed.calls == [("b", ("s3",))]
    assert kb.decisions() == [o.decision.to_dict()]
    assert (kb.state.controller, kb.state.blocked) == ("b", ("s3",))


class Failing:
    def apply(self, controller, blocked_situations):
        raise RuntimeError("actuator down")


def test_a_failing_apply_stores_nothing(kb, tmp_path, model, config):
    execute(kb, RecordingSystem(), outcome(1, transitions=1))
    with pytest.raises(RuntimeError, match="actuator down"):
        execute(kb, Failing(), outcome(2, "adapt", transitions=1, controller="b"))
    assert kb.state.last_seq == 1 and kb.state.controller == "a"
    assert [e.seq for e in kb.events()] == [1]
    assert len(kb.transitions()) == 1 and kb.decisions() == []
    kb.close()
    with Knowledge.open(
        tmp_path / "k.sqlite",
        config=config,
        states=model.states,
        n_situations=4,
        base_counts=model.counts,
    ) as again:
        assert again.state.last_seq == 1 and again.state.controller == "a"


def test_counts_are_snapshotted_every_snapshot_every_transitions(kb):
    """``snapshot_every`` is 7: a snapshot when the total crosses 7, 14, ..."""
    before = kb.state
    for seq, n in enumerate([3, 3, 0, 2, 5, 1, 1, 9], start=1):
        o = outcome(seq, transitions=n, before=before)
        execute(kb, RecordingSystem(), o)
        before = o.state
    # totals 3, 6, 6, 8 (crosses 7), 13, 14 (crosses 14), 15, 24 (crosses 21)
    assert snapshots(kb) == [0, 4, 6, 8]


def test_no_counts_no_snapshot(kb):
    o = outcome(1, transitions=8)
    execute(kb, RecordingSystem(), Outcome(o.state, o.events, o.transitions, o.decision, None))
    assert snapshots(kb) == [0]
    assert kb.state.transitions == 8
