"""geotagger:geotagobjects: the whole chain in one algorithm, on rendered panoramas."""
import numpy as np
import processing
import pytest
from qgis.core import QgsVectorLayer

from helpers import layer_points_wgs84
from sfm_scenes import FRAME, render_survey
from test_model_file import WIDTH, detections_and_roads


@pytest.fixture(scope="module")
def scene(tmp_path_factory, qgis_plugin):
    from qgis.core import QgsProcessingContext

    tmp = tmp_path_factory.mktemp("geotag")
    survey = render_survey(tmp / "panoramas", n=8, width=WIDTH, gps_sd=1.0, heading_sd=5.0, seed=3)
    detections, roads, street = detections_and_roads(tmp, survey)
    cameras = processing.run("geotagger:importpanoramas", {"FOLDER": str(survey.folder), "CAMERAS": "memory:"},
                             context=QgsProcessingContext())["CAMERAS"]
    return tmp, survey, cameras, QgsVectorLayer(str(detections), "detections", "ogr"), roads, street


def median_error(layer, survey, street):
    lon, lat, _ = layer_points_wgs84(layer)
    x, y = FRAME.to_local(lon, lat)
    seen = [p for p in street.objects
            if np.min(np.hypot(survey.true_xy[:, 0] - p[0], survey.true_xy[:, 1] - p[1])) < 25]
    return float(np.median([np.min(np.hypot(x - px, y - py)) for px, py in seen]))


def test_one_geopackage_and_the_correction_helps(scene, context):
    tmp, survey, cameras, detections, roads, street = scene
    gpkg = tmp / "all.gpkg"
    res = processing.run("geotagger:geotagobjects", {
        "CAMERAS": cameras, "DETECTIONS": detections, "ROADS": str(roads), "CORRECTION": 2,
        "GPS_SIGMA": 1.0, "MAX_FEATURES": 2000, "WORKSPACE": str(tmp / "ws"), "GEOPACKAGE": str(gpkg),
        "METHOD": 1}, context=context)
    assert res["REGISTERED"] == 8 and res["ASSET_COUNT"] > 0
    for table in ("cameras", "corrections", "nodes", "sites", "assets", "prior", "refined_assets", "ellipses"):
        layer = QgsVectorLayer(f"{gpkg}|layername={table}", table, "ogr")
        assert layer.isValid() and layer.featureCount() > 0, table
    corrected = median_error(QgsVectorLayer(f"{gpkg}|layername=assets", "a", "ogr"), survey, street)
    refined = QgsVectorLayer(f"{gpkg}|layername=refined_assets", "r", "ogr")
    assert "shift_m" in refined.fields().names()

    raw = processing.run("geotagger:geotagobjects", {
        "CAMERAS": cameras, "DETECTIONS": detections, "CORRECTION": 0, "METHOD": 1,
        "ASSETS": "memory:", "NODES": "memory:"}, context=context)
    assert "CORRECTED_CAMERAS" not in raw and "REFINED_ASSETS" not in raw
    uncorrected = median_error(context.getMapLayer(raw["ASSETS"]) if isinstance(raw["ASSETS"], str)
                               else raw["ASSETS"], survey, street)
    # rays from 1 m-off GPS and 5°-off headings land far off; from corrected cameras closer (what
    # is left is mostly the offset, rotation and scale that registering 8 cameras over 35 m to
    # noisy GPS leaves: testing.reference.registration_floor). METHOD paper (1), as this test was written for: the
    # multiview method adjusts the cameras' independent GPS errors itself and, told GPS_SIGMA and
    # HEADING_SIGMA, reaches 0.44 m from the raw metadata here, while the registration's common error of
    # the corrected cameras (0.76 m) is beyond any per-camera adjustment
    assert corrected < 1.5 and corrected < 0.8 * uncorrected
    print(f"\nmedian asset error: raw metadata {uncorrected:.2f} m, R and τ corrected {corrected:.2f} m")


def test_loaded_outputs_are_styled_in_one_group_in_order(scene, qgis_app):
    """Run from the toolbox (outputs loaded): every layer in the group 'Geotagged objects', assets
    and ellipses on top, nodes below, each with its style."""
    from qgis.core import QgsProcessing, QgsProject

    from conftest import REPO

    tmp, survey, cameras, detections, roads, street = scene
    project = QgsProject.instance()
    project.clear()
    out = {name: QgsProcessing.TEMPORARY_OUTPUT for name in ("NODES", "ASSETS", "REFINED_ASSETS", "ELLIPSES")}
    processing.runAndLoadResults("geotagger:geotagobjects", {
        "CAMERAS": cameras, "DETECTIONS": detections, "ROADS": str(roads), "CORRECTION": 0, **out})
    group = project.layerTreeRoot().findGroup("Geotagged objects")
    assert group is not None
    layers = [node.layer() for node in group.findLayers()]
    styles = []
    for layer in layers:
        for style in ("assets", "ellipses", "nodes"):
            reference = QgsVectorLayer(layer.source(), "reference", layer.providerType())
            reference.loadNamedStyle(str(REPO / "resources" / "styles" / f"{style}.qml"))
            if layer.renderer().dump() == reference.renderer().dump():
                styles.append(style)
                break
    assert len(layers) == 4 and styles == ["assets", "assets", "ellipses", "nodes"], \
        (styles, [x.name() for x in layers])
    assert not [n for n in project.layerTreeRoot().findLayers() if n.parent() != group]
    project.clear()
