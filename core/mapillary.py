"""Mapillary API v4 (the Graph API at graph.mapillary.com): images with their original and
SfM-computed positions and compass angles, each image's detections, and map features; the
images' thumbnails downloaded into a cache folder.

- Requests go through a `transport(url, headers, timeout_s) -> Response` the caller gives
  (in QGIS: QgsBlockingNetworkRequest, so that proxies work); this module has no QGIS import.
- The token travels only in the `Authorization: OAuth …` header and only to the API's own
  host (thumbnail URLs are signed CDN links and get no token); every message this module
  makes passes through `redact`.
- HTTP 429 and errors marked `is_transient` are retried with exponential back-off (or the
  server's Retry-After), up to `max_retries`, each wait told to `log`. Error code 190 is an
  invalid token: InvalidToken, at once.
- A detection's geometry is a base64 Mapbox Vector Tile (layer `mpy-or`, extent 4096) holding
  its polygon in tile coordinates: (0, 0) the image's top-left corner, (extent, extent) its
  bottom-right corner, y down. `decode_mvt` reads the protobuf wire format directly.
- Camera models (OpenSfM's, which Mapillary's camera_parameters follow): normalised image
  coordinates are (x − w/2, y − h/2)/max(w, h); perspective: x_n = f·d(r²)·(X/Z, Y/Z) with
  d = 1 + k1·r² + k2·r⁴, r² = (X/Z)² + (Y/Z)²; fisheye: x_n = f·d(θ²)·θ·(X, Y)/‖(X, Y)‖ with
  θ the angle from the optical axis; spherical: equirectangular.
"""
import base64
import json
import math
import os
import time
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from fnmatch import fnmatchcase
from typing import Dict, Optional
from urllib.parse import urlencode, urlsplit

from .detections import Box, ImageGeometry
from .geodesy import heading_difference
from .metadata import EQUIRECTANGULAR, PERSPECTIVE, MetadataError, read_image_metadata
from .progress import Cancelled

API_URL = "https://graph.mapillary.com"
FISHEYE = "fisheye"
#: Mapillary camera_type → the projection written in the cameras layer.
PROJECTION_OF = {"perspective": PERSPECTIVE, "fisheye": FISHEYE, "spherical": EQUIRECTANGULAR,
                 "equirectangular": EQUIRECTANGULAR}
IMAGE_SIZES = ("256", "1024", "2048", "original")
IMAGE_FIELDS = ("id", "geometry", "computed_geometry", "compass_angle", "computed_compass_angle", "altitude",
                "computed_altitude", "captured_at", "sequence", "camera_type", "camera_parameters", "width",
                "height", "quality_score")
DETECTION_FIELDS = ("value", "geometry", "created_at")
MAP_FEATURE_FIELDS = ("id", "object_value", "object_type", "geometry", "first_seen_at", "last_seen_at", "images")
#: Mapillary's values → asset classes, tried after the user's (fnmatch patterns, first match wins).
DEFAULT_CLASS_PATTERNS = (("object--traffic-light--*", "traffic_light"),
                          ("object--support--pole", "pole"), ("object--support--utility-pole", "pole"),
                          ("object--traffic-sign--*", "traffic_sign"), ("regulatory--*", "traffic_sign"),
                          ("warning--*", "traffic_sign"), ("information--*", "traffic_sign"),
                          ("complementary--*", "traffic_sign"))
#: The API answers at most this many images per request; a tile that returns as many is split.
API_LIMIT = 2000
TILE_DEG = 0.01
MIN_TILE_DEG = 0.0001
INVALID_TOKEN = 190
MAX_RETRIES = 5
BACKOFF_S = 1.0


class MapillaryError(Exception):
    """A failure to report to the user (the message never holds the token)."""


class ApiError(MapillaryError):
    def __init__(self, message, status=None, code=None, transient=False):
        super().__init__(message)
        self.status, self.code, self.transient = status, code, transient


class InvalidToken(ApiError):
    pass


class MapillaryDataError(ValueError):
    """A record that cannot be used; the message says why."""


