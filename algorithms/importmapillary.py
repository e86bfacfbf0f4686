"""geotagger:importmapillary: Mapillary's images (API v4) as the cameras layer importpanoramas
writes, their detections as the detections layer importdetections writes, and Mapillary's map
features as points. The API work is core.mapillary's; requests go through QGIS's network
access manager (its proxy settings apply)."""
import os
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from qgis.core import (
    QgsApplication,
    QgsAuthMethodConfig,
    QgsBlockingNetworkRequest,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterAuthConfig,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterExtent,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFile,
    QgsProcessingParameterString,
    QgsWkbTypes,
)
from qgis.PyQt.QtCore import QUrl

from ..compat import FieldType
from qgis.PyQt.QtNetwork import QNetworkRequest

from ..core import mapillary as mly
from ..core.detections import import_boxes, parse_class_heights
from ..core.metadata import MetadataError, read_image_metadata
from .base import GeotaggerAlgorithm, style_on_load
from .importdetections import ImportDetectionsAlgorithm, class_heights_parameter, write_detections
from .importpanoramas import CAMERA_FIELDS
from .layers import WGS84, from_wgs84, make_fields, write_points

#: The cameras layer of importpanoramas, then what Mapillary adds.
MAPILLARY_CAMERA_FIELDS = CAMERA_FIELDS + (
    ("heading_raw", FieldType.Double), ("heading_computed", FieldType.Double), ("position_source", FieldType.String),
    ("lon_raw", FieldType.Double), ("lat_raw", FieldType.Double), ("lon_computed", FieldType.Double),
    ("lat_computed", FieldType.Double), ("shift_m", FieldType.Double), ("heading_delta_deg", FieldType.Double),
    ("computed_altitude", FieldType.Double),
    ("sequence", FieldType.String), ("camera_type", FieldType.String), ("k1", FieldType.Double), ("k2", FieldType.Double),
    ("original_width", FieldType.Int), ("original_height", FieldType.Int), ("quality_score", FieldType.Double))
MAP_FEATURE_FIELDS = (("feature_id", FieldType.String), ("object_value", FieldType.String),
                      ("object_type", FieldType.String), ("class", FieldType.String),
                      ("first_seen_at", FieldType.String), ("last_seen_at", FieldType.String),
                      ("n_images", FieldType.Int), ("images", FieldType.String))
TOKEN_VARIABLE = "MAPILLARY_ACCESS_TOKEN"

HELP = """Imports street-level imagery from Mapillary (API v4) as the layers the rest of the chain takes: the images as cameras, Mapillary's detections in them and its map features.

Choose the images by EXTENT or SEQUENCE (and dates); thumbnails of IMAGE_SIZE go into FOLDER, and a rerun downloads nothing already there. The client token (MLY|…) is best given as the environment variable MAPILLARY_ACCESS_TOKEN or in AUTH_CONFIG; it is sent only in the Authorization header, never logged. HTTP 429 and errors marked is_transient are retried with back-off.

Outputs: CAMERAS (Import panoramas' layer plus Mapillary's original and computed positions and headings: heading_raw, heading_computed, shift_m, heading_delta_deg, …; POSITIONS picks which the cameras use), DETECTIONS (optional: Import detections' layer) and MAP_FEATURES (optional: Mapillary's map features as points).
"""


def qgis_transport(feedback):
    """core.mapillary's transport through QgsBlockingNetworkRequest (QGIS's proxy and SSL
    settings), aborted when the feedback is cancelled."""
    def get(url, headers, timeout_s):
        request = QNetworkRequest(QUrl(url))
        for key, value in headers.items():
            request.setRawHeader(key.encode("latin-1"), value.encode("utf-8"))
        blocking = QgsBlockingNetworkRequest()
        error = blocking.get(request, True, feedback)
        reply = blocking.reply()
        status = reply.attribute(QNetworkRequest.HttpStatusCodeAttribute)
        answer_headers = {bytes(k).decode("latin-1"): bytes(reply.rawHeader(k)).decode("latin-1")
                          for k in reply.rawHeaderList()}
        return mly.Response(int(status) if isinstance(status, int) else None, bytes(reply.content()),
                            answer_headers, blocking.errorMessage() if error else "")

    return get


