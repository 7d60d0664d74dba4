"""Resume points: a restart replays only the observations after the last one, the same bits."""

from __future__ import annotations

import logging
import shutil
import sqlite3

import numpy as np
import pytest

import save_odd.runtime.loop as loop_module
from save_odd.runtime import MapeLoop, RecordingSystem

from .stream import stream

EVERY = 17  # observations between resume points in these tests


def open_loop(path, model, other, config):
    return MapeLoop.open(
        path,
        model=model,
        managed=RecordingSystem(),
        config=config,
        candidates={"a": model, "b": other},
        controller="a",
    )


def held(loop: MapeLoop) -> dict:
    """What a restart rebuilds besides the knowledge base, comparable with ``==``."""
    checked = loop.checked
    return {
        "evidence": {
            k: (
                np.asarray(loop.evidence.model(k).counts.matrix()).tolist(),
                loop.evidence.model(k).state(),
            )
            for k in sorted(loop.evidence.started())
        },
        "ledger": loop.sinks.state(),
        "checked": None
        if checked is None
        else (checked.seq, checked.t, checked.result.values.tolist()),
        "state": loop.state,
    }


def without_resume_point(src, dst):
    """A copy of the knowledge base ``src`` at ``dst`` with no resume point (whole replay)."""
    shutil.copy(src, dst)
    conn = sqlite3.connect(dst)
    conn.execute("DELETE FROM resume")
    conn.execute("DELETE FROM resume_counts")
    conn.commit()
    conn.close()


@pytest.fixture
def every(monkeypatch):
    monkeypatch.setattr(loop_module, "RESUME_EVERY", EVERY)
    return EVERY


@pytest.mark.parametrize("check_every", [0.0, 3.0])
@pytest.mark.parametrize("half_life_s", [None, 20.0])
@pytest.mark.parametrize("cut", [16, 18, 60, 121, 122, 200, 299])
def test_a_restart_from_a_resume_point_makes_the_same_decisions(
    tmp_path, model, other, config, every, check_every, half_life_s, cut
):
    cfg = config.model_copy(update={"check_every": check_every, "half_life_s": half_life_s})
    obs = stream()
    ref = open_loop(tmp_path / "ref.sqlite", model, other, cfg)
    expected = ref.run(obs)
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    got = loop.run(obs[:cut])
    loop.close()
    without_resume_point(tmp_path / "k.sqlite", tmp_path / "whole.sqlite")
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    point, why = loop.knowledge.resume_point()
    assert why is None
    if cut >= 2 * every:  # a point was written (at a check), and the restart starts from it
        assert point is not None and cut - 2 * every < point.seq <= cut
    whole = open_loop(tmp_path / "whole.sqlite", model, other, cfg)
    assert whole.knowledge.resume_point() == (None, None)
    assert held(loop) == held(whole)  # the short replay rebuilds what the whole one does
    got += loop.run(obs[cut:])
    assert got == expected
    assert loop.knowledge.decisions() == ref.knowledge.decisions()
    assert held(loop) == held(ref)
    for x in (loop, whole, ref):
        x.close()


def test_resume_points_keep_the_replay_short(tmp_path, model, other, config, every):
    cfg = config.model_copy(update={"check_every": 3.0})
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    loop.run(stream(n=300))
    loop.close()
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    point, _ = loop.knowledge.resume_point()
    assert point is not None and point.seq > 300 - 2 * every
    assert len(loop.knowledge.events(point.seq)) < 2 * every * 2  # what the restart read
    loop.close()


