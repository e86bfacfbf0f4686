"""Equirectangular panoramas and the rectilinear (pinhole) views cut out of them.

Conventions (fixed: other code relies on them)

- Bearings and headings are compass degrees clockwise from true north. A panorama's heading
  is the bearing of its centre column. Column x (a pixel index; its centre at x + 0.5) of a
  W-wide panorama looks at bearing heading + ((x + 0.5)/W − 0.5)·360, row y of an H-high one at
  pitch (0.5 − (y + 0.5)/H)·180 (up positive). Equirectangular input has W = 2·H.
- The panorama frame is the camera frame (COLMAP/OpenCV: x right, y down, z forward) of a
  virtual camera looking level at the centre column: a direction at yaw ψ (right of the centre
  positive) and pitch p is (cos p·sin ψ, −sin p, cos p·cos ψ).
- View i of n looks at yaw_i = i·360/n degrees (view 0 along the heading), pitch 0, with
  cam_from_pano = R_y(−yaw_i), R_y(θ) = [[cos θ, 0, sin θ], [0, 1, 0], [−sin θ, 0, cos θ]] (as
  pycolmap.panorama.get_virtual_rotations with pitch 0). Pinhole, no distortion, principal
  point at the image centre, focal f = (w/2)/tan(fov/2) px (fov is horizontal); view pixel
  (u, v) (OpenCV: integers are pixel centres) has the ray ((u + 0.5 − w/2)/f, (v + 0.5 − h/2)/f, 1)
  in the camera frame, i.e. COLMAP's convention with the top-left pixel centre at (0.5, 0.5).

numpy only at import; OpenCV is imported through dependencies.require where it is needed.
"""
import math
from dataclasses import dataclass

import numpy as np

from ..dependencies import require


def _wrap_unit(t):
    """t modulo 1 in [0, 1) (np.mod may give 1.0 for tiny negative values)."""
    t = np.mod(t, 1.0)
    return np.where(t >= 1.0, 0.0, t)


def check_pano_size(width, height):
    """Raise ValueError unless (width, height) is the size of an equirectangular panorama."""
    if int(width) != width or int(height) != height or width < 2 or height < 1:
        raise ValueError(f"Panorama size {width}×{height} is not a positive whole number of pixels.")
    if width != 2 * height:
        raise ValueError(
            f"An equirectangular panorama is twice as wide as it is high; this image is "
            f"{int(width)}×{int(height)} (width/height = {width / height:.3f}, not 2): "
            f"probably a perspective photo, not a 360° panorama.")


def column_to_bearing(column, width, heading_deg):
    """Compass bearing (degrees in [0, 360)) of panorama column(s) `column` (pixel index, may be
    fractional) of a `width`-wide panorama whose centre column looks at `heading_deg`."""
    column = np.asarray(column, float)
    bearing = np.mod(np.asarray(heading_deg, float) + ((column + 0.5) / width - 0.5) * 360.0, 360.0)
    return np.where(bearing >= 360.0, 0.0, bearing)


def bearing_to_column(bearing_deg, width, heading_deg):
    """The (fractional) column in [−0.5, width − 0.5) looking at compass bearing `bearing_deg`:
    the inverse of column_to_bearing."""
    rel = (np.asarray(bearing_deg, float) - np.asarray(heading_deg, float)) / 360.0
    return _wrap_unit(rel + 0.5) * width - 0.5


def pano_directions(x, y, width, height):
    """Unit direction vectors (N, 3) in the panorama frame of the pixel positions (x, y)
    (OpenCV convention: integers are pixel centres; broadcast, then flattened)."""
    check_pano_size(width, height)
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    yaw = ((x.ravel() + 0.5) / width - 0.5) * (2.0 * math.pi)
    pitch = (0.5 - (y.ravel() + 0.5) / height) * math.pi
    cp = np.cos(pitch)
    return np.column_stack([cp * np.sin(yaw), -np.sin(pitch), cp * np.cos(yaw)])


def direction_to_pano_pixel(dirs, width, height):
    """Pixel positions (x, y) (float arrays, OpenCV convention) of directions `dirs` (..., 3)
    in the panorama frame (need not be unit vectors); x in [−0.5, width − 0.5)."""
    check_pano_size(width, height)
    dirs = np.asarray(dirs, float)
    if dirs.shape[-1:] != (3,):
        raise ValueError(f"Directions must have 3 components (shape (..., 3)), not shape {dirs.shape}.")
    dx, dy, dz = dirs[..., 0], dirs[..., 1], dirs[..., 2]
    yaw = np.arctan2(dx, dz)
    pitch = np.arctan2(-dy, np.hypot(dx, dz))
    x = _wrap_unit(yaw / (2.0 * math.pi) + 0.5) * width - 0.5
    y = (0.5 - pitch / math.pi) * height - 0.5
    return x, y


