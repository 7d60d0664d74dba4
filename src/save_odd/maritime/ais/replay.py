"""Replaying a recorded AIS file as NMEA over TCP on loopback, paced by its timestamps."""

from __future__ import annotations

import bisect
import fcntl
import math
import socket
import struct
import termios
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.errors import AisError
from save_odd.maritime.ais.streams import END_OF_REPLAY

__all__ = ["SEND_TIMEOUT_S", "ReplayServer", "TimedLine", "encode_reports", "pace", "replay_lines"]

_MAX_MMSI = (1 << 30) - 1
SEND_TIMEOUT_S = 10.0
"""Seconds a replay client may take to take one write before it is dropped."""


@dataclass(frozen=True)
class TimedLine:
    """One NMEA line of a replay and the recorded Unix time it is sent at."""

    t: float
    line: bytes


def _tag(t: float) -> str:
    whole = float(t).is_integer()
    return f"c:{int(t)}" if whole else f"c:{round(t * 1000)}"


def _sentence(t: float, data: dict[str, str | int | float | bytes | bool]) -> list[bytes]:
    from pyais.encode import encode_dict

    tag = _tag(t)
    check = 0
    for ch in tag.encode():
        check ^= ch
    head = f"\\{tag}*{check:02X}\\"
    return [(head + s).encode() for s in encode_dict(data, talker_id="AI", sentence_type="VDM")]


def _field(x: float, lo: float, hi: float, missing: float) -> float:
    return float(x) if math.isfinite(x) and lo <= x <= hi else missing


def encode_reports(frame: pd.DataFrame) -> tuple[list[TimedLine], int]:
    """Reports (:data:`~save_odd.maritime.ais.readers.REPORT_COLUMNS`) as timed NMEA lines.

    Each position becomes a type 1 message with an NMEA 4.0 tag block time, in time order (the
    file's order among equal times, so duplicates keep their order); each vessel's type, as the
    offline pipeline takes it (:func:`~save_odd.maritime.ais.pipeline.vessel_ship_types`),
    goes first in a type 5 static message. Values AIS cannot carry are sent as "not
    available" (latitude 91, longitude 181, speed 102.3, course 360), which cleaning drops as it
    drops them offline.

    Returns:
        The lines, and how many reports could not be sent (no usable MMSI or time).
    """
    from save_odd.maritime.ais.pipeline import vessel_ship_types

    types = vessel_ship_types(frame)
    mmsi = pd.to_numeric(frame["mmsi"], errors="coerce").to_numpy(dtype=float)
    time_s = (
        (pd.to_datetime(frame["time"], utc=True) - pd.Timestamp(0, tz="UTC"))
        / pd.Timedelta(seconds=1)
    ).to_numpy(dtype=float, na_value=np.nan)
    ok = np.isfinite(mmsi) & (mmsi > 0) & (mmsi <= _MAX_MMSI) & np.isfinite(time_s)
    order = np.flatnonzero(ok)[np.argsort(time_s[ok], kind="stable")]
    lat, lon = frame["lat"].to_numpy(float), frame["lon"].to_numpy(float)
    sog, cog = frame["sog"].to_numpy(float), frame["cog"].to_numpy(float)
    heading = frame["heading"].to_numpy(float)
    ship = types.to_numpy(dtype=float)
    out: list[TimedLine] = []
    announced: set[int] = set()
    for i in order.tolist():
        m, t = int(mmsi[i]), float(time_s[i])
        if m not in announced:
            announced.add(m)
            if math.isfinite(ship[i]) and 0 <= ship[i] <= 255 and ship[i] == int(ship[i]):
                static: dict[str, str | int | float | bytes | bool] = {
                    "type": 5,
                    "mmsi": m,
                    "ship_type": int(ship[i]),
                }
                out += [TimedLine(t, s) for s in _sentence(t, static)]
        h = heading[i]
        data: dict[str, str | int | float | bytes | bool] = {
            "type": 1,
            "mmsi": m,
            "lat": _field(lat[i], -90, 90, 91.0),
            "lon": _field(lon[i], -180, 180, 181.0),
            "speed": _field(sog[i], 0, 102.2, 102.3),
            "course": _field(cog[i], 0, 359.9, 360.0),
            "heading": int(h) if math.isfinite(h) and 0 <= h <= 359 else 511,
        }
        out += [TimedLine(t, s) for s in _sentence(t, data)]
    return out, int((~ok).sum())


