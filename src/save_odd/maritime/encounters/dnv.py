"""DNV traffic situations (``maritime-schema``) in, and the schema's ``situation_output`` out.

A traffic situation (the JSON ``ship-traffic-generator`` writes, schema ``traffic_situation``)
has ``title``, ``ownShip`` and ``targetShips``; each ship has ``static`` (``length`` or
``dimensions.length`` in metres, ``mmsi``, ``name``), ``initial`` (``position`` lat/lon,
``sog`` in knots, ``cog``/``heading`` in degrees; older files) and ``waypoints`` (each a
``position`` and, in newer files, a ``leg`` with the ``sog`` towards it, as a number or as
``data.sog.value``). Where ``initial`` has no position the first waypoint is the start; where
it has no course the bearing to the next waypoint is. Lat/lon become metres east/north of own
ship's start (:func:`~save_odd.maritime.colregs.project_latlon`).
"""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np

from save_odd.maritime.colregs import KNOT_MS
from save_odd.maritime.encounters.case import (
    MAX_EXTENT_M,
    MAX_SPEED_MS,
    MAX_TARGETS,
    MAX_WAYPOINTS,
    EncounterCase,
    GeoOrigin,
    ShipPlan,
)
from save_odd.maritime.encounters.fields import FieldReader

__all__ = ["DNV_FORMAT", "is_dnv", "read_dnv", "situation_output", "to_latlon"]

DNV_FORMAT = "dnv-traffic-situation"
"""The ``format`` of a case read from a DNV traffic situation."""
SCHEMA_VERSION = "0.2.0"
"""The ``maritime-schema`` version whose ``situation_output`` form is written."""
MAX_KNOTS = MAX_SPEED_MS / KNOT_MS
"""Fastest speed over ground accepted, knots."""
HORIZON_MARGIN = 1.5
"""A DNV case runs for this many times own ship's planned route duration."""


def is_dnv(data: Any) -> bool:
    """Whether parsed JSON looks like a DNV traffic situation (an object with ``ownShip``)."""
    return isinstance(data, dict) and "ownShip" in data


def _position(r: FieldReader, raw: Any, path: tuple[str | int, ...]) -> tuple[float, float]:
    lat = r.number(r.get(raw, path, "lat"), (*path, "lat"), low=-90.0, high=90.0)
    lon = r.number(r.get(raw, path, "lon"), (*path, "lon"), low=-180.0, high=180.0)
    return lat, lon


def _leg_sog(r: FieldReader, leg: Any, path: tuple[str | int, ...]) -> float | None:
    if leg is None:
        return None
    sog = r.get(leg, path, "sog", required=False)
    where: tuple[str | int, ...] = (*path, "sog")
    if sog is None:
        data = r.get(leg, path, "data", required=False)
        if data is None:
            return None
        sog_obj = r.get(data, (*path, "data"), "sog", required=False)
        if sog_obj is None:
            return None
        where = (*path, "data", "sog", "value")
        sog = r.get(sog_obj, (*path, "data", "sog"), "value")
    return r.number(sog, where, low=0.0, high=MAX_KNOTS)


def _local(lat: float, lon: float, origin: GeoOrigin) -> tuple[float, float]:
    from save_odd.maritime.colregs import project_latlon

    xy = project_latlon(lat, lon, origin.lat, origin.lon)
    return float(xy[0]), float(xy[1])


