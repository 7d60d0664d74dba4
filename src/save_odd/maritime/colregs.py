"""COLREGs encounter classification (rules 13-15): the kind of encounter and who gives way."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from save_odd.errors import OptionError
from save_odd.maritime.cpa import cpa

__all__ = [
    "DEFAULT_MAX_RANGE_M",
    "HEAD_ON_BEARING_DEG",
    "HEAD_ON_COURSE_DEG",
    "KIND_CROSSING",
    "KIND_HEAD_ON",
    "KIND_NAMES",
    "KIND_NONE",
    "KIND_OVERTAKING",
    "KNOT_MS",
    "ROLE_GIVE_WAY",
    "ROLE_NAMES",
    "ROLE_NONE",
    "ROLE_STAND_ON",
    "STERN_SECTOR_DEG",
    "Encounter",
    "EncounterKind",
    "EncounterRole",
    "classify_encounter",
    "classify_encounters",
    "encounter_codes",
    "project_latlon",
    "velocity_from_course",
]

EncounterKind = Literal["head-on", "crossing", "overtaking", "none"]
EncounterRole = Literal["give-way", "stand-on"]

KNOT_MS = 1852.0 / 3600.0
"""One knot in metres per second."""
DEFAULT_MAX_RANGE_M = 11_112.0
"""Six nautical miles: beyond it no encounter is classified."""
STERN_SECTOR_DEG = (112.5, 247.5)
"""Relative bearings (open interval) more than 22.5° abaft the beam: the stern-light sector."""
HEAD_ON_COURSE_DEG = 6.0
"""Courses within this many degrees of reciprocal count as head-on."""
HEAD_ON_BEARING_DEG = 10.0
"""Each vessel must see the other within this many degrees of dead ahead for head-on."""

KIND_NONE, KIND_HEAD_ON, KIND_CROSSING, KIND_OVERTAKING = 0, 1, 2, 3
KIND_NAMES: tuple[EncounterKind, ...] = ("none", "head-on", "crossing", "overtaking")
"""``KIND_NAMES[code]`` is the name of an integer encounter code."""
ROLE_NONE, ROLE_GIVE_WAY, ROLE_STAND_ON = 0, 1, 2
ROLE_NAMES: tuple[EncounterRole | None, ...] = (None, "give-way", "stand-on")
"""``ROLE_NAMES[code]`` is the role of an integer role code (None for no encounter)."""

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]


@dataclass(frozen=True)
class Encounter:
    """One COLREGs encounter seen from own ship.

    Attributes:
        kind: ``head-on``, ``crossing``, ``overtaking`` or ``none``.
        role: Own ship's duty: ``give-way``, ``stand-on``, or None when there is no encounter.
        relative_bearing: Bearing of the target from own ship, degrees clockwise from own
            heading, in ``[0, 360)``.
        course_difference: Target course minus own course, degrees in ``[0, 360)``.
        tcpa: Time to the closest point of approach, seconds (negative: diverging).
        dcpa: Distance at the closest point of approach, metres.
    """

    kind: EncounterKind
    role: EncounterRole | None
    relative_bearing: float
    course_difference: float
    tcpa: float
    dcpa: float


def velocity_from_course(sog: ArrayLike, cog_deg: ArrayLike) -> FloatArray:
    """Velocity ``(east, north)`` of shape ``(..., 2)`` from speed and course over ground.

    Args:
        sog: Speed (any unit; the velocity has the same unit).
        cog_deg: Course, degrees clockwise from north.

    Returns:
        The velocity vectors.

    Examples:
        >>> velocity_from_course(2.0, 90.0).round(6).tolist()
        [2.0, 0.0]
    """
    s = np.asarray(sog, dtype=np.float64)
    c = np.radians(np.asarray(cog_deg, dtype=np.float64))
    return np.stack(np.broadcast_arrays(s * np.sin(c), s * np.cos(c)), axis=-1)


def project_latlon(lat: ArrayLike, lon: ArrayLike, lat0: ArrayLike, lon0: ArrayLike) -> FloatArray:
    """Metres ``(east, north)`` of ``(lat, lon)`` from the origin ``(lat0, lon0)``.

    This is :func:`save_odd.maritime.ais.projection.local_offsets`, the library's one
    lat/lon-to-metres routine (WGS 84 local tangent plane); it replaces an equirectangular
    sphere that was off by up to 1 % at 80 degrees of latitude (tested).

    Args:
        lat: Latitude, degrees.
        lon: Longitude, degrees.
        lat0: Origin latitude, degrees.
        lon0: Origin longitude, degrees.

    Returns:
        Positions of shape ``(..., 2)``.

    Examples:
        >>> project_latlon(0.0, 1.0, 0.0, 0.0).round(0).tolist()
        [111314.0, 0.0]
    """
    from save_odd.maritime.ais.projection import local_offsets

    return local_offsets(lat, lon, lat0, lon0)


_COS_STERN = float(np.cos(np.radians(STERN_SECTOR_DEG[0])))


def _bearing_deg(d: FloatArray) -> FloatArray:
    """True bearing, degrees clockwise from north in [0, 360), of vectors ``d`` (..., 2)."""
    b: FloatArray = np.degrees(np.arctan2(d[..., 0], d[..., 1])) % 360.0
    return b


def classify_encounters(
    own_xy: ArrayLike,
    own_sog: ArrayLike,
    own_cog: ArrayLike,
    target_xy: ArrayLike,
    target_sog: ArrayLike,
    target_cog: ArrayLike,
    *,
    max_range: ArrayLike = DEFAULT_MAX_RANGE_M,
    head_on_course: float = HEAD_ON_COURSE_DEG,
    head_on_bearing: float = HEAD_ON_BEARING_DEG,
) -> tuple[IntArray, IntArray]:
    """Vectorised COLREGs classification: integer encounter kinds and own ship's roles.

    All arguments broadcast together (positions with a trailing axis of 2). The rules, in order:
    ``none`` when farther than ``max_range``, diverging (TCPA < 0) or at zero relative speed;
    overtaking (rule 13) when one vessel lies in the other's stern sector (relative bearing in
    (112.5°, 247.5°)) — the overtaking vessel gives way; head-on (rule 14) when the courses are
    within ``head_on_course`` of reciprocal and each sees the other within ``head_on_bearing`` of
    dead ahead — both give way; otherwise crossing (rule 15) — the vessel with the other on its
    starboard side (relative bearing in [0°, 112.5°]) gives way, the other stands on.

    Args:
        own_xy: Own positions ``(..., 2)``, metres (east, north).
        own_sog: Own speeds, m/s.
        own_cog: Own courses, degrees clockwise from north.
        target_xy: Target positions ``(..., 2)``, metres.
        target_sog: Target speeds, m/s.
        target_cog: Target courses, degrees.
        max_range: Range beyond which there is no encounter, metres.
        head_on_course: Tolerance on reciprocal courses, degrees.
        head_on_bearing: Tolerance on "ahead" for head-on, degrees.

    Returns:
        ``(kind, role)``: int8 arrays of codes, names in :data:`KIND_NAMES` / :data:`ROLE_NAMES`.

    Examples:
        >>> kind, role = classify_encounters([0, 0], 5, 0, [0, 2000], 5, 180)
        >>> KIND_NAMES[int(kind)], ROLE_NAMES[int(role)]
        ('head-on', 'give-way')
    """
    p_own = np.asarray(own_xy, dtype=np.float64)
    p_tgt = np.asarray(target_xy, dtype=np.float64)
    h_own = velocity_from_course(1.0, own_cog)
    h_tgt = velocity_from_course(1.0, target_cog)
    v = velocity_from_course(target_sog, target_cog) - velocity_from_course(own_sog, own_cog)
    r = p_tgt - p_own
    tcpa, _ = cpa(r, v)
    dist = np.sqrt(np.einsum("...i,...i->...", r, r))
    r_hat = r / np.where(dist > 0.0, dist, 1.0)[..., None]
    cos_t = np.einsum("...i,...i->...", r_hat, h_own)
    sin_t = r_hat[..., 0] * h_own[..., 1] - r_hat[..., 1] * h_own[..., 0]
    cos_o = -np.einsum("...i,...i->...", r_hat, h_tgt)
    dot_h = np.einsum("...i,...i->...", h_own, h_tgt)
    vv = np.einsum("...i,...i->...", v, v)
    active = (dist <= np.asarray(max_range, dtype=np.float64)) & (tcpa >= 0.0) & (vv > 0.0)
    return encounter_codes(
        cos_t,
        sin_t,
        cos_o,
        dot_h,
        active,
        head_on_course=head_on_course,
        head_on_bearing=head_on_bearing,
    )


def encounter_codes(
    cos_t: FloatArray,
    sin_t: FloatArray,
    cos_o: FloatArray,
    dot_h: FloatArray,
    active: NDArray[np.bool_],
    *,
    head_on_course: float = HEAD_ON_COURSE_DEG,
    head_on_bearing: float = HEAD_ON_BEARING_DEG,
) -> tuple[IntArray, IntArray]:
    """The rules of :func:`classify_encounters` on precomputed geometry (no trigonometry).

    This is the simulator's fast path: with ``u`` the unit vector from own ship to the target,
    ``h`` and ``g`` the unit heading vectors of own ship and target, and ``h⊥`` own starboard
    direction, the inputs are cosines and sines of the relative bearings.

    Args:
        cos_t: ``u·h``, cosine of the target's relative bearing from own ship.
        sin_t: ``u·h⊥``, its sine (positive: target on own starboard side).
        cos_o: ``-u·g``, cosine of own ship's relative bearing from the target.
        dot_h: ``h·g``, cosine of the course difference.
        active: Where an encounter exists at all (in range, closing); elsewhere ``none``.
        head_on_course: Tolerance on reciprocal courses, degrees.
        head_on_bearing: Tolerance on "ahead" for head-on, degrees.

    Returns:
        ``(kind, role)`` int8 code arrays, as :func:`classify_encounters`.

    Examples:
        >>> kind, role = encounter_codes(
        ...     np.array(0.0), np.array(1.0), np.array(0.0), np.array(0.0), np.array(True))
        >>> KIND_NAMES[int(kind)], ROLE_NAMES[int(role)]
        ('crossing', 'give-way')
    """
    own_overtaking = cos_o < _COS_STERN
    target_overtaking = (cos_t < _COS_STERN) & ~own_overtaking
    overtaking = own_overtaking | target_overtaking
    cos_ahead = np.cos(np.radians(head_on_bearing))
    head_on = (
        ~overtaking
        & (dot_h <= -np.cos(np.radians(head_on_course)))
        & (cos_t >= cos_ahead)
        & (cos_o >= cos_ahead)
    )
    crossing = ~overtaking & ~head_on
    starboard = sin_t >= 0.0
    give_way = own_overtaking | head_on | (crossing & starboard)
    kind = np.where(
        active,
        np.where(overtaking, KIND_OVERTAKING, np.where(head_on, KIND_HEAD_ON, KIND_CROSSING)),
        KIND_NONE,
    ).astype(np.int8)
    role = np.where(active, np.where(give_way, ROLE_GIVE_WAY, ROLE_STAND_ON), ROLE_NONE).astype(
        np.int8
    )
    return kind, role


def _state(ship: Mapping[str, float], name: str) -> tuple[bool, float, float, float, float]:
    """``(geographic, a, b, sog_ms, cog)``; a, b are x, y metres or lat, lon degrees."""
    missing = [k for k in ("sog", "cog") if k not in ship]
    if "x" in ship and "y" in ship:
        geo = False
        a, b, sog = float(ship["x"]), float(ship["y"]), float(ship.get("sog", 0.0))
    elif "lat" in ship and "lon" in ship:
        geo = True
        a, b, sog = float(ship["lat"]), float(ship["lon"]), float(ship.get("sog", 0.0)) * KNOT_MS
    else:
        raise OptionError(f"{name} needs x, y (metres) or lat, lon (degrees)")
    if missing:
        raise OptionError(f"{name} lacks {', '.join(missing)}")
    return geo, a, b, sog, float(ship["cog"])


def classify_encounter(
    own: Mapping[str, float],
    target: Mapping[str, float],
    *,
    max_range: float = DEFAULT_MAX_RANGE_M,
    head_on_course: float = HEAD_ON_COURSE_DEG,
    head_on_bearing: float = HEAD_ON_BEARING_DEG,
) -> Encounter:
    """Classify one encounter from own ship's point of view (see :func:`classify_encounters`).

    Args:
        own: Own ship: ``x, y`` (metres, y north), ``sog`` (m/s), ``cog`` (degrees clockwise from
            north); or as AIS reports it: ``lat, lon`` (degrees), ``sog`` (knots), ``cog``.
        target: The other vessel, in the same form as ``own``.
        max_range: Range beyond which there is no encounter, metres.
        head_on_course: Tolerance on reciprocal courses, degrees.
        head_on_bearing: Tolerance on "ahead" for head-on, degrees.

    Returns:
        The :class:`Encounter`.

    Raises:
        ValueError: A vessel lacks a position, speed or course, or the two use different forms.

    Examples:
        >>> own = {"x": 0.0, "y": 0.0, "sog": 5.0, "cog": 0.0}
        >>> e = classify_encounter(own, {"x": 1000.0, "y": 1000.0, "sog": 5.0, "cog": 270.0})
        >>> e.kind, e.role, round(e.relative_bearing, 1), round(e.tcpa, 1)
        ('crossing', 'give-way', 45.0, 200.0)
    """
    geo_o, ao, bo, so, co = _state(own, "own")
    geo_t, at, bt, st, ct = _state(target, "target")
    if geo_o != geo_t:
        raise OptionError("own and target must both give x, y or both lat, lon")
    if geo_o:
        p_own = np.zeros(2)
        p_tgt = project_latlon(at, bt, ao, bo)
    else:
        p_own = np.array([ao, bo])
        p_tgt = np.array([at, bt])
    kind, role = classify_encounters(
        p_own,
        so,
        co,
        p_tgt,
        st,
        ct,
        max_range=max_range,
        head_on_course=head_on_course,
        head_on_bearing=head_on_bearing,
    )
    r = p_tgt - p_own
    tcpa, dcpa = cpa(r, velocity_from_course(st, ct) - velocity_from_course(so, co))
    rb = float((float(_bearing_deg(r)) - co) % 360.0)
    return Encounter(
        kind=KIND_NAMES[int(kind)],
        role=ROLE_NAMES[int(role)],
        relative_bearing=rb,
        course_difference=float((ct - co) % 360.0),
        tcpa=float(tcpa),
        dcpa=float(dcpa),
    )
