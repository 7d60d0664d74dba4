"""Readers for AIS position reports: MarineCadastre CSV, Danish Maritime Authority CSV, NMEA."""

from __future__ import annotations

import gzip
import io
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from save_odd.errors import AisError
from save_odd.maritime.ais.vessel_types import dma_type_codes

__all__ = [
    "REPORT_COLUMNS",
    "AisFormat",
    "RawReports",
    "concat_reports",
    "detect_format",
    "read_ais",
    "read_dma",
    "read_marinecadastre",
    "read_nmea",
]

AisFormat = Literal["marinecadastre", "dma", "nmea"]

REPORT_COLUMNS: tuple[str, ...] = (
    "mmsi",
    "time",
    "lat",
    "lon",
    "sog",
    "cog",
    "heading",
    "ship_type",
    "source",
    "row",
)
"""Columns of every reader's frame: ``mmsi`` (int64, -1 unreadable), ``time`` (UTC, NaT
unreadable), ``lat``/``lon`` (degrees), ``sog`` (knots), ``cog``/``heading`` (degrees),
``ship_type`` (AIS ship-type code, NaN unknown), ``source`` (file name) and ``row`` (1-based
line of the report in its file)."""

_MARINECADASTRE = {"MMSI", "BaseDateTime", "LAT", "LON", "SOG", "COG"}
_DMA = {"# Timestamp", "MMSI", "Latitude", "Longitude", "SOG", "COG"}
_NMEA_START = re.compile(rb"[!$][A-Z]{2}VD[MO],")
_TAG_BLOCK = re.compile(rb"^\\([^\\]*)\\")
_POSITION_TYPES = frozenset({1, 2, 3, 18, 19, 27})
_STATIC_TYPES = frozenset({5, 19, 24})


@dataclass(frozen=True)
class RawReports:
    """Position reports as read, before cleaning.

    Attributes:
        frame: One row per report, columns :data:`REPORT_COLUMNS`.
        undecodable: Lines that could not be decoded at all (NMEA only; CSV rows with bad
            values are kept, and counted by cleaning).
        skipped: Records that are not vessel position reports (base stations, aids to
            navigation, static-only NMEA messages).
    """

    frame: pd.DataFrame
    undecodable: int = 0
    skipped: int = 0


def _open_bytes(path: Path) -> bytes:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AisError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    if data[:2] == b"\x1f\x8b":
        try:
            return gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise AisError(f"{path}: not a readable gzip file ({exc})") from exc
    return data


def detect_format(path: str | Path) -> AisFormat:
    """Guess the format of an AIS file from its first non-empty line.

    Raises:
        AisError: The file is unreadable or in none of the known formats.
    """
    p = Path(path)
    head = _first_line(_open_bytes(p))
    return _format_of(head, p)


def _first_line(data: bytes) -> bytes:
    for line in data[:65536].splitlines():
        if line.strip():
            return line.strip().lstrip(b"\xef\xbb\xbf")
    return b""


def _format_of(head: bytes, path: Path) -> AisFormat:
    if _NMEA_START.search(head):
        return "nmea"
    fields = {f.strip().strip('"') for f in head.decode("utf-8", "replace").split(",")}
    if fields >= _MARINECADASTRE:
        return "marinecadastre"
    if fields >= _DMA or {"Timestamp", "MMSI", "Latitude", "Longitude"} <= fields:
        return "dma"
    raise AisError(
        f"{path}: line 1: not a MarineCadastre CSV (needs {sorted(_MARINECADASTRE)}), "
        f"a Danish Maritime Authority CSV (needs {sorted(_DMA)}) or NMEA AIVDM sentences"
    )


def _read_csv(
    path: Path, data: bytes, usecols: Sequence[str], text: Sequence[str] = ()
) -> pd.DataFrame:
    try:
        return pd.read_csv(
            io.BytesIO(data),
            usecols=list(usecols),
            dtype=dict.fromkeys(text, str),
            skipinitialspace=True,
            low_memory=False,
        )
    except pd.errors.ParserError as exc:
        line = re.search(r"line (\d+)", str(exc))
        row = re.search(r"row (\d+)", str(exc))  # 0-based, header included
        where = (
            f"line {line.group(1)}: " if line else f"line {int(row.group(1)) + 1}: " if row else ""
        )
        raise AisError(f"{path}: {where}malformed CSV ({exc})") from exc
    except ValueError as exc:  # usecols not found
        raise AisError(f"{path}: line 1: {exc}") from exc
    except pd.errors.EmptyDataError as exc:
        raise AisError(f"{path}: empty file") from exc