def _ship(
    r: FieldReader, raw: Any, path: tuple[str | int, ...], origin: GeoOrigin | None, name: str
) -> tuple[ShipPlan, GeoOrigin]:
    static = r.get(raw, path, "static", required=False) or {}
    initial = r.get(raw, path, "initial", required=False) or {}
    sp, ip = (*path, "static"), (*path, "initial")
    raw_wps = r.get(raw, path, "waypoints", required=False)
    wps = [] if raw_wps is None else r.seq(raw_wps, (*path, "waypoints"), high=MAX_WAYPOINTS)
    geo: list[tuple[float, float]] = []
    sogs: list[float | None] = []
    for k, wp in enumerate(wps):
        wpath = (*path, "waypoints", k)
        geo.append(_position(r, r.get(wp, wpath, "position"), (*wpath, "position")))
        sogs.append(_leg_sog(r, r.get(wp, wpath, "leg", required=False), (*wpath, "leg")))
    pos = r.get(initial, ip, "position", required=False)
    if pos is not None:
        start = _position(r, pos, (*ip, "position"))
    elif geo:
        start = geo[0]
    else:
        raise r.fail(ip, "missing field 'position' (and no waypoints to start from)")
    here = origin or GeoOrigin(lat=start[0], lon=start[1])
    x0, y0 = _local(*start, here)
    points = [_local(lat, lon, here) for lat, lon in geo]
    if points and math.hypot(points[0][0] - x0, points[0][1] - y0) < 1.0:
        points, sogs = points[1:], sogs[1:]  # the route's first point is the start
    for k, (px, py) in enumerate(points):
        if max(abs(px), abs(py)) > MAX_EXTENT_M:
            raise r.fail((*path, "waypoints", k), f"more than {MAX_EXTENT_M:g} m from own ship")
    sog_raw = r.get(initial, ip, "sog", required=False)
    if sog_raw is not None:
        sog = r.number(sog_raw, (*ip, "sog"), low=0.0, high=MAX_KNOTS)
    else:
        first = next((s for s in sogs if s is not None), None)
        if first is None:
            raise r.fail(ip, "missing field 'sog' (and no leg gives one)")
        sog = first
    legs = tuple((s if s is not None else sog) * KNOT_MS for s in sogs)
    cog_raw = r.get(initial, ip, "cog", required=False)
    if cog_raw is None:
        cog_raw = r.get(initial, ip, "heading", required=False)
    if cog_raw is not None:
        cog = r.number(cog_raw, (*ip, "cog"), low=-360.0, high=360.0) % 360.0
    elif points:
        cog = math.degrees(math.atan2(points[0][0] - x0, points[0][1] - y0)) % 360.0
    else:
        raise r.fail(ip, "missing field 'cog' (and no waypoint to steer for)")
    length = r.get(static, sp, "length", required=False)
    lpath: tuple[str | int, ...] = (*sp, "length")
    if length is None:
        dims = r.get(static, sp, "dimensions", required=False)
        length = (
            None if dims is None else r.get(dims, (*sp, "dimensions"), "length", required=False)
        )
        lpath = (*sp, "dimensions", "length")
    mmsi = r.get(static, sp, "mmsi", required=False)
    label = r.get(static, sp, "name", required=False)
    plan = ShipPlan(
        name=name if label is None else r.text(label, (*sp, "name")),
        x=x0,
        y=y0,
        speed_ms=sog * KNOT_MS,
        course_deg=cog,
        waypoints=tuple(points),
        leg_speeds_ms=legs,
        length_m=r.length(length, lpath),
        mmsi=None if mmsi is None else r.whole(mmsi, (*sp, "mmsi"), high=999_999_999),
    )
    return plan, here


def _route_time(ship: ShipPlan) -> float:
    t, x, y = 0.0, ship.x, ship.y
    for (px, py), v in zip(ship.waypoints, ship.leg_speeds_ms, strict=True):
        t += math.hypot(px - x, py - y) / max(v, 0.5)
        x, y = px, py
    return t


def read_dnv(data: Any, *, source: str, default_name: str = "case") -> EncounterCase:
    """The case of a parsed DNV traffic situation (``ownShip`` in the MASS's slot).

    The case runs for :data:`HORIZON_MARGIN` times own ship's route duration (at least
    600 s, at most 100 000 s).

    Raises:
        ScenarioError: A field is missing, of the wrong type or out of range (one line
            naming the file and field).
    """
    r = FieldReader(source)
    own, origin = _ship(r, r.get(data, (), "ownShip"), ("ownShip",), None, "own")
    raw_targets = r.seq(r.get(data, (), "targetShips"), ("targetShips",), low=1, high=MAX_TARGETS)
    targets = tuple(
        _ship(r, t, ("targetShips", k), origin, f"target_{k + 1}")[0]
        for k, t in enumerate(raw_targets)
    )
    title = r.get(data, (), "title", required=False)
    horizon = min(max(600.0, HORIZON_MARGIN * _route_time(own)), 100_000.0)
    return EncounterCase(
        name=default_name if title is None else r.text(title, ("title",)),
        file=source,
        format=DNV_FORMAT,
        own=own,
        targets=targets,
        horizon_s=horizon,
        origin=origin,
    )


