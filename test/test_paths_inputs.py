"""Input paths the other tests do not take (issue 11): importdetections' COCO dataset form
and YOLO_FOLDER through the algorithm, CLASS_MAP errors and malformed lines;
refineassets with NULL clusters; simulatedetections' output checked against an independent
geodesic computation. Real layers and files, processing.run."""
import json
import math

import numpy as np
import processing
import pytest
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeature,
    QgsField,
    QgsGeometry,
    QgsPointXY,
    QgsProcessingContext,
    QgsProcessingException,
    QgsProcessingFeedback,
    QgsProject,
    QgsVectorLayer,
)
from street_asset_geotagger.compat import FieldType

from helpers import FRAME, layer_points_wgs84, point_layer
from street_asset_geotagger.algorithms.layers import is_null
from street_asset_geotagger.core.geodesy import WGS84_GEOD

WGS84 = QgsCoordinateReferenceSystem("EPSG:4326")
#: A 512-px, 90° view (focal 256 px) of a 2048-px panorama whose centre looks at 10°, view 1 at yaw 45°.
HEADING, YAW, FOCAL, SIZE, PANO_WIDTH = 10.0, 45.0, 256.0, 512, 2048


class Messages(QgsProcessingFeedback):
    def __init__(self):
        super().__init__()
        self.errors = []

    def reportError(self, error, fatalError=False):  # noqa: N802
        self.errors.append(error)


@pytest.fixture(autouse=True)
def plugin(qgis_plugin):
    return qgis_plugin


def run(algorithm, params, feedback=None):
    return processing.run(algorithm, params, context=QgsProcessingContext(), feedback=feedback)


# ----------------------------------------------------------------------------- importdetections

def views_layer(tmp_path, names=("p1_v1",)):
    """The Views layer of splitpanoramas for view 1 of panorama p1 (one feature per name)."""
    layer = QgsVectorLayer("Point?crs=EPSG:4326&field=pano_id:string&field=view_index:integer&field=yaw:double"
                           "&field=bearing:double&field=fov_deg:double&field=focal_px:double&field=width:integer"
                           "&field=height:integer&field=image:string&field=pano_width:integer", "views", "memory")
    for name in names:
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(-6.26, 53.35)))
        f.setAttributes(["p1", 1, YAW, HEADING + YAW, 90.0, FOCAL, SIZE, SIZE, str(tmp_path / f"{name}.jpg"),
                         PANO_WIDTH])
        layer.dataProvider().addFeature(f)
    return layer


def box_at(bearing, distance, top=1.5, bottom=-2.5, half_width=0.2):
    """The box (x0, y0, x1, y1) in view 1 of an upright object from `bottom` to `top` metres
    relative to the camera, `distance` m away at compass `bearing`: pinhole geometry, written
    here independently of core.detections."""
    a = math.radians(bearing - HEADING - YAW)
    x = SIZE / 2 + FOCAL * math.tan(a)
    r = math.hypot(FOCAL, x - SIZE / 2)  # the distance in pixels from the eye to column x
    dx = r * half_width / distance
    return x - dx, SIZE / 2 - r * top / distance, x + dx, SIZE / 2 - r * bottom / distance


def features_by(layer, key):
    return {f[key]: f for f in layer.getFeatures()}


