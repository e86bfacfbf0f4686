"""The algorithms chained in a Processing model, as the model builder makes them."""
import processing
from qgis.core import (
    QgsProcessingModelAlgorithm,
    QgsProcessingModelChildAlgorithm,
    QgsProcessingModelChildParameterSource,
    QgsProcessingModelOutput,
    QgsProcessingModelParameter,
    QgsProcessingParameterFeatureSource,
)

from conftest import SAMPLE


def child(model, alg_id, child_id, sources, outputs=()):
    """A child algorithm as the model builder adds one: the given sources, and every other
    parameter at its default value."""
    c = QgsProcessingModelChildAlgorithm(alg_id)
    c.setChildId(child_id)
    for definition in c.algorithm().parameterDefinitions():
        name = definition.name()
        if name in sources:
            c.addParameterSources(name, [sources[name]])
        elif definition.defaultValue() is not None and not definition.isDestination():
            c.addParameterSources(name, [QgsProcessingModelChildParameterSource.fromStaticValue(
                definition.defaultValue())])
    outs = {}
    for name in outputs:
        out = QgsProcessingModelOutput(f"{child_id}_{name}")
        out.setChildOutputName(name)
        out.setChildId(child_id)
        outs[f"{child_id}_{name}"] = out
    c.setModelOutputs(outs)
    model.addChildAlgorithm(c)
    return c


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
          {"INPUT": output("simulate", "OUTPUT"), "PRIOR": output("prior", "PRIOR")}, ("ASSETS",))
    child(model, "geotagger:evaluate", "evaluate",
          {"PREDICTED": output("triangulate", "ASSETS"), "GROUND_TRUTH": param("lights")}, ("METRICS",))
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
    assert row["n_actual"] == 192 and row["recall"] > 0.95
