from __future__ import annotations

import json
import math
import sqlite3
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.errors import KnowledgeError
from save_odd.runtime import (
    FORMAT,
    Knowledge,
    LoopState,
    MapeLoop,
    MonitorEvent,
    RecordingSystem,
    Transition,
)

from .conftest import base_counts

STATES = ("s1", "s2", "s3", "s4", "f1")


def open_kb(path, config, *, states=STATES, base=None, controller="a"):
    return Knowledge.open(
        path,
        config=config,
        states=states,
        n_situations=4,
        base_counts=base_counts() if base is None else base,
        controller=controller,
    )


def store(kb, seq, transitions=(), *, prev=None, decision=None, counts=None, apply=None):
    """Commit one observation the way the loop does (its events, transitions and state)."""
    xs = tuple(Transition(seq, float(seq), 0, a, b) for a, b in transitions)
    new = LoopState(
        last_seq=seq,
        last_t=float(seq),
        controller=kb.state.controller,
        blocked=kb.state.blocked,
        prev=dict(kb.state.prev) if prev is None else prev,
        transitions=kb.state.transitions + len(xs),
    )
    events = [MonitorEvent(seq, float(seq), 0, "situation", xs[-1].dst if xs else "s1")]
    kb.commit(
        new, seq=seq, events=events, transitions=xs, decision=decision, counts=counts, apply=apply
    )
    return new


def decision(seq, kind="adapt"):
    return {
        "seq": seq,
        "t": float(seq),
        "stream": 0,
        "kind": kind,
        "controller": "b",
        "blocked": ["s3"],
        "values": {"p": 0.7},
    }


def observed(counts, transitions, lam):
    """The counts after ``AugmentedSCG.observe``'s operations (row times lambda, plus one)."""
    out = np.array(counts, dtype=np.float64)
    for a, b in transitions:
        i, j = STATES.index(a), STATES.index(b)
        out[i] *= lam
        out[i, j] += 1.0
    return out


# -- opening and creating ---------------------------------------------------------------------


def test_a_new_base_holds_the_design_counts(tmp_path, config):
    path = tmp_path / "run" / "deep" / "k.sqlite"  # folders are created
    with open_kb(path, config) as kb:
        assert kb.path == path and path.is_file()
        assert kb.state == LoopState(controller="a")
        assert np.array_equal(kb.counts(), base_counts())
        assert kb.states == STATES and kb.n_situations == 4 and kb.config == config
        assert kb.events() == [] and kb.transitions() == [] and kb.decisions() == []
    with sqlite3.connect(path) as conn:
        meta = dict(conn.execute("SELECT key, value FROM meta"))
        assert json.loads(meta["format"]) == FORMAT
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert [r[0] for r in conn.execute("SELECT seq FROM snapshots")] == [0]


def test_reopening_resumes_the_stored_state(tmp_path, config):
    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:
        store(kb, 1, prev={0: "s1", 1: None})
        store(kb, 2, [("s1", "s3"), ("s3", "f1")], prev={0: None, 1: None}, decision=decision(2))
        store(kb, 3, prev={0: "s2", 1: None})
        state, counts, events = kb.state, kb.counts(), kb.events()
    # the stored state wins over the arguments (other controller, other base counts)
    with open_kb(path, config, base=np.zeros((5, 5)), controller="z") as again:
        assert again.state == state
        assert again.state.prev == {0: "s2", 1: None}
        assert np.array_equal(again.counts(), counts)
        assert again.events() == events
        assert again.decision(2) == decision(2)
        assert again.transitions() == [
            Transition(2, 2.0, 0, "s1", "s3"),
            Transition(2, 2.0, 0, "s3", "f1"),
        ]


def garbage(path: Path) -> None:
    path.write_bytes(b"this is not an SQLite database, it only has a name like one" * 20)


def meta_set(key: str, value: str):
    def edit(path: Path) -> None:
        with sqlite3.connect(path) as conn:
            conn.execute("UPDATE meta SET value = ? WHERE key = ?", (value, key))

    return edit


def meta_drop(key: str):
    def edit(path: Path) -> None:
        with sqlite3.connect(path) as conn:
            conn.execute("DELETE FROM meta WHERE key = ?", (key,))

    return edit


