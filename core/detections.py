"""A detector's boxes → the detections triangulate needs: reading YOLO, COCO and CSV files,
the bearing and panorama column of each box, its depth (given, from a depth map, or from
its height in pixels and the real height of its class), and one detection per object per
panorama where overlapping views saw it twice.

Pixel coordinates of boxes are continuous, (0, 0) at the top-left corner of the image, x to
the right, y down; pixel index i covers [i, i + 1). Boxes are given as x_min, y_min, x_max,
y_max in pixels (YOLO's normalised centre/size and COCO's x, y, w, h are converted).

Depth is the horizontal distance from the camera to the object (what triangulate's depth
term compares with distances along the rays). From the box height, for an object standing
upright of real height H whose top and bottom edges are seen at pitch p_top and p_bottom,
d = H / (tan p_top − tan p_bottom): exact for a level camera whatever the distance, with
tan p = −(y − h/2)/√(f² + (x − w/2)²) in a pinhole view (x the box centre column) and
p = (0.5 − y/H_pano)·π in an equirectangular panorama. Plain Python and numpy; no QGIS.
"""
import csv
import json
import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from .geodesy import heading_difference
from .panorama import bearing_to_column, column_to_bearing

#: Real heights (metres) of the asset classes, for depth from box height: a three-aspect
#: traffic-light head with its backplate, a typical traffic sign plate, a signal pole.
DEFAULT_CLASS_HEIGHTS = {"traffic_light": 0.9, "traffic_sign": 0.75, "pole": 4.0}
#: COCO's names of the classes that are street assets → the asset class.
DEFAULT_CLASS_MAP = {"traffic light": "traffic_light", "stop sign": "traffic_sign"}
#: Boxes closer than this to an image edge (pixels) count as cut by it.
EDGE_MARGIN_PX = 1.0
FORMATS = ("yolo", "coco", "csv")


class DetectionFileError(ValueError):
    """A detections file that cannot be read; the message says which and why."""


@dataclass
class Box:
    image: str  # the image's file name as the detector wrote it (no folder)
    x_min: float
    y_min: float
    x_max: float
    y_max: float
    label: str  # the detector's label (a class id or name)
    score: Optional[float] = None
    depth: Optional[float] = None  # a depth the file gives (metres), if any
    normalised: bool = False  # YOLO: coordinates in [0, 1] of the image size


@dataclass(frozen=True)
class ImageGeometry:
    """Where an image looks: a pinhole view of a panorama (focal_px set) or the
    equirectangular panorama itself (focal_px None)."""

    pano_id: str
    width: int
    height: int
    heading_deg: float  # compass bearing of the panorama's centre column
    pano_width: int
    view_index: Optional[int] = None
    yaw_deg: float = 0.0  # of the view, right of the heading
    focal_px: Optional[float] = None

    @property
    def is_view(self):
        return self.focal_px is not None


@dataclass
class Detection:
    pano_id: str
    image: str
    view: Optional[int]
    column: float  # in the equirectangular panorama: bearing = heading + ((column + 0.5)/W − 0.5)·360
    bearing: float
    asset_class: str
    label: str
    score: Optional[float]
    depth: Optional[float]
    depth_source: Optional[str]  # "file", "raster", "box_height" or None
    box: tuple  # x_min, y_min, x_max, y_max in the image's pixels
    edge_cut: bool
    centre_offset: float = 0.0  # |box centre − image centre| / half width: 0 centre, 1 edge
    merged: int = 1  # boxes merged into this detection
    source_index: List[int] = field(default_factory=list)


def image_key(name):
    """Images are matched by file name, without folder and extension."""
    return os.path.splitext(os.path.basename(str(name)))[0]


# --- reading ---------------------------------------------------------------------------

def detect_format(path):
    """yolo for a folder (or a .txt file), coco for .json, csv for .csv."""
    if os.path.isdir(path):
        return "yolo"
    ext = os.path.splitext(path)[1].lower()
    if ext == ".json":
        return "coco"
    if ext in (".csv", ".tsv"):
        return "csv"
    if ext == ".txt":
        return "yolo"
    raise DetectionFileError(f"{path}: not a folder of YOLO .txt files, a COCO .json or a .csv file; "
                             "choose the format.")


