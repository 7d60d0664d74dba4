"""Metres from degrees: the one lat/lon-to-metres routine (WGS 84 local tangent plane) and maps."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["WGS84_A_M", "WGS84_F", "LocalProjection", "ecef", "enu_offsets", "local_offsets"]

FloatArray = npt.NDArray[np.float64]
WGS84_A_M = 6_378_137.0
"""WGS 84 semi-major axis, metres."""
WGS84_F = 1.0 / 298.257223563
"""WGS 84 flattening."""
_B_M = WGS84_A_M * (1.0 - WGS84_F)


@lru_cache(maxsize=2)
def _geocentric(inverse: bool = False) -> Any:
    from pyproj import Transformer

    if inverse:
        return Transformer.from_crs("EPSG:4978", "EPSG:4326", always_xy=True)
    return Transformer.from_crs("EPSG:4326", "EPSG:4978", always_xy=True)


def ecef(lat: npt.ArrayLike, lon: npt.ArrayLike) -> FloatArray:
    """Earth-centred, Earth-fixed coordinates (WGS 84, sea level), shape ``(n, 3)`` metres.

    Straight-line distances between these points are great-circle distances to well under a
    millimetre at the ranges a ship perceives, so a k-d tree on them finds neighbours anywhere
    on Earth, across UTM zones and the antimeridian.

    >>> p = ecef([0.0], [0.0])
    >>> p.round(0).tolist()
    [[6378137.0, 0.0, 0.0]]
    """
    la = np.asarray(lat, dtype=np.float64).ravel()
    lo = np.asarray(lon, dtype=np.float64).ravel()
    x, y, z = _geocentric().transform(lo, la, np.zeros_like(la))
    return np.column_stack([np.asarray(x), np.asarray(y), np.asarray(z)]).astype(np.float64)


def enu_offsets(lat0: npt.ArrayLike, lon0: npt.ArrayLike, d: npt.ArrayLike) -> FloatArray:
    """East/north components, metres, of Earth-centred offsets ``d`` (n, 3) at ``(lat0, lon0)``.

    This is the local tangent-plane (azimuthal) projection at each origin: for two vessels a few
    nautical miles apart it differs from the true east/north distance by parts per million.

    >>> a, b = ecef([10.0, 10.0], [20.0, 20.01])
    >>> enu_offsets([10.0], [20.0], (b - a)[None]).round(0).tolist()
    [[1096.0, 0.0]]
    """
    phi = np.radians(np.asarray(lat0, dtype=np.float64))
    lam = np.radians(np.asarray(lon0, dtype=np.float64))
    dd = np.asarray(d, dtype=np.float64)
    sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
    east = -sl * dd[..., 0] + cl * dd[..., 1]
    north = -sp * cl * dd[..., 0] - sp * sl * dd[..., 1] + cp * dd[..., 2]
    return np.stack([east, north], axis=-1)


def _enu_basis(lat0: float, lon0: float) -> FloatArray:
    """Rows east, north, up (unit vectors, Earth-centred axes) at a geodetic origin."""
    phi, lam = np.radians(lat0), np.radians(lon0)
    sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
    return np.array([[-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp]])


def local_offsets(
    lat: npt.ArrayLike, lon: npt.ArrayLike, lat0: npt.ArrayLike, lon0: npt.ArrayLike
) -> FloatArray:
    """Metres ``(east, north)``, shape ``(..., 2)``, of ``(lat, lon)`` from ``(lat0, lon0)``.

    The library's one lat/lon-to-metres routine: both points go to Earth-centred WGS 84
    coordinates (:func:`ecef`, ``pyproj``) and their difference is resolved in the origin's
    local tangent plane (:func:`enu_offsets`). Inputs broadcast, so every pair may have its own
    origin; across the antimeridian it needs no care. Within 20 km the distance and bearing it
    gives agree with the WGS 84 geodesic to parts per million (tested).

    >>> local_offsets(0.0, 1.0, 0.0, 0.0).round(1).tolist()
    [111313.8, 0.0]
    """
    la, lo, la0, lo0 = np.broadcast_arrays(
        *(np.asarray(v, dtype=np.float64) for v in (lat, lon, lat0, lon0))
    )
    d = ecef(la, lo) - ecef(la0, lo0)
    out = enu_offsets(la0.ravel(), lo0.ravel(), d)
    return out.reshape((*la.shape, 2))


@dataclass(frozen=True)
class LocalProjection:
    """A map of one area in metres: the WGS 84 tangent plane at ``(lat0, lon0)``.

    ``forward`` is :func:`local_offsets` from the centre; ``inverse`` is its exact inverse (the
    point of the ellipsoid straight below ``(x, y)`` on the plane).

    >>> proj = LocalProjection(40.0, -70.0)
    >>> x, y = proj.forward([40.0], [-70.0])
    >>> round(float(x[0]), 6), round(float(y[0]), 6)
    (0.0, 0.0)
    >>> lat, lon = proj.inverse([0.0], [1852.0])
    >>> round(float(lat[0]), 4)
    40.0167
    """

    lat0: float
    lon0: float

    @classmethod
    def around(cls, lat: npt.ArrayLike, lon: npt.ArrayLike) -> LocalProjection:
        """A projection centred on the mean position of the points given."""
        la = np.asarray(lat, dtype=np.float64)
        lo = np.radians(np.asarray(lon, dtype=np.float64))
        mean_lon = float(np.degrees(np.arctan2(np.sin(lo).mean(), np.cos(lo).mean())))
        return cls(float(la.mean()), mean_lon)

    def forward(self, lat: npt.ArrayLike, lon: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Degrees to ``(x east, y north)`` metres."""
        xy = local_offsets(lat, lon, self.lat0, self.lon0)
        return xy[..., 0].copy(), xy[..., 1].copy()

    def inverse(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``(x, y)`` metres back to ``(lat, lon)`` degrees (NaN beyond the horizon)."""
        xx, yy = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, float))
        east, north, up = _enu_basis(self.lat0, self.lon0)
        origin = ecef([self.lat0], [self.lon0])[0]
        q = origin + xx[..., None] * east + yy[..., None] * north  # on the plane
        # the ellipsoid point q + t * up nearest the plane: A t^2 + B t + C = 0, root near 0
        w = np.array([1.0 / WGS84_A_M**2, 1.0 / WGS84_A_M**2, 1.0 / _B_M**2])
        a = float(np.sum(w * up * up))
        b = 2.0 * np.sum(w * q * up, axis=-1)
        c = np.sum(w * q * q, axis=-1) - 1.0
        with np.errstate(invalid="ignore"):
            t = -2.0 * c / (b + np.sqrt(b * b - 4.0 * a * c))
        p = q + t[..., None] * up
        lon, lat, _h = _geocentric(True).transform(p[..., 0], p[..., 1], p[..., 2])
        return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)
