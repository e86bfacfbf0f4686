"""Camera metadata of street-view images: where a panorama or photo was taken, which way it
looks and how it was projected, read from its EXIF and XMP (plain Python and Pillow).

Conventions:
- lon/lat are WGS84 degrees (EXIF GPS is WGS84 by definition), altitude metres above sea level.
- heading is the compass bearing, degrees clockwise from true north in [0, 360), of the
  image's centre column. For an equirectangular panorama W pixels wide, column x (0 = left
  edge) looks at heading + ((x + 0.5)/W - 0.5)·360. XMP GPano:PoseHeadingDegrees (what
  360° cameras and Google Street View write) wins over EXIF GPSImgDirection.
- projection is 'equirectangular' when the XMP GPano:ProjectionType says so, or, without a
  GPano ProjectionType, when the width is exactly twice the height; otherwise 'perspective'.

A JPEG is read by walking its marker segments (SOF for the size, APP1 for EXIF and XMP)
without decoding the image, so a folder of large panoramas scans quickly; it is complete
when an end-of-image marker follows its first scan (data appended after it by some cameras
is allowed). Other formats Pillow reads are decoded once to check them.
"""
import math
import mmap
import os
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timezone
from fractions import Fraction
from typing import Optional

from PIL import Image, ImageFile, UnidentifiedImageError
from PIL.TiffImagePlugin import IFDRational

from .progress import report

EQUIRECTANGULAR = "equirectangular"
PERSPECTIVE = "perspective"
PROJECTIONS = (EQUIRECTANGULAR, PERSPECTIVE)
XMP_HEADING = "xmp:PoseHeadingDegrees"
EXIF_HEADING = "exif:GPSImgDirection"
JPEG_SUFFIXES = (".jpg", ".jpeg")

GPANO_NS = "http://ns.google.com/photos/1.0/panorama/"
XMP_APP1_HEADER = b"http://ns.adobe.com/xap/1.0/\x00"
EXIF_APP1_HEADER = b"Exif\x00\x00"

# EXIF tags
IFD_EXIF, IFD_GPS = 0x8769, 0x8825
TAG_MAKE, TAG_MODEL, TAG_DATETIME = 0x010F, 0x0110, 0x0132
TAG_DATETIME_ORIGINAL, TAG_OFFSET_ORIGINAL, TAG_SUBSEC_ORIGINAL = 0x9003, 0x9011, 0x9291
TAG_EXIF_VERSION, TAG_PIXEL_X, TAG_PIXEL_Y = 0x9000, 0xA002, 0xA003
TAG_FOCAL_LENGTH, TAG_FOCAL_35MM = 0x920A, 0xA405
TAG_FOCAL_PLANE_XRES, TAG_FOCAL_PLANE_UNIT = 0xA20E, 0xA210
GPS_VERSION, GPS_LAT_REF, GPS_LAT, GPS_LON_REF, GPS_LON = 0, 1, 2, 3, 4
GPS_ALT_REF, GPS_ALT, GPS_TIME, GPS_DIR_REF, GPS_DIR, GPS_DATE = 5, 6, 7, 16, 17, 29
#: FocalPlaneResolutionUnit → millimetres (2 inch, 3 cm; 4 mm and 5 µm as DNG writes them).
FOCAL_PLANE_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}


class MetadataError(ValueError):
    """A file whose metadata cannot be read; `reason` says why, for people."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


@dataclass
class ImageMetadata:
    path: str
    lon: Optional[float]
    lat: Optional[float]
    altitude: Optional[float]
    heading: Optional[float]
    heading_source: Optional[str]  # XMP_HEADING, EXIF_HEADING or None
    captured_at: Optional[str]  # ISO 8601
    projection: str  # 'equirectangular' or 'perspective'
    width: int
    height: int
    focal_length_px: Optional[float]  # perspective images only; None for panoramas
    make: Optional[str] = None
    model: Optional[str] = None
    #: GPSImgDirectionRef of an EXIF heading: 'T' (true north) or 'M' (magnetic north, not
    #: corrected here); None for an XMP heading or none.
    heading_ref: Optional[str] = None

    @property
    def has_position(self):
        return self.lon is not None and self.lat is not None


# ---------------------------------------------------------------------------------------------
# Reading


def read_image_metadata(path):
    """The ImageMetadata of one image file; MetadataError when it is not a readable, complete
    image. An image without GPS is no error here: its lon/lat are None."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            start = fh.read(3)
            if not start:
                raise MetadataError("not an image: empty file")
            fh.seek(0)
            if start[:2] == b"\xff\xd8":
                parts = _read_jpeg(fh)
            else:
                parts = _read_other(fh)
    except MetadataError:
        raise
    except OSError as exc:
        raise MetadataError(f"cannot read the file: {exc.strerror or exc}") from exc
    width, height, exif, xmp = parts
    return _metadata(path, width, height, exif, _parse_xmp(xmp))


