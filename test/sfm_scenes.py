"""Synthetic street-view surveys for the SfM tests: the default street of core.render,
panoramas every few metres along it (core.survey)."""
from street_asset_geotagger.core import render, survey
from street_asset_geotagger.core.geodesy import LocalFrame

FRAME = LocalFrame(lon0=-6.2603, lat0=53.3478)


def render_survey(folder, n=10, spacing_m=5.0, width=1024, gps_sd=2.0, heading_sd=5.0, seed=1,
                  length_m=None):
    """Panoramas every `spacing_m` along a street, with GPS and heading noise in their metadata."""
    scene = render.default_scene(seed=0, length_m=length_m or spacing_m * (n + 1))
    pos, grid_heading = render.street_cameras(scene, spacing_m=spacing_m, height_m=2.5)
    return survey.render_survey(folder, scene, FRAME, pos[:n, :2], grid_heading[:n], width=width,
                                gps_sd=gps_sd, heading_sd=heading_sd, seed=seed)