BROKEN = [
    ("not sqlite", garbage, {}, "not a usable knowledge base"),
    ("format", meta_set("format", '"save-odd-knowledge/0"'), {}, "knowledge format"),
    ("states", None, {"states": ("s1", "s2", "s3", "s9", "f1")}, "another model"),
    ("config", None, {"forgetting": 0.5}, "another configuration"),
    ("stored config", meta_set("config", '{"alpha": -1}'), {}, "alpha: Input should be"),
    ("missing key", meta_drop("last_seq"), {}, "damaged knowledge base"),
    ("bad json", meta_set("blocked", "["), {}, "damaged knowledge base"),
    ("bad number", meta_set("last_seq", '"many"'), {}, "damaged knowledge base"),
]


@pytest.mark.parametrize(("what", "edit", "change", "why"), BROKEN, ids=[b[0] for b in BROKEN])
def test_a_base_of_something_else_is_refused_in_one_line(tmp_path, config, what, edit, change, why):
    path = tmp_path / "k.sqlite"
    if what != "not sqlite":
        open_kb(path, config).close()
    if edit is not None:
        edit(path)
    states = change.pop("states", STATES)
    cfg = config.model_copy(update=change)
    with pytest.raises(KnowledgeError, match=why) as info:
        open_kb(path, cfg, states=states)
    message = str(info.value)
    assert message.startswith(str(path)) and len(message.splitlines()) == 1


def test_base_counts_of_the_wrong_shape(tmp_path, config):
    with pytest.raises(KnowledgeError, match=r"shape \(4, 4\), expected \(5, 5\)"):
        open_kb(tmp_path / "k.sqlite", config, base=np.zeros((4, 4)))


def test_reopen_with_other_config_is_refused(tmp_path, model, other, config):
    def open_loop(cfg):
        return MapeLoop.open(
            tmp_path / "k.sqlite",
            model=model,
            managed=RecordingSystem(),
            config=cfg,
            candidates={"a": model, "b": other},
            controller="a",
        )

    open_loop(config).close()
    with pytest.raises(KnowledgeError, match="another configuration"):
        open_loop(config.model_copy(update={"forgetting": 0.5}))


# -- the counts: snapshot plus log ------------------------------------------------------------


def test_counts_are_the_latest_snapshot_plus_the_later_log(tmp_path, config):
    lam = config.forgetting
    marker = np.arange(25, dtype=np.float64).reshape(5, 5)  # not what the log would give
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        store(kb, 1, [("s1", "s2")])
        assert np.array_equal(kb.counts(), observed(base_counts(), [("s1", "s2")], lam))
        store(kb, 2, [("s2", "s3")], counts=marker)
        assert np.array_equal(kb.counts(), marker)  # the snapshot replaces the replay before it
        store(kb, 3, [("s3", "s3"), ("s3", "f1")])
        assert np.array_equal(kb.counts(), observed(marker, [("s3", "s3"), ("s3", "f1")], lam))


PAIRS = st.lists(
    st.tuples(st.sampled_from(STATES[:4]), st.sampled_from(STATES)), min_size=1, max_size=5
)


@settings(
    deadline=None, max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(PAIRS, max_size=12), st.integers(1, 6))
def test_replayed_counts_are_bit_identical_to_observe(config, readings, every):
    """Whatever the snapshots, the counts read back equal ``AugmentedSCG.observe``'s exactly."""
    from save_odd.scg import AugmentedSCG

    cfg = config.model_copy(update={"snapshot_every": every})
    scg = AugmentedSCG.from_counts(base_counts(), situations=STATES[:4], failures=["f1"])
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "k.sqlite"
        with open_kb(path, cfg) as kb:
            for seq, pairs in enumerate(readings, start=1):
                for a, b in pairs:
                    scg = scg.observe(a, b, forgetting=cfg.forgetting)
                total = kb.state.transitions + len(pairs)
                snap = scg.counts if total // every > kb.state.transitions // every else None
                store(kb, seq, pairs, counts=snap)
                assert np.array_equal(kb.counts(), scg.counts)
        with open_kb(path, cfg) as again:  # a restart reads the same bits
            assert np.array_equal(again.counts(), scg.counts)
            assert again.state.transitions == sum(len(p) for p in readings)


# -- writing: one transaction per observation -------------------------------------------------


def test_a_failing_apply_rolls_the_observation_back(tmp_path, config):
    def fail() -> None:
        raise RuntimeError("actuator down")

    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:
        store(kb, 1, [("s1", "s2")])
        before = (kb.state, kb.counts(), kb.events(), kb.transitions())
        with pytest.raises(RuntimeError):
            store(kb, 2, [("s2", "s3")], decision=decision(2), counts=np.ones((5, 5)), apply=fail)
        assert (kb.state, kb.events(), kb.transitions()) == (before[0], before[2], before[3])
        assert np.array_equal(kb.counts(), before[1]) and kb.decision(2) is None
        store(kb, 2, [("s2", "s4")])  # the same sequence number goes through afterwards
    with open_kb(path, config) as again:
        assert again.state.last_seq == 2 and len(again.transitions()) == 2


