"""Detections → rays in the local metric frame (method step 3)."""
from dataclasses import dataclass

import numpy as np

from .geodesy import LocalFrame
from .progress import report


@dataclass
class Rays:
    """One ray per detection: origin and unit direction in metres, depth (NaN = unknown).

    ``camera`` is a dense camera index: rays of the same camera never intersect each other.
    """

    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    depth: np.ndarray
    camera: np.ndarray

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

    def take(self, index):
        """The rays at `index` (in its order) with their cameras numbered among them (in the same
        order as here), and each such camera's number here."""
        camera_id, camera = np.unique(self.camera[index], return_inverse=True)
        return Rays(self.x[index], self.y[index], self.dx[index], self.dy[index], self.depth[index],
                    camera.astype(np.int64)), camera_id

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


def rays_from_detections(frame: LocalFrame, lon, lat, bearing_deg, depth_m, camera, progress=None):
    """Rays from camera positions (degrees), compass bearings and depths in metres.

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
    return Rays(x=x, y=y, dx=dx, dy=dy, depth=depth, camera=np.asarray(camera, np.int64))
