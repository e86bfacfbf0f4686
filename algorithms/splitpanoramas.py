"""geotagger:splitpanoramas: equirectangular panoramas → rectilinear (pinhole) views, as
JPEG files and a point layer describing them."""
import math
import os
from dataclasses import dataclass, field
from typing import NamedTuple, Optional

from qgis.core import (
    QgsFeature,
    QgsFeatureRequest,
    QgsFeatureSink,
    QgsGeometry,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFolderDestination,
    QgsProcessingParameterNumber,
    QgsWkbTypes,
)

from ..compat import FieldType
from ..core import panorama
from ..core.images import read_image, safe_name, write_jpeg
from ..core.progress import Cancelled
from ..dependencies import require
from .base import CameraFields, GeotaggerAlgorithm, style_on_load
from .layers import is_blank, make_fields, single_point, to_float

HELP = """Cuts each 360° panorama of a cameras layer into N_VIEWS rectilinear (pinhole) views, for detectors and Structure from Motion that expect ordinary photos.

Outputs: the views as <pano_id>_v<i>.jpg in OUTPUT_FOLDER, and VIEWS, one point per view (pano_id, view_index, yaw, bearing, fov_deg, focal_px, width, height, image, pano_width), which Import detections takes. A panorama whose image is missing, unreadable or not twice as wide as high is skipped and counted (SKIPPED).

Conventions: headings in degrees clockwise from true north of the centre column; column x of a W-wide panorama looks at heading + ((x + 0.5)/W − 0.5)·360. View i looks at yaw i·360/n right of the heading, level: cam_from_pano = R_y(−yaw), focal f = (w/2)/tan(fov/2), the top-left pixel centre at (0.5, 0.5) (COLMAP's).

Needs OpenCV (opencv-python-headless).
"""

VIEW_FIELDS = (
    ("pano_id", FieldType.String),
    ("view_index", FieldType.Int),
    ("yaw", FieldType.Double),
    ("bearing", FieldType.Double),
    ("fov_deg", FieldType.Double),
    ("focal_px", FieldType.Double),
    ("width", FieldType.Int),
    ("height", FieldType.Int),
    ("image", FieldType.String),
    ("pano_width", FieldType.Int),
)

class CameraColumns(NamedTuple):
    """The field indices of a cameras layer (−1: no such field)."""

    pano_id: int
    image: int
    heading: int


@dataclass
class ViewOptions:
    """How the panoramas are cut: n views of fov_deg each, the same views for every panorama
    with a fixed size, the remap tables shared by panoramas of one size, the JPEG quality."""

    n_views: int
    fov_deg: float
    fixed_views: Optional[list]
    jpeg_quality: int
    tables: panorama.RemapTables = field(default_factory=panorama.RemapTables)


@dataclass
class Panorama:
    """A panorama read and cut: its id, the stem of its views' file names, its width, heading
    (NaN: unknown) and point (None: no single point), its views and their pixels."""

    pano_id: str
    stem: str
    width: int
    heading: float
    point: object
    views: list
    crops: list


class SkippedPanorama(Exception):
    """A panorama that cannot be split, with the reason (said to the user, never raised out)."""

    def __init__(self, label, reason):
        super().__init__(reason)
        self.label = label


