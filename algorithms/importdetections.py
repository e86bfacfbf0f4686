"""geotagger:importdetections: a detector's boxes (YOLO, COCO, CSV) → the detections layer
triangulate takes."""
import os

import numpy as np
from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFile,
    QgsProcessingParameterMatrix,
    QgsProcessingParameterNumber,
    QgsProcessingParameterString,
    QgsWkbTypes,
)

from ..core.detections import (DEFAULT_CLASS_HEIGHTS, DEFAULT_CLASS_MAP, FORMATS, DetectionFileError,
                               ImageGeometry, box_depth_median, image_key, import_boxes,
                               parse_class_heights, read_boxes)
from ..core.metadata import EQUIRECTANGULAR
from ..core.panorama import pano_width_of_view
from ..core.progress import Cancelled
from .base import GeotaggerAlgorithm, style_on_load
from .layers import PointTable, from_wgs84, is_blank, is_null, make_fields, to_float, write_points
from .schemas import DETECTION_FIELDS

HELP = """Turns the boxes an object detector found in the panoramas (or in their views from Split panoramas into views) into the detections layer that Geotag objects from detections (triangulate) takes.

Reads a COCO JSON file, a CSV of boxes (image, x_min, y_min, x_max, y_max, class[, score, depth]) or a folder of YOLO txt files; the boxes are joined to the IMAGES layer by image file name.

OUTPUT: one point per detection at its camera: pano_id, view, image, column (pixel column of the box centre in the W-wide equirectangular panorama), bearing (compass degrees), class, label, score, depth (metres: from the file, a depth map, or the box height and CLASS_HEIGHTS), depth_source, the box, edge_cut, merged.

Boxes of an unknown image, outside their image or below MIN_SCORE are skipped and counted (SKIPPED).
"""


def parse_class_map(text):
    """'a=b;c=d' → {a: b, c: d}, on top of the COCO defaults."""
    out = dict(DEFAULT_CLASS_MAP)
    for part in (text or "").split(";"):
        if not part.strip():
            continue
        if "=" not in part:
            raise QgsProcessingException(f"Class map entry '{part.strip()}' is not 'label=class'.")
        label, cls = (p.strip() for p in part.split("=", 1))
        if not label or not cls:
            raise QgsProcessingException(f"Class map entry '{part.strip()}' is not 'label=class'.")
        out[label] = cls
    return out