def _num(col: pd.Series) -> np.ndarray[Any, np.dtype[np.float64]]:
    if pd.api.types.is_numeric_dtype(col.dtype):
        return col.to_numpy(dtype=np.float64, na_value=np.nan)
    return pd.to_numeric(col, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)


def _mmsi(col: pd.Series) -> np.ndarray[Any, np.dtype[np.int64]]:
    x = _num(col)
    ok = np.isfinite(x) & (x == np.round(x)) & (x > 0) & (x < 1e10)
    return np.where(ok, x, -1).astype(np.int64)


def _frame(columns: dict[str, Any], source: str, rows: np.ndarray[Any, Any]) -> pd.DataFrame:
    n = len(rows)
    out = pd.DataFrame(
        {
            "mmsi": columns["mmsi"],
            "time": columns["time"],
            "lat": columns["lat"],
            "lon": columns["lon"],
            "sog": columns["sog"],
            "cog": columns["cog"],
            "heading": columns.get("heading", np.full(n, np.nan)),
            "ship_type": columns.get("ship_type", np.full(n, np.nan)),
            "source": pd.Categorical([source] * n) if n else pd.Categorical([]),
            "row": rows.astype(np.int64),
        }
    )
    return out


def read_marinecadastre(path: str | Path, data: bytes | None = None) -> RawReports:
    """Read a MarineCadastre (NOAA) AIS CSV, gzipped or not.

    Raises:
        AisError: The file is unreadable, not CSV, or lacks a required column (the message
            names the file and line).
    """
    p = Path(path)
    data = _open_bytes(p) if data is None else data
    head = _first_line(data).decode("utf-8", "replace")
    fields = {f.strip() for f in head.split(",")}
    missing = sorted(_MARINECADASTRE - fields)
    if missing:
        raise AisError(f"{p}: line 1: MarineCadastre CSV lacks columns {missing}")
    cols = [*sorted(_MARINECADASTRE), *(c for c in ("Heading", "VesselType") if c in fields)]
    df = _read_csv(p, data, cols, text=["BaseDateTime"])
    time = pd.to_datetime(df["BaseDateTime"], format="ISO8601", errors="coerce", utc=True)
    nan = np.full(len(df), np.nan)
    return RawReports(
        _frame(
            {
                "mmsi": _mmsi(df["MMSI"]),
                "time": time,
                "lat": _num(df["LAT"]),
                "lon": _num(df["LON"]),
                "sog": _num(df["SOG"]),
                "cog": _num(df["COG"]),
                "heading": _num(df["Heading"]) if "Heading" in df else nan,
                "ship_type": _num(df["VesselType"]) if "VesselType" in df else nan,
            },
            p.name,
            np.arange(2, len(df) + 2),
        )
    )


