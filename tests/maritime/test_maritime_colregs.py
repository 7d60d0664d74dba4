from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from save_odd.maritime.colregs import (
    KIND_NAMES,
    KNOT_MS,
    ROLE_NAMES,
    Encounter,
    classify_encounter,
    classify_encounters,
    project_latlon,
)


def at(bearing: float, dist: float, cog: float, sog: float) -> dict[str, float]:
    """A target at a true bearing/distance from the origin."""
    b = math.radians(bearing)
    return {"x": dist * math.sin(b), "y": dist * math.cos(b), "cog": cog, "sog": sog}


OWN = {"x": 0.0, "y": 0.0, "cog": 0.0, "sog": 5.0}
SLOW_OWN = {"x": 0.0, "y": 0.0, "cog": 0.0, "sog": 1.0}
FAST_OWN = {"x": 0.0, "y": 0.0, "cog": 0.0, "sog": 10.0}


def kr(own: dict[str, float], target: dict[str, float]) -> tuple[str, str | None]:
    e = classify_encounter(own, target)
    return e.kind, e.role


# --- rule 13: own ship overtaking (own in the target's stern sector, 112.5..247.5) ----------
@pytest.mark.parametrize(
    ("target_cog", "expected"),
    [
        (66.5, ("overtaking", "give-way")),  # own seen at 113.5 deg relative: abaft
        (68.5, ("crossing", "give-way")),  # own seen at 111.5 deg: forward of the sector
        (293.5, ("overtaking", "give-way")),  # own seen at 246.5 deg
        (291.5, ("crossing", "give-way")),  # own seen at 248.5 deg
    ],
)
def test_own_overtaking_boundary(target_cog: float, expected: tuple[str, str]) -> None:
    target = {"x": 0.0, "y": 1000.0, "cog": target_cog, "sog": 1.0}
    assert kr(FAST_OWN, target) == expected


# --- rule 13: being overtaken (target in own stern sector) --------------------------------------
@pytest.mark.parametrize(
    ("bearing", "expected"),
    [
        (113.5, ("overtaking", "stand-on")),
        (111.5, ("crossing", "give-way")),  # on own starboard side, forward of the sector
        (246.5, ("overtaking", "stand-on")),
        (248.5, ("crossing", "stand-on")),  # on own port side
    ],
)
def test_being_overtaken_boundary(bearing: float, expected: tuple[str, str]) -> None:
    assert kr(SLOW_OWN, at(bearing, 1000.0, 0.0, 10.0)) == expected


# --- rule 14: head-on, course tolerance -------------------------------------------------------
@pytest.mark.parametrize(
    ("target_cog", "kind"),
    [(175.0, "head-on"), (185.0, "head-on"), (173.0, "crossing"), (187.0, "crossing")],
)
def test_head_on_course_tolerance(target_cog: float, kind: str) -> None:
    e = classify_encounter(OWN, {"x": 0.0, "y": 2000.0, "cog": target_cog, "sog": 5.0})
    assert e.kind == kind
    assert e.role == "give-way"  # head-on: both; dead ahead counts as starboard when crossing


# --- rule 14: head-on, "ahead" bearing tolerance ------------------------------------------------
@pytest.mark.parametrize(
    ("bearing", "expected"),
    [
        (9.0, ("head-on", "give-way")),
        (351.0, ("head-on", "give-way")),
        (11.0, ("crossing", "give-way")),
        (349.0, ("crossing", "stand-on")),
    ],
)
def test_head_on_bearing_tolerance(bearing: float, expected: tuple[str, str]) -> None:
    assert kr(OWN, at(bearing, 2000.0, 180.0, 5.0)) == expected


# --- rule 15: crossing, starboard / port around dead ahead and the beam -----------------------
@pytest.mark.parametrize(
    ("bearing", "cog", "expected"),
    [
        (1.0, 270.0, ("crossing", "give-way")),
        (359.0, 90.0, ("crossing", "stand-on")),
        (45.0, 270.0, ("crossing", "give-way")),
        (315.0, 90.0, ("crossing", "stand-on")),
        (90.0, 315.0, ("crossing", "give-way")),
        (270.0, 45.0, ("crossing", "stand-on")),
    ],
)
def test_crossing_sides(bearing: float, cog: float, expected: tuple[str, str]) -> None:
    assert kr(OWN, at(bearing, 2000.0, cog, 5.0)) == expected


def test_crossing_pair_is_complementary() -> None:
    own, target = OWN, at(45.0, 2000.0, 270.0, 5.0)
    mine, theirs = classify_encounter(own, target), classify_encounter(target, own)
    assert (mine.kind, theirs.kind) == ("crossing", "crossing")
    assert {mine.role, theirs.role} == {"give-way", "stand-on"}


def test_none_when_far_or_diverging() -> None:
    assert kr(OWN, at(45.0, 20_000.0, 270.0, 5.0)) == ("none", None)
    assert kr(OWN, at(45.0, 2000.0, 270.0, 5.0)) != ("none", None)
    assert classify_encounter(OWN, at(45.0, 2000.0, 270.0, 5.0), max_range=1000.0).kind == "none"
    assert kr(OWN, at(180.0, 500.0, 180.0, 5.0)) == ("none", None)  # astern, opening
    assert kr(OWN, {"x": 100.0, "y": 100.0, "cog": 0.0, "sog": 5.0}) == ("none", None)  # abreast


def test_encounter_fields() -> None:
    e = classify_encounter(OWN, at(45.0, 2000.0, 270.0, 5.0))
    assert isinstance(e, Encounter)
    assert e.relative_bearing == pytest.approx(45.0)
    assert e.course_difference == pytest.approx(270.0)
    assert e.tcpa == pytest.approx(2000.0 / math.sqrt(2) / 5.0)
    assert e.dcpa == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.kind = "none"  # type: ignore[misc]