class SplitPanoramasAlgorithm(CameraFields, GeotaggerAlgorithm):
    NAME = "splitpanoramas"
    DISPLAY_NAME = "Split panoramas into rectilinear views"
    GROUP = "Cameras"
    HELP = HELP

    INPUT = "INPUT"
    N_VIEWS = "N_VIEWS"
    FOV = "FOV"
    VIEW_SIZE = "VIEW_SIZE"
    OUTPUT_FOLDER = "OUTPUT_FOLDER"
    JPEG_QUALITY = "JPEG_QUALITY"
    VIEWS = "VIEWS"


    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.INPUT, self.tr("Cameras (one point per panorama)"), [QgsProcessing.TypeVectorPoint]))
        self.add_camera_field_parameters()
        integer = QgsProcessingParameterNumber.Integer
        self.addParameter(QgsProcessingParameterNumber(
            self.N_VIEWS, self.tr("Number of views per panorama"), integer, 8, minValue=1, maxValue=360))
        self.addParameter(QgsProcessingParameterNumber(
            self.FOV, self.tr("Horizontal field of view of a view (degrees)"),
            QgsProcessingParameterNumber.Double, 90.0, minValue=1.0, maxValue=179.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.VIEW_SIZE, self.tr("View size in pixels [0: panorama width × fov / 360]"), integer, 0,
            minValue=0, maxValue=16384))
        self.addParameter(QgsProcessingParameterNumber(
            self.JPEG_QUALITY, self.tr("JPEG quality"), integer, 92, minValue=1, maxValue=100))
        self.addParameter(QgsProcessingParameterFolderDestination(
            self.OUTPUT_FOLDER, self.tr("Output folder for the views")))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.VIEWS, self.tr("Views"), QgsProcessing.TypeVectorPoint))
        self.addOutput(QgsProcessingOutputNumber("PANORAMAS", self.tr("Panoramas split")))
        self.addOutput(QgsProcessingOutputNumber("SKIPPED", self.tr("Panoramas skipped")))
        self.describe_parameters({
            **CameraFields.PARAMETER_HELP,
            self.INPUT: "The panoramas' cameras (Import panoramas' output): one equirectangular image each.",
            self.N_VIEWS: "Views per panorama, evenly spaced in yaw (view 0 along the heading).",
            self.FOV: "Each view's horizontal field of view: 90° views of 8 overlap by 45°.",
            self.VIEW_SIZE: "Each view's size; 0: about the panorama's own resolution (width × fov / 360).",
            self.JPEG_QUALITY: "The views' JPEG quality.",
            self.OUTPUT_FOLDER: "Where the views go, named <pano_id>_v<i>.jpg.",
            self.VIEWS: "One point per view: its panorama, yaw, bearing, field of view, focal length and file.",
        }, (self.VIEW_SIZE, self.JPEG_QUALITY))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        """Check the parameters, then each panorama: read it, cut its views, write them and their
        features; a panorama that cannot be used is skipped with a message."""
        require("cv2")  # before any work: the message says what to install
        source = self.source_or_raise(parameters, self.INPUT, context)
        if QgsWkbTypes.geometryType(source.wkbType()) != QgsWkbTypes.PointGeometry:
            raise QgsProcessingException(
                f"'{source.sourceName()}' is not a point layer "
                f"({QgsWkbTypes.displayString(source.wkbType())}).")
        columns = CameraColumns(*(self.field_index(parameters, context, source, name, label, required) for
                                  name, label, required in ((self.PANO_ID_FIELD, "panorama id", True),
                                                            (self.IMAGE_FIELD, "image path", True),
                                                            (self.HEADING_FIELD, "heading", False))))
        if columns.heading < 0:
            feedback.reportError("The input layer has no heading field: every bearing will be NULL.")
        cut = self._view_options(parameters, context)
        folder = self.parameterAsString(parameters, self.OUTPUT_FOLDER, context)
        if not folder:
            raise QgsProcessingException("No output folder given.")
        folder = os.path.abspath(folder)
        os.makedirs(folder, exist_ok=True)
        layer_dir = self._input_folder(parameters, context)

        fields = make_fields(VIEW_FIELDS)
        sink, dest = self.sink_or_raise(parameters, self.VIEWS, context, fields, QgsWkbTypes.Point,
                                        source.sourceCrs())
        self.written(self.OUTPUT_FOLDER, folder)
        request = QgsFeatureRequest().setSubsetOfAttributes([i for i in columns if i >= 0])
        total = source.featureCount()
        used_names = {}
        done = skipped = n_written = no_point = 0
        for n, feature in enumerate(source.getFeatures(request)):
            if feedback.isCanceled():  # the views written so far are complete, and in the layer
                raise Cancelled()
            try:
                pano = self._read_panorama(feature, columns, used_names, layer_dir, cut)
            except SkippedPanorama as exc:
                skipped += 1
                feedback.reportError(f"Skipped panorama {exc.label}: {exc}.")
                continue
            used_names[pano.stem] = pano.pano_id
            no_point += pano.point is None
            n_written += self._write_views(pano, folder, cut.jpeg_quality, sink, fields)
            done += 1
            if total > 0:
                feedback.setProgress(100.0 * (n + 1) / total)

        if no_point:
            feedback.reportError(
                f"{no_point} panorama(s) have no single point geometry: their views have none either.")
        feedback.pushInfo(f"{n_written} view(s) of {done} panorama(s) written to {folder}; "
                          f"{skipped} panorama(s) skipped.")
        style_on_load(context, dest, "views")
        return {self.VIEWS: dest, self.OUTPUT_FOLDER: folder, "PANORAMAS": done, "SKIPPED": skipped}

    def _view_options(self, parameters, context):
        """The ViewOptions of the parameters (N_VIEWS and FOV checked)."""
        n_views = self.parameterAsInt(parameters, self.N_VIEWS, context)
        fov = self.parameterAsDouble(parameters, self.FOV, context)
        view_size = self.parameterAsInt(parameters, self.VIEW_SIZE, context)
        if view_size > 0:
            fixed = panorama.views(n_views, fov, view_size, view_size)
        else:
            fixed = None
            panorama.views(n_views, fov, pano_width=360)  # validates n and fov
        return ViewOptions(n_views, fov, fixed, self.parameterAsInt(parameters, self.JPEG_QUALITY, context))

    def _read_panorama(self, feature, columns, used_names, layer_dir, cut):
        """The Panorama of a camera feature, cut into its views; SkippedPanorama (with the reason)
        when its id is empty or its views' names are taken, or its image is missing or not a
        panorama."""
        pano_id = feature.attribute(columns.pano_id)
        raw_path = feature.attribute(columns.image)
        label = f"'{pano_id}'" if not is_blank(pano_id) else f"feature {feature.id()}"
        if is_blank(pano_id):
            raise SkippedPanorama(label, "its panorama id is empty")
        pano_id = str(pano_id)
        stem = safe_name(pano_id)
        if stem in used_names:
            raise SkippedPanorama(label, f"its file names would clash with those of panorama '{used_names[stem]}' "
                                         f"(the same id, or the same after replacing unsafe characters)")
        if is_blank(raw_path):
            raise SkippedPanorama(label, "its image path is empty")
        path = self._resolve(str(raw_path), layer_dir)
        if not os.path.isfile(path):
            raise SkippedPanorama(label, f"the image '{path}' does not exist")
        image = read_image(path)
        if image is None:
            raise SkippedPanorama(label, f"the image '{path}' cannot be read (not an image OpenCV can decode)")
        width = image.shape[1]
        try:
            pano_views = cut.fixed_views or panorama.views(cut.n_views, cut.fov_deg, pano_width=width)
            crops = panorama.split_panorama(image, pano_views, cut.tables)
        except ValueError as exc:
            raise SkippedPanorama(label, f"'{path}': {exc}") from exc
        heading = to_float(feature.attribute(columns.heading)) if columns.heading >= 0 else float("nan")
        return Panorama(pano_id, stem, width, heading, single_point(feature.geometry()), pano_views, crops)

    @staticmethod
    def _write_views(pano, folder, quality, sink, fields):
        """Write a panorama's views (JPEG, never half-written) and their features; how many."""
        geometry = QgsGeometry.fromPointXY(pano.point) if pano.point is not None else QgsGeometry()
        features = []
        for view, crop in zip(pano.views, pano.crops):
            target = os.path.join(folder, f"{pano.stem}_v{view.index}.jpg")
            write_jpeg(target, crop, quality)
            bearing = None if not math.isfinite(pano.heading) else float((pano.heading + view.yaw_deg) % 360.0)
            f = QgsFeature(fields)
            f.setGeometry(geometry)
            f.setAttributes([pano.pano_id, view.index, view.yaw_deg, bearing, view.fov_deg,
                             view.focal_px, view.width, view.height, target, pano.width])
            features.append(f)
        sink.addFeatures(features, QgsFeatureSink.FastInsert)
        return len(features)

    def _input_folder(self, parameters, context):
        """The folder of a file-based input layer (relative image paths are taken from there)."""
        layer = self.parameterAsVectorLayer(parameters, self.INPUT, context)
        if layer is None or layer.providerType() != "ogr":
            return None
        path = layer.source().split("|")[0]
        return os.path.dirname(os.path.abspath(path)) if os.path.isfile(path) else None

    @staticmethod
    def _resolve(path, layer_dir):
        path = os.path.expanduser(path)
        if os.path.isabs(path):
            return path
        if layer_dir is not None and os.path.exists(os.path.join(layer_dir, path)):
            return os.path.join(layer_dir, path)
        return os.path.abspath(path)
