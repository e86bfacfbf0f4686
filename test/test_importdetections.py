"""Detector boxes → detections: file formats, column/bearing round trips, depth from box
height against the renderer's true distances, the 45°-overlap merge, bad input."""
import csv
import json
import math

import numpy as np
import processing
import pytest
from qgis.core import QgsFeature, QgsGeometry, QgsPointXY, QgsProcessingException, QgsVectorLayer

from street_asset_geotagger.algorithms.layers import is_null
from street_asset_geotagger.core import detections as det
from street_asset_geotagger.testing import render
from street_asset_geotagger.testing.survey import object_boxes, view_of
from street_asset_geotagger.core.panorama import column_to_bearing, views

HEADING = 10.0
VIEW = det.ImageGeometry("p1", 512, 512, HEADING, 2048, view_index=1, yaw_deg=45.0, focal_px=256.0)
PANO = det.ImageGeometry("p1", 2048, 1024, HEADING, 2048)


def view_box(bearing, distance, geom=VIEW, bottom=-2.5, top=1.5, half_width=0.2):
    """The box of an upright object from `bottom` to `top` metres relative to the camera,
    `distance` m away at compass `bearing`, in a level pinhole view."""
    a = math.radians((bearing - geom.heading_deg - geom.yaw_deg + 180) % 360 - 180)
    x = geom.width / 2 + geom.focal_px * math.tan(a)
    r = math.hypot(geom.focal_px, x - geom.width / 2)
    dx = r * half_width / distance
    return x - dx, geom.height / 2 - r * top / distance, x + dx, geom.height / 2 - r * bottom / distance


def test_pixel_box_to_column_to_bearing_and_back_in_every_format(tmp_path):
    bearing, distance = 70.0, 12.0  # 15° right of view 1's centre (heading 10 + yaw 45)
    x0, y0, x1, y1 = view_box(bearing, distance)
    (tmp_path / "yolo").mkdir()
    (tmp_path / "yolo" / "p1_v1.txt").write_text(
        f"9 {(x0 + x1) / 2 / 512} {(y0 + y1) / 2 / 512} {(x1 - x0) / 512} {(y1 - y0) / 512} 0.8\n")
    (tmp_path / "coco.json").write_text(json.dumps([
        {"image_id": "p1_v1.jpg", "category_id": 9, "bbox": [x0, y0, x1 - x0, y1 - y0], "score": 0.8}]))
    with open(tmp_path / "boxes.csv", "w", newline="") as f:
        csv.writer(f).writerows([["image", "x_min", "y_min", "x_max", "y_max", "class", "score"],
                                 ["/somewhere/p1_v1.jpg", x0, y0, x1, y1, 9, 0.8]])
    for path in (tmp_path / "yolo", tmp_path / "coco.json", tmp_path / "boxes.csv"):
        boxes = det.read_boxes(str(path))
        out, skipped = det.import_boxes(boxes, {"p1_v1": VIEW}, {"9": "pole"})
        assert not skipped and len(out) == 1, path
        d = out[0]
        assert d.bearing == pytest.approx(bearing, abs=1e-6)
        assert column_to_bearing(d.column, 2048, HEADING) == pytest.approx(bearing, abs=1e-6)
        assert d.asset_class == "pole" and d.score == pytest.approx(0.8) and d.view == 1
        assert d.depth == pytest.approx(distance, rel=1e-6) and d.depth_source == "box_height"
        assert not d.edge_cut


def test_panorama_boxes_and_a_depth_given_in_the_file(tmp_path):
    # equirectangular: column of the box centre x is x − 0.5; depth from the file wins
    path = tmp_path / "boxes.csv"
    path.write_text("image,x_min,y_min,x_max,y_max,class,depth\np1.jpg,1000,400,1010,600,pole,7.5\n")
    (d,), _ = det.import_boxes(det.read_boxes(str(path)), {"p1": PANO})
    assert d.column == pytest.approx(1004.5) and d.view is None
    assert d.bearing == pytest.approx(column_to_bearing(1004.5, 2048, HEADING))
    assert d.depth == 7.5 and d.depth_source == "file"


