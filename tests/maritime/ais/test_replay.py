"""Replays: CSV encoded as NMEA that decodes to the same reports, pacing, a dropped client."""

from __future__ import annotations

import socket
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from save_odd.errors import AisError
from save_odd.maritime.ais.readers import read_marinecadastre, read_nmea
from save_odd.maritime.ais.replay import ReplayServer, TimedLine, encode_reports, pace, replay_lines
from save_odd.maritime.ais.streams import END_OF_REPLAY


def _ships(kit: SimpleNamespace) -> list[object]:
    return [
        kit.Ship(366000001, 70, 0.0, 0.0, 10.0, 10.0, duration_s=300.0),
        kit.Ship(366000002, 37, 500.0, 0.0, 5.5, 271.3, duration_s=300.0, every_s=30.0),
    ]


def _read_all(port: int) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        chunks = []
        while chunk := sock.recv(65536):
            chunks.append(chunk)
    return b"".join(chunks)


def test_csv_becomes_nmea_that_reads_back_as_the_same_reports(
    kit: SimpleNamespace, tmp_path: Path
) -> None:
    csv = kit.write_csv(_ships(kit), tmp_path / "x.csv")
    lines, unsent = replay_lines(csv)
    assert unsent == 0
    nmea = tmp_path / "x.nmea"
    nmea.write_bytes(b"\n".join(x.line for x in lines))
    a = read_marinecadastre(csv).frame.sort_values(["time", "mmsi"], kind="stable")
    b = read_nmea(nmea).frame
    assert (a["mmsi"].to_numpy() == b["mmsi"].to_numpy()).all()
    assert (a["time"].to_numpy() == b["time"].to_numpy()).all()
    for col, tol in (("lat", 1e-6), ("lon", 1e-6), ("sog", 1e-9), ("cog", 1e-9)):
        assert np.allclose(a[col].round(1 if col in ("sog", "cog") else 6), b[col], atol=tol)
    assert (b["ship_type"].to_numpy() == a["ship_type"].to_numpy()).all()
    assert [x.t for x in lines] == sorted(x.t for x in lines)


def test_values_ais_cannot_carry_are_sent_as_not_available(
    kit: SimpleNamespace, tmp_path: Path
) -> None:
    from save_odd.maritime.ais.nmea import decode_lines

    frame = read_marinecadastre(kit.write_csv(_ships(kit), tmp_path / "x.csv")).frame
    frame.loc[0, "lat"] = np.nan
    frame.loc[1, "sog"] = -3.0
    frame.loc[2, "mmsi"] = -1
    lines, unsent = encode_reports(frame)
    assert unsent == 1
    items = [i for i in decode_lines(x.line for x in lines) if i.kind == "position"]
    assert sum(i.values[0] == 91.0 for i in items) == 1
    assert sum(i.values[2] == 102.3 for i in items) == 1
    assert len(items) == len(frame) - 1


def test_nmea_is_replayed_as_it_is_at_its_own_times(tmp_path: Path) -> None:
    text = (
        b"# a comment\n"
        b"\\c:1641168000*00\\!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23\n"
        b"garbage\n"
        b"\\c:1641168030*00\\!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23\n"
    )
    path = tmp_path / "x.nmea"
    path.write_bytes(text)
    lines, _ = replay_lines(path)
    assert [x.line for x in lines] == text.splitlines()
    assert [x.t for x in lines] == [1641168000.0, 1641168000.0, 1641168000.0, 1641168030.0]


def test_nmea_without_any_time_cannot_be_paced(tmp_path: Path) -> None:
    path = tmp_path / "x.nmea"
    path.write_bytes(b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23\n")
    with pytest.raises(AisError, match="cannot be paced"):
        replay_lines(path)


@pytest.mark.parametrize(
    ("times", "speed", "pause", "due"),
    [
        ([0.0, 60.0, 120.0], 60.0, 5.0, [0.0, 1.0, 2.0]),
        ([0.0, 60.0, 50_000.0], 60.0, 5.0, [0.0, 1.0, 6.0]),
        ([10.0, 5.0, 20.0], 1.0, 100.0, [0.0, 0.0, 15.0]),
        ([0.0, 60.0, 120.0], 0.0, 5.0, [0.0, 0.0, 0.0]),
        ([], 60.0, 5.0, []),
    ],
)
def test_pacing(times: list[float], speed: float, pause: float, due: list[float]) -> None:
    assert pace(times, speed, pause).tolist() == due


def test_a_dropped_client_gets_the_rest_on_reconnection() -> None:
    lines = [TimedLine(float(i), b"line %d" % i) for i in range(1000)]
    with ReplayServer(lines, speed=0, drop_after=300, accept_timeout_s=10) as srv:
        first = _read_all(srv.port)
        second = _read_all(srv.port)
        assert srv.wait(10)
    assert first.splitlines() == [b"line %d" % i for i in range(300)]
    assert second.splitlines() == [b"line %d" % i for i in range(300, 1000)] + [END_OF_REPLAY]
    assert srv.connections == 2 and srv.sent == 1000


def test_a_replay_nobody_connects_to_stops() -> None:
    with ReplayServer([TimedLine(0.0, b"x")], accept_timeout_s=0.3) as srv:
        assert not srv.wait(10)
    assert srv.sent == 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"speed": -1.0}, "--speed"), ({"max_pause_s": float("nan")}, "--max-pause")],
)
def test_bad_replay_settings(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(AisError, match=message):
        ReplayServer([], **kwargs)  # type: ignore[arg-type]


def test_a_port_in_use_is_one_error() -> None:
    with ReplayServer([], accept_timeout_s=0.1) as srv:
        port = srv.port
        with pytest.raises(AisError, match=f"--tcp {port}: cannot listen"):
            ReplayServer([], port=port)


def test_an_empty_replay_still_tells_its_client_it_ended() -> None:
    with ReplayServer([], speed=0, accept_timeout_s=10) as srv:
        assert _read_all(srv.port) == END_OF_REPLAY + b"\r\n"
        assert srv.wait(10)


def test_a_client_that_never_reads_is_dropped_and_the_next_gets_everything():
    """Bounded: 20,000 lines of 200 bytes (4 MB, more than the socket buffers hold)."""
    from save_odd.maritime.ais.replay import ReplayServer, TimedLine

    lines = [TimedLine(float(i), b"!AIVDM," + b"%06d" % i + b"x" * 190) for i in range(20_000)]
    srv = ReplayServer(lines, speed=0, accept_timeout_s=10, send_timeout_s=0.5).start()
    try:
        stuck = socket.create_connection(("127.0.0.1", srv.port), timeout=5)
        stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        deadline = time.monotonic() + 10
        while srv.dropped == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert srv.dropped == 1 and not srv.finished
        assert srv.sent < len(lines)  # unread bytes are not counted as sent
        reader = socket.create_connection(("127.0.0.1", srv.port), timeout=10)
        got = b""
        while chunk := reader.recv(1 << 16):
            got += chunk
        reader.close()
        assert srv.wait(10) and srv.finished and srv.sent == len(lines)
        first = int(got.split(b"\r\n", 1)[0][7:13])
        assert got.count(b"\r\n") == len(lines) - first + 1  # the rest, END_OF_REPLAY included
        stuck.close()
    finally:
        srv.stop()
