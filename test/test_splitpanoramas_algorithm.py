"""geotagger:splitpanoramas through processing.run: real JPEG panoramas in a temporary folder,
a cameras memory layer pointing at them, views written by OpenCV and read back."""
import html
import json
import math
import os
import sys

import numpy as np
import pytest
import processing
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsProcessingException,
    QgsProcessingFeedback,
    QgsProject,
    QgsVectorLayer,
)

from helpers import point_layer
from street_asset_geotagger.algorithms.splitpanoramas import SplitPanoramasAlgorithm
from street_asset_geotagger.core import panorama as P
from street_asset_geotagger.dependencies import require

cv2 = require("cv2")
import coded_panorama  # noqa: E402

W, H = 512, 256
FIELDS = [("pano_id", str), ("image", str), ("heading", float)]
CAMERAS = [(-6.2600, 53.3500), (-6.2601, 53.3501), (-6.2602, 53.3502), (-6.2603, 53.3503)]


class RecordingFeedback(QgsProcessingFeedback):
    def __init__(self):
        super().__init__()
        self.errors = []

    def reportError(self, error, fatalError=False):  # noqa: N802
        self.errors.append(error)
        super().reportError(error, fatalError)


def synthetic_panorama():
    return coded_panorama.synthetic_panorama(W, H)


def decoded_column(pixel):
    return float(coded_panorama.decoded_column(pixel, W))


@pytest.fixture
def scene(tmp_path):
    """Two 512×256 panoramas (headings 350° and NULL), one missing file, one 300×200 photo."""
    pano_dir = tmp_path / "panos"
    pano_dir.mkdir()
    image = synthetic_panorama()
    paths = {}
    for name in ("pano_a", "pano_b"):
        paths[name] = str(pano_dir / f"{name}.jpg")
        assert cv2.imwrite(paths[name], image, [cv2.IMWRITE_JPEG_QUALITY, 95])
    paths["photo"] = str(pano_dir / "photo.jpg")
    assert cv2.imwrite(paths["photo"], np.full((200, 300, 3), 90, np.uint8))
    paths["gone"] = str(pano_dir / "gone.jpg")
    rows = [(*CAMERAS[0], "pano_a", paths["pano_a"], 350.0),
            (*CAMERAS[1], "gone", paths["gone"], 20.0),
            (*CAMERAS[2], "pano_b", paths["pano_b"], None),
            (*CAMERAS[3], "photo", paths["photo"], 45.0)]
    layer = point_layer("EPSG:2157", FIELDS, rows, "cameras")
    return layer, paths, tmp_path / "views"


def run(params, context, feedback=None):
    base = {"VIEWS": "memory:"}
    base.update(params)
    return processing.run(SplitPanoramasAlgorithm().create(), base, context=context,
                          feedback=feedback or RecordingFeedback())


def views_by_key(layer):
    return {(f["pano_id"], f["view_index"]): f for f in layer.getFeatures()}


