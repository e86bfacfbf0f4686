"""geotagger:importpanoramas: the cameras of a street-view survey (360° panoramas or photos)
as a point layer, from the images' own metadata (a folder) or from a table listing them."""
import math
import os

import numpy as np
from qgis.core import (
    QgsCoordinateTransform,
    QgsCsException,
    QgsFeatureRequest,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterField,
    QgsProcessingParameterFile,
    QgsProviderRegistry,
    QgsWkbTypes,
)
from qgis.PyQt.QtCore import QUrl

from ..compat import FieldType
from ..core.metadata import EQUIRECTANGULAR, EXIF_HEADING, MetadataError, read_image_metadata, scan_folder
from ..core.progress import Cancelled
from .base import GeotaggerAlgorithm, progress_bridge, style_on_load
from .layers import WGS84, from_wgs84, make_fields, single_point, to_float, write_points

CAMERA_FIELDS = (("pano_id", FieldType.String), ("image", FieldType.String),
                 ("heading", FieldType.Double), ("altitude", FieldType.Double),
                 ("captured_at", FieldType.String), ("projection", FieldType.String),
                 ("width", FieldType.Int), ("height", FieldType.Int), ("focal_px", FieldType.Double))
#: Skip reasons quoted in the error when nothing could be imported.
FIRST_REASONS = 5

HELP = """Reads the cameras of a street-view survey, 360° panoramas or ordinary photos, into the point layer (EPSG:4326) that every later geotagger step takes.

Give FOLDER (JPEG images with an EXIF GPS position) or TABLE (a layer listing image paths, with point geometries or latitude and longitude fields), not both.

Output CAMERAS: pano_id, image, heading, altitude, captured_at, projection, width, height, focal_px. Images without a position, missing or unreadable are skipped, each named in the log with its reason (results IMPORTED, SKIPPED).

Convention: heading is the compass bearing of the panorama's centre column, in degrees clockwise from true north; column x of a W-pixel-wide equirectangular panorama looks at heading + ((x + 0.5)/W - 0.5)·360 degrees.
"""


