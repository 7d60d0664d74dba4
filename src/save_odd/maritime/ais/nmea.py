"""NMEA as it is found: AIS sentences, their times, fragments, comments and wrappers, decoded."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

from save_odd.errors import AisError

__all__ = [
    "EPOCH_MS_FROM",
    "NMEA_TIME_SOURCES",
    "TIME_RANGE",
    "NmeaItem",
    "NmeaRecords",
    "decode_lines",
    "is_nmea_line",
    "parse_nmea",
    "unix_seconds",
]

EPOCH_MS_FROM = 1e10
"""A Unix time at or above this is in milliseconds, below it in seconds.

The rule goes by magnitude: 1e10 seconds is the year 2286 and 1e10 milliseconds is April 1970,
so no time a real AIS receiver stamps (1990 onwards, in either unit) sits on the wrong side. Ten
digits or fewer read as seconds (``c:1671620143``: 2022-12-21), eleven or more as
milliseconds (``c:1671620143000``: the same instant)."""

TIME_RANGE: tuple[datetime, datetime] = (
    datetime(1677, 9, 22, tzinfo=UTC),
    datetime(2262, 4, 11, tzinfo=UTC),
)
"""Times must lie in ``[TIME_RANGE[0], TIME_RANGE[1])``, pandas' nanosecond range: a report whose
time falls outside it is an error naming the file and line (every reader checks it)."""

_EARLIEST_S = TIME_RANGE[0].timestamp()
_LATEST_S = TIME_RANGE[1].timestamp()
_OUTSIDE = f"is outside the supported range {TIME_RANGE[0].date()} .. {TIME_RANGE[1].date()}"

NMEA_TIME_SOURCES = (
    "a tag block c: (Unix seconds or milliseconds)",
    "a leading ISO 8601 or Unix time",
    "a trailing Unix time after the checksum",
    "a Gatehouse $PGHP wrapper on the line before",
)
"""Where a sentence's time may come from, in the order they are tried."""

_AIS = re.compile(rb"[!$][A-Z]{2}VD[MO],")
_GATEHOUSE = re.compile(rb"\$PGHP,")
_OTHER = re.compile(rb"^(?:\\[^\\]*\\)?[!$][A-Z][A-Z0-9]{3,},")
_TAG_BLOCK = re.compile(rb"^\\([^\\]*)\\")
_POSITION_TYPES = frozenset({1, 2, 3, 18, 19, 27})
_STATIC_TYPES = frozenset({5, 19, 24})

_Kind = Literal["garbage", "other", "message", "bad_time", "bad_checksum"]


@dataclass(frozen=True)
class NmeaRecords:
    """The position reports of one NMEA file, as plain columns.

    Attributes:
        rows: 1-based line of each report (its first fragment).
        mmsi: MMSI of each report (-1 unreadable).
        time_s: Unix time, seconds.
        lat: Latitude, degrees.
        lon: Longitude, degrees.
        sog: Speed over ground, knots.
        cog: Course over ground, degrees.
        heading: True heading, degrees.
        ship_types: AIS ship-type code per MMSI, from static messages anywhere in the file.
        undecodable: Lines no decoder could read (a bad checksum included), and position
            reports without a time.
        skipped: Records that are not vessel positions (static messages, base stations, other
            NMEA sentences).
        bad_checksum: Sentences whose checksum did not match (counted in ``undecodable``).
    """

    rows: list[int] = field(default_factory=list)
    mmsi: list[int] = field(default_factory=list)
    time_s: list[float] = field(default_factory=list)
    lat: list[float] = field(default_factory=list)
    lon: list[float] = field(default_factory=list)
    sog: list[float] = field(default_factory=list)
    cog: list[float] = field(default_factory=list)
    heading: list[float] = field(default_factory=list)
    ship_types: dict[int, int] = field(default_factory=dict)
    undecodable: int = 0
    skipped: int = 0
    bad_checksum: int = 0


