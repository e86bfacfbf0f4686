"""geotagger:correctcameras on the paths its other tests do not take (issue 11): an empty
layer, duplicate ids, panoramas mixed with photos, a worker that fails (a corrupt panorama, a
workspace that cannot be written), texture-less panoramas that cannot register, a projected
CRS, and the workspace cache invalidated when an image or a camera changes. Real pycolmap,
real files; one small survey (8 panoramas of 1024 px, 2000 features) shared by the module."""
import json
import os
import shutil

import numpy as np
import processing
import pytest
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeature,
    QgsFeatureRequest,
    QgsGeometry,
    QgsPointXY,
    QgsProcessingContext,
    QgsProcessingException,
    QgsProject,
    QgsVectorLayer,
)

from helpers import Messages, layer_points_wgs84, point_layer
from sfm_scenes import FRAME, render_survey
from street_asset_geotagger.algorithms.layers import is_null
from street_asset_geotagger.core import sfm
from street_asset_geotagger.core.geodesy import ellipsoidal_distance
from street_asset_geotagger.testing.metadata_writer import write_image_with_metadata

GPS_SIGMA = 2.0


def angle_difference(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def registration_floor(true_xy, gps_xy):
    """The RMS error no registration to noisy GPS can remove: the true layout's distance to its
    own best similarity onto the GPS positions. Computed here, independently of core.sfm, in
    closed form with complex numbers (gps ≈ a·z + b, a = s·e^{iθ})."""
    z = true_xy[:, 0] + 1j * true_xy[:, 1]
    w = gps_xy[:, 0] + 1j * gps_xy[:, 1]
    dz, dw = z - z.mean(), w - w.mean()
    a = np.sum(np.conj(dz) * dw) / np.sum(np.abs(dz) ** 2)
    fitted = a * dz + w.mean()
    return float(np.sqrt(np.mean(np.abs(fitted - z) ** 2)))
N_GOOD = 6  # textured panoramas; two texture-less ones follow them along the street
BLANK = ("pano_006", "pano_007")



def import_cameras(folder):
    return processing.run("geotagger:importpanoramas", {"FOLDER": str(folder), "CAMERAS": "memory:"},
                          context=QgsProcessingContext())["CAMERAS"]


def correct(cameras, workspace, feedback=None, **extra):
    params = {"INPUT": cameras, "GPS_SIGMA": GPS_SIGMA, "MAX_FEATURES": 2000, "WORKSPACE": str(workspace),
              "CAMERAS": "memory:", "CORRECTIONS": "memory:"}
    params.update(extra)
    return processing.run("geotagger:correctcameras", params, context=QgsProcessingContext(), feedback=feedback)


def by_id(layer):
    """{pano_id: (lon, lat, attributes)} of a cameras layer, positions in WGS84."""
    lon, lat, attrs = layer_points_wgs84(layer)
    return {a["pano_id"]: (lo, la, a) for lo, la, a in zip(lon, lat, attrs)}


def result_json(workspace):
    return json.loads((workspace / sfm.RESULT).read_text())


def reprojected(layer, crs):
    """A memory copy of a point layer in another CRS (same fields, same order)."""
    crs = QgsCoordinateReferenceSystem(crs)
    out = QgsVectorLayer(f"Point?crs={crs.authid()}", "reprojected", "memory")
    out.dataProvider().addAttributes(layer.fields().toList())
    out.updateFields()
    transform = QgsCoordinateTransform(layer.crs(), crs, QgsProject.instance())
    feats = []
    for f in layer.getFeatures():
        g = QgsFeature(out.fields())
        g.setAttributes(f.attributes())
        g.setGeometry(QgsGeometry.fromPointXY(transform.transform(f.geometry().asPoint())))
        feats.append(g)
    out.dataProvider().addFeatures(feats)
    return out


@pytest.fixture(scope="module")
def survey(tmp_path_factory, qgis_plugin):
    """8 panoramas along the street; the last two are made texture-less (one grey) but keep
    their metadata: SIFT finds nothing in them, so SfM cannot register them."""
    tmp = tmp_path_factory.mktemp("paths_sfm")
    s = render_survey(tmp / "panoramas", n=N_GOOD, width=1024, gps_sd=GPS_SIGMA, seed=5)
    step = s.true_xy[-1] - s.true_xy[-2]  # on along the street, a camera every 5 m
    for k, name in enumerate(BLANK, 1):
        lon, lat = FRAME.to_lonlat(*(s.gps_xy[-1] + k * step))
        write_image_with_metadata(s.folder / f"{name}.jpg", np.full((512, 1024, 3), 128, np.uint8),
                                  float(lon), float(lat), altitude=2.5, heading=float(s.gps_heading[-1]),
                                  captured_at=f"2024-05-01T10:00:{N_GOOD + k:02d}")
        s.pano_ids.append(name)
        s.images.append(str(s.folder / f"{name}.jpg"))
    return tmp, s


@pytest.fixture(scope="module")
def baseline(survey):
    """The survey corrected once in EPSG:4326, in a workspace the cache tests then change."""
    tmp, s = survey
    cameras = import_cameras(s.folder)
    workspace = tmp / "ws"
    feedback = Messages()
    res = correct(cameras, workspace, feedback)
    return cameras, workspace, res, feedback.text


# ----------------------------------------------------------------------------- refused inputs

def test_empty_layer_is_refused(qgis_plugin, tmp_path):
    empty = point_layer("EPSG:4326", [("pano_id", str), ("image", str), ("heading", float)], [])
    with pytest.raises(QgsProcessingException, match="has no point features"):
        correct(empty, tmp_path / "ws")
    assert not (tmp_path / "ws").exists()  # refused before any workspace was made


def test_duplicate_pano_ids_are_refused(survey, tmp_path):
    _, s = survey
    rows = [(-6.2603, 53.3478, "same", s.images[0], 10.0), (-6.2603, 53.3479, "same", s.images[1], 10.0),
            (-6.2603, 53.3480, "other", s.images[2], 10.0)]
    layer = point_layer("EPSG:4326", [("pano_id", str), ("image", str), ("heading", float)], rows)
    with pytest.raises(QgsProcessingException, match="Camera ids are not unique"):
        correct(layer, tmp_path / "ws")
    assert not (tmp_path / "ws").exists()


def test_panoramas_mixed_with_photos_are_refused(survey, tmp_path):
    _, s = survey
    photos = []
    for k in range(2):  # a phone's perspective photos beside the panoramas
        path = tmp_path / f"photo_{k}.jpg"
        image = (np.random.default_rng(k).random((480, 640, 3)) * 255).astype(np.uint8)
        write_image_with_metadata(path, image, -6.2603, 53.3478 + 1e-5 * k, projection="perspective",
                                  focal_length_35mm=28.0)
        photos.append(str(path))
    rows = [(-6.2603, 53.3478 + 1e-5 * k, f"p{k}", image, 10.0) for k, image in enumerate(s.images[:3] + photos)]
    layer = point_layer("EPSG:4326", [("pano_id", str), ("image", str), ("heading", float)], rows)
    with pytest.raises(QgsProcessingException, match="mixes panoramas and perspective photos"):
        correct(layer, tmp_path / "ws")
    assert not (tmp_path / "ws").exists()


# ----------------------------------------------------------------------------- worker failures

def test_corrupt_panorama_is_a_worker_failure_with_a_sentence(survey, tmp_path):
    """A panorama whose header (size, GPS, heading) reads but whose pixels do not decode (a
    bogus Huffman table): the worker stops at the split, the algorithm says which file, and
    the workspace keeps no result and nothing half-written."""
    _, s = survey
    folder = tmp_path / "panoramas"
    folder.mkdir()
    for image in s.images[:4]:
        shutil.copy(image, folder)
    target = folder / "pano_000.jpg"
    data = bytearray(target.read_bytes())
    k = data.find(b"\xff\xc4")  # DHT: 16 code-length counts of 255 make the table bogus
    assert k > 0
    data[k + 5:k + 21] = b"\xff" * 16
    target.write_bytes(bytes(data))
    cameras = import_cameras(folder)
    assert cameras.featureCount() == 4  # its metadata still reads: it is not skipped at import
    feedback = Messages()
    with pytest.raises(QgsProcessingException, match=r"Structure from Motion failed: cannot read panorama .*pano_000"):
        correct(cameras, tmp_path / "ws", feedback)
    assert not (tmp_path / "ws" / sfm.RESULT).exists()
    assert not list((tmp_path / "ws").glob("**/*.partial"))
    assert not [t for t in feedback.text if "Traceback" in t]


def test_workspace_that_cannot_be_written_is_a_sentence(survey, tmp_path):
    _, s = survey
    cameras = import_cameras(s.folder)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(QgsProcessingException, match=r"could not be read or written \(.*a_file"):
        correct(cameras, blocker)
    assert blocker.read_text() == "not a folder"  # untouched
    with pytest.raises(QgsProcessingException, match=r"could not be read or written \(.*a_file"):
        correct(cameras, blocker / "ws")  # a folder below a file


# ----------------------------------------------------------------------------- texture-less panoramas

def test_textureless_panoramas_keep_raw_metadata_unregistered(survey, baseline):
    _, s = survey
    cameras, _, res, log = baseline
    assert res["CAMERA_COUNT"] == N_GOOD + len(BLANK)
    assert res["REGISTERED"] == N_GOOD
    out = by_id(res["CAMERAS"])
    raw = by_id(cameras)
    assert sorted(out) == sorted(s.pano_ids)  # none dropped
    for name in BLANK:
        lon, lat, a = out[name]
        rlon, rlat, r = raw[name]
        assert not is_null(a["registered"]) and not a["registered"]
        # raw metadata kept: the position to the nanometre of a double round trip, the heading exactly
        assert ellipsoidal_distance(lon, lat, rlon, rlat) < 1e-6
        assert a["heading"] == pytest.approx(r["heading"], abs=1e-9) == a["heading_raw"]
        assert a["shift_m"] == 0 and a["n_observations"] == 0
        assert is_null(a["reprojection_error_px"]) and is_null(a["heading_delta_deg"])
    assert any(f"{len(BLANK)} camera(s) could not be registered" in t for t in log)
    # the textured ones are registered and corrected: below the GPS error they came with
    good = [p for p in s.pano_ids if p not in BLANK]
    xy = np.array([FRAME.to_local(out[p][0], out[p][1]) for p in good]).reshape(-1, 2)
    truth = s.true_xy[:N_GOOD]
    rmse = np.sqrt(np.mean(np.sum((xy - truth) ** 2, axis=1)))
    raw_rmse = np.sqrt(np.mean(np.sum((s.gps_xy[:N_GOOD] - truth) ** 2, axis=1)))
    floor = registration_floor(truth, s.gps_xy[:N_GOOD])
    # the bound test_correctcameras uses: the registration floor (what no correction can remove)
    # plus 25 % and 0.1 m of reconstruction error
    assert rmse <= 1.25 * floor + 0.1 and rmse < raw_rmse
    # 8 views of 2000 features each: a registered panorama sees hundreds of 3-D points, an
    # unregistered one none (100: test_correctcameras' bound)
    assert all(out[p][2]["registered"] and out[p][2]["n_observations"] > 100 for p in good)


# ----------------------------------------------------------------------------- projected CRS

def test_projected_crs_gives_the_same_cameras_as_wgs84(baseline):
    """The same cameras in Irish Transverse Mercator: outputs in EPSG:2157, and the same
    corrected positions and headings as the EPSG:4326 run. The SfM is deterministic for a
    seed (one mapping thread) and sees the same local coordinates up to the ~1e-9 m of a CRS
    round trip, so the bounds are 1 cm (1/200 of the GPS σ) and 0.01°; a CRS mistake (degrees
    taken as metres, a swapped axis, a forgotten grid convergence of 1.4° here) is metres or
    degrees off."""
    cameras, workspace, res, _ = baseline
    itm = reprojected(cameras, "EPSG:2157")
    other = correct(itm, workspace)
    assert other["CAMERAS"].crs().authid() == "EPSG:2157"
    assert other["CORRECTIONS"].crs().authid() == "EPSG:2157"
    assert other["REGISTERED"] == res["REGISTERED"] and other["CAMERA_COUNT"] == res["CAMERA_COUNT"]
    a, b = by_id(res["CAMERAS"]), by_id(other["CAMERAS"])
    assert sorted(a) == sorted(b)
    for pano in a:
        assert ellipsoidal_distance(a[pano][0], a[pano][1], b[pano][0], b[pano][1]) < 0.01, pano
        assert angle_difference(a[pano][2]["heading"], b[pano][2]["heading"]) < 0.01, pano
        assert b[pano][2]["shift_m"] == pytest.approx(a[pano][2]["shift_m"], abs=0.01)
    # each correction line runs from the raw to the corrected position, in metres of ITM
    transform = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"),
                                       QgsCoordinateReferenceSystem("EPSG:2157"), QgsProject.instance())
    for line in other["CORRECTIONS"].getFeatures():
        start, end = line.geometry().asPolyline()
        lon, lat, _ = b[line["pano_id"]]
        corrected = transform.transform(QgsPointXY(lon, lat))
        assert end.distance(corrected) < 1e-3  # the same point written twice: float noise
        # ITM's scale factor at Dublin is 0.999985 (pyproj): its lengths are metres to 0.01 % (+ 1 mm)
        assert start.distance(end) == pytest.approx(line["shift_m"], rel=1e-4, abs=1e-3)