def _read_jpeg(fh):
    """(width, height, Exif, xmp bytes or None) from the segments before the first scan;
    MetadataError when the file is cut short."""
    size = os.fstat(fh.fileno()).st_size
    fh.seek(2)
    width = height = None
    exif_payload = xmp = None
    while True:
        byte = fh.read(1)
        if not byte:
            raise MetadataError("truncated JPEG: the file ends inside its header")
        if byte != b"\xff":
            raise MetadataError(f"corrupt JPEG: no marker at byte {fh.tell() - 1}")
        marker = fh.read(1)
        while marker == b"\xff":  # fill bytes
            marker = fh.read(1)
        if not marker:
            raise MetadataError("truncated JPEG: the file ends inside its header")
        m = marker[0]
        if m == 0x01 or 0xD0 <= m <= 0xD8:  # stand-alone markers
            continue
        if m == 0xD9:
            raise MetadataError("corrupt JPEG: end-of-image marker before any image data")
        length_bytes = fh.read(2)
        if len(length_bytes) < 2:
            raise MetadataError("truncated JPEG: the file ends inside its header")
        length = int.from_bytes(length_bytes, "big")
        if length < 2:
            raise MetadataError(f"corrupt JPEG: segment length {length} at byte {fh.tell() - 2}")
        if m == 0xDA:  # start of scan: the image data follows
            scan_start = fh.tell() + length - 2
            break
        payload = fh.read(length - 2)
        if len(payload) < length - 2:
            raise MetadataError("truncated JPEG: the file ends inside its header")
        if 0xC0 <= m <= 0xCF and m not in (0xC4, 0xC8, 0xCC) and len(payload) >= 5:
            height = int.from_bytes(payload[1:3], "big")
            width = int.from_bytes(payload[3:5], "big")
        elif m == 0xE1 and payload.startswith(EXIF_APP1_HEADER) and exif_payload is None:
            exif_payload = payload
        elif m == 0xE1 and payload.startswith(XMP_APP1_HEADER) and xmp is None:
            xmp = payload[len(XMP_APP1_HEADER):]
    if not width or not height:
        raise MetadataError("corrupt JPEG: no frame header with the image size")
    if not _jpeg_complete(fh, size, scan_start):
        raise MetadataError("truncated JPEG: the image data ends before the end-of-image marker")
    return width, height, _load_exif(exif_payload), xmp


def _jpeg_complete(fh, size, scan_start):
    """True when an end-of-image marker (FF D9) follows the first scan. Inside entropy-coded
    data a 0xFF byte is always followed by 00 or a restart/segment marker, so the first FF D9
    after the scan header is the image's end; anything after it is a trailer."""
    if size <= scan_start:
        return False
    fh.seek(max(scan_start, size - 64))
    if fh.read().rstrip(b"\x00\r\n\t ").endswith(b"\xff\xd9"):
        return True
    with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        return mm.find(b"\xff\xd9", scan_start) >= 0


