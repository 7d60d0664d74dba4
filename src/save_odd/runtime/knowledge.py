"""Knowledge: the loop's state in SQLite (WAL mode), one transaction per observation or batch."""

from __future__ import annotations

import fcntl
import json
import os
import sqlite3
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from save_odd.errors import KnowledgeError, SaveOddError
from save_odd.io.closing import Closing
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.runtime.config import RuntimeConfig
from save_odd.runtime.counts import counted_row
from save_odd.runtime.events import MonitorEvent
from save_odd.scg.model import storage_layout

__all__ = [
    "FORMAT",
    "Counts",
    "Knowledge",
    "LoopState",
    "Receipt",
    "ResumePoint",
    "Transition",
    "WriterLock",
    "consistency",
]

Counts: TypeAlias = "npt.NDArray[np.float64] | sp.csr_array"
"""Transition counts as the model stores them: dense, or CSR when sparse."""

FORMAT = "save-odd-knowledge/1"
"""Version tag stored in the knowledge base."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS streams (stream INTEGER PRIMARY KEY, prev TEXT);
CREATE TABLE IF NOT EXISTS clocks (stream INTEGER PRIMARY KEY, t REAL NOT NULL);
CREATE TABLE IF NOT EXISTS transitions (
    seq INTEGER NOT NULL, k INTEGER NOT NULL, t REAL NOT NULL, stream INTEGER NOT NULL,
    src TEXT NOT NULL, dst TEXT NOT NULL, PRIMARY KEY (seq, k));
CREATE TABLE IF NOT EXISTS snapshots (
    seq INTEGER PRIMARY KEY, transitions INTEGER NOT NULL, counts BLOB NOT NULL);
CREATE TABLE IF NOT EXISTS events (
    seq INTEGER NOT NULL, k INTEGER NOT NULL, t REAL, stream INTEGER NOT NULL,
    kind TEXT NOT NULL, state TEXT, reason TEXT, PRIMARY KEY (seq, k));
CREATE TABLE IF NOT EXISTS received (
    stream INTEGER NOT NULL, seq INTEGER NOT NULL, loop_seq INTEGER NOT NULL,
    digest TEXT NOT NULL, PRIMARY KEY (stream, seq));
CREATE TABLE IF NOT EXISTS decisions (
    seq INTEGER PRIMARY KEY, t REAL NOT NULL, stream INTEGER NOT NULL, kind TEXT NOT NULL,
    controller TEXT, blocked TEXT NOT NULL, payload TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS received_by_loop_seq ON received (loop_seq);
CREATE TABLE IF NOT EXISTS resume (seq INTEGER PRIMARY KEY, payload TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS resume_counts (name TEXT PRIMARY KEY, counts BLOB NOT NULL);
"""


@dataclass(frozen=True)
class ResumePoint:
    """What the loop holds besides the knowledge base, as it was after observation ``seq``.

    A restart starts from it and replays only the observations after ``seq``, so it costs
    the same whatever the log's length (:meth:`MapeLoop.open <save_odd.runtime.loop.MapeLoop>`
    decides what ``payload`` and ``counts`` hold; the knowledge base only keeps them).

    Attributes:
        seq: The last observation it includes.
        payload: Plain JSON data.
        counts: Named count matrices (dense or CSR).
    """

    seq: int
    payload: dict[str, Any]
    counts: dict[str, Counts] = field(repr=False)


@dataclass(frozen=True)
class Transition:
    """One counted transition ``src -> dst`` of a stream."""

    seq: int
    t: float
    stream: int
    src: str
    dst: str


@dataclass(frozen=True)
class Receipt:
    """An observation a client sent: its own ``(stream, seq)``, the loop's seq, its content.

    Attributes:
        stream: The client's stream.
        seq: The client's sequence number on that stream.
        loop_seq: The sequence number the loop processed it under.
        digest: A digest of its content (empty: unknown, a base from before receipts).
    """

    stream: int
    seq: int
    loop_seq: int
    digest: str


