from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from save_odd.maritime.ais.pipeline import AisResult, ais_to_traces
from save_odd.maritime.ais.readers import read_ais
from save_odd.maritime.ais.situations import SituationConfig
from save_odd.maritime.colregs import classify_encounter
from save_odd.odd import ODD
from save_odd.scg import count_transitions

OWN = 366000001
TGT = 366000002


def run(kit: SimpleNamespace, tmp_path: Path, ships: list[object], **cfg: float) -> AisResult:
    raw = read_ais(kit.write_csv(ships, tmp_path / "ships.csv"))
    return ais_to_traces(raw, step_s=60.0, config=SituationConfig(**cfg))  # type: ignore[arg-type]


def own_rows(result: AisResult, mmsi: int = OWN) -> pd.DataFrame:
    t = result.traces
    return t[t["mmsi"] == mmsi].reset_index(drop=True)


def test_crossing_cpa_tcpa_and_roles(kit: SimpleNamespace, tmp_path: Path) -> None:
    own = kit.Ship(OWN, 70, 0.0, 0.0, 10.0, 0.0)
    tgt = kit.Ship(TGT, 37, 1000.0, 2000.0, 10.0, 270.0)
    res = run(kit, tmp_path, [own, tgt])
    rows = own_rows(res)
    assert len(rows) == 11 and rows["step"].tolist() == list(range(11))
    v = 10.0 * kit.KN
    t = np.arange(11) * 60.0
    expected_tcpa = (3000.0 - 2 * v * t) / (2 * v)
    before = expected_tcpa > 0
    np.testing.assert_allclose(rows["tcpa_s"][before], expected_tcpa[before], atol=0.5)
    np.testing.assert_allclose(rows["dcpa_m"][before], np.hypot(500, 500), atol=1.0)
    assert np.isinf(rows["ttc_s"]).all()  # DCPA 707 m never comes within 0.1 nm
    assert (rows["count_b"] == 1).all() and (rows["count_a"] == 0).all()
    assert rows.loc[0, "encounter"] == "crossing" and rows.loc[0, "role"] == "give-way"
    assert rows.loc[0, "nearest_mmsi"] == TGT
    assert rows.loc[0, "range_m"] == pytest.approx(np.hypot(1000, 2000), rel=1e-4)
    # the same encounter through the single-pair API agrees
    e = classify_encounter(
        {"x": 0.0, "y": 0.0, "sog": v, "cog": 0.0},
        {"x": 1000.0, "y": 2000.0, "sog": v, "cog": 270.0},
    )
    assert (e.kind, e.role) == ("crossing", "give-way")
    assert e.dcpa == pytest.approx(rows.loc[0, "dcpa_m"], abs=1.0)
    other = own_rows(res, TGT)  # the target sees own ship on its port side: stands on
    assert other.loc[0, "role"] == "stand-on" and other.loc[0, "count_a"] == 1
    assert (res.traces["failure"] == "").all()


def test_head_on_ttc_and_f1_ends_the_episode(kit: SimpleNamespace, tmp_path: Path) -> None:
    own = kit.Ship(OWN, 70, 0.0, 0.0, 10.0, 0.0)
    tgt = kit.Ship(TGT, 80, 100.0, 3000.0, 10.0, 180.0)
    res = run(kit, tmp_path, [own, tgt])
    rows = own_rows(res)
    assert rows.loc[0, "encounter"] == "head-on" and rows.loc[0, "role"] == "give-way"
    closing = 2 * 10.0 * kit.KN
    ttc0 = (3000.0 - np.sqrt(185.2**2 - 100.0**2)) / closing
    assert rows.loc[0, "ttc_s"] == pytest.approx(ttc0, abs=0.5)
    assert rows.loc[3, "ttc_s"] == pytest.approx(ttc0 - 180.0, abs=0.5)  # < 100 s: short
    # TCPA falls to 50 s at t = 240 s with DCPA 100 m < 0.1 nm: f1, and the episode ends
    first = rows[rows["episode"] == rows.loc[0, "episode"]]
    assert first["failure"].tolist() == [""] * 4 + ["f1"]
    assert first["time"].iloc[-1] == "2022-01-03T00:04:00Z"
    rest = rows[rows["episode"] != rows.loc[0, "episode"]]
    assert rest["episode"].nunique() == 1 and (rest["failure"] == "").all()
    assert rest["step"].tolist() == list(range(len(rest)))
    assert rest["time"].iloc[0] == "2022-01-03T00:05:00Z"
    odd = ODD.from_yaml(Path(__file__).resolve().parents[3] / "examples/maritime/odd.yaml")
    counted = count_transitions(odd, res.traces)
    assert counted.failures == 2  # f1 once for each of the two ships
    i_short = odd.classify({"count_a": 1, "count_b": 0, "ttc_s": 10.0})
    assert counted.counts[i_short.index, len(odd.situations)] == 2  # type: ignore[union-attr]


