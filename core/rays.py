"""Detections → rays in the local metric frame (method step 3)."""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .geodesy import LocalFrame
from .progress import report


@dataclass
class Rays:
    """One ray per detection: origin and unit direction in metres, depth (NaN = unknown).

    ``camera`` is a dense camera index: rays of the same camera never intersect each other.
    ``drive`` (optional) numbers the drive (capture sequence) of each ray's camera: GPS errors
    correlate along one drive, never between two (None: all cameras one drive).
    """

    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    depth: np.ndarray
    camera: np.ndarray
    drive: Optional[np.ndarray] = None

    def __len__(self):
        return len(self.x)

    @property
    def n_cameras(self):
        return int(self.camera.max()) + 1 if len(self.camera) else 0

    def camera_positions(self):
        """(x, y) of each camera: the origin of its first ray."""
        first = np.full(self.n_cameras, -1, dtype=np.int64)
        idx = np.arange(len(self.camera))[::-1]
        first[self.camera[idx]] = idx
        return self.x[first], self.y[first]

    def camera_drive(self):
        """The drive of each camera (that of its first ray), or None without drives."""
        if self.drive is None:
            return None
        out = np.zeros(self.n_cameras, np.int64)
        out[self.camera[::-1]] = self.drive[::-1]
        return out

    def moved(self, x, y, dx=None, dy=None, depth=None):
        """The same rays (cameras, drives) from new origins, and new directions or depths where given."""
        return Rays(x, y, self.dx if dx is None else dx, self.dy if dy is None else dy,
                    self.depth if depth is None else depth, self.camera, self.drive)

    def take(self, index):
        """The rays at `index` (in its order) with their cameras numbered among them (in the same
        order as here), and each such camera's number here."""
        camera_id, camera = np.unique(self.camera[index], return_inverse=True)
        return Rays(self.x[index], self.y[index], self.dx[index], self.dy[index], self.depth[index],
                    camera.astype(np.int64), None if self.drive is None else self.drive[index]), camera_id

    def point_at(self, ray, distance):
        return self.x[ray] + distance * self.dx[ray], self.y[ray] + distance * self.dy[ray]


def camera_index(keys):
    """Dense 0-based camera index from any per-detection key (ids, or coordinate tuples)."""
    keys = np.asarray(keys)
    if keys.ndim == 2:
        keys = np.ascontiguousarray(keys).view([("", keys.dtype)] * keys.shape[1]).ravel()
    _, inverse = np.unique(keys, return_inverse=True)
    return inverse.astype(np.int64)


def normalise_bearing(bearing_deg):
    return np.mod(np.asarray(bearing_deg, float), 360.0)


#: Detections projected between two cancel checks (a second or so each at 100k on 2 cores).
_PROJECT_CHUNK = 20000


def rays_from_detections(frame: LocalFrame, lon, lat, bearing_deg, depth_m, camera, progress=None, drive=None):
    """Rays from camera positions (degrees), compass bearings and depths in metres; `drive`
    (optional): any per-detection key of the drive (capture sequence) of its camera.

    Depths that are NaN, infinite or ≤ 0 mean "unknown" and drop the ray's depth term.
    `progress` (optional) is told 0 between chunks: a cancel point (progress.Cancelled).
    """
    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    bearing = normalise_bearing(np.broadcast_to(np.asarray(bearing_deg, float), lon.shape))
    x, y, dx, dy = (np.empty(len(lon)) for _ in range(4))
    for s in range(0, len(lon), _PROJECT_CHUNK):
        report(progress, 0.0)
        part = slice(s, s + _PROJECT_CHUNK)
        x[part], y[part] = frame.to_local(lon[part], lat[part])
        dx[part], dy[part] = frame.bearing_to_direction(bearing[part], lon[part], lat[part])
    depth = np.asarray(depth_m, float).copy()
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return Rays(x=x, y=y, dx=dx, dy=dy, depth=depth, camera=np.asarray(camera, np.int64),
                drive=None if drive is None else camera_index(drive))
