"""core.metadata: EXIF/XMP camera metadata written (testing.metadata_writer) and read back, real
photos, broken files."""
import shutil
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
from PIL import Image

from conftest import PLUGIN_PATH, TEST_DATA
from street_asset_geotagger.core.metadata import (
    EXIF_HEADING,
    XMP_HEADING,
    MetadataError,
    read_image_metadata,
    scan_folder,
)
from street_asset_geotagger.testing.metadata_writer import write_image_with_metadata

LUND = TEST_DATA / "lund"


def noise(width=256, height=128, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


@pytest.mark.parametrize("lon,lat,alt", [(-6.2601234567, 53.3456789012, 12.345),
                                         (151.2093456, -33.8688197, -3.5),
                                         (-179.9999999, 89.9999999, 0.0)])
def test_panorama_round_trip(tmp_path, lon, lat, alt):
    path = tmp_path / "pano.jpg"
    write_image_with_metadata(path, noise(), lon, lat, altitude=alt, heading=371.25,
                              captured_at="2024-05-01T10:20:30.25+02:00")
    meta = read_image_metadata(path)
    assert meta.lon == pytest.approx(lon, abs=1e-9) and meta.lat == pytest.approx(lat, abs=1e-9)
    assert meta.altitude == pytest.approx(alt, abs=1e-3)
    assert meta.heading == pytest.approx(11.25) and meta.heading_source == XMP_HEADING
    assert meta.captured_at == "2024-05-01T10:20:30.25+02:00"
    assert meta.projection == "equirectangular" and (meta.width, meta.height) == (256, 128)
    assert meta.focal_length_px is None
    # a real decoder reads the file whole
    with Image.open(path) as image:
        image.load()
        assert image.size == (256, 128)
        gps = image.getexif().get_ifd(0x8825)
    assert gps[1] == ("N" if lat >= 0 else "S") and gps[3] == ("E" if lon >= 0 else "W")
    assert gps[16] == "T"


def test_written_like_a_camera(tmp_path):
    """SOI, then the EXIF APP1, then the XMP APP1 with every GPano property; no JFIF."""
    path = tmp_path / "pano.jpg"
    write_image_with_metadata(path, noise(), 10.0, 50.0, heading=42.5)
    data = path.read_bytes()
    assert data[:4] == b"\xff\xd8\xff\xe1" and data[6:12] == b"Exif\x00\x00"
    exif_end = 4 + int.from_bytes(data[4:6], "big")
    assert data[exif_end:exif_end + 2] == b"\xff\xe1"
    xmp = data[exif_end + 4:exif_end + 2 + int.from_bytes(data[exif_end + 2:exif_end + 4], "big")]
    assert xmp.startswith(b"http://ns.adobe.com/xap/1.0/\x00")
    for prop, value in (("ProjectionType", "equirectangular"), ("PoseHeadingDegrees", "42.5"),
                        ("FullPanoWidthPixels", "256"), ("FullPanoHeightPixels", "128"),
                        ("CroppedAreaImageWidthPixels", "256"),
                        ("CroppedAreaImageHeightPixels", "128"),
                        ("CroppedAreaLeftPixels", "0"), ("CroppedAreaTopPixels", "0")):
        assert f"<GPano:{prop}>{value}</GPano:{prop}>".encode() in xmp
    assert b"JFIF" not in data[:200]
    assert data.endswith(b"\xff\xd9")


def test_gps_rationals_are_exact(tmp_path):
    path = tmp_path / "pano.jpg"
    write_image_with_metadata(path, noise(), 13.1953888, 55.6981666)
    with Image.open(path) as image:
        lat = image.getexif().get_ifd(0x8825)[2]
    value = sum(Fraction(v.numerator, v.denominator) / 60 ** i for i, v in enumerate(lat))
    assert abs(float(value) - 55.6981666) < 1e-9


def test_perspective_photo_with_35mm_focal_length(tmp_path):
    path = tmp_path / "photo.jpg"
    write_image_with_metadata(path, noise(320, 240), 13.19, 55.69, altitude=37.0, heading=181.0,
                              captured_at="2014-06-07T10:24:05", projection="perspective",
                              focal_length_35mm=35, make="Apple", model="iPhone 4S")
    meta = read_image_metadata(path)
    assert meta.projection == "perspective" and (meta.width, meta.height) == (320, 240)
    assert meta.focal_length_px == pytest.approx(35 / 36 * 320)
    assert meta.heading == pytest.approx(181.0) and meta.heading_source == EXIF_HEADING
    assert meta.heading_ref == "T"
    assert meta.captured_at == "2014-06-07T10:24:05"
    assert meta.lon == pytest.approx(13.19, abs=1e-9) and meta.altitude == pytest.approx(37.0)
    assert (meta.make, meta.model) == ("Apple", "iPhone 4S")
    assert b"GPano" not in path.read_bytes()


@pytest.mark.parametrize("style", ["elements", "attributes"])
def test_xmp_heading_wins_over_exif(tmp_path, style):
    path = tmp_path / "pano.jpg"
    write_image_with_metadata(path, noise(), 10.0, 50.0, heading=10.0, exif_heading=20.0,
                              xmp_style=style)
    with Image.open(path) as image:
        assert float(image.getexif().get_ifd(0x8825)[17]) == pytest.approx(20.0)
    meta = read_image_metadata(path)
    assert meta.heading == pytest.approx(10.0) and meta.heading_source == "xmp:PoseHeadingDegrees"
    assert meta.projection == "equirectangular"


def test_xmp_projection_beats_the_aspect_ratio(tmp_path):
    # a 3:1 image the XMP calls equirectangular, and a 2:1 one without XMP (perspective call)
    path = tmp_path / "wide.jpg"
    write_image_with_metadata(path, noise(300, 100), 10.0, 50.0)
    assert read_image_metadata(path).projection == "equirectangular"
    path = tmp_path / "two_to_one.jpg"
    write_image_with_metadata(path, noise(200, 100), 10.0, 50.0, projection="perspective")
    assert read_image_metadata(path).projection == "equirectangular"  # no XMP: the 2:1 rule
    path = tmp_path / "photo.jpg"
    write_image_with_metadata(path, noise(200, 150), 10.0, 50.0, projection="perspective")
    assert read_image_metadata(path).projection == "perspective"


def test_no_gps_is_no_error(tmp_path):
    path = tmp_path / "nogps.jpg"
    write_image_with_metadata(path, noise(), None, None, heading=5.0)
    meta = read_image_metadata(path)
    assert meta.lon is None and meta.lat is None and not meta.has_position
    assert meta.heading == pytest.approx(5.0) and meta.captured_at is None


@pytest.mark.parametrize("name,lon,lat,alt", [("01.jpg", 13.0 + 11 / 60 + 43.4 / 3600,
                                               55.0 + 41 / 60 + 53.4 / 3600, 37.0),
                                              ("02.jpg", 13.0 + 11 / 60 + 42.72 / 3600,
                                               55.0 + 41 / 60 + 53.67 / 3600, 38.0),
                                              ("03.jpg", 13.0 + 11 / 60 + 42.5 / 3600,
                                               55.0 + 41 / 60 + 53.75 / 3600, 38.0)])
def test_real_lund_photos(name, lon, lat, alt):
    meta = read_image_metadata(LUND / name)
    assert meta.lon == pytest.approx(lon, abs=1e-9) and meta.lat == pytest.approx(lat, abs=1e-9)
    # the Mapillary app's own record of the same position, in the image description
    assert meta.lat == pytest.approx(55.6982, abs=1e-4) and meta.lon == pytest.approx(13.1952, abs=2e-4)
    assert meta.altitude == pytest.approx(alt)
    assert meta.projection == "perspective" and (meta.width, meta.height) == (1024, 768)
    assert meta.heading is None and meta.heading_source is None
    assert meta.captured_at is None  # neither DateTimeOriginal nor a GPS time
    assert meta.focal_length_px == pytest.approx(35 / 36 * 1024)


def test_truncated_jpeg(tmp_path):
    path = tmp_path / "cut.jpg"
    write_image_with_metadata(path, noise(), 10.0, 50.0)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(MetadataError, match="truncated"):
        read_image_metadata(path)
    path.write_bytes(data[:100])  # cut inside the EXIF segment
    with pytest.raises(MetadataError, match="truncated"):
        read_image_metadata(path)


def test_real_photo_cut_short(tmp_path):
    path = tmp_path / "01.jpg"
    data = (LUND / "01.jpg").read_bytes()
    path.write_bytes(data[:-1000])
    with pytest.raises(MetadataError, match="truncated"):
        read_image_metadata(path)


def test_trailer_after_the_image_is_allowed(tmp_path):
    path = tmp_path / "trailer.jpg"
    write_image_with_metadata(path, noise(), 10.0, 50.0)
    path.write_bytes(path.read_bytes() + b"SEFH" + bytes(range(256)) * 4)
    assert read_image_metadata(path).lat == pytest.approx(50.0)


@pytest.mark.parametrize("content", [b"this is not an image\n", b""])
def test_not_an_image(tmp_path, content):
    path = tmp_path / "notes.jpg"
    path.write_bytes(content)
    with pytest.raises(MetadataError, match="not an image"):
        read_image_metadata(path)
    assert issubclass(MetadataError, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(MetadataError, match="cannot read"):
        read_image_metadata(tmp_path / "absent.jpg")


def test_scan_folder(tmp_path):
    write_image_with_metadata(tmp_path / "b.jpg", noise(seed=1), 10.0, 50.0, heading=90.0)
    write_image_with_metadata(tmp_path / "A.JPEG", noise(seed=2), 10.1, 50.1)
    write_image_with_metadata(tmp_path / "nogps.jpg", noise(seed=3), None, None)
    cut = tmp_path / "cut.jpg"
    write_image_with_metadata(cut, noise(seed=4), 10.0, 50.0)
    cut.write_bytes(cut.read_bytes()[:2000])
    (tmp_path / "text.jpg").write_text("hello")
    (tmp_path / "ignored.png").write_bytes(b"")
    (tmp_path / "dir.jpg").mkdir()
    sub = tmp_path / "sub"
    sub.mkdir()
    shutil.copy(LUND / "01.jpg", sub / "01.jpg")

    images, skipped = scan_folder(tmp_path)
    assert [m.path for m in images] == [str(tmp_path / "A.JPEG"), str(tmp_path / "b.jpg")]
    reasons = {p: r for p, r in skipped}
    assert set(reasons) == {str(tmp_path / n) for n in ("cut.jpg", "nogps.jpg", "text.jpg")}
    assert reasons[str(tmp_path / "nogps.jpg")] == "no GPS position"
    assert reasons[str(tmp_path / "cut.jpg")].startswith("truncated JPEG")
    assert reasons[str(tmp_path / "text.jpg")].startswith("not an image: ")

    images, skipped = scan_folder(tmp_path, recursive=True)
    assert [m.path for m in images][-1] == str(sub / "01.jpg") and len(skipped) == 3

    with pytest.raises(ValueError):
        scan_folder(tmp_path / "absent")


def test_scan_folder_can_be_cancelled(tmp_path):
    from street_asset_geotagger.core.progress import Cancelled

    for i in range(3):
        write_image_with_metadata(tmp_path / f"{i}.jpg", noise(32, 16, seed=i), 10.0, 50.0)
    with pytest.raises(Cancelled):
        scan_folder(tmp_path, progress=lambda f: f < 0.5)


def test_writer_refuses_bad_input(tmp_path):
    with pytest.raises(ValueError):
        write_image_with_metadata(tmp_path / "x.jpg", noise(), 10.0, 95.0)
    with pytest.raises(ValueError):
        write_image_with_metadata(tmp_path / "x.jpg", noise(), 10.0, None)
    with pytest.raises(ValueError):
        write_image_with_metadata(tmp_path / "x.jpg", noise(), 10.0, 50.0, projection="fisheye")


def test_imports_without_qgis():
    code = ("import sys, street_asset_geotagger.core.metadata\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('qgis', 'PyQt5')]\n"
            "assert not bad, bad\nprint('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(PLUGIN_PATH), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr
