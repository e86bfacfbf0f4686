"""Synthetic street-view surveys for the SfM tests: the default street of testing.render,
panoramas every few metres along it (testing.survey)."""
from street_asset_geotagger.testing import render, survey
from street_asset_geotagger.core.geodesy import LocalFrame

FRAME = LocalFrame(lon0=-6.2603, lat0=53.3478)


def render_survey(folder, n=10, spacing_m=5.0, width=1024, gps_sd=2.0, heading_sd=5.0, seed=1,
                  length_m=None):
    """Panoramas every `spacing_m` along a street, with GPS and heading noise in their metadata."""
    scene = render.default_scene(seed=0, length_m=length_m or spacing_m * (n + 1))
    pos, grid_heading = render.street_cameras(scene, spacing_m=spacing_m, height_m=2.5)
    return survey.render_survey(folder, scene, FRAME, pos[:n, :2], grid_heading[:n], width=width,
                                gps_sd=gps_sd, heading_sd=heading_sd, seed=seed)


def similarity_lsq(src, dst):
    """`src` placed by its best similarity onto `dst`, computed here independently of core.sfm
    (numerical least squares over scale, angle and shift instead of Umeyama's SVD)."""
    import numpy as np
    from scipy.optimize import least_squares

    src, dst = np.asarray(src, float), np.asarray(dst, float)

    def placed(p):
        c, s = np.cos(p[1]), np.sin(p[1])
        return np.exp(p[0]) * src @ np.array([[c, s], [-s, c]]) + p[2:]

    start = np.r_[0.0, 0.0, (dst - src).mean(axis=0)]
    return placed(least_squares(lambda p: (placed(p) - dst).ravel(), start, xtol=1e-12, ftol=1e-12).x)


def rms_distance(a, b):
    import numpy as np

    return float(np.sqrt(np.mean(np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=1))))


def registration_floor_lsq(true_xy, gps_xy):
    """The accuracy floor of any registration to noisy GPS: how far the true layout, placed by
    its best similarity onto the GPS positions, lands from where it really is."""
    return rms_distance(similarity_lsq(true_xy, gps_xy), true_xy)


def shape_error_lsq(xy, truth_xy):
    """What is left of the difference between two layouts once the best similarity is removed."""
    return rms_distance(similarity_lsq(xy, truth_xy), truth_xy)