def test_coco_dataset_form_through_the_algorithm(tmp_path):
    """A COCO dataset (images, annotations, categories), as labelling tools export it: image
    ids resolve to file names through `images`, category ids to names through `categories`."""
    x0, y0, x1, y1 = box_at(70.0, 12.0)
    b0, c0, b1, c1 = box_at(40.0, 8.0)
    dataset = {
        "images": [{"id": 7, "file_name": "views/p1_v1.jpg", "width": SIZE, "height": SIZE},
                   {"id": 8, "file_name": "elsewhere.jpg"}],
        "categories": [{"id": 10, "name": "traffic light"}, {"id": 11, "name": "Street Pole"}],
        "annotations": [
            {"id": 1, "image_id": 7, "category_id": 10, "bbox": [x0, y0, x1 - x0, y1 - y0], "score": 0.9},
            {"id": 2, "image_id": 7, "category_id": 11, "bbox": [b0, c0, b1 - b0, c1 - c0]},
            {"id": 3, "image_id": 8, "category_id": 11, "bbox": [10, 10, 5, 5]}]}
    path = tmp_path / "dataset.json"
    path.write_text(json.dumps(dataset))
    feedback = Messages()
    res = run("geotagger:importdetections", {
        "DETECTIONS": str(path), "IMAGES": views_layer(tmp_path), "CLASS_HEIGHTS": ["traffic_light", 4.0],
        "OUTPUT": "memory:"}, feedback)
    assert (res["BOXES"], res["DETECTION_COUNT"], res["SKIPPED"]) == (3, 2, 1)
    assert any("elsewhere" in e for e in feedback.errors)  # the unknown image is named
    rows = features_by(res["OUTPUT"], "class")
    assert sorted(rows) == ["street_pole", "traffic_light"]  # default map; other names lower-cased
    light, pole = rows["traffic_light"], rows["street_pole"]
    assert light["label"] == "traffic light" and pole["label"] == "Street Pole"
    assert light["image"] == "p1_v1" and light["view"] == 1 and light["pano_id"] == "p1"
    # the boxes were drawn at 70° and 40°: the pinhole inverse gives them back to float precision
    assert light["bearing"] == pytest.approx(70.0, abs=1e-6) and pole["bearing"] == pytest.approx(40.0, abs=1e-6)
    # 4 m tall object at 12 m: depth from the box height is the distance it was drawn at
    assert light["depth"] == pytest.approx(12.0, rel=1e-6) and light["depth_source"] == "box_height"
    assert light["score"] == pytest.approx(0.9) and is_null(pole["score"])
    assert is_null(pole["depth"])  # no height for street_pole: no depth
    assert light["x_min"] == pytest.approx(x0) and light["y_max"] == pytest.approx(y1)


def test_yolo_folder_through_the_algorithm(tmp_path):
    """YOLO_FOLDER: one .txt per image named like it, normalised 'class cx cy w h [score]';
    classes.txt is not a detections file; MIN_SCORE drops the weak box."""
    x0, y0, x1, y1 = box_at(70.0, 12.0)
    folder = tmp_path / "labels"
    folder.mkdir()
    norm = lambda a, b: ((a + b) / 2 / SIZE, (b - a) / SIZE)  # noqa: E731
    (cx, w), (cy, h) = norm(x0, x1), norm(y0, y1)
    (folder / "p1_v1.txt").write_text(f"9 {cx} {cy} {w} {h} 0.8\n\n9 0.9 0.5 0.02 0.1 0.3\n")
    (folder / "p9_v3.txt").write_text("9 0.5 0.5 0.1 0.1 0.9\n")
    (folder / "classes.txt").write_text("person\nbicycle\n")
    feedback = Messages()
    res = run("geotagger:importdetections", {
        "YOLO_FOLDER": str(folder), "IMAGES": views_layer(tmp_path), "CLASS_MAP": "9=pole", "MIN_SCORE": 0.5,
        "CLASS_HEIGHTS": ["pole", 4.0], "OUTPUT": "memory:"}, feedback)
    assert (res["BOXES"], res["DETECTION_COUNT"], res["SKIPPED"]) == (3, 1, 2)
    (d,) = list(res["OUTPUT"].getFeatures())
    assert d["class"] == "pole" and d["label"] == "9" and d["score"] == pytest.approx(0.8)
    assert d["bearing"] == pytest.approx(70.0, abs=1e-6)
    assert d["depth"] == pytest.approx(12.0, rel=1e-6)
    # the normalised box is back in the view's pixels
    assert (d["x_min"], d["y_min"], d["x_max"], d["y_max"]) == pytest.approx((x0, y0, x1, y1), abs=1e-6)
    assert any("p9_v3" in e for e in feedback.errors) and any("score" in e for e in feedback.errors)


@pytest.mark.parametrize("class_map", ["9pole", "=pole", "9=", "stop sign=traffic_sign;nonsense"])
def test_class_map_entries_that_are_not_label_equals_class_are_refused(tmp_path, class_map):
    path = tmp_path / "boxes.csv"
    path.write_text("image,x_min,y_min,x_max,y_max,class\np1_v1.jpg,100,100,120,200,9\n")
    out = tmp_path / "out.gpkg"
    with pytest.raises(QgsProcessingException, match=r"Class map entry '.*' is not 'label=class'"):
        run("geotagger:importdetections", {"DETECTIONS": str(path), "IMAGES": views_layer(tmp_path),
                                           "CLASS_MAP": class_map, "OUTPUT": str(out)})
    assert not out.exists()  # refused before anything was written


