from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyais.encode import encode_dict

from save_odd.errors import AisError
from save_odd.maritime.ais.nmea import EPOCH_MS_FROM, TIME_RANGE, parse_nmea, unix_seconds
from save_odd.maritime.ais.readers import detect_format, read_ais, read_nmea


def _pos(mmsi: int = 366000001, lat: float = 40.0) -> str:
    msg = {"type": 1, "mmsi": mmsi, "lat": lat, "lon": -70.0, "speed": 10.0, "course": 90.0}
    return str(encode_dict(msg, talker_id="AI")[0])


def _write(tmp_path: Path, lines: list[str], name: str = "log.nmea") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("stamp", "expected"),
    [
        ("c:1671620143", "2022-12-21T10:55:43Z"),  # NMEA 4.0: Unix seconds
        ("c:1671620143000", "2022-12-21T10:55:43Z"),  # milliseconds, same instant
        ("c:1671620143250", "2022-12-21T10:55:43.250Z"),
        ("s:2573535,c:1671533231", "2022-12-20T10:47:11Z"),
        ("g:1-1-4512,s:FooBar,c:1428451253", "2015-04-08T00:00:53Z"),
        ("c:12415440354", "1970-05-24T16:44:00.354Z"),  # eleven digits: milliseconds
        ("c:0002780328", "1970-02-02T04:18:48Z"),  # zero-padded seconds
    ],
)
def test_tag_block_times_in_seconds_or_milliseconds(
    tmp_path: Path, stamp: str, expected: str
) -> None:
    raw = read_nmea(_write(tmp_path, [f"\\{stamp}*00\\{_pos()}"]))
    assert raw.frame["time"].tolist() == [pd.Timestamp(expected)]


def test_the_unit_rule_goes_by_magnitude() -> None:
    assert unix_seconds(9_000_000_000) == 9e9  # ten digits: seconds (2255)
    assert unix_seconds(EPOCH_MS_FROM) == EPOCH_MS_FROM / 1000  # eleven: milliseconds
    assert unix_seconds(-1.5) == -1.5
    with pytest.raises(ValueError, match="outside"):
        unix_seconds(EPOCH_MS_FROM - 1)  # ten digits, seconds, 2286: after 2262-04-11
    with pytest.raises(ValueError, match="finite"):
        unix_seconds(float("nan"))


@settings(deadline=None, max_examples=60)
@given(st.floats(min_value=6.3e8, max_value=4.1e9))  # 1990 .. 2099, where receivers stamp
def test_seconds_and_milliseconds_of_real_times_agree(t: float) -> None:
    assert unix_seconds(t) == t
    assert unix_seconds(t * 1000.0) == pytest.approx(t, rel=1e-15)


def test_gatehouse_wrappers_time_the_next_sentence(tmp_path: Path) -> None:
    lines = [
        "$PGHP,1,2008,5,9,0,0,0,10,338,2,,1,09*17",
        _pos(366000001),
        "",
        "# a comment between",
        _pos(366000002),  # the wrapper was used up: no time
        "$PGHP,1,2009,5,9,12,30,15,250,338,2,,1,09*17",
        _pos(366000003),
        "$PGHP,1,2009,13,9,0,0,0,10,338,2,,1,09*17",  # month 13: garbage, counted
        "$PGHP,1,2008,5,9,0,0,0,10,338,2,,1,09*17",  # wrappers with nothing after
        "$PGHP,1,2008,5,9,0,0,0,10,338,2,,1,09*17",
    ]
    raw = read_nmea(_write(tmp_path, lines))
    f = raw.frame
    assert f["mmsi"].tolist() == [366000001, 366000003]
    assert f["time"].tolist() == [
        pd.Timestamp("2008-05-09T00:00:00.010Z"),
        pd.Timestamp("2009-05-09T12:30:15.250Z"),
    ]
    assert f["row"].tolist() == [2, 7]
    assert raw.undecodable == 2  # the untimed sentence and the bad wrapper
    assert raw.skipped == 0


def test_a_line_time_beats_the_wrapper(tmp_path: Path) -> None:
    lines = ["$PGHP,1,2008,5,9,0,0,0,10,338,2,,1,09*17", f"\\c:1671620143*00\\{_pos()}"]
    raw = read_nmea(_write(tmp_path, lines))
    assert raw.frame["time"].tolist() == [pd.Timestamp("2022-12-21T10:55:43Z")]


def test_comments_and_blank_lines_are_skipped_not_blamed(tmp_path: Path) -> None:
    lines = ["# exported by some receiver", "", "#", f"1641168000 {_pos()}", "  # indented"]
    path = _write(tmp_path, lines)
    assert detect_format(path) == "nmea"
    raw = read_ais(path)
    assert raw.frame["row"].tolist() == [4] and raw.undecodable == 0 and raw.skipped == 0


@pytest.mark.parametrize(
    "lines",
    [
        [],
        ["", "   "],
        ["# only", "# comments"],
    ],
)
def test_a_file_without_data_says_so(tmp_path: Path, lines: list[str]) -> None:
    with pytest.raises(AisError, match=r"empty\.nmea: no AIS data"):
        detect_format(_write(tmp_path, lines, "empty.nmea"))