@dataclass
class LoopState:
    """The loop's state besides the counts, as last committed.

    Attributes:
        last_seq: Highest observation sequence number processed (0: none).
        last_t: The fleet's clock: the latest timestamp accepted from any stream.
        controller: The controller in force (None: the design-time one).
        blocked: Situations the managed system must not enter.
        violated: Properties detected violated that have not held again since.
        tried: ``situation|prop,prop`` triggers planned for since ``blocked`` last changed.
        prev: Last situation of each stream (None after a failure or an out-of-ODD reading).
        transitions: Transitions counted so far.
        switched_t: When the controller last changed (None: never), for the dwell.
        clock: Each stream's own clock: the timestamp of its last accepted observation
            (time runs per stream; a stream never seen has none yet).
    """

    last_seq: int = 0
    last_t: float | None = None
    controller: str | None = None
    blocked: tuple[str, ...] = ()
    violated: tuple[str, ...] = ()
    tried: tuple[str, ...] = ()
    prev: dict[int, str | None] = field(default_factory=dict)
    transitions: int = 0
    switched_t: float | None = None
    clock: dict[int, float] = field(default_factory=dict)

    def meta(self) -> dict[str, str]:
        """The ``meta`` rows (JSON values)."""
        return {
            "last_seq": json.dumps(self.last_seq),
            "last_t": json.dumps(self.last_t),
            "controller": json.dumps(self.controller),
            "blocked": json.dumps(list(self.blocked)),
            "violated": json.dumps(list(self.violated)),
            "tried": json.dumps(list(self.tried)),
            "transitions": json.dumps(self.transitions),
            "switched_t": json.dumps(self.switched_t),
        }


