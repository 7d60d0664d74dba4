"""The colav-simulator and DNV readers: the shipped examples, round trips, one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import ScenarioError
from save_odd.io.yaml_lines import load_located_yaml
from save_odd.maritime.colregs import project_latlon
from save_odd.maritime.encounters import (
    COLAV_FORMAT,
    DNV_FORMAT,
    EncounterCase,
    GeoOrigin,
    ShipPlan,
    encounter_files,
    read_colav,
    read_encounter,
    write_colav,
)
from save_odd.maritime.encounters.dnv import to_latlon

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "maritime" / "encounters"

COLAV = """
name: "two"
t_end: 500.0
ship_list:
  - csog_state: [7000000.0, 300000.0, 5.0, 0.0]
    waypoints: [[7000000.0, 7003000.0], [300000.0, 300000.0]]
    speed_plan: [5.0, 5.0]
  - csog_state: [7003000.0, 300000.0, 4.0, 180.0]
    waypoints: [[7003000.0, 6999000.0], [300000.0, 300000.0]]
    speed_plan: [4.0, 4.0]
    mmsi: 257000000
"""


def test_all_22_imazu_cases_and_the_dnv_situations_are_shipped() -> None:
    cases = encounter_files([EXAMPLES])
    imazu = [c for c in cases if c.format == COLAV_FORMAT]
    dnv = [c for c in cases if c.format == DNV_FORMAT]
    assert [c.name for c in imazu] == [f"imazu{i:02d}" for i in range(1, 23)]
    assert len(dnv) >= 5
    assert {len(c.targets) for c in imazu} == {1, 2, 3}
    for c in cases:  # own ship starts at the origin; every route leads somewhere
        assert (c.own.x, c.own.y) == (0.0, 0.0)
        assert c.own.waypoints and all(t.waypoints for t in c.targets)


def test_colav_reads_the_frame_speeds_and_route() -> None:
    case = read_colav(load_located_yaml(COLAV, source="two.yaml"))
    assert case.name == "two" and case.horizon_s == 500.0
    tgt = case.targets[0]
    assert (tgt.x, tgt.y, tgt.speed_ms, tgt.course_deg) == (0.0, 3000.0, 4.0, 180.0)
    assert tgt.waypoints == ((0.0, -1000.0),) and tgt.leg_speeds_ms == (4.0,)
    assert tgt.mmsi == 257000000
    assert case.goal == (0.0, 3000.0)


def test_colav_round_trip() -> None:
    case = read_colav(load_located_yaml(COLAV, source="two.yaml"))
    again = read_colav(load_located_yaml(write_colav(case, header="a\nb"), source="x.yaml"))
    assert again.own == case.own
    assert again.targets[0].waypoints == case.targets[0].waypoints


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("[7003000.0, 300000.0, 4.0, 180.0]", "[7003000.0, 300000.0, 400.0, 180.0]",
         "ship_list[1].csog_state[2]"),
        ("[7003000.0, 300000.0, 4.0, 180.0]", "[7003000.0, 300000.0, 4.0]",
         "ship_list[1].csog_state"),
        ("speed_plan: [4.0, 4.0]", "speed_plan: [4.0]", "ship_list[1].speed_plan"),
        ("t_end: 500.0", "t_end: .nan", "t_end"),
        ("t_end: 500.0", "t_end: 1.0e9", "t_end"),
        ("mmsi: 257000000", "mmsi: abc", "ship_list[1].mmsi"),
        ("[[7003000.0, 6999000.0], [300000.0, 300000.0]]", "[[7003000.0, 6999000.0]]",
         "ship_list[1].waypoints"),
    ],
)  # fmt: skip
def test_colav_errors_name_file_line_and_field(old: str, new: str, field: str) -> None:
    text = COLAV.replace(old, new)
    assert text != COLAV
    with pytest.raises(ScenarioError) as err:
        read_colav(load_located_yaml(text, source="bad.yaml"))
    message = str(err.value)
    assert message.startswith("bad.yaml, line ") and field in message
    assert "\n" not in message


def _dnv(tmp_path: Path, edit: dict[str, object] | None = None) -> Path:
    data = json.loads((EXAMPLES / "dnv_baseline_01.json").read_text())
    for dotted, value in (edit or {}).items():
        node = data
        *head, last = dotted.split(".")
        for part in head:
            node = node[int(part)] if part.isdigit() else node[part]
        node[int(last) if last.isdigit() else last] = value
    p = tmp_path / "situation.json"
    p.write_text(json.dumps(data))
    return p


def test_dnv_reads_knots_lengths_and_lat_lon(tmp_path: Path) -> None:
    case = read_encounter(_dnv(tmp_path))
    assert case.format == DNV_FORMAT and case.origin is not None
    tgt = case.targets[0]
    assert tgt.length_m > 0 and math.isclose(case.own.speed_ms, 10.0 * 1852 / 3600)
    assert 2000 < tgt.y < 20000  # the head-on target starts ahead, to the north
    assert 170 < tgt.course_deg < 190


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        ({"targetShips.0.waypoints.0.position.lat": 123.0}, "targetShips[0].waypoints[0].position"),
        ({"targetShips.0.waypoints.0.leg.sog": -3}, "targetShips[0].waypoints[0].leg.sog"),
        ({"ownShip.static.dimensions.length": "long"}, "ownShip.static.dimensions.length"),
        ({"targetShips": []}, "targetShips"),
    ],
)  # fmt: skip
def test_dnv_errors_name_file_and_field(
    tmp_path: Path, edit: dict[str, object], field: str
) -> None:
    with pytest.raises(ScenarioError) as err:
        read_encounter(_dnv(tmp_path, edit))
    assert str(err.value).startswith(str(tmp_path / "situation.json"))
    assert field in str(err.value) and "\n" not in str(err.value)


def test_a_file_in_neither_format_is_one_line(tmp_path: Path) -> None:
    p = tmp_path / "x.yaml"
    p.write_text("a: 1\n")
    with pytest.raises(ScenarioError, match="not an encounter file"):
        read_encounter(p)
    with pytest.raises(ScenarioError, match="no encounter file"):
        encounter_files([tmp_path])
    with pytest.raises(ScenarioError, match="no such file"):
        encounter_files([tmp_path / "missing.json"])


@settings(deadline=None, max_examples=30)
@given(
    st.floats(-70, 70),
    st.floats(-179, 179),
    st.floats(-20_000, 20_000),
    st.floats(-20_000, 20_000),
)
def test_to_latlon_inverts_the_projection(lat0: float, lon0: float, x: float, y: float) -> None:
    lat, lon = to_latlon(np.array([x]), np.array([y]), GeoOrigin(lat0, lon0))
    back = project_latlon(lat, lon, lat0, lon0)
    assert abs(float(back[0, 0]) - x) < 0.05 and abs(float(back[0, 1]) - y) < 0.05


def test_ship_plan_checks_itself() -> None:
    with pytest.raises(ScenarioError):
        ShipPlan("s", 0.0, 0.0, math.nan, 0.0)
    with pytest.raises(ScenarioError):
        ShipPlan("s", 0.0, 0.0, 1.0, 0.0, waypoints=((1.0, 1.0),))
    case = EncounterCase("c", "f", COLAV_FORMAT, ShipPlan("own", 0, 0, 1, 90), (), 10.0)
    assert case.goal[0] == pytest.approx(10_000.0) and abs(case.goal[1]) < 1e-6