@pytest.fixture(scope="module")
def rendered():
    scene = render.default_scene(seed=0, length_m=60.0)
    camera = np.array([0.5, 27.0, 2.5])
    labels = render.object_panorama(scene, camera, 0.0, width=2048)
    return scene, camera, labels


def boxes_of_labels(labels, image):
    """A perfect detector: the bounding box of each object's pixels."""
    return [(j, det.Box(image, *box, "pole")) for j, box in object_boxes(labels).items()]


def test_depth_from_box_height_matches_the_renderers_distances(rendered):
    scene, camera, labels = rendered
    heads = scene.heads()
    truth = np.hypot(scene.objects[:, 0] - camera[0], scene.objects[:, 1] - camera[1])
    bearing = np.degrees(np.arctan2(scene.objects[:, 0] - camera[0], scene.objects[:, 1] - camera[1])) % 360
    pano = det.ImageGeometry("p", 2048, 1024, 0.0, 2048)
    checked = 0
    for j, box in boxes_of_labels(labels, "p"):
        if heads[j] or truth[j] > 20:
            continue
        d, reason = det.to_detection(box, pano, {}, det.DEFAULT_CLASS_HEIGHTS, 0)
        assert reason is None
        assert d.depth == pytest.approx(truth[j], rel=0.04), j
        assert abs((d.bearing - bearing[j] + 180) % 360 - 180) < 0.2
        checked += 1
    assert checked >= 4

    # the same poles in the 8 rectilinear views (the panorama's labels resampled, nearest)
    geoms, boxes, which = {}, [], []
    for v in views(8, 90.0, pano_width=2048):
        lab = view_of(labels, v)
        name = f"p_v{v.index}"
        geoms[name] = det.ImageGeometry("p", v.width, v.height, 0.0, 2048, v.index, v.yaw_deg, v.focal_px)
        for j, box in boxes_of_labels(lab, name):
            if not heads[j] and truth[j] <= 20:
                boxes.append(box)
                which.append(j)
    found, skipped = det.import_boxes(boxes, geoms, {}, det.DEFAULT_CLASS_HEIGHTS, merge_angle_deg=1.5)
    assert not skipped
    # one detection per pole although the 45° overlaps show some twice
    assert len(found) == len(set(which)) < len(boxes)
    n_full = 0
    for d in found:
        j = which[d.source_index[0]]
        assert all(which[k] == j for k in d.source_index)
        assert abs((d.bearing - bearing[j] + 180) % 360 - 180) < 0.3
        if not d.edge_cut:  # a box cut by the view's edge has a biased height, so no depth check
            assert d.depth == pytest.approx(truth[j], rel=0.05)
            n_full += 1
    assert n_full >= len(found) // 2 and n_full >= 3  # most poles are whole in some view


def test_overlap_merge_keeps_separate_objects_and_classes():
    g0 = det.ImageGeometry("p", 512, 512, 0.0, 2048, 0, 0.0, 256.0)
    g1 = det.ImageGeometry("p", 512, 512, 0.0, 2048, 1, 45.0, 256.0)
    geoms = {"v0": g0, "v1": g1}
    boxes = []
    for bearing, cls in ((22.5, "pole"), (22.5, "traffic_sign"), (30.0, "pole")):
        for name, g in geoms.items():
            boxes.append(det.Box(name, *view_box(bearing, 10.0, g), cls, 0.5 if name == "v0" else 0.9))
    found, _ = det.import_boxes(boxes, geoms)
    assert sorted((round(d.bearing, 3), d.asset_class, d.merged) for d in found) == [
        (22.5, "pole", 2), (22.5, "traffic_sign", 2), (30.0, "pole", 2)]
    assert all(d.score == 0.9 for d in found)
    # the box nearer its view's centre is the one kept: 30° is in view 1 at −15°, view 0 at +30°
    assert [d.view for d in found if d.bearing == pytest.approx(30.0)] == [1]