@dataclass
class Response:
    status: Optional[int]  # None: no HTTP answer (network error)
    body: bytes = b""
    headers: Dict[str, str] = field(default_factory=dict)
    error: str = ""


def redact(text, token):
    text = str(text)
    return text.replace(token, "***") if token else text


# --- the client ------------------------------------------------------------------------

class Client:
    """Graph API requests with the token in the header, retries and cancel.

    transport(url, headers, timeout_s) → Response; cancelled() → True stops before the next
    request (Cancelled); log(text) receives each wait; sleep is time.sleep (tests may replace it).
    """

    def __init__(self, transport, token, api_url=API_URL, log=None, cancelled=None, sleep=time.sleep,
                 max_retries=MAX_RETRIES, backoff_s=BACKOFF_S, timeout_s=60):
        if not token:
            raise MapillaryError("No Mapillary access token: give ACCESS_TOKEN or AUTH_CONFIG, or set the "
                                 "MAPILLARY_ACCESS_TOKEN environment variable.")
        self.transport, self.token = transport, token
        self.api_url = (api_url or API_URL).rstrip("/")
        self.log = log or (lambda text: None)
        self.cancelled = cancelled or (lambda: False)
        self.sleep, self.max_retries, self.backoff_s, self.timeout_s = sleep, max_retries, backoff_s, timeout_s
        self.requests = 0

    def url(self, path, params=None):
        url = path if "://" in path else f"{self.api_url}/{path.lstrip('/')}"
        if params:
            query = urlencode({k: v for k, v in params.items() if v is not None}, safe=",:")
            url += ("&" if "?" in url else "?") + query
        return url

    def _is_api(self, url):
        return urlsplit(url).netloc == urlsplit(self.api_url).netloc

    def _check_cancel(self):
        if self.cancelled():
            raise Cancelled()

    def get(self, url, what):
        """The body of a successful GET of `url` (after retries); `what` names it in messages."""
        headers = {"Authorization": f"OAuth {self.token}"} if self._is_api(url) else {}
        shown = redact(url.split("?", 1)[0], self.token)
        for attempt in range(self.max_retries + 1):
            self._check_cancel()
            self.requests += 1
            response = self.transport(url, headers, self.timeout_s)
            self._check_cancel()
            if response.status is not None and 200 <= response.status < 300:
                return response.body
            error = _api_error(response)
            retry = response.status == 429 or response.status is None or error.get("is_transient") is True
            if error.get("code") == INVALID_TOKEN:
                raise InvalidToken(
                    f"Mapillary refused the access token (error {INVALID_TOKEN}: "
                    f"{redact(error.get('message', 'invalid token'), self.token)}). Check ACCESS_TOKEN, "
                    "AUTH_CONFIG or MAPILLARY_ACCESS_TOKEN: a client token from "
                    "https://www.mapillary.com/dashboard/developers, starting with MLY|.",
                    response.status, INVALID_TOKEN)
            reason = _describe(response, error, self.token)
            if not retry or attempt == self.max_retries:
                tries = f" after {attempt + 1} tries" if retry else ""
                raise ApiError(f"Mapillary API: {what} failed{tries} — {reason} ({shown})", response.status,
                               error.get("code"), retry)
            wait = _retry_after(response) if _retry_after(response) is not None else self.backoff_s * 2 ** attempt
            self.log(f"{reason} for {what}: waiting {wait:g} s before retry {attempt + 1} of {self.max_retries}.")
            self._wait(wait)
        raise AssertionError("unreachable")

    def _wait(self, seconds):
        end = time.monotonic() + seconds
        while True:
            self._check_cancel()
            left = end - time.monotonic()
            if left <= 0:
                return
            self.sleep(min(left, 0.1))

    def get_json(self, path, params=None, what=None):
        url = self.url(path, params)
        body = self.get(url, what or path)
        try:
            return json.loads(body.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise ApiError(f"Mapillary API: {what or path} did not answer JSON ({exc}).") from None

    def get_list(self, path, params=None, what=None, max_pages=50):
        """The `data` list of a collection endpoint, following paging.next."""
        out, url = [], self.url(path, params)
        for _ in range(max_pages):
            answer = self.get_json(url, what=what or path)
            data = answer.get("data") if isinstance(answer, dict) else None
            if not isinstance(data, list):
                raise ApiError(f"Mapillary API: {what or path} answered no data list.")
            out += data
            url = (answer.get("paging") or {}).get("next")
            if not url:
                break
        return out


def _api_error(response):
    try:
        error = json.loads(response.body.decode("utf-8")).get("error")
    except (AttributeError, UnicodeDecodeError, ValueError):
        return {}
    return error if isinstance(error, dict) else {}


def _describe(response, error, token):
    parts = []
    if response.status is not None:
        parts.append(f"HTTP {response.status}")
    if error:
        parts.append(f"error {error.get('code')}: {error.get('message', '')}".strip())
    elif response.error:
        parts.append(response.error)
    return redact(", ".join(parts) or "no answer", token)


def _retry_after(response):
    for key, value in (response.headers or {}).items():
        if key.lower() == "retry-after":
            try:
                return max(0.0, float(value))
            except ValueError:
                return None
    return None


# --- queries ---------------------------------------------------------------------------

def tiles(bbox, tile_deg=TILE_DEG):
    """(min_lon, min_lat, max_lon, max_lat) split into a grid of tiles at most tile_deg wide."""
    x0, y0, x1, y1 = bbox
    nx, ny = max(1, math.ceil((x1 - x0) / tile_deg - 1e-9)), max(1, math.ceil((y1 - y0) / tile_deg - 1e-9))
    xs = [x0 + (x1 - x0) * i / nx for i in range(nx + 1)]
    ys = [y0 + (y1 - y0) * j / ny for j in range(ny + 1)]
    return [(xs[i], ys[j], xs[i + 1], ys[j + 1]) for j in range(ny) for i in range(nx)]


def bbox_text(bbox):
    return ",".join(f"{v:.7f}" for v in bbox)


def api_time(value):
    return None if value is None else value.strftime("%Y-%m-%dT%H:%M:%SZ")


def parse_date(text, end=False):
    """An ISO 8601 date or date-time (UTC unless it says otherwise) → an aware datetime; a
    bare END date means the end of that day. None for an empty text; ValueError if unreadable."""
    text = (text or "").strip()
    if not text:
        return None
    try:
        value = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"'{text}' is not a date (YYYY-MM-DD) or date and time (YYYY-MM-DDTHH:MM:SS).") from None
    if value.tzinfo is None:
        value = value.replace(tzinfo=timezone.utc)
    if end and len(text) <= 10:
        value += timedelta(days=1) - timedelta(milliseconds=1)
    return value