# ----------------------------------------------------------------------------- cache invalidation
# On a workspace of two panoramas (fast: 16 views), copied so that the survey stays as it is.
# Too few to register (3 are needed): the stages the cache concerns run all the same.

@pytest.fixture(scope="module")
def small(survey):
    tmp, s = survey
    folder = tmp / "two"
    folder.mkdir()
    for name in ("pano_000", "pano_001"):
        shutil.copy2(s.folder / f"{name}.jpg", folder)  # copy2: the modification times too
    cameras = import_cameras(folder)
    workspace = tmp / "ws_two"
    correct(cameras, workspace)
    first = {"manifest": json.loads((workspace / sfm.MANIFEST).read_text()),
             "descriptors": _descriptors(workspace, "pano_001"), "result": result_json(workspace)}
    assert not first["result"]["reused_features"]
    return folder, cameras, workspace, first


def test_unchanged_inputs_reuse_the_features_and_matches(small):
    """The control for the two tests below: nothing changed, nothing is recomputed."""
    _, cameras, workspace, first = small
    feedback = Messages()
    correct(cameras, workspace, feedback)
    done = result_json(workspace)
    assert done["reused_features"] and done["reused_matches"]
    assert json.loads((workspace / sfm.MANIFEST).read_text()) == first["manifest"]
    assert any("Reused the workspace's features and matches." == t for t in feedback.text)