def replay_lines(path: str | Path) -> tuple[list[TimedLine], int]:
    """A recorded AIS file as timed NMEA lines.

    NMEA is sent as it is, line by line, each at the time of the last timed message on or
    before it; CSV files (MarineCadastre, DMA) are read as ``save-odd ais`` reads them and
    encoded with :func:`encode_reports`.

    Returns:
        The lines and how many reports could not be sent.

    Raises:
        AisError: The file is unreadable or in no known format, or NMEA without any time.
    """
    from save_odd.maritime.ais.readers import detect_format, read_ais

    p = Path(path)
    kind = detect_format(p)
    if kind != "nmea":
        return encode_reports(read_ais(p, kind).frame)
    from save_odd.maritime.ais.nmea import decode_lines

    raw = _read_lines(p)
    times = np.full(len(raw), np.nan)
    for item in decode_lines(raw):
        if math.isfinite(item.time_s):
            times[item.line - 1] = item.time_s
    if not np.isfinite(times).any():
        raise AisError(f"{p}: no NMEA line carries a time, so it cannot be paced")
    filled = pd.Series(times).ffill().bfill().to_numpy()
    return [TimedLine(float(t), ln.rstrip(b"\r\n")) for t, ln in zip(filled, raw, strict=True)], 0


def _read_lines(path: Path) -> list[bytes]:
    from save_odd.io.bounded import DATA_LIMIT, gunzip, read_bytes

    data = read_bytes(path, what="AIS file", limit=DATA_LIMIT, error=AisError)
    if data[:2] == b"\x1f\x8b":
        data = gunzip(data, source=path, what="AIS file", error=AisError)
    return data.splitlines()


class ReplayServer:
    """Serves a replay on a TCP port of loopback, one client at a time, paced by the times.

    A line recorded ``dt`` seconds after the one before is sent ``dt / speed`` seconds after it
    (``speed`` 0: as fast as the client reads); a silence in the recording is shortened to at
    most ``max_pause_s`` of wall time. When a client goes, the next one to connect gets the rest
    of the replay; the last line is :data:`~save_odd.maritime.ais.streams.END_OF_REPLAY`.

    Args:
        lines: The replay (:func:`replay_lines`).
        port: TCP port (0: the system picks one; see :attr:`port`).
        host: Address to listen on (loopback).
        speed: Recorded seconds per wall second.
        max_pause_s: Longest wall-time wait between two lines.
        drop_after: Close the first connection after this many lines (to exercise a client's
            reconnection); None never.
        accept_timeout_s: Stop when no client connects for this long (None: wait for ever).
        send_timeout_s: Longest wait for a client to take a write (one that does not read is
            dropped and the next client gets the rest).

    Attributes:
        sent: Lines the clients acknowledged (their TCP took them), not merely written.
        dropped: Clients dropped for not reading in time, or gone mid-replay.
        finished: Every line was acknowledged by a client.
    """

    def __init__(
        self,
        lines: Sequence[TimedLine],
        *,
        port: int = 0,
        host: str = "127.0.0.1",
        speed: float = 60.0,
        max_pause_s: float = 5.0,
        drop_after: int | None = None,
        accept_timeout_s: float | None = None,
        send_timeout_s: float = SEND_TIMEOUT_S,
    ) -> None:
        if not (math.isfinite(speed) and speed >= 0):
            raise AisError(f"--speed must be a number >= 0 (0: no pacing), got {speed!r}")
        if not (math.isfinite(max_pause_s) and max_pause_s >= 0):
            raise AisError(f"--max-pause must be a number >= 0, got {max_pause_s!r}")
        self.lines = list(lines)
        self.speed = float(speed)
        self.max_pause_s = float(max_pause_s)
        self.drop_after = drop_after
        self.accept_timeout_s = accept_timeout_s
        if not (math.isfinite(send_timeout_s) and send_timeout_s > 0):
            raise AisError(f"send timeout must be a number > 0, got {send_timeout_s!r}")
        self.send_timeout_s = float(send_timeout_s)
        self.sent = 0
        self.dropped = 0
        self.connections = 0
        self.finished = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        try:
            self._sock = socket.create_server((host, port))
        except OSError as exc:
            raise AisError(f"--tcp {port}: cannot listen on {host} ({exc.strerror})") from None
        self._sock.settimeout(0.2)
        self.port: int = int(self._sock.getsockname()[1])

    def __enter__(self) -> ReplayServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> ReplayServer:
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.serve, name="ais-replay", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving and close the port."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self._sock.close()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the replay to end; whether it did."""
        if self._thread is not None:
            self._thread.join(timeout)
        return self.finished

    def _accept(self) -> socket.socket | None:
        waited = 0.0
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
                return conn
            except TimeoutError:
                waited += 0.2
                if self.accept_timeout_s is not None and waited >= self.accept_timeout_s:
                    return None
        return None

    def serve(self) -> None:
        """Serve the replay until it ends, is stopped, or no client comes."""
        while (self.sent < len(self.lines) or not self.connections) and not self._stop.is_set():
            conn = self._accept()
            if conn is None:
                return
            self.connections += 1
            with conn:
                self._send(conn)
        if self.sent >= len(self.lines):
            self.finished = True

    def _send(self, conn: socket.socket) -> None:
        """Send the rest of the replay to ``conn``; count only what its peer acknowledged.

        A peer that takes more than ``send_timeout_s`` to take a write (it does not read) is
        dropped, so the next client gets the replay; the lines whose bytes it never
        acknowledged go to that next client too.
        """
        conn.settimeout(self.send_timeout_s)
        limit = self.drop_after if self.connections == 1 else None
        first = self.sent
        times = [x.t for x in self.lines[first:]]
        due = pace(times, self.speed, self.max_pause_s) + time.monotonic()
        ends: list[int] = []  # byte offset after each line queued on this connection
        written = 0
        batch: list[bytes] = []

        def flush() -> None:
            nonlocal written
            data = b"".join(batch)
            conn.sendall(data)
            written += len(data)
            batch.clear()

        try:
            nxt = first
            while nxt < len(self.lines) and not self._stop.is_set():
                if limit is not None and nxt - first >= limit:
                    flush()
                    self._settle(conn, first, ends, written)
                    return  # drop this connection once
                delay = float(due[nxt - first]) - time.monotonic()
                if delay > 0.005 or len(batch) >= 256:
                    flush()
                    self.sent = first + _delivered(conn, ends, written)
                    if delay > 0.005:
                        self._stop.wait(delay)
                line = self.lines[nxt].line + b"\r\n"
                batch.append(line)
                ends.append((ends[-1] if ends else 0) + len(line))
                nxt += 1
            flush()
            if nxt >= len(self.lines):
                end = END_OF_REPLAY + b"\r\n"
                conn.sendall(end)
                written += len(end)
            self._settle(conn, first, ends, written)
        except OSError:  # the client went, or did not read in time
            self.sent = first + _delivered(conn, ends, written)
            self.dropped += 1

    def _settle(self, conn: socket.socket, first: int, ends: list[int], written: int) -> None:
        """Wait (up to ``send_timeout_s``) for the peer to acknowledge what was written."""
        deadline = time.monotonic() + self.send_timeout_s
        while _unacknowledged(conn) > 0 and time.monotonic() < deadline:
            if self._stop.wait(0.01):
                break
        self.sent = first + _delivered(conn, ends, written)
        if _unacknowledged(conn) > 0:
            self.dropped += 1


