"""NTNU colav-simulator scenario YAML: read it as an :class:`EncounterCase`, and write one.

The fields read (the colav-simulator's scenario format): ``name``, ``t_start``/``t_end``
(seconds), and ``ship_list``, whose first ship is own ship. Each ship has ``csog_state``
``[north, east, speed, course]`` (metres, m/s, degrees clockwise from north), optional
``waypoints`` ``[[north...], [east...]]`` (the first usually the start), optional
``speed_plan`` (m/s, one per waypoint: the speed on the leg that ends there), ``mmsi``, ``id``
and ``length`` (metres; the colav-simulator takes it from the ship model, 30 m here when
absent). Every other field (sensors, guidance, map data...) is ignored. Positions become
metres east/north of own ship's start.
"""

from __future__ import annotations

from typing import Any

from save_odd.errors import ScenarioError
from save_odd.io.yaml_lines import LocatedYaml
from save_odd.maritime.encounters.case import (
    MAX_EXTENT_M,
    MAX_SPEED_MS,
    MAX_TARGETS,
    MAX_WAYPOINTS,
    EncounterCase,
    ShipPlan,
)
from save_odd.maritime.encounters.fields import FieldReader

__all__ = ["COLAV_FORMAT", "MAX_HORIZON_S", "is_colav", "read_colav", "write_colav"]

COLAV_FORMAT = "colav-simulator"
"""The ``format`` of a case read from colav-simulator YAML."""
MAX_HORIZON_S = 100_000.0
"""Longest case a file may ask for (the simulator's step bound at one-second steps)."""


def is_colav(data: Any) -> bool:
    """Whether parsed YAML looks like a colav-simulator scenario (a mapping with ``ship_list``)."""
    return isinstance(data, dict) and "ship_list" in data


def _ship(r: FieldReader, raw: Any, i: int, north0: float, east0: float) -> ShipPlan:
    path: tuple[str | int, ...] = ("ship_list", i)
    state = r.seq(r.get(raw, path, "csog_state"), (*path, "csog_state"), low=4, high=4)
    sp = (*path, "csog_state")
    north = r.number(state[0], (*sp, 0))
    east = r.number(state[1], (*sp, 1))
    speed = r.number(state[2], (*sp, 2), low=0.0, high=MAX_SPEED_MS)
    course = r.number(state[3], (*sp, 3), low=-360.0, high=360.0) % 360.0
    points: list[tuple[float, float]] = []
    raw_wp = r.get(raw, path, "waypoints", required=False)
    if raw_wp is not None:
        wp = r.seq(raw_wp, (*path, "waypoints"), low=2, high=2)
        ns = r.seq(wp[0], (*path, "waypoints", 0), low=1, high=MAX_WAYPOINTS)
        es = r.seq(wp[1], (*path, "waypoints", 1), low=len(ns), high=len(ns))
        for k, (n, e) in enumerate(zip(ns, es, strict=True)):
            x = r.number(e, (*path, "waypoints", 1, k)) - east0
            y = r.number(n, (*path, "waypoints", 0, k)) - north0
            if max(abs(x), abs(y)) > MAX_EXTENT_M:
                raise r.fail((*path, "waypoints", 0, k), f"more than {MAX_EXTENT_M:g} m away")
            points.append((x, y))
    speeds = [speed] * len(points)
    raw_plan = r.get(raw, path, "speed_plan", required=False)
    if raw_plan is not None:
        plan = r.seq(raw_plan, (*path, "speed_plan"), low=len(points), high=len(points))
        speeds = [
            r.number(v, (*path, "speed_plan", k), low=0.0, high=MAX_SPEED_MS)
            for k, v in enumerate(plan)
        ]
    x0, y0 = east - east0, north - north0
    if max(abs(x0), abs(y0)) > MAX_EXTENT_M:
        raise r.fail(sp, f"more than {MAX_EXTENT_M:g} m from own ship")
    if points and abs(points[0][0] - x0) < 1e-6 and abs(points[0][1] - y0) < 1e-6:
        points, speeds = points[1:], speeds[1:]  # the route's first point is the start
    mmsi = r.get(raw, path, "mmsi", required=False)
    ident = r.get(raw, path, "id", required=False)
    length = r.get(raw, path, "length", required=False)
    name = "own" if i == 0 else f"target_{r.text(ident, (*path, 'id')) if ident is not None else i}"
    return ShipPlan(
        name=name,
        x=x0,
        y=y0,
        speed_ms=speed,
        course_deg=course,
        waypoints=tuple(points),
        leg_speeds_ms=tuple(speeds),
        length_m=r.length(length, (*path, "length")),
        mmsi=None if mmsi is None else r.whole(mmsi, (*path, "mmsi")),
    )


