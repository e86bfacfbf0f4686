"""geotagger:splitpanoramas: equirectangular panoramas → rectilinear (pinhole) views, as
JPEG files and a point layer describing them."""
import math
import os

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

HELP = """Cuts each 360° panorama of a cameras layer into rectilinear (pinhole) views, for detectors and Structure from Motion that expect ordinary photos.

Input: a point layer of cameras (as written by "Import panoramas"), one feature per panorama at the camera position, with a panorama id, the path of its equirectangular image (absolute, or relative to the layer's folder) and its heading (compass degrees clockwise from true north of the panorama's centre column; NULL if unknown).

Conventions. Column x (its centre at x + 0.5) of a W-wide panorama looks at bearing heading + ((x + 0.5)/W − 0.5)·360, row y of an H-high one at pitch (0.5 − (y + 0.5)/H)·180 (up positive); an equirectangular panorama has W = 2·H. The panorama frame is the camera frame (COLMAP/OpenCV: x right, y down, z forward) of a virtual level camera looking at the centre column. View i of n looks at yaw i·360/n degrees right of the heading (view 0 along the heading), level, with the rotation cam_from_pano = R_y(−yaw) (pycolmap's virtual rotations with pitch 0). Each view is a pinhole camera without distortion, principal point at the image centre, focal length f = (w/2)/tan(fov/2) pixels (fov is horizontal); view pixel (u, v) has the ray ((u + 0.5 − w/2)/f, (v + 0.5 − h/2)/f, 1), COLMAP's convention with the top-left pixel centre at (0.5, 0.5). Views are sampled bilinearly, wrapping across the panorama's seam.

View size: 0 (the default) makes views of width panorama width × fov/360 (rounded to an even number), square; otherwise the views are that many pixels wide and high.

Output files: <output folder>/<pano_id>_v<i>.jpg (characters other than letters, digits, '.', '-' and '_' in the id become '_'); each is written under a temporary name and renamed, so a cancel never leaves a half-written view.

Output layer Views: one point per view at the camera position, in the input CRS: pano_id, view_index, yaw (degrees relative to the heading), bearing (heading + yaw, compass degrees; NULL when the heading is NULL), fov_deg, focal_px, width, height, image (absolute path of the view), pano_width (the panorama's width in pixels, for pixel columns).

A panorama whose image is missing or unreadable, or not twice as wide as high (a perspective photo), or whose id is empty or repeated, is skipped with an error message naming it, and counted (SKIPPED). Needs OpenCV (opencv-python-headless) in the plugin's dependency folder.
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

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        cv2 = require("cv2")
        source = self.source_or_raise(parameters, self.INPUT, context)
        if QgsWkbTypes.geometryType(source.wkbType()) != QgsWkbTypes.PointGeometry:
            raise QgsProcessingException(
                f"'{source.sourceName()}' is not a point layer "
                f"({QgsWkbTypes.displayString(source.wkbType())}).")
        i_id = self.field_index(parameters, context, source, self.PANO_ID_FIELD, "panorama id", True)
        i_image = self.field_index(parameters, context, source, self.IMAGE_FIELD, "image path", True)
        i_heading = self.field_index(parameters, context, source, self.HEADING_FIELD, "heading", False)
        if i_heading < 0:
            feedback.reportError("The input layer has no heading field: every bearing will be NULL.")
        n_views = self.parameterAsInt(parameters, self.N_VIEWS, context)
        fov = self.parameterAsDouble(parameters, self.FOV, context)
        view_size = self.parameterAsInt(parameters, self.VIEW_SIZE, context)
        quality = self.parameterAsInt(parameters, self.JPEG_QUALITY, context)
        if view_size > 0:
            fixed_views = panorama.views(n_views, fov, view_size, view_size)
        else:
            fixed_views = None
            panorama.views(n_views, fov, pano_width=360)  # validates n and fov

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

        indices = [i for i in (i_id, i_image, i_heading) if i >= 0]
        request = QgsFeatureRequest().setSubsetOfAttributes(indices)
        total = source.featureCount()
        tables = panorama.RemapTables()
        jpeg_params = [cv2.IMWRITE_JPEG_QUALITY, quality]
        used_names = {}
        done = skipped = n_written = no_point = 0
        for n, feature in enumerate(source.getFeatures(request)):
            if feedback.isCanceled():  # the views written so far are complete, and in the layer
                raise Cancelled()
            pano_id = feature.attribute(i_id)
            raw_path = feature.attribute(i_image)
            label = f"'{pano_id}'" if not is_blank(pano_id) else f"feature {feature.id()}"

            def skip(reason):
                nonlocal skipped
                skipped += 1
                feedback.reportError(f"Skipped panorama {label}: {reason}.")

            if is_blank(pano_id):
                skip("its panorama id is empty")
                continue
            pano_id = str(pano_id)
            stem = safe_name(pano_id)
            if stem in used_names:
                skip(f"its file names would clash with those of panorama '{used_names[stem]}' "
                     f"(the same id, or the same after replacing unsafe characters)")
                continue
            if is_blank(raw_path):
                skip("its image path is empty")
                continue
            path = self._resolve(str(raw_path), layer_dir)
            if not os.path.isfile(path):
                skip(f"the image '{path}' does not exist")
                continue
            image = read_image(path)
            if image is None:
                skip(f"the image '{path}' cannot be read (not an image OpenCV can decode)")
                continue
            height, width = image.shape[:2]
            try:
                pano_views = fixed_views or panorama.views(n_views, fov, pano_width=width)
                crops = panorama.split_panorama(image, pano_views, tables)
            except ValueError as exc:
                skip(f"'{path}': {exc}")
                continue
            del image
            used_names[stem] = pano_id

            heading = to_float(feature.attribute(i_heading)) if i_heading >= 0 else float("nan")
            point = single_point(feature.geometry())
            if point is None:
                no_point += 1
            geometry = QgsGeometry.fromPointXY(point) if point is not None else QgsGeometry()
            features = []
            for view, crop in zip(pano_views, crops):
                target = os.path.join(folder, f"{stem}_v{view.index}.jpg")
                self._write_view(cv2, target, crop, jpeg_params)
                bearing = None if not math.isfinite(heading) else float((heading + view.yaw_deg) % 360.0)
                f = QgsFeature(fields)
                f.setGeometry(geometry)
                f.setAttributes([pano_id, view.index, view.yaw_deg, bearing, view.fov_deg,
                                 view.focal_px, view.width, view.height, target, width])
                features.append(f)
            sink.addFeatures(features, QgsFeatureSink.FastInsert)
            n_written += len(features)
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

    @staticmethod
    def _write_view(cv2, target, image, jpeg_params):
        """Write a view under a temporary name and rename it into place (never half-written)."""
        write_jpeg(target, image, jpeg_params[1])
