"""Image evidence of geotagged assets: for each asset, small JPEG crops of the detections that
support it (the detector's box, or a window around the ray's column of an equirectangular
panorama), an index (evidence.json) and one HTML page per asset that shows the crops and each
panorama scrolled to the detection. Everything written from inputs is escaped."""
import html
import json
import os
from dataclasses import asdict, dataclass, field
from typing import List, Optional

import numpy as np

#: The index of an evidence folder (what the report reads for the crops' captions).
INDEX = "evidence.json"


@dataclass
class Support:
    """One detection behind an asset."""

    detection: int  # the detection's feature id (the sites' ray)
    image: Optional[str] = None  # the image its box is on (a view or a panorama)
    box: Optional[tuple] = None  # (x_min, y_min, x_max, y_max) in that image's pixels
    pano_id: Optional[str] = None
    panorama: Optional[str] = None  # the panorama image, for the page "at the detection"
    column: Optional[float] = None  # pixel column of the detection in the panorama
    pano_width: Optional[float] = None
    view: Optional[int] = None
    score: Optional[float] = None
    bearing: Optional[float] = None
    residual_m: Optional[float] = None  # distance of the asset from the ray
    crop: Optional[str] = None  # the crop's file name in the evidence folder, once written


@dataclass
class AssetEvidence:
    asset_id: int
    asset_class: Optional[str] = None
    n_views: Optional[int] = None
    confidence: Optional[float] = None
    sd_major_m: Optional[float] = None
    shift_m: Optional[float] = None
    residual_m: Optional[float] = None  # RMS of the supports' residuals
    supports: List[Support] = field(default_factory=list)

    @property
    def crops(self):
        return [s.crop for s in self.supports if s.crop]

    @property
    def page(self):
        return page_name(self.asset_id)


def page_name(asset_id):
    return f"asset_{int(asset_id)}.html"


def ray_residual(ax, ay, sx, sy, dx, dy):
    """Distance (m) of points (ax, ay) from the lines through (sx, sy) along unit (dx, dy)."""
    return np.abs((np.asarray(ax) - sx) * dy - (np.asarray(ay) - sy) * dx)


def crop_window(width, height, box=None, column=None, margin=1.0, min_side=64):
    """The pixel window (x0, y0, x1, y1) of a crop: the box grown by `margin` × its size on
    every side (at least min_side square), or, with a column only, a window of an
    equirectangular panorama around that column from 20 % to 60 % of its height (the objects
    above the horizon). Clipped to the image; None when nothing of it is inside."""
    if box is not None and all(v is not None and np.isfinite(v) for v in box):
        x0, y0, x1, y1 = (float(v) for v in box)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        half_w = max((x1 - x0) * (0.5 + margin), min_side / 2)
        half_h = max((y1 - y0) * (0.5 + margin), min_side / 2)
        half = max(half_w, half_h)
        window = (cx - half, cy - half, cx + half, cy + half)
    elif column is not None and np.isfinite(column):
        half = max(width / 24.0, min_side / 2)
        window = (column - half, 0.2 * height, column + half, 0.6 * height)
    else:
        return None
    x0, y0 = max(0, int(np.floor(window[0]))), max(0, int(np.floor(window[1])))
    x1, y1 = min(int(width), int(np.ceil(window[2]))), min(int(height), int(np.ceil(window[3])))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return x0, y0, x1, y1


def write_crop(image_path, out_path, box=None, column=None, size=160, quality=80):
    """Cut the window of crop_window from an image, mark the box (or the column), scale it to
    `size` pixels on its longer side and save it as JPEG. False when the image is unreadable
    or the window misses it."""
    from PIL import Image, ImageDraw

    try:
        with Image.open(image_path) as im:
            im = im.convert("RGB")
    except (OSError, ValueError):
        return False
    window = crop_window(im.width, im.height, box, column)
    if window is None:
        return False
    crop = im.crop(window)
    scale = size / max(crop.width, crop.height)
    crop = crop.resize((max(1, round(crop.width * scale)), max(1, round(crop.height * scale))), Image.BICUBIC)
    draw = ImageDraw.Draw(crop)
    x0, y0 = window[:2]
    if box is not None and all(v is not None and np.isfinite(v) for v in box):
        draw.rectangle([(box[0] - x0) * scale, (box[1] - y0) * scale, (box[2] - x0) * scale,
                        (box[3] - y0) * scale], outline=(255, 40, 40), width=2)
    elif column is not None:
        x = (column - x0) * scale
        draw.line([x, 0, x, crop.height], fill=(255, 40, 40), width=1)
    crop.save(out_path, "JPEG", quality=quality)
    return True


