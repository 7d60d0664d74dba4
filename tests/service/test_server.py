"""`save-odd serve` as a real uvicorn process: the CLI, the schema, kill-restart, concurrency."""

from __future__ import annotations

import json
import os
import random
import sqlite3
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import httpx
import pytest
from support import SCENARIO, SRC, TOKEN, maritime_stream, start_server

from save_odd.cli.serve import build_setup
from save_odd.errors import ServiceError
from save_odd.runtime.client import SaveClient, decision_from_json
from save_odd.service import LoopHost


def reference(designs, path, observations):
    """The in-process loop on the same setup: decisions, stored decisions, state."""
    host = LoopHost(build_setup(SCENARIO, str(designs), path))
    try:
        decisions = host.observe(observations)
        stored = [decision_from_json(d).to_dict() for d in host.decisions()]
        return decisions, stored, host.state()
    finally:
        host.close()


def test_serve_answers_with_the_token_and_refuses_without(serve, designs, tmp_path):
    server = serve(tmp_path / "k.sqlite", designs)
    assert httpx.get(f"{server.url}/healthz", timeout=5).status_code == 200
    assert httpx.get(f"{server.url}/v1/state", timeout=5).status_code == 401
    with SaveClient(server.url, token=TOKEN) as client:
        chosen = json.loads((designs / "report.json").read_text())["design_time"]
        assert client.state()["controller"] == f"design_{chosen:02d}"
        got = client.observe(maritime_stream(10))
        assert [d.seq for d in got] == list(range(1, 11))
    with pytest.raises(ServiceError, match="401"), SaveClient(server.url) as client:
        client.state()


def run_cli(args, env_token=None, timeout=60):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    env.pop("SAVE_ODD_TOKEN", None)
    if env_token is not None:
        env["SAVE_ODD_TOKEN"] = env_token
    cmd = [sys.executable, "-c", "from save_odd.cli import main; main()", "serve", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--host", "0.0.0.0"], "--host 0.0.0.0: binding beyond loopback needs a token"),
        (["--port", "70000"], "--port"),
        (["--max-batch", "0"], "--max-batch"),
        (["--token-file", "/nonexistent/token"], "cannot read the token file"),
        (["--designs", "/nonexistent/designs"], "designs folder does not exist"),
    ],
)
def test_serve_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    out = run_cli([str(SCENARIO), "--knowledge", str(tmp_path / "k.sqlite"), *args])
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr


def test_kill_restart_loses_and_duplicates_nothing(designs, tmp_path):
    """5 SIGKILLs at random points of 2,000 observations sent in batches under load.

    A batch is one transaction: a restarted service holds whole batches only, so a resent
    batch comes back either all replayed (it was stored before the kill) or all fresh.
    """
    obs = maritime_stream(2000)
    expected, expected_stored, expected_state = reference(designs, tmp_path / "ref.sqlite", obs)
    assert any(d.kind == "adapt" for d in expected)  # the stream makes the loop adapt
    by_seq = {d.seq: d for d in expected}
    rng = random.Random(7)
    batches = [obs[i : i + 25] for i in range(0, len(obs), 25)]
    kill_at = set(rng.sample(range(5, len(batches)), 5))
    log, db = tmp_path / "serve.log", tmp_path / "k.sqlite"
    server = start_server(db, designs, log)
    acknowledged, kills, resumed_at = [], 0, []
    boundaries = {0} | {b[-1].seq for b in batches}
    try:
        client = SaveClient(server.url, token=TOKEN, timeout=10)
        for k, batch in enumerate(batches):
            if k in kill_at:  # kill while this batch is in flight
                delay = rng.uniform(0.0, 0.03)
                threading.Timer(delay, server.proc.kill).start()
            for _ in range(3):
                try:
                    got = client.observe(batch)
                    assert len({d.replayed for d in got}) == 1  # stored whole or not at all
                    acknowledged += got
                    break
                except ServiceError:  # killed: start it again, resend the batch
                    client.close()
                    server.kill()
                    kills += 1
                    server = start_server(db, designs, log)
                    client = SaveClient(server.url, token=TOKEN, timeout=10)
                    resumed_at.append(client.state()["last_seq"])
            else:  # pragma: no cover
                raise AssertionError(f"batch {k} never acknowledged")
        stored = client.decisions()
        state = client.state()
        client.close()
    finally:
        server.kill()
    assert kills >= 1
    assert set(resumed_at) <= boundaries  # a restart finds whole batches only
    fresh = [d for d in acknowledged if not d.replayed]
    assert len({d.seq for d in fresh}) == len(fresh)  # no observation processed twice
    for d in acknowledged:  # every answer is the uninterrupted run's
        if not d.replayed or d.kind != "replay":
            assert d == by_seq[d.seq]
    assert {d.seq for d in acknowledged} == set(by_seq)
    assert [d.to_dict() for d in stored] == expected_stored  # none lost, none duplicated
    assert state == expected_state


def test_concurrent_clients_do_not_interleave(designs, tmp_path, serve):
    """Four clients post at once; the result is the loop fed the accepted observations in order."""
    server = serve(tmp_path / "k.sqlite", designs)
    obs = maritime_stream(400, streams=8)
    queue = iter(obs)
    lock = threading.Lock()
    answers = []

    def worker(_):
        with SaveClient(server.url, token=TOKEN) as client:
            while True:
                with lock:
                    batch = [o for _, o in zip(range(3), queue, strict=False)]
                if not batch:
                    return
                got = client.observe(batch)
                with lock:
                    answers.extend(got)

    with ThreadPoolExecutor(4) as pool:
        list(pool.map(worker, range(4)))
    assert len(answers) == len(obs)
    late = [d for d in answers if d.kind == "out_of_order"]  # a batch overtaken on its stream
    accepted = {(d.stream, d.seq): d for d in answers if d.kind != "out_of_order"}
    assert accepted and not any(d.replayed for d in answers)
    with SaveClient(server.url, token=TOKEN) as client:
        last = {int(k): v for k, v in client.state()["streams"].items()}
    assert all(d.seq < last[d.stream] for d in late)
    conn = sqlite3.connect(tmp_path / "k.sqlite")  # the order the loop processed them in
    order = conn.execute("SELECT stream, seq FROM received ORDER BY loop_seq").fetchall()
    conn.close()
    assert set(order) == set(accepted)
    by_key = {(o.stream, o.seq): o for o in obs}
    fed = [replace(by_key[k], seq=i) for i, k in enumerate(order, start=1)]
    expected, _, state = reference(designs, tmp_path / "ref.sqlite", fed)
    for k, want in zip(order, expected, strict=True):
        assert accepted[k] == replace(want, seq=k[1])
    with SaveClient(server.url, token=TOKEN) as client:
        got = client.state()
    assert {k: got[k] for k in ("controller", "blocked", "violated", "last_seq")} == {
        k: state[k] for k in ("controller", "blocked", "violated", "last_seq")
    }
