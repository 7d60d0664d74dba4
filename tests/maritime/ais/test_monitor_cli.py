"""The ``monitor`` and ``ais-replay`` commands: a replay watched live, outputs, bad input."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from types import SimpleNamespace

import pytest

from save_odd.cli.app import run_app
from save_odd.maritime.ais.pipeline import ais_to_traces
from save_odd.maritime.ais.readers import read_marinecadastre
from save_odd.maritime.ais.replay import replay_lines


def _traffic(kit: SimpleNamespace, path: Path) -> Path:
    ships = [
        kit.Ship(366000001, 70, 0.0, 0.0, 10.0, 0.0, duration_s=1200.0),
        kit.Ship(366000002, 80, 20.0, -600.0, 12.0, 0.0, duration_s=1200.0),
        kit.Ship(366000003, 37, 1000.0, 2000.0, 10.0, 270.0, duration_s=1200.0),
    ]
    return kit.write_csv(ships, path)


def _nmea(kit: SimpleNamespace, tmp_path: Path) -> tuple[Path, Path]:
    csv = _traffic(kit, tmp_path / "x.csv")
    lines, _ = replay_lines(csv)
    nmea = tmp_path / "x.nmea"
    nmea.write_bytes(b"\n".join(x.line for x in lines) + b"\ngarbage\n")
    return csv, nmea


def test_monitor_a_file_into_a_loop_in_process(
    kit: SimpleNamespace, tmp_path: Path, odd_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv, nmea = _nmea(kit, tmp_path)
    out = tmp_path / "run" / "steps.jsonl"
    args = ["monitor", "--nmea", str(nmea), "--mmsi", "366000001", "--odd", str(odd_file)]
    rc = run_app([*args, "--knowledge", str(tmp_path / "k.sqlite"), "--out", str(out), "--json"])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out)
    rows = [json.loads(x) for x in out.read_text(encoding="utf-8").splitlines()]
    traces = ais_to_traces(read_marinecadastre(csv)).traces
    own = traces[traces["mmsi"] == 366000001]
    kept = [r for r in rows if not r["continues"]]
    assert [r["time"] for r in kept] == own["time"].tolist()
    assert [r["failure"] or "" for r in kept] == own["failure"].tolist()
    assert all(r["decision"]["kind"] in ("keep", "adapt", "unresolved", "recovered") for r in kept)
    assert all(r["decision"] is None for r in rows if r["continues"])
    assert summary["garbage"] == 1 and summary["steps"] == len(rows)
    assert sum(summary["decisions"].values()) == len(kept)


def test_monitor_a_replay_over_tcp(
    kit: SimpleNamespace, tmp_path: Path, odd_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`ais-replay` on a free port in a thread, `monitor` reading it: the same rows as a file."""
    csv, nmea = _nmea(kit, tmp_path)
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    codes: list[int] = []
    replay = threading.Thread(
        target=lambda: codes.append(
            run_app(["ais-replay", str(csv), "--tcp", str(port), "--speed", "0", "--wait", "20"])
        ),
        daemon=True,
    )
    replay.start()
    base = ["monitor", "--mmsi", "366000001", "--odd", str(odd_file), "--retries", "20"]
    live_out, file_out = tmp_path / "live.jsonl", tmp_path / "file.jsonl"
    rc = run_app([*base, "--nmea", f"tcp://127.0.0.1:{port}", "--out", str(live_out)])
    replay.join(30)
    assert rc == 0 and codes == [0], capsys.readouterr().err
    assert run_app([*base, "--nmea", str(nmea), "--out", str(file_out)]) == 0
    assert live_out.read_text(encoding="utf-8") == file_out.read_text(encoding="utf-8")


def test_monitor_prints_one_line_per_step(
    kit: SimpleNamespace, tmp_path: Path, odd_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, nmea = _nmea(kit, tmp_path)
    rc = run_app(["monitor", "--nmea", str(nmea), "--mmsi", "366000001", "--odd", str(odd_file)])
    captured = capsys.readouterr()
    assert rc == 0
    lines = captured.out.splitlines()
    assert lines and all(x.split()[1] == "366000001" for x in lines)
    assert "steps of 366000001 classified" in captured.err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--serve", "http://x", "--knowledge", "k.sqlite"], "not both"),
        (["--scg", "m.json"], "need --knowledge"),
        (["--range-nm", "0"], "--range-nm"),
        (["--lag", "-1"], "--lag"),
        (["--step", "0.5"], "step must be at least"),
        (["--out", "steps.csv"], "must end in .jsonl"),
        (["--mmsi", "0"], "mmsi must be a positive"),
    ],
)
def test_monitor_bad_options_are_one_line(
    kit: SimpleNamespace,
    tmp_path: Path,
    odd_file: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    _, nmea = _nmea(kit, tmp_path)
    args = ["monitor", "--nmea", str(nmea), "--mmsi", "366000001", "--odd", str(odd_file)]
    assert run_app([*args, *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("source", "message"),
    [("tcp://127.0.0.1:0", "port must be"), ("missing.nmea", "no such file")],
)
def test_monitor_bad_sources_are_one_line(
    odd_file: Path, capsys: pytest.CaptureFixture[str], source: str, message: str
) -> None:
    rc = run_app(["monitor", "--nmea", source, "--mmsi", "1", "--odd", str(odd_file)])
    assert rc == 2 and message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [(["--speed", "-1"], "--speed"), (["--tcp", "70000"], "--tcp"), (["--wait", "0"], "--wait")],
)
def test_replay_bad_options_are_one_line(
    kit: SimpleNamespace,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    csv = _traffic(kit, tmp_path / "x.csv")
    args = ["ais-replay", str(csv), "--tcp", "0", *extra]
    assert run_app(args) == 2
    assert message in capsys.readouterr().err


def test_a_replay_nobody_watches_is_one_line(
    kit: SimpleNamespace, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = _traffic(kit, tmp_path / "x.csv")
    assert run_app(["ais-replay", str(csv), "--tcp", "0", "--wait", "0.3"]) == 2
    assert "no client connected within --wait 0.3 s" in capsys.readouterr().err