@pytest.mark.parametrize(
    "damage",
    [
        'UPDATE resume SET payload = \'{"format": "save-odd-resume/0"}\'',
        'UPDATE resume SET payload = \'{"format": "save-odd-resume/1", "models": 3}\'',
        "UPDATE resume SET payload = '[1, 2]'",
        "UPDATE resume SET payload = 'not json'",
        "UPDATE resume_counts SET counts = x'00ff'",
        "UPDATE resume_counts SET name = 'model:nobody' WHERE name = 'model:a'",
        "UPDATE resume SET seq = 100000",
        "DELETE FROM resume_counts",
        # the last stored count (dense or CSR: the values come last) made NaN, then -1
        "UPDATE resume_counts SET counts = "
        "CAST(substr(counts, 1, length(counts) - 8) || x'000000000000F87F' AS BLOB)",
        "UPDATE resume_counts SET counts = "
        "CAST(substr(counts, 1, length(counts) - 8) || x'000000000000F0BF' AS BLOB)",
        "UPDATE resume SET payload = "
        'replace(payload, \'"blocked_s": \', \'"blocked_s": NaN, "x": \')',
        "UPDATE resume SET payload = replace(payload, '\"at\": [', '\"at\": [1, 2, ')",
        "UPDATE resume SET payload = replace(payload, '\"row_t\": [[', '\"row_t\": [[4, NaN], [')",
        "UPDATE resume SET payload = replace(payload, '\"row_t\": [[', '\"row_t\": [[99, 1.0], [')",
    ],
)
def test_a_damaged_resume_point_is_said_and_the_whole_log_replayed(
    tmp_path, model, other, config, every, caplog, damage
):
    cfg = config.model_copy(update={"check_every": 3.0})
    obs = stream()
    ref = open_loop(tmp_path / "ref.sqlite", model, other, cfg)
    ref.run(obs)
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    loop.run(obs[:150])
    loop.close()
    conn = sqlite3.connect(tmp_path / "k.sqlite")
    conn.execute(damage)
    conn.commit()
    conn.close()
    with caplog.at_level(logging.WARNING, logger="save_odd.runtime"):
        loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    said = [r.getMessage() for r in caplog.records if "replaying the whole log" in r.getMessage()]
    assert len(said) == 1 and "resume point" in said[0] and "\n" not in said[0]
    loop.run(obs[150:])
    assert loop.knowledge.decisions() == ref.knowledge.decisions()
    assert held(loop) == held(ref)
    loop.close()
    ref.close()


def test_a_failed_batch_takes_its_resume_point_back(tmp_path, model, other, config, every):
    cfg = config.model_copy(update={"check_every": 3.0})
    obs = stream()
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    loop.run(obs[:10])
    bad = [*obs[10:60], obs[59]]  # a batch whose last observation repeats: the batch is refused

    class Refused(Exception):
        pass

    def refuse(_events):
        if loop.knowledge.state.last_seq >= 59:
            raise Refused

    loop.step_listeners.append(refuse)
    with pytest.raises(Refused):
        loop.run_batch(bad)
    loop.step_listeners.clear()
    assert loop.knowledge.resume_point() == (None, None)
    loop.run_batch(obs[10:60])
    point, _ = loop.knowledge.resume_point()
    assert point is not None and point.seq > 10
    loop.close()


def test_a_resume_point_at_an_adaptation_keeps_the_check_due(
    tmp_path, model, other, config, monkeypatch
):
    """A point written where the loop adapted must say the next check is due at once."""
    monkeypatch.setattr(loop_module, "RESUME_EVERY", 1)  # a point at every check
    cfg = config.model_copy(update={"check_every": 3.0})
    obs = stream()
    ref = open_loop(tmp_path / "ref.sqlite", model, other, cfg)
    expected = ref.run(obs)
    adapted = [d.seq for d in expected if d.kind == "adapt"][:3]
    assert adapted
    for cut in adapted:
        path = tmp_path / f"k{cut}.sqlite"
        loop = open_loop(path, model, other, cfg)
        got = loop.run(obs[:cut])
        loop.close()
        loop = open_loop(path, model, other, cfg)
        point, _ = loop.knowledge.resume_point()
        assert point is not None and point.seq == cut  # the adapting step was checked
        got += loop.run(obs[cut:])
        assert got == expected
        assert held(loop) == held(ref)
        loop.close()
    ref.close()


def test_a_base_without_its_first_snapshot_is_one_line(tmp_path, model, other, config):
    from save_odd.errors import KnowledgeError

    cfg = config.model_copy(update={"check_every": 3.0})
    loop = open_loop(tmp_path / "k.sqlite", model, other, cfg)
    loop.run(stream(n=40))
    loop.close()
    conn = sqlite3.connect(tmp_path / "k.sqlite")
    conn.execute("DELETE FROM snapshots WHERE seq = 0")
    conn.commit()
    conn.close()
    with pytest.raises(KnowledgeError) as info:
        open_loop(tmp_path / "k.sqlite", model, other, cfg)
    assert "no snapshot of the counts it started from" in str(info.value)
    assert len(str(info.value).splitlines()) == 1