def read_dma(path: str | Path, data: bytes | None = None) -> RawReports:
    """Read a Danish Maritime Authority AIS CSV (``# Timestamp`` as ``dd/mm/yyyy HH:MM:SS``).

    Only Class A and Class B transponders are kept; base stations, aids to navigation and
    search-and-rescue aircraft are counted as ``skipped``. The textual ``Ship type`` is mapped
    to a representative AIS code (see :func:`save_odd.maritime.ais.vessel_types.dma_type_codes`).

    Raises:
        AisError: The file is unreadable, not CSV, or lacks a required column.
    """
    p = Path(path)
    data = _open_bytes(p) if data is None else data
    head = _first_line(data).decode("utf-8", "replace")
    fields = {f.strip().strip('"') for f in head.split(",")}
    tcol = "# Timestamp" if "# Timestamp" in fields else "Timestamp"
    need = {tcol, "MMSI", "Latitude", "Longitude", "SOG", "COG"}
    missing = sorted(need - fields)
    if missing:
        raise AisError(f"{p}: line 1: Danish Maritime Authority CSV lacks columns {missing}")
    optional = [c for c in ("Heading", "Ship type", "Type of mobile") if c in fields]
    df = _read_csv(
        p, data, [*sorted(need), *optional], text=[tcol, *(c for c in optional if c != "Heading")]
    )
    rows = np.arange(2, len(df) + 2)
    if "Type of mobile" in df:
        mobile = df["Type of mobile"].fillna("").str.strip().str.lower()
        vessel = mobile.isin(["class a", "class b"]).to_numpy()
    else:
        vessel = np.ones(len(df), dtype=bool)
    skipped = int((~vessel).sum())
    df = df.loc[vessel].reset_index(drop=True)
    rows = rows[vessel]
    time = pd.to_datetime(df[tcol], format="%d/%m/%Y %H:%M:%S", errors="coerce", utc=True)
    ship_type = (
        dma_type_codes(df["Ship type"].fillna("").to_numpy(dtype=str))
        if "Ship type" in df
        else np.full(len(df), np.nan)
    )
    heading = _num(df["Heading"]) if "Heading" in df else np.full(len(df), np.nan)
    return RawReports(
        _frame(
            {
                "mmsi": _mmsi(df["MMSI"]),
                "time": time,
                "lat": _num(df["Latitude"]),
                "lon": _num(df["Longitude"]),
                "sog": _num(df["SOG"]),
                "cog": _num(df["COG"]),
                "heading": heading,
                "ship_type": ship_type,
            },
            p.name,
            rows,
        ),
        skipped=skipped,
    )


def _nmea_time(line: bytes, start: int) -> float | None:
    """Unix time of a line: tag block ``c:``, a leading ISO/epoch stamp, or a trailing epoch."""
    tag = _TAG_BLOCK.match(line)
    if tag:
        for part in tag.group(1).split(b"*")[0].split(b","):
            if part.startswith(b"c:"):
                try:
                    t = float(part[2:])
                except ValueError:
                    return None
                return t / 1000.0 if t > 1e11 else t
    prefix = line[:start].strip().rstrip(b",;").strip()
    if prefix and not tag:
        try:
            t = float(prefix)
            return t / 1000.0 if t > 1e11 else t
        except ValueError:
            stamp = pd.to_datetime(prefix.decode("ascii", "replace"), errors="coerce", utc=True)
            if stamp is not pd.NaT and not pd.isna(stamp):
                return float(stamp.value) / 1e9
    star = line.rfind(b"*")
    tail = line[star + 3 :].strip().lstrip(b",").strip() if star >= 0 else b""
    if tail:
        try:
            t = float(tail.split(b",")[-1])
            return t / 1000.0 if t > 1e11 else t
        except ValueError:
            return None
    return None


def _sentences(lines: Iterable[bytes]) -> Iterator[tuple[int, float | None, list[bytes] | None]]:
    """Complete messages: (line, time, fragments), or (line, None, None) for garbage."""
    pending: dict[tuple[bytes, bytes], tuple[int, float | None, list[bytes]]] = {}
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        m = _NMEA_START.search(line)
        if m is None:
            yield number, None, None
            continue
        when = _nmea_time(line, m.start())
        star = line.find(b"*", m.start())
        sentence = line[m.start() : star + 3] if star >= 0 else line[m.start() :]
        parts = sentence.split(b",")
        if len(parts) < 7:
            yield number, None, None
            continue
        try:
            count, index = int(parts[1]), int(parts[2])
        except ValueError:
            yield number, None, None
            continue
        if count <= 1:
            yield number, when, [sentence]
            continue
        key = (parts[3], parts[4])
        if index == 1:
            pending[key] = (number, when, [sentence])
        elif key in pending:
            first, t0, frags = pending[key]
            frags.append(sentence)
            if index == count:
                del pending[key]
                yield first, t0 if t0 is not None else when, frags
        else:
            yield number, None, None
    for first, _t, _f in pending.values():
        yield first, None, None


