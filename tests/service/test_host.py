from __future__ import annotations

import sqlite3
from dataclasses import replace

import numpy as np
import pytest
from support import PROPS, toy_setup, toy_stream

import save_odd.runtime.loop as loop_module
from save_odd.engine import check
from save_odd.runtime import MapeLoop, RecordingSystem
from save_odd.service import LatestSystem, LoopHost


def reference(setup, path, observations):
    loop = MapeLoop.open(
        path,
        model=setup.model,
        managed=RecordingSystem(),
        config=setup.config,
        odd=setup.odd,
        candidates=setup.candidates,
        controller=setup.controller,
    )
    try:
        return loop.run(observations), loop.state
    finally:
        loop.close()


def test_host_decides_as_the_loop_in_process(tmp_path, toy):
    obs = toy_stream()
    expected, st = reference(toy, tmp_path / "ref.sqlite", obs)
    host = LoopHost(toy)
    try:
        got = host.observe(obs[:50]) + host.observe(obs[50:])
        assert got == expected
        assert any(d.kind == "adapt" for d in got)  # the stream does adapt
        state = host.state()
        assert state["blocked"] == list(st.blocked)
        assert state["controller"] == st.controller
        assert state["streams"] == {"0": 200, "1": 199}
        stored = host.decisions()
        assert [d["seq"] for d in stored] == [d.seq for d in expected if d.kind != "keep"]
        assert host.decisions(since=stored[0]["seq"]) == stored[1:]
        assert host.decisions(limit=1) == stored[:1]
    finally:
        host.close()
        host.close()  # again: nothing happens


def test_host_resumes_and_replays(tmp_path):
    setup = toy_setup(tmp_path / "k.sqlite")
    obs = toy_stream()
    host = LoopHost(setup)
    first = host.observe(obs[:120])
    host.close()
    again = LoopHost(setup)
    try:
        assert again.state()["streams"] == {"0": 120, "1": 119}
        replayed = again.observe(obs[100:120])
        assert all(d.replayed for d in replayed)
        for d, old in zip(replayed, first[100:120], strict=True):
            assert d.kind == (old.kind if old.kind != "keep" else "replay")
    finally:
        again.close()


def test_managed_system_keeps_the_last_order(toy):
    host = LoopHost(toy)
    try:
        assert isinstance(host.managed, LatestSystem)
        assert host.managed.controller == "a" and host.managed.applied == 1
        got = host.observe(toy_stream())
        last = [d for d in got if d.kind == "adapt"][-1]
        assert host.managed.blocked == last.blocked
    finally:
        host.close()


@pytest.mark.parametrize("engine", ["native", "storm"])
def test_criticality_is_the_check_the_last_decisions_used(toy, engine):
    # With a cadence of 10 s of observation time the model changes between checks: the
    # answer is the last check (what the decisions were judged on), not the model now.
    config = toy.config.model_copy(update={"check_every": 10.0, "engine": engine})
    setup = replace(toy, config=config)
    host = LoopHost(setup)
    try:
        before = host.criticality()  # nothing checked yet: the model as it starts
        assert before["checked_seq"] is None and before["last_seq"] == 0
        expected = check(host.loop.model, list(PROPS), engine=engine)
        assert [r["values"][PROPS[0]] for r in before["situations"]] == pytest.approx(
            expected.values[:, 0].tolist(), abs=1e-9
        )
        host.observe(toy_stream(197))
        data = host.criticality()
        assert host.criticality() is data  # cached until the next observation
        point = host.loop.checked
        assert point is not None and data["checked_seq"] == point.seq < data["last_seq"] == 197
        assert data["checked_t"] == point.t
        now = check(host.loop.model, list(PROPS), engine=engine)
        assert not np.allclose(now.values, point.result.values)  # the model moved on since
        for i, row in enumerate(data["situations"]):
            assert row["id"] == point.result.situations[i]
            assert row["values"][PROPS[0]] == float(point.result.values[i, 0])
            assert row["criticality"] == float(point.result.criticality[i])
            assert row["blocked"] == (row["id"] in host.loop.state.blocked)
        assert np.isfinite(data["seconds"])
    finally:
        host.close()


