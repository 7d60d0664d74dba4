"""The live monitor classifies the own ship's steps exactly as the offline pipeline does."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.errors import AisError, OddSpecError
from save_odd.maritime.ais.live import LiveConfig, LiveTracker, StepRow, observed_names, track_lines
from save_odd.maritime.ais.nmea import NmeaItem
from save_odd.maritime.ais.pipeline import ais_to_traces, read_many
from save_odd.maritime.ais.readers import read_ais, read_marinecadastre
from save_odd.maritime.ais.replay import ReplayServer, encode_reports, replay_lines
from save_odd.maritime.ais.streams import Backoff, parse_source, source_lines
from save_odd.odd import ODD

REPO = Path(__file__).resolve().parents[3]
SAMPLE = REPO / "data" / "ais" / "noaa-marinecadastre-2022-01-03-sample.csv.gz"
ODD_FILE = REPO / "examples" / "maritime" / "odd.yaml"


@pytest.fixture(scope="module")
def odd() -> ODD:
    return ODD.from_yaml(ODD_FILE)


def offline(odd: ODD, traces: pd.DataFrame, mmsi: int) -> list[tuple[str, int, str]]:
    """(time, situation index or -1, failure) of a vessel's offline trace rows."""
    t = traces[traces["mmsi"] == mmsi]
    cl = odd.classify_columns({c: t[c].to_numpy() for c in ("count_a", "count_b", "ttc_s")})
    return [
        (str(a), int(i), str(f)) for a, i, f in zip(t["time"], cl.index, t["failure"], strict=True)
    ]


def live(odd: ODD, rows: list[StepRow]) -> list[tuple[str, int, str]]:
    """The same, from the live rows the offline traces keep."""
    ids = [s.id for s in odd.situations]
    return [
        (str(r.to_dict()["time"]), ids.index(r.situation) if r.situation else -1, r.failure or "")
        for r in rows
        if not r.continues
    ]


@pytest.fixture(scope="module")
def sample(odd: ODD) -> SimpleNamespace:
    result = ais_to_traces(read_many([SAMPLE]))
    lines, unsent = replay_lines(SAMPLE)
    return SimpleNamespace(traces=result.traces, lines=lines, unsent=unsent)


def test_the_sample_live_over_tcp_equals_save_odd_ais_offline(
    sample: SimpleNamespace, odd: ODD
) -> None:
    """The real sample, replayed over TCP with one dropped connection: the same situations."""
    mmsi = 316033399  # 25 steps in Vancouver harbour: crowds, short TTC, four f1 events
    expected = offline(odd, sample.traces, mmsi)
    assert len(expected) == 25 and sum(f != "" for *_, f in expected) == 4
    reconnects: list[str] = []
    with ReplayServer(sample.lines, speed=0, drop_after=30_000, accept_timeout_s=30) as srv:
        tracker = LiveTracker(LiveConfig(own_mmsi=mmsi), odd)
        src = parse_source(f"tcp://127.0.0.1:{srv.port}")
        backoff = Backoff(retries=3, first_s=0.05, timeout_s=30)
        rows = list(
            track_lines(
                source_lines(src, backoff=backoff, on_reconnect=lambda a, w: reconnects.append(w)),
                tracker,
            )
        )
        assert srv.wait(10)
    assert srv.connections == 2 and reconnects == ["connection closed"]
    assert tracker.counts.positions == 99_999 and tracker.counts.garbage == 0
    assert live(odd, rows) == expected


@pytest.mark.parametrize("mmsi", [366922110])
def test_the_sample_live_from_a_file_equals_offline(
    sample: SimpleNamespace, odd: ODD, tmp_path: Path, mmsi: int
) -> None:
    path = tmp_path / "sample.nmea"
    path.write_bytes(b"\n".join(x.line for x in sample.lines) + b"\n")
    tracker = LiveTracker(LiveConfig(own_mmsi=mmsi), odd)
    rows = list(track_lines(source_lines(parse_source(str(path))), tracker))
    assert live(odd, rows) == offline(odd, sample.traces, mmsi)
    assert rows and all(r.mmsi == mmsi for r in rows)


def _crossing(kit: SimpleNamespace) -> list[object]:
    own = kit.Ship(366000001, 70, 0.0, 0.0, 10.0, 0.0, duration_s=1800.0)
    overtaker = kit.Ship(366000002, 80, 20.0, -600.0, 12.0, 0.0, duration_s=1800.0)
    small = kit.Ship(366000003, 37, 1500.0, 1000.0, 8.0, 270.0, duration_s=1200.0, every_s=30.0)
    moored = kit.Ship(366000004, 60, 300.0, 200.0, 0.0, 0.0, duration_s=1800.0, every_s=180.0)
    return [own, overtaker, small, moored]