def is_nmea_line(line: bytes) -> bool:
    r"""Whether a line holds an AIS sentence or a Gatehouse wrapper (for format detection).

    >>> is_nmea_line(b"\\c:1671620143*0B\\!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23")
    True
    >>> is_nmea_line(b"$PGHP,1,2020,12,31,23,59,58,239,0,0,0,1,2C*5B")
    True
    >>> is_nmea_line(b"MMSI,BaseDateTime,LAT,LON")
    False
    """
    return bool(_AIS.search(line) or _GATEHOUSE.search(line))


def unix_seconds(value: float) -> float:
    """Seconds from a Unix time in seconds or milliseconds (see :data:`EPOCH_MS_FROM`).

    Raises:
        ValueError: The time is not finite or lies outside :data:`TIME_RANGE`.

    >>> unix_seconds(1671620143), unix_seconds(1671620143000)
    (1671620143.0, 1671620143.0)
    """
    t = float(value)
    if not math.isfinite(t):
        raise ValueError("is not a finite number")
    return _in_range(t / 1000.0 if abs(t) >= EPOCH_MS_FROM else t)


def _in_range(t: float) -> float:
    """``t`` (Unix seconds) if it lies within :data:`TIME_RANGE`."""
    if not _EARLIEST_S <= t < _LATEST_S:
        raise ValueError(_OUTSIDE)
    return t


def _number_time(text: bytes, what: str) -> float | None:
    """A Unix time written as a number, or None if ``text`` is not a number."""
    try:
        value = float(text)
    except ValueError:
        return None
    try:
        return unix_seconds(value)
    except ValueError as exc:
        raise ValueError(f"{what} {exc}") from None


def _stamp_time(text: bytes) -> float | None:
    """An ISO 8601 (or other pandas-readable) date, or None."""
    import pandas as pd

    shown = text.decode("ascii", "replace")
    try:
        stamp = pd.to_datetime(shown, utc=True)
    except (ValueError, TypeError, OverflowError):
        return None
    if pd.isna(stamp):
        return None
    try:
        return _in_range(float(stamp.timestamp()))
    except ValueError as exc:
        raise ValueError(f"leading time {shown} {exc}") from None


def _line_time(line: bytes, start: int) -> float | None:
    """Unix time of a sentence line: tag block ``c:``, a leading stamp, or a trailing epoch."""
    tag = _TAG_BLOCK.match(line)
    if tag:
        for part in tag.group(1).split(b"*")[0].split(b","):
            if part.startswith(b"c:"):
                shown = part.decode("ascii", "replace")
                return _number_time(part[2:], f"tag block time {shown}")
        return None
    prefix = line[:start].strip().rstrip(b",;").strip()
    if prefix:
        t = _number_time(prefix, f"leading time {prefix.decode('ascii', 'replace')}")
        return t if t is not None else _stamp_time(prefix)
    star = line.find(b"*", start)
    tail = line[star + 3 :].strip().lstrip(b",").strip() if star >= 0 else b""
    if not tail:
        return None
    last = tail.split(b",")[-1]
    return _number_time(last, f"trailing time {last.decode('ascii', 'replace')}")


def _gatehouse_time(wrapper: bytes) -> float | None:
    """The time a ``$PGHP,1,...`` wrapper gives the next sentence, or None if unreadable."""
    fields = wrapper.split(b"*")[0].split(b",")
    if len(fields) < 9 or fields[1] != b"1":
        return None
    try:
        y, mo, d, h, mi, s, ms = (int(f) for f in fields[2:9])
        when = datetime(y, mo, d, h, mi, s, ms * 1000, tzinfo=UTC)
    except (ValueError, OverflowError):  # a field past what datetime takes: no usable time
        return None
    try:
        return _in_range(when.timestamp())
    except ValueError as exc:
        raise ValueError(f"$PGHP time {when:%Y-%m-%d %H:%M:%S} {exc}") from None