def test_bad_boxes_are_skipped_with_a_reason():
    boxes = [det.Box("v1", 600, 10, 620, 30, "pole"),  # outside a 512-wide image
             det.Box("nope", 10, 10, 20, 30, "pole"),  # unknown image
             det.Box("v1", 30, 40, 20, 50, "pole"),  # empty
             det.Box("v1", 10, 10, 20, 30, "pole", score=0.1),  # below MIN_SCORE
             det.Box("v1", 100, 100, 120, 160, "bench")]  # no height, no depth: kept without depth
    found, skipped = det.import_boxes(boxes, {"v1": VIEW}, min_score=0.3)
    reasons = {k: r for k, _, r in skipped}
    assert "outside" in reasons[0] and "no image" in reasons[1] and "empty" in reasons[2] \
        and "score" in reasons[3]
    assert len(found) == 1 and found[0].depth is None and found[0].depth_source is None
    with pytest.raises(ValueError):
        det.parse_class_heights([("pole", "-1")])


# --- the Processing algorithm ----------------------------------------------------------

def views_layer(tmp_path, names=("p1_v1",), geom=VIEW):
    layer = QgsVectorLayer("Point?crs=EPSG:4326&field=pano_id:string&field=view_index:integer&field=yaw:double"
                           "&field=bearing:double&field=fov_deg:double&field=focal_px:double&field=width:integer"
                           "&field=height:integer&field=image:string&field=pano_width:integer", "views", "memory")
    for name in names:
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(-6.26, 53.35)))
        f.setAttributes([geom.pano_id, geom.view_index, geom.yaw_deg, geom.heading_deg + geom.yaw_deg, 90.0,
                         geom.focal_px, geom.width, geom.height, str(tmp_path / f"{name}.jpg"), geom.pano_width])
        layer.dataProvider().addFeature(f)
    return layer


def test_algorithm_writes_the_detections_layer(tmp_path, context):
    x0, y0, x1, y1 = view_box(70.0, 12.0)
    path = tmp_path / "boxes.csv"
    path.write_text("image,x_min,y_min,x_max,y_max,class,score\n"
                    f"p1_v1.jpg,{x0},{y0},{x1},{y1},Traffic Light,0.9\n"
                    f"p1_v1.jpg,{x0},{y0},{x1},{y1},bench,0.9\n"
                    "p1_v1.jpg,600,10,620,30,pole,0.9\n"
                    "elsewhere.jpg,10,10,20,20,pole,0.9\n")
    res = processing.run("geotagger:importdetections", {
        "DETECTIONS": str(path), "IMAGES": views_layer(tmp_path), "CLASS_HEIGHTS": ["traffic_light", 4.0],
        "OUTPUT": "memory:"}, context=context)
    assert (res["BOXES"], res["DETECTION_COUNT"], res["SKIPPED"]) == (4, 2, 2)
    rows = {f["class"]: f for f in res["OUTPUT"].getFeatures()}
    light = rows["traffic_light"]
    assert light["bearing"] == pytest.approx(70.0) and light["depth"] == pytest.approx(12.0)
    assert light["depth_source"] == "box_height" and light["label"] == "Traffic Light"
    assert column_to_bearing(light["column"], 2048, HEADING) == pytest.approx(70.0)
    assert light.geometry().asPoint().x() == pytest.approx(-6.26)
    assert is_null(rows["bench"]["depth"]) and is_null(rows["bench"]["depth_source"])


def test_algorithm_bad_input(tmp_path, context):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(QgsProcessingException, match="empty"):
        processing.run("geotagger:importdetections", {"DETECTIONS": str(empty), "IMAGES": views_layer(tmp_path),
                                                      "OUTPUT": "memory:"}, context=context)
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("image,x,y\na,1,2\n")
    with pytest.raises(QgsProcessingException, match="missing column"):
        processing.run("geotagger:importdetections", {"DETECTIONS": str(wrong), "IMAGES": views_layer(tmp_path),
                                                      "OUTPUT": "memory:"}, context=context)
    with pytest.raises(QgsProcessingException, match="either a detections file or a YOLO folder"):
        processing.run("geotagger:importdetections", {"IMAGES": views_layer(tmp_path), "OUTPUT": "memory:"},
                       context=context)
    plain = QgsVectorLayer("Point?crs=EPSG:4326&field=name:string", "plain", "memory")
    ok = tmp_path / "ok.csv"
    ok.write_text("image,x_min,y_min,x_max,y_max,class\np1_v1.jpg,1,1,5,5,pole\n")
    with pytest.raises(QgsProcessingException, match="lacks field"):
        processing.run("geotagger:importdetections", {"DETECTIONS": str(ok), "IMAGES": plain, "OUTPUT": "memory:"},
                       context=context)