def _unacknowledged(conn: socket.socket) -> int:
    """Bytes written to ``conn`` that its peer has not acknowledged (Linux ``SIOCOUTQ``).

    Where the query is not available every written byte is taken as unacknowledged until
    the write returns, which :func:`_delivered` then counts as delivered.
    """
    try:
        buf = fcntl.ioctl(conn.fileno(), termios.TIOCOUTQ, b"\0\0\0\0")
    except (OSError, ValueError):
        return 0
    return int(struct.unpack("i", buf)[0])


def _delivered(conn: socket.socket, ends: list[int], written: int) -> int:
    """How many of the lines queued on ``conn`` its peer acknowledged, whole."""
    acked = written - _unacknowledged(conn)
    return bisect.bisect_right(ends, acked)


def pace(
    times: Sequence[float] | npt.NDArray[np.float64], speed: float, max_pause_s: float
) -> npt.NDArray[np.float64]:
    """Wall seconds, from the first line, at which each line of a replay is due.

    ``speed`` recorded seconds pass per wall second (0: all at once); a recorded gap longer
    than ``max_pause_s`` wall seconds is shortened to it; times going back wait nothing.

    >>> pace([0.0, 60.0, 120.0, 7200.0], 60.0, 5.0).tolist()
    [0.0, 1.0, 2.0, 7.0]
    """
    t = np.asarray(times, dtype=np.float64)
    if len(t) == 0 or speed == 0:
        return np.zeros(len(t))
    gaps = np.clip(np.diff(t, prepend=t[0]), 0.0, None) / speed
    return np.cumsum(np.minimum(gaps, max_pause_s))
