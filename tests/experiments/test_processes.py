"""Issue 27, item 8: no process outlives ``experiment rq2 --workers 2``; workers are capped;
a scheduler that is not Dask is one line within a bounded time.

Processes are found through ``/proc`` (psutil is no dependency) and killed by PID only.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from save_odd.cli.app import run_app
from save_odd.errors import ExperimentError
from save_odd.experiments.executor import Executor, default_workers, probe_scheduler, run_tasks

ROOT = Path(__file__).resolve().parents[2]
DEPLOYMENT = ROOT / "examples" / "maritime" / "deployment.yaml"
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _stat(pid: int) -> list[bytes] | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:  # noqa: PTH123
            return fh.read().rsplit(b")", 1)[1].split()
    except OSError:
        return None


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children, grandchildren...)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        name = entry.name
        if name.isdigit() and (st := _stat(int(name))) is not None:
            children.setdefault(int(st[1]), []).append(int(name))
    found: set[int] = set()
    todo = [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def running(pids: set[int]) -> set[int]:
    """Those of ``pids`` that still run (zombies about to be reaped do not)."""
    return {p for p in pids if (st := _stat(p)) is not None and st[0] not in (b"Z", b"X")}


def start_campaign(tmp_path: Path, designs: Path) -> subprocess.Popen[str]:
    args = [
        "experiment", "rq2", "--deployment", str(DEPLOYMENT), "--designs", str(designs),
        "--replicates", "6", "--ships", "2", "--steps", "400", "--workers", "2",
        "--out", str(tmp_path / "run"),
    ]  # fmt: skip
    return subprocess.Popen(
        [sys.executable, "-c", "from save_odd.cli import main; main()", *args],
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def wait_for_workers(proc: subprocess.Popen[str], count: int = 4) -> set[int]:
    """The campaign's processes once its pool is up: tracker, fork server, 2 workers."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        kids = descendants(proc.pid)
        if len(kids) >= count:
            return kids
        time.sleep(0.2)
    proc.kill()
    pytest.fail(f"the pool did not start ({proc.stderr.read() if proc.stderr else ''})")


@pytest.fixture
def reap() -> Iterator[set[int]]:
    """PIDs to kill at the end should a test fail half-way (never by name)."""
    pids: set[int] = set()
    yield pids
    for pid in running(pids):
        os.kill(pid, signal.SIGKILL)


def gone_within(pids: set[int], seconds: float) -> set[int]:
    deadline = time.monotonic() + seconds
    while running(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return running(pids)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_nothing_outlives_a_killed_campaign(
    tmp_path: Path, designs_folder: Path, reap: set[int], sig: signal.Signals
) -> None:
    proc = start_campaign(tmp_path, designs_folder)
    kids = wait_for_workers(proc)
    reap.update(kids | {proc.pid})
    os.kill(proc.pid, sig)
    code = proc.wait(timeout=60)
    err = proc.stderr.read() if proc.stderr else ""
    left = gone_within(kids, 20)
    assert not left, f"left behind after {sig.name}: {sorted(left)}"
    if sig == signal.SIGTERM:
        assert code == 143, err
        assert err.count("\n") == 1 and "terminated by SIGTERM" in err, err
    else:
        assert code == -signal.SIGKILL


def test_workers_are_capped_at_the_cores() -> None:
    cores = default_workers()
    many = Executor(workers=1000)
    assert many.processes == cores
    assert "capped from 1000" in many.describe()
    assert Executor(workers=1).processes == 1


def _square(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def test_a_pool_of_1000_starts_no_more_than_the_cores() -> None:
    got = run_tasks(_square, list(range(12)), executor=Executor(workers=1000))
    assert [v for v, _ in got] == [x * x for x in range(12)]
    assert len({pid for _, pid in got}) <= default_workers()


def _serve(reply: bytes | None, close: bool = False) -> tuple[str, threading.Event]:
    """A TCP peer that is not Dask: it sends ``reply`` (None: nothing) or closes at once."""
    server = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def run() -> None:
        server.settimeout(0.2)
        held = []
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            if close:
                conn.close()
                continue
            if reply is not None:
                conn.sendall(reply)
            held.append(conn)
        for c in held:
            c.close()
        server.close()

    threading.Thread(target=run, daemon=True).start()
    return f"tcp://127.0.0.1:{server.getsockname()[1]}", stop


@pytest.mark.parametrize(
    ("reply", "close", "message"),
    [
        (b"\xff" * 64, False, r"is not a Dask scheduler \(its first message announces"),
        (b"HTTP/1.1 400 Bad Request\r\n\r\n", False, r"is not a Dask scheduler"),
        ((200).to_bytes(8, "little") + (10**6).to_bytes(8, "little"), False, r"frames, not a"),
        (None, False, r"did not answer as a Dask scheduler within 1 s"),
        (None, True, r"cannot reach the Dask scheduler .*closed"),
    ],
    ids=["garbage", "http", "frames", "silent", "closes"],
)
def test_a_scheduler_that_is_not_dask(reply: bytes | None, close: bool, message: str) -> None:
    address, stop = _serve(reply, close)
    try:
        started = time.monotonic()
        with pytest.raises(ExperimentError, match=message) as info:
            run_tasks(abs, [1, 2], executor=Executor(scheduler=address, connect_timeout_s=1.0))
        assert time.monotonic() - started < 10
        assert "\n" not in str(info.value)
    finally:
        stop.set()


def test_nothing_listening() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ExperimentError, match="cannot reach the Dask scheduler"):
        probe_scheduler(f"tcp://127.0.0.1:{port}", 1.0)


def test_the_cli_refuses_a_scheduler_that_is_not_dask_in_one_line(
    tmp_path: Path, designs_folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    address, stop = _serve(b"\x00\x00\x00\x00\x00\x00\x00\xc0" + b"x" * 32)
    try:
        started = time.monotonic()
        code = run_app(
            [
                "experiment",
                "rq2",
                "--deployment",
                str(DEPLOYMENT),
                "--designs",
                str(designs_folder),
                "--replicates",
                "1",
                "--ships",
                "1",
                "--steps",
                "10",
                "--scheduler",
                address,
                "--out",
                str(tmp_path / "run"),
            ]
        )
        err = capsys.readouterr().err
    finally:
        stop.set()
    assert code == 2, err
    assert err.count("\n") == 1 and "is not a Dask scheduler" in err, err
    assert time.monotonic() - started < 60
