"""The local metric frame and the distances of core.geodesy, checked against pyproj's
geodesic (Geod.fwd / Geod.inv through geodesy.destination / ellipsoidal_distance) and
textbook values."""
import itertools

import numpy as np
import pytest

from street_asset_geotagger.core import geodesy
from street_asset_geotagger.core.geodesy import LocalFrame
from street_asset_geotagger.testing.reference import haversine_distance

CENTRES = [(-6.26, 53.35), (13.4, 52.5), (151.2, -33.9), (15.6, 78.2), (179.9995, 10.0)]


def _ring(lon, lat, radius_m, n=8, start=10.0):
    """n points at radius_m around (lon, lat), as (lon, lat) arrays."""
    bearings = start + np.arange(n) * 360.0 / n
    return geodesy.destination(np.full(n, lon), np.full(n, lat), bearings, np.full(n, radius_m))


@pytest.mark.parametrize("lon0, lat0", CENTRES)
def test_round_trip_lonlat_local_lonlat(lon0, lat0):
    frame = LocalFrame(lon0, lat0)
    lon, lat = [], []
    for r in (0.0, 3.0, 150.0, 2500.0):
        a, b = _ring(lon0, lat0, r, n=7)
        lon.append(a)
        lat.append(b)
    lon, lat = np.concatenate(lon), np.concatenate(lat)
    x, y = frame.to_local(lon, lat)
    lon2, lat2 = frame.to_lonlat(x, y)
    dlon = (lon2 - lon + 180.0) % 360.0 - 180.0  # same meridian written ±180
    assert np.max(np.abs(dlon)) < 1e-9
    assert np.max(np.abs(lat2 - lat)) < 1e-9


@pytest.mark.parametrize("lon0, lat0", CENTRES)
def test_centre_maps_to_origin(lon0, lat0):
    x, y = LocalFrame(lon0, lat0).to_local(lon0, lat0)
    assert abs(float(x)) < 1e-6 and abs(float(y)) < 1e-6


@pytest.mark.parametrize("lon0, lat0", CENTRES)
@pytest.mark.parametrize("bearing, expected", [(0.0, (0.0, 100.0)), (90.0, (100.0, 0.0)),
                                               (180.0, (0.0, -100.0)), (270.0, (-100.0, 0.0))])
def test_hundred_metres_from_centre(lon0, lat0, bearing, expected):
    frame = LocalFrame(lon0, lat0)
    lon, lat = geodesy.destination(lon0, lat0, bearing, 100.0)
    x, y = frame.to_local(lon, lat)
    assert float(x) == pytest.approx(expected[0], abs=0.01)
    assert float(y) == pytest.approx(expected[1], abs=0.01)


