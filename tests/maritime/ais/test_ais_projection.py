from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import CRS, Geod, Transformer

from save_odd.maritime.ais.projection import LocalProjection, ecef, enu_offsets, local_offsets
from save_odd.maritime.colregs import project_latlon

GEOD = Geod(ellps="WGS84")
ORIGINS = st.tuples(
    st.floats(min_value=-80.0, max_value=80.0),
    st.floats(min_value=-180.0, max_value=180.0),
)
MOVES = st.lists(
    st.tuples(st.floats(min_value=0.0, max_value=360.0), st.floats(min_value=1.0, max_value=2e4)),
    min_size=1,
    max_size=20,
)


def _targets(
    lat0: float, lon0: float, moves: list[tuple[float, float]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    az, dist = (np.array(c, dtype=float) for c in zip(*moves, strict=True))
    lon, lat, _ = GEOD.fwd(np.full(len(az), lon0), np.full(len(az), lat0), az, dist)
    return np.asarray(lat), np.asarray(lon), az, dist


def _equirectangular(lat: np.ndarray, lon: np.ndarray, lat0: float, lon0: float) -> np.ndarray:
    """The routine colregs used before (mean sphere), kept here as the reference it replaced."""
    la, lo, la0, lo0 = (np.radians(v) for v in (lat, lon, lat0, lon0))
    dlon = (lo - lo0 + np.pi) % (2.0 * np.pi) - np.pi
    r = 6_371_008.8
    return np.stack([r * dlon * np.cos(0.5 * (la + la0)), r * (la - la0)], axis=-1)


@settings(deadline=None, max_examples=80)
@given(ORIGINS, MOVES)
def test_local_offsets_match_the_wgs84_geodesic_within_20_km(
    origin: tuple[float, float], moves: list[tuple[float, float]]
) -> None:
    lat0, lon0 = origin
    lat, lon, az, dist = _targets(lat0, lon0, moves)
    xy = local_offsets(lat, lon, lat0, lon0)
    assert xy.shape == (len(az), 2)
    got = np.hypot(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(got, dist, rtol=5e-6)
    bearing = np.degrees(np.arctan2(xy[:, 0], xy[:, 1]))
    assert np.all(np.abs((bearing - az + 180.0) % 360.0 - 180.0) < 1e-5)


@settings(deadline=None, max_examples=60)
@given(ORIGINS, MOVES)
def test_colregs_projection_is_the_same_routine_and_near_the_old_sphere(
    origin: tuple[float, float], moves: list[tuple[float, float]]
) -> None:
    lat0, lon0 = origin
    lat, lon, _, dist = _targets(lat0, lon0, moves)
    new = project_latlon(lat, lon, lat0, lon0)
    np.testing.assert_array_equal(new, local_offsets(lat, lon, lat0, lon0))
    old = _equirectangular(lat, lon, lat0, lon0)
    assert np.all(np.hypot(*(new - old).T) <= 0.01 * dist)  # the sphere was off by < 1 %


@settings(deadline=None, max_examples=40)
@given(ORIGINS, MOVES)
def test_local_projection_is_within_centimetres_of_the_old_azimuthal_map(
    origin: tuple[float, float], moves: list[tuple[float, float]]
) -> None:
    lat0, lon0 = origin
    lat, lon, _, _ = _targets(lat0, lon0, moves)
    aeqd = CRS.from_proj4(f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +datum=WGS84 +units=m")
    ref_x, ref_y = Transformer.from_crs("EPSG:4326", aeqd, always_xy=True).transform(lon, lat)
    x, y = LocalProjection(lat0, lon0).forward(lat, lon)
    assert np.all(np.hypot(x - ref_x, y - ref_y) < 0.1)


@settings(deadline=None, max_examples=60)
@given(
    ORIGINS,
    st.lists(
        st.tuples(
            st.floats(min_value=-3e4, max_value=3e4), st.floats(min_value=-3e4, max_value=3e4)
        ),
        min_size=1,
        max_size=20,
    ),
)
def test_local_projection_inverts_exactly(
    origin: tuple[float, float], xy: list[tuple[float, float]]
) -> None:
    proj = LocalProjection(*origin)
    x, y = (np.array(c) for c in zip(*xy, strict=True))
    lat, lon = proj.inverse(x, y)
    back_x, back_y = proj.forward(lat, lon)
    np.testing.assert_allclose(back_x, x, atol=1e-6)
    np.testing.assert_allclose(back_y, y, atol=1e-6)


def test_situations_offsets_are_the_same_routine() -> None:
    lat0, lon0 = np.array([10.0, -45.0, 60.0]), np.array([20.0, 179.99, -4.0])
    lat, lon = lat0 + 0.05, lon0 - 0.03
    d = ecef(lat, lon) - ecef(lat0, lon0)
    np.testing.assert_array_equal(enu_offsets(lat0, lon0, d), local_offsets(lat, lon, lat0, lon0))


def test_broadcasting_and_beyond_the_horizon() -> None:
    xy = local_offsets([[50.0, 50.1], [50.2, 50.3]], -4.0, 50.0, [-4.0, -3.9])
    assert xy.shape == (2, 2, 2) and xy[0, 0].tolist() == [0.0, 0.0]
    lat, _ = LocalProjection(0.0, 0.0).inverse([1e7], [0.0])  # farther than the horizon
    assert not np.isfinite(lat[0])
    assert abs(LocalProjection.around([10.0, 10.0], [179.5, -179.5]).lon0) == pytest.approx(180.0)