def test_class_map_overrides_the_defaults_and_is_trimmed(tmp_path):
    path = tmp_path / "boxes.csv"
    path.write_text("image,x_min,y_min,x_max,y_max,class\n"
                    "p1_v1.jpg,100,100,120,200,traffic light\np1_v1.jpg,300,100,320,200,9\n")
    res = run("geotagger:importdetections", {"DETECTIONS": str(path), "IMAGES": views_layer(tmp_path),
                                             "CLASS_MAP": " traffic light = signal ; 9=pole ;", "OUTPUT": "memory:"})
    assert sorted(f["class"] for f in res["OUTPUT"].getFeatures()) == ["pole", "signal"]


@pytest.mark.parametrize("name,text,where", [
    ("bad.txt", "9 0.5 0.5 0.1\n", r"bad\.txt, line 1: expected 'class cx cy w h \[score\]'"),
    ("bad.txt", "9 0.5 0.5 0.1 0.1\n9 0.5 half 0.1 0.1\n", r"bad\.txt, line 2: could not convert"),
    ("bad.csv", "image,x_min,y_min,x_max,y_max,class\np1_v1.jpg,1,1,5,5,pole\np1_v1.jpg,one,1,5,5,pole\n",
     r"bad\.csv, line 3: could not convert"),
    ("bad.json", json.dumps([{"image_id": "p1_v1", "category_id": 1, "bbox": [1, 1, 4, 4]},
                             {"image_id": "p1_v1", "category_id": 1}]), r"bad\.json: result 1 lacks a usable 'bbox'"),
    ("bad.json", json.dumps([{"image_id": "p1_v1", "category_id": 1, "bbox": [1, 1, "w", 4]}]),
     r"bad\.json: result 0 has a bbox that is not four numbers \(could not convert"),
    ("bad.json", json.dumps([{"image_id": "p1_v1", "category_id": 1, "bbox": None}]),
     r"bad\.json: result 0 has a bbox that is not four numbers"),
    ("bad.json", json.dumps([[1, 1, 4, 4]]), r"bad\.json: result 0 is not an object"),
    ("bad.json", "[{\"image_id\": ", r"bad\.json: not JSON"),
])
def test_malformed_lines_name_the_file_and_line(tmp_path, name, text, where):
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "out.gpkg"
    with pytest.raises(QgsProcessingException, match=where):
        run("geotagger:importdetections", {"DETECTIONS": str(path), "IMAGES": views_layer(tmp_path),
                                           "OUTPUT": str(out)})
    assert not out.exists()


def test_malformed_line_in_a_yolo_folder_names_its_file(tmp_path):
    folder = tmp_path / "labels"
    folder.mkdir()
    (folder / "a.txt").write_text("9 0.5 0.5 0.1 0.1\n")
    (folder / "b.txt").write_text("9 0.5 0.5 0.1 0.1\n9 0.5 0.5 0.1 0.1 0.9 extra\n")
    with pytest.raises(QgsProcessingException, match=r"b\.txt, line 2: expected"):
        run("geotagger:importdetections", {"YOLO_FOLDER": str(folder), "IMAGES": views_layer(tmp_path),
                                           "OUTPUT": "memory:"})


# ----------------------------------------------------------------------------- refineassets

def sites_layer(rows, crs="EPSG:4326"):
    """Sites as triangulate writes them: (x, y, cluster_id or None, camera), local metres."""
    crs = QgsCoordinateReferenceSystem(crs)
    layer = QgsVectorLayer(f"Point?crs={crs.authid()}", "sites", "memory")
    layer.dataProvider().addAttributes([QgsField("cluster_id", FieldType.LongLong),
                                        QgsField("camera", FieldType.String)])
    layer.updateFields()
    transform = QgsCoordinateTransform(WGS84, crs, QgsProject.instance())
    feats = []
    for x, y, cluster, camera in rows:
        lon, lat = FRAME.to_lonlat(x, y)
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(transform.transform(QgsPointXY(float(lon), float(lat)))))
        f.setAttributes([cluster, camera])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


def road_prior():
    roads = QgsVectorLayer("LineString?crs=EPSG:4326&field=highway:string", "roads", "memory")
    lon, lat = FRAME.to_lonlat(np.array([-100.0, 100.0]), np.array([0.0, 0.0]))
    f = QgsFeature(roads.fields())
    f.setGeometry(QgsGeometry.fromPolylineXY([QgsPointXY(float(a), float(b)) for a, b in zip(lon, lat)]))
    f.setAttributes(["primary"])
    roads.dataProvider().addFeature(f)
    return run("geotagger:mapprior", {"ROADS": roads, "PRIOR": "memory:"})["PRIOR"]