def rotation_y(theta_rad):
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class View:
    """A rectilinear view cut out of a panorama: index, yaw (degrees right of the heading),
    horizontal field of view (degrees) and size in pixels."""

    index: int
    yaw_deg: float
    fov_deg: float
    width: int
    height: int

    def __post_init__(self):
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"The field of view must be between 0° and 180° (exclusive), not {self.fov_deg}°.")
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"The view {name} must be a positive whole number of pixels, not {value}.")

    @property
    def focal_px(self):
        """Focal length in pixels, f = (w/2)/tan(fov/2)."""
        return (self.width / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def cam_from_pano(self):
        """3×3 rotation from the panorama frame to this view's camera frame: R_y(−yaw)."""
        return rotation_y(-math.radians(self.yaw_deg))

    def rays(self, u, v):
        """Camera-frame rays (N, 3) (not normalised, z = 1) through view pixels (u, v)."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        f = self.focal_px
        return np.column_stack([(u.ravel() + 0.5 - self.width / 2.0) / f,
                                (v.ravel() + 0.5 - self.height / 2.0) / f,
                                np.ones(u.size)])

    def bearing_of_column(self, u, heading_deg):
        """Compass bearing (degrees in [0, 360)) of the ray through view column(s) u at the
        horizon, for a panorama whose heading is `heading_deg`."""
        offset = np.degrees(np.arctan((np.asarray(u, float) + 0.5 - self.width / 2.0) / self.focal_px))
        bearing = np.mod(np.asarray(heading_deg, float) + self.yaw_deg + offset, 360.0)
        return np.where(bearing >= 360.0, 0.0, bearing)


def views(n=8, fov_deg=90.0, width=None, height=None, pano_width=None):
    """n views evenly spaced in yaw (view i at i·360/n degrees), level, each `fov_deg` wide.

    width defaults to pano_width·fov/360 rounded to an even number of pixels (about the
    panorama's resolution at the view's centre), height to width.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"The number of views must be a whole number ≥ 1, not {n}.")
    if width is None:
        if pano_width is None:
            raise ValueError("Give the view width or the panorama width it is derived from.")
        if pano_width <= 0:
            raise ValueError(f"The panorama width must be positive, not {pano_width}.")
        width = max(2, 2 * int(round(pano_width * fov_deg / 720.0)))
    height = width if height is None else height
    return [View(i, i * 360.0 / n, float(fov_deg), int(width), int(height)) for i in range(int(n))]


def pano_width_of_view(view_width, fov_deg):
    """The width of the panorama a view `view_width` pixels wide with field of view `fov_deg`
    was cut from (views' default width, inverted, to the pixel): for views without pano_width."""
    return np.round(np.asarray(view_width, float) * 360.0 / np.asarray(fov_deg, float))


def remap_table(view, pano_width, pano_height):
    """(map_x, map_y): float32 arrays of shape (view.height, view.width) giving, for each view
    pixel, the panorama pixel it samples, for
    cv2.remap(pano, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).

    map_x lies in [−0.5, W − 0.5) (BORDER_WRAP joins the seam); map_y is clamped to
    [0, H − 1] so that the wrap never mixes the top and bottom rows near the poles.
    """
    check_pano_size(pano_width, pano_height)
    u, v = np.meshgrid(np.arange(view.width, dtype=float), np.arange(view.height, dtype=float))
    # pano = cam_from_panoᵀ · cam; for row vectors: pano_row = cam_row · cam_from_pano
    dirs = view.rays(u, v) @ view.cam_from_pano
    x, y = direction_to_pano_pixel(dirs, pano_width, pano_height)
    y = np.clip(y, 0.0, pano_height - 1.0)
    shape = (view.height, view.width)
    return x.reshape(shape).astype(np.float32), y.reshape(shape).astype(np.float32)


class RemapTables:
    """Remap tables cached per (view, panorama size): all panoramas of one size share them."""

    def __init__(self):
        self._tables = {}

    def get(self, view, pano_width, pano_height):
        key = (view, int(pano_width), int(pano_height))
        tables = self._tables.get(key)
        if tables is None:
            tables = remap_table(view, pano_width, pano_height)
            self._tables[key] = tables
        return tables

    def __len__(self):
        return len(self._tables)

    def clear(self):
        self._tables.clear()


def split_panorama(image, views, tables=None):
    """The rectilinear views (list of uint8 arrays, the image's channels) of an equirectangular
    panorama `image` (uint8, H×W or H×W×C with W = 2·H). `tables` (a RemapTables) lets many
    panoramas share the remap tables."""
    if not isinstance(image, np.ndarray) or image.ndim not in (2, 3) or image.size == 0:
        raise ValueError("The panorama must be a non-empty H×W or H×W×C image array.")
    if image.dtype != np.uint8:
        raise ValueError(f"The panorama must be an 8-bit image (uint8), not {image.dtype}.")
    if image.ndim == 3 and image.shape[2] not in (1, 3, 4):
        raise ValueError(f"The panorama must have 1, 3 or 4 channels, not {image.shape[2]}.")
    views = list(views)
    if not views:
        raise ValueError("No views to cut out: give at least one.")
    height, width = image.shape[:2]
    check_pano_size(width, height)
    cv2 = require("cv2")
    tables = RemapTables() if tables is None else tables
    out = []
    for view in views:
        map_x, map_y = tables.get(view, width, height)
        result = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        if image.ndim == 3 and result.ndim == 2:  # OpenCV drops a single channel axis
            result = result[:, :, None]
        out.append(result)
    return out
