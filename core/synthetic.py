"""Simulated detections from known objects and cameras, for tests, the demo and benchmarks.

A realistic stand-in for a detector + depth network: each camera sees the objects within
range (no occlusion), misses some, reports a few false ones, with noise on the bearing,
the depth (relative, and an overall scale like a depth network's) and on the camera's GPS
position (one error per camera, as all its detections share its metadata).

What real surveys add, as knobs (all off by default): `false_rate`, a share of all detections
that are false; `gps_correlation_m`, GPS errors correlated along the drive (a smooth random
field of that correlation length per drive: neighbouring cameras of one drive are off alike,
as a GNSS receiver's error drifts slowly; drives are independent); `twin_rate`, the share of
objects that are two heads `twin_offset_m` (0.3 m) apart on one pole: both heads are seen and
detected, and both count as the one object (the ground truth has one asset per pole);
`heading_sd_deg`, an error of each panorama's heading (its metadata's compass), which turns
all of that camera's bearings alike, on top of each detection's own bearing noise.
"""
from dataclasses import dataclass

import numpy as np

from .geodesy import LocalFrame


@dataclass
class SimulationOptions:
    max_range_m: float = 25.0
    min_range_m: float = 2.0
    bearing_sd_deg: float = 1.0
    depth_sd_fraction: float = 0.15  # relative noise of the depth estimate
    depth_scale: float = 1.0  # reported depth = true depth × scale (× noise)
    gps_sd_m: float = 0.0  # noise of the reported camera position, per axis
    miss_rate: float = 0.1
    false_per_camera: float = 0.05  # mean number of false detections per camera
    seed: int = 0
    false_rate: float = 0.0  # share of all detections that are false, on top of false_per_camera
    gps_correlation_m: float = 0.0  # 0: independent per camera; else correlation length along a drive
    twin_rate: float = 0.0  # share of objects with a second head beside the first (one asset)
    twin_offset_m: float = 0.3
    heading_sd_deg: float = 0.0  # per camera: one heading error shared by all its detections

    def validate(self):
        if not 0 <= self.min_range_m < self.max_range_m:
            raise ValueError("the range must satisfy 0 ≤ minimum < maximum")
        if not 0 <= self.miss_rate <= 1:
            raise ValueError("the miss rate must lie in [0, 1]")
        if not 0 <= self.false_rate < 1:
            raise ValueError("the false rate must lie in [0, 1)")
        if not 0 <= self.twin_rate <= 1:
            raise ValueError("the twin rate must lie in [0, 1]")
        for name in ("bearing_sd_deg", "depth_sd_fraction", "gps_sd_m", "false_per_camera", "gps_correlation_m",
                     "twin_offset_m", "heading_sd_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must not be negative")
        if not self.depth_scale > 0:
            raise ValueError("the depth scale must be positive")


@dataclass
class SimulatedDetections:
    camera: np.ndarray  # index into the cameras given
    lon: np.ndarray  # reported (noisy) camera position
    lat: np.ndarray
    bearing: np.ndarray  # compass degrees in [0, 360)
    depth: np.ndarray  # in the depth network's scale
    object: np.ndarray  # index of the true object, −1 for a false detection
    true_distance_m: np.ndarray
    drive: np.ndarray = None  # the drive of each detection's camera (camera_drive; 0 without)

    def __len__(self):
        return len(self.camera)


def correlated_gps_error(x, y, sd, length, drive, rng, n_waves=64):
    """GPS errors (ex, ey) at camera positions (x, y): per drive, a stationary Gaussian random
    field of marginal σ `sd` per axis and squared-exponential correlation of length `length`
    (random Fourier features); different drives are independent."""
    ex, ey = np.zeros(len(x)), np.zeros(len(x))
    for d in np.unique(drive):
        sel = drive == d
        for out in (ex, ey):
            omega = rng.normal(0.0, 1.0 / length, (n_waves, 2))
            phase = rng.uniform(0.0, 2 * np.pi, n_waves)
            out[sel] = sd * np.sqrt(2.0 / n_waves) * np.cos(
                np.column_stack([x[sel], y[sel]]) @ omega.T + phase).sum(axis=1)
    return ex, ey