def in_bbox(client, endpoint, bbox, params, limit=API_LIMIT, progress=None, what="records"):
    """The records of a bbox search endpoint (images, map_features) in a bbox (WGS84), tile by
    tile; a tile that returns `limit` records (the API's cap) is split into four until it is
    MIN_TILE_DEG in size (then a warning is logged). Unique by id, in query order."""
    found, queue = {}, list(tiles(bbox))
    done = 0
    while queue:
        tile = queue.pop(0)
        data = client.get_list(endpoint, {"bbox": bbox_text(tile), **params, "limit": limit},
                               what=f"{what} in {bbox_text(tile)}")
        if len(data) >= limit and max(tile[2] - tile[0], tile[3] - tile[1]) > MIN_TILE_DEG:
            mx, my = (tile[0] + tile[2]) / 2, (tile[1] + tile[3]) / 2
            queue = [(tile[0], tile[1], mx, my), (mx, tile[1], tile[2], my), (tile[0], my, mx, tile[3]),
                     (mx, my, tile[2], tile[3])] + queue
            continue
        if len(data) >= limit:
            client.log(f"The tile {bbox_text(tile)} holds {limit} {what} or more, the most one request returns: "
                       f"some of its {what} may be missing.")
        for record in data:
            found.setdefault(str(record.get("id")), record)
        done += 1
        if progress is not None:
            progress(done / (done + len(queue)))
    return list(found.values())


