"""Every input in a projected CRS (issue 11): the chain simulatedetections → triangulate
(sites, ellipses) → mapprior → refineassets → evaluate run once on EPSG:4326 layers and once
on the same layers in Irish Transverse Mercator (EPSG:2157) and UTM 29N (EPSG:32629), mixed.
Every output must be in its documented CRS and equal the EPSG:4326 run's.

Tolerance: every algorithm computes in a local metric frame built from WGS84 lon/lat, so the
runs differ only by a CRS round trip (~1e-9 m) of their inputs: 1 mm (a millionth of the
scene, 1/500 of the 0.5 m GPS noise) bounds float noise, while any CRS mistake (a projected
coordinate read as degrees, metres of a map projection taken as true metres: ITM's scale is
0.999985 and UTM 29N's 1.000008 here (pyproj's factors), 1–2 mm over 120 m, a forgotten grid
convergence of 1.4° (ITM) or 2.2° (UTM), decimetres over the scene) is above it. The correctcameras run in
EPSG:2157 is in test_paths_correctcameras.py."""
import numpy as np
import processing
import pytest
from qgis.core import QgsFeature, QgsGeometry, QgsPointXY, QgsProcessingContext, QgsVectorLayer

from helpers import FRAME, layer_points_wgs84, point_layer
from street_asset_geotagger.core.geodesy import ellipsoidal_distance

SAME_M = 1e-3
CAMERAS_XY = [(x, 0.0) for x in np.arange(0.0, 120.0, 4.0)]
#: poles 3.5 m either side of the street, within the road kernels' reach (4 σ = 8 m), some 1.5 m off a wall
OBJECTS_XY = [(x, 3.5 if k % 2 else -3.5) for k, x in enumerate(np.arange(3.0, 120.0, 11.0))]


def run(algorithm, params):
    return processing.run(algorithm, params, context=CONTEXT)


CONTEXT = None


@pytest.fixture(scope="module", autouse=True)
def context(qgis_plugin):
    global CONTEXT
    CONTEXT = QgsProcessingContext()
    yield CONTEXT


def reproject(layer, crs):
    return run("native:reprojectlayer", {"INPUT": layer, "TARGET_CRS": crs, "OUTPUT": "memory:"})["OUTPUT"]


def lines_layer(kind, features):
    """Lines or polygons in EPSG:4326 from local (x, y) vertex lists, with one text field."""
    field = "highway" if kind == "LineString" else "building"
    layer = QgsVectorLayer(f"{kind}?crs=EPSG:4326&field={field}:string", kind, "memory")
    feats = []
    for coords, value in features:
        lon, lat = FRAME.to_lonlat(np.array([c[0] for c in coords]), np.array([c[1] for c in coords]))
        pts = [QgsPointXY(float(a), float(b)) for a, b in zip(lon, lat)]
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPolylineXY(pts) if kind == "LineString" else QgsGeometry.fromPolygonXY([pts]))
        f.setAttributes([value])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


def xy_layer(xy, name):
    lon, lat = FRAME.to_lonlat(np.array([p[0] for p in xy]), np.array([p[1] for p in xy]))
    return point_layer("EPSG:4326", [("name", str)], [(a, b, f"{name}{k}") for k, (a, b) in enumerate(zip(lon, lat))])


@pytest.fixture(scope="module")
def inputs_4326(context):
    cameras, objects = xy_layer(CAMERAS_XY, "c"), xy_layer(OBJECTS_XY, "o")
    detections = run("geotagger:simulatedetections", {
        "OBJECTS": objects, "CAMERAS": cameras, "GPS_SD": 0.5, "BEARING_SD": 1.0, "SEED": 2,
        "OUTPUT": "memory:"})["OUTPUT"]
    roads = lines_layer("LineString", [([(-20.0, 0.0), (141.0, 0.0)], "residential")])
    buildings = lines_layer("Polygon", [([(10.0, 5.0), (40.5, 5.0), (40.5, 15.5), (10.0, 15.5), (10.0, 5.0)],
                                         "yes")])
    return {"detections": detections, "truth": objects, "roads": roads, "buildings": buildings}


def chain(layers):
    """triangulate → mapprior → refineassets → evaluate on the given layers."""
    tri = run("geotagger:triangulate", {"INPUT": layers["detections"], "NODES": "memory:", "SITES": "memory:",
                                        "ASSETS": "memory:", "ELLIPSES": "memory:"})
    prior = run("geotagger:mapprior", {"ROADS": layers["roads"], "BUILDINGS": layers["buildings"],
                                       "PRIOR": "memory:"})
    ref = run("geotagger:refineassets", {"SITES": tri["SITES"], "PRIOR": prior["PRIOR"], "ASSETS": "memory:",
                                         "ELLIPSES": "memory:"})
    ev = run("geotagger:evaluate", {"PREDICTED": ref["ASSETS"], "GROUND_TRUTH": layers["truth"],
                                    "METRICS": "memory:", "MATCHES": "memory:"})
    return {"tri": tri, "prior": prior, "ref": ref, "ev": ev}


@pytest.fixture(scope="module")
def reference(inputs_4326):
    return chain(inputs_4326)


#: detections in ITM, truth and buildings in UTM 29N, roads in ITM: every input projected, two CRSs mixed
PROJECTED = {"detections": "EPSG:2157", "truth": "EPSG:32629", "roads": "EPSG:2157", "buildings": "EPSG:32629"}


@pytest.fixture(scope="module")
def projected(inputs_4326):
    layers = {name: reproject(layer, PROJECTED[name]) for name, layer in inputs_4326.items()}
    assert all(layers[n].crs().authid() == PROJECTED[n] for n in layers)
    return chain(layers)