def _read_other(fh):
    """A non-JPEG image that Pillow reads: decoded once to check that it is complete."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(fh)
    except UnidentifiedImageError as exc:
        raise MetadataError("not an image: neither a JPEG nor any format Pillow reads") from exc
    except Exception as exc:  # Pillow raises many kinds on malformed headers
        raise MetadataError(f"not an image: {exc}") from exc
    with image:
        saved = ImageFile.LOAD_TRUNCATED_IMAGES
        ImageFile.LOAD_TRUNCATED_IMAGES = False
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                image.load()
        except Image.DecompressionBombError as exc:
            raise MetadataError(f"image too large to check: {exc}") from exc
        except OSError as exc:
            text = str(exc)
            if "truncated" in text:
                raise MetadataError(f"truncated {image.format} image: {text}") from exc
            raise MetadataError(f"unreadable {image.format} image: {text}") from exc
        finally:
            ImageFile.LOAD_TRUNCATED_IMAGES = saved
        try:
            exif = image.getexif()
        except Exception:  # a broken EXIF block is as good as none
            exif = Image.Exif()
        xmp = image.info.get("xmp") or image.info.get("XML:com.adobe.xmp")
        if isinstance(xmp, str):
            xmp = xmp.encode("utf-8")
        if xmp is None:
            fh.seek(0)
            head = fh.read(1 << 20)
            start = head.find(b"<x:xmpmeta")
            xmp = head[start:] if start >= 0 else None
        return image.width, image.height, exif, xmp


def _load_exif(payload):
    exif = Image.Exif()
    if payload:
        try:
            exif.load(payload)
        except Exception:  # a broken EXIF block is as good as none
            exif = Image.Exif()
    return exif


def _ifd(exif, tag):
    try:
        return exif.get_ifd(tag) or {}
    except Exception:
        return {}


def _metadata(path, width, height, exif, xmp):
    gps = _ifd(exif, IFD_GPS)
    sub = _ifd(exif, IFD_EXIF)
    lat = _coordinate(gps.get(GPS_LAT), gps.get(GPS_LAT_REF), "S", 90.0)
    lon = _coordinate(gps.get(GPS_LON), gps.get(GPS_LON_REF), "W", 180.0)
    if lat is None or lon is None:
        lat = lon = None
    altitude = _number(gps.get(GPS_ALT))
    if altitude is not None:
        ref = gps.get(GPS_ALT_REF)
        if isinstance(ref, (bytes, bytearray)):
            ref = ref[0] if ref else 0
        if ref == 1:
            altitude = -altitude

    heading, source, heading_ref = None, None, None
    if xmp.get("PoseHeadingDegrees") is not None:
        heading, source = xmp["PoseHeadingDegrees"] % 360.0, XMP_HEADING
    else:
        direction = _number(gps.get(GPS_DIR))
        if direction is not None:
            heading, source = direction % 360.0, EXIF_HEADING
            heading_ref = _text(gps.get(GPS_DIR_REF)) or None
            heading_ref = heading_ref.upper()[:1] if heading_ref else None

    projection_type = xmp.get("ProjectionType")
    if projection_type is not None:
        projection = EQUIRECTANGULAR if projection_type.lower() == EQUIRECTANGULAR else PERSPECTIVE
    else:
        projection = EQUIRECTANGULAR if width == 2 * height else PERSPECTIVE

    focal = _focal_length_px(sub, width, height) if projection == PERSPECTIVE else None
    return ImageMetadata(
        path=path, lon=lon, lat=lat, altitude=altitude, heading=heading, heading_source=source,
        captured_at=_captured_at(sub, gps), projection=projection, width=int(width),
        height=int(height), focal_length_px=focal, make=_text(exif.get(TAG_MAKE)) or None,
        model=_text(exif.get(TAG_MODEL)) or None, heading_ref=heading_ref)


def _fraction(value):
    """An EXIF number (IFDRational, (num, den), int, float) as a Fraction; None when undefined."""
    try:
        if isinstance(value, IFDRational):
            if value.denominator == 0:
                return None
            return Fraction(value.numerator, value.denominator)
        if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, int) for v in value):
            return Fraction(value[0], value[1]) if value[1] else None
        if isinstance(value, int):
            return Fraction(value)
        if isinstance(value, float):
            return Fraction(value) if math.isfinite(value) else None
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return None


def _number(value):
    if isinstance(value, (tuple, list)) and len(value) == 1:
        value = value[0]
    f = _fraction(value)
    return None if f is None else float(f)


def _text(value):
    if value is None:
        return ""
    if isinstance(value, (bytes, bytearray)):
        value = bytes(value).decode("latin-1")
    return str(value).replace("\x00", "").strip()


def _coordinate(value, ref, negative_ref, limit):
    """Degrees from EXIF (degrees, minutes, seconds) rationals and an N/S or E/W ref."""
    if value is None:
        return None
    parts = value if isinstance(value, (tuple, list)) else (value,)
    if not parts or len(parts) > 3:
        return None
    total = Fraction(0)
    for i, part in enumerate(parts):
        f = _fraction(part)
        if f is None:
            return None
        total += f / (60 ** i)
    degrees = float(total)
    if _text(ref).upper().startswith(negative_ref):
        degrees = -degrees
    if not math.isfinite(degrees) or abs(degrees) > limit:
        return None
    return degrees


_EXIF_DATETIME = re.compile(r"^\s*(\d{4})[:\-](\d{2})[:\-](\d{2})[ T](\d{2}):(\d{2}):(\d{2})")
_OFFSET = re.compile(r"^\s*([+\-])(\d{2}):?(\d{2})\s*$")


def _captured_at(sub, gps):
    """ISO 8601 from DateTimeOriginal (+ SubSecTimeOriginal, OffsetTimeOriginal), else from
    the GPS date and time stamps (UTC)."""
    match = _EXIF_DATETIME.match(_text(sub.get(TAG_DATETIME_ORIGINAL)))
    if match:
        try:
            value = datetime(*map(int, match.groups()))
        except ValueError:
            value = None
        if value is not None:
            text = value.isoformat()
            subsec = re.sub(r"\D", "", _text(sub.get(TAG_SUBSEC_ORIGINAL)))
            if subsec:
                text += "." + subsec
            offset = _OFFSET.match(_text(sub.get(TAG_OFFSET_ORIGINAL)))
            if offset:
                text += f"{offset.group(1)}{offset.group(2)}:{offset.group(3)}"
            return text
    date = re.match(r"^\s*(\d{4}):(\d{2}):(\d{2})", _text(gps.get(GPS_DATE)))
    stamp = gps.get(GPS_TIME)
    if date and isinstance(stamp, (tuple, list)) and len(stamp) == 3:
        hms = [_fraction(v) for v in stamp]
        if None not in hms:
            seconds = hms[0] * 3600 + hms[1] * 60 + hms[2]
            try:
                day = datetime(*map(int, date.groups()), tzinfo=timezone.utc)
            except ValueError:
                return None
            whole = int(seconds)
            micro = round((seconds - whole) * 1_000_000)
            hh, rest = divmod(whole, 3600)
            if hh > 23:
                return None
            value = day.replace(hour=hh, minute=rest // 60, second=rest % 60,
                                microsecond=min(micro, 999_999))
            return value.isoformat().replace("+00:00", "Z")
    return None


def _focal_length_px(sub, width, height):
    """Focal length in pixels of a perspective image: FocalLengthIn35mmFilm → f35/36 · the
    longer side; else FocalLength (mm) × FocalPlaneXResolution (scaled to this image's width
    when PixelXDimension says the resolution was of a larger original)."""
    f35 = _number(sub.get(TAG_FOCAL_35MM))
    if f35 is not None and f35 > 0:
        return f35 / 36.0 * max(width, height)
    f_mm = _number(sub.get(TAG_FOCAL_LENGTH))
    xres = _number(sub.get(TAG_FOCAL_PLANE_XRES))
    unit = sub.get(TAG_FOCAL_PLANE_UNIT, 2)
    unit_mm = FOCAL_PLANE_UNIT_MM.get(unit if isinstance(unit, int) else 2)
    if f_mm is None or f_mm <= 0 or xres is None or xres <= 0 or unit_mm is None:
        return None
    f_px = f_mm * xres / unit_mm
    pixel_x = _number(sub.get(TAG_PIXEL_X))
    if pixel_x and pixel_x > 0 and pixel_x != width:
        f_px *= width / pixel_x
    return f_px


def _parse_xmp(xmp):
    """GPano ProjectionType (str) and PoseHeadingDegrees (float) of an XMP packet, written as
    attributes of rdf:Description or as elements; {} when absent."""
    out = {}
    if not xmp:
        return out
    start = xmp.find(b"<x:xmpmeta")
    end = xmp.find(b"</x:xmpmeta>")
    if start < 0:
        return out
    packet = xmp[start:end + len(b"</x:xmpmeta>")] if end > start else xmp[start:]
    names = ("ProjectionType", "PoseHeadingDegrees")
    values = {}
    try:
        root = ET.fromstring(packet)
        for element in root.iter():
            for name in names:
                key = f"{{{GPANO_NS}}}{name}"
                if key in element.attrib:
                    values.setdefault(name, element.attrib[key])
                if element.tag == key and element.text and element.text.strip():
                    values.setdefault(name, element.text)
    except ET.ParseError:  # a malformed packet: look for the usual GPano prefix
        text = packet.decode("utf-8", "replace")
        for name in names:
            found = (re.search(rf"GPano:{name}\s*=\s*[\"']([^\"']*)[\"']", text)
                     or re.search(rf"<GPano:{name}>([^<]*)</GPano:{name}>", text))
            if found:
                values[name] = found.group(1)
    if values.get("ProjectionType", "").strip():
        out["ProjectionType"] = values["ProjectionType"].strip()
    if "PoseHeadingDegrees" in values:
        try:
            heading = float(values["PoseHeadingDegrees"].strip())
        except ValueError:
            heading = math.nan
        if math.isfinite(heading):
            out["PoseHeadingDegrees"] = heading
    return out


# ---------------------------------------------------------------------------------------------
# Folders


def scan_folder(folder, recursive=False, progress=None):
    """Metadata of every *.jpg / *.jpeg (any case) in folder, in path order.

    Returns (images with a GPS position, [(path, reason)] of the files skipped: 'no GPS
    position', 'truncated JPEG…', 'not an image: …'). progress(fraction) may return False
    to stop (core.progress.Cancelled)."""
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise ValueError(f"'{folder}' is not a folder")
    paths = []
    if recursive:
        for root, dirs, files in os.walk(folder):
            dirs.sort()
            paths.extend(os.path.join(root, name) for name in files)
    else:
        paths = [entry.path for entry in os.scandir(folder)]
    paths = sorted(p for p in paths
                   if p.lower().endswith(JPEG_SUFFIXES) and os.path.isfile(p))
    images, skipped = [], []
    for n, path in enumerate(paths):
        report(progress, n / max(len(paths), 1))
        try:
            meta = read_image_metadata(path)
        except MetadataError as exc:
            skipped.append((path, exc.reason))
            continue
        if meta.has_position:
            images.append(meta)
        else:
            skipped.append((path, "no GPS position"))
    report(progress, 1.0)
    return images, skipped