ASSET_SITES = [(0.0, -1.0, 4, "a"), (0.0, 3.0, 4, "b"), (-50.0, 20.0, 9, "a"), (-50.0, 22.0, 9, "c")]


def test_refineassets_ignores_sites_with_null_cluster():
    """Sites of rays no asset explains (cluster_id NULL) move nothing and make no asset:
    the result is that of the same sites without them, where a NULL read as 0 would make an
    extra asset 0 and pull nothing else."""
    prior = road_prior()
    clean = run("geotagger:refineassets", {"SITES": sites_layer(ASSET_SITES), "PRIOR": prior, "ASSETS": "memory:"})
    noisy_rows = ASSET_SITES + [(1.0, 2.0, None, "d"), (-49.0, 21.0, None, "e"), (30.0, 30.0, None, "a")]
    noisy = run("geotagger:refineassets", {"SITES": sites_layer(noisy_rows), "PRIOR": prior, "ASSETS": "memory:"})
    assert clean["ASSET_COUNT"] == noisy["ASSET_COUNT"] == noisy["ASSETS"].featureCount() == 2
    lon1, lat1, a1 = layer_points_wgs84(clean["ASSETS"])
    lon2, lat2, a2 = layer_points_wgs84(noisy["ASSETS"])
    assert [a["asset_id"] for a in a2] == [4, 9]
    assert np.allclose(lon1, lon2, rtol=0, atol=1e-12) and np.allclose(lat1, lat2, rtol=0, atol=1e-12)
    assert [(a["n_sites"], a["n_views"]) for a in a2] == [(2, 2), (2, 2)]
    assert noisy["MEAN_SHIFT_M"] == pytest.approx(clean["MEAN_SHIFT_M"], abs=1e-9)  # the same sums


def test_refineassets_with_every_cluster_null_writes_an_empty_layer_with_a_message():
    feedback = Messages()
    res = run("geotagger:refineassets", {"SITES": sites_layer([(0, 1, None, "a"), (2, 3, None, "b")]),
                                         "PRIOR": road_prior(), "ASSETS": "memory:"}, feedback)
    assert res["ASSET_COUNT"] == 0 and res["ASSETS"].featureCount() == 0
    assert res["ZERO_WEIGHT_COUNT"] == 0
    assert any("every cluster_id is NULL" in e for e in feedback.errors)


# ----------------------------------------------------------------------------- simulatedetections

ITM = QgsCoordinateReferenceSystem("EPSG:2157")


def itm_points(xy, name):
    """A point layer in EPSG:2157 at local (x, y) metres of FRAME."""
    lon, lat = FRAME.to_lonlat(np.array([p[0] for p in xy]), np.array([p[1] for p in xy]))
    return point_layer("EPSG:2157", [("name", str)], [(a, b, f"{name}{k}") for k, (a, b) in enumerate(zip(lon, lat))])


def itm_to_wgs84(pt):
    p = QgsCoordinateTransform(ITM, WGS84, QgsProject.instance()).transform(pt)
    return p.x(), p.y()


@pytest.fixture
def street():
    rng = np.random.default_rng(11)
    cameras = [(x, 0.0) for x in np.arange(0.0, 120.0, 6.0)]
    objects = [(x, rng.choice([-7.3, 7.3])) for x in np.arange(3.0, 120.0, 11.0)] + [(60.0, 0.5)]
    return itm_points(cameras, "c"), itm_points(objects, "o")


def geodesic_pairs(cameras, objects, lo, hi):
    """{(camera fid, object fid): (azimuth, distance)} for every pair in [lo, hi] metres: what a
    noiseless, perfect detector reports, from pyproj's geodesic on the ellipsoid."""
    out = {}
    for c in cameras.getFeatures():
        clon, clat = itm_to_wgs84(c.geometry().asPoint())
        for o in objects.getFeatures():
            olon, olat = itm_to_wgs84(o.geometry().asPoint())
            az, _, d = WGS84_GEOD.inv(clon, clat, olon, olat)
            assert min(abs(d - lo), abs(d - hi)) > 1e-3, "a pair on the range's edge: move an object"
            if lo <= d <= hi:
                out[(c.id(), o.id())] = (az % 360.0, d)
    return out


NOISELESS = {"BEARING_SD": 0.0, "DEPTH_SD": 0.0, "GPS_SD": 0.0, "MISS_RATE": 0.0, "FALSE_PER_CAMERA": 0.0}


