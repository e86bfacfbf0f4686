"""geotagger:triangulate's NULL branches (issue 11): a NULL class, a NULL camera id, a camera
whose heading or width is NULL (and a width read from the camera's image instead). Each
skipped detection is counted in SKIPPED and said in a message, and what remains gives the
same assets as the same run without those detections. Written for either triangulation
method (issue 12): every comparison is against the same algorithm's run on clean input."""
import numpy as np
import processing
import pytest
from qgis.core import QgsFeature, QgsField, QgsProcessingFeedback, QgsVectorLayer
from street_asset_geotagger.compat import FieldType

from helpers import FRAME, SCENE_FIELDS, layer_points_wgs84, objects_lonlat, point_layer, scene_rows
from street_asset_geotagger.core.geodesy import WGS84_GEOD, ellipsoidal_distance
from street_asset_geotagger.core.panorama import bearing_to_column

#: the same rays in the same order give the same arithmetic: equal to float round-off
SAME_M = 1e-6
WIDTH, HEADING = 2048, 30.0


@pytest.fixture(autouse=True)
def plugin(qgis_plugin):
    return qgis_plugin
#: A third object, 9 m north of the second camera: seen by all four cameras it would be an asset.
EXTRA_XY = (6.0, 9.0)


class Messages(QgsProcessingFeedback):
    def __init__(self):
        super().__init__()
        self.errors = []

    def reportError(self, error, fatalError=False):  # noqa: N802
        self.errors.append(error)


def run(params, feedback=None):
    from qgis.core import QgsProcessingContext

    base = {"NODES": "memory:", "ASSETS": "memory:"}
    base.update(params)
    return processing.run("geotagger:triangulate", base, context=QgsProcessingContext(), feedback=feedback)


def assets_equal(a, b):
    lon1, lat1, _ = layer_points_wgs84(a["ASSETS"])
    lon2, lat2, _ = layer_points_wgs84(b["ASSETS"])
    assert len(lon1) == len(lon2)
    return ellipsoidal_distance(lon1, lat1, lon2, lat2).max() if len(lon1) else 0.0


def extra_rows(camera_id=lambda c: f"cam{c}"):
    """Detections of EXTRA_XY from the helpers' four cameras: (lon, lat, bearing, depth, camera)."""
    from helpers import CAMERAS_XY

    olon, olat = FRAME.to_lonlat(*EXTRA_XY)
    rows = []
    for c, (cx, cy) in enumerate(CAMERAS_XY):
        lon, lat = FRAME.to_lonlat(cx, cy)
        az, _, dist = WGS84_GEOD.inv(float(lon), float(lat), float(olon), float(olat))
        rows.append((float(lon), float(lat), az % 360.0, dist, camera_id(c)))
    return rows


def test_null_class_detections_are_skipped_counted_and_said():
    fields = SCENE_FIELDS + [("class", str)]
    clean = [r + ("pole",) for r in scene_rows()]
    with_null = clean + [r + (None,) for r in extra_rows()]
    ref = run({"INPUT": point_layer("EPSG:4326", fields, clean)})
    # control: the same extra detections with a class do make a third asset
    control = run({"INPUT": point_layer("EPSG:4326", fields, clean + [r + ("pole",) for r in extra_rows()])})
    assert ref["ASSET_COUNT"] == 2 and control["ASSET_COUNT"] == 3
    feedback = Messages()
    res = run({"INPUT": point_layer("EPSG:4326", fields, with_null)}, feedback)
    assert res["DETECTIONS"] == 8 and res["SKIPPED"] == 4 and res["ASSET_COUNT"] == 2
    assert any("Skipped 4 detection(s) whose class is NULL" in e for e in feedback.errors), feedback.errors
    assert assets_equal(ref, res) < SAME_M
    assert {f["class"] for f in res["ASSETS"].getFeatures()} == {"pole"}


def test_all_classes_null_gives_empty_outputs_with_a_message():
    fields = SCENE_FIELDS + [("class", str)]
    feedback = Messages()
    res = run({"INPUT": point_layer("EPSG:4326", fields, [r + (None,) for r in scene_rows()])}, feedback)
    assert res["DETECTIONS"] == 0 and res["SKIPPED"] == 8 and res["ASSET_COUNT"] == 0
    assert res["ASSETS"].featureCount() == 0 and res["NODES"].featureCount() == 0
    assert any("no usable detections" in e for e in feedback.errors)


def test_null_camera_id_detections_are_skipped_counted_and_said():
    clean = scene_rows()
    ref = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, clean)})
    feedback = Messages()
    res = run({"INPUT": point_layer("EPSG:4326", SCENE_FIELDS, clean + extra_rows(lambda c: None))}, feedback)
    assert res["DETECTIONS"] == 8 and res["SKIPPED"] == 4 and res["ASSET_COUNT"] == 2
    assert any("Skipped 4 detection(s) whose camera id is NULL" in e for e in feedback.errors), feedback.errors
    assert assets_equal(ref, res) < SAME_M
    # a NULL camera is not one camera called "None" nor the camera at the point's position:
    # NODE_COUNT is that of the clean run, the extra rays make no node with anything
    assert res["NODE_COUNT"] == ref["NODE_COUNT"]