def to_latlon(x: np.ndarray, y: np.ndarray, origin: GeoOrigin) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude of local metres (the inverse of the projection, to 1e-6 degrees)."""
    from save_odd.maritime.colregs import project_latlon

    lat = origin.lat + np.asarray(y) / 111_132.0
    lon = origin.lon + np.asarray(x) / (111_320.0 * max(math.cos(math.radians(origin.lat)), 1e-6))
    for _ in range(4):  # Newton-like refinement against the library's projection
        xy = project_latlon(lat, lon, origin.lat, origin.lon)
        ex, ey = np.asarray(x) - xy[..., 0], np.asarray(y) - xy[..., 1]
        lat = lat + ey / 111_132.0
        lon = lon + ex / (111_320.0 * max(math.cos(math.radians(origin.lat)), 1e-6))
    return lat, lon


def situation_output(
    case: EncounterCase,
    times_s: np.ndarray,
    own_xy: np.ndarray,
    own_sog_ms: np.ndarray,
    targets: list[dict[str, np.ndarray]],
    *,
    every_s: float = 30.0,
    system: str = "save-odd MASS",
    version: str = "",
) -> dict[str, Any]:
    """The ship's result as ``situation_output``: own ship's plan over time, CPA/TCPA per target.

    One ``eventData`` entry every ``every_s`` seconds: the time (a fixed epoch plus the
    simulated seconds), own ship's remaining route from where it is (its position, then its
    goal) with the speed it then makes, and each target's position, SOG (knots), COG, and CPA
    (nautical miles) / TCPA (seconds) on the current courses.

    Args:
        case: The case run.
        times_s: Simulated times, (T,).
        own_xy: Own positions, (T, 2) metres.
        own_sog_ms: Own speeds, (T,).
        targets: Per target: ``xy`` (T, 2), ``sog_ms`` (T,), ``cog_deg`` (T,), ``cpa_m`` (T,),
            ``tcpa_s`` (T,).
        every_s: Seconds between entries.
        system: ``systemUnderTest.configuration.name``.
        version: Its version.
    """
    origin = case.origin or GeoOrigin(0.0, 0.0)
    epoch = datetime(2000, 1, 1, tzinfo=UTC)
    dt = float(times_s[1] - times_s[0]) if len(times_s) > 1 else 1.0
    stride = max(1, round(every_s / dt))
    gx, gy = case.goal
    events: list[dict[str, Any]] = []
    for t in range(0, len(times_s), stride):
        lat, lon = to_latlon(np.array([own_xy[t, 0], gx]), np.array([own_xy[t, 1], gy]), origin)
        event: dict[str, Any] = {
            "time": (epoch + timedelta(seconds=float(times_s[t])))
            .isoformat()
            .replace("+00:00", "Z"),
            "waypoints": [
                {"position": {"lat": round(float(lat[0]), 7), "lon": round(float(lon[0]), 7)}},
                {
                    "position": {"lat": round(float(lat[1]), 7), "lon": round(float(lon[1]), 7)},
                    "leg": {"data": {"sog": {"value": round(float(own_sog_ms[t]) / KNOT_MS, 2)}}},
                },
            ],
        }
        ships = []
        for k, tg in enumerate(targets):
            tl, tn = to_latlon(tg["xy"][t : t + 1, 0], tg["xy"][t : t + 1, 1], origin)
            tcpa = float(tg["tcpa_s"][t])
            ships.append(
                {
                    "position": {"lat": round(float(tl[0]), 7), "lon": round(float(tn[0]), 7)},
                    "sog": round(float(tg["sog_ms"][t]) / KNOT_MS, 2),
                    "cog": round(float(tg["cog_deg"][t]) % 360.0, 2),
                    "heading": round(float(tg["cog_deg"][t]) % 360.0, 2),
                    "id": k + 1,
                    "cpa": round(float(tg["cpa_m"][t]) / 1852.0, 4),
                    "tcpa": round(tcpa, 1),
                }
            )
        event["targetShips"] = ships
        events.append(event)
    return {
        "version": SCHEMA_VERSION,
        "systemUnderTest": {
            "configuration": {"name": system, "vendor": "SAVE-ODD", "version": version},
            "eventData": events,
        },
    }