def same_points(a, b, key=None):
    """Largest distance (m) between the features of two point layers, in order; counts equal."""
    lon1, lat1, at1 = layer_points_wgs84(a)
    lon2, lat2, at2 = layer_points_wgs84(b)
    assert len(lon1) == len(lon2)
    if key:
        assert [x[key] for x in at1] == [x[key] for x in at2]
    return float(ellipsoidal_distance(lon1, lat1, lon2, lat2).max()) if len(lon1) else 0.0


def test_triangulate_in_itm_equals_wgs84(reference, projected):
    a, b = reference["tri"], projected["tri"]
    for name in ("NODES", "SITES", "ASSETS", "ELLIPSES"):
        assert b[name].crs().authid() == "EPSG:2157", name  # the detections' CRS
    assert a["ASSET_COUNT"] == b["ASSET_COUNT"] >= len(OBJECTS_XY) - 1
    assert (a["NODE_COUNT"], a["POSITIVE_NODES"]) == (b["NODE_COUNT"], b["POSITIVE_NODES"])
    assert same_points(a["ASSETS"], b["ASSETS"], "n_views") < SAME_M
    assert same_points(a["SITES"], b["SITES"], "cluster_id") < SAME_M
    # the uncertainty is computed in the same local frame: the same ellipses, oriented from north
    for fa, fb in zip(a["ASSETS"].getFeatures(), b["ASSETS"].getFeatures()):
        assert fb["sd_major_m"] == pytest.approx(fa["sd_major_m"], abs=SAME_M)
        assert fb["sd_minor_m"] == pytest.approx(fa["sd_minor_m"], abs=SAME_M)
        # compass orientations: a grid orientation would be 1.4° off (ITM's convergence here)
        assert abs((fb["orientation_deg"] - fa["orientation_deg"] + 90) % 180 - 90) < 0.01
    # the site bearings are compass bearings (true north) in every CRS, not grid bearings
    for fa, fb in zip(a["SITES"].getFeatures(), b["SITES"].getFeatures()):
        assert abs((fb["bearing"] - fa["bearing"] + 180) % 360 - 180) < 1e-6  # float noise of the same rays


def test_ellipses_in_itm_are_the_wgs84_ones(reference, projected):
    a, b = reference["tri"]["ELLIPSES"], projected["tri"]["ELLIPSES"]
    from qgis.core import QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsProject

    to_itm = QgsCoordinateTransform(a.crs(), QgsCoordinateReferenceSystem("EPSG:2157"), QgsProject.instance())
    ga = [QgsGeometry(f.geometry()) for f in a.getFeatures()]
    gb = [f.geometry() for f in b.getFeatures()]
    assert len(ga) == len(gb) > 0
    for g, h in zip(ga, gb):
        g.transform(to_itm)
        assert g.hausdorffDistance(h) < SAME_M
        # the same ellipse, measured in ITM m² both times: equal to float noise (1e-6 relative)
        assert h.area() == pytest.approx(g.area(), rel=1e-6)


def test_mapprior_in_the_first_inputs_crs_equals_wgs84(reference, projected):
    a, b = reference["prior"], projected["prior"]
    assert b["PRIOR"].crs().authid() == "EPSG:2157"  # TARGET_CRS empty: the first input's
    assert (a["ROAD_NODES"], a["BUILDING_NODES"]) == (b["ROAD_NODES"], b["BUILDING_NODES"])
    # lengths no multiple of 5 m, so that no count sits on a rounding edge: 161 m at ≤ 5 m is
    # ⌈32.2⌉ = 33 segments, 34 nodes; walls of 30.5 m and 10.5 m: 2·(7 + 3) nodes, the ring closed once
    assert a["ROAD_NODES"] == 34 and a["BUILDING_NODES"] == 20
    assert same_points(a["PRIOR"], b["PRIOR"], "kind") < SAME_M


def test_refineassets_in_itm_equals_wgs84(reference, projected):
    a, b = reference["ref"], projected["ref"]
    assert b["ASSETS"].crs().authid() == "EPSG:2157" and b["ELLIPSES"].crs().authid() == "EPSG:2157"
    assert a["ASSET_COUNT"] == b["ASSET_COUNT"] == reference["tri"]["ASSET_COUNT"]
    assert a["ZERO_WEIGHT_COUNT"] == b["ZERO_WEIGHT_COUNT"]
    assert same_points(a["ASSETS"], b["ASSETS"], "asset_id") < SAME_M
    assert b["MEAN_SHIFT_M"] == pytest.approx(a["MEAN_SHIFT_M"], abs=SAME_M)
    assert a["MEAN_SHIFT_M"] > 10 * SAME_M  # the prior did move the assets: the comparison is not of no-ops


def test_evaluate_in_projected_crss_equals_wgs84(reference, projected):
    a, b = reference["ev"], projected["ev"]
    for key in ("N_ACTUAL", "N_DETECTED", "TP"):
        assert a[key] == b[key]
    assert a["N_ACTUAL"] == len(OBJECTS_XY)
    for key in ("PRECISION", "RECALL", "F_MEASURE"):
        assert a[key] == b[key]
    assert b["MEAN_ERROR_M"] == pytest.approx(a["MEAN_ERROR_M"], abs=SAME_M)
    assert b["MEDIAN_ERROR_M"] == pytest.approx(a["MEDIAN_ERROR_M"], abs=SAME_M)
    # the matches are lines in PREDICTED's CRS from each asset to its object, error_m long
    matches = b["MATCHES"]
    assert matches.crs().authid() == "EPSG:2157" and matches.featureCount() == b["TP"]
    for f in matches.getFeatures():
        # ITM metres are true metres to its scale 0.999985 here (1.5e-5; + 1 mm)
        assert f.geometry().length() == pytest.approx(f["error_m"], rel=1e-4, abs=SAME_M)
