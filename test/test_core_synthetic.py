"""Simulated detections of core.synthetic, checked with the geodesic of core.geodesy."""
import numpy as np
import pytest

from street_asset_geotagger.core import geodesy, synthetic
from street_asset_geotagger.core.geodesy import LocalFrame
from street_asset_geotagger.core.synthetic import SimulationOptions

LON0, LAT0 = 10.0, 60.0


def _random_scene(seed=0, n_cameras=60, n_objects=25, size=120.0, lon0=LON0, lat0=LAT0):
    rng = np.random.default_rng(seed)
    frame = LocalFrame(lon0, lat0)
    clon, clat = frame.to_lonlat(*rng.uniform(-size / 2, size / 2, (2, n_cameras)))
    olon, olat = frame.to_lonlat(*rng.uniform(-size / 2, size / 2, (2, n_objects)))
    return clon, clat, olon, olat


def _sim(scene, **kwargs):
    return synthetic.simulate_detections(*scene, SimulationOptions(**kwargs))


def _fields(det):
    return (det.camera, det.lon, det.lat, det.bearing, det.depth, det.object, det.true_distance_m)


def test_same_seed_same_detections_other_seed_differs():
    scene = _random_scene()
    a = _sim(scene, seed=7, gps_sd_m=1.0)
    b = _sim(scene, seed=7, gps_sd_m=1.0)
    assert len(a) > 50
    for u, v in zip(_fields(a), _fields(b)):
        np.testing.assert_array_equal(u, v)
    c = _sim(scene, seed=8, gps_sd_m=1.0)
    assert len(a) != len(c) or not np.array_equal(a.bearing, c.bearing)


def test_default_options_are_used_when_none():
    scene = _random_scene()
    a = synthetic.simulate_detections(*scene)
    b = _sim(scene)
    np.testing.assert_array_equal(a.bearing, b.bearing)


def test_miss_rate_one_gives_no_true_detections():
    scene = _random_scene()
    det = _sim(scene, miss_rate=1.0, false_per_camera=0.5)
    assert len(det) > 0 and np.all(det.object == -1)
    det = _sim(scene, miss_rate=1.0, false_per_camera=0.0)
    assert len(det) == 0


def test_miss_rate_zero_sees_every_object_in_range():
    clon, clat, olon, olat = scene = _random_scene(1)
    opts = SimulationOptions(miss_rate=0.0, false_per_camera=0.0)
    det = synthetic.simulate_detections(*scene, opts)
    ci, oi = np.meshgrid(np.arange(len(clon)), np.arange(len(olon)), indexing="ij")
    d = geodesy.ellipsoidal_distance(clon[ci], clat[ci], olon[oi], olat[oi])
    expected = {(c, o) for c, o in zip(ci.ravel(), oi.ravel())
                if opts.min_range_m <= d[c, o] <= opts.max_range_m}
    assert set(zip(det.camera.tolist(), det.object.tolist())) == expected
    assert len(expected) == len(det)


def test_false_detection_rate():
    scene = _random_scene(2, n_cameras=400)
    det = _sim(scene, miss_rate=1.0, false_per_camera=2.0)
    # Poisson(2) per camera over 400 cameras: 800 ± 28
    assert 700 < len(det) < 900


def test_gps_noise_sd_measured():
    """One object 10 m north of each of 2000 cameras 100 m apart: the reported camera
    positions scatter with the given sd, per axis."""
    sd = 2.0
    frame = LocalFrame(LON0, LAT0)
    gx, gy = np.meshgrid(np.arange(40) * 100.0 - 2000.0, np.arange(50) * 100.0 - 2500.0)
    gx, gy = gx.ravel(), gy.ravel()
    clon, clat = frame.to_lonlat(gx, gy)
    olon, olat = frame.to_lonlat(gx, gy + 10.0)
    det = synthetic.simulate_detections(clon, clat, olon, olat, SimulationOptions(
        gps_sd_m=sd, miss_rate=0.0, false_per_camera=0.0, seed=3))
    assert len(det) == len(gx)
    assert np.array_equal(det.camera, det.object)  # camera i sees object i only
    rx, ry = frame.to_local(det.lon, det.lat)
    ex, ey = rx - gx[det.camera], ry - gy[det.camera]
    for e in (ex, ey):
        assert abs(np.std(e) - sd) < 0.2 * sd
        assert abs(np.mean(e)) < 0.2
    # and none at all by default
    det0 = synthetic.simulate_detections(clon, clat, olon, olat, SimulationOptions(
        miss_rate=0.0, false_per_camera=0.0))
    d0 = geodesy.ellipsoidal_distance(det0.lon, det0.lat, clon[det0.camera], clat[det0.camera])
    assert d0.max() < 1e-6


def test_gps_error_shared_by_a_cameras_detections():
    scene = _random_scene(4)
    det = _sim(scene, gps_sd_m=3.0, false_per_camera=1.0)
    for c in np.unique(det.camera):
        sel = det.camera == c
        assert np.unique(det.lon[sel]).size == 1 and np.unique(det.lat[sel]).size == 1


