"""Several classes in one run, per-class map priors, and the uncertainty of every asset
(ellipses that cover the truth at about the stated rate: measured, not assumed)."""
import json

import numpy as np
import processing
import pytest
from qgis.core import QgsFeature, QgsGeometry, QgsPointXY, QgsProcessingException, QgsVectorLayer

from conftest import SAMPLE
from helpers import layer_points_wgs84
from street_asset_geotagger.core.geodesy import LocalFrame
from street_asset_geotagger.core.metrics import match_one_to_one
from street_asset_geotagger.core.synthetic import SimulationOptions, simulate_detections
from street_asset_geotagger.core.triangulation import triangulate
from street_asset_geotagger.core.uncertainty import (CHI2_95_2D, UncertaintyOptions, mahalanobis2,
                                                     object_uncertainty)

FRAME = LocalFrame(lon0=-6.26, lat0=53.35)


def test_two_nearly_parallel_rays_give_a_long_ellipse_along_them():
    # cameras 1 m apart, both looking north at an object 20 m away: rays 3° apart
    px, py = np.array([0.5]), np.array([20.0])
    cams = np.array([[0.0, 0.0], [1.0, 0.0]])
    u = np.array([px[0], py[0]]) - cams
    r = np.hypot(*u.T)
    u = u / r[:, None]
    unc = object_uncertainty(px, py, cams[:, 0] + u[:, 0] * r, cams[:, 1] + u[:, 1] * r, u[:, 0], u[:, 1], r,
                             np.full(2, np.nan), np.zeros(2, int), [2],
                             UncertaintyOptions(bearing_sd_deg=0.5, camera_sd_m=0.1))
    assert unc.sd_major_m[0] > 8 * unc.sd_minor_m[0]
    assert min(unc.orientation_deg[0], 180 - unc.orientation_deg[0]) < 3  # along the rays (north)
    # the same two rays seen at right angles: round
    cams = np.array([[-20.0, 20.0], [0.5, 0.0]])
    u = np.array([px[0], py[0]]) - cams
    r = np.hypot(*u.T)
    u = u / r[:, None]
    unc = object_uncertainty(px, py, np.repeat(px, 2), np.repeat(py, 2), u[:, 0], u[:, 1], r, np.full(2, np.nan),
                             np.zeros(2, int), [2],
                             UncertaintyOptions(bearing_sd_deg=0.5, camera_sd_m=0.1))
    assert unc.sd_major_m[0] < 1.5 * unc.sd_minor_m[0]


def dublin():
    cams = json.loads((SAMPLE / "dublin_tl" / "panoramas_2015.geojson").read_text())["features"]
    lights = json.loads((SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson").read_text())["features"]
    return (np.array([f["geometry"]["coordinates"] for f in cams], float),
            np.array([f["geometry"]["coordinates"] for f in lights], float))


@pytest.mark.parametrize("gps_sd, bearing_sd, depth_sd", [(1.0, 1.0, 0.15), (0.5, 0.5, 0.3), (2.0, 2.0, 0.15)])
def test_ellipses_cover_the_true_positions_at_about_the_stated_rate(gps_sd, bearing_sd, depth_sd):
    cams, lights = dublin()
    sim = simulate_detections(cams[:, 0], cams[:, 1], lights[:, 0], lights[:, 1], SimulationOptions(
        gps_sd_m=gps_sd, bearing_sd_deg=bearing_sd, depth_sd_fraction=depth_sd, seed=1))
    res = triangulate(sim.lon, sim.lat, sim.bearing, sim.depth, sim.camera, uncertainty=UncertaintyOptions(
        bearing_sd_deg=bearing_sd, camera_sd_m=gps_sd, depth_sd_fraction=depth_sd))
    tx, ty = res.frame.to_local(lights[:, 0], lights[:, 1])
    pred, truth = match_one_to_one(np.column_stack([res.objects.x, res.objects.y]), np.column_stack([tx, ty]),
                                   6.0)[:2]
    m2 = mahalanobis2(res.uncertainty.cov[pred], tx[truth] - res.objects.x[pred], ty[truth] - res.objects.y[pred])
    coverage = float(np.mean(m2 <= CHI2_95_2D))
    print(f"\nGPS {gps_sd} m, bearing {bearing_sd}°, depth {depth_sd:.0%}: 95 % ellipses cover "
          f"{coverage:.1%} of {len(pred)} matched lights; median sd_major "
          f"{np.median(res.uncertainty.sd_major_m[pred]):.2f} m")
    assert len(pred) > 150 and 0.88 <= coverage <= 0.995
    # the confidence ranks matched assets above the unmatched fragments
    unmatched = np.setdiff1d(np.arange(len(res.objects)), pred)
    conf = res.uncertainty.confidence
    assert np.all((conf >= 0) & (conf <= 1)) and conf[pred].mean() > conf[unmatched].mean()


def detections_layer(rows):
    layer = QgsVectorLayer("Point?crs=EPSG:4326&field=bearing:double&field=depth:double&field=camera_id:string"
                           "&field=class:string", "detections", "memory")
    feats = []
    for lon, lat, bearing, depth, cam, cls in rows:
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(float(lon), float(lat))))
        f.setAttributes([float(bearing), float(depth), cam, cls])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