def test_simulatedetections_writes_what_a_perfect_detector_sees(street):
    cameras, objects = street
    res = run("geotagger:simulatedetections", {"OBJECTS": objects, "CAMERAS": cameras, "MIN_RANGE": 2.0,
                                               "MAX_RANGE": 25.0, "DEPTH_SCALE": 2.0, "OUTPUT": "memory:", **NOISELESS})
    out = res["OUTPUT"]
    assert out.fields().names() == ["camera_id", "bearing", "depth", "object_id", "true_distance_m"]
    assert out.crs().authid() == "EPSG:2157"
    truth = geodesic_pairs(cameras, objects, 2.0, 25.0)
    assert res["DETECTIONS"] == out.featureCount() == len(truth)
    cam_pos = {c.id(): c.geometry().asPoint() for c in cameras.getFeatures()}
    seen = set()
    for f in out.getFeatures():
        key = (f["camera_id"], f["object_id"])
        assert key in truth and key not in seen
        seen.add(key)
        az, dist = truth[key]
        # at the camera's own position, in its CRS (ITM coordinates round-trip to < 1 mm)
        assert f.geometry().asPoint().distance(cam_pos[f["camera_id"]]) < 1e-3
        # the local azimuthal frame's distortion within 200 m of its centre is ~(200 m / R)² ≈ 1e-9:
        # bearings and distances equal the geodesic's to far better than 1e-4° and 1 mm
        assert abs((f["bearing"] - az + 180.0) % 360.0 - 180.0) < 1e-4
        assert f["true_distance_m"] == pytest.approx(dist, abs=1e-3)
        assert f["depth"] == pytest.approx(2.0 * dist, abs=2e-3)  # the depth scale, no noise


def test_simulatedetections_gps_noise_is_one_offset_per_camera(street):
    """GPS noise moves a camera's reported position, one offset shared by its detections,
    with the stated per-axis sd; the bearings are still those seen from the true camera."""
    cameras, objects = street
    sd = 3.0
    res = run("geotagger:simulatedetections", {"OBJECTS": objects, "CAMERAS": cameras, "OUTPUT": "memory:",
                                               **{**NOISELESS, "GPS_SD": sd}, "SEED": 4})
    truth = geodesic_pairs(cameras, objects, 2.0, 25.0)
    cam_pos = {c.id(): c.geometry().asPoint() for c in cameras.getFeatures()}
    offsets = {}
    for f in res["OUTPUT"].getFeatures():
        p = f.geometry().asPoint()
        d = (p.x() - cam_pos[f["camera_id"]].x(), p.y() - cam_pos[f["camera_id"]].y())
        offsets.setdefault(f["camera_id"], set()).add((round(d[0], 6), round(d[1], 6)))
        az, _ = truth[(f["camera_id"], f["object_id"])]
        assert abs((f["bearing"] - az + 180.0) % 360.0 - 180.0) < 1e-4  # from the true camera, as above
    assert all(len(v) == 1 for v in offsets.values())  # one position per camera
    d = np.array([next(iter(v)) for v in offsets.values()]).ravel()
    # 2n per-axis offsets: their sample sd has sd ≈ σ/√(2·2n); 4 of those either side
    # (ITM's scale 1.00003 near Dublin is far below that)
    tolerance = 4 * sd / np.sqrt(2 * len(d))
    assert abs(d.std() - sd) < 4 * tolerance and abs(d.mean()) < 4 * sd / np.sqrt(len(d))


def test_simulatedetections_false_detections_have_no_object():
    cameras = itm_points([(x, 0.0) for x in np.arange(0.0, 60.0, 6.0)], "c")
    objects = itm_points([(30.0, 8.0)], "o")
    res = run("geotagger:simulatedetections", {"OBJECTS": objects, "CAMERAS": cameras, "OUTPUT": "memory:",
                                               **{**NOISELESS, "FALSE_PER_CAMERA": 2.0}, "SEED": 1})
    truth = geodesic_pairs(cameras, objects, 2.0, 25.0)
    rows = list(res["OUTPUT"].getFeatures())
    true_rows = [f for f in rows if not is_null(f["object_id"])]
    false_rows = [f for f in rows if is_null(f["object_id"])]
    assert len(true_rows) == len(truth)  # no miss: every pair in range, once
    # Poisson(2) per camera over 10 cameras: 20 expected, sd √20 ≈ 4.5; 5 sd either side
    assert 20 - 5 * math.sqrt(20) < len(false_rows) < 20 + 5 * math.sqrt(20)
    assert all(2.0 <= f["true_distance_m"] <= 25.0 for f in false_rows)