def _sentences(
    lines: Iterable[bytes],
) -> Iterator[tuple[int, _Kind, float | str | None, list[bytes]]]:
    """Complete messages as ``(line, kind, time, fragments)``; comments and blanks are dropped.

    A Gatehouse wrapper's time goes to the sentence on the next line that carries one. A time
    out of range comes as kind ``bad_time`` with the reason in place of the time.
    """
    pending: dict[tuple[bytes, bytes], tuple[int, float | None, list[bytes]]] = {}
    wrapper: float | None = None
    for number, raw in enumerate(lines, start=1):
        line = (raw.removeprefix(b"\xef\xbb\xbf") if number == 1 else raw).strip()
        if not line or line.startswith(b"#"):
            continue
        try:
            if g := _GATEHOUSE.search(line):
                wrapper = _gatehouse_time(line[g.start() :])
                if wrapper is None:
                    yield number, "garbage", None, []
                continue
            m = _AIS.search(line)
            if m is None:
                yield number, "other" if _OTHER.match(line) else "garbage", None, []
                continue
            when = _line_time(line, m.start())
        except ValueError as exc:
            wrapper = None
            yield number, "bad_time", str(exc), []
            continue
        if when is None:
            when = wrapper
        wrapper = None
        star = line.find(b"*", m.start())
        sentence = line[m.start() : star + 3] if star >= 0 else line[m.start() :]
        if not checksum_ok(sentence):
            yield number, "bad_checksum", None, []
            continue
        parts = sentence.split(b",")
        try:
            count, index = int(parts[1]), int(parts[2])
        except (ValueError, IndexError):
            count = index = -1
        if len(parts) < 7 or count < 0:
            yield number, "garbage", None, []
        elif count <= 1:
            yield number, "message", when, [sentence]
        elif index == 1:
            pending[(parts[3], parts[4])] = (number, when, [sentence])
        elif (key := (parts[3], parts[4])) in pending:
            first, t0, frags = pending[key]
            frags.append(sentence)
            if index == count:
                del pending[key]
                yield first, "message", t0 if t0 is not None else when, frags
        else:
            yield number, "garbage", None, []
    for first, _t, _f in pending.values():
        yield first, "garbage", None, []


def checksum_ok(sentence: bytes) -> bool:
    r"""Whether a sentence's ``*hh`` checksum is the XOR of its bytes between ``!`` and ``*``.

    A flipped payload character moves a position by kilometres, so a sentence that does not
    match (or carries no checksum) is never decoded.

    >>> checksum_ok(b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23")
    True
    >>> checksum_ok(b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Iq,0*23")
    False
    """
    star = sentence.rfind(b"*")
    if star < 1 or len(sentence) < star + 3:
        return False
    try:
        given = int(sentence[star + 1 : star + 3], 16)
    except ValueError:
        return False
    total = 0
    for byte in sentence[1:star]:
        total ^= byte
    return total == given


def _f(x: object) -> float:
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return float("nan")


@dataclass(frozen=True)
class NmeaItem:
    """One decoded NMEA message (or a line that decoded to nothing), in stream order.

    Attributes:
        line: 1-based line of the message (its first fragment).
        kind: ``position`` (a vessel position report with a time), ``static`` (a static
            message naming a ship type), ``other`` (any other NMEA or AIS message),
            ``garbage`` (undecodable), ``untimed`` (a position report without a time),
            ``bad_time`` (a time outside :data:`TIME_RANGE`; ``reason`` says which) or
            ``bad_checksum`` (a sentence whose checksum does not match: not decoded).
        mmsi: The MMSI (-1 unknown).
        time_s: Unix time, seconds (NaN when the message carried none).
        values: ``(lat, lon, sog, cog, heading)`` (positions only).
        ship_type: AIS ship-type code (static messages, and type 19 positions).
        reason: Why a time was refused (``bad_time`` only).
    """

    line: int
    kind: Literal["position", "static", "other", "garbage", "untimed", "bad_time", "bad_checksum"]
    mmsi: int = -1
    time_s: float = math.nan
    values: tuple[float, float, float, float, float] = (math.nan,) * 5
    ship_type: int | None = None
    reason: str = ""


