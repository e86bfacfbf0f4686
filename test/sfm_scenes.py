"""Synthetic street-view surveys for the SfM tests: rendered panoramas with known poses and
noisy metadata written like a real camera's (EXIF GPS, XMP GPano heading)."""
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from street_asset_geotagger.core import render
from street_asset_geotagger.core.geodesy import LocalFrame
from street_asset_geotagger.core.metadata import write_image_with_metadata

FRAME = LocalFrame(lon0=-6.2603, lat0=53.3478)


@dataclass
class Survey:
    folder: Path
    true_xy: np.ndarray
    true_heading: np.ndarray  # compass degrees
    gps_xy: np.ndarray
    gps_heading: np.ndarray
    images: list


def render_survey(folder, n=10, spacing_m=5.0, width=1024, gps_sd=2.0, heading_sd=5.0, seed=1,
                  length_m=None):
    """Panoramas every `spacing_m` along a street, with GPS and heading noise in their metadata."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scene = render.default_scene(seed=0, length_m=length_m or spacing_m * (n + 1))
    pos, grid_heading = render.street_cameras(scene, spacing_m=spacing_m, height_m=2.5)
    pos, grid_heading = pos[:n], grid_heading[:n]
    rng = np.random.default_rng(seed)
    gps = pos[:, :2] + rng.normal(0, gps_sd, (len(pos), 2))
    lon, lat = FRAME.to_lonlat(pos[:, 0], pos[:, 1])
    true_heading = (grid_heading + np.degrees(FRAME.north_angle(lon, lat))) % 360
    noisy_heading = (true_heading + rng.normal(0, heading_sd, len(pos))) % 360
    glon, glat = FRAME.to_lonlat(gps[:, 0], gps[:, 1])
    images = []
    for i in range(len(pos)):
        path = folder / f"pano_{i:03d}.jpg"
        if not path.exists():
            img = render.render_panorama(scene, pos[i], grid_heading[i], width=width)
            write_image_with_metadata(path, img, float(glon[i]), float(glat[i]), altitude=2.5,
                                      heading=float(noisy_heading[i]),
                                      captured_at=f"2024-05-01T10:{i // 60:02d}:{i % 60:02d}")
        images.append(str(path))
    return Survey(folder, pos[:, :2], true_heading, gps, noisy_heading, images)
