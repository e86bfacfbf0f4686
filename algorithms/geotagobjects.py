"""geotagger:geotagobjects: the whole method in one algorithm — camera correction, MRF
geotagging and the OpenStreetMap refinement — as child algorithms."""
import numpy as np
from qgis.core import (
    QgsProcessing,
    QgsProcessingOutputNumber,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
)

from .base import ChildRunner, ClassesAndNoise, GeotaggerAlgorithm, default_of, style_on_load
from .correctcameras import MODES, CorrectCamerasAlgorithm
from .layers import gpkg_table
from .triangulate import TriangulateAlgorithm

#: CORRECTION i > 0 is correctcameras' MODE i − 1.
CORRECTIONS = ("None (raw metadata)", *MODES)

HELP = """Geotags objects from street-view panoramas in one step: Correct camera positions and headings → Geotag objects from detections → Build a map prior → Refine assets, run as child algorithms.

Use it when the CAMERAS (Import panoramas) and the DETECTIONS (pano_id, column, optional depth; e.g. Import detections) are ready; run the steps one by one to tune each.

CORRECTION: none, position only (τ) or position and heading (R and τ), as in the paper's Table 1; ROADS and BUILDINGS (optional; an OSM file's layers are enough) give the map prior.

Outputs: CORRECTED_CAMERAS, CORRECTIONS, NODES, SITES, ASSETS, REFINED_ASSETS and ELLIPSES; the assets carry their class and uncertainty (sd_major_m, sd_minor_m, orientation_deg, confidence). With GEOPACKAGE every layer goes into that one file.
"""

#: Each parameter's own help: what it is and why one would change it.
PARAMETER_HELP = {
    "CAMERAS": "The panoramas' cameras (pano_id, image, heading), e.g. from Import panoramas.",
    "DETECTIONS": "A table of detections: pano_id, column (the pixel column in its panorama) and optionally depth.",
    "ROADS": "Road lines for the map prior (an OSM file's lines layer is enough).",
    "BUILDINGS": "Building polygons for the map prior (an OSM file's multipolygons layer is enough).",
    "CORRECTION": "None: the raw metadata; τ: positions corrected by SfM; R and τ: positions and headings.",
    "GPS_SIGMA": "How far the metadata's positions are off: the correction's prior, and the rays' camera noise "
                 "without a correction.",
    "HEADING_SIGMA": "How far the metadata's headings are off: the correction's prior, and the rays' bearing noise "
                     "without a heading correction.",
    "MAX_FEATURES": "SIFT features per image of the correction: more register more cameras, and take longer.",
    "WORKSPACE": "The correction's workspace: a second run on the same images reuses its features and matches.",
    "MAX_DISTANCE": "Objects farther than this from a camera are not looked for.",
    "SEED": "The random seed of every step: the same input and seed give the same output.",
    "METHOD": "multiview (tracks of all the rays of each asset, least squares) or paper (the MRF), for the "
              "triangulation and the refinement.",
    "GEOPACKAGE": "Every output layer as a table of this one GeoPackage (cameras, corrections, nodes, sites, "
                  "assets, prior, refined_assets, ellipses).",
    "CORRECTED_CAMERAS": "The cameras after the correction (written when a correction runs).",
    "CORRECTIONS": "A line from each raw to each corrected camera position.",
    "NODES": "paper: every admissible intersection and its label; multiview: one node per asset.",
    "SITES": "One point per ray of an asset: what evidence and the report read.",
    "ASSETS": "The geotagged objects, with their class and uncertainty.",
    "REFINED_ASSETS": "The assets moved off roads and walls by the map prior (written when roads or buildings "
                      "are given).",
    "ELLIPSES": "The 95 % error ellipse of each final asset (polygons).",
}