@pytest.mark.parametrize("lon0, lat0", CENTRES)
def test_bearing_to_direction_at_centre(lon0, lat0):
    frame = LocalFrame(lon0, lat0)
    bearings = np.array([0.0, 90.0, 180.0, 270.0])
    dx, dy = frame.bearing_to_direction(bearings, np.full(4, lon0), np.full(4, lat0))
    np.testing.assert_allclose(dx, [0.0, 1.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(dy, [1.0, 0.0, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(np.hypot(dx, dy), 1.0, atol=1e-12)


@pytest.mark.parametrize("lon0, lat0", [(13.4, 52.5), (10.0, 60.0), (15.6, 78.2), (179.99, 45.0)])
def test_ray_of_25_m_reaches_geodesic_destination_3_km_east(lon0, lat0):
    """3 km east of the centre grid north has turned from true north (by ~1e-3 rad at
    lat 60, 2.5 cm over 25 m): the direction must include that rotation."""
    frame = LocalFrame(lon0, lat0)
    lon, lat = geodesy.destination(lon0, lat0, 90.0, 3000.0)
    lon, lat = float(lon), float(lat)
    bearings = np.arange(0.0, 360.0, 22.5)
    n = len(bearings)
    px, py = frame.to_local(lon, lat)
    dx, dy = frame.bearing_to_direction(bearings, np.full(n, lon), np.full(n, lat))
    tlon, tlat = geodesy.destination(np.full(n, lon), np.full(n, lat), bearings, np.full(n, 25.0))
    tx, ty = frame.to_local(tlon, tlat)
    miss = np.hypot(px + 25.0 * dx - tx, py + 25.0 * dy - ty)
    assert miss.max() < 0.01


def test_meridian_convergence_is_measured():
    """The north angle 3 km east of the centre is the meridian convergence, ≈ Δlon · sin(lat)."""
    lon0, lat0 = 10.0, 60.0
    frame = LocalFrame(lon0, lat0)
    lon, lat = geodesy.destination(lon0, lat0, 90.0, 3000.0)
    angle = float(frame.north_angle(lon, lat))
    expected = np.radians(float(lon) - lon0) * np.sin(np.radians(lat0))
    # true north at a point east of the centre leans towards the centre's meridian, i.e.
    # towards −x: counter-clockwise from +y, a positive angle.
    assert angle == pytest.approx(expected, rel=0.02)
    assert angle > 5e-4


def test_spherical_centre_across_antimeridian():
    lon, lat = geodesy.spherical_centre([179.999, -179.999], [0.0, 0.0])
    assert abs(abs(lon) - 180.0) < 1e-6
    assert abs(lat) < 1e-9


def test_spherical_centre_plain_case_and_empty():
    lon, lat = geodesy.spherical_centre([10.0, 10.002], [50.0, 50.0])
    assert lon == pytest.approx(10.001, abs=1e-9)
    assert lat == pytest.approx(50.0, abs=1e-6)
    with pytest.raises(ValueError):
        geodesy.spherical_centre([], [])


def test_frame_around_antimeridian_keeps_neighbours_close():
    frame = LocalFrame.around([179.999, -179.999], [0.0, 0.0])
    x, y = frame.to_local([179.999, -179.999], [0.0, 0.0])
    # 0.002° of longitude on the equator: 2 × 111.319 m / 1000 ≈ 222.6 m, not ~40 000 km
    assert float(x[1] - x[0]) == pytest.approx(222.639, abs=0.01)
    assert np.max(np.abs(y)) < 1e-3


def test_ellipsoidal_distance_textbook_values():
    # one degree of latitude at the equator and at the pole, one degree of longitude at
    # the equator (WGS84)
    assert float(geodesy.ellipsoidal_distance(0.0, 0.0, 0.0, 1.0)) == pytest.approx(110574.4, abs=1.0)
    assert float(geodesy.ellipsoidal_distance(0.0, 89.0, 0.0, 90.0)) == pytest.approx(111693.9, abs=1.0)
    assert float(geodesy.ellipsoidal_distance(0.0, 0.0, 1.0, 0.0)) == pytest.approx(111319.5, abs=1.0)
    # haversine on the mean radius: R·π/180
    assert float(haversine_distance(0.0, 0.0, 1.0, 0.0)) == pytest.approx(
        6371008.8 * np.pi / 180.0, rel=1e-12)


def test_ellipsoidal_distance_vs_haversine_within_half_percent():
    """Away from north-south lines near the equator, where the meridian's radius of
    curvature a(1 − e²) = 6335 km is 0.56 % below the mean radius (checked below)."""
    lon1 = np.array([-6.26, 13.4, 151.2, 15.6, 179.999, -74.0, 100.0, 30.0])
    lat1 = np.array([53.35, 52.5, -33.9, 78.2, 10.0, 40.7, 1.0, -60.0])
    lon2 = lon1 + np.array([0.01, 0.3, -0.02, 1.0, 0.002, 5.0, 0.2, 0.5])
    lat2 = lat1 + np.array([0.01, -0.1, 0.03, 0.05, 0.0, 2.0, 0.0, 0.5])
    lon2 = (lon2 + 180.0) % 360.0 - 180.0
    ell = geodesy.ellipsoidal_distance(lon1, lat1, lon2, lat2)
    hav = haversine_distance(lon1, lat1, lon2, lat2)
    assert np.all(ell > 100.0)
    np.testing.assert_allclose(hav, ell, rtol=5e-3)
    # the ellipsoid really is used: a short meridian arc on the equator
    ratio = haversine_distance(0.0, 0.0, 0.0, 0.01) / geodesy.ellipsoidal_distance(0.0, 0.0, 0.0, 0.01)
    assert float(ratio) == pytest.approx(6371008.8 / (6378137.0 * (1 - 0.00669438)), rel=1e-4)


def test_destination_then_distance_round_trip():
    lon, lat = geodesy.destination(13.4, 52.5, 37.0, 1234.5)
    assert float(geodesy.ellipsoidal_distance(13.4, 52.5, lon, lat)) == pytest.approx(1234.5, abs=1e-6)


@pytest.mark.parametrize("lon0, lat0", [(15.6, 78.0), (-179.9995, 78.0), (179.9999, -20.0), (-179.99, 0.0)])
def test_local_distances_match_ellipsoid_2_km_apart(lon0, lat0):
    """Pairs 2 km apart, around the data, high latitude and across the antimeridian."""
    pairs = []
    for bearing in (0.0, 35.0, 90.0, 140.0):
        a = geodesy.destination(lon0, lat0, bearing + 180.0, 1000.0)
        b = geodesy.destination(float(a[0]), float(a[1]), bearing, 2000.0)
        pairs.append((a, b))
    # and two points off the centre, not on a line through it
    c = geodesy.destination(lon0, lat0, 300.0, 800.0)
    d = geodesy.destination(float(c[0]), float(c[1]), 60.0, 2000.0)
    pairs.append((c, d))
    lon = np.array([float(v) for p in pairs for v in (p[0][0], p[1][0])])
    lat = np.array([float(v) for p in pairs for v in (p[0][1], p[1][1])])
    frame = LocalFrame.around(lon, lat)
    x, y = frame.to_local(lon, lat)
    local = np.hypot(x[1::2] - x[0::2], y[1::2] - y[0::2])
    ell = geodesy.ellipsoidal_distance(lon[0::2], lat[0::2], lon[1::2], lat[1::2])
    np.testing.assert_allclose(ell, 2000.0, atol=1e-6)
    assert np.max(np.abs(local - ell)) < 0.01
    # every pair of points, not just the built ones
    for i, j in itertools.combinations(range(len(lon)), 2):
        e = float(geodesy.ellipsoidal_distance(lon[i], lat[i], lon[j], lat[j]))
        assert np.hypot(x[i] - x[j], y[i] - y[j]) == pytest.approx(e, abs=0.01)


@pytest.mark.parametrize("bearing, distance", [(60.0, 3000.0), (225.0, 2500.0), (0.0, 4000.0)])
def test_north_angle_is_the_projections_meridian_convergence(bearing, distance):
    # pyproj's own factors of the frame's projection give the convergence independently; it
    # agrees to 1e-6° (a 1° step instead of the module's 1e-5° would miss by 1e-4°)
    from pyproj import Proj

    frame = LocalFrame(-6.26, 53.35)
    lon, lat = geodesy.destination(frame.lon0, frame.lat0, bearing, distance)
    expected = Proj(frame.crs).get_factors(float(lon), float(lat)).meridian_convergence
    assert np.degrees(float(frame.north_angle(lon, lat))) == pytest.approx(expected, abs=1e-6)


def test_north_angle_next_to_the_pole():
    # 1 m from the pole a step north would leave the globe: the module steps south there
    frame = LocalFrame(10.0, 89.99)
    from pyproj import Proj

    expected = Proj(frame.crs).get_factors(40.0, 89.999995).meridian_convergence
    angle = np.degrees(float(frame.north_angle(40.0, 89.999995)))
    assert np.isfinite(angle) and angle == pytest.approx(expected, abs=1e-4)
    assert abs(expected) > 1.0  # 30° of longitude from the centre's meridian: a large convergence


def test_a_frame_cannot_be_moved_once_made():
    # its transformers are cached: changing its centre afterwards must be impossible
    import dataclasses

    frame = LocalFrame(-6.26, 53.35)
    frame.to_local(-6.26, 53.35)
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.lon0 = 0.0
    assert hash(frame) == hash(LocalFrame(-6.26, 53.35))


def test_haversine_of_antipodes_is_half_the_circumference():
    # the tests' reference distance (testing.reference): floating point can put the haversine a
    # hair above 1 for antipodes: still π·R, not NaN
    lon1, lat1 = np.array([10.0, 33.3, 0.1, 45.0, 1.0]), np.array([20.0, -41.1, 0.2, 45.0, 1.0])
    d = haversine_distance(lon1, lat1, lon1 - 180.0, -lat1)
    np.testing.assert_allclose(d, np.pi * 6371008.8, rtol=1e-7)
