"""Reference values the tests and benchmarks compare the plugin's results against; the plugin
itself needs none of them."""
import numpy as np

from ..core.sfm_geometry import fit_similarity


def haversine_distance(lon1, lat1, lon2, lat2, radius=6371008.8):
    """Great-circle distance on a sphere of the mean Earth radius, in metres (an independent
    check of core.geodesy's ellipsoidal distances)."""
    lon1, lat1, lon2, lat2 = (np.radians(np.asarray(v, float)) for v in (lon1, lat1, lon2, lat2))
    a = np.sin((lat2 - lat1) / 2) ** 2 + np.cos(lat1) * np.cos(lat2) * np.sin((lon2 - lon1) / 2) ** 2
    return 2 * radius * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def registration_floor(true_xy, gps_xy):
    """RMS error of the true layout after the best similarity to the noisy GPS: the part of
    the GPS error no correction can remove (the registration absorbs it)."""
    s, r, t = fit_similarity(true_xy, gps_xy)
    fitted = (s * (r @ np.asarray(true_xy, float).T)).T + t
    return float(np.sqrt(np.mean(np.sum((fitted - np.asarray(true_xy)) ** 2, axis=1))))