def test_latlon_matches_metres() -> None:
    # target 0.02 deg north (about 2224 m) at 10 knots southbound: head-on with own at 10 knots
    own = {"lat": 50.0, "lon": -4.0, "sog": 10.0, "cog": 0.0}
    target = {"lat": 50.02, "lon": -4.0, "sog": 10.0, "cog": 180.0}
    e = classify_encounter(own, target)
    assert (e.kind, e.role) == ("head-on", "give-way")
    assert e.tcpa == pytest.approx(2223.9 / (20 * KNOT_MS), rel=1e-3)
    # a crossing from starboard, 1 nm east and 1 nm north, heading west
    dlat = 1852.0 / 111_195.0
    dlon = dlat / math.cos(math.radians(50.0))
    target2 = {"lat": 50.0 + dlat, "lon": -4.0 + dlon, "sog": 10.0, "cog": 270.0}
    e2 = classify_encounter(own, target2)
    metric = classify_encounter(
        {"x": 0.0, "y": 0.0, "sog": 10 * KNOT_MS, "cog": 0.0},
        {"x": 1852.0, "y": 1852.0, "sog": 10 * KNOT_MS, "cog": 270.0},
    )
    assert (e2.kind, e2.role) == (metric.kind, metric.role) == ("crossing", "give-way")
    assert e2.relative_bearing == pytest.approx(45.0, abs=0.2)
    assert e2.tcpa == pytest.approx(metric.tcpa, rel=5e-3)


def test_latlon_across_antimeridian() -> None:
    from pyproj import Geod

    xy = project_latlon(0.0, -179.99, 0.0, 179.99)
    # the short way east, 0.02 degrees of the WGS 84 equator (the sphere said 2 * 1111.95)
    _, _, geodesic = Geod(ellps="WGS84").inv(179.99, 0.0, -179.99, 0.0)
    assert float(xy[0]) == pytest.approx(geodesic, rel=1e-6) and abs(float(xy[1])) < 1e-3


def test_mixed_forms_rejected() -> None:
    with pytest.raises(ValueError, match="both"):
        classify_encounter(OWN, {"lat": 1.0, "lon": 2.0, "sog": 1.0, "cog": 0.0})
    with pytest.raises(ValueError, match="x, y"):
        classify_encounter(OWN, {"sog": 1.0, "cog": 0.0})


def reference(own: dict[str, float], tgt: dict[str, float]) -> tuple[str, str | None]:
    """The rules written with angles, independently of the library's dot products."""
    dx, dy = tgt["x"] - own["x"], tgt["y"] - own["y"]
    vo = (
        own["sog"] * math.sin(math.radians(own["cog"])),
        own["sog"] * math.cos(math.radians(own["cog"])),
    )
    vt = (
        tgt["sog"] * math.sin(math.radians(tgt["cog"])),
        tgt["sog"] * math.cos(math.radians(tgt["cog"])),
    )
    vx, vy = vt[0] - vo[0], vt[1] - vo[1]
    if vx * vx + vy * vy == 0 or dx * vx + dy * vy > 0 or math.hypot(dx, dy) > 11_112.0:
        return "none", None
    true_b = math.degrees(math.atan2(dx, dy)) % 360
    rb_t = (true_b - own["cog"]) % 360
    rb_o = (true_b + 180 - tgt["cog"]) % 360
    if 112.5 < rb_o < 247.5:
        return "overtaking", "give-way"
    if 112.5 < rb_t < 247.5:
        return "overtaking", "stand-on"
    diff = (tgt["cog"] - own["cog"]) % 360
    if abs(diff - 180) <= 6 and min(rb_t, 360 - rb_t) <= 10 and min(rb_o, 360 - rb_o) <= 10:
        return "head-on", "give-way"
    return "crossing", "give-way" if rb_t <= 112.5 else "stand-on"


def test_vectorised_matches_reference() -> None:
    rng = np.random.default_rng(3)
    n = 2000
    own_xy = rng.uniform(-3000, 3000, (n, 2))
    tgt_xy = rng.uniform(-3000, 3000, (n, 2))
    own_sog, tgt_sog = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    own_cog, tgt_cog = rng.uniform(0, 360, n), rng.uniform(0, 360, n)
    # a quarter of the pairs nearly reciprocal and nearly in line, to exercise head-on
    q = n // 4
    tgt_cog[:q] = (own_cog[:q] + 180 + rng.uniform(-8, 8, q)) % 360
    ahead = np.radians(own_cog[:q] + rng.uniform(-12, 12, q))
    tgt_xy[:q] = own_xy[:q] + 2000 * np.column_stack([np.sin(ahead), np.cos(ahead)])
    kind, role = classify_encounters(own_xy, own_sog, own_cog, tgt_xy, tgt_sog, tgt_cog)
    assert kind.shape == (n,) and kind.dtype == np.int8
    seen = set()
    for i in range(n):
        own = {"x": own_xy[i, 0], "y": own_xy[i, 1], "sog": own_sog[i], "cog": own_cog[i]}
        tgt = {"x": tgt_xy[i, 0], "y": tgt_xy[i, 1], "sog": tgt_sog[i], "cog": tgt_cog[i]}
        expected = reference(own, tgt)
        assert (KIND_NAMES[kind[i]], ROLE_NAMES[role[i]]) == expected, i
        e = classify_encounter(own, tgt)
        assert (e.kind, e.role) == expected
        seen.add(expected[0])
    assert seen == {"crossing", "overtaking", "head-on", "none"}