# ----------------------------------------------------------------------------- cameras layer

def cameras_layer(heading=None, width=None, image=None):
    """The four cameras (pano_id, heading, width[, image]); dicts override per pano_id (None: NULL)."""
    heading, width = heading or {}, width or {}
    fields = [("pano_id", str), ("heading", float), ("width", int)] + ([("image", str)] if image else [])
    rows = {}
    for lon, lat, _, _, cam in scene_rows():
        row = (lon, lat, cam, heading.get(cam, HEADING), width.get(cam, WIDTH))
        rows[cam] = row + ((image.get(cam),) if image else ())
    return point_layer("EPSG:4326", fields, list(rows.values()), "cameras")


def column_table(skip_camera=None):
    """The detections as a table (pano_id, column, depth) in WIDTH-px panoramas at HEADING."""
    table = QgsVectorLayer("None", "detections", "memory")
    table.dataProvider().addAttributes([QgsField("pano_id", FieldType.String), QgsField("column", FieldType.Double),
                                        QgsField("depth", FieldType.Double)])
    table.updateFields()
    feats = []
    for _, _, bearing, depth, cam in scene_rows():
        if cam == skip_camera:
            continue
        f = QgsFeature(table.fields())
        f.setAttributes([cam, float(bearing_to_column(bearing, WIDTH, HEADING)), depth])
        feats.append(f)
    table.dataProvider().addFeatures(feats)
    return table


def test_camera_with_null_heading_skips_its_detections_with_a_message():
    ref = run({"INPUT": column_table(skip_camera="cam2"), "CAMERAS": cameras_layer()})
    assert ref["DETECTIONS"] == 6 and ref["ASSET_COUNT"] == 2  # three cameras still see both objects
    feedback = Messages()
    res = run({"INPUT": column_table(), "CAMERAS": cameras_layer(heading={"cam2": None})}, feedback)
    assert res["DETECTIONS"] == 6 and res["SKIPPED"] == 2 and res["ASSET_COUNT"] == 2
    assert any("Skipped 2 detection(s) without a column, or whose camera has no heading or width" in e
               for e in feedback.errors), feedback.errors
    assert assets_equal(ref, res) < SAME_M
    # float columns give exact rays, which meet at the objects: 1 cm, as for exact bearings
    tlon, tlat = objects_lonlat()
    lon, lat, _ = layer_points_wgs84(res["ASSETS"])
    assert max(ellipsoidal_distance(lon, lat, a, b).min() for a, b in zip(tlon, tlat)) < 0.01


def test_camera_with_null_width_and_no_image_skips_its_detections():
    ref = run({"INPUT": column_table(skip_camera="cam1"), "CAMERAS": cameras_layer()})
    feedback = Messages()
    res = run({"INPUT": column_table(), "CAMERAS": cameras_layer(width={"cam1": None})}, feedback)
    assert res["DETECTIONS"] == 6 and res["SKIPPED"] == 2 and res["ASSET_COUNT"] == ref["ASSET_COUNT"] == 2
    assert any("whose camera has no heading or width" in e for e in feedback.errors), feedback.errors
    assert assets_equal(ref, res) < SAME_M


def test_null_width_is_read_from_the_cameras_image(tmp_path):
    """With an image field, a NULL width comes from the image file's header; an image that
    cannot be read leaves the width unknown and the detections skipped."""
    from street_asset_geotagger.testing.metadata_writer import write_image_with_metadata

    lon, lat = FRAME.to_lonlat(6.0, 0.0)
    pano = tmp_path / "cam1.jpg"
    write_image_with_metadata(pano, np.zeros((WIDTH // 2, WIDTH, 3), np.uint8), float(lon), float(lat),
                              heading=HEADING)
    ref = run({"INPUT": column_table(), "CAMERAS": cameras_layer()})
    read = run({"INPUT": column_table(), "CAMERAS": cameras_layer(width={"cam1": None},
                                                                  image={"cam1": str(pano)})})
    assert read["DETECTIONS"] == 8 and read["SKIPPED"] == 0
    assert assets_equal(ref, read) < SAME_M
    # a width read wrong (e.g. the height, 1024) would turn cam1's rays by tens of degrees
    feedback = Messages()
    missing = run({"INPUT": column_table(), "CAMERAS": cameras_layer(
        width={"cam1": None}, image={"cam1": str(tmp_path / "nowhere.jpg")})}, feedback)
    assert missing["DETECTIONS"] == 6 and missing["SKIPPED"] == 2
    assert any("whose camera has no heading or width" in e for e in feedback.errors)


@pytest.mark.parametrize("column", [None])
def test_detection_with_null_column_is_skipped(column):
    table = column_table()
    table.startEditing()
    first = next(table.getFeatures())
    table.changeAttributeValue(first.id(), table.fields().lookupField("column"), column)
    assert table.commitChanges()
    feedback = Messages()
    res = run({"INPUT": table, "CAMERAS": cameras_layer()}, feedback)
    assert res["DETECTIONS"] == 7 and res["SKIPPED"] == 1
    assert any("Skipped 1 detection(s) without a column" in e for e in feedback.errors)