def images_in_bbox(client, bbox, fields, start=None, end=None, limit=API_LIMIT, progress=None):
    """Image records in a bbox, captured between start and end (aware datetimes or None)."""
    return in_bbox(client, "images", bbox, {"fields": ",".join(fields), "start_captured_at": api_time(start),
                                            "end_captured_at": api_time(end)}, limit, progress, "images")


def images_of_sequences(client, sequences, fields, progress=None):
    """Image records of sequences (image_ids?sequence_id=…, then each image)."""
    out = []
    ids = []
    for seq in sequences:
        found = client.get_list("image_ids", {"sequence_id": seq, "fields": "id"}, what=f"the images of sequence {seq}")
        if not found:
            raise MapillaryError(f"Sequence {seq} has no images on Mapillary (or does not exist).")
        ids += [str(r["id"]) for r in found if "id" in r]
    ids = list(dict.fromkeys(ids))
    for k, image_id in enumerate(ids):
        out.append(client.get_json(image_id, {"fields": ",".join(fields)}, what=f"image {image_id}"))
        if progress is not None:
            progress((k + 1) / len(ids))
    return out


def detections_of(client, image_id):
    return client.get_list(f"{image_id}/detections", {"fields": ",".join(DETECTION_FIELDS)},
                           what=f"the detections of image {image_id}")


def map_features_in_bbox(client, bbox, limit=API_LIMIT):
    return in_bbox(client, "map_features", bbox, {"fields": ",".join(MAP_FEATURE_FIELDS)}, limit,
                   what="map features")


# --- images ----------------------------------------------------------------------------

@dataclass
class MapillaryImage:
    id: str
    lon: float  # the position written (computed or original, as chosen)
    lat: float
    heading: Optional[float]
    position_source: str  # "computed" or "original"
    lon_raw: Optional[float]
    lat_raw: Optional[float]
    heading_raw: Optional[float]
    lon_computed: Optional[float]
    lat_computed: Optional[float]
    heading_computed: Optional[float]
    altitude: Optional[float]
    computed_altitude: Optional[float]
    captured_at: Optional[str]  # ISO 8601, UTC
    captured_ms: Optional[int]
    sequence: Optional[str]
    camera_type: Optional[str]
    projection: str
    width: Optional[int]  # of the original upload
    height: Optional[int]
    focal: Optional[float]  # normalised by the larger side (OpenSfM)
    k1: float
    k2: float
    quality_score: Optional[float]
    thumb_url: Optional[str]


def _point(geometry):
    try:
        lon, lat = (float(v) for v in geometry["coordinates"][:2])
    except (KeyError, TypeError, ValueError):
        return None
    return (lon, lat) if math.isfinite(lon) and math.isfinite(lat) and abs(lat) <= 90 and abs(lon) <= 180 else None