def test_apply_runs_inside_the_transaction(tmp_path, config):
    seen: list[int] = []
    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:

        def apply() -> None:  # another reader does not see the observation yet
            with sqlite3.connect(path) as conn:
                seen.append(conn.execute("SELECT COUNT(*) FROM decisions").fetchone()[0])

        store(kb, 1, decision=decision(1), apply=apply)
        assert seen == [0] and kb.decision(1) == decision(1)


def test_rejection_stores_only_the_event_and_last_seq(tmp_path, config):
    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:
        store(kb, 1, prev={0: "s1"})
        kb.reject(seq=2, t=math.nan, stream=0, reason="seq 2: ttc_s is NaN")
        kb.reject(seq=3, t=4.0, stream=1, reason="seq 3: time goes backwards")
        assert kb.state.last_seq == 3 and kb.state.last_t == 1.0
        assert kb.rejection(2) == "seq 2: ttc_s is NaN" and kb.rejection(1) is None
        assert kb.decision(2) is None
        rejected = [e for e in kb.events() if e.kind == "rejected"]
        assert [e.seq for e in rejected] == [2, 3] and math.isnan(rejected[0].t)
        assert rejected[1].t == 4.0
    with open_kb(path, config) as again:
        assert again.state.last_seq == 3  # a restarted loop skips the rejected readings too
        assert again.state.last_t == 1.0 and again.state.prev == {0: "s1"}
        assert again.rejection(3) == "seq 3: time goes backwards"


def test_last_seq_only_grows_with_committed_observations(tmp_path, config):
    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:
        for seq in (1, 2, 5):
            store(kb, seq)
            assert kb.state.last_seq == seq
        with pytest.raises(sqlite3.IntegrityError):  # a stored number cannot be stored again
            store(kb, 5)
        assert kb.state.last_seq == 5 and [e.seq for e in kb.events()] == [1, 2, 5]
    for _ in range(2):  # reopening is idempotent
        with open_kb(path, config) as again:
            assert again.state.last_seq == 5


def test_decisions_in_sequence_order(tmp_path, config):
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        store(kb, 1, decision=decision(1, "unresolved"))
        store(kb, 2)
        store(kb, 3, decision=decision(3))
        assert [d["seq"] for d in kb.decisions()] == [1, 3]
        assert kb.decision(2) is None and kb.decision(3) == decision(3)


def test_decisions_after_a_seq_and_at_most_a_limit(tmp_path, config):
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        for seq in range(1, 11):
            store(kb, seq, decision=decision(seq) if seq % 2 else None)
        assert [d["seq"] for d in kb.decisions(4)] == [5, 7, 9]
        assert [d["seq"] for d in kb.decisions(4, limit=2)] == [5, 7]
        assert kb.decisions(9) == []
        assert kb.decisions(10**40) == [] and kb.events(10**40) == [] == kb.transitions(10**40)
        assert len(kb.decisions(0, limit=10**40)) == 5


def test_client_seqs_of_many_loop_seqs(tmp_path, config):
    """Read in chunks by index: more loop seqs than one statement may name."""
    from save_odd.runtime.knowledge import Receipt

    n = 1_234
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        kb.stage_receipts([Receipt(k % 3, 10 * k, k, "") for k in range(1, n + 1)])
        with kb.batch():
            for seq in range(1, n + 1):
                store(kb, seq)
        wanted = list(range(n + 50, 0, -1))  # some never received
        got = kb.client_seqs(wanted)
        assert got == {k: 10 * k for k in range(1, n + 1)}
        assert kb.client_seqs([]) == {} and kb.client_seqs([7, 7]) == {7: 70}


def test_export_jsonl_interleaves_events_and_decisions(tmp_path, config):
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        store(kb, 1, decision=decision(1))
        kb.reject(seq=2, t=math.nan, stream=0, reason="bad")
        store(kb, 3)
        out = kb.export_jsonl(tmp_path / "events.jsonl")
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [(r["type"], r["seq"]) for r in rows] == [
        ("event", 1),
        ("decision", 1),
        ("event", 2),
        ("event", 3),
    ]
    assert rows[2]["t"] is None and rows[2]["kind"] == "rejected"
    assert rows[1] == {"type": "decision", **decision(1)}


