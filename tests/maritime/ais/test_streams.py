"""Stream sources: URLs and files, TCP reconnection with back-off, UDP, the end of a replay."""

from __future__ import annotations

import gzip
import socket
import threading
from pathlib import Path

import pytest

from save_odd.errors import AisError
from save_odd.maritime.ais.replay import ReplayServer, TimedLine
from save_odd.maritime.ais.streams import Backoff, Source, parse_source, source_lines


def test_sources_are_parsed(tmp_path: Path) -> None:
    f = tmp_path / "x.nmea"
    f.write_bytes(b"")
    assert parse_source("tcp://127.0.0.1:10110") == Source(
        "tcp", "tcp://127.0.0.1:10110", "127.0.0.1", 10110
    )
    assert parse_source("udp://0.0.0.0:10110/").kind == "udp"
    assert parse_source(str(f)) == Source("file", str(f), path=f)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("tcp://host:0", "port must be 1..65535"),
        ("tcp://host:70000", "port must be 1..65535"),
        ("http://host:80", "expected tcp://HOST:PORT"),
        ("tcp://host", "expected tcp://HOST:PORT"),
        ("no/such/file.nmea", "no such file"),
    ],
)
def test_bad_sources_are_one_error(text: str, message: str) -> None:
    with pytest.raises(AisError, match=message):
        parse_source(text)


def test_backoff_doubles_up_to_its_ceiling() -> None:
    assert [Backoff(first_s=0.5, max_s=3.0).wait(a) for a in range(1, 6)] == [
        0.5,
        1.0,
        2.0,
        3.0,
        3.0,
    ]


def test_files_plain_and_gzipped(tmp_path: Path) -> None:
    plain, packed = tmp_path / "a.nmea", tmp_path / "b.nmea.gz"
    plain.write_bytes(b"one\ntwo\n")
    packed.write_bytes(gzip.compress(b"one\ntwo\n"))
    for path in (plain, packed):
        assert [x.strip() for x in source_lines(parse_source(str(path)))] == [b"one", b"two"]


def test_tcp_reconnects_after_a_drop_and_ends_with_the_replay() -> None:
    lines = [TimedLine(float(i), b"l%d" % i) for i in range(50)]
    seen: list[tuple[int, str]] = []
    with ReplayServer(lines, speed=0, drop_after=20, accept_timeout_s=10) as srv:
        got = list(
            source_lines(
                parse_source(f"tcp://127.0.0.1:{srv.port}"),
                backoff=Backoff(retries=2, first_s=0.01, timeout_s=10),
                on_reconnect=lambda a, why: seen.append((a, why)),
            )
        )
    assert [x.strip() for x in got] == [x.line for x in lines]
    assert seen == [(1, "connection closed")]


def test_tcp_gives_up_after_its_retries() -> None:
    with socket.socket() as s:  # a port with nobody listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    seen: list[int] = []
    with pytest.raises(AisError, match=r"cannot connect .*gave up after 2 reconnection"):
        list(
            source_lines(
                parse_source(f"tcp://127.0.0.1:{port}"),
                backoff=Backoff(retries=2, first_s=0.01),
                on_reconnect=lambda a, why: seen.append(a),
            )
        )
    assert seen == [1, 2]


def test_a_silent_tcp_server_counts_as_lost() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(5)
    port = server.getsockname()[1]
    held: list[socket.socket] = []

    def accept() -> None:
        for _ in range(2):
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.sendall(b"hello\n")
            held.append(conn)

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        with pytest.raises(AisError, match=r"no data for 0.2 s; gave up after 1"):
            list(
                source_lines(
                    parse_source(f"tcp://127.0.0.1:{port}"),
                    backoff=Backoff(retries=1, first_s=0.01, timeout_s=0.2),
                )
            )
    finally:
        thread.join(5)
        for c in held:
            c.close()
        server.close()


def test_udp_datagrams_until_the_end_line() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    got: list[bytes] = []
    src = parse_source(f"udp://127.0.0.1:{port}")
    reader = threading.Thread(
        target=lambda: got.extend(source_lines(src, backoff=Backoff(timeout_s=5))), daemon=True
    )
    reader.start()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:
        for _ in range(100):  # until the listener is bound and has read the first one
            out.sendto(b"a\nb\n", ("127.0.0.1", port))
            reader.join(0.02)
            if got:
                break
        out.sendto(b"# save-odd ais-replay: end\n", ("127.0.0.1", port))
    reader.join(10)
    assert not reader.is_alive()
    assert got[:2] == [b"a\n", b"b\n"]


def test_a_silent_udp_port_ends_the_stream() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    src = parse_source(f"udp://127.0.0.1:{port}")
    assert list(source_lines(src, backoff=Backoff(timeout_s=0.1))) == []
