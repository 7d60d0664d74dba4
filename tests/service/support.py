"""Helpers of the service tests: a toy loop setup, observation streams, real servers."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from save_odd.odd import ODD
from save_odd.runtime import Observation, RuntimeConfig
from save_odd.scg import AugmentedSCG
from save_odd.service import ServiceSetup

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
SCENARIO = REPO / "examples" / "maritime" / "scenario.yaml"
TOKEN = "s3cret-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
ODD_SPEC = {
    "name": "toy",
    "attributes": [
        {"name": "d", "values": ["none", "low"]},
        {"name": "ttc", "values": ["short", "long"], "bins": {"observe": "ttc_s", "edges": [100]}},
    ],
    "failures": {"f1": "crash"},
    "out_of_odd": {"ttc_s": [0, 1e9]},
}
PROPS = ('P<0.5 [ F<10 "f1" ]',)


def counts(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c = np.zeros((5, 5))
    c[:4, :4] = rng.integers(5, 20, size=(4, 4))
    c[:4, :4] += np.eye(4) * 200
    return c


def toy_setup(path: Path) -> ServiceSetup:
    odd = ODD.from_dict(ODD_SPEC)
    ids = [s.id for s in odd.situations]

    def scg(seed: int) -> AugmentedSCG:
        return AugmentedSCG.from_counts(
            counts(seed), situations=ids, failures=["f1"], estimator="bayes", alpha=0.1, odd=odd
        )

    config = RuntimeConfig(properties=PROPS, forgetting=0.9, max_sinks=2, snapshot_every=7)
    return ServiceSetup(
        knowledge=path,
        model=scg(0),
        config=config,
        odd=odd,
        candidates={"a": scg(0), "b": scg(1)},
        controller="a",
    )


def toy_stream(n: int = 200, inject_at: int = 60, seed: int = 3) -> list[Observation]:
    """Two streams of raw readings; from ``inject_at`` on, d=low,ttc=short always fails."""
    rng = np.random.default_rng(seed)
    out = []
    for seq in range(1, n + 1):
        d = "low" if rng.random() < 0.5 else "none"
        ttc = float(rng.choice([20.0, 500.0]))
        fail = "f1" if seq >= inject_at and d == "low" and ttc < 100 else None
        out.append(
            Observation(seq, seq * 0.5, seq % 2, values={"d": d, "ttc_s": ttc}, failure=fail)
        )
    return out


def maritime_stream(n: int, seed: int = 5, streams: int = 4) -> list[Observation]:
    """Raw maritime readings of several vessels; close encounters with many ships often fail."""
    rng = np.random.default_rng(seed)
    out = []
    for seq in range(1, n + 1):
        a, b = int(rng.integers(0, 4)), int(rng.integers(0, 4))
        ttc = float(rng.choice([30.0, 90.0, 400.0, 2000.0]))
        fail = None
        if seq > n // 4 and ttc < 60 and a + b >= 3 and rng.random() < 0.7:
            fail = "f1" if rng.random() < 0.5 else "f2"
        out.append(
            Observation(
                seq,
                seq * 0.25,
                seq % streams,
                values={"count_a": a, "count_b": b, "ttc_s": ttc},
                failure=fail,
            )
        )
    return out


class Server:
    """A `save-odd serve` subprocess (real uvicorn) on a free loopback port."""

    def __init__(self, proc: subprocess.Popen[bytes], url: str, log: Path) -> None:
        self.proc, self.url, self.log = proc, url, log

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def start_server(
    knowledge: Path,
    designs: Path,
    log: Path,
    *,
    token: str | None = TOKEN,
    extra: tuple[str, ...] = (),
    timeout_s: float = 60.0,
) -> Server:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    env.pop("SAVE_ODD_TOKEN", None)
    if token is not None:
        env["SAVE_ODD_TOKEN"] = token
    cmd = [sys.executable, "-c", "from save_odd.cli import main; main()", "serve", str(SCENARIO)]
    cmd += ["--designs", str(designs), "--knowledge", str(knowledge), "--port", "0", *extra]
    start = log.stat().st_size if log.exists() else 0
    with log.open("ab") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env)
    deadline = time.monotonic() + timeout_s
    url = None
    while time.monotonic() < deadline:
        text = log.read_bytes()[start:].decode(errors="replace")
        found = re.findall(r"http://127\.0\.0\.1:(\d+)", text)
        if found:
            url = f"http://127.0.0.1:{found[-1]}"
            break
        if proc.poll() is not None:
            raise AssertionError(f"serve exited {proc.returncode}: {log.read_text()}")
        time.sleep(0.05)
    if url is None:
        proc.kill()
        proc.wait(timeout=10)
        raise AssertionError(f"serve did not start in {timeout_s} s: {log.read_text()}")
    import httpx

    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/healthz", timeout=2.0).status_code == 200:
                return Server(proc, url, log)
        except httpx.TransportError:
            time.sleep(0.05)
    proc.kill()
    proc.wait(timeout=10)
    raise AssertionError(f"serve did not answer in {timeout_s} s")


@contextmanager
def live(app: object) -> Iterator[str]:
    """Run ``app`` on real uvicorn in a thread, on a free loopback port; stop it after."""
    import socket

    import uvicorn

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM, socket.IPPROTO_TCP)  # NODELAY
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))  # type: ignore[arg-type]
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not server.started and time.monotonic() < deadline:
            time.sleep(0.01)
        assert server.started, "uvicorn did not start"
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=20)
        sock.close()
