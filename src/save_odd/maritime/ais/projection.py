"""Metres from degrees: Earth-centred coordinates, local east/north offsets, azimuthal maps."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["LocalProjection", "ecef", "enu_offsets"]

FloatArray = npt.NDArray[np.float64]


@lru_cache(maxsize=1)
def _geocentric() -> Any:
    from pyproj import Transformer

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


@dataclass(frozen=True)
class LocalProjection:
    """An azimuthal equidistant projection centred on one area (``pyproj``, WGS 84).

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

    def _transformer(self, inverse: bool) -> Any:
        return _aeqd(round(self.lat0, 9), round(self.lon0, 9), inverse)

    def forward(self, lat: npt.ArrayLike, lon: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Degrees to ``(x east, y north)`` metres."""
        x, y = self._transformer(False).transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)

    def inverse(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``(x, y)`` metres back to ``(lat, lon)`` degrees."""
        lon, lat = self._transformer(True).transform(np.asarray(x, float), np.asarray(y, float))
        return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)


@lru_cache(maxsize=64)
def _aeqd(lat0: float, lon0: float, inverse: bool) -> Any:
    from pyproj import CRS, Transformer

    local = CRS.from_proj4(f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +datum=WGS84 +units=m")
    if inverse:
        return Transformer.from_crs(local, "EPSG:4326", always_xy=True)
    return Transformer.from_crs("EPSG:4326", local, always_xy=True)