def decode_lines(lines: Iterable[bytes]) -> Iterator[NmeaItem]:
    """Decode NMEA lines (``pyais``) one message at a time, as they come: files or live streams.

    The one decoder of NMEA in the library (:func:`parse_nmea` reads files with it, the live
    monitor streams): times as :func:`parse_nmea` describes, multi-sentence messages joined,
    comments and blank lines skipped, nothing raised for a bad line.
    """
    import pyais
    from pyais.exceptions import AISBaseException

    for number, kind, when, frags in _sentences(lines):
        if kind == "bad_time":
            yield NmeaItem(number, "bad_time", reason=str(when))
            continue
        if kind != "message":
            yield NmeaItem(number, kind)
            continue
        t = math.nan if when is None else float(when)
        try:
            msg: dict[str, Any] = pyais.decode(*frags).asdict()
        except (AISBaseException, ValueError, IndexError, TypeError):
            yield NmeaItem(number, "garbage", time_s=t)
            continue
        msg_type = int(msg.get("msg_type", 0))
        mmsi = int(msg.get("mmsi") or -1)
        ship = msg.get("ship_type")
        ship_type = int(ship) if msg_type in _STATIC_TYPES and ship is not None else None
        if msg_type not in _POSITION_TYPES:
            what: Literal["other", "static"] = "other" if ship_type is None else "static"
            yield NmeaItem(number, what, mmsi, time_s=t, ship_type=ship_type)
            continue
        if when is None:
            yield NmeaItem(number, "untimed", mmsi, ship_type=ship_type)
            continue
        values = tuple(_f(msg.get(k)) for k in ("lat", "lon", "speed", "course", "heading"))
        yield NmeaItem(number, "position", mmsi, t, values, ship_type)  # type: ignore[arg-type]


def parse_nmea(data: bytes, path: str | Path) -> NmeaRecords:
    """Decode the AIS sentences of an NMEA file (``pyais``) into position records.

    A sentence's time comes from, in order: an NMEA 4.0 tag block ``c:`` (Unix seconds or
    milliseconds, told apart by :data:`EPOCH_MS_FROM`), a leading ISO 8601 or Unix stamp, a
    trailing Unix time after the checksum, or the Gatehouse ``$PGHP`` wrapper on the line
    before. Lines starting with ``#`` and blank lines are skipped; other NMEA sentences are
    counted as skipped; undecodable lines are counted, never fatal.

    Raises:
        AisError: A time is out of range (names the line); no line carries a time while
            position reports do; or no line decodes as AIS (names the first bad line).
    """
    p = Path(path)
    rows: list[int] = []
    mmsis: list[int] = []
    times: list[float] = []
    values: list[tuple[float, float, float, float, float]] = []
    ship_types: dict[int, int] = {}
    undecodable = skipped = untimed = timed = bad_sums = 0
    first_bad: int | None = None
    no_time: int | None = None
    for item in decode_lines(data.splitlines()):
        number, kind = item.line, item.kind
        if kind == "bad_time":
            raise AisError(f"{p}: line {number}: {item.reason}")
        timed += not math.isnan(item.time_s)
        if item.ship_type is not None:
            ship_types[item.mmsi] = item.ship_type
        if kind in ("garbage", "bad_checksum"):
            undecodable += 1
            bad_sums += kind == "bad_checksum"
            first_bad = first_bad or number
            continue
        if kind in ("other", "static"):
            skipped += 1
            continue
        if kind == "untimed":
            undecodable += 1
            untimed += 1
            no_time = no_time or number
            continue
        rows.append(number)
        mmsis.append(item.mmsi)
        times.append(item.time_s)
        values.append(item.values)
    if not rows and untimed and not timed:
        raise AisError(
            f"{p}: no line carries a time, so its {untimed} position report(s) cannot be "
            f"placed; a time may come from {', '.join(NMEA_TIME_SOURCES)}"
        )
    if not rows and undecodable:
        reason = (
            f"line {no_time}: AIS position report without a time ({', '.join(NMEA_TIME_SOURCES)})"
            if no_time and not first_bad
            else f"line {first_bad}: not a decodable AIS sentence"
        )
        raise AisError(f"{p}: {reason}")
    cols = [list(c) for c in zip(*values, strict=True)] if values else [[] for _ in range(5)]
    lat, lon, sog, cog, heading = cols
    return NmeaRecords(
        rows=rows,
        mmsi=mmsis,
        time_s=times,
        lat=lat,
        lon=lon,
        sog=sog,
        cog=cog,
        heading=heading,
        ship_types=ship_types,
        undecodable=undecodable,
        skipped=skipped,
        bad_checksum=bad_sums,
    )
