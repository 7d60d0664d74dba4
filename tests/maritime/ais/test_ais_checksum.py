"""NMEA checksums: a sentence that does not match is counted and never decoded."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.errors import AisError
from save_odd.maritime.ais.nmea import checksum_ok, decode_lines, parse_nmea

GOOD = b"\\c:1671620143*0B\\!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23"
FLIPPED = GOOD.replace(b"VOHLC", b"VOHLD")  # one payload character: the position moves
NO_SUM = b"\\c:1671620143*0B\\!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0"


def test_the_checksum_is_verified():
    assert checksum_ok(GOOD[GOOD.index(b"!") :])
    assert not checksum_ok(FLIPPED[FLIPPED.index(b"!") :])
    assert not checksum_ok(b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*ZZ")


@pytest.mark.parametrize("bad", [FLIPPED, NO_SUM])
def test_a_bad_sentence_is_counted_not_decoded(bad):
    kinds = [item.kind for item in decode_lines([GOOD, bad, GOOD])]
    assert kinds == ["position", "bad_checksum", "position"]
    rec = parse_nmea(b"\n".join([GOOD, bad, GOOD]), "x.nmea")
    assert rec.rows == [1, 3] and rec.bad_checksum == 1 and rec.undecodable == 1
    assert len(set(rec.lat)) == 1  # the flipped report never moved the ship


def test_a_file_of_only_bad_checksums_is_one_line():
    with pytest.raises(AisError, match=r"x\.nmea: line 1: not a decodable AIS sentence"):
        parse_nmea(FLIPPED + b"\n" + FLIPPED, "x.nmea")


def test_the_live_monitor_counts_bad_checksums():
    from save_odd.maritime.ais.live import LiveConfig, LiveTracker
    from save_odd.odd import ODD

    odd = ODD.from_yaml(Path(__file__).resolve().parents[3] / "examples/maritime/odd.yaml")
    tracker = LiveTracker(LiveConfig(own_mmsi=227006760), odd)
    for item in decode_lines([GOOD, FLIPPED, NO_SUM]):
        tracker.feed(item)
    counts = tracker.counts.as_dict()
    assert counts["bad_checksum"] == 2 and counts["garbage"] == 2
