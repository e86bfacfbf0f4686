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


def registration_floor_lsq(true_xy, gps_xy):
    """The accuracy floor of any registration to noisy GPS, computed here independently of
    core.sfm (numerical least squares over scale, angle and shift instead of Umeyama's SVD):
    the RMS distance between the true layout and its best similarity onto the GPS positions."""
    import numpy as np
    from scipy.optimize import least_squares

    true_xy, gps_xy = np.asarray(true_xy, float), np.asarray(gps_xy, float)

    def placed(p):
        c, s = np.cos(p[1]), np.sin(p[1])
        return np.exp(p[0]) * true_xy @ np.array([[c, s], [-s, c]]) + p[2:]

    start = np.r_[0.0, 0.0, (gps_xy - true_xy).mean(axis=0)]
    fit = least_squares(lambda p: (placed(p) - gps_xy).ravel(), start, xtol=1e-12, ftol=1e-12)
    return float(np.sqrt(np.mean(np.sum((placed(fit.x) - true_xy) ** 2, axis=1))))
