"""The algorithms chained in a Processing model, as the model builder makes them."""
import processing
import sys

from qgis.core import (
    QgsProcessingModelAlgorithm,
    QgsProcessingModelChildParameterSource,
    QgsProcessingModelParameter,
    QgsProcessingParameterFeatureSource,
)

from conftest import REPO, SAMPLE

sys.path.insert(0, str(REPO / "tools"))
from make_model import child  # noqa: E402 (the model builder's way of adding a child)


def test_simulate_triangulate_refine_evaluate_as_a_model(context, tmp_path):
    model = QgsProcessingModelAlgorithm("geotag lights", "tests")
    for name in ("lights", "cameras", "roads"):
        model.addModelParameter(QgsProcessingParameterFeatureSource(name, name),
                                QgsProcessingModelParameter(name))
    param = QgsProcessingModelChildParameterSource.fromModelParameter
    output = QgsProcessingModelChildParameterSource.fromChildOutput
    value = QgsProcessingModelChildParameterSource.fromStaticValue
    child(model, "geotagger:simulatedetections", "simulate",
          {"OBJECTS": param("lights"), "CAMERAS": param("cameras"), "GPS_SD": value(1.0)})
    child(model, "geotagger:mapprior", "prior", {"ROADS": param("roads")})
    child(model, "geotagger:triangulate", "triangulate",
          {"INPUT": output("simulate", "OUTPUT"), "PRIOR": output("prior", "PRIOR")},
          {"ASSETS": "triangulate_ASSETS"})
    child(model, "geotagger:evaluate", "evaluate",
          {"PREDICTED": output("triangulate", "ASSETS"), "GROUND_TRUTH": param("lights")},
          {"METRICS": "evaluate_METRICS"})
    assert model.validate()[0], model.validate()[1]
    path = tmp_path / "geotag.model3"
    assert model.toFile(str(path))

    loaded = QgsProcessingModelAlgorithm()
    assert loaded.fromFile(str(path))
    osm = SAMPLE / "osm" / "dublin_tl_osm.gpkg"
    res = processing.run(loaded, {
        "lights": str(SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson"),
        "cameras": str(SAMPLE / "dublin_tl" / "panoramas_2015.geojson"),
        "roads": f"{osm}|layername=lines",
        "triangulate:triangulate_ASSETS": str(tmp_path / "assets.gpkg"),
        "evaluate:evaluate_METRICS": str(tmp_path / "metrics.gpkg"),
    }, context=context)
    from qgis.core import QgsVectorLayer

    assets = QgsVectorLayer(res["triangulate:triangulate_ASSETS"], "a", "ogr")
    metrics = QgsVectorLayer(res["evaluate:evaluate_METRICS"], "m", "ogr")
    assert assets.isValid() and assets.featureCount() > 150
    assert "shift_m" in assets.fields().names()
    row = next(metrics.getFeatures())
    # issue 12's targets for the multiview default: precision ≥ 0.90 at recall ≥ 0.95
    assert row["n_actual"] == 192 and row["recall"] > 0.95 and row["precision"] >= 0.90