def test_split_writes_views_and_skips_bad_panoramas(context, scene):
    layer, paths, out = scene
    feedback = RecordingFeedback()
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(out)}, context, feedback)
    assert res["PANORAMAS"] == 2 and res["SKIPPED"] == 2
    assert os.path.abspath(res["OUTPUT_FOLDER"]) == os.path.abspath(str(out))
    written = sorted(os.listdir(out))
    assert written == sorted(f"{p}_v{i}.jpg" for p in ("pano_a", "pano_b") for i in range(8))
    # the two skipped panoramas are named, with the reason
    messages = " | ".join(feedback.errors)
    assert "'gone'" in messages and "does not exist" in messages
    assert "'photo'" in messages and "300×200" in messages and "twice as wide" in messages

    views = res["VIEWS"]
    assert views.featureCount() == 16
    assert views.crs().authid() == "EPSG:2157"
    assert views.fields().names() == ["pano_id", "view_index", "yaw", "bearing", "fov_deg",
                                      "focal_px", "width", "height", "image", "pano_width"]
    by_key = views_by_key(views)
    to_wgs = QgsCoordinateTransform(views.crs(), QgsCoordinateReferenceSystem("EPSG:4326"),
                                    QgsProject.instance())
    for pano, heading, camera in (("pano_a", 350.0, CAMERAS[0]), ("pano_b", None, CAMERAS[2])):
        for i in range(8):
            f = by_key[(pano, i)]
            assert f["yaw"] == pytest.approx(45.0 * i)
            if heading is None:
                assert f["bearing"] is None or (hasattr(f["bearing"], "isNull") and f["bearing"].isNull())
            else:
                assert f["bearing"] == pytest.approx((heading + 45.0 * i) % 360.0)
            assert f["fov_deg"] == 90.0 and f["focal_px"] == pytest.approx(64.0)
            assert f["width"] == 128 and f["height"] == 128
            assert os.path.isabs(f["image"]) and f["image"] == str(out / f"{pano}_v{i}.jpg")
            p = to_wgs.transform(f.geometry().asPoint())
            assert p.x() == pytest.approx(camera[0], abs=1e-7) and p.y() == pytest.approx(camera[1], abs=1e-7)
    assert by_key[("pano_a", 1)]["bearing"] == pytest.approx(35.0)  # 350 + 45 wraps

    # the views read back are the geometry's: the centre pixel samples the column the view's
    # yaw points at (JPEG: a little tolerance), the centre row the horizon
    for i in range(8):
        img = cv2.imread(by_key[("pano_a", i)]["image"])
        assert img.shape == (128, 128, 3)
        view = P.View(i, 45.0 * i, 90.0, 128, 128)
        map_x, _ = P.remap_table(view, W, H)
        got = decoded_column(img[64, 64])
        assert abs((got - map_x[64, 64] + W / 2) % W - W / 2) < 2.0, i
        assert abs(int(img[64, 64, 2]) - H / 2) <= 3


def test_four_views_of_120_degrees(context, scene):
    layer, _, out = scene
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(out), "N_VIEWS": 4, "FOV": 120}, context)
    assert res["PANORAMAS"] == 2 and res["SKIPPED"] == 2
    views = res["VIEWS"]
    assert views.featureCount() == 8 and len(os.listdir(out)) == 8
    by_key = views_by_key(views)
    assert sorted(f["yaw"] for f in views.getFeatures() if f["pano_id"] == "pano_a") == [0, 90, 180, 270]
    assert [by_key[("pano_a", i)]["bearing"] for i in range(4)] == pytest.approx([350, 80, 170, 260])
    f = by_key[("pano_b", 3)]
    assert f["fov_deg"] == 120.0 and f["width"] == 170 and f["height"] == 170  # 512·120/360 → even
    assert f["focal_px"] == pytest.approx(85.0 / math.tan(math.radians(60.0)))
    assert cv2.imread(f["image"]).shape == (170, 170, 3)


def test_view_size_and_quality(context, scene):
    layer, _, out = scene
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(out), "N_VIEWS": 2, "VIEW_SIZE": 64,
               "JPEG_QUALITY": 50}, context)
    f = views_by_key(res["VIEWS"])[("pano_a", 1)]
    assert (f["width"], f["height"], f["yaw"]) == (64, 64, 180.0)
    assert f["focal_px"] == pytest.approx(32.0)
    assert cv2.imread(f["image"]).shape == (64, 64, 3)


def test_cancel_after_the_first_panorama_leaves_only_complete_views(context, scene):
    layer, _, out = scene
    feedback = RecordingFeedback()
    feedback.progressChanged.connect(lambda progress: feedback.cancel())
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(out)}, context, feedback)
    assert feedback.isCanceled()
    assert "PANORAMAS" not in res
    names = sorted(os.listdir(out))
    assert names == sorted(f"pano_a_v{i}.jpg" for i in range(8))
    assert not [n for n in names if "tmp" in n]
    for name in names:
        assert cv2.imread(str(out / name)).shape == (128, 128, 3)