class ImportDetectionsAlgorithm(GeotaggerAlgorithm):
    NAME = "importdetections"
    DISPLAY_NAME = "Import detections from a detector's output"
    HELP = HELP

    DETECTIONS = "DETECTIONS"
    YOLO_FOLDER = "YOLO_FOLDER"
    FORMAT = "FORMAT"
    IMAGES = "IMAGES"
    CLASS_MAP = "CLASS_MAP"
    CLASS_HEIGHTS = "CLASS_HEIGHTS"
    MIN_SCORE = "MIN_SCORE"
    MERGE_ANGLE = "MERGE_ANGLE"
    DEPTH_FOLDER = "DEPTH_FOLDER"
    OUTPUT = "OUTPUT"
    FORMAT_CHOICES = ("Automatic (by extension)", "YOLO txt", "COCO JSON", "CSV of boxes")

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFile(
            self.DETECTIONS, self.tr("Detections file (COCO .json or .csv)"), optional=True,
            fileFilter="Detections (*.json *.csv *.tsv *.txt)"))
        self.addParameter(QgsProcessingParameterFile(
            self.YOLO_FOLDER, self.tr("or a folder of YOLO .txt files"), QgsProcessingParameterFile.Folder,
            optional=True))
        self.addParameter(QgsProcessingParameterEnum(
            self.FORMAT, self.tr("Format"), list(self.FORMAT_CHOICES), defaultValue=0))
        self.add_common_parameters(min_score=0.0)
        self.describe_parameters({
            self.DETECTIONS: "A detector's boxes: a COCO results JSON (or dataset) or a CSV of image, box and class.",
            self.YOLO_FOLDER: "Or a folder of YOLO txt files, one per image (class cx cy w h [score], normalised).",
            self.FORMAT: "The file's format; automatic: from its extension and content.",
        })

    #: The help of the parameters add_common_parameters adds.
    COMMON_HELP = {
        "IMAGES": "The images the boxes are on: Split panoramas' views (boxes on 90° views) or panorama cameras.",
        "CLASS_MAP": "Detector label → asset class, 'label=class' pairs separated by ';'.",
        "CLASS_HEIGHTS": "Each class's real height (m): a box's height then gives its depth.",
        "MIN_SCORE": "Boxes scored lower are dropped.",
        "MERGE_ANGLE": "Boxes of one class in two views of a panorama whose bearings differ by at most this are "
                       "one object seen through the views' overlap (the box nearer its view's centre is kept).",
        "DEPTH_FOLDER": "Depth maps, one raster per image named like it (any GDAL format, the image's size), in "
                        "metres: a box's depth is their median over its middle.",
        "OUTPUT": "One detection per box: pano_id, column, bearing, class, score, depth.",
    }

    def add_common_parameters(self, min_score):
        """The images, classes, depth and output parameters importdetections and detectobjects share."""
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.IMAGES, self.tr("Images the detector ran on (views of Split panoramas, or panorama cameras)"),
            [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterString(
            self.CLASS_MAP, self.tr("Class map (label=class;…)"), optional=True))
        self.addParameter(class_heights_parameter(self))
        double = QgsProcessingParameterNumber.Double
        self.addParameter(QgsProcessingParameterNumber(
            self.MIN_SCORE, self.tr("Minimum score"), double, min_score, minValue=0.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.MERGE_ANGLE, self.tr("Merge boxes of overlapping views within (degrees)"), double, 1.5,
            minValue=0.0, maxValue=45.0))
        self.addParameter(QgsProcessingParameterFile(
            self.DEPTH_FOLDER, self.tr("Depth maps folder (one raster per image, metres)"),
            QgsProcessingParameterFile.Folder, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT, self.tr("Detections"), QgsProcessing.TypeVectorPoint))
        for name, text in (("DETECTION_COUNT", "Detections"), ("BOXES", "Boxes read"),
                           ("SKIPPED", "Boxes skipped"), ("MERGED", "Boxes merged into another")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.describe_parameters(self.COMMON_HELP, (self.MERGE_ANGLE,))

    def checkParameterValues(self, parameters, context):  # noqa: N802
        given = [bool(parameters.get(n)) for n in (self.DETECTIONS, self.YOLO_FOLDER)]
        if sum(given) != 1:
            return False, self.tr("Give either a detections file or a YOLO folder (one of them).")
        return super().checkParameterValues(parameters, context)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        heights = parse_class_heights(self._matrix_rows(parameters, context))
        class_map = parse_class_map(self.parameterAsString(parameters, self.CLASS_MAP, context))
        source = self.source_or_raise(parameters, self.IMAGES, context)
        geometries, positions, paths = self._images(source, context, feedback)
        boxes = self.read_boxes(parameters, context, feedback, paths)
        feedback.pushInfo(f"{len(boxes)} box(es); {len(geometries)} image(s) in the images layer.")
        feedback.setProgress(max(feedback.progress(), 20))

        depth_folder = self.parameterAsFile(parameters, self.DEPTH_FOLDER, context)
        if depth_folder and not os.path.isdir(depth_folder):
            raise QgsProcessingException(f"The depth maps folder '{depth_folder}' does not exist: choose the folder "
                                         "that holds one depth raster per image, or leave DEPTH_FOLDER empty.")
        depth_maps = DepthMaps(depth_folder) if depth_folder else None
        dets, skipped = import_boxes(
            boxes, geometries, class_map, heights, self.parameterAsDouble(parameters, self.MIN_SCORE, context),
            self.parameterAsDouble(parameters, self.MERGE_ANGLE, context), depth_maps)
        if feedback.isCanceled():
            raise Cancelled()
        self._report_skipped(skipped, feedback)
        no_depth = sorted({d.asset_class for d in dets if d.depth is None})
        if no_depth:
            feedback.pushWarning(
                f"{sum(d.depth is None for d in dets)} detection(s) have no depth (class(es) "
                f"{', '.join(no_depth)}: no depth given, no depth map, no CLASS_HEIGHTS entry, or a box cut "
                "by the top or bottom edge); triangulate uses no depth term for them.")

        dest = write_detections(self, parameters, self.OUTPUT, context, feedback, dets, positions, source.sourceCrs())
        merged = sum(d.merged - 1 for d in dets)
        feedback.pushInfo(f"{len(dets)} detection(s) written; {merged} box(es) merged into another of the "
                          f"same panorama; {len(skipped)} skipped.")
        return {self.OUTPUT: dest, "DETECTION_COUNT": len(dets), "BOXES": len(boxes),
                "SKIPPED": len(skipped), "MERGED": merged}

    def read_boxes(self, parameters, context, feedback, paths):
        """The detector's boxes (core.detections.Box), from the file or YOLO folder."""
        path = self.parameterAsFile(parameters, self.DETECTIONS, context) or \
            self.parameterAsFile(parameters, self.YOLO_FOLDER, context)
        choice = self.parameterAsEnum(parameters, self.FORMAT, context)
        try:
            boxes = read_boxes(path, None if choice == 0 else FORMATS[choice - 1])
        except OSError as exc:  # said as the detector's file, not as any file
            raise DetectionFileError(str(exc)) from exc
        feedback.pushInfo(f"Read {path}.")
        return boxes

    def _matrix_rows(self, parameters, context):
        flat = self.parameterAsMatrix(parameters, self.CLASS_HEIGHTS, context)
        if not flat:  # an optional matrix left out: the defaults
            return list(DEFAULT_CLASS_HEIGHTS.items())
        if len(flat) % 2:
            raise ValueError("CLASS_HEIGHTS needs class, height pairs")
        return list(zip(flat[0::2], flat[1::2]))

    @staticmethod
    def _report_skipped(skipped, feedback):
        by_reason = {}
        for _, image, reason in skipped:
            by_reason.setdefault(reason, []).append(image)
        for reason, images in by_reason.items():
            names = sorted(set(images))
            shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
            feedback.reportError(f"Skipped {len(images)} box(es): {reason} ({shown}).")

    @staticmethod
    def _images(source, context, feedback):
        """{image key: ImageGeometry}, {image key: (lon, lat)} and {image key: image path} of a
        views or cameras layer."""
        names = source.fields().names()
        index = {n: source.fields().lookupField(n) for n in
                 ("pano_id", "image", "heading", "width", "height", "view_index", "yaw", "bearing",
                  "focal_px", "pano_width", "fov_deg", "projection")}
        is_views = all(index[n] >= 0 for n in ("view_index", "yaw", "bearing", "focal_px"))
        needed = ("pano_id", "image", "width", "height") + (() if is_views else ("heading",))
        missing = [n for n in needed if index[n] < 0]
        if missing:
            raise QgsProcessingException(
                f"The images layer lacks field(s) {', '.join(missing)} (its fields: {', '.join(names)}): give the "
                "Views layer of Split panoramas into views or a cameras layer from Import panoramas.")
        table = PointTable(source, context, feedback, tuple(i for i in index.values() if i >= 0), (0.0, 15.0))
        col = lambda n: table.values(index[n]) if index[n] >= 0 else [None] * len(table)  # noqa: E731
        num = lambda n: table.numbers(index[n])  # noqa: E731
        geometries, positions, paths, problems = {}, {}, {}, []
        width, height = num("width"), num("height")
        if is_views:
            yaw, bearing, focal, pano_w, fov = num("yaw"), num("bearing"), num("focal_px"), num("pano_width"), num("fov_deg")
            views = col("view_index")
        else:
            heading = num("heading")
            projection = col("projection")
        for k, (pano, image) in enumerate(zip(col("pano_id"), col("image"))):
            if is_blank(pano) or is_blank(image):
                problems.append(f"feature {table.fid[k]} has no pano_id or image")
                continue
            key = image_key(image)
            if not (width[k] > 0 and height[k] > 0):
                problems.append(f"{key} has no width or height")
                continue
            if is_views:
                if not np.isfinite(bearing[k]):
                    problems.append(f"{key} has no bearing (its panorama has no heading)")
                    continue
                pw = pano_w[k] if np.isfinite(pano_w[k]) else pano_width_of_view(width[k], fov[k])
                geom = ImageGeometry(str(pano), int(width[k]), int(height[k]), float(bearing[k] - yaw[k]) % 360.0,
                                     int(pw), int(to_float(views[k])), float(yaw[k]), float(focal[k]))
            else:
                if not np.isfinite(heading[k]):
                    problems.append(f"{key} has no heading")
                    continue
                if (projection[k] not in (None, EQUIRECTANGULAR) and not is_null(projection[k])) \
                        or width[k] != 2 * height[k]:
                    problems.append(f"{key} is not an equirectangular panorama")
                    continue
                geom = ImageGeometry(str(pano), int(width[k]), int(height[k]), float(heading[k]), int(width[k]))
            if key in geometries:
                problems.append(f"{key} appears twice (the first is used)")
                continue
            geometries[key] = geom
            positions[key] = (table.lon[k], table.lat[k])
            paths[key] = str(image)
        if problems:
            feedback.reportError(f"{len(problems)} image(s) of the images layer cannot be used: "
                                 + "; ".join(problems[:5]) + ("; …" if len(problems) > 5 else ""))
        if not geometries:
            raise QgsProcessingException("The images layer has no usable image.")
        return geometries, positions, paths


def class_heights_parameter(algorithm, name="CLASS_HEIGHTS"):
    """The matrix parameter of the classes' real heights (for depth from box height)."""
    return QgsProcessingParameterMatrix(
        name, algorithm.tr("Real height of each class (m)"), numberRows=len(DEFAULT_CLASS_HEIGHTS),
        hasFixedNumberRows=False, headers=["class", "height_m"],
        defaultValue=[v for kv in DEFAULT_CLASS_HEIGHTS.items() for v in kv], optional=True)


def write_detections(algorithm, parameters, name, context, feedback, dets, positions, crs, progress_span=(30.0, 100.0)):
    """Write detections (core.detections.Detection) to the sink parameter `name` of `algorithm`
    as points at their cameras ({image key: (lon, lat)} in WGS84), in `crs`: the detections
    layer of importdetections, detectobjects and importmapillary. Its destination."""
    fields = make_fields(DETECTION_FIELDS)
    sink, dest = algorithm.sink_or_raise(parameters, name, context, fields, QgsWkbTypes.Point, crs)
    lon = np.array([positions[d.image][0] for d in dets], float)
    lat = np.array([positions[d.image][1] for d in dets], float)
    rows = ([d.pano_id, d.view, d.image, d.column, d.bearing, d.asset_class, d.label, d.score, d.depth,
             d.depth_source, *d.box, d.edge_cut, d.merged] for d in dets)
    write_points(sink, fields, lon, lat, rows, from_wgs84(crs, context), feedback, progress_span)
    style_on_load(context, dest, "detections")
    return dest


class DepthMaps:
    """Depth rasters of a folder, one per image stem, read with GDAL when first needed."""

    def __init__(self, folder):
        self.files = {}
        for name in sorted(os.listdir(folder)):
            stem, ext = os.path.splitext(name)
            if ext.lower() not in (".aux", ".xml", ".qml") and stem not in self.files:
                self.files[stem] = os.path.join(folder, name)
        self.cache = {}

    def __call__(self, image):
        path = self.files.get(image)
        if path is None:
            return None
        if path not in self.cache:
            from osgeo import gdal

            ds = gdal.Open(path)
            self.cache = {path: None if ds is None else ds.GetRasterBand(1).ReadAsArray().astype(float)}
        depth = self.cache[path]
        if depth is None:
            return None
        return lambda x0, y0, x1, y1: box_depth_median(depth, x0, y0, x1, y1)
