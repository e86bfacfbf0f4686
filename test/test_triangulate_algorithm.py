"""geotagger:triangulate through processing.run, on real layers and files."""
import math

import numpy as np
import pytest
import processing
from qgis.core import (
    QgsFeatureRequest,
    QgsProcessingException,
    QgsProcessingFeedback,
    QgsVectorLayer,
    QgsWkbTypes,
)

from helpers import SCENE_FIELDS, Messages, layer_points_wgs84, objects_lonlat, point_layer, scene_rows
from street_asset_geotagger.core.geodesy import ellipsoidal_distance


def run(params, context, feedback=None):
    base = {"NODES": "memory:", "ASSETS": "memory:", "METHOD": 1}  # paper: today's results, reproduced
    base.update(params)
    return processing.run("geotagger:triangulate", base, context=context, feedback=feedback)


def nearest_errors(assets, truth_lon, truth_lat):
    lon, lat, _ = layer_points_wgs84(assets)
    return np.array([ellipsoidal_distance(lon, lat, tl, tt).min() for tl, tt in zip(truth_lon, truth_lat)])


def test_scene_gives_both_objects_with_documented_fields(context):
    layer = point_layer("EPSG:4326", SCENE_FIELDS, scene_rows())
    res = run({"INPUT": layer}, context)
    nodes, assets = res["NODES"], res["ASSETS"]
    assert nodes.fields().names() == ["node_id", "ray_a", "ray_b", "dist_a", "dist_b", "label", "cluster_id"]
    assert assets.fields().names() == ["asset_id", "n_views", "n_sites", "spread_m", "shift_m",
                                       "weight_sum", "zero_weight", "class", "sd_major_m", "sd_minor_m",
                                       "orientation_deg", "confidence", "n_rays", "residual", "prior_shift_m"]
    assert assets.wkbType() == QgsWkbTypes.Point and nodes.crs().authid() == "EPSG:4326"
    assert res["DETECTIONS"] == 8 and res["SKIPPED"] == 0
    assert res["ASSET_COUNT"] == assets.featureCount() == 2
    assert res["NODE_COUNT"] == nodes.featureCount()
    tlon, tlat = objects_lonlat()
    assert nearest_errors(assets, tlon, tlat).max() < 0.01
    fids = {f.id() for f in layer.getFeatures()}
    for f in nodes.getFeatures():
        assert f["ray_a"] in fids and f["ray_b"] in fids and f["ray_a"] != f["ray_b"]
        assert 0 < f["dist_a"] <= 25 and 0 < f["dist_b"] <= 25
        if f["label"] == 0:
            assert f["cluster_id"] is None or f.attribute("cluster_id") == None  # noqa: E711 (QVariant NULL)
        else:
            assert f["cluster_id"] in (1, 2)
    for a in assets.getFeatures():
        assert a["n_views"] == 4 and a["n_sites"] == 4 and a["spread_m"] < 0.01


@pytest.mark.parametrize("crs", ["EPSG:3857", "EPSG:2157", "EPSG:32629"])
def test_projected_crs_gives_the_same_answer_as_geographic(context, crs):
    ref = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, scene_rows())}, context)
    other = run({"INPUT": point_layer(crs, SCENE_FIELDS, scene_rows())}, context)
    assert other["ASSETS"].crs().authid() == crs
    lon1, lat1, _ = layer_points_wgs84(ref["ASSETS"])
    lon2, lat2, _ = layer_points_wgs84(other["ASSETS"])
    assert len(lon1) == len(lon2) == 2
    assert ellipsoidal_distance(lon1, lat1, lon2, lat2).max() < 0.01


def test_geopackage_output_round_trip(context, tmp_path):
    gpkg = tmp_path / "out.gpkg"
    res = run({"INPUT": point_layer("EPSG:2157", SCENE_FIELDS, scene_rows()),
               "NODES": f"ogr:dbname='{gpkg}' table=\"nodes\" (geom)",
               "ASSETS": f"ogr:dbname='{gpkg}' table=\"assets\" (geom)"}, context)
    nodes = QgsVectorLayer(f"{gpkg}|layername=nodes", "n", "ogr")
    assets = QgsVectorLayer(f"{gpkg}|layername=assets", "a", "ogr")
    assert nodes.isValid() and assets.isValid()
    assert nodes.featureCount() == res["NODE_COUNT"] and assets.featureCount() == 2
    assert assets.crs().authid() == "EPSG:2157"
    assert "label" in nodes.fields().names() and "n_views" in assets.fields().names()
    positive = sum(1 for _ in nodes.getFeatures(QgsFeatureRequest().setFilterExpression('"label" = 1')))
    assert positive == res["POSITIVE_NODES"] > 0


