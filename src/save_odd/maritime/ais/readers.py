"""Readers for AIS position reports: MarineCadastre CSV, Danish Maritime Authority CSV, NMEA."""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from save_odd.errors import AisError
from save_odd.io.bounded import DATA_LIMIT, gunzip, read_bytes
from save_odd.maritime.ais.nmea import TIME_RANGE, NmeaRecords, is_nmea_line, parse_nmea
from save_odd.maritime.ais.vessel_types import dma_type_codes

__all__ = [
    "REPORT_COLUMNS",
    "AisFormat",
    "RawReports",
    "concat_reports",
    "detect_format",
    "nmea_reports",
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
"""Columns of every reader's frame: ``mmsi`` (int64, -1 unreadable), ``time`` (UTC nanoseconds,
NaT unreadable; a time outside :data:`save_odd.maritime.ais.nmea.TIME_RANGE` is an error naming
file and line), ``lat``/``lon`` (degrees), ``sog`` (knots), ``cog``/``heading`` (degrees),
``ship_type`` (AIS ship-type code, NaN unknown), ``source`` (file name) and ``row`` (1-based
line of the report in its file)."""

_MARINECADASTRE = {"MMSI", "BaseDateTime", "LAT", "LON", "SOG", "COG"}
_DMA = {"# Timestamp", "MMSI", "Latitude", "Longitude", "SOG", "COG"}
_EARLIEST, _LATEST = (pd.Timestamp(t) for t in TIME_RANGE)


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
    data = read_bytes(path, what="AIS file", limit=DATA_LIMIT, error=AisError)
    if data[:2] == b"\x1f\x8b":
        return gunzip(data, source=path, what="AIS file", error=AisError)
    return data


def detect_format(path: str | Path) -> AisFormat:
    """Guess the format of an AIS file from its first line that is neither blank nor a comment.

    Raises:
        AisError: The file is unreadable or in none of the known formats.
    """
    p = Path(path)
    return _format_of(_open_bytes(p), p)


def _first_line(data: bytes) -> bytes:
    for line in data[:65536].splitlines():
        if line.strip():
            return line.strip().lstrip(b"\xef\xbb\xbf")
    return b""


def _csv_format(head: bytes) -> AisFormat | None:
    fields = {f.strip().strip('"') for f in head.decode("utf-8", "replace").split(",")}
    if fields >= _MARINECADASTRE:
        return "marinecadastre"
    if fields >= _DMA or {"Timestamp", "MMSI", "Latitude", "Longitude"} <= fields:
        return "dma"
    return None


def _format_of(data: bytes, path: Path) -> AisFormat:
    """The format named by the first line that is not blank or a ``#`` comment."""
    for number, raw in enumerate(data[: 1 << 20].removeprefix(b"\xef\xbb\xbf").splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        if is_nmea_line(line):
            return "nmea"
        kind = _csv_format(line)
        if kind is not None:
            return kind
        if line.startswith(b"#"):
            continue  # a comment (NMEA logs carry them; the DMA header was checked above)
        raise AisError(
            f"{path}: line {number}: not a MarineCadastre CSV (needs {sorted(_MARINECADASTRE)}), "
            f"a Danish Maritime Authority CSV (needs {sorted(_DMA)}) or NMEA AIVDM sentences"
        )
    raise AisError(f"{path}: no AIS data (the file is empty or holds only comments)")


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


def _check_times(time: pd.Series, path: Path, rows: np.ndarray[Any, Any]) -> pd.Series:
    """Times as nanoseconds (UTC); one outside 1677-09-22 .. 2262-04-11 is an error."""
    series = pd.Series(time).reset_index(drop=True)
    bad = ((series < _EARLIEST) | (series >= _LATEST)).to_numpy(dtype=bool)
    if bad.any():
        i = int(np.argmax(bad))
        raise AisError(
            f"{path}: line {int(rows[i])}: time {series.iloc[i]} is outside the supported "
            f"range {_EARLIEST.date()} .. {_LATEST.date()}"
        )
    out: pd.Series = series.dt.as_unit("ns")
    return out


def _frame(columns: dict[str, Any], path: Path, rows: np.ndarray[Any, Any]) -> pd.DataFrame:
    n = len(rows)
    source = path.name
    out = pd.DataFrame(
        {
            "mmsi": columns["mmsi"],
            "time": _check_times(columns["time"], path, rows),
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
    ship_type = _num(df["VesselType"]) if "VesselType" in df else np.full(len(df), np.nan)
    columns = {"mmsi": "MMSI", "lat": "LAT", "lon": "LON", "sog": "SOG", "cog": "COG"}
    return _vendor_reports(df, p, np.arange(2, len(df) + 2), time, ship_type, columns)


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
    columns = {"mmsi": "MMSI", "lat": "Latitude", "lon": "Longitude", "sog": "SOG", "cog": "COG"}
    return _vendor_reports(df, p, rows, time, ship_type, columns, skipped=skipped)


def _vendor_reports(
    df: pd.DataFrame,
    path: Path,
    rows: Any,
    time: Any,
    ship_type: Any,
    columns: dict[str, str],
    *,
    skipped: int = 0,
) -> RawReports:
    """The canonical reports of a vendor CSV, one row of ``df`` each.

    ``columns`` maps mmsi, lat, lon, sog and cog to the vendor's column names; ``Heading``,
    where the file has it, is the heading (else NaN).
    """
    heading = _num(df["Heading"]) if "Heading" in df else np.full(len(df), np.nan)
    values = {name: _num(df[columns[name]]) for name in ("lat", "lon", "sog", "cog")}
    return RawReports(
        _frame(
            {
                "mmsi": _mmsi(df[columns["mmsi"]]),
                "time": time,
                **values,
                "heading": heading,
                "ship_type": ship_type,
            },
            path,
            rows,
        ),
        skipped=skipped,
    )


def read_nmea(path: str | Path, data: bytes | None = None) -> RawReports:
    """Read raw NMEA ``!AIVDM``/``!AIVDO`` sentences (decoded with ``pyais``).

    Each report needs a time: an NMEA 4.0 tag block ``c:`` (Unix seconds or milliseconds, by
    magnitude: :data:`save_odd.maritime.ais.nmea.EPOCH_MS_FROM`), a Gatehouse ``$PGHP`` wrapper
    on the line before, a leading Unix or ISO 8601 stamp, or a trailing Unix time after the
    checksum. Position messages (types 1-3, 18, 19, 27) become reports; ship types come from
    static messages (5, 19, 24) of the same MMSI anywhere in the file. Comments (``#``) and
    blank lines are skipped; undecodable lines are counted, not fatal.

    Raises:
        AisError: The file is unreadable, a time is out of range (names the line), no line
            carries a time, or no line of it decodes as AIS (names the first bad line).
    """
    p = Path(path)
    data = _open_bytes(p) if data is None else data
    return nmea_reports(parse_nmea(data, p), p)


def nmea_reports(rec: NmeaRecords, path: str | Path) -> RawReports:
    """Decoded NMEA position records as reports (:data:`REPORT_COLUMNS`), ``source`` ``path``.

    Each report takes the ship type its MMSI has in ``rec.ship_types`` (NaN if none); times are
    kept to whole milliseconds.
    """
    p = Path(path)
    ids = np.asarray(rec.mmsi, dtype=np.int64)
    ids = np.where(ids > 0, ids, -1)
    uniq = np.unique(ids)
    ship = np.array([rec.ship_types.get(int(m), np.nan) for m in uniq], dtype=np.float64)
    ship_type = ship[np.searchsorted(uniq, ids)]
    ms = np.round(np.asarray(rec.time_s, dtype=np.float64) * 1e3).astype(np.int64)
    time = pd.to_datetime(ms, unit="ms", utc=True)  # whole milliseconds: no float fuzz
    return RawReports(
        _frame(
            {
                "mmsi": ids,
                "time": time,
                "lat": np.asarray(rec.lat, dtype=np.float64),
                "lon": np.asarray(rec.lon, dtype=np.float64),
                "sog": np.asarray(rec.sog, dtype=np.float64),
                "cog": np.asarray(rec.cog, dtype=np.float64),
                "heading": np.asarray(rec.heading, dtype=np.float64),
                "ship_type": ship_type,
            },
            p,
            np.asarray(rec.rows, dtype=np.int64),
        ),
        undecodable=rec.undecodable,
        skipped=rec.skipped,
    )


def read_ais(path: str | Path, fmt: AisFormat | None = None) -> RawReports:
    """Read one AIS file in any supported format (detected from its first line if not given)."""
    p = Path(path)
    data = _open_bytes(p)
    kind = fmt or _format_of(data, p)
    reader = {"marinecadastre": read_marinecadastre, "dma": read_dma, "nmea": read_nmea}[kind]
    return reader(p, data)


def concat_reports(parts: Sequence[RawReports]) -> RawReports:
    """Join the reports of several files (row numbers stay per file, ``source`` tells which)."""
    frames = [r.frame for r in parts]
    if not frames:
        frame = _frame(
            {k: np.empty(0) for k in ("mmsi", "lat", "lon", "sog", "cog")}
            | {"time": pd.to_datetime(np.empty(0), utc=True), "mmsi": np.empty(0, dtype=np.int64)},
            Path(),
            np.empty(0, np.int64),
        )
    else:
        sources = pd.api.types.union_categoricals([f["source"] for f in frames])
        frame = pd.concat(frames, ignore_index=True)
        frame["source"] = pd.Categorical(frame["source"].astype(str), categories=sources.categories)
    return RawReports(frame, sum(r.undecodable for r in parts), sum(r.skipped for r in parts))