def test_moved_camera_recomputes_the_matches_not_the_features(small):
    """A camera moved by 3 m in the layer (runs before the image is replaced below): its GPS
    prior and pairs change, so the matches are recomputed; its pixels did not, so the
    features are reused."""
    _, cameras, workspace, first = small
    moved = cameras.materialize(QgsFeatureRequest())
    moved.startEditing()
    f = next(f for f in moved.getFeatures() if f["pano_id"] == "pano_001")
    x, y = FRAME.to_local(f.geometry().asPoint().x(), f.geometry().asPoint().y())
    lon, lat = FRAME.to_lonlat(x + 3.0, y)
    moved.changeGeometry(f.id(), QgsGeometry.fromPointXY(QgsPointXY(float(lon), float(lat))))
    assert moved.commitChanges()
    feedback = Messages()
    correct(moved, workspace, feedback)
    after = json.loads((workspace / sfm.MANIFEST).read_text())
    done = result_json(workspace)
    assert done["reused_features"] and not done["reused_matches"]
    assert after["features"] == first["manifest"]["features"] and after["matches"] != first["manifest"]["matches"]
    assert "Reused the workspace's features." in feedback.text
    assert not any("and matches" in t for t in feedback.text)


def test_replaced_image_recomputes_the_features(small, survey, baseline):
    """One panorama's file replaced by another picture, same name, same modification time (as
    a copy that keeps timestamps leaves it): its stored features no longer describe it, so
    every stage runs again, and the features stored for it are the new picture's."""
    _, s = survey
    folder, cameras, workspace, first = small
    target = folder / "pano_001.jpg"
    stat = target.stat()
    replacement = (s.folder / "pano_002.jpg").read_bytes()
    assert len(replacement) != stat.st_size
    target.write_bytes(replacement)
    os.utime(target, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    feedback = Messages()
    correct(cameras, workspace, feedback)
    done = result_json(workspace)
    after = json.loads((workspace / sfm.MANIFEST).read_text())
    assert not done["reused_features"] and not done["reused_matches"]
    assert after["features"] != first["manifest"]["features"]
    assert not any("Reused" in t for t in feedback.text)
    # SIFT is deterministic: what is stored for pano_001 now is the new picture's features, the
    # same bytes as the baseline workspace holds for pano_002 (same options), not the old ones
    new = _descriptors(workspace, "pano_001")
    assert new != first["descriptors"]
    _, baseline_workspace, _, _ = baseline
    assert new == _descriptors(baseline_workspace, "pano_002")


def test_image_rewritten_with_the_same_size_in_the_same_second_recomputes_the_features(small):
    """An image rewritten in place within the second it was last written, its size unchanged
    (a script re-exporting panoramas; here a band of its scan data zeroed, which decodes to
    other pixels): the modification time differs by a fraction of a second only, and that is
    enough to recompute the features (a signature in whole seconds reused the old ones)."""
    folder, cameras, workspace, _ = small
    correct(cameras, workspace)  # the workspace now describes the files as they are
    stored = _descriptors(workspace, "pano_000")
    target = folder / "pano_000.jpg"
    stat = target.stat()
    data = bytearray(target.read_bytes())
    scan = data.find(b"\xff\xda")
    middle = scan + (len(data) - scan) // 2
    data[middle:middle + 256] = bytes(256)  # no 0xFF: no marker made, the size unchanged
    target.write_bytes(bytes(data))
    second, fraction = divmod(stat.st_mtime_ns, 1_000_000_000)
    mtime = second * 1_000_000_000 + (fraction + 300_000_000) % 1_000_000_000  # the same whole second
    os.utime(target, ns=(stat.st_atime_ns, mtime))
    assert target.stat().st_size == stat.st_size and int(target.stat().st_mtime) == int(stat.st_mtime)
    correct(cameras, workspace)
    assert not result_json(workspace)["reused_features"]
    assert _descriptors(workspace, "pano_000") != stored


def _descriptors(workspace, pano_id):
    """The SIFT descriptors (bytes) in the workspace's database of the camera's view 0."""
    import sqlite3

    name = f"pano_camera0/{sfm.colmap_stem(pano_id)}.jpg"
    with sqlite3.connect(workspace / sfm.DATABASE) as db:
        row = db.execute("SELECT d.data FROM descriptors d JOIN images i ON i.image_id = d.image_id "
                         "WHERE i.name = ?", (name,)).fetchone()
    assert row is not None and row[0], name
    return bytes(row[0])