def _run(odd: ODD, frame: pd.DataFrame, config: LiveConfig) -> tuple[list[StepRow], LiveTracker]:
    lines, _ = encode_reports(frame)
    tracker = LiveTracker(config, odd)
    return list(track_lines((x.line for x in lines), tracker)), tracker


def test_a_crossing_live_equals_offline_and_a_long_event_is_one_failure(
    kit: SimpleNamespace, odd: ODD, tmp_path: Path
) -> None:
    csv = kit.write_csv(_crossing(kit), tmp_path / "x.csv")
    raw = read_marinecadastre(csv)
    traces = ais_to_traces(raw).traces
    rows, tracker = _run(odd, raw.frame, LiveConfig(own_mmsi=366000001))
    assert live(odd, rows) == offline(odd, traces, 366000001)
    assert any(r.failure for r in rows) and any(r.continues for r in rows)
    assert tracker.counts.failures == sum(r.failure is not None for r in rows)
    # a continuing failure keeps its episode; the row after the event starts a new one
    for a, b in itertools.pairwise(rows):
        if b.continues:
            assert b.episode == a.episode
        elif a.failure is not None:
            assert b.episode == b.k


def test_a_shorter_lag_answers_sooner_and_is_offline_on_the_data_so_far(
    kit: SimpleNamespace, odd: ODD, tmp_path: Path
) -> None:
    """With straight tracks reported every 10 s, one step of lag already sees everything."""
    csv = kit.write_csv(_crossing(kit)[:3], tmp_path / "x.csv")
    raw = read_marinecadastre(csv)
    exact, _ = _run(odd, raw.frame, LiveConfig(own_mmsi=366000001))
    quick, tracker = _run(odd, raw.frame, LiveConfig(own_mmsi=366000001, lag_s=60.0))
    assert [(r.k, r.situation, r.failure) for r in quick] == [
        (r.k, r.situation, r.failure) for r in exact
    ]
    assert tracker.config.lag == 60.0 and LiveConfig(own_mmsi=1).lag == 720.0


def test_garbage_is_counted_never_fatal(kit: SimpleNamespace, odd: ODD, tmp_path: Path) -> None:
    csv = kit.write_csv(_crossing(kit)[:2], tmp_path / "x.csv")
    lines, _ = encode_reports(read_marinecadastre(csv).frame)
    junk = [b"garbage", b"!AIVDM,1,1,,A,,0*00", b"\\c:99999999999999*00\\!AIVDM,1,1,,A,1,0*00"]
    mixed: list[bytes] = []
    for i, x in enumerate(lines):
        mixed.append(x.line)
        if i % 50 == 0:
            mixed += junk
    tracker = LiveTracker(LiveConfig(own_mmsi=366000001), odd)
    rows = list(track_lines(mixed, tracker))
    clean, _ = _run(odd, read_marinecadastre(csv).frame, LiveConfig(own_mmsi=366000001))
    assert [r.to_dict() for r in rows] == [r.to_dict() for r in clean]
    assert tracker.counts.garbage == 3 * math.ceil(len(lines) / 50)


def test_reports_older_than_every_open_step_are_late(odd: ODD) -> None:
    tracker = LiveTracker(LiveConfig(own_mmsi=5, lag_s=0.0, history_s=60.0), odd)
    t0 = 1_641_168_000.0
    for t in (t0, t0 + 600.0):
        tracker.feed(NmeaItem(1, "position", 5, t, (40.0, -70.0, 5.0, 0.0, 0.0)))
    tracker.feed(NmeaItem(2, "position", 5, t0, (40.0, -70.0, 5.0, 0.0, 0.0)))
    assert tracker.counts.late == 1 and tracker.counts.positions == 2


