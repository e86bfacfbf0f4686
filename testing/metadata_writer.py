"""Writing camera metadata into JPEGs as 360° cameras and Street View tools write it (EXIF GPS,
GPSImgDirection, times, XMP GPano): the tests' and the demo's stand-in for a camera, so that
core.metadata (the reader the plugin ships) is exercised on files like a user's. Not in the
plugin ZIP."""
import io
import os
from datetime import datetime, timezone

from PIL import Image
from PIL.TiffImagePlugin import IFDRational

from ..core.metadata import (
    EQUIRECTANGULAR, GPANO_NS, GPS_ALT, GPS_ALT_REF, GPS_DATE, GPS_DIR, GPS_DIR_REF, GPS_LAT, GPS_LAT_REF, GPS_LON,
    GPS_LON_REF, GPS_TIME, GPS_VERSION, IFD_EXIF, IFD_GPS, PROJECTIONS, TAG_DATETIME, TAG_DATETIME_ORIGINAL,
    TAG_EXIF_VERSION, TAG_FOCAL_35MM, TAG_MAKE, TAG_MODEL, TAG_OFFSET_ORIGINAL, TAG_PIXEL_X, TAG_PIXEL_Y,
    TAG_SUBSEC_ORIGINAL, XMP_APP1_HEADER)

#: Denominators of the rationals written: 10^-6 arc-second (≈ 3·10^-11°), mm, 10^-6°.
SECONDS_DENOMINATOR = 10 ** 6
ALTITUDE_DENOMINATOR = 1000
DIRECTION_DENOMINATOR = 10 ** 6

_SAME = object()