def test_from_rendered_panoramas_through_views_to_assets(tmp_path, context):
    """The whole user path: panoramas → splitpanoramas → a detector's boxes on the views (here
    the renderer's true masks) → importdetections → triangulate with the cameras → assets
    where the poles stand; and depth maps (the renderer's distances) as DEPTH_FOLDER."""
    from osgeo import gdal

    from sfm_scenes import FRAME, render_survey

    survey = render_survey(tmp_path / "panoramas", n=4, width=1024, gps_sd=0.0, heading_sd=0.0)
    scene = render.default_scene(seed=0, length_m=5.0 * 5)
    cameras = processing.run("geotagger:importpanoramas", {"FOLDER": str(survey.folder), "CAMERAS": "memory:"},
                             context=context)["CAMERAS"]
    views = processing.run("geotagger:splitpanoramas", {"INPUT": cameras, "OUTPUT_FOLDER": str(tmp_path / "views"),
                                                        "VIEWS": "memory:"}, context=context)["VIEWS"]
    rows = [("image", "x_min", "y_min", "x_max", "y_max", "class", "score")]
    (tmp_path / "depth").mkdir()
    grid_heading = 0.0  # the default street runs north
    for f in views.getFeatures():
        pano = survey.pano_ids.index(f["pano_id"])
        pos = (*survey.true_xy[pano], 2.5)
        labels = render.object_panorama(scene, pos, grid_heading, width=1024)
        v = views_of_width(f["width"], f["view_index"])
        lab = view_of(labels, v)
        name = f["image"].rsplit("/", 1)[-1]
        for _, box in boxes_of_labels(lab, name):
            rows.append((name, box.x_min, box.y_min, box.x_max, box.y_max, "pole", 0.9))
        if f["view_index"] == 0:  # a depth map for the first view of each panorama
            depth = render.depth_panorama(scene, pos, grid_heading, width=1024)
            view_depth = view_of(depth, v)
            drv = gdal.GetDriverByName("GTiff").Create(str(tmp_path / "depth" / name.replace(".jpg", ".tif")),
                                                       v.width, v.height, 1, gdal.GDT_Float32)
            drv.GetRasterBand(1).WriteArray(np.where(np.isfinite(view_depth), view_depth, 0))
            drv = None
    with open(tmp_path / "boxes.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    det = processing.run("geotagger:importdetections", {
        "DETECTIONS": str(tmp_path / "boxes.csv"), "IMAGES": views, "DEPTH_FOLDER": str(tmp_path / "depth"),
        "CLASS_HEIGHTS": ["pole", scene.pole_height_m], "OUTPUT": "memory:"}, context=context)
    assert det["MERGED"] > 0 and det["SKIPPED"] == 0
    feats = list(det["OUTPUT"].getFeatures())
    assert {f["depth_source"] for f in feats} >= {"raster", "box_height"}
    # the cameras are exact here (no GPS or heading noise): the noise model says so, as a user who
    # knows their data's noise would (the defaults assume 1 m GPS and 1° bearings)
    res = processing.run("geotagger:triangulate", {
        "INPUT": det["OUTPUT"], "CAMERAS": cameras, "CAMERA_SD": 0.05, "BEARING_SD": 0.3,
        "NODES": "memory:", "ASSETS": "memory:"}, context=context)
    from helpers import layer_points_wgs84

    lon, lat, attrs = layer_points_wgs84(res["ASSETS"])
    x, y = FRAME.to_local(lon, lat)
    seen = [p for p in scene.objects if np.min(np.hypot(*(survey.true_xy - p).T)) < 12]
    errors = [np.min(np.hypot(x - px, y - py)) for px, py in seen]
    assert len(seen) >= 4 and np.median(errors) < 0.3 and {a["class"] for a in attrs} == {"pole"}


def views_of_width(width, index):
    return views(8, 90.0, width=width)[index]
