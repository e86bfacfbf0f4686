"""Synthetic street-view surveys: panoramas rendered at known poses and saved with noisy
metadata the way a real camera writes it (EXIF GPS, XMP GPano heading), and what a perfect
detector with a noisy depth estimate would report in them.

The truth (positions, headings) stays with the survey, so the tests and the demo can measure
what the camera correction and the geotagging recover. Positions are in a LocalFrame (metres,
x east, y north); headings are compass degrees (clockwise from true north).
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.panorama import bearing_to_column, remap_table
from . import render
from .metadata_writer import write_image_with_metadata


@dataclass
class Survey:
    folder: Path
    pano_ids: list
    true_xy: np.ndarray  # (N, 2) local metres
    true_heading: np.ndarray  # (N,) compass degrees
    gps_xy: np.ndarray  # what the metadata says
    gps_heading: np.ndarray
    images: list
    width: int


def render_survey(folder, scene, frame, positions_xy, grid_headings, width=1024, gps_sd=2.0,
                  heading_sd=5.0, seed=1, height_m=2.5, names=None):
    """Render a panorama at each position (heading given in the frame's grid, degrees from
    the frame's y axis) and save it with GPS and heading noise in its metadata. Existing
    files are kept (renders are deterministic), so a second run only re-reads the truth."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pos = np.asarray(positions_xy, float).reshape(-1, 2)
    grid_headings = np.asarray(grid_headings, float).reshape(-1)
    names = list(names) if names is not None else [f"pano_{i:03d}" for i in range(len(pos))]
    rng = np.random.default_rng(seed)
    gps = pos + rng.normal(0, gps_sd, pos.shape)
    lon, lat = frame.to_lonlat(pos[:, 0], pos[:, 1])
    true_heading = (grid_headings + np.degrees(frame.north_angle(lon, lat))) % 360
    noisy_heading = (true_heading + rng.normal(0, heading_sd, len(pos))) % 360
    glon, glat = frame.to_lonlat(gps[:, 0], gps[:, 1])
    images = []
    for i, name in enumerate(names):
        path = folder / f"{name}.jpg"
        if not path.exists():
            img = render.render_panorama(scene, (pos[i, 0], pos[i, 1], height_m), grid_headings[i], width=width)
            write_image_with_metadata(path, img, float(glon[i]), float(glat[i]), altitude=height_m,
                                      heading=float(noisy_heading[i]),
                                      captured_at=f"2024-05-01T10:{i // 60 % 60:02d}:{i % 60:02d}")
        images.append(str(path))
    return Survey(folder, names, pos, true_heading, gps, noisy_heading, images, int(width))


def detected_columns(survey, frame, objects_xy, min_distance_m=2.0, max_distance_m=25.0, column_sd_deg=0.0,
               depth_sd_fraction=0.0, seed=0):
    """The objects a detector would find in each panorama: (pano_id, column, depth, object)
    rows, the column (float pixel of the object's centre in the equirectangular image) from
    the true pose plus `column_sd_deg` of noise, the depth the true distance times
    exp(N(0, depth_sd_fraction)). Objects nearer than `min_distance_m` or farther than
    `max_distance_m` are not reported."""
    objects_xy = np.asarray(objects_xy, float).reshape(-1, 2)
    rng = np.random.default_rng(seed)
    lon, lat = frame.to_lonlat(survey.true_xy[:, 0], survey.true_xy[:, 1])
    north = np.degrees(frame.north_angle(lon, lat))
    rows = []
    for i, ((cx, cy), heading) in enumerate(zip(survey.true_xy, survey.true_heading)):
        d = np.hypot(objects_xy[:, 0] - cx, objects_xy[:, 1] - cy)
        for j in np.flatnonzero((d > min_distance_m) & (d < max_distance_m)):
            bearing = np.degrees(np.arctan2(objects_xy[j, 0] - cx, objects_xy[j, 1] - cy)) + north[i]
            bearing += rng.normal(0, column_sd_deg) if column_sd_deg else 0.0
            depth = d[j] * (np.exp(rng.normal(0, depth_sd_fraction)) if depth_sd_fraction else 1.0)
            rows.append((survey.pano_ids[i], float(bearing_to_column(bearing % 360, survey.width, heading)),
                         float(depth), int(j)))
    return rows


def view_of(labels, view):
    """A panorama's per-pixel array (render.object_panorama's labels, or its distances) seen
    through a rectilinear view (core.panorama.View), nearest pixel: what a detector running
    on that view sees."""
    h, w = labels.shape
    mx, my = remap_table(view, w, h)
    return labels[np.clip(np.floor(my + 0.5).astype(int), 0, h - 1), np.floor(mx + 0.5).astype(int) % w]


def object_boxes(labels):
    """{object index: (x_min, y_min, x_max, y_max)} of each labelled object's pixels, in
    continuous pixel coordinates; objects split by a panorama's seam are left out."""
    out = {}
    for j in np.unique(labels[labels >= 0]):
        rows, cols = np.nonzero(labels == j)
        if cols.max() - cols.min() > labels.shape[1] / 2:
            continue
        out[int(j)] = (float(cols.min()), float(rows.min()), cols.max() + 1.0, rows.max() + 1.0)
    return out