def read_boxes(path, fmt=None):
    """All boxes of a detections file (or YOLO folder), in file order."""
    fmt = fmt or detect_format(path)
    if fmt not in FORMATS:
        raise DetectionFileError(f"unknown format {fmt!r}: one of {', '.join(FORMATS)}")
    if not os.path.exists(path):
        raise DetectionFileError(f"{path} does not exist")
    return {"yolo": read_yolo, "coco": read_coco, "csv": read_csv}[fmt](path)


def read_yolo(path):
    """YOLO txt: one file per image, named like it; lines `class cx cy w h [score]`
    normalised to the image size."""
    files = sorted(os.path.join(path, f) for f in os.listdir(path) if f.lower().endswith(".txt")) \
        if os.path.isdir(path) else [path]
    files = [f for f in files if os.path.basename(f).lower() not in ("classes.txt", "obj.names")]
    if not files:
        raise DetectionFileError(f"{path}: no YOLO .txt files")
    boxes = []
    for name in files:
        with open(name, encoding="utf-8") as fh:
            for n, line in enumerate(fh, 1):
                parts = line.split()
                if not parts:
                    continue
                if len(parts) not in (5, 6):
                    raise DetectionFileError(f"{name}, line {n}: expected 'class cx cy w h [score]', "
                                             f"got {line.strip()!r}")
                try:
                    cx, cy, w, h = (float(v) for v in parts[1:5])
                    score = float(parts[5]) if len(parts) == 6 else None
                except ValueError as exc:
                    raise DetectionFileError(f"{name}, line {n}: {exc}") from None
                boxes.append(Box(image_key(name), cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2,
                                 parts[0], score, None, normalised=True))
    return boxes


def read_coco(path):
    """COCO JSON: a results list ({image_id or file_name, category_id, bbox [x, y, w, h],
    score}) or a dataset ({images, annotations, categories}); image ids are matched to the
    images' file names through `images` when given, else taken as names."""
    text = open(path, encoding="utf-8").read()
    if not text.strip():
        raise DetectionFileError(f"{path} is empty")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DetectionFileError(f"{path}: not JSON ({exc})") from None
    images, categories = {}, {}
    if isinstance(data, dict):
        images = {im.get("id"): im.get("file_name") for im in data.get("images", [])}
        categories = {c.get("id"): c.get("name") for c in data.get("categories", [])}
        entries = data.get("annotations", data.get("results", []))
    elif isinstance(data, list):
        entries = data
    else:
        raise DetectionFileError(f"{path}: expected a list of results or a COCO dataset object")
    boxes = []
    for n, e in enumerate(entries):
        if not isinstance(e, dict):
            raise DetectionFileError(f"{path}: result {n} is not an object ({{...}}) but {e!r:.40}")
        try:
            x, y, w, h = (float(v) for v in e["bbox"])
            image = e.get("file_name") or images.get(e.get("image_id")) or e.get("image_id")
            if image is None:
                raise KeyError("image_id")
            cat = e.get("category_id", e.get("category"))
            label = str(categories.get(cat, cat))
        except KeyError as exc:
            raise DetectionFileError(f"{path}: result {n} lacks a usable {exc}") from None
        except (TypeError, ValueError) as exc:  # a bbox that is not four numbers, or not a list
            raise DetectionFileError(f"{path}: result {n} has a bbox that is not four numbers ({exc})") from None
        boxes.append(Box(image_key(image), x, y, x + w, y + h, label,
                         None if e.get("score") is None else float(e["score"]),
                         None if e.get("depth") is None else float(e["depth"])))
    return boxes


CSV_COLUMNS = ("image", "x_min", "y_min", "x_max", "y_max", "class")


def read_csv(path):
    """CSV with a header: image, x_min, y_min, x_max, y_max, class, and optionally score
    and depth (metres)."""
    with open(path, newline="", encoding="utf-8") as fh:
        text = fh.read()
    if not text.strip():
        raise DetectionFileError(f"{path} is empty")
    reader = csv.DictReader(text.splitlines(), delimiter="\t" if path.lower().endswith(".tsv") else ",")
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise DetectionFileError(f"{path}: missing column(s) {', '.join(missing)} "
                                 f"(needs {', '.join(CSV_COLUMNS)}, optional score, depth)")
    boxes = []
    for n, row in enumerate(reader, 2):
        row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
        try:
            coords = [float(row[c]) for c in ("x_min", "y_min", "x_max", "y_max")]
            score = float(row["score"]) if row.get("score") else None
            depth = float(row["depth"]) if row.get("depth") else None
        except ValueError as exc:
            raise DetectionFileError(f"{path}, line {n}: {exc}") from None
        boxes.append(Box(image_key(row["image"]), *coords, row["class"], score, depth))
    return boxes


