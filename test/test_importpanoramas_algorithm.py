"""geotagger:importpanoramas through processing.run (the algorithm instance, not registered)."""
import math
from pathlib import Path

import numpy as np
import pytest
import processing
from qgis.core import (
    QgsProcessingException,
    QgsProcessingFeedback,
    QgsVectorLayer,
    QgsWkbTypes,
)

from helpers import point_layer
from street_asset_geotagger.algorithms.importpanoramas import ImportPanoramasAlgorithm
from street_asset_geotagger.testing.metadata_writer import write_image_with_metadata

#: (name, lon, lat, heading, captured_at) of the three good panoramas, in capture order.
PANOS = [("pano_c", -6.2600, 53.3500, 10.0, "2024-05-01T10:00:00"),
         ("pano_a", -6.2601, 53.3501, 200.5, "2024-05-01T10:00:05"),
         ("pano_b", -6.2602, 53.3502, 359.0, "2024-05-01T10:00:10")]


class Feedback(QgsProcessingFeedback):
    def __init__(self):
        super().__init__()
        self.errors = []

    def reportError(self, error, fatalError=False):  # noqa: N802, N803
        self.errors.append(error)
        super().reportError(error, fatalError)


def noise(width=256, height=128, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def write_survey(folder):
    """The three panoramas, one without GPS, one truncated, one text file named .jpg."""
    folder.mkdir(parents=True, exist_ok=True)
    for i, (name, lon, lat, heading, when) in enumerate(PANOS):
        write_image_with_metadata(folder / f"{name}.jpg", noise(seed=i), lon, lat, altitude=30.0 + i,
                                  heading=heading, captured_at=when)
    write_image_with_metadata(folder / "nogps.jpg", noise(seed=5), None, None, heading=1.0)
    cut = folder / "cut.jpg"
    write_image_with_metadata(cut, noise(seed=6), -6.26, 53.35)
    cut.write_bytes(cut.read_bytes()[:3000])
    (folder / "notes.jpg").write_text("not a picture\n")


def run(context, feedback=None, **params):
    alg = ImportPanoramasAlgorithm()
    alg.initAlgorithm()
    params.setdefault("CAMERAS", "memory:")
    return processing.run(alg, params, context=context, feedback=feedback)


def features(layer):
    return [dict(zip(layer.fields().names(), f.attributes()), _point=f.geometry().asPoint())
            for f in layer.getFeatures()]


def test_folder(tmp_path, context):
    folder = tmp_path / "survey"
    write_survey(folder)
    feedback = Feedback()
    res = run(context, feedback, FOLDER=str(folder))
    assert res["IMPORTED"] == 3 and res["SKIPPED"] == 3
    skips = {e for e in feedback.errors if e.startswith("Skipped ")}
    assert f"Skipped {folder / 'nogps.jpg'}: no GPS position" in skips
    assert any(e.startswith(f"Skipped {folder / 'cut.jpg'}: truncated JPEG") for e in skips)
    assert any(e.startswith(f"Skipped {folder / 'notes.jpg'}: not an image") for e in skips)
    assert len(skips) == 3

    layer = res["CAMERAS"]
    assert layer.crs().authid() == "EPSG:4326" and layer.wkbType() == QgsWkbTypes.Point
    assert layer.fields().names() == ["pano_id", "image", "heading", "altitude", "captured_at",
                                      "projection", "width", "height", "focal_px"]
    rows = features(layer)
    assert [r["pano_id"] for r in rows] == [p[0] for p in PANOS]  # capture order
    for i, (row, (name, lon, lat, heading, when)) in enumerate(zip(rows, PANOS)):
        assert row["image"] == str(folder / f"{name}.jpg") and Path(row["image"]).is_absolute()
        assert row["_point"].x() == pytest.approx(lon, abs=1e-9)
        assert row["_point"].y() == pytest.approx(lat, abs=1e-9)
        assert row["heading"] == pytest.approx(heading)
        assert row["altitude"] == pytest.approx(30.0 + i)
        assert row["captured_at"] == when and row["projection"] == "equirectangular"
        assert (row["width"], row["height"]) == (256, 128)
        assert is_null(row["focal_px"])


def is_null(value):
    return value is None or (hasattr(value, "isNull") and value.isNull()) or \
        (isinstance(value, float) and math.isnan(value))


def test_real_lund_photos(context):
    from conftest import TEST_DATA

    res = run(context, FOLDER=str(TEST_DATA / "lund"))
    assert res["IMPORTED"] == 29 and res["SKIPPED"] == 0
    rows = features(res["CAMERAS"])
    assert [r["pano_id"] for r in rows] == [f"{i:02d}" for i in range(1, 30)]  # no capture time: path order
    for r in rows:
        assert r["projection"] == "perspective" and (r["width"], r["height"]) == (1024, 768)
        assert r["focal_px"] == pytest.approx(35 / 36 * 1024)
        assert is_null(r["heading"]) and is_null(r["captured_at"])
        assert r["_point"].y() == pytest.approx(55.699, abs=2e-3)  # the lane in Lund


def test_recursive_and_duplicate_stems(tmp_path, context):
    write_image_with_metadata(tmp_path / "cam.jpg", noise(seed=1), 10.0, 50.0,
                              captured_at="2024-01-01T00:00:02")
    for i, sub in enumerate(("a", "b")):
        (tmp_path / sub).mkdir()
        write_image_with_metadata(tmp_path / sub / "cam.jpg", noise(seed=2 + i), 10.0 + i, 50.0,
                                  captured_at="2024-01-01T00:00:01")
    res = run(context, FOLDER=str(tmp_path))
    assert res["IMPORTED"] == 1
    res = run(context, FOLDER=str(tmp_path), RECURSIVE=True)
    assert res["IMPORTED"] == 3 and res["SKIPPED"] == 0
    rows = features(res["CAMERAS"])
    assert [(r["pano_id"], r["image"]) for r in rows] == [
        ("cam", str(tmp_path / "a" / "cam.jpg")), ("cam_2", str(tmp_path / "b" / "cam.jpg")),
        ("cam_3", str(tmp_path / "cam.jpg"))]
    assert all(is_null(r["heading"]) for r in rows)


def write_table_images(folder):
    images = folder / "images"
    images.mkdir(parents=True)
    # the images' own GPS and headings differ from the table's: the table wins
    write_image_with_metadata(images / "p1.jpg", noise(seed=1), 0.0, 0.0, heading=5.0,
                              captured_at="2024-05-01T10:00:00")
    write_image_with_metadata(images / "p2.jpg", noise(seed=2), None, None, heading=123.0,
                              captured_at="2024-05-01T10:00:01")
    write_image_with_metadata(images / "photo.jpg", noise(320, 240, seed=3), None, None,
                              projection="perspective", focal_length_35mm=28,
                              captured_at="2024-05-01T10:00:02")


CSV_ROWS = [("images/p1.jpg", 53.35, -6.26, "45.5"),
            ("images/p2.jpg", 53.3501, -6.2601, ""),       # heading from the image
            ("images/photo.jpg", 53.3502, -6.2602, "-90"),  # → 270
            ("images/missing.jpg", 53.3503, -6.2603, "1")]


def write_csv(path, header=("image", "lat", "lon", "heading"), rows=CSV_ROWS):
    lines = [",".join(header)] + [",".join(str(v) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def check_table_result(res, feedback, folder):
    assert res["IMPORTED"] == 3 and res["SKIPPED"] == 1
    missing = folder / "images" / "missing.jpg"
    assert f"Skipped {missing}: image file not found" in feedback.errors
    rows = features(res["CAMERAS"])
    assert [r["pano_id"] for r in rows] == ["p1", "p2", "photo"]
    assert [r["image"] for r in rows] == [str(folder / "images" / n) for n in ("p1.jpg", "p2.jpg", "photo.jpg")]
    assert [r["heading"] for r in rows] == pytest.approx([45.5, 123.0, 270.0])
    for row, (_, lat, lon, _) in zip(rows, CSV_ROWS):
        assert row["_point"].x() == pytest.approx(lon, abs=1e-9)
        assert row["_point"].y() == pytest.approx(lat, abs=1e-9)
    assert [r["projection"] for r in rows] == ["equirectangular", "equirectangular", "perspective"]
    assert (rows[2]["width"], rows[2]["height"]) == (320, 240)
    assert rows[2]["focal_px"] == pytest.approx(28 / 36 * 320)
    assert is_null(rows[0]["focal_px"])


def test_csv_points_with_relative_paths(tmp_path, context):
    folder = tmp_path / "survey"
    write_table_images(folder)
    csv = write_csv(folder / "cameras.csv")
    layer = QgsVectorLayer(f"file://{csv}?delimiter=,&xField=lon&yField=lat&crs=EPSG:4326",
                           "cameras", "delimitedtext")
    assert layer.isValid() and layer.wkbType() == QgsWkbTypes.Point
    feedback = Feedback()
    check_table_result(run(context, feedback, TABLE=layer), feedback, folder)


def test_csv_without_geometry_uses_lat_lon_fields(tmp_path, context):
    folder = tmp_path / "survey"
    write_table_images(folder)
    csv = write_csv(folder / "cameras.csv", header=("photo", "y", "x", "yaw"))
    layer = QgsVectorLayer(f"file://{csv}?delimiter=,&geomType=none", "cameras", "delimitedtext")
    assert layer.isValid() and layer.wkbType() == QgsWkbTypes.NoGeometry
    feedback = Feedback()
    res = run(context, feedback, TABLE=layer, IMAGE_FIELD="photo", LAT_FIELD="y", LON_FIELD="x",
              HEADING_FIELD="yaw")
    check_table_result(res, feedback, folder)
    with pytest.raises(QgsProcessingException, match="latitude"):
        run(context, TABLE=layer, IMAGE_FIELD="photo")  # no lat/lon fields of the default names


def test_point_layer_in_another_crs_with_absolute_paths(tmp_path, context):
    write_image_with_metadata(tmp_path / "p.jpg", noise(), None, None, heading=7.0)
    layer = point_layer("EPSG:2157", [("image", str)], [(-6.26, 53.35, str(tmp_path / "p.jpg"))])
    res = run(context, TABLE=layer)
    rows = features(res["CAMERAS"])
    assert len(rows) == 1 and rows[0]["heading"] == pytest.approx(7.0)
    assert rows[0]["_point"].x() == pytest.approx(-6.26, abs=1e-7)
    assert rows[0]["_point"].y() == pytest.approx(53.35, abs=1e-7)


def test_neither_or_both_inputs(tmp_path, context):
    write_survey(tmp_path)
    csv = write_csv(tmp_path / "t.csv")
    layer = QgsVectorLayer(f"file://{csv}?delimiter=,&xField=lon&yField=lat&crs=EPSG:4326",
                           "t", "delimitedtext")
    with pytest.raises(QgsProcessingException, match="FOLDER.*or.*TABLE"):
        run(context)
    with pytest.raises(QgsProcessingException, match="not both"):
        run(context, FOLDER=str(tmp_path), TABLE=layer)
    with pytest.raises(QgsProcessingException, match="not a folder"):
        run(context, FOLDER=str(tmp_path / "absent"))


def test_nothing_to_import_says_why(tmp_path, context):
    write_image_with_metadata(tmp_path / "nogps.jpg", noise(), None, None)
    (tmp_path / "notes.jpg").write_text("x")
    with pytest.raises(QgsProcessingException, match="No cameras") as info:
        run(context, FOLDER=str(tmp_path))
    assert "nogps.jpg: no GPS position" in str(info.value)
    assert "notes.jpg: not an image" in str(info.value)
    (tmp_path / "empty").mkdir()
    with pytest.raises(QgsProcessingException, match="has no image"):
        run(context, FOLDER=str(tmp_path / "empty"))


def test_help_states_the_conventions():
    alg = ImportPanoramasAlgorithm()
    text = alg.shortHelpString()
    assert len(text) > 300
    assert "clockwise from true north" in text and "((x + 0.5)/W - 0.5)·360" in text
    assert alg.name() == "importpanoramas" and alg.group() == "Cameras"
    assert alg.displayName() == "Import panoramas"