def _number(value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _angle(value):
    value = _number(value)
    return None if value is None else value % 360.0


def thumb_field(size):
    if size not in IMAGE_SIZES:
        raise ValueError(f"image size {size!r}: one of {', '.join(IMAGE_SIZES)}")
    return f"thumb_{size}_url"


def parse_image(record, computed=True, size="2048"):
    """A MapillaryImage from an API image record, or MapillaryDataError. computed: the
    position and heading written are Mapillary's SfM ones (falling back to the original
    where an image has none), else the original GPS and compass angle."""
    image_id = str(record.get("id") or "").strip()
    if not image_id:
        raise MapillaryDataError("a record without an id")
    raw, sfm = _point(record.get("geometry")), _point(record.get("computed_geometry"))
    heading_raw, heading_sfm = _angle(record.get("compass_angle")), _angle(record.get("computed_compass_angle"))
    position, source = (sfm, "computed") if computed and sfm else (raw, "original")
    if position is None:
        raise MapillaryDataError("no position")
    heading = (heading_sfm if heading_sfm is not None else heading_raw) if computed else heading_raw
    camera_type = record.get("camera_type")
    projection = PROJECTION_OF.get(str(camera_type).lower(), PERSPECTIVE) if camera_type else PERSPECTIVE
    params = record.get("camera_parameters") or []
    numbers = [_number(v) for v in params] if isinstance(params, list) else []
    focal = numbers[0] if numbers and numbers[0] and numbers[0] > 0 else None
    k1 = numbers[1] if len(numbers) > 1 and numbers[1] is not None else 0.0
    k2 = numbers[2] if len(numbers) > 2 and numbers[2] is not None else 0.0
    if projection == EQUIRECTANGULAR:
        focal, k1, k2 = None, 0.0, 0.0
    millis = record.get("captured_at")
    try:
        millis = int(millis) if millis is not None else None
        when = datetime.fromtimestamp(millis / 1000.0, timezone.utc) if millis is not None else None
    except (TypeError, ValueError, OverflowError, OSError):
        millis, when = None, None
    captured = None if when is None else when.isoformat(timespec="milliseconds").replace("+00:00", "Z")
    width, height = (int(v) if _number(v) else None for v in (record.get("width"), record.get("height")))
    return MapillaryImage(
        image_id, position[0], position[1], heading, source, *(raw or (None, None)), heading_raw,
        *(sfm or (None, None)), heading_sfm, _number(record.get("altitude")), _number(record.get("computed_altitude")),
        captured, millis, record.get("sequence"), camera_type, projection, width, height, focal, k1, k2,
        _number(record.get("quality_score")), record.get(thumb_field(size)))


def captured_between(image, start=None, end=None):
    if start is None and end is None:
        return True
    if image.captured_ms is None:
        return False
    when = datetime.fromtimestamp(image.captured_ms / 1000.0, timezone.utc)
    return (start is None or when >= start) and (end is None or when <= end)


def usable_images(records, computed=True, size="2048", start=None, end=None):
    """(images, skipped): the MapillaryImages of API records captured between start and end
    with a thumbnail of `size`, in capture order, and (id, reason) of the records not usable."""
    images, skipped = [], []
    for record in records:
        try:
            image = parse_image(record, computed, size)
        except MapillaryDataError as exc:
            skipped.append((str(record.get("id")), str(exc)))
            continue
        if not captured_between(image, start, end):
            continue
        if not image.thumb_url:
            skipped.append((image.id, f"no {size} thumbnail URL"))
            continue
        images.append(image)
    images.sort(key=lambda im: (im.captured_ms is None, im.captured_ms or 0, im.id))
    return images, skipped


def is_complete(path):
    """An image file that is there, readable and not truncated."""
    if not os.path.isfile(path):
        return False
    try:
        read_image_metadata(path)
    except MetadataError:
        return False
    return True


def download(client, url, path, what):
    """Download url to path unless a complete image is there already: written to a temporary
    name and renamed when complete, so that an interrupted download leaves nothing a rerun
    would trust. True when downloaded, False when cached."""
    if is_complete(path):
        return False
    part = path + ".part"
    try:
        body = client.get(url, what)
        with open(part, "wb") as fh:
            fh.write(body)
        if not is_complete(part):
            raise ApiError(f"Mapillary: {what} is not a complete image ({len(body)} bytes).")
        os.replace(part, path)
    finally:
        if os.path.exists(part):
            os.remove(part)
    return True


# --- detections ------------------------------------------------------------------------

def _varint(buf, i):
    shift = value = 0
    while True:
        if i >= len(buf):
            raise MapillaryDataError("truncated vector tile")
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        if b < 0x80:
            return value, i
        shift += 7


def _messages(buf):
    """(field number, value) of a protobuf message: ints for varints, bytes for
    length-delimited fields; fixed-width fields are skipped."""
    i, out = 0, []
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 2:
            n, i = _varint(buf, i)
            value, i = bytes(buf[i:i + n]), i + n
            if i > len(buf):
                raise MapillaryDataError("truncated vector tile")
        elif wire == 1:
            value, i = None, i + 8
        elif wire == 5:
            value, i = None, i + 4
        else:
            raise MapillaryDataError(f"unknown protobuf wire type {wire}")
        out.append((number, value))
    return out


def _packed(buf):
    values, i = [], 0
    while i < len(buf):
        v, i = _varint(buf, i)
        values.append(v)
    return values


def decode_mvt(data):
    """[{name, extent, features: [{type, rings}]}] of a vector tile; rings are lists of
    (x, y) tile coordinates (MoveTo/LineTo/ClosePath decoded, zigzag deltas summed)."""
    layers = []
    for number, value in _messages(data):
        if number != 3 or not isinstance(value, bytes):
            continue
        layer = {"name": None, "extent": 4096, "features": []}
        for n, v in _messages(value):
            if n == 1:
                layer["name"] = v.decode("utf-8", "replace")
            elif n == 5:
                layer["extent"] = v
            elif n == 2:
                feature = {"type": None, "rings": []}
                for fn, fv in _messages(v):
                    if fn == 3:
                        feature["type"] = fv
                    elif fn == 4:
                        feature["rings"] = _rings(_packed(fv) if isinstance(fv, bytes) else [fv])
                layer["features"].append(feature)
        layers.append(layer)
    return layers


def _zigzag(n):
    return (n >> 1) ^ -(n & 1)


def _rings(commands):
    rings, x, y, i = [], 0, 0, 0
    while i < len(commands):
        command, count = commands[i] & 7, commands[i] >> 3
        i += 1
        if command in (1, 2):
            for _ in range(count):
                if i + 2 > len(commands):
                    raise MapillaryDataError("truncated vector tile geometry")
                x, y = x + _zigzag(commands[i]), y + _zigzag(commands[i + 1])
                i += 2
                if command == 1:
                    rings.append([])
                if not rings:
                    raise MapillaryDataError("vector tile geometry draws a line before moving")
                rings[-1].append((x, y))
        elif command == 7:
            continue
        else:
            raise MapillaryDataError(f"unknown vector tile command {command}")
    return rings


def detection_box(geometry):
    """The bounding box (x_min, y_min, x_max, y_max), normalised to [0, 1] of the image's width
    and height (y down), of a detection's base64 vector-tile geometry."""
    try:
        data = base64.b64decode(geometry, validate=False)
    except (TypeError, ValueError) as exc:
        raise MapillaryDataError(f"geometry is not base64 ({exc})") from None
    points, extent = [], None
    for layer in decode_mvt(data):
        for feature in layer["features"]:
            for ring in feature["rings"]:
                points += ring
                extent = layer["extent"]
    if not points or not extent:
        raise MapillaryDataError("geometry holds no polygon")
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return min(xs) / extent, min(ys) / extent, max(xs) / extent, max(ys) / extent


def parse_class_patterns(text):
    """'pattern=class;…' (fnmatch patterns over Mapillary's values, e.g.
    'object--traffic-light--*=traffic_light') before the defaults; ValueError if malformed."""
    out = []
    for part in (text or "").split(";"):
        if not part.strip():
            continue
        pattern, sep, cls = part.partition("=")
        if not sep or not pattern.strip() or not cls.strip():
            raise ValueError(f"Class map entry '{part.strip()}' is not 'value=class' (the value may use *).")
        out.append((pattern.strip(), cls.strip()))
    return out + list(DEFAULT_CLASS_PATTERNS)


def class_of(value, patterns):
    for pattern, cls in patterns:
        if fnmatchcase(value, pattern):
            return cls
    return None


def _undistort(xn, yn, image):
    """Normalised image coordinates → (X/Z, Y/Z) of the ray, inverting OpenSfM's model."""
    f, k1, k2 = image.focal, image.k1, image.k2
    px, py = xn / f, yn / f
    if image.projection == FISHEYE:
        rho = math.hypot(px, py)
        if rho == 0:
            return 0.0, 0.0
        theta = rho
        for _ in range(50):
            t2 = theta * theta
            g = theta * (1 + k1 * t2 + k2 * t2 * t2) - rho
            dg = 1 + 3 * k1 * t2 + 5 * k2 * t2 * t2
            theta -= g / dg
        if not 0 <= theta < math.pi / 2 - 1e-3:
            raise MapillaryDataError("the box lies beyond 90° of the fisheye's axis")
        scale = math.tan(theta) / rho
        return px * scale, py * scale
    qx, qy = px, py
    for _ in range(50):
        r2 = qx * qx + qy * qy
        d = 1 + k1 * r2 + k2 * r2 * r2
        qx, qy = px / d, py / d
    return qx, qy


def image_geometry(image, width, height):
    """The core.detections.ImageGeometry of an image downloaded at width × height: an
    equirectangular panorama, or the undistorted pinhole image of the same size and focal
    (its column in a `width`-wide virtual panorama: triangulate with CAMERAS gives the same
    bearing back)."""
    if image.heading is None:
        raise MapillaryDataError("no compass angle")
    if image.projection == EQUIRECTANGULAR:
        return ImageGeometry(image.id, width, height, image.heading, width)
    if image.focal is None:
        raise MapillaryDataError("no focal length in camera_parameters")
    return ImageGeometry(image.id, width, height, image.heading, width, None, 0.0, image.focal * max(width, height))


def pinhole_box(box, image, width, height):
    """A normalised box (y down) → pixels of the image; for perspective and fisheye images
    its edges (through the box centre) moved to the undistorted pinhole image."""
    box = [min(max(v, 0.0), 1.0) for v in box]  # a tile's buffer may reach past its extent
    x0, y0, x1, y1 = box[0] * width, box[1] * height, box[2] * width, box[3] * height
    if image.projection == EQUIRECTANGULAR:
        return x0, y0, x1, y1
    s, cx, cy = float(max(width, height)), (x0 + x1) / 2, (y0 + y1) / 2
    f_px = image.focal * s

    def move(x, y):
        a, b = _undistort((x - width / 2) / s, (y - height / 2) / s, image)
        return width / 2 + f_px * a, height / 2 + f_px * b

    # a barrel-distorted image's corners undistort beyond its frame: keep the box inside it
    # (then flagged edge_cut, as a box at the frame's edge is)
    return (max(0.0, move(x0, cy)[0]), max(0.0, move(cx, y0)[1]), min(float(width), move(x1, cy)[0]),
            min(float(height), move(cx, y1)[1]))


def detection_boxes(records, image, width, height, patterns):
    """Boxes (core.detections.Box in the undistorted image, label = Mapillary's value) of an
    image's detection records whose value maps to a class, and [(value, reason)] of the others."""
    boxes, originals, skipped = [], [], []
    for record in records:
        value = str(record.get("value") or "")
        if class_of(value, patterns) is None:
            skipped.append((value, "its value maps to no class (CLASS_MAP)"))
            continue
        try:
            box = detection_box(record.get("geometry") or "")
            x0, y0, x1, y1 = pinhole_box(box, image, width, height)
        except MapillaryDataError as exc:
            skipped.append((value, str(exc)))
            continue
        boxes.append(Box(image.id, x0, y0, x1, y1, value))
        originals.append((box[0] * width, box[1] * height, box[2] * width, box[3] * height))
    return boxes, originals, skipped


def heading_delta_deg(image):
    """computed − original compass angle in [−180, 180) (None without both)."""
    if image.heading_raw is None or image.heading_computed is None:
        return None
    return float(heading_difference(image.heading_computed, image.heading_raw))


def shift_m(image):
    """Metres between the original and the computed position (None without both)."""
    from .geodesy import ellipsoidal_distance

    if None in (image.lon_raw, image.lat_raw, image.lon_computed, image.lat_computed):
        return None
    return float(ellipsoidal_distance(image.lon_raw, image.lat_raw, image.lon_computed, image.lat_computed))


def feature_row(record, patterns):
    """(lon, lat, attributes) of a map feature record, or None without a position."""
    point = _point(record.get("geometry"))
    if point is None:
        return None
    value = str(record.get("object_value") or "")
    images = (record.get("images") or {}).get("data") or []
    ids = [str(i.get("id")) for i in images if isinstance(i, dict) and i.get("id") is not None]
    return point[0], point[1], [str(record.get("id")), value, record.get("object_type"), class_of(value, patterns),
                                record.get("first_seen_at"), record.get("last_seen_at"), len(ids), ",".join(ids)]