def test_missing_bearing_field_is_a_clear_error(context):
    layer = point_layer("EPSG:4326", [("azimuth", float)], [(-6.26, 53.35, 10.0)])
    with pytest.raises(QgsProcessingException, match="no bearing field 'bearing'"):
        run({"INPUT": layer}, context)


def test_explicit_depth_field_must_exist_but_default_may_be_absent(context):
    rows = [r[:3] + r[4:] for r in scene_rows()]
    layer = point_layer("EPSG:4326", [("bearing", float), ("camera_id", str)], rows)
    with pytest.raises(QgsProcessingException, match="no depth field 'range'"):
        run({"INPUT": layer, "DEPTH_FIELD": "range"}, context)
    res = run({"INPUT": layer}, context)  # default 'depth' absent: rays without depth term
    assert res["ASSET_COUNT"] == 2


def test_empty_layer_gives_empty_outputs(context):
    layer = point_layer("EPSG:4326", SCENE_FIELDS, [])
    res = run({"INPUT": layer}, context)
    assert res["DETECTIONS"] == 0 and res["ASSET_COUNT"] == 0
    assert res["NODES"].featureCount() == 0 and res["ASSETS"].featureCount() == 0


def test_null_and_nan_bearings_and_geometries_are_skipped_and_counted(context):
    rows = scene_rows()
    bad = [(rows[0][0], rows[0][1], None, 5.0, "cam0"),
           (rows[0][0], rows[0][1], math.nan, 5.0, "cam0"),
           (None, None, 30.0, 5.0, "cam0")]
    feedback = QgsProcessingFeedback()
    errors = []
    feedback.reportError = lambda msg, fatal=False: errors.append(msg)
    res = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, rows + bad)}, context, feedback)
    assert res["DETECTIONS"] == 8 and res["SKIPPED"] == 3 and res["ASSET_COUNT"] == 2
    assert any("2 detection(s) whose bearing is NULL" in e for e in errors)
    assert any("1 detection(s) without a single point" in e for e in errors)


def test_bearings_outside_0_360_are_taken_modulo_360(context):
    rows = scene_rows()
    shifted = [(lon, lat, b + (360.0 if i % 2 else -720.0), d, c) for i, (lon, lat, b, d, c) in enumerate(rows)]
    a = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, rows)}, context)
    b = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, shifted)}, context)
    lon1, lat1, _ = layer_points_wgs84(a["ASSETS"])
    lon2, lat2, _ = layer_points_wgs84(b["ASSETS"])
    assert ellipsoidal_distance(lon1, lat1, lon2, lat2).max() < 1e-6


def test_cameras_by_position_without_camera_id(context):
    rows = [r[:4] for r in scene_rows()]
    layer = point_layer("EPSG:4326", SCENE_FIELDS[:2], rows)
    res = run({"INPUT": layer}, context)
    assert res["ASSET_COUNT"] == 2
    # one camera id for all: rays of one camera never intersect, so no node at all
    same = point_layer("EPSG:4326", SCENE_FIELDS, [r[:4] + ("one",) for r in rows])
    assert run({"INPUT": same}, context)["NODE_COUNT"] == 0


def test_depth_scale_converts_depth_units(context):
    rows = scene_rows()
    decimetres = [(lon, lat, b, d * 10.0, c) for lon, lat, b, d, c in rows]
    a = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, rows), "ICM_ITERATIONS": 3}, context)
    b = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, decimetres), "DEPTH_SCALE": 0.1,
             "ICM_ITERATIONS": 3}, context)
    labels = lambda r: [f["label"] for f in r["NODES"].getFeatures()]  # noqa: E731
    assert labels(a) == labels(b)
    # unscaled decimetres disagree with every intersection: far fewer positive nodes
    c = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, decimetres), "ICM_ITERATIONS": 3}, context)
    assert c["POSITIVE_NODES"] < a["POSITIVE_NODES"]


