"""Peers that hold connections, against a real `save-odd serve` (uvicorn) on loopback.

Bounded in count (200 sockets, 50 WebSocket clients) and time (a 1 s request timeout); every
server is stopped by its PID at the end (the ``serve`` fixture).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
from support import AUTH, SCENARIO, SRC, TOKEN

ARGS = ("--request-timeout", "1", "--max-connections", "64")


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


def _closed_by_server(sock: socket.socket, within: float) -> bool:
    """Whether the server closes ``sock`` within ``within`` seconds."""
    sock.settimeout(within)
    try:
        while True:
            data = sock.recv(4096)
            if not data:
                return True
    except (ConnectionResetError, BrokenPipeError):
        return True
    except TimeoutError:
        return False


def _descriptors(pid: int) -> int:
    return sum(1 for _ in Path(f"/proc/{pid}/fd").iterdir())


def test_silent_sockets_are_capped_and_closed_and_the_log_stays_quiet(serve, designs, tmp_path):
    server = serve(tmp_path / "k.sqlite", designs, extra=ARGS)
    port, pid = _port(server.url), server.proc.pid
    size = server.log.stat().st_size
    socks = []
    try:
        for _ in range(200):
            socks.append(socket.create_connection(("127.0.0.1", port), timeout=5))
        time.sleep(0.3)
        assert _descriptors(pid) < 64 + 64  # the cap, not 200
        start = time.monotonic()
        assert all(_closed_by_server(s, 5.0) for s in socks)  # capped at once or timed out
        assert time.monotonic() - start < 5.0
    finally:
        for s in socks:
            s.close()
    start = time.monotonic()
    assert httpx.get(f"{server.url}/healthz", timeout=5).status_code == 200
    assert time.monotonic() - start < 1.0
    grown = server.log.read_bytes()[size:]
    assert b"Traceback" not in grown and len(grown) < 4096, grown[:2000]


def _half_sent(port: int, token: str | None) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=5)
    auth = f"Authorization: Bearer {token}\r\n" if token else ""
    head = (
        "POST /v1/observations HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        f"{auth}Content-Length: 1000\r\n\r\n"
    )
    sock.sendall(head.encode() + b'[{"seq": 1, ')
    return sock


def test_half_sent_headers_and_bodies_are_dropped_after_the_timeout(serve, designs, tmp_path):
    server = serve(tmp_path / "k.sqlite", designs, extra=ARGS)
    port = _port(server.url)
    trickle = socket.create_connection(("127.0.0.1", port), timeout=5)
    trickle.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")  # headers never finished
    bodies = [_half_sent(port, TOKEN) for _ in range(10)] + [_half_sent(port, None)]
    try:
        for sock in [trickle, *bodies]:
            assert _closed_by_server(sock, 4.0)
    finally:
        for sock in [trickle, *bodies]:
            sock.close()
    with httpx.Client(headers=AUTH, timeout=5) as client:
        assert client.get(f"{server.url}/v1/state").json()["last_seq"] == 0  # nothing stored


def test_sigterm_does_not_wait_on_a_half_sent_body(serve, designs, tmp_path):
    server = serve(tmp_path / "k.sqlite", designs, extra=("--request-timeout", "60"))
    sock = _half_sent(_port(server.url), TOKEN)
    try:
        time.sleep(0.2)
        start = time.monotonic()
        server.proc.send_signal(signal.SIGTERM)
        server.proc.wait(timeout=15)
        assert time.monotonic() - start < 5.0
    finally:
        sock.close()


def test_a_second_server_on_the_same_knowledge_refuses_in_one_line(serve, designs, tmp_path):
    db = tmp_path / "k.sqlite"
    first = serve(db, designs)
    env = {**os.environ, "PYTHONPATH": str(SRC), "SAVE_ODD_TOKEN": TOKEN}
    cmd = [sys.executable, "-c", "from save_odd.cli import main; main()", "serve", str(SCENARIO)]
    cmd += ["--designs", str(designs), "--knowledge", str(db), "--port", "0"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and f"in use by pid {first.proc.pid}" in lines[0]


def test_fifty_websocket_clients_do_not_drop_each_others_observations(serve, designs, tmp_path):
    from websockets.sync.client import connect

    server = serve(tmp_path / "k.sqlite", designs)
    url = server.url.replace("http://", "ws://") + "/v1/stream"
    answers: dict[int, list[dict[str, object]]] = {}
    errors: list[BaseException] = []
    values = {"count_a": 1, "count_b": 0, "ttc_s": 400.0}

    def client(stream: int) -> None:
        try:
            auth = {"Authorization": f"Bearer {TOKEN}"}  # AUTH may carry what other tests added
            with connect(url, additional_headers=auth, open_timeout=20) as ws:
                got = []
                for seq in range(1, 11):  # every client numbers its own stream from 1
                    ws.send(json.dumps({"seq": seq, "t": 0.0, "stream": stream, "values": values}))
                    got.append(json.loads(ws.recv(timeout=30)))
                answers[stream] = got
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=client, args=(s,)) for s in range(50)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors[:3]
    kinds = [d["kind"] for got in answers.values() for d in got]
    assert len(kinds) == 500
    assert not set(kinds) & {"replay", "out_of_order", "conflict", "reject"}
    with httpx.Client(headers=AUTH, timeout=10) as http:
        state = http.get(f"{server.url}/v1/state").json()
    assert state["streams"] == {str(s): 10 for s in range(50)}
    assert state["last_seq"] == 500 and state["transitions"] == 50 * 9