class Knowledge(Closing):
    """The knowledge base of one run: counts (snapshot plus log), controller, sinks, events.

    Each observation is stored in one transaction (:meth:`commit`): its events, its counted
    transitions, the decision taken and the new state. A process killed at any point leaves
    either all of it or none, so a restarted loop skips exactly the observations already
    stored (their sequence numbers) and loses none. Inside :meth:`batch`, every observation of
    the block is stored in the block's one transaction instead: all of them or none.

    Use :meth:`open`; close with :meth:`close` (or as a context manager).
    """

    def __init__(
        self,
        conn: sqlite3.Connection,
        path: Path,
        config: RuntimeConfig,
        states: tuple[str, ...],
        n_situations: int,
        state: LoopState,
        lock: WriterLock | None = None,
    ) -> None:
        self._conn = conn
        self._lock = lock
        self.path = path
        self.config = config
        self.states = states
        self.n_situations = n_situations
        self.state = state
        self._index = {s: i for i, s in enumerate(states)}
        self._closed = False
        self._before: LoopState | None = None  # the state before the open batch (None: none)
        self._receipts: list[Receipt] = []  # written with the next batch

    # -- opening ------------------------------------------------------------------------------
    @classmethod
    def open(
        cls,
        path: str | Path,
        *,
        config: RuntimeConfig,
        states: Sequence[str],
        n_situations: int,
        base_counts: npt.ArrayLike | sp.sparray,
        controller: str | None = None,
    ) -> Knowledge:
        """Open (or create) the knowledge base at ``path``.

        A new base stores ``base_counts`` (the pre-deployment counts, dense or any scipy.sparse)
        as its first snapshot and ``controller`` as the one in force. An existing base must have
        the same states and configuration; its stored state wins over the arguments.

        Raises:
            SaveOddError: The file is not a knowledge base of this model and configuration.
        """
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        lock = WriterLock(p)
        try:
            states_t = tuple(states)
            try:
                conn = sqlite3.connect(p, isolation_level=None, check_same_thread=False)
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute(f"PRAGMA synchronous={config.synchronous}")
                conn.executescript(_SCHEMA)
            except sqlite3.DatabaseError as exc:
                raise KnowledgeError(f"{p}: not a usable knowledge base ({exc})") from None
            meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
            if not meta:
                state = _create(conn, config, states_t, n_situations, base_counts, controller)
                return cls(conn, p, config, states_t, n_situations, state, lock)
            state = _stored_state(conn, p, meta, config, states_t)
            try:
                found = consistency(conn, state)
            except sqlite3.DatabaseError as exc:
                found = [f"unreadable ({exc})"]
            if found:
                conn.close()
                raise KnowledgeError(f"{p}: inconsistent knowledge base: {'; '.join(found)}")
            return cls(conn, p, config, states_t, n_situations, state, lock)
        except BaseException:  # no base opened: nobody holds the lock
            lock.release()
            raise

    def close(self) -> None:
        """Checkpoint the WAL and close the connection (again: nothing happens)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        finally:
            self._conn.close()
            if self._lock is not None:
                self._lock.release()

    def summary(self) -> str:
        """What the base holds, checked consistent when it was opened (one line)."""
        st = self.state
        return (
            f"{self.path}: {st.transitions} transitions, last seq {st.last_seq}, "
            f"{len(st.blocked)} blocked, consistent"
        )

    # -- the counts ---------------------------------------------------------------------------
    def counts(self) -> Counts:
        """The counts now: the latest snapshot plus every transition logged after it.

        Dense when the snapshot is dense, CSR when it is sparse: the replay touches only the
        rows of the logged transitions and never builds a dense matrix.
        """
        seq, blob = self._conn.execute(
            "SELECT seq, counts FROM snapshots ORDER BY seq DESC LIMIT 1"
        ).fetchone()
        counts = _from_blob(blob, len(self.states), f"{self.path}: snapshot {seq}")
        lam = self.config.forgetting
        rows = self._conn.execute(
            "SELECT src, dst FROM transitions WHERE seq > ? ORDER BY seq, k", (seq,)
        )
        pairs = [(self._index[src], self._index[dst]) for src, dst in rows]
        if isinstance(counts, np.ndarray):
            for i, j in pairs:
                counts[i] *= lam  # the same operations, in the same order, as observe
                counts[i, j] += 1.0
            return counts
        return _replay_sparse(counts, pairs, lam)

    def first_counts(self) -> Counts:
        """The counts the knowledge base started from (its first snapshot, the design time)."""
        row = self._conn.execute("SELECT counts FROM snapshots WHERE seq = 0").fetchone()
        if row is None:
            raise KnowledgeError(f"{self.path}: no snapshot of the counts it started from")
        return _from_blob(row[0], len(self.states), f"{self.path}: snapshot 0")

    # -- the loop's resume point ------------------------------------------------------------------
    def save_resume(self, point: ResumePoint) -> None:
        """Keep ``point`` instead of any earlier one (in the open batch's transaction, if any).

        Raises:
            KnowledgeError: ``point`` is not of the last observation stored.
        """
        if point.seq != self.state.last_seq:
            raise KnowledgeError(
                f"{self.path}: a resume point must be of the last observation "
                f"({self.state.last_seq}), not of {point.seq}"
            )
        conn = self._conn
        with self._transaction():
            conn.execute("DELETE FROM resume")
            conn.execute("DELETE FROM resume_counts")
            conn.execute(
                "INSERT INTO resume VALUES (?, ?)",
                (point.seq, json.dumps(point.payload, allow_nan=False)),
            )
            conn.executemany(
                "INSERT INTO resume_counts VALUES (?, ?)",
                [(name, _to_blob(c)) for name, c in point.counts.items()],
            )

    def resume_point(self) -> tuple[ResumePoint | None, str | None]:
        """The stored resume point, or None and why it cannot be used (None: none stored)."""
        conn = self._conn
        try:
            row = conn.execute("SELECT seq, payload FROM resume ORDER BY seq DESC LIMIT 1")
            found = row.fetchone()
        except sqlite3.DatabaseError as exc:
            return None, f"resume point unreadable ({exc})"
        if found is None:
            return None, None
        seq = int(found[0])
        if seq > self.state.last_seq:
            return None, f"resume point at seq {seq} is past the last observation"
        try:
            payload = json.loads(found[1])
            if not isinstance(payload, dict):
                return None, f"resume point at seq {seq} is not a JSON object"
            counts = {
                str(name): _from_blob(blob, len(self.states), f"resume counts {name!r}")
                for name, blob in conn.execute("SELECT name, counts FROM resume_counts")
            }
        except (
            ValueError,
            RecursionError,
            KnowledgeError,
            TypeError,
            sqlite3.DatabaseError,
        ) as exc:
            return None, f"resume point at seq {seq} unreadable ({exc})"
        return ResumePoint(seq, payload, counts), None

    # -- writing ------------------------------------------------------------------------------
    def commit(
        self,
        new: LoopState,
        *,
        seq: int,
        events: Sequence[MonitorEvent],
        transitions: Sequence[Transition],
        decision: dict[str, Any] | None,
        counts: Counts | None = None,
        apply: Callable[[], None] | None = None,
    ) -> None:
        """Store one observation's events, transitions, decision and the new state atomically.

        Args:
            new: The state after this observation (``last_seq`` must be ``seq``).
            seq: The observation's sequence number.
            events: Its Monitor events.
            transitions: Its counted transitions.
            decision: The decision to log (None: nothing decided).
            counts: Counts to snapshot with it (None: no snapshot).
            apply: Called inside the transaction, before it commits (Execute): if it raises,
                nothing is stored.
        """
        conn = self._conn
        with self._transaction():
            conn.executemany(
                "INSERT INTO events VALUES (?, ?, ?, ?, ?, ?, ?)",
                [
                    (e.seq, k, e.t, e.stream, e.kind, e.state, e.reason)
                    for k, e in enumerate(events)
                ],
            )
            conn.executemany(
                "INSERT INTO transitions VALUES (?, ?, ?, ?, ?, ?)",
                [(x.seq, k, x.t, x.stream, x.src, x.dst) for k, x in enumerate(transitions)],
            )
            if decision is not None:
                conn.execute(
                    "INSERT INTO decisions VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (
                        seq,
                        decision["t"],
                        decision["stream"],
                        decision["kind"],
                        decision["controller"],
                        json.dumps(decision["blocked"]),
                        json.dumps(decision, allow_nan=False),
                    ),
                )
            if counts is not None:
                conn.execute(
                    "INSERT INTO snapshots VALUES (?, ?, ?)",
                    (seq, new.transitions, _to_blob(counts)),
                )
            if self._before is None:  # in a batch, the state rows are written once, at its end
                self._write_state(self.state, new)
            if apply is not None:
                apply()
        self.state = new

    def reject(self, *, seq: int, t: float, stream: int, reason: str) -> None:
        """Log a rejected observation: only its event and ``last_seq`` are stored."""
        t_value = t if isinstance(t, int | float) and np.isfinite(t) else float("nan")
        with self._transaction():
            self._conn.execute(
                "INSERT INTO events VALUES (?, 0, ?, ?, 'rejected', NULL, ?)",
                (seq, None if np.isnan(t_value) else t_value, stream, reason),
            )
            if self._before is None:
                self._conn.execute(
                    "UPDATE meta SET value = ? WHERE key = 'last_seq'", (json.dumps(seq),)
                )
        self.state = replace(self.state, last_seq=seq)

    @contextmanager
    def batch(self) -> Iterator[None]:
        """Store every :meth:`commit` and :meth:`reject` of the block in one transaction.

        All of them or none: the transaction commits when the block ends, and when the block
        raises (or the commit fails) it is rolled back and :attr:`state` is put back as it was
        before the block. The state rows (``meta``, ``streams``) are written once, at the end.
        Reads inside the block see the block's own writes.

        Raises:
            KnowledgeError: A batch is already open (batches do not nest).
        """
        if self._before is not None:
            raise KnowledgeError(f"{self.path}: a batch is already open (batches do not nest)")
        before = self.state
        conn = self._conn
        conn.execute("BEGIN IMMEDIATE")
        self._before = before
        try:
            yield
            self._write_state(before, self.state)
            if self._receipts:
                conn.executemany(
                    "INSERT INTO received VALUES (?, ?, ?, ?)",
                    [(r.stream, r.seq, r.loop_seq, r.digest) for r in self._receipts],
                )
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            self.state = before
            raise
        finally:
            self._before = None
            self._receipts = []

    # -- what clients sent (the service's own sequence numbers) -------------------------------
    def stage_receipts(self, receipts: Sequence[Receipt]) -> None:
        """Store ``receipts`` in the transaction of the next :meth:`batch` (dropped with it)."""
        self._receipts = list(receipts)

    def receipt(self, stream: int, seq: int) -> Receipt | None:
        """What was received as ``seq`` of ``stream`` (None: nothing)."""
        row = self._conn.execute(
            "SELECT loop_seq, digest FROM received WHERE stream = ? AND seq = ?", (stream, seq)
        ).fetchone()
        return None if row is None else Receipt(stream, seq, int(row[0]), str(row[1]))

    def last_received(self) -> dict[int, int]:
        """The highest sequence number received of each stream.

        A base written before receipts were kept gets one per stored observation first, with
        no digest (any content resent under such a number is taken for the same).
        """
        conn = self._conn
        if conn.execute("SELECT 1 FROM received LIMIT 1").fetchone() is None:
            with self._transaction():
                conn.execute(
                    "INSERT OR IGNORE INTO received "
                    "SELECT stream, seq, seq, '' FROM events GROUP BY seq"
                )
        rows = conn.execute("SELECT stream, MAX(seq) FROM received GROUP BY stream")
        return {int(a): int(b) for a, b in rows}

    def client_seqs(self, loop_seqs: Sequence[int]) -> dict[int, int]:
        """The client's sequence number of each of ``loop_seqs`` received (others: absent).

        Read by index, a few hundred at a time: the cost is that of ``loop_seqs``, not of the log.
        """
        out: dict[int, int] = {}
        wanted = sorted({int(s) for s in loop_seqs})
        for at in range(0, len(wanted), 500):
            chunk = wanted[at : at + 500]
            rows = self._conn.execute(
                "SELECT loop_seq, seq FROM received WHERE loop_seq IN "
                f"({', '.join('?' * len(chunk))})",
                chunk,
            )
            out.update((int(a), int(b)) for a, b in rows)
        return out

    @contextmanager
    def _transaction(self) -> Iterator[None]:
        """One transaction of its own, or nothing more inside an open :meth:`batch`."""
        if self._before is not None:
            yield
            return
        with _transaction(self._conn):
            yield

    def _write_state(self, old: LoopState, new: LoopState) -> None:
        """Write the ``streams`` and ``meta`` rows that differ between ``old`` and ``new``."""
        conn = self._conn
        changed = {s: p for s, p in new.prev.items() if old.prev.get(s, "?") != p}
        if changed:
            conn.executemany("INSERT OR REPLACE INTO streams VALUES (?, ?)", list(changed.items()))
        ticked = [(s, t) for s, t in new.clock.items() if old.clock.get(s) != t]
        if ticked:
            conn.executemany("INSERT OR REPLACE INTO clocks VALUES (?, ?)", ticked)
        before = old.meta()  # only the rows that change: most commits move two
        moved = {k: v for k, v in new.meta().items() if before.get(k) != v}
        conn.executemany("UPDATE meta SET value = ? WHERE key = ?", _flip(moved))

    # -- reading ------------------------------------------------------------------------------
    def decision(self, seq: int) -> dict[str, Any] | None:
        """The decision logged for observation ``seq`` (None when none was)."""
        row = self._conn.execute("SELECT payload FROM decisions WHERE seq = ?", (seq,)).fetchone()
        return None if row is None else dict(json.loads(row[0]))

    def rejection(self, seq: int) -> str | None:
        """Why observation ``seq`` was rejected (None when it was not)."""
        row = self._conn.execute(
            "SELECT reason FROM events WHERE seq = ? AND kind = 'rejected'", (seq,)
        ).fetchone()
        return None if row is None else str(row[0])

    def decisions(self, after: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        """The logged decisions after sequence number ``after`` (at most ``limit``), in order."""
        rows = self._conn.execute(
            "SELECT payload FROM decisions WHERE seq > ? ORDER BY seq LIMIT ?",
            (_sql_int(after), -1 if limit is None else _sql_int(limit)),
        )
        return [dict(json.loads(r[0])) for r in rows]

    def events(self, after: int = 0) -> list[MonitorEvent]:
        """Every Monitor event after sequence number ``after``, in sequence order."""
        rows = self._conn.execute(
            "SELECT seq, t, stream, kind, state, reason FROM events WHERE seq > ? ORDER BY seq, k",
            (_sql_int(after),),
        )
        return [
            MonitorEvent(int(s), float("nan") if t is None else float(t), int(st), k, state, r)
            for s, t, st, k, state, r in rows
        ]

    def transitions(self, after: int = 0) -> list[Transition]:
        """Every counted transition after sequence number ``after``, in order."""
        rows = self._conn.execute(
            "SELECT seq, t, stream, src, dst FROM transitions WHERE seq > ? ORDER BY seq, k",
            (_sql_int(after),),
        )
        return [Transition(int(s), float(t), int(st), a, b) for s, t, st, a, b in rows]

    def export_jsonl(self, path: str | Path) -> Path:
        """Write every event and decision, in sequence order, one JSON object a line."""
        out = Path(path)
        decisions = {int(d["seq"]): d for d in self.decisions()}
        with out.open("w", encoding="utf-8") as fh:
            for e in self.events():
                row: dict[str, Any] = {"type": "event", **e.to_dict()}
                if row["t"] != row["t"]:
                    row["t"] = None
                fh.write(json.dumps(row) + "\n")
                d = decisions.pop(e.seq, None)
                if d is not None:
                    fh.write(json.dumps({"type": "decision", **d}) + "\n")
            for d in decisions.values():
                fh.write(json.dumps({"type": "decision", **d}) + "\n")
        return out


class WriterLock:
    """The one-writer lock of a knowledge base: an exclusive ``fcntl`` lock on ``PATH.lock``.

    The operating system releases it when its holder exits, killed or not, so a lock file left
    behind never blocks a restart; a second process (or a second open in this one) that finds
    it held is refused at once instead of writing beside the first.
    """

    def __init__(self, path: Path) -> None:
        self.path = path.with_name(path.name + ".lock")
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise KnowledgeError(
                f"{self.path}: cannot open the lock file ({exc.strerror})"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "another process"
            os.close(fd)
            raise KnowledgeError(
                f"{path}: knowledge base in use by {holder} (one writer per knowledge base)"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}\n".encode(), 0)
        self._fd: int | None = fd

    def release(self) -> None:
        """Release the lock (again: nothing happens)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


def _create(
    conn: sqlite3.Connection,
    config: RuntimeConfig,
    states: tuple[str, ...],
    n_situations: int,
    base_counts: npt.ArrayLike | sp.sparray,
    controller: str | None,
) -> LoopState:
    """Write a new knowledge base's meta rows and first snapshot; its state."""
    counts: Counts = (
        sp.csr_array(base_counts, dtype=np.float64)
        if issparse(base_counts)
        else np.array(base_counts, dtype=np.float64)
    )
    if counts.shape != (len(states), len(states)):
        conn.close()
        raise KnowledgeError(
            f"base counts have shape {counts.shape}, expected {(len(states),) * 2}"
        )
    state = LoopState(controller=controller)
    rows = {
        "format": json.dumps(FORMAT),
        "config": config.to_json(),
        "states": json.dumps(list(states)),
        "n_situations": json.dumps(n_situations),
        **state.meta(),
    }
    with _transaction(conn):
        conn.executemany("INSERT INTO meta VALUES (?, ?)", rows.items())
        conn.execute("INSERT INTO snapshots VALUES (0, 0, ?)", (_to_blob(counts),))
    return state


def _stored_state(
    conn: sqlite3.Connection,
    p: Path,
    meta: dict[str, str],
    config: RuntimeConfig,
    states: tuple[str, ...],
) -> LoopState:
    """The state a knowledge base stored, once its format, model and configuration match."""
    try:
        if json.loads(meta["format"]) != FORMAT:
            raise KnowledgeError(f"{p}: knowledge format {meta['format']}, expected {FORMAT}")
        if tuple(json.loads(meta["states"])) != states:
            raise KnowledgeError(f"{p}: knowledge base of another model (states differ)")
        try:
            stored = RuntimeConfig.from_json(meta["config"])
        except SaveOddError as exc:
            raise KnowledgeError(f"{p}: {exc}") from None
        if stored != config:
            raise KnowledgeError(
                f"{p}: knowledge base was made with another configuration ({stored.to_json()})"
            )
        return LoopState(
            last_seq=int(json.loads(meta["last_seq"])),
            last_t=json.loads(meta["last_t"]),
            controller=json.loads(meta["controller"]),
            blocked=tuple(json.loads(meta["blocked"])),
            violated=tuple(json.loads(meta["violated"])),
            tried=tuple(json.loads(meta["tried"])),
            transitions=int(json.loads(meta["transitions"])),
            switched_t=json.loads(meta.get("switched_t", "null")),
            prev=dict(conn.execute("SELECT stream, prev FROM streams").fetchall()),
            clock={
                int(stream): float(t)
                for stream, t in conn.execute("SELECT stream, t FROM clocks").fetchall()
            },
        )
    except (KeyError, ValueError, TypeError) as exc:
        conn.close()
        raise KnowledgeError(f"{p}: damaged knowledge base ({exc})") from None
    except SaveOddError:
        conn.close()
        raise


def consistency(conn: sqlite3.Connection, state: LoopState) -> list[str]:
    """What in a knowledge base contradicts its ``meta`` rows (empty: nothing).

    Checked: the logged transitions against the ``transitions`` count, every stored sequence
    number against ``last_seq``, and the latest snapshot against both. Each check reads one
    aggregate of an indexed table, so a restart costs the same whatever the log's length.
    """
    found: list[str] = []
    (logged,) = conn.execute("SELECT COUNT(*) FROM transitions").fetchone()
    if int(logged) != state.transitions:
        found.append(f"{logged} transitions logged, meta says {state.transitions}")
    for table in ("events", "decisions", "transitions"):
        (top,) = conn.execute(f"SELECT MAX(seq) FROM {table}").fetchone()
        if top is not None and int(top) > state.last_seq:
            found.append(f"{table} reach seq {top}, meta's last_seq is {state.last_seq}")
    row = conn.execute(
        "SELECT seq, transitions FROM snapshots ORDER BY seq DESC LIMIT 1"
    ).fetchone()
    if row is None:
        found.append("no snapshot of the counts")
    elif int(row[0]) > state.last_seq or int(row[1]) > state.transitions:
        found.append(
            f"snapshot at seq {row[0]} ({row[1]} transitions) is past meta "
            f"(last_seq {state.last_seq}, {state.transitions} transitions)"
        )
    return found


@contextmanager
def _transaction(conn: sqlite3.Connection) -> Iterator[None]:
    conn.execute("BEGIN IMMEDIATE")
    try:
        yield
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")


def _flip(meta: dict[str, str]) -> list[tuple[str, str]]:
    return [(v, k) for k, v in meta.items()]


_SPARSE = b"SOCSR\x01\x00\x00"
"""Tag of a sparse snapshot: then nnz, indptr, indices (int64) and data (float64), little-endian.

A dense snapshot is the ``n * n`` float64 values and nothing else (the original layout)."""


def _sql_int(n: int) -> int:
    """``n`` within SQLite's integers (a sequence number past them: past every stored one).

    >>> _sql_int(10**40) == 2**63 - 1, _sql_int(-(10**40)) == -(2**63), _sql_int(7)
    (True, True, 7)
    """
    return max(-(2**63), min(int(n), 2**63 - 1))


def _to_blob(counts: Counts) -> bytes:
    """A snapshot: CSR triplets when the counts are sparse, every value otherwise."""
    if not issparse(counts) and storage_layout(counts) == "dense":
        return np.ascontiguousarray(counts, dtype="<f8").tobytes()
    csr = sp.csr_array(counts, dtype=np.float64)
    csr.sum_duplicates()
    csr.sort_indices()
    return b"".join(
        [
            _SPARSE,
            np.array([csr.nnz], dtype="<i8").tobytes(),
            np.asarray(csr.indptr, dtype="<i8").tobytes(),
            np.asarray(csr.indices, dtype="<i8").tobytes(),
            np.asarray(csr.data, dtype="<f8").tobytes(),
        ]
    )


def _from_blob(blob: bytes, n: int, where: str) -> Counts:
    """Read a snapshot of either layout (a writable copy)."""
    tag = len(_SPARSE)
    if blob[:tag] == _SPARSE and len(blob) >= tag + 8:
        nnz = int(np.frombuffer(blob, dtype="<i8", count=1, offset=tag)[0])
        if nnz >= 0 and len(blob) == tag + 8 + 8 * (n + 1) + 16 * nnz:
            at = tag + 8
            indptr = np.frombuffer(blob, dtype="<i8", count=n + 1, offset=at)
            indices = np.frombuffer(blob, dtype="<i8", count=nnz, offset=at + 8 * (n + 1))
            data = np.frombuffer(blob, dtype="<f8", count=nnz, offset=at + 8 * (n + 1 + nnz))
            ok = indptr[0] == 0 and indptr[-1] == nnz and bool(np.all(np.diff(indptr) >= 0))
            if ok and (nnz == 0 or (indices.min() >= 0 and indices.max() < n)):
                return sp.csr_array(
                    (data.astype(np.float64), indices.astype(np.int64), indptr.astype(np.int64)),
                    shape=(n, n),
                )
    if len(blob) != 8 * n * n:
        raise KnowledgeError(f"{where}: damaged counts ({len(blob)} bytes for {n} states)")
    return np.frombuffer(blob, dtype="<f8").reshape(n, n).astype(np.float64)


def _replay_sparse(
    counts: sp.csr_array, pairs: Sequence[tuple[int, int]], lam: float
) -> sp.csr_array:
    """The logged transitions applied to CSR counts, row by row, as ``observe`` applies them.

    Each transition multiplies its row by ``lam`` and adds one to its entry, in log order, so
    the values are bit for bit those of the dense replay; only the touched rows are copied.
    """
    if not pairs:
        return counts
    rows: dict[int, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]] = {}
    indptr, indices, data = counts.indptr, counts.indices, counts.data
    for i, j in pairs:
        if i in rows:
            cols, vals = rows[i]
        else:
            lo, hi = int(indptr[i]), int(indptr[i + 1])
            cols, vals = indices[lo:hi].astype(np.int64), data[lo:hi].astype(np.float64)
        rows[i] = counted_row(cols, vals, j, lam)
    n = counts.shape[0]
    touched = np.fromiter(rows, dtype=np.int64, count=len(rows))
    row_of = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    keep = ~np.isin(row_of, touched)
    new = [rows[int(i)] for i in touched]
    out = sp.csr_array(
        (
            np.concatenate([data[keep], *(v for _, v in new)]),
            (
                np.concatenate(
                    [
                        row_of[keep],
                        *(np.full(c.size, i) for i, (c, _) in zip(touched, new, strict=True)),
                    ]
                ),
                np.concatenate([indices[keep].astype(np.int64), *(c for c, _ in new)]),
            ),
        ),
        shape=(n, n),
    )
    out.sort_indices()
    return out
