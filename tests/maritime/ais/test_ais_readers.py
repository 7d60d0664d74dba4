from __future__ import annotations

import gzip
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from pyais.encode import encode_dict

from save_odd.errors import AisError
from save_odd.maritime.ais.readers import (
    REPORT_COLUMNS,
    concat_reports,
    detect_format,
    read_ais,
    read_dma,
    read_nmea,
)


def _ships(kit: SimpleNamespace) -> list[object]:
    return [
        kit.Ship(366000001, 70, 0, 0, 10, 0, duration_s=120),
        kit.Ship(366000002, 37, 500, 0, 5, 90),
    ]


def test_marinecadastre_plain_and_gzip_read_the_same(tmp_path: Path, kit: SimpleNamespace) -> None:
    plain = kit.write_csv(_ships(kit), tmp_path / "a.csv")
    gz = tmp_path / "a.csv.gz"
    gz.write_bytes(gzip.compress(plain.read_bytes()))
    a, b = read_ais(plain), read_ais(gz)
    assert detect_format(gz) == "marinecadastre"
    assert list(a.frame.columns) == list(REPORT_COLUMNS)
    assert len(a.frame) == 13 + 61
    pd.testing.assert_frame_equal(a.frame.drop(columns="source"), b.frame.drop(columns="source"))
    assert a.frame["row"].iloc[0] == 2  # header is line 1
    assert str(a.frame["time"].dt.tz) == "UTC"
    assert a.frame["ship_type"].iloc[0] == 70


def test_bad_values_become_nan_not_errors(tmp_path: Path, kit: SimpleNamespace) -> None:
    df = kit.reports(_ships(kit)[:1])
    df = df.astype({"LAT": object, "MMSI": object, "BaseDateTime": object})
    df.loc[0, "LAT"] = "north"
    df.loc[1, "MMSI"] = "x"
    df.loc[2, "BaseDateTime"] = "yesterday"
    path = tmp_path / "bad.csv"
    df.to_csv(path, index=False)
    f = read_ais(path).frame
    assert np.isnan(f["lat"].iloc[0])
    assert f["mmsi"].iloc[1] == -1
    assert pd.isna(f["time"].iloc[2])


def test_missing_column_names_file_and_line(tmp_path: Path, kit: SimpleNamespace) -> None:
    path = tmp_path / "x.csv"
    path.write_text("MMSI,BaseDateTime,LAT,LON,SOG\n1,2022-01-01T00:00:00,1,2,3\n")
    with pytest.raises(AisError, match=r"x\.csv: line 1: .*COG"):
        read_ais(path)


def test_unknown_format_and_broken_gzip(tmp_path: Path, kit: SimpleNamespace) -> None:
    path = tmp_path / "x.txt"
    path.write_text("hello,world\n")
    with pytest.raises(AisError, match=r"x\.txt: line 1"):
        read_ais(path)
    gz = tmp_path / "y.csv.gz"
    gz.write_bytes(b"\x1f\x8b\x08garbage")
    with pytest.raises(AisError, match=r"y\.csv\.gz: not a readable gzip"):
        read_ais(gz)
    with pytest.raises(AisError, match="cannot read"):
        read_ais(tmp_path / "absent.csv")


def test_malformed_csv_names_the_line(tmp_path: Path, kit: SimpleNamespace) -> None:
    path = tmp_path / "m.csv"
    path.write_text(
        'MMSI,BaseDateTime,LAT,LON,SOG,COG\n1,2022-01-01T00:00:00,1,2,3,4\n1,"2,3,4,5,6\n'
    )
    with pytest.raises(AisError, match=r"m\.csv: line 3"):
        read_ais(path)


def test_dma_csv(tmp_path: Path, kit: SimpleNamespace) -> None:
    path = tmp_path / "aisdk.csv"
    path.write_text(
        "# Timestamp,Type of mobile,MMSI,Latitude,Longitude,Navigational status,ROT,SOG,COG,"
        "Heading,IMO,Callsign,Name,Ship type\n"
        "03/01/2022 00:00:01,Class A,219000001,55.5,10.5,Under way,0,12.1,45.0,44,,,A,Cargo\n"
        "03/01/2022 00:00:02,Base Station,2190000,55.0,10.0,Unknown,,,,,,,,Undefined\n"
        "03/01/2022 00:00:03,Class B,219000002,55.6,10.6,Unknown,,3.0,90.0,,,,B,Pleasure\n"
        "03/01/2022 00:00:04,Class B,219000003,55.6,10.6,Unknown,,3.0,90.0,,,,B,Undefined\n"
    )
    raw = read_ais(path)
    assert detect_format(path) == "dma"
    assert raw.skipped == 1
    f = raw.frame
    assert f["mmsi"].tolist() == [219000001, 219000002, 219000003]
    assert f["ship_type"].tolist()[:2] == [70.0, 37.0] and np.isnan(f["ship_type"].iloc[2])
    assert f["time"].iloc[0] == pd.Timestamp("2022-01-03T00:00:01Z")  # day first
    assert f["row"].tolist() == [2, 4, 5]
    assert read_dma(path).frame.equals(f)


