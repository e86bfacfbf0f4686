"""geotagger:importmapillary against a local stand-in for the Mapillary Graph API and its image
CDN (two http.server threads on 127.0.0.1) serving real API v4 responses (test/data/mapillary,
see its README): cameras' fields equal the fixtures', detections' bearings against a hand
computation, retries on 429 and transient errors, the invalid-token error, the token kept out of
every log and output, a rerun that downloads nothing, a cancel that leaves no partial file, and
the real qgis_process. No test touches the internet."""
import base64
import http.server
import io
import json
import math
import re
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from types import SimpleNamespace
from urllib.parse import parse_qs, urlsplit

import processing
import pytest
from PIL import Image
from qgis.core import QgsProcessingException, QgsProcessingFeedback, QgsVectorLayer

from street_asset_geotagger.algorithms.importmapillary import ImportMapillaryAlgorithm
from street_asset_geotagger.algorithms.importpanoramas import CAMERA_FIELDS
from street_asset_geotagger.algorithms.layers import is_null
from street_asset_geotagger.algorithms.schemas import DETECTION_FIELDS
from street_asset_geotagger.core import mapillary as mly
from street_asset_geotagger.core.progress import Cancelled

DATA = Path(__file__).resolve().parent / "data" / "mapillary"
TOKEN = "MLY|4711471147114711|0123456789abcdef0123456789abcdef"
SEQUENCE = "7nfcwfvjdtphz7yj6zat6a"
#: The Colorado sequence's images lie in this box (lon/lat, WGS84).
COLORADO = (-108.5712, 39.0655, -108.5705, 39.0695)
MENORCA = (4.1440, 39.8645, 4.1455, 39.8655)  # the spherical image 1386976845208976