# --- geometry --------------------------------------------------------------------------

def parse_class_heights(rows) -> Dict[str, float]:
    """{class: metres} from (class, height) pairs; heights must be positive."""
    out = {}
    for name, height in rows:
        name = str(name).strip()
        try:
            value = float(height)
        except (TypeError, ValueError):
            raise ValueError(f"class height of {name!r}: {height!r} is not a number") from None
        if not name or not value > 0:
            raise ValueError(f"class height of {name!r} must be a positive number of metres")
        out[name] = value
    return out


def asset_class(label, class_map):
    """The asset class of a detector label: mapped when the map names it (as given, or
    lower-case), else the label itself, lower-case with spaces as underscores."""
    for key in (label, label.lower()):
        if key in class_map:
            return class_map[key]
    return label.strip().lower().replace(" ", "_")


def box_in_pixels(box: Box, geom: ImageGeometry):
    x0, y0, x1, y1 = box.x_min, box.y_min, box.x_max, box.y_max
    if box.normalised:
        x0, x1 = x0 * geom.width, x1 * geom.width
        y0, y1 = y0 * geom.height, y1 * geom.height
    return x0, y0, x1, y1


def box_problem(x0, y0, x1, y1, geom: ImageGeometry, tolerance=0.5):
    """Why a box cannot be used (outside the image, empty), or None."""
    if not all(map(math.isfinite, (x0, y0, x1, y1))):
        return "its coordinates are not numbers"
    if x1 <= x0 or y1 <= y0:
        return "it is empty (x_max ≤ x_min or y_max ≤ y_min)"
    if x0 < -tolerance or y0 < -tolerance or x1 > geom.width + tolerance or y1 > geom.height + tolerance:
        return f"it lies outside the {geom.width}×{geom.height} image"
    return None


def cut_at_top_or_bottom(y0, y1, geom: ImageGeometry, margin=EDGE_MARGIN_PX):
    """The box touches the top or bottom edge: its height is not the object's."""
    return y0 <= margin or y1 >= geom.height - margin


def edge_cut(x0, y0, x1, y1, geom: ImageGeometry, margin=EDGE_MARGIN_PX):
    """The box touches an image edge, so the object may extend beyond it (its centre is
    then biased). A panorama's left and right edges are one seam: only top and bottom."""
    vertical = cut_at_top_or_bottom(y0, y1, geom, margin)
    if not geom.is_view:
        return vertical
    return vertical or x0 <= margin or x1 >= geom.width - margin


def box_bearing(cx, geom: ImageGeometry):
    """Compass bearing of the vertical line through box-centre column cx."""
    if geom.is_view:
        offset = math.degrees(math.atan((cx - geom.width / 2.0) / geom.focal_px))
        return (geom.heading_deg + geom.yaw_deg + offset) % 360.0
    return float(column_to_bearing(cx - 0.5, geom.width, geom.heading_deg))  # column x is centred at x + 0.5


def tan_pitch(x, y, geom: ImageGeometry):
    """tan of the pitch (up positive) of the ray through continuous pixel (x, y)."""
    if geom.is_view:
        r = math.hypot(geom.focal_px, x - geom.width / 2.0)
        return -(y - geom.height / 2.0) / r
    return math.tan((0.5 - y / geom.height) * math.pi)


def depth_from_height(x0, y0, x1, y1, geom: ImageGeometry, real_height_m):
    """Horizontal distance of an upright object of `real_height_m` seen between rows y0 and
    y1 at box-centre column (x0 + x1)/2."""
    cx = (x0 + x1) / 2.0
    span = tan_pitch(cx, y0, geom) - tan_pitch(cx, y1, geom)
    return real_height_m / span if span > 0 else None


def horizontal_from_range(range_m, cx, cy, geom: ImageGeometry):
    """A depth map's distance along the ray through (cx, cy) → horizontal distance."""
    t = tan_pitch(cx, cy, geom)
    return range_m / math.sqrt(1.0 + t * t)