def test_overtaking(kit: SimpleNamespace, tmp_path: Path) -> None:
    own = kit.Ship(OWN, 70, 0.0, 0.0, 12.0, 0.0)
    slow = kit.Ship(TGT, 37, 300.0, 1500.0, 4.0, 0.0)
    rows = own_rows(run(kit, tmp_path, [own, slow]))
    assert rows.loc[0, "encounter"] == "overtaking" and rows.loc[0, "role"] == "give-way"


def test_counts_by_class_range_and_unknown_apart(kit: SimpleNamespace, tmp_path: Path) -> None:
    ships = [
        kit.Ship(OWN, 70, 0.0, 0.0, 3.0, 0.0),
        kit.Ship(366000010, 70, 1000.0, 0.0, 0.0, 0.0),  # A in range
        kit.Ship(366000011, 52, 2000.0, 0.0, 0.0, 0.0),  # B (tug) in range
        kit.Ship(366000012, 90, 500.0, 0.0, 0.0, 0.0),  # "other": unknown
        kit.Ship(366000013, 80, 5000.0, 0.0, 0.0, 0.0),  # A beyond 2 nm
        kit.Ship(366000014, float("nan"), -800.0, 0.0, 0.0, 0.0),  # no type: unknown
    ]
    res = run(kit, tmp_path, ships)
    assert res.traces["mmsi"].unique().tolist() == [OWN]  # moored ships are never own ships
    row = own_rows(res).iloc[0]
    assert (row["count_a"], row["count_b"], row["count_unknown"]) == (1, 1, 2)
    assert row["nearest_mmsi"] == 366000010  # unknown types are not targets by default
    assert res.types.unknown == 2 and res.types.a == 3 and res.types.b == 1
    wide = own_rows(run(kit, tmp_path, ships, perception_range_m=6000.0)).iloc[0]
    assert wide["count_a"] == 2
    incl = own_rows(run(kit, tmp_path, ships, include_unknown=True)).iloc[0]
    assert incl["nearest_mmsi"] == 366000012


def test_f2_near_collision_and_moored_vessels(kit: SimpleNamespace, tmp_path: Path) -> None:
    own = kit.Ship(OWN, 70, 0.0, 0.0, 6.0, 90.0)
    alongside = kit.Ship(TGT, 52, 0.0, 30.0, 6.0, 90.0)  # a tug 30 m abeam, same course
    res = run(kit, tmp_path, [own, alongside])
    rows = own_rows(res)
    # one event, one row: the rest of the track continues the same close-quarters event
    assert rows["failure"].tolist() == ["f2"] and rows["step"].tolist() == [0]
    moored = kit.Ship(TGT, 37, 900.0, 20.0, 0.0, 0.0)  # own passes a quay 20 m off
    assert (own_rows(run(kit, tmp_path, [own, moored]))["failure"] == "").all()
    strict = own_rows(run(kit, tmp_path, [own, moored], failure_min_speed_kn=0.0))
    # counting moored vessels: f1 a minute before the pass; the pass itself (f2, 33 m at
    # t = 300 s) continues the same event and is not a second failure
    assert strict["failure"].tolist().count("f1") == 1
    assert "f2" not in strict["failure"].tolist()
    assert strict["time"].tolist()[4:6] == ["2022-01-03T00:04:00Z", "2022-01-03T00:06:00Z"]


def test_no_neighbours_gives_long_ttc(kit: SimpleNamespace, tmp_path: Path) -> None:
    rows = own_rows(run(kit, tmp_path, [kit.Ship(OWN, 70, 0.0, 0.0, 8.0, 45.0)]))
    assert np.isinf(rows["ttc_s"]).all() and (rows["count_a"] == 0).all()
    assert (rows["encounter"] == "none").all() and (rows["nearest_mmsi"] == -1).all()


def test_all_bad_reports_give_empty_traces_not_errors() -> None:
    df = pd.DataFrame(
        {
            "mmsi": [1, 2, 3],
            "time": pd.to_datetime(["2022-01-01"] * 3, utc=True),
            "lat": [np.nan, 95.0, 10.0],
            "lon": [0.0, 0.0, 500.0],
            "sog": [1.0, 1.0, 1.0],
            "cog": [0.0, 0.0, 0.0],
            "ship_type": [70.0, 70.0, 70.0],
        }
    )
    res = ais_to_traces(df)
    assert res.traces.empty and res.cleaning.bad_position == 3 and res.cleaning.kept == 0
    assert res.summary()["rows"] == 0