def load(path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


ENTITIES = {r["id"]: r for r in (load(p) for p in sorted((DATA / "josm" / "graph").glob("*.json"))
                                 + sorted((DATA / "trekview").glob("*.json"))) if "id" in r}
IMAGES = {k: v for k, v in ENTITIES.items() if "camera_type" in v}
FEATURES = {k: v for k, v in ENTITIES.items() if "object_value" in v}
DETECTIONS = {p.parent.name: load(p) for p in (DATA / "josm" / "graph").glob("*/detections.json")}
DETECTIONS["1386976845208976"] = DETECTIONS["308609047601518"]
COLORADO_IDS = [k for k, v in IMAGES.items() if v["sequence"] == SEQUENCE]


def position(record):
    return (record.get("computed_geometry") or record["geometry"])["coordinates"]


class FakeMapillary:
    """The Graph API (api_url) and an image CDN (cdn_url) on 127.0.0.1."""

    def __init__(self):
        self.requests, self.cdn_requests = [], []
        self.fail = {}  # path → [(status, fixture name)] answered first, in order
        self.stall = set()  # image ids whose download stops halfway until released
        self.stalled, self.release = threading.Event(), threading.Event()
        self.jpegs = {}
        self.lock = threading.Lock()
        self.api = self._serve(self._api)
        self.cdn = self._serve(self._cdn)
        self.api_url = f"http://127.0.0.1:{self.api.server_address[1]}"
        self.cdn_url = f"http://127.0.0.1:{self.cdn.server_address[1]}"

    def _serve(self, handle):
        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802
                handle(self)

            def log_message(self, *args):
                pass

        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        server.daemon_threads = True
        threading.Thread(target=server.serve_forever, daemon=True).start()
        return server

    def close(self):
        self.release.set()
        for server in (self.api, self.cdn):
            server.shutdown()
            server.server_close()

    @staticmethod
    def _send(handler, status, body, content_type="application/json"):
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        handler.send_response(status)
        handler.send_header("Content-Type", content_type)
        handler.send_header("Content-Length", str(len(data)))
        handler.end_headers()
        handler.wfile.write(data)

    def _fields(self, record, query):
        fields = query.get("fields", [""])[0].split(",")
        out = {k: record[k] for k in fields if k in record}
        out["id"] = record["id"]
        for name in fields:
            match = re.fullmatch(r"thumb_(\d+|original)_url", name)
            if match:
                out[name] = f"{self.cdn_url}/{record['id']}/{match.group(1)}.jpg"
        return out

    def _api(self, handler):
        url = urlsplit(handler.path)
        query = parse_qs(url.query)
        path = url.path.rstrip("/")
        with self.lock:
            self.requests.append((path, query, handler.headers.get("Authorization")))
            queued = self.fail.get(path) or []
            failure = queued.pop(0) if queued else None
        if handler.headers.get("Authorization") != f"OAuth {TOKEN}":
            return self._send(handler, 401, load(DATA / "josm" / "graph" / "internal_server_error.json"))
        if failure:
            return self._send(handler, failure[0], load(DATA / "josm" / "graph" / failure[1]))
        if path == "/images":
            x0, y0, x1, y1 = map(float, query["bbox"][0].split(","))
            limit = int(query.get("limit", ["2000"])[0])
            data = [self._fields(r, query) for r in IMAGES.values()
                    if x0 <= position(r)[0] <= x1 and y0 <= position(r)[1] <= y1][:limit]
            return self._send(handler, 200, {"data": data})
        if path == "/image_ids":
            seq = query["sequence_id"][0]
            path = DATA / "josm" / "graph" / "image_ids" / f"{seq}.json"
            return self._send(handler, 200, load(path) if path.exists() else {"data": []})
        if path == "/map_features":
            return self._send(handler, 200, {"data": [self._fields(r, query) for r in FEATURES.values()]})
        match = re.fullmatch(r"/(\d+)(/detections)?", path)
        if match and match.group(2):
            found = DETECTIONS.get(match.group(1), {"data": []})["data"]
            return self._send(handler, 200, {"data": [self._fields(r, query) for r in found]})
        if match and match.group(1) in ENTITIES:
            return self._send(handler, 200, self._fields(ENTITIES[match.group(1)], query))
        return self._send(handler, 404, {"error": {"message": f"no {path} here", "code": 100}})

    def jpeg(self, image_id, size):
        record = IMAGES[image_id]
        width = record["width"] if size == "original" else int(size)
        height = round(width * record["height"] / record["width"])
        key = (image_id, width)
        if key not in self.jpegs:
            buffer = io.BytesIO()
            Image.new("RGB", (width, height), (int(image_id) % 251, 90, 160)).save(buffer, "JPEG", quality=80)
            self.jpegs[key] = buffer.getvalue()
        return self.jpegs[key]

    def _cdn(self, handler):
        image_id, size = re.fullmatch(r"/(\d+)/(\w+)\.jpg", urlsplit(handler.path).path).groups()
        with self.lock:
            self.cdn_requests.append((image_id, handler.headers.get("Authorization")))
        data = self.jpeg(image_id, size)
        if image_id not in self.stall:
            return self._send(handler, 200, data, "image/jpeg")
        handler.send_response(200)
        handler.send_header("Content-Type", "image/jpeg")
        handler.send_header("Content-Length", str(len(data)))
        handler.end_headers()
        try:
            handler.wfile.write(data[:len(data) // 2])
            handler.wfile.flush()
            self.stalled.set()
            self.release.wait(20)
            handler.wfile.write(data[len(data) // 2:])
        except OSError:
            pass


@pytest.fixture
def server():
    fake = FakeMapillary()
    yield fake
    fake.close()


class Feedback(QgsProcessingFeedback):
    """Keeps every message the algorithm writes."""

    def __init__(self):
        super().__init__()
        self.messages = []

    def pushInfo(self, info):  # noqa: N802
        self.messages.append(info)
        super().pushInfo(info)

    def pushWarning(self, warning):  # noqa: N802
        self.messages.append(warning)
        super().pushWarning(warning)

    def pushDebugInfo(self, info):  # noqa: N802
        self.messages.append(info)
        super().pushDebugInfo(info)

    def reportError(self, error, fatalError=False):  # noqa: N802, N803
        self.messages.append(error)
        super().reportError(error, fatalError)

    @property
    def log(self):
        return "\n".join(self.messages)


def run(context, server, tmp_path, feedback=None, **params):
    alg = ImportMapillaryAlgorithm()
    alg.initAlgorithm()
    params.setdefault("ACCESS_TOKEN", TOKEN)
    params.setdefault("API_URL", server.api_url)
    params.setdefault("FOLDER", str(tmp_path / "images"))
    params.setdefault("IMAGE_SIZE", 0)  # 256 px
    params.setdefault("CAMERAS", "memory:")
    if "EXTENT" in params and not isinstance(params["EXTENT"], str):
        x0, y0, x1, y1 = params["EXTENT"]
        params["EXTENT"] = f"{x0},{x1},{y0},{y1} [EPSG:4326]"
    return processing.run(alg, params, context=context, feedback=feedback or Feedback())


def rows(layer):
    out = {}
    for f in layer.getFeatures():
        row = dict(zip(layer.fields().names(), f.attributes()))
        row["_point"] = f.geometry().asPoint()
        out.setdefault(row.get("pano_id") or row.get("feature_id"), []).append(row)
    return out


def iso(millis):
    return datetime.fromtimestamp(millis / 1000, timezone.utc).isoformat(timespec="milliseconds").replace(
        "+00:00", "Z")


# --- the cameras --------------------------------------------------------------------------

def test_extent_imports_the_cameras_with_the_fixtures_fields(context, server, tmp_path):
    res = run(context, server, tmp_path, EXTENT=COLORADO)
    layer = res["CAMERAS"]
    assert res["IMAGES"] == 8 and res["DOWNLOADED"] == 8 and res["CACHED"] == 0 and res["SKIPPED"] == 0
    names = layer.fields().names()
    assert names[:len(CAMERA_FIELDS)] == [n for n, _ in CAMERA_FIELDS]  # importpanoramas' layer first
    assert layer.crs().authid() == "EPSG:4326"
    cams = rows(layer)
    assert sorted(cams) == sorted(COLORADO_IDS)
    for image_id, (cam,) in cams.items():
        r = IMAGES[image_id]
        assert cam["_point"].x() == pytest.approx(r["computed_geometry"]["coordinates"][0], abs=1e-9)
        assert cam["_point"].y() == pytest.approx(r["computed_geometry"]["coordinates"][1], abs=1e-9)
        assert (cam["lon_raw"], cam["lat_raw"]) == pytest.approx(r["geometry"]["coordinates"], abs=1e-12)
        assert cam["heading"] == pytest.approx(r["computed_compass_angle"] % 360)
        assert cam["heading_raw"] == pytest.approx(r["compass_angle"])
        assert cam["altitude"] == pytest.approx(r["altitude"])
        assert cam["computed_altitude"] == pytest.approx(r["computed_altitude"])
        assert cam["captured_at"] == iso(r["captured_at"])
        assert cam["sequence"] == SEQUENCE and cam["projection"] == "perspective"
        assert (cam["width"], cam["height"]) == (256, 192)  # the 256 px thumbnail of 4160 × 3120
        assert (cam["original_width"], cam["original_height"]) == (4160, 3120)
        assert cam["focal_px"] == pytest.approx(r["camera_parameters"][0] * 256)
        assert (cam["k1"], cam["k2"]) == pytest.approx(r["camera_parameters"][1:])
        assert cam["position_source"] == "computed"
        delta = (r["computed_compass_angle"] - r["compass_angle"] + 180) % 360 - 180
        assert cam["heading_delta_deg"] == pytest.approx(delta)
        assert Path(cam["image"]) == tmp_path / "images" / "256" / f"{image_id}.jpg"
        assert Image.open(cam["image"]).size == (256, 192)
    # shift_m of 148137757289079: computed − original = −1.9223e-7° lon (× 86,440 m/° at 39.07° N) and
    # −2.5075e-7° lat (× 111,030 m/°): 0.0166 m west, 0.0278 m south
    assert cams["148137757289079"][0]["shift_m"] == pytest.approx(math.hypot(0.0166, 0.0278), abs=2e-4)
    # the token went to the API in the header only, never to the CDN, never in a URL
    assert all(auth == f"OAuth {TOKEN}" for _, _, auth in server.requests)
    assert all(auth is None for _, auth in server.cdn_requests) and len(server.cdn_requests) == 8
    assert all(TOKEN not in json.dumps(q) for _, q, _ in server.requests)


def test_original_positions_and_a_sequence(context, server, tmp_path):
    res = run(context, server, tmp_path, SEQUENCE=SEQUENCE, POSITIONS=1)
    cams = rows(res["CAMERAS"])
    assert sorted(cams) == sorted(COLORADO_IDS) and res["IMAGES"] == 8
    for image_id, (cam,) in cams.items():
        r = IMAGES[image_id]
        assert (cam["_point"].x(), cam["_point"].y()) == pytest.approx(r["geometry"]["coordinates"], abs=1e-9)
        assert cam["heading"] == pytest.approx(r["compass_angle"])
        assert cam["heading_computed"] == pytest.approx(r["computed_compass_angle"] % 360)
        assert cam["position_source"] == "original"
    paths = [p for p, _, _ in server.requests]
    assert paths.count("/image_ids") == 1 and all(f"/{i}" in paths for i in COLORADO_IDS)
    order = [cam[0]["captured_at"] for cam in sorted(cams.values(), key=lambda c: c[0]["captured_at"])]
    feats = [f["pano_id"] for f in res["CAMERAS"].getFeatures()]
    assert [cams[i][0]["captured_at"] for i in feats] == order  # in capture order


def test_spherical_images_are_equirectangular_without_a_focal(context, server, tmp_path):
    res = run(context, server, tmp_path, EXTENT=MENORCA)
    (cam,) = rows(res["CAMERAS"])["1386976845208976"]
    assert cam["projection"] == "equirectangular" and cam["camera_type"] == "spherical"
    assert (cam["width"], cam["height"]) == (256, 128) and is_null(cam["focal_px"])
    assert cam["heading"] == pytest.approx(165.86355589155) and cam["heading_raw"] == pytest.approx(43.370713358692)


def test_dates_filter_and_an_extent_without_images_is_a_clear_error(context, server, tmp_path):
    with pytest.raises(QgsProcessingException, match="No Mapillary images in the extent .*captured between"):
        run(context, server, tmp_path, EXTENT=COLORADO, END_DATE="2019-07-20")
    res = run(context, server, tmp_path, EXTENT=COLORADO, START_DATE="2019-07-21", END_DATE="2019-07-21")
    assert res["IMAGES"] == 8
    with pytest.raises(QgsProcessingException, match="No Mapillary images in the extent"):
        run(context, server, tmp_path, EXTENT=(10.0, 10.0, 10.005, 10.005))
    with pytest.raises(QgsProcessingException, match="either an extent"):
        run(context, server, tmp_path, EXTENT=COLORADO, SEQUENCE=SEQUENCE)
    with pytest.raises(QgsProcessingException, match="not a date"):
        run(context, server, tmp_path, EXTENT=COLORADO, START_DATE="last week")


# --- detections ----------------------------------------------------------------------------

def hand_box(geometry, packed_hex):
    """The box of a one-ring vector tile, decoded by hand from its geometry commands: the test
    checks that those bytes are in the tile, then sums the zigzag deltas itself."""
    data = base64.b64decode(geometry)
    packed = bytes.fromhex(packed_hex)
    assert packed in data and data.endswith(bytes.fromhex("28 80 20 78 01"))  # extent 4096, version 1
    return packed


def test_detections_bearings_by_hand_and_the_importdetections_layer(context, server, tmp_path):
    res = run(context, server, tmp_path, EXTENT=COLORADO, DETECTIONS="memory:")
    layer = res["DETECTIONS"]
    assert layer.fields().names() == [n for n, _ in DETECTION_FIELDS]
    dets = rows(layer)
    # the only detection of 311681117131457, an information sign; its tile geometry is
    # MoveTo(1) (6718, 4554) → (3359, 2277); LineTo(3) (456, 0) (0, 316) (455, 0) → +228, +158, −228;
    # ClosePath: x from 3359 to 3587, y from 2277 to 2435, of 4096.
    record = DETECTIONS["311681117131457"]["data"][0]
    hand_box(record["geometry"], "09 be 34 ca 23 1a c8 03 00 00 bc 02 c7 03 00 0f")
    (d,) = dets["311681117131457"]
    image = IMAGES["311681117131457"]  # camera_parameters [0.85, 0, 0], 4160 × 3120: x_n = (u − 1/2)·1
    u = (3359 + 3587) / 2 / 4096
    bearing = (image["computed_compass_angle"] + math.degrees(math.atan((u - 0.5) / 0.85))) % 360
    assert d["bearing"] == pytest.approx(bearing, abs=1e-6) and d["bearing"] == pytest.approx(7.2037, abs=1e-4)
    assert d["class"] == "traffic_sign" and d["label"] == "information--general-directions--g1"
    assert (d["x_min"], d["y_min"], d["x_max"], d["y_max"]) == pytest.approx(
        (3359 / 4096 * 256, 2277 / 4096 * 192, 3587 / 4096 * 256, 2435 / 4096 * 192))
    assert d["image"] == "311681117131457" and is_null(d["view"])
    # depth from the box height (traffic_sign 0.75 m): f = 0.85 · 256 px, the box 7.4 px high
    f = 0.85 * 256
    cx = (3359 + 3587) / 2 / 4096 * 256 - 128
    r = math.hypot(f, cx)
    depth = 0.75 / ((96 - 2277 / 4096 * 192) / r - (96 - 2435 / 4096 * 192) / r)
    assert d["depth"] == pytest.approx(depth, rel=1e-6) and d["depth_source"] == "box_height"
    # triangulate's CAMERAS mode gives the bearing back from pano_id + column
    (cam,) = rows(res["CAMERAS"])["311681117131457"]
    from street_asset_geotagger.core.panorama import column_to_bearing
    assert float(column_to_bearing(d["column"], cam["width"], cam["heading"])) == pytest.approx(bearing, abs=1e-6)
    # the point is the camera's
    assert (d["_point"].x(), d["_point"].y()) == pytest.approx((cam["_point"].x(), cam["_point"].y()))
    # classes: signs, lights and utility poles kept; junction boxes, the zebra crossing, advertisements skipped
    classes = sorted(x["class"] for v in dets.values() for x in v)
    total = sum(len(v["data"]) for k, v in DETECTIONS.items() if k in COLORADO_IDS)
    values = [x["value"] for k, v in DETECTIONS.items() if k in COLORADO_IDS for x in v["data"]]
    mapped = [v for v in values if mly.class_of(v, mly.DEFAULT_CLASS_PATTERNS)]
    assert res["DETECTION_COUNT"] == len(mapped) == len(classes) < total
    assert set(classes) == {"pole", "traffic_sign", "traffic_light"}  # object--traffic-light--general-upright


def test_detections_in_a_spherical_image(context, server, tmp_path):
    res = run(context, server, tmp_path, EXTENT=MENORCA, DETECTIONS="memory:",
              CLASS_MAP="object--junction-box=junction_box")
    dets = rows(res["DETECTIONS"])["1386976845208976"]
    # the sign of 308609047601518's detections: MoveTo (212, 5150) → (106, 2575); LineTo (118, 0)
    # (0, 110) (117, 0) → +59, +55, −59: x from 106 to 165 of 4096
    record = DETECTIONS["1386976845208976"]["data"][0]
    hand_box(record["geometry"], "09 d4 01 9e 28 1a 76 00 00 6e 75 00 0f")
    (sign,) = [d for d in dets if d["class"] == "traffic_sign"]
    bearing = (165.86355589155 + ((106 + 165) / 2 / 4096 - 0.5) * 360) % 360
    assert sign["bearing"] == pytest.approx(bearing, abs=1e-6)
    assert sign["column"] == pytest.approx((106 + 165) / 2 / 4096 * 256 - 0.5)
    assert {d["class"] for d in dets} == {"traffic_sign", "pole", "junction_box"}  # the user's map adds one


def test_camera_models_invert_opensfms_projection():
    for projection, k1, k2 in (("perspective", -0.12, 0.03), ("fisheye", -0.05, 0.01)):
        image = SimpleNamespace(projection=projection, focal=0.7, k1=k1, k2=k2)
        for a, b in ((0.3, -0.2), (-0.6, 0.4), (0.0, 0.0)):
            if projection == "fisheye":
                theta = math.atan(math.hypot(a, b))
                d = 1 + k1 * theta ** 2 + k2 * theta ** 4
                scale = 0.7 * d * theta / math.hypot(a, b) if (a or b) else 0.0
            else:
                r2 = a * a + b * b
                scale = 0.7 * (1 + k1 * r2 + k2 * r2 * r2)
            assert mly._undistort(a * scale, b * scale, image) == pytest.approx((a, b), abs=1e-9)


def test_records_without_position_or_thumbnail_are_skipped_with_a_reason():
    good = dict(IMAGES["311681117131457"], thumb_256_url="http://cdn/x.jpg")
    no_sfm = {k: v for k, v in good.items() if not k.startswith("computed")}
    records = [good, {k: v for k, v in good.items() if "geometry" not in k}, {**good, "id": "2", "thumb_256_url": None},
               {**no_sfm, "id": "3"}, {"camera_type": "perspective"}]
    images, skipped = mly.usable_images(records, size="256")
    assert [i.id for i in images] == ["3", "311681117131457"]  # one capture time: by id
    assert images[0].position_source == "original" and images[0].heading == pytest.approx(good["compass_angle"])
    assert skipped == [("311681117131457", "no position"), ("2", "no 256 thumbnail URL"),
                       ("None", "a record without an id")]


def test_a_box_at_the_edge_of_a_barrel_distorted_image_stays_inside_it():
    image = SimpleNamespace(projection="perspective", focal=0.7, k1=-0.12, k2=0.0)
    x0, y0, x1, y1 = mly.pinhole_box((0.0, 0.4, 0.05, 0.6), image, 400, 300)
    assert x0 == 0.0 and 0 < x1 < 20 and 0 < y0 < 150 < y1 < 300
    # undistorting moves points outward (k1 < 0), the more the farther from the centre
    a, _ = mly._undistort(-0.45, 0.0, image)
    assert a < -0.45 / 0.7


def test_vector_tile_decoder_on_real_geometries():
    for image_id, records in DETECTIONS.items():
        for record in records["data"]:
            (layer,) = mly.decode_mvt(base64.b64decode(record["geometry"]))
            assert layer["name"] == "mpy-or" and layer["extent"] == 4096
            assert all(f["type"] == 3 and f["rings"] for f in layer["features"])
            x0, y0, x1, y1 = mly.detection_box(record["geometry"])
            assert 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1
    with pytest.raises(mly.MapillaryDataError):
        mly.detection_box(base64.b64encode(b"\x1a\x05\x0a\x03abc").decode())  # a layer without features
    with pytest.raises(mly.MapillaryDataError):
        mly.detection_box(record["geometry"][:20])  # cut off


# --- map features ---------------------------------------------------------------------------

def test_map_features(context, server, tmp_path):
    res = run(context, server, tmp_path, EXTENT=COLORADO, MAP_FEATURES="memory:")
    (f,) = rows(res["MAP_FEATURES"])["496980935069177"]
    r = FEATURES["496980935069177"]
    assert (f["_point"].x(), f["_point"].y()) == pytest.approx(r["geometry"]["coordinates"], abs=1e-9)
    assert (f["object_value"], f["object_type"], f["first_seen_at"], f["last_seen_at"]) == (
        r["object_value"], r["object_type"], r["first_seen_at"], r["last_seen_at"])
    assert f["n_images"] == 3 and f["images"] == ",".join(i["id"] for i in r["images"]["data"])
    assert f["class"] == "traffic_sign" and res["MAP_FEATURE_COUNT"] == 1


# --- behaviour ------------------------------------------------------------------------------

def test_429_and_transient_errors_are_retried_with_the_wait_in_the_log(context, server, tmp_path):
    server.fail["/images"] = [(429, "application_request_limit_reached.json")]
    server.fail["/311681117131457/detections"] = [(500, "application_request_limit_reached.json")]
    feedback = Feedback()
    res = run(context, server, tmp_path, feedback, EXTENT=COLORADO, DETECTIONS="memory:")
    assert res["IMAGES"] == 8 and len(rows(res["DETECTIONS"])["311681117131457"]) == 1
    assert "HTTP 429, error 4: Application request limit reached for images in" in feedback.log
    assert "waiting 1 s before retry 1 of 5" in feedback.log
    assert "HTTP 500, error 4" in feedback.log
    assert [p for p, _, _ in server.requests].count("/images") == 2


def test_retries_are_bounded(server):
    server.fail["/images"] = [(429, "application_request_limit_reached.json")] * 10
    waits = []
    client = mly.Client(urllib_transport, TOKEN, server.api_url, log=waits.append, sleep=lambda s: None,
                        max_retries=3, backoff_s=0.01)
    with pytest.raises(mly.ApiError, match="after 4 tries"):
        mly.images_in_bbox(client, COLORADO, ("id",))
    assert len(waits) == 3 and "retry 3 of 3" in waits[-1]


def test_an_invalid_token_is_a_clear_error_without_the_token(context, server, tmp_path):
    wrong = "MLY|999|not-the-right-one"
    feedback = Feedback()
    with pytest.raises(QgsProcessingException) as error:
        run(context, server, tmp_path, feedback, EXTENT=COLORADO, ACCESS_TOKEN=wrong)
    assert "refused the access token (error 190: Invalid OAuth 2.0 Access Token)" in str(error.value)
    assert wrong not in str(error.value) and wrong not in feedback.log
    assert len(server.requests) == 1  # no retry


def test_no_token_at_all(context, server, tmp_path, monkeypatch):
    monkeypatch.delenv("MAPILLARY_ACCESS_TOKEN", raising=False)
    with pytest.raises(QgsProcessingException, match="No Mapillary access token"):
        run(context, server, tmp_path, EXTENT=COLORADO, ACCESS_TOKEN="")


def test_the_token_is_in_no_log_and_no_output(context, server, tmp_path, monkeypatch):
    monkeypatch.setenv("MAPILLARY_ACCESS_TOKEN", TOKEN)
    server.fail["/images"] = [(429, "application_request_limit_reached.json")]
    feedback = Feedback()
    out = tmp_path / "out.gpkg"
    res = run(context, server, tmp_path, feedback, EXTENT=COLORADO, ACCESS_TOKEN="",
              CAMERAS=f"ogr:dbname='{out}' table=\"cameras\" (geom)",
              DETECTIONS=f"ogr:dbname='{out}' table=\"detections\" (geom)",
              MAP_FEATURES=f"ogr:dbname='{out}' table=\"features\" (geom)")
    assert res["IMAGES"] == 8 and res["DETECTION_COUNT"] > 0
    assert TOKEN not in feedback.log and TOKEN not in json.dumps({k: str(v) for k, v in res.items()})
    for path in tmp_path.rglob("*"):
        if path.is_file():
            assert TOKEN.encode() not in path.read_bytes(), path
    assert all(auth == f"OAuth {TOKEN}" for _, _, auth in server.requests)


def test_rerun_downloads_nothing_and_a_truncated_file_is_fetched_again(context, server, tmp_path):
    first = run(context, server, tmp_path, EXTENT=COLORADO)
    assert first["DOWNLOADED"] == 8
    server.cdn_requests.clear()
    second = run(context, server, tmp_path, EXTENT=COLORADO)
    assert second["DOWNLOADED"] == 0 and second["CACHED"] == 8 and server.cdn_requests == []
    cut = tmp_path / "images" / "256" / "311681117131457.jpg"
    cut.write_bytes(cut.read_bytes()[:500])  # as an interrupted copy by another tool would leave it
    third = run(context, server, tmp_path, EXTENT=COLORADO)
    assert third["DOWNLOADED"] == 1 and [i for i, _ in server.cdn_requests] == ["311681117131457"]
    assert Image.open(cut).size == (256, 192)


def test_cancel_during_a_download_leaves_no_partial_file(context, server, tmp_path):
    order = sorted(COLORADO_IDS, key=lambda i: IMAGES[i]["captured_at"])
    server.stall = {order[2]}
    feedback = Feedback()

    def press_cancel():  # as the Processing dialog does, from another thread than the algorithm's
        if server.stalled.wait(20):
            feedback.cancel()

    threading.Thread(target=press_cancel, daemon=True).start()
    started = time.monotonic()
    res = run(context, server, tmp_path, feedback, EXTENT=COLORADO)
    assert time.monotonic() - started < 10  # the download was aborted, not waited for
    assert "CAMERAS" not in res or not res["CAMERAS"]
    folder = tmp_path / "images" / "256"
    assert sorted(p.name for p in folder.iterdir()) == sorted(f"{i}.jpg" for i in order[:2])  # no .part
    server.stall, server.cdn_requests = set(), []
    server.release.set()
    again = run(context, server, tmp_path, EXTENT=COLORADO)
    assert again["DOWNLOADED"] == 6 and again["CACHED"] == 2
    assert sorted(i for i, _ in server.cdn_requests) == sorted(order[2:])


def test_cancel_between_requests(server):
    calls = []
    client = mly.Client(urllib_transport, TOKEN, server.api_url, cancelled=lambda: len(calls) > 0)
    calls.append(1)
    with pytest.raises(Cancelled):
        client.get_json("images", {"bbox": "0,0,1,1"})
    assert server.requests == []


def test_tiles_that_hit_the_cap_are_split(server):
    client = mly.Client(urllib_transport, TOKEN, server.api_url)
    found = mly.images_in_bbox(client, COLORADO, ("id", "geometry", "computed_geometry"), limit=3)
    assert sorted(r["id"] for r in found) == sorted(COLORADO_IDS)
    assert len(server.requests) > 4  # the first tile held more than 3: split, and split again
    assert len(mly.tiles((0.0, 0.0, 0.025, 0.01))) == 3
    # two images at one position (338231874314914 repeats 135511895288847) and a cap of one: split
    # down to the smallest tiles, one of which still holds two — one comes back, and the log says
    # that such a tile may miss some (a tile of exactly one image at the cap says so too)
    warnings = []
    capped = mly.Client(urllib_transport, TOKEN, server.api_url, log=warnings.append)
    found = mly.images_in_bbox(capped, COLORADO, ("id", "geometry", "computed_geometry"), limit=1)
    assert len(found) == 7 and len(warnings) == 7
    assert all("images or more, the most one request returns: some of its images may be missing" in w for w in warnings)


AUTH_SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1]); sys.path.append("/usr/share/qgis/python/plugins")
from qgis.core import QgsApplication, QgsAuthMethodConfig
app = QgsApplication([], False, sys.argv[2]); app.initQgis()
from processing.core.Processing import Processing
Processing.initialize()
import processing
from street_asset_geotagger.algorithms.importmapillary import ImportMapillaryAlgorithm
manager = QgsApplication.authManager()
assert manager.setMasterPassword("test-master-password", True)
config = QgsAuthMethodConfig("Basic"); config.setName("mapillary"); config.setConfig("username", "me")
config.setConfig("password", sys.argv[3])
assert manager.storeAuthenticationConfig(config)[0]
alg = ImportMapillaryAlgorithm(); alg.initAlgorithm()
res = processing.run(alg, {"AUTH_CONFIG": config.id(), "API_URL": sys.argv[4], "FOLDER": sys.argv[5], "IMAGE_SIZE": 0,
                           "SEQUENCE": sys.argv[6], "CAMERAS": "memory:"})
print(json.dumps({"IMAGES": res["IMAGES"]}))
"""


def test_the_token_from_a_qgis_authentication_configuration(server, tmp_path):
    """In a fresh QGIS with its own profile (its authentication database, not the user's)."""
    import subprocess
    import sys

    import street_asset_geotagger

    plugins = Path(street_asset_geotagger.__file__).parent.parent  # the folder the package is found in
    profile = tmp_path / "profile"
    profile.mkdir()
    proc = subprocess.run([sys.executable, "-c", AUTH_SCRIPT, str(plugins), str(profile), TOKEN, server.api_url,
                           str(tmp_path / "images"), SEQUENCE], capture_output=True, text=True, timeout=300,
                          env={**__import__("os").environ, "QT_QPA_PLATFORM": "offscreen",
                               "MAPILLARY_ACCESS_TOKEN": ""})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"IMAGES": 8}
    assert all(auth == f"OAuth {TOKEN}" for _, _, auth in server.requests) and server.requests
    assert TOKEN not in proc.stdout + proc.stderr


# --- qgis_process ---------------------------------------------------------------------------

def test_qgis_process_imports_and_triangulates(server, tmp_path):
    import os

    from street_asset_geotagger.testing.headless import QgisProcess, gpkg_layer

    qp = QgisProcess(tmp_path / "qgis_process")
    qp.env["MAPILLARY_ACCESS_TOKEN"] = TOKEN
    gpkg = tmp_path / "mapillary.gpkg"
    x0, y0, x1, y1 = COLORADO
    answer = qp.run("geotagger:importmapillary", check=False, EXTENT=f"{x0},{x1},{y0},{y1} [EPSG:4326]",
                    API_URL=server.api_url, FOLDER=tmp_path / "images", IMAGE_SIZE=0,
                    CAMERAS=gpkg_layer(gpkg, "cameras"), DETECTIONS=gpkg_layer(gpkg, "detections"),
                    MAP_FEATURES=gpkg_layer(gpkg, "features"))
    assert "results" in answer, answer
    assert "log" in answer and "Imported 8 image(s)" in json.dumps(answer["log"])
    assert TOKEN not in json.dumps(answer)  # results, log and inputs
    out = answer["results"]
    assert out["IMAGES"] == 8 and out["DETECTION_COUNT"] > 0 and TOKEN.encode() not in gpkg.read_bytes()
    cameras = QgsVectorLayer(f"{gpkg}|layername=cameras", "c", "ogr")
    assert cameras.featureCount() == 8
    answer = qp.run("geotagger:triangulate", INPUT=f"{gpkg}|layername=detections",
                    CAMERAS=f"{gpkg}|layername=cameras", NODES=gpkg_layer(gpkg, "nodes"),
                    ASSETS=gpkg_layer(gpkg, "assets"))
    tri = answer["results"]
    assert tri["DETECTIONS"] == out["DETECTION_COUNT"] and tri["SKIPPED"] == 0
    # the cameras' Mapillary sequence is each detection's drive (triangulate's DRIVE_FIELD, left empty)
    sequences = {f["sequence"] for f in cameras.getFeatures()}
    assert f"{len(sequences)} drive(s): multiview's ellipses" in json.dumps(answer["log"]), answer["log"]
    # the README's evaluate of Mapillary's own features of one class (here against themselves)
    ev = qp.run("geotagger:evaluate", PREDICTED=f"{gpkg}|layername=features|subset=\"class\" = 'traffic_sign'",
                GROUND_TRUTH=f"{gpkg}|layername=features", THRESHOLD=6,
                METRICS=gpkg_layer(gpkg, "metrics"))["results"]
    assert ev["N_ACTUAL"] == 1 and ev["TP"] == 1
    helptext = qp._call(["help", "geotagger:importmapillary"]).stdout
    assert "MAPILLARY_ACCESS_TOKEN" in helptext and "is_transient" in helptext
    assert os.path.isdir(tmp_path / "images" / "256")


def urllib_transport(url, headers, timeout_s):
    """A plain transport for core tests (the algorithm uses QgsBlockingNetworkRequest)."""
    import urllib.error
    import urllib.request

    request = urllib.request.Request(url, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=timeout_s) as answer:
            return mly.Response(answer.status, answer.read(), dict(answer.headers))
    except urllib.error.HTTPError as exc:
        return mly.Response(exc.code, exc.read(), dict(exc.headers))
    except urllib.error.URLError as exc:
        return mly.Response(None, b"", {}, str(exc.reason))