@pytest.fixture(scope="module")
def two_classes():
    """A pole and a sign standing 1 m apart, seen by cameras along a street 6 m away."""
    objects = {"pole": (0.0, 0.0), "traffic_sign": (1.0, 0.0)}
    cx = np.arange(-20.0, 21.0, 5.0)
    cam_lon, cam_lat = FRAME.to_lonlat(cx, np.full(len(cx), -6.0))
    rows = []
    for k, (cls, (ox, oy)) in enumerate(objects.items()):
        olon, olat = FRAME.to_lonlat(np.array([ox]), np.array([oy]))
        sim = simulate_detections(cam_lon, cam_lat, olon, olat, SimulationOptions(
            bearing_sd_deg=0.3, depth_sd_fraction=0.1, miss_rate=0.0, false_per_camera=0.0, seed=k))
        rows += [(a, b, c, d, f"cam{e}", cls) for a, b, c, d, e in
                 zip(sim.lon, sim.lat, sim.bearing, sim.depth, sim.camera)]
    return objects, rows


def assets_by_class(layer):
    lon, lat, attrs = layer_points_wgs84(layer)
    x, y = FRAME.to_local(lon, lat)
    return x, y, attrs


def test_two_classes_one_metre_apart_stay_separate(two_classes, context):
    objects, rows = two_classes
    res = processing.run("geotagger:triangulate", {
        "INPUT": detections_layer(rows), "NODES": "memory:", "ASSETS": "memory:", "SITES": "memory:",
        "ELLIPSES": "memory:", "BEARING_SD": 0.3, "CAMERA_SD": 0.05, "DEPTH_SD": 0.1}, context=context)
    x, y, attrs = assets_by_class(res["ASSETS"])
    assert sorted(a["class"] for a in attrs) == ["pole", "traffic_sign"]
    for k, a in enumerate(attrs):
        ox, oy = objects[a["class"]]
        assert np.hypot(x[k] - ox, y[k] - oy) < 0.4
        assert 0 < a["sd_minor_m"] <= a["sd_major_m"] < 1.0 and 0 <= a["orientation_deg"] < 180
        assert 0 < a["confidence"] <= 1
    ids = sorted(a["asset_id"] for a in attrs)
    assert ids == [1, 2]  # ids run on across classes
    sites = list(res["SITES"].getFeatures())
    assert {s["class"] for s in sites} == {"pole", "traffic_sign"}
    assert all(s["range_m"] > 0 and 0 <= s["bearing"] < 360 for s in sites)
    ellipses = list(res["ELLIPSES"].getFeatures())
    assert len(ellipses) == 2 and all(e["probability"] == pytest.approx(0.95) for e in ellipses)
    for e in ellipses:
        a = next(a for a in attrs if a["asset_id"] == e["asset_id"])
        assert e["class"] == a["class"] and e.geometry().area() > 0

    # rays of different classes never intersect: no node pairs a pole ray with a sign ray (METHOD paper: its
    # nodes are every admissible intersection)
    layer = detections_layer(rows)
    class_of = {f.id(): f["class"] for f in layer.getFeatures()}
    res = processing.run("geotagger:triangulate", {"INPUT": layer, "NODES": "memory:", "ASSETS": "memory:",
                                                   "METHOD": 1}, context=context)
    nodes = list(res["NODES"].getFeatures())
    assert nodes and all(class_of[n["ray_a"]] == class_of[n["ray_b"]] for n in nodes)
    # as one class they do, and the MRF has to sort them out itself
    single = detections_layer([r[:5] + ("one",) for r in rows])
    res = processing.run("geotagger:triangulate", {"INPUT": single, "NODES": "memory:", "ASSETS": "memory:",
                                                   "METHOD": 1}, context=context)
    mixed = [n for n in res["NODES"].getFeatures() if class_of[n["ray_a"]] != class_of[n["ray_b"]]]
    assert len(mixed) > 0