@pytest.mark.parametrize("scale", [1.0, 0.37, 3.5])
def test_depth_scale_applied(scale):
    scene = _random_scene(5)
    det = _sim(scene, depth_scale=scale, depth_sd_fraction=0.0)
    assert len(det) > 20
    np.testing.assert_allclose(det.depth, det.true_distance_m * scale, rtol=1e-12)
    noisy = _sim(scene, depth_scale=scale, depth_sd_fraction=0.15, seed=1)
    ratio = np.log(noisy.depth / (noisy.true_distance_m * scale))
    assert abs(np.std(ratio) - 0.15) < 0.05 and abs(np.mean(ratio)) < 0.05


def test_true_distances_and_bearings_are_geodesic():
    """Without noise, following the bearing for the true distance from the camera reaches
    the object. Two groups 6 km apart at lat 60: each 3 km from the simulation's frame
    centre, where grid north is 8e-4 rad off true north (2 cm over 25 m)."""
    west = _random_scene(6, lon0=LON0 - 0.054, lat0=LAT0)
    east = _random_scene(16, lon0=LON0 + 0.054, lat0=LAT0)
    clon, clat, olon, olat = scene = tuple(np.concatenate([a, b]) for a, b in zip(west, east))
    assert float(geodesy.ellipsoidal_distance(LON0 - 0.054, LAT0, LON0 + 0.054, LAT0)) > 6000
    det = _sim(scene, bearing_sd_deg=0.0, false_per_camera=0.0)
    true = det.object >= 0
    assert true.all() and len(det) > 20
    d = geodesy.ellipsoidal_distance(clon[det.camera], clat[det.camera], olon[det.object], olat[det.object])
    np.testing.assert_allclose(det.true_distance_m, d, atol=0.005)
    lon, lat = geodesy.destination(det.lon, det.lat, det.bearing, det.true_distance_m)
    miss = geodesy.ellipsoidal_distance(lon, lat, olon[det.object], olat[det.object])
    assert miss.max() < 0.01


@pytest.mark.parametrize("lon0, lat0", [(LON0, LAT0), (179.9999, 5.0)])
def test_bearings_in_range(lon0, lat0):
    scene = _random_scene(7, lon0=lon0, lat0=lat0)
    det = _sim(scene, bearing_sd_deg=20.0, false_per_camera=1.0)
    assert len(det) > 50
    assert np.all(det.bearing >= 0.0) and np.all(det.bearing < 360.0)
    # objects due north and due south of a camera: bearings close to 0/360 both ways
    frame = LocalFrame(lon0, lat0)
    clon, clat = frame.to_lonlat(np.zeros(200), np.arange(200) * 100.0)
    olon, olat = frame.to_lonlat(np.zeros(200), np.arange(200) * 100.0 + 10.0)
    det = synthetic.simulate_detections(clon, clat, olon, olat, SimulationOptions(
        bearing_sd_deg=1.0, miss_rate=0.0, false_per_camera=0.0))
    assert np.all(det.bearing >= 0.0) and np.all(det.bearing < 360.0)
    assert det.bearing.min() < 5.0 and det.bearing.max() > 355.0


@pytest.mark.parametrize("kwargs", [dict(), dict(min_range_m=5.0, max_range_m=15.0)])
def test_detections_only_within_range(kwargs):
    clon, clat, olon, olat = scene = _random_scene(8)
    opts = SimulationOptions(false_per_camera=0.5, **kwargs)
    det = synthetic.simulate_detections(*scene, opts)
    assert len(det) > 20
    assert np.all(det.true_distance_m >= opts.min_range_m)
    assert np.all(det.true_distance_m <= opts.max_range_m)
    true = det.object >= 0
    assert true.any() and (~true).any()
    d = geodesy.ellipsoidal_distance(clon[det.camera[true]], clat[det.camera[true]],
                                     olon[det.object[true]], olat[det.object[true]])
    assert d.min() >= opts.min_range_m - 1e-3 and d.max() <= opts.max_range_m + 1e-3


def test_no_objects_and_no_cameras():
    clon, clat, _, _ = _random_scene(9)
    det = synthetic.simulate_detections(clon, clat, [], [], SimulationOptions(false_per_camera=0.0))
    assert len(det) == 0
    with pytest.raises(ValueError):
        synthetic.simulate_detections([], [], [LON0], [LAT0])


@pytest.mark.parametrize("kwargs", [
    dict(min_range_m=10.0, max_range_m=10.0),
    dict(min_range_m=20.0, max_range_m=10.0),
    dict(min_range_m=-1.0),
    dict(miss_rate=-0.1),
    dict(miss_rate=1.1),
    dict(bearing_sd_deg=-1.0),
    dict(depth_sd_fraction=-0.1),
    dict(gps_sd_m=-0.5),
    dict(false_per_camera=-1.0),
    dict(depth_scale=0.0),
    dict(depth_scale=-2.0),
])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        SimulationOptions(**kwargs).validate()
    with pytest.raises(ValueError):
        synthetic.simulate_detections([LON0], [LAT0], [LON0], [LAT0], SimulationOptions(**kwargs))