def test_same_seed_same_output_and_parameters_are_validated(context):
    from street_asset_geotagger.core.synthetic import SimulationOptions, simulate_detections
    from helpers import FRAME

    xs = np.arange(0, 200, 7.0)
    clon, clat = FRAME.to_lonlat(xs, np.zeros_like(xs))
    olon, olat = FRAME.to_lonlat(np.arange(5, 200, 25.0), np.full(8, 6.0))
    det = simulate_detections(clon, clat, olon, olat, SimulationOptions(gps_sd_m=1.0, seed=3))
    rows = list(zip(det.lon, det.lat, det.bearing, det.depth, det.camera.astype(str)))
    layer = point_layer("EPSG:4326", SCENE_FIELDS, rows)
    a = run({"INPUT": layer, "SEED": 7}, context)
    b = run({"INPUT": layer, "SEED": 7}, context)
    la = [(f["node_id"], f["label"], f["cluster_id"]) for f in a["NODES"].getFeatures()]
    lb = [(f["node_id"], f["label"], f["cluster_id"]) for f in b["NODES"].getFeatures()]
    assert la == lb and a["ASSET_COUNT"] == b["ASSET_COUNT"]
    with pytest.raises(QgsProcessingException, match="sum to at most 1"):
        run({"INPUT": layer, "DEPTH_WEIGHT": 0.7, "MULTIVIEW_WEIGHT": 0.6}, context)
    with pytest.raises(QgsProcessingException, match="maximum camera separation must exceed"):
        run({"INPUT": layer, "MIN_CAMERA_SEPARATION": 5, "MAX_CAMERA_SEPARATION": 2}, context)


def test_cancel_is_honoured_and_writes_nothing(context, tmp_path):
    from street_asset_geotagger.core.synthetic import SimulationOptions, simulate_detections
    from helpers import FRAME

    xs = np.arange(0, 3000, 5.0)
    clon, clat = FRAME.to_lonlat(xs, np.zeros_like(xs))
    olon, olat = FRAME.to_lonlat(np.arange(0, 3000, 4.0), np.tile([7.0, -7.0], 375))
    det = simulate_detections(clon, clat, olon, olat, SimulationOptions(seed=1))
    rows = list(zip(det.lon, det.lat, det.bearing, det.depth, det.camera.astype(str)))
    layer = point_layer("EPSG:4326", SCENE_FIELDS, rows)
    feedback = QgsProcessingFeedback()
    seen = []

    def cancel_in_icm(progress):
        seen.append(progress)
        if progress > 20:
            feedback.cancel()

    feedback.progressChanged.connect(cancel_in_icm)
    out = tmp_path / "nodes.gpkg"
    res = run({"INPUT": layer, "NODES": str(out), "ASSETS": str(tmp_path / "assets.gpkg")}, context, feedback)
    assert feedback.isCanceled()
    assert "ASSET_COUNT" not in res
    assert not out.exists()
    assert max(seen) < 80  # stopped before writing began


def _cameras_and_column_detections(heading_offset=0.0):
    """A cameras layer (pano_id, heading, width) and a table of detections (pano_id, column,
    depth) for the helpers' scene, seen in 2048-px panoramas with heading 30° + offset."""
    from qgis.core import QgsFeature, QgsField
    from street_asset_geotagger.compat import FieldType

    from street_asset_geotagger.core.panorama import bearing_to_column

    width, heading = 2048, 30.0
    rows = scene_rows()
    cam_rows = {}
    for lon, lat, _, _, cam in rows:
        cam_rows[cam] = (lon, lat, cam, heading + heading_offset, width)
    cameras = point_layer("EPSG:4326", [("pano_id", str), ("heading", float), ("width", int)],
                          list(cam_rows.values()), "cameras")
    table = QgsVectorLayer("None", "detections", "memory")
    table.dataProvider().addAttributes([QgsField("pano_id", FieldType.String), QgsField("column", FieldType.Double),
                                        QgsField("depth", FieldType.Double)])
    table.updateFields()
    feats = []
    for _, _, bearing, depth, cam in rows:
        f = QgsFeature(table.fields())
        f.setAttributes([cam, float(bearing_to_column(bearing, width, heading)), depth])
        feats.append(f)
    extra = QgsFeature(table.fields())
    extra.setAttributes(["not_a_camera", 100.0, 5.0])
    feats.append(extra)
    table.dataProvider().addFeatures(feats)
    return cameras, table