class GeotagObjectsAlgorithm(ClassesAndNoise, GeotaggerAlgorithm):
    NAME = "geotagobjects"
    DISPLAY_NAME = "Geotag objects from street-view panoramas"
    HELP = HELP

    CAMERAS = "CAMERAS"
    DETECTIONS = "DETECTIONS"
    ROADS = "ROADS"
    BUILDINGS = "BUILDINGS"
    CORRECTION = "CORRECTION"
    GPS_SIGMA = "GPS_SIGMA"
    HEADING_SIGMA = "HEADING_SIGMA"
    MAX_FEATURES = "MAX_FEATURES"
    WORKSPACE = "WORKSPACE"
    MAX_DISTANCE = "MAX_DISTANCE"
    SEED = "SEED"
    METHOD = "METHOD"
    GEOPACKAGE = "GEOPACKAGE"
    OUTPUTS = (("CORRECTED_CAMERAS", "Corrected cameras", QgsProcessing.TypeVectorPoint, "cameras"),
               ("CORRECTIONS", "Corrections", QgsProcessing.TypeVectorLine, "corrections"),
               ("NODES", "MRF nodes", QgsProcessing.TypeVectorPoint, "nodes"),
               ("SITES", "Sites (one per ray; the rays of the assets)", QgsProcessing.TypeVectorPoint, "sites"),
               ("ASSETS", "Assets", QgsProcessing.TypeVectorPoint, "assets"),
               ("REFINED_ASSETS", "Assets refined by the map prior", QgsProcessing.TypeVectorPoint,
                "refined_assets"),
               ("ELLIPSES", "Error ellipses (95 %) of the final assets", QgsProcessing.TypeVectorPolygon,
                "ellipses"))

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.CAMERAS, self.tr("Cameras (pano_id, image, heading)"), [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.DETECTIONS, self.tr("Detections (pano_id, column, depth)"), [QgsProcessing.TypeVector]))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.ROADS, self.tr("Roads (lines)"), [QgsProcessing.TypeVectorLine], optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.BUILDINGS, self.tr("Buildings (polygons)"), [QgsProcessing.TypeVectorPolygon], optional=True))
        self.addParameter(QgsProcessingParameterEnum(
            self.CORRECTION, self.tr("Camera correction"), list(CORRECTIONS), defaultValue=2))
        double = QgsProcessingParameterNumber.Double
        integer = QgsProcessingParameterNumber.Integer
        # the children's parameters with the children's own defaults
        correct = lambda name: default_of(CorrectCamerasAlgorithm, name)  # noqa: E731
        self.addParameter(QgsProcessingParameterNumber(
            self.GPS_SIGMA, self.tr("GPS error of the metadata (m)"), double, correct("GPS_SIGMA"), minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.HEADING_SIGMA, self.tr("Heading error of the metadata (degrees)"), double, correct("HEADING_SIGMA"),
            minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_FEATURES, self.tr("Features per image"), integer, correct("MAX_FEATURES"), minValue=100))
        self.addParameter(QgsProcessingParameterFile(
            self.WORKSPACE, self.tr("SfM workspace folder [empty: a temporary one]"),
            QgsProcessingParameterFile.Folder, optional=True))
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_DISTANCE, self.tr("Maximum distance from a camera to an object (m)"), double,
            default_of(TriangulateAlgorithm, "MAX_DISTANCE"), minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.SEED, self.tr("Random seed"), integer, default_of(TriangulateAlgorithm, "SEED"), minValue=0))
        self.add_method_parameter()
        self.addParameter(QgsProcessingParameterFileDestination(
            self.GEOPACKAGE, self.tr("Write every layer to this GeoPackage"), "GeoPackage (*.gpkg)",
            optional=True, createByDefault=False))
        for name, text, kind, _ in self.OUTPUTS:
            self.addParameter(QgsProcessingParameterFeatureSink(name, self.tr(text), kind, optional=True))
        self.addOutput(QgsProcessingOutputNumber("ASSET_COUNT", self.tr("Assets")))
        self.addOutput(QgsProcessingOutputNumber("REGISTERED", self.tr("Registered cameras")))
        self.describe_parameters(PARAMETER_HELP, (self.MAX_FEATURES, self.SEED))

    #: The group geotagobjects loads its layers into, in base.LAYER_ORDER.
    GROUP_NAME = "Geotagged objects"

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        try:
            self._run_chain(parameters, context, feedback)
        finally:  # after the children, finished or cancelled: their styles, one group, in order
            for name, _, _, table in self.OUTPUTS:
                if name in self._partial:
                    style = {"refined_assets": "assets", "corrected_cameras": "cameras"}.get(table, table)
                    style_on_load(context, self._partial[name], style, self.GROUP_NAME, table)
        return dict(self._partial)

    def _run_chain(self, parameters, context, feedback):
        """Run the children, recording each output as it is written (self.written): a cancel
        keeps those of the steps already finished."""
        correction = self.parameterAsEnum(parameters, self.CORRECTION, context)
        has_prior = any(self.parameterAsSource(parameters, n, context) is not None
                        for n in (self.ROADS, self.BUILDINGS))
        gpkg = self.parameterAsFileOutput(parameters, self.GEOPACKAGE, context) \
            if parameters.get(self.GEOPACKAGE) else None
        tables = {name: table for name, _, _, table in self.OUTPUTS}

        def destination(name, table=None):
            if gpkg:
                return gpkg_table(gpkg, table or tables[name])
            return parameters.get(name) or QgsProcessing.TEMPORARY_OUTPUT

        runner = ChildRunner(context, feedback, (1 if correction else 0) + 1 + (2 if has_prior else 0))
        number = lambda name: self.parameterAsDouble(parameters, name, context)  # noqa: E731
        whole = lambda name: self.parameterAsInt(parameters, name, context)  # noqa: E731
        method = self.parameterAsEnum(parameters, self.METHOD, context)
        cameras = parameters[self.CAMERAS]
        if correction:
            res = runner.run("geotagger:correctcameras", {
                "INPUT": cameras, "MODE": correction - 1, "GPS_SIGMA": number(self.GPS_SIGMA),
                "HEADING_SIGMA": number(self.HEADING_SIGMA), "MAX_FEATURES": whole(self.MAX_FEATURES),
                "WORKSPACE": parameters.get(self.WORKSPACE), "SEED": whole(self.SEED),
                "CAMERAS": destination("CORRECTED_CAMERAS"), "CORRECTIONS": destination("CORRECTIONS")})
            for name, key in (("CORRECTED_CAMERAS", "CAMERAS"), ("CORRECTIONS", "CORRECTIONS"),
                              ("REGISTERED", "REGISTERED")):
                self.written(name, res[key])
            cameras = res["CAMERAS"]
        wants_ellipses = bool(gpkg or parameters.get("ELLIPSES"))
        # the noise the rays carry, from what is known of the metadata: without a correction the GPS error
        # (GPS_SIGMA) and the heading error (HEADING_SIGMA, on top of ~1° of the detector's bearing); with τ only
        # the headings' error; with R and τ triangulate's defaults (1°, 1 m)
        heading = number(self.HEADING_SIGMA)
        noise = {}
        if correction < 2:
            noise["BEARING_SD"] = float(np.hypot(heading, 1.0))
        if correction == 0:
            noise["CAMERA_SD"] = number(self.GPS_SIGMA)
        tri_params = {
            "INPUT": parameters[self.DETECTIONS], "CAMERAS": cameras, "MAX_DISTANCE": number(self.MAX_DISTANCE),
            "SEED": whole(self.SEED), "METHOD": method, **noise,
            "NODES": destination("NODES"), "SITES": destination("SITES"), "ASSETS": destination("ASSETS")}
        if wants_ellipses and not has_prior:
            tri_params["ELLIPSES"] = destination("ELLIPSES")
        tri = runner.run("geotagger:triangulate", tri_params)
        for name in ("NODES", "SITES", "ASSETS", "ASSET_COUNT", "ELLIPSES"):
            if name in tri:
                self.written(name, tri[name])
        if has_prior:
            prior = runner.run("geotagger:mapprior", {
                "ROADS": parameters.get(self.ROADS), "BUILDINGS": parameters.get(self.BUILDINGS),
                "PRIOR": gpkg_table(gpkg, "prior") if gpkg else QgsProcessing.TEMPORARY_OUTPUT})
            ref_params = {"SITES": tri["SITES"], "PRIOR": prior["PRIOR"], "ASSETS": destination("REFINED_ASSETS"),
                          "METHOD": method, **noise}
            if wants_ellipses:
                ref_params["ELLIPSES"] = destination("ELLIPSES")
            ref = runner.run("geotagger:refineassets", ref_params)
            self.written("REFINED_ASSETS", ref["ASSETS"])
            if "ELLIPSES" in ref:
                self.written("ELLIPSES", ref["ELLIPSES"])
        elif parameters.get("REFINED_ASSETS"):
            feedback.reportError("No roads or buildings were given: there are no refined assets.")
        if gpkg:
            feedback.pushInfo(f"Every layer is in {gpkg}.")

    def checkParameterValues(self, parameters, context):  # noqa: N802
        if not parameters.get(self.CAMERAS) or not parameters.get(self.DETECTIONS):
            return False, self.tr("CAMERAS and DETECTIONS are needed.")
        return super().checkParameterValues(parameters, context)
