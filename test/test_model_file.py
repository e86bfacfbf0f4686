"""resources/models/geotag_from_panoramas.model3 run by the real qgis_process: panoramas →
corrected cameras → assets → refined assets."""
import csv
import json

import numpy as np

from conftest import REPO
from sfm_scenes import FRAME, render_survey
from street_asset_geotagger.testing import render
from street_asset_geotagger.testing.survey import detected_columns
from street_asset_geotagger.testing.headless import QgisProcess

MODEL = REPO / "resources" / "models" / "geotag_from_panoramas.model3"
WIDTH = 1024


def detections_and_roads(tmp_path, survey):
    """What a detector would report: the poles' pixel columns in each panorama (from the true
    poses), and the street's centre line as the road layer."""
    scene = render.default_scene(seed=0, length_m=5.0 * (len(survey.images) + 1))
    rows = [row[:3] for row in detected_columns(survey, FRAME, scene.objects)]
    path = tmp_path / "detections.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["pano_id", "column", "depth"])
        w.writerows(rows)
    llon, llat = FRAME.to_lonlat(scene.centreline[:, 0], scene.centreline[:, 1])
    roads = tmp_path / "roads.geojson"
    roads.write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {"highway": "residential"},
        "geometry": {"type": "LineString", "coordinates": [[float(a), float(b)] for a, b in zip(llon, llat)]}}]}))
    return path, roads, scene


def test_model_file_is_shipped():
    assert MODEL.is_file(), "resources/models/geotag_from_panoramas.model3 is missing: run tools/make_model.py"


def test_model_runs_the_whole_chain_in_qgis_process(tmp_path):
    survey = render_survey(tmp_path / "panoramas", n=8, width=WIDTH)
    detections, roads, scene = detections_and_roads(tmp_path, survey)
    qp = QgisProcess(tmp_path / "qgis")
    out = {"Corrected cameras": tmp_path / "cameras.gpkg", "Refined assets": tmp_path / "refined.gpkg",
           "Assets": tmp_path / "assets.gpkg", "Sites": tmp_path / "sites.gpkg",
           "Corrections": tmp_path / "corrections.gpkg"}
    params = {"panoramas": survey.folder, "detections": detections,
              "roads": roads, "gps_sigma": 2.0}
    params.update({f"{child}:{name}": path for (child, name), path in zip(
        (("correct", "Corrected cameras"), ("refine", "Refined assets"), ("triangulate", "Assets"),
         ("triangulate", "Sites"), ("correct", "Corrections")), out.values())})
    res = qp.run(str(MODEL), **params)
    assert all(p.exists() for p in out.values()), res
    from qgis.core import QgsVectorLayer

    from helpers import layer_points_wgs84

    cams = QgsVectorLayer(str(out["Corrected cameras"]), "c", "ogr")
    assert cams.featureCount() == 8 and all(f["registered"] for f in cams.getFeatures())
    refined = QgsVectorLayer(str(out["Refined assets"]), "r", "ogr")
    lon, lat, attrs = layer_points_wgs84(refined)
    x, y = FRAME.to_local(lon, lat)
    seen = [p for p in scene.objects if np.min(np.hypot(survey.true_xy[:, 0] - p[0], survey.true_xy[:, 1] - p[1])) < 25]
    errors = [np.min(np.hypot(x - px, y - py)) for px, py in seen]
    assert np.median(errors) < 1.0 and "shift_m" in attrs[0]