def test_a_step_row_is_plain_json(odd: ODD) -> None:
    row = StepRow(1, 60.0, 5, {"count_a": 0.0, "ttc_s": math.inf}, None, "s1", "x", None, 1)
    data = row.to_dict()
    assert data["values"]["ttc_s"] is None and data["time"] == "1970-01-01T00:01:00Z"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"own_mmsi": 0}, "mmsi must be a positive"),
        ({"own_mmsi": 1, "step_s": 0.5}, "step must be at least"),
        ({"own_mmsi": 1, "lag_s": -1.0}, "lag_s must be a non-negative"),
        ({"own_mmsi": 1, "history_s": math.nan}, "history_s must be a non-negative"),
        ({"own_mmsi": 1, "max_gap_s": 0.0}, "max_gap_s must be a positive"),
    ],
)
def test_bad_live_configurations_are_refused(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(AisError, match=message):
        LiveConfig(**kwargs)  # type: ignore[arg-type]


def test_an_odd_that_does_not_fit_ais_is_refused(odd: ODD) -> None:
    assert observed_names(odd) == ("count_a", "count_b", "ttc_s")
    spec = odd.to_dict()
    spec["failures"] = {"f9": "other"}
    with pytest.raises(OddSpecError, match="declare failures f1, f2"):
        observed_names(ODD.from_dict(spec))


def _live_and_offline(
    kit: SimpleNamespace,
    odd: ODD,
    tmp_path: Path,
    others: list[tuple[float, float, float, float, int, float]],
    offset: int,
) -> tuple[Any, Any, list[Any]]:
    """The own ship's steps live and offline among ``others`` (x, y, speed, course, type, every)."""
    ships = [kit.Ship(366000001, 70, 0.0, 0.0, 9.0, 45.0, duration_s=900.0, every_s=10.0)]
    ships += [
        kit.Ship(366000010 + i, ty, x, y, v, c, duration_s=900.0, every_s=ev)
        for i, (x, y, v, c, ty, ev) in enumerate(others)
    ]
    frame = kit.reports(ships)
    frame["BaseDateTime"] = (
        pd.to_datetime(frame["BaseDateTime"]) + pd.Timedelta(seconds=offset)
    ).dt.strftime("%Y-%m-%dT%H:%M:%S")
    csv = tmp_path / "r.csv"
    frame.to_csv(csv, index=False)
    lines, _ = encode_reports(read_marinecadastre(csv).frame)
    stream = tmp_path / "r.nmea"
    stream.write_bytes(b"\n".join(x.line for x in lines) + b"\n")
    # offline reads the very NMEA the monitor reads: AIS carries speed in tenths of a knot and
    # positions in 1/10000 minute, so the CSV's finer values can tip a threshold either way
    traces = ais_to_traces(read_ais(stream)).traces
    tracker = LiveTracker(LiveConfig(own_mmsi=366000001), odd)
    rows = list(track_lines(source_lines(parse_source(str(stream))), tracker))
    return live(odd, rows), offline(odd, traces, 366000001), rows


def test_live_equals_offline_with_stationary_vessels_on_the_start(
    kit: SimpleNamespace, odd: ODD, tmp_path: Path
) -> None:
    """Found by hypothesis: a target at 17.625 kn, which AIS sends as 17.6 kn.

    From the CSV the target's TCPA at 00:01:00 is 59.97 s (f1); from the NMEA both pipelines
    read it is 60.05 s (no f1). Live and offline agree once they read the same stream.
    """
    others = [(0.0, 0.0, 0.0, 0.0, 70, 10.0)] * 4 + [(0.0, 674.0, 17.625, 140.5, 70, 10.0)]
    got, expected, _ = _live_and_offline(kit, odd, tmp_path, others, 58)
    assert got == expected
    assert expected[0][0] == "2022-01-03T00:01:00Z" and expected[0][2] == ""
    csv = ais_to_traces(read_marinecadastre(tmp_path / "r.csv")).traces
    assert offline(odd, csv, 366000001)[0] == (expected[0][0], expected[0][1], "f1")


@settings(
    max_examples=8,
    deadline=None,
    derandomize=True,  # the same traffic every run: the case above is pinned on its own
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    st.lists(
        st.tuples(
            st.floats(-3000, 3000),
            st.floats(-3000, 3000),
            st.floats(0, 20),
            st.floats(0, 359),
            st.sampled_from([70, 37, 90]),
            st.sampled_from([10.0, 40.0, 200.0]),
        ),
        min_size=1,
        max_size=5,
    ),
    st.integers(0, 59),
)
def test_random_traffic_live_equals_offline(
    kit: SimpleNamespace,
    odd: ODD,
    tmp_path: Path,
    others: list[tuple[float, float, float, float, int, float]],
    offset: int,
) -> None:
    got, expected, rows = _live_and_offline(kit, odd, tmp_path, others, offset)
    assert got == expected
    assert np.all(np.diff([r.k for r in rows]) > 0)