def token_from_auth_config(authcfg):
    """The token an authentication configuration holds (Basic: its password; Esri token; an
    API header configuration's Authorization value, 'OAuth ' removed)."""
    config = QgsAuthMethodConfig()
    if not QgsApplication.authManager().loadAuthenticationConfig(authcfg, config, True):
        raise QgsProcessingException(f"AUTH_CONFIG '{authcfg}' cannot be loaded (unknown id, or the master "
                                     "password is not set).")
    for key in ("token", "password"):
        if config.config(key):
            return config.config(key)
    for key, value in config.configMap().items():
        if key.lower() in ("authorization", "access_token") and value:
            return value.split(" ", 1)[1] if value.lower().startswith("oauth ") else value
    raise QgsProcessingException(f"AUTH_CONFIG '{authcfg}' ({config.method()}) holds no token.")


class ImportMapillaryAlgorithm(GeotaggerAlgorithm):
    NAME = "importmapillary"
    DISPLAY_NAME = "Import from Mapillary (API v4)"
    GROUP = "Cameras"
    HELP = HELP

    EXTENT = "EXTENT"
    SEQUENCE = "SEQUENCE"
    START_DATE = "START_DATE"
    END_DATE = "END_DATE"
    ACCESS_TOKEN = "ACCESS_TOKEN"
    AUTH_CONFIG = "AUTH_CONFIG"
    API_URL = "API_URL"
    IMAGE_SIZE = "IMAGE_SIZE"
    POSITIONS = "POSITIONS"
    FOLDER = "FOLDER"
    CLASS_MAP = "CLASS_MAP"
    CLASS_HEIGHTS = "CLASS_HEIGHTS"
    CAMERAS = "CAMERAS"
    DETECTIONS = "DETECTIONS"
    MAP_FEATURES = "MAP_FEATURES"
    POSITION_CHOICES = ("Mapillary's computed position and compass angle (SfM)",
                        "The original GPS position and compass angle")

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterExtent(self.EXTENT, self.tr("Extent (or give sequences)"),
                                                       optional=True))
        self.addParameter(QgsProcessingParameterString(
            self.SEQUENCE, self.tr("Sequence id(s), comma separated (or give an extent)"), optional=True))
        for name, text in ((self.START_DATE, "Captured from (YYYY-MM-DD, UTC)"),
                           (self.END_DATE, "Captured until (YYYY-MM-DD, UTC, inclusive)")):
            self.addParameter(QgsProcessingParameterString(name, self.tr(text), optional=True))
        self.addParameter(QgsProcessingParameterString(
            self.ACCESS_TOKEN, self.tr("Access token (else AUTH_CONFIG, else $MAPILLARY_ACCESS_TOKEN)"), optional=True))
        self.addParameter(QgsProcessingParameterAuthConfig(
            self.AUTH_CONFIG, self.tr("Authentication configuration holding the token"), optional=True))
        self.addParameter(QgsProcessingParameterEnum(
            self.IMAGE_SIZE, self.tr("Image size (thumbnail width)"), list(mly.IMAGE_SIZES), defaultValue=2))
        self.addParameter(QgsProcessingParameterEnum(
            self.POSITIONS, self.tr("Camera positions and headings"), list(self.POSITION_CHOICES), defaultValue=0))
        self.addParameter(QgsProcessingParameterFile(
            self.FOLDER, self.tr("Image folder (cache)"), QgsProcessingParameterFile.Folder))
        self.addParameter(QgsProcessingParameterString(
            self.CLASS_MAP, self.tr("Class map (value=class;…, * matches anything)"), optional=True))
        self.addParameter(class_heights_parameter(self, self.CLASS_HEIGHTS))
        api = QgsProcessingParameterString(self.API_URL, self.tr("API root URL"), mly.API_URL)
        api.setFlags(api.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(api)
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.CAMERAS, self.tr("Cameras"), QgsProcessing.TypeVectorPoint))
        for name, text in ((self.DETECTIONS, "Detections"), (self.MAP_FEATURES, "Mapillary map features")):
            self.addParameter(QgsProcessingParameterFeatureSink(
                name, self.tr(text), QgsProcessing.TypeVectorPoint, optional=True, createByDefault=False))
        for name, text in (("IMAGES", "Images imported"), ("DOWNLOADED", "Images downloaded"),
                           ("CACHED", "Images already in the folder"), ("SKIPPED", "Images skipped"),
                           ("DETECTION_COUNT", "Detections"), ("MAP_FEATURE_COUNT", "Map features"),
                           ("REQUESTS", "HTTP requests")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.describe_parameters({
            self.EXTENT: "The images within this extent (any CRS), or give SEQUENCE.",
            self.SEQUENCE: "The images of these Mapillary sequences (ids, comma separated), or give EXTENT.",
            self.START_DATE: "Only the images captured on or after this date (UTC).",
            self.END_DATE: "Only the images captured on or before this date (UTC).",
            self.ACCESS_TOKEN: "A Mapillary client token (MLY|…); sent only in the Authorization header, never "
                               "logged. QGIS lists a typed token among the run's inputs (history): prefer AUTH_CONFIG "
                               "or $MAPILLARY_ACCESS_TOKEN.",
            self.AUTH_CONFIG: "A QGIS authentication configuration holding the token, instead of ACCESS_TOKEN.",
            self.IMAGE_SIZE: "The width of the thumbnails downloaded (or the original), into FOLDER/<size>/<image "
                             "id>.jpg.",
            self.POSITIONS: "The cameras' positions and headings: as Mapillary's own SfM computed them (the "
                            "default), or as captured (the raw metadata, for Correct camera positions and headings).",
            self.FOLDER: "Where the images are downloaded; a rerun downloads nothing already there.",
            self.CLASS_MAP: "Mapillary value → asset class, 'value=class' pairs separated by ';' (* matches anything).",
            self.CLASS_HEIGHTS: "Each class's real height (m): a detection's box height then gives its depth.",
            self.API_URL: "The API's root URL (a mirror or a test server).",
            self.CAMERAS: "The images as cameras, the layer Import panoramas writes.",
            self.DETECTIONS: "Mapillary's detections of mapped classes, the layer Import detections writes.",
            self.MAP_FEATURES: "Mapillary's map features in the extent, as points.",
        })

    def _given(self, parameters, name):
        value = parameters.get(name)
        return value is not None and not (isinstance(value, str) and not value.strip())

    def checkParameterValues(self, parameters, context):  # noqa: N802
        if self._given(parameters, self.EXTENT) == self._given(parameters, self.SEQUENCE):
            return False, self.tr("Give either an extent (EXTENT) or sequence ids (SEQUENCE), one of them.")
        return super().checkParameterValues(parameters, context)

    def _token(self, parameters, context):
        token = (self.parameterAsString(parameters, self.ACCESS_TOKEN, context) or "").strip()
        if not token:
            authcfg = self.parameterAsString(parameters, self.AUTH_CONFIG, context)
            token = token_from_auth_config(authcfg).strip() if authcfg else ""
        return token or os.environ.get(TOKEN_VARIABLE, "").strip()

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        token = self._token(parameters, context)
        try:
            return self._run(parameters, context, feedback, token)
        except (mly.MapillaryError, ValueError) as exc:  # said without the token
            raise QgsProcessingException(mly.redact(exc, token)) from None

    def _run(self, parameters, context, feedback, token):
        query = self._query(parameters, context)
        client = mly.Client(qgis_transport(feedback), token,
                            self.parameterAsString(parameters, self.API_URL, context) or mly.API_URL,
                            log=feedback.pushWarning, cancelled=feedback.isCanceled)
        got = self._download(client, query, self._find_images(client, query, feedback), feedback)
        results = self._write_cameras(parameters, context, feedback, got)
        if query.want_detections:
            dest_det, n_detections = self._write_detections(parameters, context, feedback, query, got)
            results.update({self.DETECTIONS: dest_det, "DETECTION_COUNT": n_detections})
        if query.want_features:
            dest_f, n_features = self._write_map_features(parameters, context, feedback, client, query, got)
            results.update({self.MAP_FEATURES: dest_f, "MAP_FEATURE_COUNT": n_features})
        results["REQUESTS"] = client.requests
        kept, downloaded = len(got.kept), got.downloaded
        feedback.pushInfo(f"Imported {kept} image(s): {downloaded} downloaded, {kept - downloaded} already in "
                          f"{query.folder}; {len(got.skipped)} skipped; {client.requests} request(s).")
        return results

    def _query(self, parameters, context):
        """The Query the parameters ask for (its image folder made)."""
        sequences = [s.strip() for s in (self.parameterAsString(parameters, self.SEQUENCE, context) or "").split(",")
                     if s.strip()]
        extent = None
        if self._given(parameters, self.EXTENT):
            rect = self.parameterAsExtent(parameters, self.EXTENT, context, WGS84)
            extent = (rect.xMinimum(), rect.yMinimum(), rect.xMaximum(), rect.yMaximum())
            if not (rect.width() > 0 and rect.height() > 0):
                raise QgsProcessingException("EXTENT is empty.")
        if (extent is None) == (not sequences):
            raise QgsProcessingException("Give either an extent (EXTENT) or sequence ids (SEQUENCE), one of them.")
        size = mly.IMAGE_SIZES[self.parameterAsEnum(parameters, self.IMAGE_SIZE, context)]
        query = Query(
            extent=extent, sequences=sequences,
            start=mly.parse_date(self.parameterAsString(parameters, self.START_DATE, context)),
            end=mly.parse_date(self.parameterAsString(parameters, self.END_DATE, context), end=True),
            patterns=mly.parse_class_patterns(self.parameterAsString(parameters, self.CLASS_MAP, context)),
            heights=parse_class_heights(ImportDetectionsAlgorithm._matrix_rows(self, parameters, context)),
            size=size, computed=self.parameterAsEnum(parameters, self.POSITIONS, context) == 0,
            folder=os.path.join(self.parameterAsFile(parameters, self.FOLDER, context), size),
            want_detections=self._given(parameters, self.DETECTIONS),
            want_features=self._given(parameters, self.MAP_FEATURES))
        os.makedirs(query.folder, exist_ok=True)
        return query

    @staticmethod
    def _find_images(client, query, feedback):
        """The usable images of the query's extent or sequences, and the records skipped (id, reason)."""
        fields = mly.IMAGE_FIELDS + (mly.thumb_field(query.size),)
        step = lambda lo, hi: (lambda f: feedback.setProgress(lo + (hi - lo) * f))  # noqa: E731
        if query.extent is not None:
            records = mly.images_in_bbox(client, query.extent, fields, query.start, query.end, progress=step(0, 10))
        else:
            records = mly.images_of_sequences(client, query.sequences, fields, progress=step(0, 10))
        images, skipped = mly.usable_images(records, query.computed, query.size, query.start, query.end)
        if not images:
            raise QgsProcessingException(f"No Mapillary images in {query.what}{query.dates}"
                                         + (f" ({len(skipped)} record(s) unusable)" if skipped else "") + ".")
        feedback.pushInfo(f"{len(images)} image(s) in {query.what}{query.dates}.")
        return images, skipped

    @staticmethod
    def _download(client, query, found, feedback):
        """Each image downloaded (or found in the folder) and read: what Downloaded holds."""
        images, skipped = found
        got = Downloaded(skipped=skipped)
        for n, image in enumerate(images):
            path = os.path.join(query.folder, f"{image.id}.jpg")
            try:
                fetched = mly.download(client, image.thumb_url, path, f"the image {image.id}")
            except mly.InvalidToken:
                raise
            except mly.ApiError as exc:
                skipped.append((image.id, str(exc)))
                continue
            got.downloaded += fetched
            try:
                meta = read_image_metadata(path)
            except MetadataError as exc:
                skipped.append((image.id, f"downloaded image unreadable: {exc.reason}"))
                continue
            feedback.pushDebugInfo(f"Image {n + 1}/{len(images)} {image.id}: {'downloaded' if fetched else 'cached'}.")
            got.add_camera(image, path, meta.width, meta.height)
            if query.want_detections:
                _add_detections(client, query, image, meta.width, meta.height, got, feedback)
            feedback.setProgress(10 + 80 * (n + 1) / len(images))
        for image_id, reason in skipped:
            feedback.reportError(f"Skipped image {image_id}: {reason}.")
        if not got.kept:
            raise QgsProcessingException(f"No usable Mapillary image in {query.what}: all {len(skipped)} were skipped.")
        return got

    def _write_cameras(self, parameters, context, feedback, got):
        """CAMERAS, and the results so far."""
        fields_out = make_fields(MAPILLARY_CAMERA_FIELDS)
        sink, dest = self.sink_or_raise(parameters, self.CAMERAS, context, fields_out, QgsWkbTypes.Point, WGS84)
        write_points(sink, fields_out, np.array(got.lon), np.array(got.lat), got.rows, from_wgs84(WGS84, context),
                     feedback, (90.0, 94.0))
        no_heading = sum(image.heading is None for image in got.kept)
        if no_heading:
            feedback.pushWarning(f"{no_heading} camera(s) have no compass angle (heading NULL).")
        style_on_load(context, dest, "cameras_raw")
        return {self.CAMERAS: dest, "IMAGES": len(got.kept), "DOWNLOADED": got.downloaded,
                "CACHED": len(got.kept) - got.downloaded, "SKIPPED": len(got.skipped), "DETECTION_COUNT": 0,
                "MAP_FEATURE_COUNT": 0}

    def _write_detections(self, parameters, context, feedback, query, got):
        """DETECTIONS (the values skipped reported): its destination and count."""
        for reason, values in got.unmapped.items():
            listed = ", ".join(f"{v} ×{c}" for v, c in sorted(values.items())[:8])
            more = " …" if len(values) > 8 else ""
            feedback.pushInfo(f"Skipped {sum(values.values())} detection(s): {reason} ({listed}{more}).")
        class_map = {b.label: mly.class_of(b.label, query.patterns) for b in got.boxes}
        dets, rejected = import_boxes(got.boxes, got.geometries, class_map, query.heights, 0.0, 0.0)
        ImportDetectionsAlgorithm._report_skipped(rejected, feedback)
        for d in dets:
            d.box = got.originals[d.source_index[0]]
        dest_det = write_detections(self, parameters, self.DETECTIONS, context, feedback, dets, got.positions, WGS84,
                                    (94.0, 97.0))
        feedback.pushInfo(f"{len(dets)} detection(s) of mapped classes written.")
        return dest_det, len(dets)

    def _write_map_features(self, parameters, context, feedback, client, query, got):
        """MAP_FEATURES, in the extent or around the images: its destination and count."""
        lon, lat = got.lon, got.lat
        bbox = query.extent or (min(lon) - 3e-4, min(lat) - 3e-4, max(lon) + 3e-4, max(lat) + 3e-4)
        features = [r for r in (mly.feature_row(f, query.patterns) for f in mly.map_features_in_bbox(client, bbox))
                    if r]
        fields_f = make_fields(MAP_FEATURE_FIELDS)
        sink_f, dest_f = self.sink_or_raise(parameters, self.MAP_FEATURES, context, fields_f, QgsWkbTypes.Point,
                                            WGS84)
        write_points(sink_f, fields_f, np.array([f[0] for f in features], float),
                     np.array([f[1] for f in features], float), [f[2] for f in features],
                     from_wgs84(WGS84, context), feedback, (97.0, 100.0))
        feedback.pushInfo(f"{len(features)} Mapillary map feature(s) written.")
        return dest_f, len(features)


@dataclass
class Query:
    """What the parameters ask for: which images (an extent or sequences, dates), the thumbnails'
    size and folder, which positions, the class map and heights, and which optional layers."""

    extent: Optional[tuple]  # (west, south, east, north) in WGS84, or None with sequences
    sequences: list
    start: object
    end: object
    patterns: list
    heights: dict
    size: str
    computed: bool  # Mapillary's computed positions and headings, else the original ones
    folder: str
    want_detections: bool
    want_features: bool

    @property
    def what(self):
        """The images asked for, in words."""
        return f"the extent {mly.bbox_text(self.extent)}" if self.extent is not None \
            else f"sequence(s) {', '.join(self.sequences)}"

    @property
    def dates(self):
        return "" if self.start is None and self.end is None else " captured between the dates given"


@dataclass
class Downloaded:
    """What the downloaded images give: the cameras' rows and positions, the images kept and those
    skipped (id, reason), and with detections their boxes, geometries and the values not mapped."""

    skipped: list
    downloaded: int = 0
    kept: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    lon: list = field(default_factory=list)
    lat: list = field(default_factory=list)
    positions: dict = field(default_factory=dict)  # image id → (lon, lat)
    boxes: list = field(default_factory=list)
    originals: list = field(default_factory=list)  # each box on the image as Mapillary gave it
    geometries: dict = field(default_factory=dict)  # image id → its core.detections image geometry
    unmapped: dict = field(default_factory=dict)  # reason → {value: count}

    def add_camera(self, image, path, w, h):
        """The camera of a downloaded image (w × h pixels)."""
        focal_px = None if image.focal is None else image.focal * max(w, h)
        self.rows.append([image.id, os.path.abspath(path), image.heading, image.altitude, image.captured_at,
                          image.projection, w, h, focal_px, image.heading_raw, image.heading_computed,
                          image.position_source, image.lon_raw, image.lat_raw, image.lon_computed, image.lat_computed,
                          mly.shift_m(image), mly.heading_delta_deg(image), image.computed_altitude, image.sequence,
                          image.camera_type, image.k1, image.k2, image.width, image.height, image.quality_score])
        self.lon.append(image.lon)
        self.lat.append(image.lat)
        self.positions[image.id] = (image.lon, image.lat)
        self.kept.append(image)


def _add_detections(client, query, image, w, h, got, feedback):
    """The boxes of the image's detections of mapped classes into `got` (the others counted)."""
    try:
        got.geometries[image.id] = mly.image_geometry(image, w, h)
    except mly.MapillaryDataError as exc:
        feedback.reportError(f"No detections for image {image.id}: {exc}.")
        return
    found, original, rejected = mly.detection_boxes(mly.detections_of(client, image.id), image, w, h, query.patterns)
    got.boxes += found
    got.originals += original
    for value, reason in rejected:
        got.unmapped.setdefault(reason, {}).setdefault(value, 0)
        got.unmapped[reason][value] += 1
