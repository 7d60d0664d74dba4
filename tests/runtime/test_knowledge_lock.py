"""One writer per knowledge base, and a restart that checks what it resumes."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from save_odd.errors import KnowledgeError
from save_odd.runtime import Knowledge, RuntimeConfig

from .conftest import base_counts
from .test_knowledge import STATES, open_kb, store

SRC = Path(__file__).resolve().parents[2] / "src"
CONFIG = RuntimeConfig(properties=('P<0.5 [ F<10 "f1" ]',))


def test_a_second_open_is_refused_while_the_first_holds_the_base(tmp_path):
    path = tmp_path / "k.sqlite"
    with (
        open_kb(path, CONFIG),
        pytest.raises(KnowledgeError, match=r"in use by pid \d+ \(one writer"),
    ):
        open_kb(path, CONFIG)
    with open_kb(path, CONFIG) as kb:  # closed: free again
        assert kb.state.last_seq == 0


def _holder(path: Path) -> subprocess.Popen[bytes]:
    code = (
        "import sys, time\n"
        "from save_odd.runtime import Knowledge, RuntimeConfig\n"
        "import numpy as np\n"
        "kb = Knowledge.open(sys.argv[1], config=RuntimeConfig("
        "properties=('P<0.5 [ F<10 \"f1\" ]',)), states=('s1','s2','s3','s4','f1'),"
        " n_situations=4, base_counts=np.ones((5, 5)), controller='a')\n"
        "print('open', flush=True)\n"
        "time.sleep(60)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, env=env
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == b"open"
    return proc


def test_another_process_is_refused_and_a_killed_holder_frees_the_base(tmp_path):
    path = tmp_path / "k.sqlite"
    proc = _holder(path)
    try:
        with pytest.raises(KnowledgeError, match=f"in use by pid {proc.pid} "):
            open_kb(path, CONFIG, base=base_counts())
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while True:  # the kernel drops the lock with the process
        try:
            kb = open_kb(path, CONFIG)
            break
        except KnowledgeError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)
    kb.close()


def _tamper(path: Path, sql: str, *args: object) -> None:
    conn = sqlite3.connect(path)
    conn.execute(sql, args)
    conn.commit()
    conn.close()


def test_a_restart_says_the_base_is_consistent(tmp_path):
    path = tmp_path / "k.sqlite"
    with open_kb(path, CONFIG) as kb:
        store(kb, 1, [("s1", "s2")])
        store(kb, 2, [("s2", "s3")])
    with open_kb(path, CONFIG) as kb:
        assert kb.summary() == f"{path}: 2 transitions, last seq 2, 0 blocked, consistent"


@pytest.mark.parametrize(
    ("sql", "args", "found"),
    [
        ("UPDATE meta SET value = ? WHERE key = 'transitions'", ("1",), "2 transitions logged"),
        ("UPDATE meta SET value = ? WHERE key = 'last_seq'", ("1",), "reach seq 2"),
        (
            "INSERT INTO transitions VALUES (9, 0, 9.0, 0, 's1', 's2')",
            (),
            "3 transitions logged, meta says 2",
        ),
        ("DELETE FROM snapshots", (), "no snapshot"),
    ],
)
def test_a_restart_refuses_an_inconsistent_base_in_one_line(tmp_path, sql, args, found):
    path = tmp_path / "k.sqlite"
    with open_kb(path, CONFIG) as kb:
        store(kb, 1, [("s1", "s2")])
        store(kb, 2, [("s2", "s3")])
    _tamper(path, sql, *args)
    with pytest.raises(KnowledgeError) as info:
        open_kb(path, CONFIG)
    message = str(info.value)
    assert "inconsistent knowledge base" in message and found in message
    assert "\n" not in message
    _tamper(path, "UPDATE meta SET value = ? WHERE key = 'format'", json.dumps("x"))
    with pytest.raises(KnowledgeError, match="knowledge format"):  # not "in use": released
        Knowledge.open(
            path, config=CONFIG, states=STATES, n_situations=4, base_counts=base_counts()
        )