def _nmea_lines() -> list[str]:
    pos = encode_dict(
        {
            "type": 1,
            "mmsi": 366000001,
            "lat": 40.0,
            "lon": -70.0,
            "speed": 10.0,
            "course": 90.0,
            "heading": 90,
        },
        talker_id="AI",
    )
    pos_b = encode_dict(
        {"type": 18, "mmsi": 366000002, "lat": 40.01, "lon": -70.0, "speed": 4.5, "course": 180.0},
        talker_id="AI",
    )
    static = encode_dict(
        {"type": 5, "mmsi": 366000001, "ship_type": 70, "shipname": "X"}, talker_id="AI"
    )
    return [
        f"\\s:rx,c:1641168000*00\\{pos[0]}",
        f"1641168010 {pos_b[0]}",
        "garbage line",
        *[f"{s},1641168020" for s in static],
        f"2022-01-03T00:00:30Z {pos[0]}",
        pos[0],  # no time at all
    ]


def test_nmea_positions_times_and_static_types(tmp_path: Path, kit: SimpleNamespace) -> None:
    path = tmp_path / "feed.nmea"
    path.write_text("\n".join(_nmea_lines()) + "\n")
    assert detect_format(path) == "nmea"
    raw = read_nmea(path)
    f = raw.frame
    assert f["mmsi"].tolist() == [366000001, 366000002, 366000001]
    assert f["time"].tolist() == [
        pd.Timestamp("2022-01-03T00:00:00Z"),
        pd.Timestamp("2022-01-03T00:00:10Z"),
        pd.Timestamp("2022-01-03T00:00:30Z"),
    ]
    assert f["ship_type"].iloc[0] == 70 and np.isnan(f["ship_type"].iloc[1])
    assert f["lat"].iloc[1] == pytest.approx(40.01, abs=1e-5)
    assert f["sog"].tolist() == [10.0, 4.5, 10.0]
    assert f["row"].tolist() == [1, 2, 6]
    assert raw.undecodable == 2  # the garbage line and the sentence without a time
    assert raw.skipped == 1  # the static message


def test_nmea_without_any_decodable_line_names_it(tmp_path: Path, kit: SimpleNamespace) -> None:
    path = tmp_path / "bad.nmea"
    path.write_text("!AIVDM,1,1,,A,garbage!!,0*00\n")
    with pytest.raises(AisError, match=r"bad\.nmea: line 1"):
        read_nmea(path)


def test_concat_keeps_sources(tmp_path: Path, kit: SimpleNamespace) -> None:
    a = read_ais(kit.write_csv(_ships(kit)[:1], tmp_path / "a.csv"))
    b = read_ais(kit.write_csv(_ships(kit)[1:], tmp_path / "b.csv"))
    both = concat_reports([a, b])
    assert both.frame["source"].astype(str).unique().tolist() == ["a.csv", "b.csv"]
    assert len(both.frame) == len(a.frame) + len(b.frame)
    assert len(concat_reports([]).frame) == 0


@pytest.mark.parametrize(
    "when", ["2300-01-03T00:00:00", "9999-12-31T23:59:59", "1600-01-01T00:00:00"]
)
def test_marinecadastre_time_out_of_range_names_file_and_line(
    tmp_path: Path, kit: SimpleNamespace, when: str
) -> None:
    df = kit.reports(_ships(kit)[:1]).astype({"BaseDateTime": object})
    df.loc[3, "BaseDateTime"] = when
    path = tmp_path / "future.csv"
    df.to_csv(path, index=False)
    with pytest.raises(AisError) as info:
        read_ais(path)
    message = str(info.value)
    assert message.startswith(f"{path}: line 5: time {when[:10]}")
    assert "outside the supported range 1677-09-22 .. 2262-04-11" in message


def test_dma_time_out_of_range_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "aisdk.csv"
    path.write_text(
        "# Timestamp,Type of mobile,MMSI,Latitude,Longitude,SOG,COG\n"
        "03/01/2022 00:00:01,Class A,219000001,55.5,10.5,12.1,45.0\n"
        "03/01/2022 00:00:02,Base Station,2190000,55.0,10.0,,\n"
        "03/01/3022 00:00:03,Class B,219000002,55.6,10.6,3.0,90.0\n"
    )
    with pytest.raises(AisError, match=r"aisdk\.csv: line 4: time 3022-01-03 00:00:03"):
        read_ais(path)


def test_times_are_nanoseconds_up_to_the_range_end(tmp_path: Path, kit: SimpleNamespace) -> None:
    df = kit.reports(_ships(kit)[:1]).astype({"BaseDateTime": object})
    df.loc[0, "BaseDateTime"] = "2262-04-10T23:59:59"
    path = tmp_path / "late.csv"
    df.to_csv(path, index=False)
    f = read_ais(path).frame
    assert str(f["time"].dtype) == "datetime64[ns, UTC]"
    assert f["time"].iloc[0] == pd.Timestamp("2262-04-10T23:59:59Z")


def test_format_detection_skips_comments_and_names_the_real_line(tmp_path: Path) -> None:
    path = tmp_path / "odd.txt"
    path.write_text("# a comment\n\n# another\nhello,world\n")
    with pytest.raises(AisError, match=r"odd\.txt: line 4: not a MarineCadastre CSV"):
        detect_format(path)