def test_detections_by_panorama_column_use_the_cameras_heading(context):
    cameras, table = _cameras_and_column_detections()
    res = run({"INPUT": table, "CAMERAS": cameras}, context)
    assert res["DETECTIONS"] == 8 and res["SKIPPED"] == 1 and res["ASSET_COUNT"] == 2
    tlon, tlat = objects_lonlat()
    assert nearest_errors(res["ASSETS"], tlon, tlat).max() < 0.05
    assert res["ASSETS"].crs().authid() == "EPSG:4326"
    # a heading 3° off turns every ray: the objects, 8–12 m from the cameras, are then placed
    # d·sin 3° ≈ 0.4–0.65 m off; both are still found (at most one fragment each)
    turned, _ = _cameras_and_column_detections(heading_offset=3.0)
    moved = run({"INPUT": table, "CAMERAS": turned}, context)
    assert 2 <= moved["ASSET_COUNT"] <= 4
    errors = nearest_errors(moved["ASSETS"], tlon, tlat)
    assert errors.min() > 0.2 and errors.max() < 1.0


def test_a_drive_field_named_is_read_from_the_cameras_or_refused_when_in_neither(context):
    cameras, table = _cameras_and_column_detections()
    from qgis.core import QgsField
    from street_asset_geotagger.compat import FieldType

    plain = processing.run("geotagger:triangulate", {"INPUT": table, "CAMERAS": cameras, "NODES": "memory:",
                                                     "ASSETS": "memory:"}, context=context)
    layer = cameras.clone()
    layer.dataProvider().addAttributes([QgsField("run", FieldType.String)])
    layer.updateFields()
    ids = [f.id() for f in layer.getFeatures()]  # two drives, every other camera
    layer.dataProvider().changeAttributeValues({i: {layer.fields().indexOf("run"): f"r{k % 2}"}
                                                for k, i in enumerate(ids)})
    feedback = Messages()
    res = processing.run("geotagger:triangulate", {"INPUT": table, "CAMERAS": layer, "DRIVE_FIELD": "run",
                                                   "NODES": "memory:", "ASSETS": "memory:"},
                         context=context, feedback=feedback)
    assert any(m.startswith("2 drive(s)") for m in feedback.text), feedback.text
    # the drives change the ellipses only: the same assets at the same places
    assert ([f.geometry().asPoint() for f in res["ASSETS"].getFeatures()]
            == [f.geometry().asPoint() for f in plain["ASSETS"].getFeatures()])
    with pytest.raises(QgsProcessingException, match="Neither the detections nor the cameras have the drive field"):
        run({"INPUT": table, "CAMERAS": cameras, "DRIVE_FIELD": "run"}, context)


def test_cameras_layer_without_heading_is_refused(context):
    _, table = _cameras_and_column_detections()
    bare = point_layer("EPSG:4326", [("pano_id", str)], [(-6.26, 53.35, "cam0")])
    with pytest.raises(QgsProcessingException, match="pano_id, heading and width"):
        run({"INPUT": table, "CAMERAS": bare}, context)


def test_outputs_loaded_in_qgis_get_their_styles(qgis_app):
    """Loaded as the Processing dialog loads them, nodes are drawn by label and assets sized by
    n_views (resources/styles)."""
    from qgis.core import QgsProject, QgsSymbolLayer

    layer = point_layer("EPSG:4326", SCENE_FIELDS, scene_rows())
    res = processing.runAndLoadResults("geotagger:triangulate", {
        "INPUT": layer, "NODES": "TEMPORARY_OUTPUT", "ASSETS": "TEMPORARY_OUTPUT"})
    project = QgsProject.instance()
    nodes = project.mapLayer(res["NODES"]) if isinstance(res["NODES"], str) else res["NODES"]
    assets = project.mapLayer(res["ASSETS"]) if isinstance(res["ASSETS"], str) else res["ASSETS"]
    try:
        assert nodes.renderer().type() == "categorizedSymbol"
        assert nodes.renderer().classAttribute() == "label"
        size = assets.renderer().symbol().symbolLayer(0).dataDefinedProperties().property(
            QgsSymbolLayer.PropertySize)
        assert "n_views" in size.expressionString()
    finally:
        project.removeMapLayers([nodes.id(), assets.id()])