def test_a_file_without_any_time_says_no_line_has_one(tmp_path: Path) -> None:
    lines = ["# MarineTraffic-like sample", _pos(1), "!AIVDM,1,1,,B,,0*25", _pos(2), _pos(3)]
    with pytest.raises(AisError) as info:
        read_ais(_write(tmp_path, lines, "untimed.nmea"))
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'untimed.nmea'}: no line carries a time")
    assert "3 position report(s)" in message and "line 3" not in message
    assert "\n" not in message and "$PGHP" in message and "c:" in message


def test_some_untimed_lines_are_counted(tmp_path: Path) -> None:
    raw = read_nmea(_write(tmp_path, [_pos(1), f"1641168000 {_pos(2)}", _pos(3)]))
    assert raw.frame["mmsi"].tolist() == [2] and raw.undecodable == 2


@pytest.mark.parametrize(
    ("line", "shown"),
    [
        (f"\\c:1e30*00\\{_pos()}", "tag block time c:1e30"),
        (f"\\c:-1e30*00\\{_pos()}", "tag block time c:-1e30"),
        (f"\\s:x,c:inf*00\\{_pos()}", "tag block time c:inf"),
        (f"\\c:nan*00\\{_pos()}", "tag block time c:nan"),
        (f"99999999999999 {_pos()}", "leading time 99999999999999"),
        (f"9999-01-01T00:00:00Z {_pos()}", "leading time 9999-01-01T00:00:00Z"),
        (f"{_pos()},1e300", "trailing time 1e300"),
        ("$PGHP,1,9999,5,9,0,0,0,10,338,2,,1,09*17", "$PGHP time 9999-05-09 00:00:00"),
    ],
)
def test_times_out_of_range_name_file_and_line(tmp_path: Path, line: str, shown: str) -> None:
    path = _write(tmp_path, [f"1641168000 {_pos()}", "# c:1e30 in a comment is fine", line])
    with pytest.raises(AisError) as info:
        read_ais(path)
    message = str(info.value)
    assert message.startswith(f"{path}: line 3: {shown} ")
    assert "\n" not in message
    assert ("outside the supported range" in message) or ("not a finite number" in message)


def test_unreadable_tag_times_are_counted_not_fatal(tmp_path: Path) -> None:
    raw = read_nmea(_write(tmp_path, [f"\\c:soon*00\\{_pos(1)}", f"1641168000 {_pos(2)}"]))
    assert raw.frame["mmsi"].tolist() == [2] and raw.undecodable == 1


def test_other_nmea_sentences_are_skipped(tmp_path: Path) -> None:
    lines = [
        "$GPGGA,064036.289,4836.5375,N,00740.9373,E,1,04,3.2,200.2,M,,,,0000*0E",
        "\\s:APIDSSRC1,g:2-2-05649,n:08852,c:0002780328*04\\$ARVSI,1234567899,,041848.95,0427*62",
        f"1641168000 {_pos()}",
    ]
    raw = read_nmea(_write(tmp_path, lines))
    assert len(raw.frame) == 1 and raw.skipped == 2 and raw.undecodable == 0


def test_multi_fragment_message_takes_its_first_time(tmp_path: Path) -> None:
    frags = encode_dict(
        {"type": 5, "mmsi": 366000001, "ship_type": 70, "shipname": "LONG NAME"},
        talker_id="AI",
    )
    assert len(frags) == 2
    lines = [
        f"\\g:1-2-1,c:1641168000*00\\{frags[0]}",
        f"\\g:2-2-1*00\\{frags[1]}",
        f"\\c:1641168010*00\\{_pos()}",
    ]
    raw = read_nmea(_write(tmp_path, lines))
    assert raw.frame["ship_type"].tolist() == [70.0] and raw.skipped == 1


_JUNK = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\r\n\x0b\x0c"),
    max_size=40,
)


@settings(deadline=None, max_examples=40)
@given(st.lists(_JUNK, max_size=6))
def test_garbage_lines_are_counted_never_fatal(junk: list[str]) -> None:
    good = [f"{1641168000 + 10 * i} {_pos(366000001 + i)}" for i in range(3)]
    lines = [*junk, *good]
    data = ("\n".join(lines) + "\n").encode()
    rec = parse_nmea(data, "junk.nmea")
    assert rec.mmsi == [366000001, 366000002, 366000003]
    assert rec.rows == [len(junk) + 1, len(junk) + 2, len(junk) + 3]
    bom = b"\xef\xbb\xbf"  # a byte-order mark opening the file is not a line's content
    stripped = [
        (j.encode().removeprefix(bom) if i == 0 else j.encode()).strip() for i, j in enumerate(junk)
    ]
    counted = [j for j in stripped if j and not j.startswith(b"#")]
    assert rec.undecodable + rec.skipped == len(counted)


def test_time_range_is_pandas_nanoseconds() -> None:
    lo, hi = (pd.Timestamp(t) for t in TIME_RANGE)
    assert pd.Timestamp.min.tz_localize("UTC") < lo and hi < pd.Timestamp.max.tz_localize("UTC")


def test_gatehouse_field_past_a_c_long_is_no_time(tmp_path: Path) -> None:
    """Found by the CLI fuzz suite: a 2^63 year in a $PGHP wrapper was an OverflowError."""
    path = _write(tmp_path, ["$PGHP,1,9223372036854775808,01,03,00,00,00,000,,,,*00", _pos(1)])
    with pytest.raises(AisError, match="no line"):
        read_ais(path)