def write_image_with_metadata(path, image, lon, lat, altitude=None, heading=None, captured_at=None,
                              projection=EQUIRECTANGULAR, quality=92, *, exif_heading=_SAME,
                              focal_length_35mm=None, make=None, model=None,
                              xmp_style="elements"):
    """Write a JPEG with camera metadata as 360° cameras and Street View tools write it.

    image: an RGB (or grey) uint8 array H×W(×3) or a PIL image. EXIF: GPSLatitude/Ref,
    GPSLongitude/Ref (degrees, minutes, seconds in 10^-6 arc-seconds, so lat/lon round-trip to
    better than 10^-9°), GPSAltitude/Ref, GPSImgDirection/Ref 'T' (the heading, or
    `exif_heading` when given: None leaves it out), DateTimeOriginal (+ SubSecTimeOriginal,
    OffsetTimeOriginal, and the GPS date/time stamps in UTC for an aware time),
    FocalLengthIn35mmFilm, Make, Model. A panorama (projection 'equirectangular') also gets an
    XMP GPano packet (ProjectionType, PoseHeadingDegrees, full and cropped sizes) in an APP1
    segment right after the EXIF one; xmp_style 'attributes' writes its properties as
    attributes of rdf:Description instead of elements. lon/lat None: no position is written.
    """
    if projection not in PROJECTIONS:
        raise ValueError(f"projection must be one of {PROJECTIONS}, not {projection!r}")
    if (lon is None) != (lat is None):
        raise ValueError("give both lon and lat, or neither")
    if lat is not None and not (abs(lat) <= 90 and abs(lon) <= 180):
        raise ValueError(f"position out of range: lon {lon}, lat {lat}")
    if not isinstance(image, Image.Image):
        image = Image.fromarray(image)
    if image.mode not in ("RGB", "L"):
        image = image.convert("RGB")
    width, height = image.size
    if exif_heading is _SAME:
        exif_heading = heading
    when = _as_datetime(captured_at)

    exif = Image.Exif()
    if make:
        exif[TAG_MAKE] = str(make)
    if model:
        exif[TAG_MODEL] = str(model)
    sub = {TAG_EXIF_VERSION: b"0231", TAG_PIXEL_X: width, TAG_PIXEL_Y: height}
    gps = {}
    if when is not None:
        stamp = when.strftime("%Y:%m:%d %H:%M:%S")
        exif[TAG_DATETIME] = stamp
        sub[TAG_DATETIME_ORIGINAL] = stamp
        if when.microsecond:
            sub[TAG_SUBSEC_ORIGINAL] = f"{when.microsecond:06d}".rstrip("0")
        if when.utcoffset() is not None:
            minutes = int(when.utcoffset().total_seconds() // 60)
            sign = "+" if minutes >= 0 else "-"
            sub[TAG_OFFSET_ORIGINAL] = f"{sign}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"
            utc = when.astimezone(timezone.utc)
            gps[GPS_DATE] = utc.strftime("%Y:%m:%d")
            gps[GPS_TIME] = (IFDRational(utc.hour, 1), IFDRational(utc.minute, 1),
                             IFDRational(utc.second * 1000 + utc.microsecond // 1000, 1000))
    if focal_length_35mm:
        sub[TAG_FOCAL_35MM] = int(round(focal_length_35mm))
    exif[IFD_EXIF] = sub
    if lat is not None:
        gps[GPS_LAT_REF] = "N" if lat >= 0 else "S"
        gps[GPS_LAT] = _dms(lat)
        gps[GPS_LON_REF] = "E" if lon >= 0 else "W"
        gps[GPS_LON] = _dms(lon)
    if altitude is not None:
        gps[GPS_ALT_REF] = b"\x01" if altitude < 0 else b"\x00"
        gps[GPS_ALT] = IFDRational(round(abs(altitude) * ALTITUDE_DENOMINATOR), ALTITUDE_DENOMINATOR)
    if exif_heading is not None:
        gps[GPS_DIR_REF] = "T"
        gps[GPS_DIR] = IFDRational(round((exif_heading % 360.0) * DIRECTION_DENOMINATOR) %
                                   (360 * DIRECTION_DENOMINATOR), DIRECTION_DENOMINATOR)
    if gps:
        gps[GPS_VERSION] = b"\x02\x03\x00\x00"
        exif[IFD_GPS] = gps

    buffer = io.BytesIO()
    image.save(buffer, "JPEG", quality=quality)
    body = _without_jfif(buffer.getvalue())
    segments = _app1(exif.tobytes())
    if projection == EQUIRECTANGULAR:
        segments += _app1(XMP_APP1_HEADER + _gpano_packet(width, height, heading, xmp_style))
    data = body[:2] + segments + body[2:]
    with open(path, "wb") as fh:
        fh.write(data)
    return os.fspath(path)


def _as_datetime(value):
    if value is None or isinstance(value, datetime):
        return value
    text = str(value).strip()
    if text.endswith("Z"):
        text = text[:-1] + "+00:00"
    try:
        return datetime.fromisoformat(text)
    except ValueError as exc:
        raise ValueError(f"captured_at is not an ISO 8601 time: {value!r}") from exc


def _dms(degrees):
    """(degrees, minutes, seconds) rationals; seconds in 10^-6 arc-seconds."""
    total = round(abs(degrees) * 3600 * SECONDS_DENOMINATOR)
    d, rest = divmod(total, 3600 * SECONDS_DENOMINATOR)
    m, s = divmod(rest, 60 * SECONDS_DENOMINATOR)
    return (IFDRational(d, 1), IFDRational(m, 1), IFDRational(s, SECONDS_DENOMINATOR))


def _app1(payload):
    if len(payload) + 2 > 0xFFFF:
        raise ValueError("metadata too large for one APP1 segment")
    return b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload


def _without_jfif(data):
    """Pillow's JPEG without its JFIF APP0 segment (a camera's EXIF JPEG has none)."""
    if data[2:4] == b"\xff\xe0":
        length = int.from_bytes(data[4:6], "big")
        if data[6:11] == b"JFIF\x00":
            return data[:2] + data[4 + length:]
    return data


def _format_number(value):
    return f"{value:.6f}".rstrip("0").rstrip(".")


def _gpano_packet(width, height, heading, style):
    props = [("UsePanoramaViewer", "True"), ("ProjectionType", EQUIRECTANGULAR)]
    if heading is not None:
        props.append(("PoseHeadingDegrees", _format_number(heading % 360.0)))
    props += [("CroppedAreaImageWidthPixels", str(width)),
              ("CroppedAreaImageHeightPixels", str(height)),
              ("FullPanoWidthPixels", str(width)), ("FullPanoHeightPixels", str(height)),
              ("CroppedAreaLeftPixels", "0"), ("CroppedAreaTopPixels", "0")]
    if style == "attributes":
        attributes = "".join(f'\n    GPano:{k}="{v}"' for k, v in props)
        description = (f'  <rdf:Description rdf:about=""\n    xmlns:GPano="{GPANO_NS}"'
                       f"{attributes}/>\n")
    elif style == "elements":
        elements = "".join(f"   <GPano:{k}>{v}</GPano:{k}>\n" for k, v in props)
        description = (f'  <rdf:Description rdf:about=""\n    xmlns:GPano="{GPANO_NS}">\n'
                       f"{elements}  </rdf:Description>\n")
    else:
        raise ValueError("xmp_style must be 'elements' or 'attributes'")
    packet = ('<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>\n'
              '<x:xmpmeta xmlns:x="adobe:ns:meta/" x:xmptk="Street Asset Geotagger">\n'
              ' <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">\n'
              f"{description}"
              " </rdf:RDF>\n"
              "</x:xmpmeta>\n"
              '<?xpacket end="w"?>')
    return packet.encode("utf-8")