def write_evidence(folder, assets, size=160, max_crops=6, progress=None):
    """Write the crops of every AssetEvidence into `folder` (a<asset_id>_<k>.jpg, the
    supports with the smallest residual first, at most max_crops each), one HTML page per
    asset and the index evidence.json. Sets each written support's crop; returns the number of
    crops written. progress: fraction → False to stop (then the index is still written)."""
    os.makedirs(folder, exist_ok=True)
    n = 0
    for k, asset in enumerate(assets):
        if progress is not None and not progress(k / max(len(assets), 1)):
            break
        order = sorted(asset.supports, key=lambda s: (s.residual_m is None or not np.isfinite(s.residual_m),
                                                      s.residual_m or 0.0))
        kept = 0
        for s in order:
            if kept >= max_crops:
                break
            name = f"a{int(asset.asset_id)}_{kept + 1}.jpg"
            ok = False
            if s.image and s.box is not None:
                ok = write_crop(s.image, os.path.join(folder, name), box=s.box, size=size)
            if not ok and s.panorama and s.column is not None:
                ok = write_crop(s.panorama, os.path.join(folder, name), column=s.column, size=size)
            if ok:
                s.crop = name
                kept += 1
                n += 1
        with open(os.path.join(folder, asset.page), "w", encoding="utf-8") as f:
            f.write(asset_page(asset, folder))
    with open(os.path.join(folder, INDEX), "w", encoding="utf-8") as f:
        json.dump({"assets": [asdict(a) for a in assets]}, f, indent=1, default=_json_default)
    return n


def read_index(folder):
    """{asset_id: {crop file name: support dict}} of an evidence folder's index ({} if none)."""
    try:
        with open(os.path.join(folder, INDEX), encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError):
        return {}
    out = {}
    for a in data.get("assets", []):
        out[int(a["asset_id"])] = {s["crop"]: s for s in a.get("supports", []) if s.get("crop")}
    return out


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    raise TypeError(type(value))


def _fmt(value, digits=2):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _file_url(path, folder):
    """A relative link when the file is under the evidence folder's parent, else file:// URL."""
    from pathlib import Path
    from urllib.parse import quote

    path = Path(path).resolve()
    try:
        return quote(os.path.relpath(path, Path(folder).resolve()).replace(os.sep, "/"))
    except ValueError:  # another drive (Windows)
        return path.as_uri()