def to_detection(box: Box, geom: ImageGeometry, class_map, class_heights, index, depth_map=None):
    """One box → a Detection, or (None, reason) when it cannot be used."""
    x0, y0, x1, y1 = box_in_pixels(box, geom)
    problem = box_problem(x0, y0, x1, y1, geom)
    if problem:
        return None, problem
    x0, x1 = max(0.0, x0), min(float(geom.width), x1)
    y0, y1 = max(0.0, y0), min(float(geom.height), y1)
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    bearing = box_bearing(cx, geom)
    column = float(bearing_to_column(bearing, geom.pano_width, geom.heading_deg))
    cut = edge_cut(x0, y0, x1, y1, geom)
    cls = asset_class(box.label, class_map)
    depth, source = None, None
    if box.depth is not None and math.isfinite(box.depth) and box.depth > 0:
        depth, source = float(box.depth), "file"
    elif depth_map is not None:
        value = depth_map(x0, y0, x1, y1)
        if value is not None and math.isfinite(value) and value > 0:
            depth, source = horizontal_from_range(value, cx, cy, geom), "raster"
    if depth is None and cls in class_heights and not cut_at_top_or_bottom(y0, y1, geom):
        depth = depth_from_height(x0, y0, x1, y1, geom, class_heights[cls])
        source = "box_height" if depth is not None else None
    offset = abs(cx - geom.width / 2.0) / (geom.width / 2.0)
    return Detection(geom.pano_id, box.image, geom.view_index, column, bearing, cls, box.label, box.score,
                     depth, source, (x0, y0, x1, y1), cut, offset, 1, [index]), None


def merge_duplicates(dets: List[Detection], max_angle_deg=1.5):
    """One detection per object per panorama: boxes of one class in two different views of
    the same panorama whose bearings differ by at most `max_angle_deg` are the same object
    seen through the 45° overlap. The box nearer its view's centre (not cut by an edge, if
    one is) is kept; the score is the best of them."""
    groups = {}
    for k, d in enumerate(dets):
        groups.setdefault((d.pano_id, d.asset_class), []).append(k)
    keep = []
    for idx in groups.values():
        idx.sort(key=lambda k: (dets[k].edge_cut, dets[k].centre_offset))
        views_of = {}  # kept detection → the views merged into it
        for k in idx:
            d = dets[k]
            target = None
            if d.view is not None:
                for j, seen in views_of.items():
                    diff = abs(float(heading_difference(d.bearing, dets[j].bearing)))
                    if d.view not in seen and diff <= max_angle_deg:
                        target = dets[j]
                        seen.add(d.view)
                        break
            if target is None:
                views_of[k] = {d.view}
                continue
            target.merged += 1
            target.source_index += d.source_index
            if d.score is not None:
                target.score = d.score if target.score is None else max(target.score, d.score)
            if target.depth is None and d.depth is not None:
                target.depth, target.depth_source = d.depth, d.depth_source
        keep += views_of
    return [dets[k] for k in sorted(keep)]


def import_boxes(boxes, geometries: Dict[str, ImageGeometry], class_map=None, class_heights=None,
                 min_score=0.0, merge_angle_deg=1.5, depth_maps=None):
    """Boxes → detections. Returns (detections, skipped) where skipped lists
    (box index, image, reason) of the boxes not used."""
    class_map = DEFAULT_CLASS_MAP if class_map is None else class_map
    class_heights = DEFAULT_CLASS_HEIGHTS if class_heights is None else class_heights
    dets, skipped = [], []
    for k, box in enumerate(boxes):
        geom = geometries.get(box.image)
        if geom is None:
            skipped.append((k, box.image, "no image of that name in the images layer"))
            continue
        if box.score is not None and box.score < min_score:
            skipped.append((k, box.image, "score below the minimum"))
            continue
        depth_map = depth_maps(box.image) if depth_maps is not None else None
        det, reason = to_detection(box, geom, class_map, class_heights, k, depth_map)
        if det is None:
            skipped.append((k, box.image, reason))
        else:
            dets.append(det)
    return merge_duplicates(dets, merge_angle_deg), skipped


def box_depth_median(depth, x0, y0, x1, y1):
    """The median of a depth image (H, W) over the middle half of a box (the box's corners
    see the background)."""
    h, w = depth.shape
    mx, my = (x1 - x0) / 4.0, (y1 - y0) / 4.0
    c0, c1 = int(max(0, math.floor(x0 + mx))), int(min(w, math.ceil(x1 - mx)))
    r0, r1 = int(max(0, math.floor(y0 + my))), int(min(h, math.ceil(y1 - my)))
    patch = depth[r0:max(r1, r0 + 1), c0:max(c1, c0 + 1)]
    patch = patch[np.isfinite(patch) & (patch > 0)]
    return float(np.median(patch)) if patch.size else None