def read_colav(located: LocatedYaml, *, default_name: str = "case") -> EncounterCase:
    """The case of a parsed colav-simulator scenario (own ship is ``ship_list[0]``).

    Raises:
        ScenarioError: A field is missing, of the wrong type or out of range (one line
            naming the file, line and field).
    """
    r = FieldReader(located.source, located.line_of)
    data = located.data
    ships = r.seq(r.get(data, (), "ship_list"), ("ship_list",), low=2, high=MAX_TARGETS + 1)
    state0 = r.seq(r.get(ships[0], ("ship_list", 0), "csog_state"), ("ship_list", 0, "csog_state"))
    if len(state0) != 4:
        raise r.fail(("ship_list", 0, "csog_state"), f"expected 4 items, got {len(state0)}")
    north0 = r.number(state0[0], ("ship_list", 0, "csog_state", 0))
    east0 = r.number(state0[1], ("ship_list", 0, "csog_state", 1))
    plans = [_ship(r, raw, i, north0, east0) for i, raw in enumerate(ships)]
    t0 = r.get(data, (), "t_start", required=False)
    t1 = r.get(data, (), "t_end", required=False)
    start = 0.0 if t0 is None else r.number(t0, ("t_start",), low=0.0, high=MAX_HORIZON_S)
    end = 1000.0 if t1 is None else r.number(t1, ("t_end",), low=0.0, high=MAX_HORIZON_S)
    if end - start < 1.0:
        raise r.fail(("t_end",), f"t_end {end:g} must be at least 1 s after t_start {start:g}")
    name_raw = r.get(data, (), "name", required=False)
    name = default_name if name_raw is None else r.text(name_raw, ("name",))
    return EncounterCase(
        name=name,
        file=located.source,
        format=COLAV_FORMAT,
        own=plans[0],
        targets=tuple(plans[1:]),
        horizon_s=end - start,
    )


def _fmt(v: float) -> str:
    return f"{v:.1f}"


def write_colav(case: EncounterCase, *, header: str = "") -> str:
    """The case as colav-simulator scenario YAML (own ship first), readable by :func:`read_colav`.

    Args:
        case: The case (positions are written as north/east metres of its local frame).
        header: Comment lines put first (each prefixed with ``#``).
    """
    if not case.targets:
        raise ScenarioError(f"{case.name}: a case needs at least one target")
    lines = [f"# {h}" if h else "#" for h in header.splitlines()]
    lines += [f'name: "{case.name}"', "t_start: 0.0", f"t_end: {_fmt(case.horizon_s)}"]
    lines.append("ship_list:")
    for i, ship in enumerate((case.own, *case.targets)):
        state = [ship.y, ship.x, ship.speed_ms, ship.course_deg]
        lines.append(f"  - csog_state: [{', '.join(_fmt(v) for v in state)}]")
        if ship.waypoints:
            ns = [ship.y, *(p[1] for p in ship.waypoints)]
            es = [ship.x, *(p[0] for p in ship.waypoints)]
            lines.append(
                f"    waypoints: [[{', '.join(map(_fmt, ns))}], [{', '.join(map(_fmt, es))}]]"
            )
            plan = [ship.speed_ms, *ship.leg_speeds_ms]
            lines.append(f"    speed_plan: [{', '.join(map(_fmt, plan))}]")
        lines.append(f"    id: {i}")
        if ship.mmsi is not None:
            lines.append(f"    mmsi: {ship.mmsi}")
        lines.append(f"    length: {_fmt(ship.length_m)}")
    return "\n".join(lines) + "\n"