def test_model_is_the_online_model_with_sinks(toy):
    host = LoopHost(toy)
    try:
        obs = toy_stream()
        host.observe(obs[:90])  # up to the adaptation that blocks (the next failure lifts it)
        model = host.model()
        assert model["sinks"] == list(host.loop.state.blocked)
        assert model["sinks"]  # the stream blocks a situation
    finally:
        host.close()


def test_check_times_are_reported(toy):
    seen: list[float] = []
    host = LoopHost(toy, on_check=seen.append)
    try:
        host.observe(toy_stream(20))
        assert seen and all(s >= 0 for s in seen)
    finally:
        host.close()


@pytest.mark.parametrize(
    ("sizes", "restart_after"),
    [((1,), None), ((7,), 3), ((50, 1, 13), 1), ((200,), None), ((3, 97), 1)],
    ids=["one by one", "batches of 7, restart", "mixed, restart", "one batch", "uneven, restart"],
)
@pytest.mark.parametrize("resume_every", [None, 5], ids=["default points", "a point every 5"])
def test_cadenced_decisions_do_not_depend_on_batches_or_restarts(
    tmp_path, sizes, restart_after, resume_every, monkeypatch
):
    """check_every > 0: the same stream gives the same decisions however it is delivered."""
    if resume_every is not None:  # restarts start from resume points (runtime/loop.py)
        monkeypatch.setattr(loop_module, "RESUME_EVERY", resume_every)
    base = toy_setup(tmp_path / "ref.sqlite")
    config = base.config.model_copy(update={"check_every": 2.0})
    ref = replace(base, config=config)
    obs = toy_stream()
    expected, _ = reference(ref, tmp_path / "ref.sqlite", obs)
    assert any(d.kind == "adapt" for d in expected)
    setup = replace(ref, knowledge=tmp_path / "k.sqlite")
    host = LoopHost(setup)
    got, i, k = [], 0, 0
    while i < len(obs):
        size = sizes[k % len(sizes)]
        got += host.observe(obs[i : i + size])
        i, k = i + size, k + 1
        if restart_after is not None and k % (restart_after * 5) == 0:
            host.close()
            host = LoopHost(setup)
    try:
        assert got == expected
        stored = [d.to_dict() for d in expected if d.kind != "keep"]
        assert host.loop.knowledge.decisions() == stored
    finally:
        host.close()


def test_a_batch_that_fails_is_stored_not_at_all(tmp_path, toy, monkeypatch):
    """A commit fails after an adaptation of the batch: the batch leaves no trace."""
    obs = toy_stream()
    expected, _ = reference(toy, tmp_path / "ref.sqlite", obs)
    first = next(d.seq for d in expected if d.kind == "adapt")
    host = LoopHost(toy)
    try:
        got = host.observe(obs[: first - 10])
        before = (host.state(), host.decisions(), host.managed.controller, host.managed.blocked)
        commit = host.loop.knowledge.commit

        def flaky(new, **kwargs):
            if kwargs["seq"] == first + 5:
                raise sqlite3.OperationalError("disk I/O error")
            commit(new, **kwargs)

        monkeypatch.setattr(host.loop.knowledge, "commit", flaky)
        applied = host.managed.applied
        with pytest.raises(sqlite3.OperationalError):
            host.observe(obs[first - 10 : first + 20])
        # the batch's adaptations before the failing commit, then the order before them
        adapted = [d for d in expected if d.kind == "adapt" and first - 10 < d.seq < first + 5]
        assert host.managed.applied == applied + len(adapted) + 1
        assert (host.state(), host.decisions()) == before[:2]
        assert (host.managed.controller, host.managed.blocked) == before[2:]
        monkeypatch.undo()
        again = host.observe(obs[first - 10 :])
        assert not any(d.replayed for d in again)  # none of the failed batch was stored
        assert got + again == expected
    finally:
        host.close()