def asset_page(asset, folder, view_width=900):
    """The HTML page of one asset: its values, the crops, and each support's panorama (or
    image) shown scrolled to the detection (pure CSS, no script)."""
    e = lambda v: html.escape(_fmt(v), quote=True)  # noqa: E731
    rows = (("asset", asset.asset_id), ("class", asset.asset_class), ("cameras (views)", asset.n_views),
            ("confidence", asset.confidence), ("sd major (m)", asset.sd_major_m),
            ("prior shift (m)", asset.shift_m), ("RMS ray residual (m)", asset.residual_m))
    table = "".join(f"<tr><th>{html.escape(k)}</th><td>{e(v)}</td></tr>" for k, v in rows)
    sections = []
    for s in asset.supports:
        caption = (f"detection {e(s.detection)} · panorama {e(s.pano_id)}"
                   + (f" · view {e(s.view)}" if s.view is not None else "")
                   + f" · score {e(s.score)} · bearing {e(s.bearing)}° · residual {e(s.residual_m)} m")
        crop = (f'<img class="crop" src="{html.escape(s.crop, quote=True)}" alt="crop">' if s.crop else "")
        pano = ""
        if s.panorama and s.column is not None and np.isfinite(s.column):
            offset = view_width / 2 - float(s.column)
            pano = (f'<div class="pano"><img src="{html.escape(_file_url(s.panorama, folder), quote=True)}" '
                    f'alt="panorama" style="object-position:{offset:.0f}px 50%"><span class="mark"></span></div>')
        links = "".join(f' <a href="{html.escape(_file_url(p, folder), quote=True)}">{label}</a>'
                        for p, label in ((s.panorama, "panorama"), (s.image, "image")) if p)
        sections.append(f'<section id="d{e(s.detection)}"><p>{caption}{links}</p>{crop}{pano}</section>')
    title = html.escape(f"Asset {asset.asset_id} ({_fmt(asset.asset_class)})")
    csp = ("default-src 'none'; img-src 'self' file: data:; style-src 'unsafe-inline'")
    style = (f"body{{font-family:sans-serif;margin:1em;color:#222}}table{{border-collapse:collapse}}"
             f"th,td{{border:1px solid #ccc;padding:2px 8px;text-align:left}}section{{margin:1em 0}}"
             f".crop{{border:1px solid #999;vertical-align:top;margin-right:8px}}"
             f".pano{{position:relative;display:inline-block;width:{view_width}px;height:300px;overflow:hidden}}"
             f".pano img{{width:{view_width}px;height:300px;object-fit:none}}"
             f".mark{{position:absolute;left:{view_width // 2}px;top:0;bottom:0;border-left:2px solid #e53e3e}}")
    return (f'<!DOCTYPE html><html><head><meta charset="utf-8">'
            f'<meta http-equiv="Content-Security-Policy" content="{csp}"><title>{title}</title>'
            f"<style>{style}</style></head><body><h1>{title}</h1><table>{table}</table>"
            f"{''.join(sections)}</body></html>")


# -- QGIS map tip and action of an assets layer with evidence (QGIS expressions, built-ins only) --

def _esc_expression(expr):
    """A QGIS expression HTML-escaping the text of `expr` (NULL → empty)."""
    out = f"to_string(coalesce({expr}, ''))"
    for char, entity in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;"), ("''", "&#39;")):
        out = f"replace({out}, '{char}', '{entity}')"
    return out


def _path_expression(expr):
    """A QGIS expression: `expr`, a path, made absolute against the layer's folder when relative."""
    return (f"if(regexp_match({expr}, '^(/|\\\\\\\\|[A-Za-z]:)') > 0, {expr}, "
            f"file_path(layer_property(@layer, 'path')) || '/' || {expr})")


def _url_expression(path_expr):
    return f"'file:///' || regexp_replace(replace({path_expr}, '\\\\', '/'), '^/+', '')"


def _number(name, digits=2):
    return f"if(attribute('{name}') IS NULL, '–', format_number(attribute('{name}'), {digits}))"


def map_tip_template(width=120):
    """The HTML map tip of assets: id, class, cameras, confidence, prior shift and the
    evidence crops; every field value escaped."""
    crops = (f"array_to_string(array_foreach(string_to_array(attribute('evidence'), ';'), "
             f"'<img src=\"' || {_esc_expression(_url_expression(_path_expression('@element')))} || "
             f"'\" width=\"{width}\" alt=\"evidence\"> '), '')")
    return ("<div class=\"geotagger-asset\"><b>Asset [% " + _esc_expression("attribute('asset_id')")
            + " %]</b> [% " + _esc_expression("attribute('class')") + " %]<br>"
            "cameras [% " + _esc_expression("attribute('n_views')") + " %] · confidence [% "
            + _number("confidence") + " %] · sd [% " + _number("sd_major_m") + " %] m · prior shift [% "
            + _number("shift_m") + " %] m<br>"
            "[% if(coalesce(attribute('evidence'), '') = '', 'no image evidence', " + crops + ") %]</div>")


def action_url_expression():
    """The URL (a QGIS expression) of an asset's evidence page: the crops and each panorama
    scrolled to its detection."""
    return "[% " + _url_expression(_path_expression("attribute('evidence_page')")) + " %]"