def test_close_checkpoints_and_is_idempotent(tmp_path, config):
    path = tmp_path / "k.sqlite"
    kb = open_kb(path, config)
    store(kb, 1, [("s1", "s2")])
    kb.close()
    kb.close()
    wal = path.with_name(path.name + "-wal")
    assert not wal.exists() or wal.stat().st_size == 0
    with sqlite3.connect(path) as conn:  # everything is in the main file
        assert conn.execute("SELECT COUNT(*) FROM transitions").fetchone()[0] == 1


def test_full_synchronous_works_alike(tmp_path, config):
    full = config.model_copy(update={"synchronous": "FULL"})
    with open_kb(tmp_path / "k.sqlite", full) as kb:
        store(kb, 1, [("s1", "s2")])
        assert np.array_equal(kb.counts(), observed(base_counts(), [("s1", "s2")], 0.9))
    with pytest.raises(KnowledgeError, match="another configuration"):
        open_kb(tmp_path / "k.sqlite", config)


# -- writing: one transaction per batch -------------------------------------------------------


def dump(path):
    """Every row of every table, read by another connection (what a restart would find)."""
    with sqlite3.connect(path) as conn:
        tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        return {t: sorted(conn.execute(f"SELECT * FROM {t}").fetchall()) for t in tables}


def test_a_batch_stores_what_the_observations_one_by_one_store(tmp_path, config):
    one, many = tmp_path / "one.sqlite", tmp_path / "many.sqlite"
    readings = [[("s1", "s2")], [], [("s2", "s3"), ("s3", "f1")], [("s4", "s4")]]
    with open_kb(one, config) as kb:
        for seq, pairs in enumerate(readings, start=1):
            store(kb, seq, pairs, prev={0: "s1", 1: f"s{seq}"}, decision=decision(seq))
        kb.reject(seq=5, t=5.0, stream=0, reason="bad")
        state = kb.state
    with open_kb(many, config) as kb:
        with kb.batch():
            for seq, pairs in enumerate(readings, start=1):
                store(kb, seq, pairs, prev={0: "s1", 1: f"s{seq}"}, decision=decision(seq))
                assert kb.decision(seq) == decision(seq)  # the batch reads its own writes
            kb.reject(seq=5, t=5.0, stream=0, reason="bad")
        assert kb.state == state
    assert dump(many) == dump(one)
    with open_kb(many, config) as again:
        assert again.state == state


def test_a_batch_is_invisible_to_other_readers_until_it_ends(tmp_path, config):
    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:
        with kb.batch():
            store(kb, 1, [("s1", "s2")], decision=decision(1))
            store(kb, 2, [("s2", "s3")], decision=decision(2))
            assert dump(path)["decisions"] == [] and dump(path)["transitions"] == []
        assert len(dump(path)["decisions"]) == 2


@pytest.mark.parametrize("fail_at", [1, 2, 3])
def test_a_failing_batch_stores_nothing_and_keeps_the_state(tmp_path, config, fail_at):
    path = tmp_path / "k.sqlite"
    with open_kb(path, config) as kb:
        store(kb, 1, [("s1", "s2")], prev={0: "s2"})
        before, rows, counts = kb.state, dump(path), kb.counts()

        def fail() -> None:
            raise RuntimeError("actuator down")

        with pytest.raises(RuntimeError), kb.batch():
            for k, seq in enumerate((2, 3, 4), start=1):
                kb_apply = fail if k == fail_at else None
                store(
                    kb, seq, [("s2", "s3")], prev={0: "s3"}, decision=decision(seq), apply=kb_apply
                )
                if k == 2:
                    kb.reject(seq=10 + seq, t=9.0, stream=1, reason="bad")
            raise RuntimeError("after the last observation")
        assert kb.state == before and kb.state.last_seq == 1
        assert dump(path) == rows and np.array_equal(kb.counts(), counts)
        assert kb.decision(2) is None and kb.rejection(13) is None
        store(kb, 2, [("s2", "s4")])  # the same numbers go through afterwards
    with open_kb(path, config) as again:
        assert again.state.last_seq == 2 and again.state.prev == {0: "s2"}


def test_batches_do_not_nest(tmp_path, config):
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        with kb.batch(), pytest.raises(KnowledgeError, match="already open"), kb.batch():
            pass  # pragma: no cover
        store(kb, 1)  # the outer batch ended normally
        assert kb.state.last_seq == 1


# -- sparse snapshots ---------------------------------------------------------------------------

BIG = (*(f"s{i + 1}" for i in range(400)), "f1", "f2")
"""A model big and sparse enough that its counts are stored as CSR."""