class ImportPanoramasAlgorithm(GeotaggerAlgorithm):
    NAME = "importpanoramas"
    DISPLAY_NAME = "Import panoramas"
    GROUP = "Cameras"
    HELP = HELP

    FOLDER = "FOLDER"
    RECURSIVE = "RECURSIVE"
    TABLE = "TABLE"
    IMAGE_FIELD = "IMAGE_FIELD"
    LAT_FIELD = "LAT_FIELD"
    LON_FIELD = "LON_FIELD"
    HEADING_FIELD = "HEADING_FIELD"
    CAMERAS = "CAMERAS"

    DEFAULT_FIELDS = {IMAGE_FIELD: "image", LAT_FIELD: "lat", LON_FIELD: "lon",
                      HEADING_FIELD: "heading"}

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFile(
            self.FOLDER, self.tr("Folder of images (or give a table)"),
            behavior=QgsProcessingParameterFile.Folder, optional=True))
        self.addParameter(QgsProcessingParameterBoolean(
            self.RECURSIVE, self.tr("Include sub-folders"), False))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.TABLE, self.tr("Table of images (or give a folder)"), [QgsProcessing.TypeVector],
            optional=True))
        self.add_field_parameters(self.TABLE, [
            (name, f"{text} [empty: {self.DEFAULT_FIELDS[name]}]", QgsProcessingParameterField.Any) for name, text in (
                (self.IMAGE_FIELD, "Image path field"),
                (self.LAT_FIELD, "Latitude field (tables without geometry)"),
                (self.LON_FIELD, "Longitude field (tables without geometry)"),
                (self.HEADING_FIELD, "Heading field (degrees clockwise from true north)"))])
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.CAMERAS, self.tr("Cameras"), QgsProcessing.TypeVectorPoint))
        self.addOutput(QgsProcessingOutputNumber("IMPORTED", self.tr("Cameras imported")))
        self.addOutput(QgsProcessingOutputNumber("SKIPPED", self.tr("Files skipped")))
        self.describe_parameters({
            self.FOLDER: "A folder of panoramas or photos whose EXIF/XMP give their position (and heading).",
            self.RECURSIVE: "Also the images in the folder's sub-folders.",
            self.TABLE: "Or a table of image paths, with point geometries or latitude and longitude fields.",
            self.IMAGE_FIELD: "The table's image path field (absolute, or relative to the table's folder).",
            self.LAT_FIELD: "The table's latitude field (WGS84 degrees), for a table without geometry.",
            self.LON_FIELD: "The table's longitude field (WGS84 degrees), for a table without geometry.",
            self.HEADING_FIELD: "The table's heading field, where the images' metadata has none.",
            self.CAMERAS: "One point per image (EPSG:4326): pano_id, image, heading, projection, size.",
        })

    # -- which input ----------------------------------------------------------------------------

    def _inputs_given(self, parameters, context):
        folder = (self.parameterAsFile(parameters, self.FOLDER, context) or "").strip()
        value = parameters.get(self.TABLE)
        table = value is not None and not (isinstance(value, str) and not value.strip())
        return folder, table

    def _input_error(self, parameters, context):
        folder, table = self._inputs_given(parameters, context)
        if folder and table:
            return "Give either a folder of images (FOLDER) or a table of images (TABLE), not both."
        if not folder and not table:
            return "Give a folder of images (FOLDER) or a table of images (TABLE)."
        return None

    def checkParameterValues(self, parameters, context):  # noqa: N802
        ok, message = super().checkParameterValues(parameters, context)
        if not ok:
            return ok, message
        error = self._input_error(parameters, context)
        return (False, error) if error else (True, "")

    # -- run ------------------------------------------------------------------------------------

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        error = self._input_error(parameters, context)
        if error:
            raise QgsProcessingException(error)
        folder, _ = self._inputs_given(parameters, context)
        if folder:
            records, skipped, what = self._from_folder(parameters, context, feedback, folder)
        else:
            records, skipped, what = self._from_table(parameters, context, feedback)
        for path, reason in skipped:
            feedback.reportError(f"Skipped {path}: {reason}")
        if not records:
            if not skipped:
                raise QgsProcessingException(f"No cameras: {what} has no image.")
            first = "; ".join(f"{os.path.basename(p) or p}: {r}" for p, r in skipped[:FIRST_REASONS])
            more = f" (and {len(skipped) - FIRST_REASONS} more)" if len(skipped) > FIRST_REASONS else ""
            raise QgsProcessingException(
                f"No cameras: all {len(skipped)} image(s) of {what} were skipped — {first}{more}.")

        records.sort(key=lambda r: (r["captured_at"] is None, r["captured_at"] or "", r["image"]))
        assign_pano_ids(records)
        fields = make_fields(CAMERA_FIELDS)
        sink, dest = self.sink_or_raise(parameters, self.CAMERAS, context, fields, QgsWkbTypes.Point, WGS84)
        rows = [(r["pano_id"], r["image"], r["heading"], r["altitude"], r["captured_at"],
                 r["projection"], r["width"], r["height"], r["focal_px"]) for r in records]
        lon = np.array([r["lon"] for r in records], float)
        lat = np.array([r["lat"] for r in records], float)
        write_points(sink, fields, lon, lat, rows, from_wgs84(WGS84, context), feedback, (90.0, 100.0))

        panoramas = sum(r["projection"] == EQUIRECTANGULAR for r in records)
        no_heading = sum(r["heading"] is None for r in records)
        magnetic = sum(bool(r["magnetic"]) for r in records)
        if magnetic:
            feedback.pushWarning(
                f"{magnetic} image(s) give a magnetic heading (EXIF GPSImgDirectionRef M): used "
                "as it is, not corrected for the magnetic declination.")
        if no_heading:
            feedback.pushWarning(f"{no_heading} camera(s) have no heading (NULL).")
        feedback.pushInfo(f"Imported {len(records)} camera(s) ({panoramas} equirectangular "
                          f"panorama(s), {len(records) - panoramas} perspective) from {what}; "
                          f"skipped {len(skipped)} file(s).")
        style_on_load(context, dest, "cameras_raw")
        return {self.CAMERAS: dest, "IMPORTED": len(records), "SKIPPED": len(skipped)}

    def _from_folder(self, parameters, context, feedback, folder):
        if not os.path.isdir(folder):
            raise QgsProcessingException(f"FOLDER '{folder}' is not a folder.")
        recursive = self.parameterAsBool(parameters, self.RECURSIVE, context)
        what = f"the folder {folder}" + (" and its sub-folders" if recursive else "")
        images, skipped = scan_folder(folder, recursive, progress=progress_bridge(feedback, 0.0, 90.0))
        return [record(meta, meta.lon, meta.lat, meta.heading) for meta in images], skipped, what

    def _from_table(self, parameters, context, feedback):
        source = self.source_or_raise(parameters, self.TABLE, context)
        what = f"the table '{source.sourceName()}'"

        def field(name, label, required):
            return self.field_index(parameters, context, source, name, label, required)

        geometry_type = QgsWkbTypes.geometryType(source.wkbType())
        has_points = geometry_type == QgsWkbTypes.PointGeometry
        if geometry_type not in (QgsWkbTypes.PointGeometry, QgsWkbTypes.NullGeometry,
                                 QgsWkbTypes.UnknownGeometry):
            raise QgsProcessingException(
                f"TABLE '{source.sourceName()}' has {QgsWkbTypes.geometryDisplayString(geometry_type)} "
                "geometry: give a point layer or a table without geometry with latitude and "
                "longitude fields.")
        i_image = field(self.IMAGE_FIELD, "image path", True)
        i_lat = field(self.LAT_FIELD, "latitude", not has_points)
        i_lon = field(self.LON_FIELD, "longitude", not has_points)
        i_heading = field(self.HEADING_FIELD, "heading", False)
        transform = None
        if has_points:
            if not source.sourceCrs().isValid():
                raise QgsProcessingException("TABLE has no valid CRS: set one first.")
            transform = QgsCoordinateTransform(source.sourceCrs(), WGS84, context.transformContext())
        base = self._table_folder(parameters, context)
        indices = [i for i in (i_image, i_lat, i_lon, i_heading) if i >= 0]
        request = QgsFeatureRequest().setSubsetOfAttributes(indices)
        if not has_points:
            request.setFlags(QgsFeatureRequest.NoGeometry)
        total = source.featureCount()
        records, skipped = [], []
        for n, feature in enumerate(source.getFeatures(request)):
            if feedback.isCanceled():
                raise Cancelled()
            if total > 0:
                feedback.setProgress(90.0 * n / total)
            raw = feature.attribute(i_image)
            text = "" if raw is None or (hasattr(raw, "isNull") and raw.isNull()) else str(raw).strip()
            if not text:
                skipped.append((f"feature {feature.id()}", "no image path"))
                continue
            path = resolve_image_path(text, base)
            position = None
            if has_points:
                point = single_point(feature.geometry())
                if point is not None:
                    try:
                        p = transform.transform(point)
                    except QgsCsException as exc:
                        skipped.append((path, f"position not transformable to WGS84: {exc}"))
                        continue
                    position = (p.x(), p.y())
            if position is None and i_lat >= 0 and i_lon >= 0:
                lon = to_float(feature.attribute(i_lon))
                lat = to_float(feature.attribute(i_lat))
                if math.isfinite(lon) and math.isfinite(lat):
                    if abs(lat) > 90 or abs(lon) > 180:
                        skipped.append((path, f"position out of range (lat {lat}, lon {lon})"))
                        continue
                    position = (lon, lat)
            if position is None:
                skipped.append((path, "no position in the table"))
                continue
            if not os.path.isfile(path):
                skipped.append((path, "image file not found"))
                continue
            try:
                meta = read_image_metadata(path)
            except MetadataError as exc:
                skipped.append((path, exc.reason))
                continue
            heading = to_float(feature.attribute(i_heading)) if i_heading >= 0 else math.nan
            records.append(record(meta, position[0], position[1],
                                  heading % 360.0 if math.isfinite(heading) else meta.heading,
                                  from_table=math.isfinite(heading)))
        return records, skipped, what

    def _table_folder(self, parameters, context):
        """The folder of the table's file (relative image paths are resolved against it);
        the project's folder or the working directory for a layer without a file."""
        layer = self.parameterAsVectorLayer(parameters, self.TABLE, context)
        if layer is not None:
            path = ""
            try:
                path = QgsProviderRegistry.instance().decodeUri(
                    layer.providerType(), layer.source()).get("path") or ""
            except Exception:  # a provider without decodeUri
                path = ""
            if not path and layer.source().startswith("file:"):
                path = QUrl(layer.source().split("?", 1)[0]).toLocalFile()
            if path:
                return os.path.dirname(os.path.abspath(path))
        project = context.project()
        return (project.homePath() if project is not None else "") or os.getcwd()


def resolve_image_path(text, base):
    """An absolute, normalised path: file:// URLs and ~ understood, relative to base."""
    if text.startswith("file:"):
        text = QUrl(text).toLocalFile() or text
    text = os.path.expanduser(text)
    if not os.path.isabs(text):
        text = os.path.join(base, text)
    return os.path.normpath(os.path.abspath(text))


def record(meta, lon, lat, heading, from_table=False):
    magnetic = not from_table and meta.heading_source == EXIF_HEADING and meta.heading_ref == "M"
    return {"lon": float(lon), "lat": float(lat), "image": os.path.abspath(meta.path),
            "heading": heading, "altitude": meta.altitude, "captured_at": meta.captured_at,
            "projection": meta.projection, "width": meta.width, "height": meta.height,
            "focal_px": meta.focal_length_px, "magnetic": magnetic}


def assign_pano_ids(records):
    """pano_id = the file stem, unique: a repeated stem gets _2, _3, ... in record order."""
    used = set()
    for r in records:
        stem = os.path.splitext(os.path.basename(r["image"]))[0]
        candidate, k = stem, 1
        while candidate in used:
            k += 1
            candidate = f"{stem}_{k}"
        used.add(candidate)
        r["pano_id"] = candidate