def simulate_detections(camera_lon, camera_lat, object_lon, object_lat,
                        options: SimulationOptions = None, camera_drive=None) -> SimulatedDetections:
    """`camera_drive` (optional): the drive of each camera, for correlated GPS errors (one
    drive for all when omitted)."""
    options = options or SimulationOptions()
    options.validate()
    rng = np.random.default_rng(options.seed)
    camera_lon, camera_lat = np.asarray(camera_lon, float), np.asarray(camera_lat, float)
    object_lon, object_lat = np.asarray(object_lon, float), np.asarray(object_lat, float)
    if camera_lon.size == 0:
        raise ValueError("there are no cameras")
    frame = LocalFrame.around(np.concatenate([camera_lon, object_lon]), np.concatenate([camera_lat, object_lat]))
    cx, cy = frame.to_local(camera_lon, camera_lat)
    ox, oy = frame.to_local(object_lon, object_lat)
    n_cam = len(cx)
    parent = np.arange(len(ox))
    if options.twin_rate > 0 and len(ox):
        twins = np.flatnonzero(rng.random(len(ox)) < options.twin_rate)
        ang = rng.uniform(0, 2 * np.pi, len(twins))
        ox = np.concatenate([ox, ox[twins] + options.twin_offset_m * np.sin(ang)])
        oy = np.concatenate([oy, oy[twins] + options.twin_offset_m * np.cos(ang)])
        parent = np.concatenate([parent, twins])

    from scipy.spatial import cKDTree
    if len(ox):
        near = cKDTree(np.column_stack([ox, oy])).query_ball_point(np.column_stack([cx, cy]), options.max_range_m)
    else:
        near = [[] for _ in range(n_cam)]
    cam = np.repeat(np.arange(n_cam), [len(n) for n in near])
    obj = np.fromiter((j for n in near for j in sorted(n)), np.int64, count=len(cam))
    dist = np.hypot(ox[obj] - cx[cam], oy[obj] - cy[cam])
    seen = (dist >= options.min_range_m) & (rng.random(len(cam)) >= options.miss_rate)
    cam, obj, dist = cam[seen], obj[seen], dist[seen]
    true_dx, true_dy = ox[obj] - cx[cam], oy[obj] - cy[cam]

    # false detections: random direction and distance within range
    rate = options.false_per_camera
    if options.false_rate > 0:
        rate = rate + options.false_rate / (1.0 - options.false_rate) * np.bincount(cam, minlength=n_cam)
    n_false = rng.poisson(rate, n_cam)
    f_cam = np.repeat(np.arange(n_cam), n_false)
    f_dist = rng.uniform(options.min_range_m, options.max_range_m, len(f_cam))
    f_ang = rng.uniform(0, 2 * np.pi, len(f_cam))
    cam = np.concatenate([cam, f_cam])
    obj = np.concatenate([obj, np.full(len(f_cam), -1)])
    dist = np.concatenate([dist, f_dist])
    dxs = np.concatenate([true_dx, f_dist * np.sin(f_ang)])
    dys = np.concatenate([true_dy, f_dist * np.cos(f_ang)])

    order = np.lexsort((obj, cam))
    cam, obj, dist, dxs, dys = cam[order], obj[order], dist[order], dxs[order], dys[order]

    # bearing seen from the true camera, measured from true north there
    true_lon, true_lat = camera_lon[cam], camera_lat[cam]
    grid = np.degrees(np.arctan2(dxs, dys))
    bearing = grid + np.degrees(frame.north_angle(true_lon, true_lat))
    bearing = np.mod(bearing + rng.normal(0, options.bearing_sd_deg, len(cam)), 360.0)
    depth = dist * options.depth_scale * np.exp(rng.normal(0, options.depth_sd_fraction, len(cam)))

    drive = np.zeros(n_cam, np.int64) if camera_drive is None else np.asarray(camera_drive)
    # GPS error of each camera, shared by its detections
    if options.gps_correlation_m > 0 and options.gps_sd_m > 0:
        ex, ey = correlated_gps_error(cx, cy, options.gps_sd_m, options.gps_correlation_m, drive, rng)
        gx, gy = cx + ex, cy + ey
    else:
        gx = cx + rng.normal(0, options.gps_sd_m, n_cam)
        gy = cy + rng.normal(0, options.gps_sd_m, n_cam)
    if options.heading_sd_deg > 0:  # drawn last: the other draws stay those of the same seed without it
        bearing = np.mod(bearing + rng.normal(0, options.heading_sd_deg, n_cam)[cam], 360.0)
    rep_lon, rep_lat = frame.to_lonlat(gx, gy)
    return SimulatedDetections(
        camera=cam, lon=rep_lon[cam], lat=rep_lat[cam], bearing=bearing, depth=depth,
        object=np.where(obj >= 0, parent[np.maximum(obj, 0)], -1), true_distance_m=dist, drive=drive[cam],
    )