def read_nmea(path: str | Path, data: bytes | None = None) -> RawReports:
    """Read raw NMEA ``!AIVDM``/``!AIVDO`` sentences (decoded with ``pyais``).

    Each line needs a time: an NMEA 4.0 tag block with ``c:<unix seconds>``, a leading unix or
    ISO 8601 stamp, or a trailing unix time after the checksum. Position messages (types 1-3,
    18, 19, 27) become reports; ship types come from static messages (5, 19, 24) of the same
    MMSI anywhere in the file. Undecodable lines are counted, not fatal.

    Raises:
        AisError: The file is unreadable, or no line of it decodes as AIS (names the first
            bad line).
    """
    import pyais
    from pyais.exceptions import AISBaseException

    p = Path(path)
    data = _open_bytes(p) if data is None else data
    rows: list[int] = []
    values: list[tuple[int, float, float, float, float, float, float]] = []
    types: dict[int, int] = {}
    undecodable = skipped = 0
    first_bad: int | None = None
    no_time: int | None = None
    for number, when, frags in _sentences(data.splitlines()):
        if frags is None:
            undecodable += 1
            first_bad = first_bad or number
            continue
        try:
            msg: dict[str, Any] = pyais.decode(*frags).asdict()
        except (AISBaseException, ValueError, IndexError, TypeError):
            undecodable += 1
            first_bad = first_bad or number
            continue
        kind = int(msg.get("msg_type", 0))
        mmsi = int(msg.get("mmsi") or -1)
        if kind in _STATIC_TYPES and msg.get("ship_type") is not None:
            types[mmsi] = int(msg["ship_type"])
        if kind not in _POSITION_TYPES:
            skipped += 1
            continue
        if when is None:
            undecodable += 1
            no_time = no_time or number
            continue
        rows.append(number)
        values.append(
            (
                mmsi,
                when,
                _f(msg.get("lat")),
                _f(msg.get("lon")),
                _f(msg.get("speed")),
                _f(msg.get("course")),
                _f(msg.get("heading")),
            )
        )
    if not values and undecodable:
        reason = (
            f"line {no_time}: AIS sentence without a time (tag block c:, leading or "
            "trailing unix time)"
            if no_time and not first_bad
            else f"line {first_bad}: not a decodable AIS sentence"
        )
        raise AisError(f"{p}: {reason}")
    arr = np.array(values, dtype=np.float64).reshape(-1, 7)
    ids = arr[:, 0].astype(np.int64)
    ids = np.where(ids > 0, ids, -1)
    uniq = np.unique(ids)
    ship = np.array([types.get(int(m), np.nan) for m in uniq], dtype=np.float64)
    ship_type = ship[np.searchsorted(uniq, ids)]
    time = pd.to_datetime(arr[:, 1], unit="s", utc=True)
    return RawReports(
        _frame(
            {
                "mmsi": ids,
                "time": time,
                "lat": arr[:, 2],
                "lon": arr[:, 3],
                "sog": arr[:, 4],
                "cog": arr[:, 5],
                "heading": arr[:, 6],
                "ship_type": ship_type,
            },
            p.name,
            np.asarray(rows, dtype=np.int64),
        ),
        undecodable=undecodable,
        skipped=skipped,
    )


def _f(x: object) -> float:
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return float("nan")


def read_ais(path: str | Path, fmt: AisFormat | None = None) -> RawReports:
    """Read one AIS file in any supported format (detected from its first line if not given)."""
    p = Path(path)
    data = _open_bytes(p)
    kind = fmt or _format_of(_first_line(data), p)
    reader = {"marinecadastre": read_marinecadastre, "dma": read_dma, "nmea": read_nmea}[kind]
    return reader(p, data)


def concat_reports(parts: Sequence[RawReports]) -> RawReports:
    """Join the reports of several files (row numbers stay per file, ``source`` tells which)."""
    frames = [r.frame for r in parts]
    if not frames:
        frame = _frame(
            {k: np.empty(0) for k in ("mmsi", "lat", "lon", "sog", "cog")}
            | {"time": pd.to_datetime(np.empty(0), utc=True), "mmsi": np.empty(0, dtype=np.int64)},
            "",
            np.empty(0, np.int64),
        )
    else:
        sources = pd.api.types.union_categoricals([f["source"] for f in frames])
        frame = pd.concat(frames, ignore_index=True)
        frame["source"] = pd.Categorical(frame["source"].astype(str), categories=sources.categories)
    return RawReports(frame, sum(r.undecodable for r in parts), sum(r.skipped for r in parts))