def prior_layer(points):
    layer = QgsVectorLayer("Point?crs=EPSG:4326&field=kind:string&field=sigma_m:double", "prior", "memory")
    feats = []
    for x, y, kind in points:
        lon, lat = FRAME.to_lonlat(np.array([x]), np.array([y]))
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(float(lon[0]), float(lat[0]))))
        f.setAttributes([kind, 2.0])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


def test_the_map_prior_can_differ_per_class(two_classes, context):
    objects, rows = two_classes
    # a road line through both objects, a building far away
    prior = prior_layer([(x, 0.4, "road") for x in np.arange(-10, 11, 1.0)] + [(50.0, 50.0, "building")])
    tri = processing.run("geotagger:triangulate", {
        "INPUT": detections_layer(rows), "NODES": "memory:", "ASSETS": "memory:", "SITES": "memory:"},
        context=context)
    res = processing.run("geotagger:refineassets", {
        "SITES": tri["SITES"], "PRIOR": prior, "CLASS_PRIOR": ["pole", "building"], "ASSETS": "memory:",
        "ELLIPSES": "memory:"}, context=context)
    _, _, attrs = assets_by_class(res["ASSETS"])
    by = {a["class"]: a for a in attrs}
    assert by["pole"]["weight_sum"] == pytest.approx(by["pole"]["n_sites"], rel=1e-6)  # no road acts on poles
    assert by["pole"]["shift_m"] == pytest.approx(0.0, abs=1e-9)
    assert by["traffic_sign"]["weight_sum"] < by["traffic_sign"]["n_sites"]  # the road does act on signs
    assert all(a["sd_major_m"] > 0 for a in attrs) and res["ELLIPSES"].featureCount() == 2
    with pytest.raises(QgsProcessingException, match="footway"):
        processing.run("geotagger:refineassets", {
            "SITES": tri["SITES"], "PRIOR": prior, "CLASS_PRIOR": ["pole", "footway"], "ASSETS": "memory:"},
            context=context)
    with pytest.raises(QgsProcessingException, match="at least one node kind"):
        processing.run("geotagger:triangulate", {
            "INPUT": detections_layer(rows), "PRIOR": prior, "CLASS_PRIOR": ["pole", ""], "NODES": "memory:",
            "ASSETS": "memory:"}, context=context)
    # in one step, with the prior given to triangulate: the same per-class behaviour
    res = processing.run("geotagger:triangulate", {
        "INPUT": detections_layer(rows), "PRIOR": prior, "CLASS_PRIOR": ["pole", "building", "traffic_sign",
                                                                         "road building"],
        "NODES": "memory:", "ASSETS": "memory:"}, context=context)
    by = {a["class"]: a for a in assets_by_class(res["ASSETS"])[2]}
    assert by["pole"]["shift_m"] == pytest.approx(0.0, abs=1e-9) and by["traffic_sign"]["weight_sum"] < \
        by["traffic_sign"]["n_sites"]