def sparse_base(seed: int = 0):
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(400), 4)
    cols = rng.integers(0, len(BIG), rows.size)
    return sp.csr_array(
        (rng.integers(1, 30, rows.size).astype(float), (rows, cols)), shape=(len(BIG),) * 2
    )


def open_big(path, config, base):
    return Knowledge.open(
        path, config=config, states=BIG, n_situations=400, base_counts=base, controller="a"
    )


def replayed_dense(counts, pairs, lam):
    out = np.array(counts, dtype=np.float64)
    for a, b in pairs:
        i, j = BIG.index(a), BIG.index(b)
        out[i] *= lam
        out[i, j] += 1.0
    return out


BIG_PAIRS = st.lists(
    st.tuples(st.sampled_from(BIG[:6]), st.sampled_from(BIG[:8] + BIG[-2:])),
    min_size=1,
    max_size=5,
)


@settings(
    deadline=None, max_examples=20, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(BIG_PAIRS, max_size=10), st.integers(1, 6), st.integers(0, 2**16))
def test_sparse_snapshots_replay_bit_identically_and_survive_a_restart(
    config, readings, every, seed
):
    import scipy.sparse as sp

    cfg = config.model_copy(update={"snapshot_every": every})
    base = sparse_base(seed)
    expected = base.toarray()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "k.sqlite"
        with open_big(path, cfg, base) as kb:
            for seq, pairs in enumerate(readings, start=1):
                xs = tuple(Transition(seq, float(seq), 0, a, b) for a, b in pairs)
                expected = replayed_dense(expected, pairs, cfg.forgetting)
                total = kb.state.transitions + len(xs)
                snap = (
                    sp.csr_array(expected)
                    if total // every > kb.state.transitions // every
                    else None
                )
                new = LoopState(last_seq=seq, last_t=float(seq), controller="a", transitions=total)
                kb.commit(new, seq=seq, events=[], transitions=xs, decision=None, counts=snap)
                got = kb.counts()
                assert isinstance(got, sp.csr_array)
                assert np.array_equal(got.toarray(), expected)
        with open_big(path, cfg, base) as again:  # a restart reads the same bits
            got = again.counts()
            assert isinstance(got, sp.csr_array) and np.array_equal(got.toarray(), expected)
        with sqlite3.connect(path) as conn:  # sparse blobs: a few entries per row, not n^2
            sizes = [len(b) for (b,) in conn.execute("SELECT counts FROM snapshots")]
        conn.close()
        assert max(sizes) < 8 * len(BIG) * 10


def test_old_dense_snapshots_still_read(tmp_path, config):
    """A base written before sparse snapshots holds the n^2 values: it reads as before."""
    base = sparse_base(3)
    path = tmp_path / "k.sqlite"
    with open_big(path, config, base) as kb:
        store_big = Transition(1, 1.0, 0, "s1", "s2")
        kb.commit(
            LoopState(last_seq=1, last_t=1.0, controller="a", transitions=1),
            seq=1,
            events=[],
            transitions=[store_big],
            decision=None,
        )
    with sqlite3.connect(path) as conn:
        conn.execute(
            "UPDATE snapshots SET counts = ? WHERE seq = 0",
            (np.ascontiguousarray(base.toarray(), dtype="<f8").tobytes(),),
        )
    conn.close()
    with open_big(path, config, base) as kb:
        got = kb.counts()
        assert isinstance(got, np.ndarray)
        assert np.array_equal(got, replayed_dense(base.toarray(), [("s1", "s2")], 0.9))


@pytest.mark.parametrize("blob", [b"", b"SOCSR\x01\x00\x00", b"\x00" * 12])
def test_damaged_snapshots_are_one_line(tmp_path, config, blob):
    path = tmp_path / "k.sqlite"
    open_big(path, config, sparse_base()).close()
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE snapshots SET counts = ? WHERE seq = 0", (blob,))
    conn.close()
    with (
        open_big(path, config, sparse_base()) as kb,
        pytest.raises(KnowledgeError, match=r"k\.sqlite: snapshot 0: damaged counts"),
    ):
        kb.counts()


def test_dense_models_keep_dense_snapshots(tmp_path, config):
    with open_kb(tmp_path / "k.sqlite", config) as kb:
        assert isinstance(kb.counts(), np.ndarray)
    with sqlite3.connect(tmp_path / "k.sqlite") as conn:
        (blob,) = conn.execute("SELECT counts FROM snapshots").fetchone()
    conn.close()
    assert blob == np.ascontiguousarray(base_counts(), dtype="<f8").tobytes()
