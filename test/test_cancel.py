"""Cancel, as a user presses it: each long algorithm is cancelled from another thread a moment
after it started and must come back promptly (the issue's bound: 2 s) with a result, never an
exception or a traceback in its log. And the user errors that once ended in a traceback."""
import threading
import time

import processing
import pytest
from qgis.core import QgsProcessingContext, QgsProcessingException

from conftest import SAMPLE
from helpers import Messages
from sfm_scenes import render_survey
from test_model_file import WIDTH, detections_and_roads

OSM = SAMPLE / "osm" / "dublin_tl_osm.gpkg"
#: the promptness a user expects of the cancel button (issue 10)
CANCEL_BOUND_S = 2.0



def run_and_cancel(algorithm, params, delay_s=None, at_progress=None):
    """Run `algorithm`, cancel it after delay_s from a timer thread (or, for a run too short to
    time, as soon as its progress reaches at_progress %); (result, seconds from the cancel to the
    return, log)."""
    feedback = Messages()
    cancelled_at = []

    def cancel():
        if not cancelled_at:
            cancelled_at.append(time.monotonic())
            feedback.cancel()

    if at_progress is not None:
        feedback.progressChanged.connect(lambda p: cancel() if p >= at_progress else None)
    timer = threading.Timer(delay_s if delay_s is not None else 1e6, cancel)
    timer.start()
    try:
        result = processing.run(algorithm, params, context=QgsProcessingContext(), feedback=feedback)
    finally:
        timer.cancel()
    returned = time.monotonic()
    assert cancelled_at, f"{algorithm} finished before the cancel: choose a larger input"
    assert isinstance(result, dict)
    assert not [t for t in feedback.text if "Traceback" in t], feedback.text
    return result, returned - cancelled_at[0], feedback.text


@pytest.fixture(scope="module")
def survey(tmp_path_factory, qgis_plugin):
    tmp = tmp_path_factory.mktemp("cancel")
    survey = render_survey(tmp / "panoramas", n=8, width=WIDTH)
    detections, _, _ = detections_and_roads(tmp, survey)
    cameras = processing.run("geotagger:importpanoramas", {"FOLDER": str(survey.folder), "CAMERAS": "memory:"},
                             context=QgsProcessingContext())["CAMERAS"]
    return tmp, cameras, detections


@pytest.mark.parametrize("delay_s", [1.0, 6.0])  # while reading, and in the intersections/ICM
def test_triangulate_100k_cancels_promptly(city_detections, tmp_path, delay_s):
    result, latency, log = run_and_cancel("geotagger:triangulate", {
        "INPUT": str(city_detections), "NODES": str(tmp_path / "nodes.gpkg"),
        "ASSETS": str(tmp_path / "assets.gpkg")}, delay_s)
    assert latency < CANCEL_BOUND_S and "ASSET_COUNT" not in result


def test_correctcameras_cancels_promptly(survey, tmp_path):
    _, cameras, _ = survey
    result, latency, _ = run_and_cancel("geotagger:correctcameras", {
        "INPUT": cameras, "MAX_FEATURES": 2000, "WORKSPACE": str(tmp_path / "ws"),
        "CAMERAS": "memory:", "CORRECTIONS": "memory:"}, 3.0)
    assert latency < CANCEL_BOUND_S and "REGISTERED" not in result
    assert not list(tmp_path.glob("ws/**/*.partial"))


def test_splitpanoramas_cancels_promptly(survey, tmp_path):
    _, cameras, _ = survey
    result, latency, _ = run_and_cancel("geotagger:splitpanoramas", {
        "INPUT": cameras, "OUTPUT_FOLDER": str(tmp_path / "views"), "VIEWS": "memory:"}, at_progress=1.0)
    assert latency < CANCEL_BOUND_S
    assert not list(tmp_path.glob("views/*.partial*"))  # every view written is complete


def test_mapprior_cancels_promptly(tmp_path, qgis_plugin):
    result, latency, _ = run_and_cancel("geotagger:mapprior", {
        "ROADS": f"{OSM}|layername=lines", "BUILDINGS": f"{OSM}|layername=multipolygons",
        "PRIOR": str(tmp_path / "prior.gpkg"), "HEATMAP": str(tmp_path / "heat.tif")}, 0.5)
    assert latency < CANCEL_BOUND_S
    assert not (tmp_path / "heat.tif").exists() or "HEATMAP" in result


def test_geotagobjects_cancels_promptly_in_its_first_child(survey, tmp_path):
    _, cameras, detections = survey
    result, latency, _ = run_and_cancel("geotagger:geotagobjects", {
        "CAMERAS": cameras, "DETECTIONS": str(detections), "CORRECTION": 2, "MAX_FEATURES": 2000,
        "WORKSPACE": str(tmp_path / "ws"), "ASSETS": "memory:", "NODES": "memory:"}, 3.0)
    assert latency < CANCEL_BOUND_S and "ASSETS" not in result and "ASSET_COUNT" not in result


def test_geotagobjects_stops_when_a_child_was_cancelled(survey, tmp_path):
    """A child cancelled from its own progress returns {}: geotagobjects stops there with what it
    has instead of failing on the missing keys."""
    _, cameras, detections = survey
    feedback = Messages()
    feedback.progressChanged.connect(lambda p: feedback.cancel() if p > 40 else None)  # in triangulate
    result = processing.run("geotagger:geotagobjects", {
        "CAMERAS": cameras, "DETECTIONS": str(detections), "CORRECTION": 0, "ASSETS": "memory:",
        "NODES": "memory:"}, context=QgsProcessingContext(), feedback=feedback)
    assert "ASSET_COUNT" not in result


def test_a_point_its_crs_cannot_transform_is_a_message(qgis_plugin):
    from helpers import point_layer

    layer = point_layer("EPSG:32629", [("bearing", float)], [(-6.26, 53.35, 10.0), (-6.25, 53.35, 20.0)])
    layer.startEditing()
    from qgis.core import QgsGeometry, QgsPointXY

    layer.changeGeometry(next(layer.getFeatures()).id(), QgsGeometry.fromPointXY(QgsPointXY(1e9, 1e9)))
    layer.commitChanges()
    with pytest.raises(QgsProcessingException, match="could not be transformed.*CRS"):
        processing.run("geotagger:triangulate", {"INPUT": layer, "BEARING_FIELD": "bearing", "NODES": "memory:",
                                                 "ASSETS": "memory:"}, context=QgsProcessingContext())


def test_a_missing_depth_folder_is_a_message(tmp_path, qgis_plugin):
    boxes = tmp_path / "boxes.csv"
    boxes.write_text("image,x_min,y_min,x_max,y_max,class\npano_v0.jpg,1,1,5,9,traffic light\n")
    from helpers import point_layer

    images = point_layer("EPSG:4326", [("pano_id", str), ("image", str), ("heading", float), ("width", int),
                                       ("height", int)], [(-6.26, 53.35, "pano", "pano.jpg", 0.0, 1024, 512)])
    with pytest.raises(QgsProcessingException, match="depth maps folder .* does not exist"):
        processing.run("geotagger:importdetections", {
            "DETECTIONS": str(boxes), "IMAGES": images, "DEPTH_FOLDER": str(tmp_path / "nowhere"),
            "OUTPUT": "memory:"}, context=QgsProcessingContext())