def test_relative_image_paths_and_custom_field_names(context, tmp_path):
    # a GeoJSON file beside its panoramas, with relative paths and other field names
    assert cv2.imwrite(str(tmp_path / "p1.jpg"), synthetic_panorama())
    geojson = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": list(CAMERAS[0])},
         "properties": {"id": "p/1", "file": "p1.jpg", "yaw_north": 90.0}}]}
    path = tmp_path / "cams.geojson"
    path.write_text(json.dumps(geojson))
    layer = QgsVectorLayer(str(path), "cams", "ogr")
    assert layer.isValid()
    out = tmp_path / "views"
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(out), "N_VIEWS": 2, "PANO_ID_FIELD": "id",
               "IMAGE_FIELD": "file", "HEADING_FIELD": "yaw_north"}, context)
    assert res["PANORAMAS"] == 1 and res["SKIPPED"] == 0
    assert sorted(os.listdir(out)) == ["p_1_v0.jpg", "p_1_v1.jpg"]  # unsafe '/' replaced
    f = views_by_key(res["VIEWS"])[("p/1", 1)]
    assert f["bearing"] == pytest.approx(270.0)
    assert res["VIEWS"].crs().authid() == "EPSG:4326"


def test_empty_and_repeated_ids_are_skipped(context, tmp_path):
    assert cv2.imwrite(str(tmp_path / "p.jpg"), synthetic_panorama())
    img = str(tmp_path / "p.jpg")
    layer = point_layer("EPSG:4326", FIELDS, [(*CAMERAS[0], "a", img, 0.0), (*CAMERAS[1], "a", img, 0.0),
                                              (*CAMERAS[2], None, img, 0.0), (*CAMERAS[3], "b", None, 0.0)])
    feedback = RecordingFeedback()
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(tmp_path / "v"), "N_VIEWS": 1}, context, feedback)
    assert res["PANORAMAS"] == 1 and res["SKIPPED"] == 3
    assert len(feedback.errors) == 3 and res["VIEWS"].featureCount() == 1


def test_missing_fields_and_non_point_input_are_refused(context, scene):
    layer, _, out = scene
    with pytest.raises(QgsProcessingException, match="no image path field 'picture'"):
        run({"INPUT": layer, "OUTPUT_FOLDER": str(out), "IMAGE_FIELD": "picture"}, context)
    bare = point_layer("EPSG:4326", [("name", str)], [(*CAMERAS[0], "x")])
    with pytest.raises(QgsProcessingException, match="panorama id field 'pano_id'"):
        run({"INPUT": bare, "OUTPUT_FOLDER": str(out)}, context)


def test_without_heading_field_bearings_are_null(context, tmp_path):
    assert cv2.imwrite(str(tmp_path / "p.jpg"), synthetic_panorama())
    layer = point_layer("EPSG:4326", FIELDS[:2], [(*CAMERAS[0], "a", str(tmp_path / "p.jpg"))])
    res = run({"INPUT": layer, "OUTPUT_FOLDER": str(tmp_path / "v"), "N_VIEWS": 2}, context)
    values = [f["bearing"] for f in res["VIEWS"].getFeatures()]
    assert len(values) == 2 and all(v is None or (hasattr(v, "isNull") and v.isNull()) for v in values)


def test_missing_opencv_says_how_to_install(context, scene, monkeypatch):
    layer, _, out = scene
    monkeypatch.setitem(sys.modules, "cv2", None)  # import cv2 now raises ImportError
    with pytest.raises(QgsProcessingException, match="opencv-python-headless"):
        run({"INPUT": layer, "OUTPUT_FOLDER": str(out)}, context)


def test_help_states_the_conventions():
    alg = SplitPanoramasAlgorithm()
    text = html.unescape(alg.shortHelpString())  # the toolbox shows it as HTML
    assert len(text) > 300
    for phrase in ("clockwise from true north", "(x + 0.5)/W", "R_y(−yaw)", "(w/2)/tan(fov/2)",
                   "(0.5, 0.5)", "_v<i>.jpg"):
        assert phrase in text
    assert alg.name() == "splitpanoramas" and alg.group() == "Cameras"
