"""NMEA stream sources for the live monitor: TCP and UDP (pyais sockets), files; reconnection."""

from __future__ import annotations

import gzip
import re
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from save_odd.errors import AisError

__all__ = ["END_OF_REPLAY", "Backoff", "Source", "parse_source", "source_lines"]

END_OF_REPLAY = b"# save-odd ais-replay: end"
"""The line ``save-odd ais-replay`` sends last: the monitor ends there, instead of
reconnecting (a comment, so any other NMEA reader skips it)."""

_URL = re.compile(r"^(tcp|udp)://([^:/]+):(\d+)/?$")


@dataclass(frozen=True)
class Source:
    """Where NMEA comes from: ``tcp://HOST:PORT``, ``udp://HOST:PORT`` or a file.

    Attributes:
        kind: ``tcp``, ``udp`` or ``file``.
        text: As given.
        host: Host (TCP: the server; UDP: the address to listen on).
        port: Port.
        path: The file.
    """

    kind: Literal["tcp", "udp", "file"]
    text: str
    host: str = ""
    port: int = 0
    path: Path | None = None


def parse_source(text: str) -> Source:
    """Read ``--nmea``: a ``tcp://`` or ``udp://`` URL with host and port, else a file path.

    Raises:
        AisError: A URL without a valid port, or a file that does not exist.

    >>> parse_source("tcp://127.0.0.1:5631").port
    5631
    """
    m = _URL.match(text)
    if m is not None:
        port = int(m.group(3))
        if not 0 < port < 65536:
            raise AisError(f"--nmea {text}: port must be 1..65535, got {port}")
        kind: Literal["tcp", "udp"] = "tcp" if m.group(1) == "tcp" else "udp"
        return Source(kind, text, m.group(2), port)
    if "://" in text:
        raise AisError(f"--nmea {text}: expected tcp://HOST:PORT, udp://HOST:PORT or a file")
    path = Path(text)
    if not path.is_file():
        raise AisError(f"--nmea {text}: no such file")
    return Source("file", text, path=path)


@dataclass(frozen=True)
class Backoff:
    """Reconnection after a lost or refused TCP connection.

    Attributes:
        retries: Reconnections tried in a row before giving up (a line received resets it).
        first_s: Wait before the first one, seconds; each next one waits twice as long ...
        max_s: ... up to this.
        timeout_s: A connection silent this long counts as lost (None: wait for ever).
    """

    retries: int = 5
    first_s: float = 0.5
    max_s: float = 30.0
    timeout_s: float | None = 60.0

    def wait(self, attempt: int) -> float:
        """Seconds to wait before reconnection ``attempt`` (1, 2, ...).

        >>> [Backoff(first_s=1, max_s=5).wait(a) for a in (1, 2, 3, 4)]
        [1.0, 2.0, 4.0, 5.0]
        """
        return float(min(self.max_s, self.first_s * 2 ** (attempt - 1)))


def _file_lines(path: Path) -> Iterator[bytes]:
    from pyais.stream import FileReaderStream

    with path.open("rb") as fh:
        gz = fh.read(2) == b"\x1f\x8b"
    if gz:
        with gzip.open(path, "rb") as fh:
            yield from fh
        return
    stream = FileReaderStream(str(path))
    try:
        yield from stream.read()
    finally:
        stream.close()


def _tcp_lines(
    src: Source, backoff: Backoff, on_reconnect: Callable[[int, str], None] | None
) -> Iterator[bytes]:
    from pyais.stream import SocketStream

    attempt = 0
    while True:
        why = ""
        try:
            sock = socket.create_connection((src.host, src.port), timeout=backoff.timeout_s)
        except OSError as exc:
            why = f"cannot connect ({exc.strerror or exc})"
        else:
            with sock:
                try:
                    for line in SocketStream(sock).read():
                        if line.strip() == END_OF_REPLAY:
                            return
                        attempt = 0
                        yield line
                    why = "connection closed"
                except TimeoutError:
                    why = f"no data for {backoff.timeout_s:g} s"
                except OSError as exc:
                    why = f"connection lost ({exc.strerror or exc})"
        attempt += 1
        if attempt > backoff.retries:
            raise AisError(f"{src.text}: {why}; gave up after {backoff.retries} reconnection(s)")
        if on_reconnect is not None:
            on_reconnect(attempt, why)
        time.sleep(backoff.wait(attempt))


def _udp_lines(src: Source, idle_s: float | None) -> Iterator[bytes]:
    from pyais.stream import SocketStream

    class Datagrams(SocketStream):
        def recv(self) -> bytes:
            return bytes(sock.recvfrom(self.BUF_SIZE)[0])

    try:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((src.host, src.port))
    except OSError as exc:
        raise AisError(f"{src.text}: cannot listen ({exc.strerror or exc})") from None
    sock.settimeout(idle_s)
    with sock:
        try:
            for line in Datagrams(sock).read():
                if line.strip() == END_OF_REPLAY:
                    return
                yield line
        except TimeoutError:
            return  # silent for idle_s: the stream is over


def source_lines(
    src: Source,
    *,
    backoff: Backoff | None = None,
    on_reconnect: Callable[[int, str], None] | None = None,
) -> Iterator[bytes]:
    """The NMEA lines of a source, as they arrive.

    A file ends at its end. A TCP connection that closes, fails or stays silent longer than
    ``backoff.timeout_s`` is opened again after a growing wait (:class:`Backoff`), until the
    :data:`END_OF_REPLAY` line or ``backoff.retries`` failures in a row. A UDP listener ends
    after ``backoff.timeout_s`` without a datagram (never, if None).

    Raises:
        AisError: The reconnections were all refused, or a UDP port cannot be bound.
    """
    policy = backoff or Backoff()
    if src.kind == "file":
        assert src.path is not None
        return _file_lines(src.path)
    if src.kind == "tcp":
        return _tcp_lines(src, policy, on_reconnect)
    return _udp_lines(src, policy.timeout_s)
