"""geotagger:simulatedetections: a detector's output simulated from known objects and
cameras, to plan surveys and to test the method on real geometry."""
import numpy as np
from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterField,
    QgsProcessingParameterNumber,
    QgsWkbTypes,
)

from ..compat import FieldType
from ..core.synthetic import SimulationOptions, simulate_detections
from .base import GeotaggerAlgorithm
from .layers import PointTable, from_wgs84, make_fields, write_points

HELP = """Simulates what a detector and a depth network would report for known objects seen from known cameras, with a seed: survey planning, and the method tried on known geometry.

Each camera sees every object within MIN_RANGE to MAX_RANGE (no occlusion), misses a share of them and reports a few false detections, with bearing, depth and GPS noise; FALSE_RATE, GPS_CORRELATION and TWIN_RATE add what real surveys add.

OUTPUT: points at the reported camera positions, in the cameras' CRS, ready for Geotag objects from detections: camera_id, bearing (degrees clockwise from north), depth, object_id (NULL for a false detection), true_distance_m, and with DRIVE_FIELD sequence (the camera's drive).

The same input and SEED give the same output.
"""


class SimulateDetectionsAlgorithm(GeotaggerAlgorithm):
    NAME = "simulatedetections"
    DISPLAY_NAME = "Simulate detections from known objects"
    GROUP = "Evaluation"
    HELP = HELP

    OBJECTS = "OBJECTS"
    CAMERAS = "CAMERAS"
    DRIVE_FIELD = "DRIVE_FIELD"
    OUTPUT = "OUTPUT"
    DEFAULT_FIELDS = {DRIVE_FIELD: "sequence"}
    NUMBERS = (
        ("MAX_RANGE", "max_range_m", "Maximum range (m)", 25.0),
        ("MIN_RANGE", "min_range_m", "Minimum range (m)", 2.0),
        ("BEARING_SD", "bearing_sd_deg", "Bearing noise, standard deviation (degrees)", 1.0),
        ("DEPTH_SD", "depth_sd_fraction", "Depth noise, relative standard deviation", 0.15),
        ("DEPTH_SCALE", "depth_scale", "Depth scale (reported depth = scale × metres)", 1.0),
        ("GPS_SD", "gps_sd_m", "Camera GPS noise, standard deviation per axis (m)", 0.0),
        ("MISS_RATE", "miss_rate", "Share of visible objects missed", 0.1),
        ("FALSE_PER_CAMERA", "false_per_camera", "False detections per camera (mean)", 0.05),
        ("FALSE_RATE", "false_rate", "Share of all detections that are false (on top of the above)", 0.0),
        ("GPS_CORRELATION", "gps_correlation_m", "Correlation length of the GPS error along the drive (m; 0 = "
                                                  "independent per camera)", 0.0),
        ("TWIN_RATE", "twin_rate", "Share of objects that are two heads 0.3 m apart (one object)", 0.0),
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.OBJECTS, self.tr("True objects"), [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.CAMERAS, self.tr("Camera positions"), [QgsProcessing.TypeVectorPoint]))
        self.add_field_parameters(self.CAMERAS, (
            (self.DRIVE_FIELD, "Drive (capture sequence) field of the cameras [empty: sequence, when there is one]",
             QgsProcessingParameterField.Any),))
        for name, _, text, default in self.NUMBERS:
            self.addParameter(QgsProcessingParameterNumber(
                name, self.tr(text), QgsProcessingParameterNumber.Double, default, minValue=0.0))
        self.addParameter(QgsProcessingParameterNumber(
            "SEED", self.tr("Random seed"), QgsProcessingParameterNumber.Integer, 0, minValue=0))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT, self.tr("Simulated detections"), QgsProcessing.TypeVectorPoint))
        self.addOutput(QgsProcessingOutputNumber("DETECTIONS", self.tr("Detections")))
        self.describe_parameters({
            self.OBJECTS: "Where the objects are (points): survey planning, or a test of the method.",
            self.CAMERAS: "Where the cameras are (points).",
            self.DRIVE_FIELD: "The drive of each camera: correlated GPS errors (GPS_CORRELATION) follow each drive "
                              "apart; the detections carry it as sequence.",
            "MAX_RANGE": "Objects farther than this from a camera are not seen.",
            "MIN_RANGE": "Objects nearer than this to a camera are not seen.",
            "BEARING_SD": "The detector's bearing noise.",
            "DEPTH_SD": "The depth estimate's noise, relative to the distance.",
            "DEPTH_SCALE": "Depths are reported as scale × metres (a detector's relative depths).",
            "GPS_SD": "The cameras' GPS noise: each camera's detections share its error.",
            "MISS_RATE": "The share of the visible objects a detector misses.",
            "FALSE_PER_CAMERA": "False detections per camera, on average.",
            "FALSE_RATE": "A further share of all detections that are false.",
            "GPS_CORRELATION": "How far along the drive the GPS error stays alike (0: independent per camera).",
            "TWIN_RATE": "The share of objects that are two heads 0.3 m apart (as traffic lights often are).",
            "SEED": "The random seed: the same input and seed give the same detections.",
            self.OUTPUT: "The detections at their cameras: bearing, depth, the object seen (NULL: false) and its "
                         "true distance.",
        })

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        (objects,) = self.read_points(parameters, (self.OBJECTS,), context, feedback)
        source = self.source_or_raise(parameters, self.CAMERAS, context)
        i_drive = self.field_index(parameters, context, source, self.DRIVE_FIELD, "drive", False)
        cameras = PointTable(source, context, feedback, (i_drive,))
        if cameras.skipped_geometry:
            feedback.reportError(f"{self.CAMERAS}: skipped {cameras.skipped_geometry} feature(s) without a single "
                                 "point.")
        if len(cameras) == 0:
            raise QgsProcessingException("The camera layer has no point features.")
        drive = cameras.drives(i_drive)
        options = SimulationOptions(
            seed=self.parameterAsInt(parameters, "SEED", context),
            **{attr: self.parameterAsDouble(parameters, name, context)
               for name, attr, _, _ in self.NUMBERS})
        det = simulate_detections(cameras.lon, cameras.lat, objects.lon, objects.lat, options,
                                  None if drive is None else np.unique(drive, return_inverse=True)[1])

        fields = make_fields((("camera_id", FieldType.LongLong), ("bearing", FieldType.Double),
                              ("depth", FieldType.Double), ("object_id", FieldType.LongLong),
                              ("true_distance_m", FieldType.Double))
                             + ((("sequence", FieldType.String),) if drive is not None else ()))
        sink, dest = self.sink_or_raise(parameters, self.OUTPUT, context, fields, QgsWkbTypes.Point, cameras.crs)
        object_fid = np.where(det.object >= 0, objects.fid[np.maximum(det.object, 0)] if len(objects) else -1, -1)
        columns = [cameras.fid[det.camera].tolist(), det.bearing.tolist(), det.depth.tolist(),
                   [None if o < 0 else o for o in object_fid.tolist()], det.true_distance_m.tolist()]
        if drive is not None:
            columns.append(drive[det.camera].tolist())
        rows = zip(*columns)
        write_points(sink, fields, det.lon, det.lat, rows, from_wgs84(cameras.crs, context), feedback, (50.0, 100.0))
        feedback.pushInfo(f"{len(det)} detection(s) from {len(cameras)} camera(s), "
                          f"{int((det.object < 0).sum())} of them false.")
        return {self.OUTPUT: dest, "DETECTIONS": len(det)}
