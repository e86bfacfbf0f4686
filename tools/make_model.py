#!/usr/bin/python3
"""Write resources/models/geotag_from_panoramas.model3: importpanoramas → correctcameras →
triangulate → mapprior → refineassets, the paper's whole chain for the model builder.

Run with QGIS's Python: QT_QPA_PLATFORM=offscreen /usr/bin/python3 tools/make_model.py
(tools/bootstrap.py makes the plugin importable).
"""
import os
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "resources" / "models" / "geotag_from_panoramas.model3"


def child(model, alg_id, child_id, sources, outputs=(), x=0):
    """A child as the model builder adds one: the given sources, every other parameter at its
    default, and model outputs for `outputs` (name → description)."""
    from qgis.core import (QgsProcessingModelChildAlgorithm, QgsProcessingModelChildParameterSource,
                           QgsProcessingModelOutput)
    from qgis.PyQt.QtCore import QPointF

    c = QgsProcessingModelChildAlgorithm(alg_id)
    c.setChildId(child_id)
    c.setPosition(QPointF(200 + 250 * x, 300))
    for definition in c.algorithm().parameterDefinitions():
        name = definition.name()
        if name in sources:
            c.addParameterSources(name, [sources[name]])
        elif definition.defaultValue() is not None and not definition.isDestination():
            c.addParameterSources(name, [QgsProcessingModelChildParameterSource.fromStaticValue(
                definition.defaultValue())])
    outs = {}
    for name, description in dict(outputs).items():
        out = QgsProcessingModelOutput(description)
        out.setChildOutputName(name)
        out.setChildId(child_id)
        out.setPosition(QPointF(200 + 250 * x, 450))
        outs[description] = out
    c.setModelOutputs(outs)
    model.addChildAlgorithm(c)


def build():
    from qgis.core import (QgsProcessing, QgsProcessingModelAlgorithm, QgsProcessingModelChildParameterSource,
                           QgsProcessingModelParameter, QgsProcessingParameterFeatureSource,
                           QgsProcessingParameterFile, QgsProcessingParameterNumber)
    from qgis.PyQt.QtCore import QPointF

    model = QgsProcessingModelAlgorithm("Geotag objects from panoramas", "Street Asset Geotagger",
                                        "geotag_from_panoramas")
    params = (
        (QgsProcessingParameterFile("panoramas", "Folder of panoramas (JPEG with GPS and heading)",
                                    QgsProcessingParameterFile.Folder), 0),
        (QgsProcessingParameterFeatureSource("detections", "Detections (pano_id, column, depth)",
                                             [QgsProcessing.TypeVector]), 1),
        (QgsProcessingParameterFeatureSource("roads", "Roads (lines, e.g. an OSM file's lines layer)",
                                             [QgsProcessing.TypeVectorLine]), 2),
        (QgsProcessingParameterNumber("gps_sigma", "GPS error of the metadata (m)",
                                      QgsProcessingParameterNumber.Double, 2.0, minValue=0.01), 3),
    )
    for definition, x in params:
        p = QgsProcessingModelParameter(definition.name())
        p.setPosition(QPointF(200 + 250 * x, 100))
        model.addModelParameter(definition, p)
    param = QgsProcessingModelChildParameterSource.fromModelParameter
    output = QgsProcessingModelChildParameterSource.fromChildOutput
    child(model, "geotagger:importpanoramas", "import", {"FOLDER": param("panoramas")}, x=0)
    child(model, "geotagger:correctcameras", "correct",
          {"INPUT": output("import", "CAMERAS"), "GPS_SIGMA": param("gps_sigma")},
          {"CAMERAS": "Corrected cameras", "CORRECTIONS": "Corrections"}, x=1)
    child(model, "geotagger:triangulate", "triangulate",
          {"INPUT": param("detections"), "CAMERAS": output("correct", "CAMERAS")},
          {"ASSETS": "Assets", "SITES": "Sites"}, x=2)
    child(model, "geotagger:mapprior", "prior", {"ROADS": param("roads")}, x=3)
    child(model, "geotagger:refineassets", "refine",
          {"SITES": output("triangulate", "SITES"), "PRIOR": output("prior", "PRIOR")},
          {"ASSETS": "Refined assets"}, x=4)
    ok, errors = model.validate()
    if not ok:
        raise SystemExit("invalid model:\n" + "\n".join(errors))
    MODEL.parent.mkdir(parents=True, exist_ok=True)
    if not model.toFile(str(MODEL)):
        raise SystemExit(f"cannot write {MODEL}")
    return MODEL


def main():
    import bootstrap

    bootstrap.import_package()
    from street_asset_geotagger.testing.headless import start_qgis

    app, plugin = start_qgis()  # noqa: F841 (kept alive while the model is built)
    print(build())
    return 0


if __name__ == "__main__":
    sys.exit(main())
