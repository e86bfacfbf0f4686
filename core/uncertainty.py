"""How well each object is placed: a 2-D covariance from the geometry of its rays and the
spread of its sites, its error ellipse and a confidence.

Every site of an object lies on a ray (the MRF's nodes do). For ray i from camera o_i with
unit direction u_i and normal n_i, the object p is off the ray by r_i = (p − o_i)·n_i, whose
variance is (t_i σ_b)² + σ_c² at range t_i = (p − o_i)·u_i (bearing noise σ_b in radians,
camera position noise σ_c per axis), and, when the ray has a depth d_i, off its depth by
a_i = t_i − d_i, of variance (σ_d d_i)² + σ_c². The information of the rays is
J = Σ n_i n_iᵀ / var(r_i) + Σ u_i u_iᵀ / var(a_i) and the covariance J⁻¹ — so two nearly
parallel rays without depth give a long, thin ellipse along them. When the residuals are
larger than the noise model says (χ²/dof > 1, the spread of the sites), the covariance is
scaled up by that factor. The 95 % ellipse has semi-axes √5.991 · sd.

The confidence, in [0, 1], is a score, not a probability: (1 − 2^−(n_views − 1)), which grows
with the number of cameras, times 1 / (1 + sd_major_m), which falls with the ellipse's size.
"""
from dataclasses import dataclass

import numpy as np

#: χ²(2 degrees of freedom) at 95 %: the squared Mahalanobis radius of the 95 % ellipse.
CHI2_95_2D = 5.991464547107979


@dataclass
class UncertaintyOptions:
    bearing_sd_deg: float = 1.0
    camera_sd_m: float = 1.0
    depth_sd_fraction: float = 0.2
    scale_by_residuals: bool = True

    def validate(self):
        for name in ("bearing_sd_deg", "camera_sd_m", "depth_sd_fraction"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must not be negative")
        if self.bearing_sd_deg == 0 and self.camera_sd_m == 0:
            raise ValueError("the bearing and camera noise cannot both be 0")


@dataclass
class Uncertainty:
    cov: np.ndarray  # (n, 2, 2) in the local frame, m²
    sd_major_m: np.ndarray
    sd_minor_m: np.ndarray
    orientation_deg: np.ndarray  # grid bearing of the major axis, [0, 180)
    confidence: np.ndarray

    def __len__(self):
        return len(self.sd_major_m)


def object_uncertainty(px, py, site_x, site_y, dir_x, dir_y, site_range, site_depth, site_object,
                       n_views, options: UncertaintyOptions = None) -> Uncertainty:
    """Covariance of each object at (px, py) from the rays of its sites (site_object: the
    object of each site, −1 for none); a site's ray passes through it in direction
    (dir_x, dir_y) from `site_range` metres back; site_depth NaN when the ray has none."""
    options = options or UncertaintyOptions()
    options.validate()
    px, py = np.asarray(px, float), np.asarray(py, float)
    n = len(px)
    obj = np.asarray(site_object, np.int64)
    keep = obj >= 0
    obj = obj[keep]
    ux, uy = np.asarray(dir_x, float)[keep], np.asarray(dir_y, float)[keep]
    ox = np.asarray(site_x, float)[keep] - np.asarray(site_range, float)[keep] * ux
    oy = np.asarray(site_y, float)[keep] - np.asarray(site_range, float)[keep] * uy
    depth = np.asarray(site_depth, float)[keep]
    vx, vy = px[obj] - ox, py[obj] - oy
    t = np.maximum(vx * ux + vy * uy, 0.1)
    lateral = vx * -uy + vy * ux
    sb, sc = np.radians(options.bearing_sd_deg), options.camera_sd_m
    var_l = (t * sb) ** 2 + sc ** 2
    has_depth = np.isfinite(depth) & (depth > 0)
    var_a = np.where(has_depth, (options.depth_sd_fraction * np.where(has_depth, depth, 1.0)) ** 2 + sc ** 2, np.inf)
    along = np.where(has_depth, t - np.where(has_depth, depth, 0.0), 0.0)

    def acc(w):
        return np.bincount(obj, weights=w, minlength=n)

    nx, ny = -uy, ux
    wl, wa = 1.0 / var_l, np.where(has_depth, 1.0 / var_a, 0.0)
    jxx = acc(wl * nx * nx + wa * ux * ux)
    jxy = acc(wl * nx * ny + wa * ux * uy)
    jyy = acc(wl * ny * ny + wa * uy * uy)
    det = jxx * jyy - jxy ** 2
    # a single ray (or parallel rays) without depth: no information along it
    det = np.where(det > 1e-12 * np.maximum(jxx + jyy, 1e-12) ** 2, det, np.nan)
    cov = np.empty((n, 2, 2))
    cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1] = jyy / det, -jxy / det, jxx / det
    cov[:, 1, 0] = cov[:, 0, 1]
    if options.scale_by_residuals:
        chi2 = acc(wl * lateral ** 2 + wa * along ** 2)
        dof = acc(np.ones_like(wl) + has_depth) - 2.0
        factor = np.where(dof > 0, chi2 / np.maximum(dof, 1.0), 1.0)
        cov *= np.maximum(factor, 1.0)[:, None, None]
    return summarise(cov, n_views)


def summarise(cov, n_views):
    """Axes, orientation and confidence of (n, 2, 2) covariances."""
    a, b, c = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    mean, diff = (a + c) / 2.0, np.sqrt(((a - c) / 2.0) ** 2 + b ** 2)
    major = np.sqrt(np.maximum(mean + diff, 0.0))
    minor = np.sqrt(np.maximum(mean - diff, 0.0))
    # major axis direction (ex, ey): angle from +x is ½ atan2(2b, a − c); as a grid bearing from +y
    theta = 0.5 * np.arctan2(2.0 * b, a - c)
    orientation = np.mod(90.0 - np.degrees(theta), 180.0)
    n_views = np.asarray(n_views, float)
    confidence = (1.0 - 0.5 ** np.maximum(n_views - 1.0, 0.0)) / (1.0 + np.where(np.isfinite(major), major, np.inf))
    return Uncertainty(cov, major, minor, orientation, np.nan_to_num(confidence, nan=0.0))


def ellipse_ring(x, y, sd_major, sd_minor, orientation_deg, probability_radius=np.sqrt(CHI2_95_2D), n=48):
    """Vertices (n + 1, 2) of the ellipse of semi-axes radius·sd around (x, y), the major axis
    at grid bearing orientation_deg; closed."""
    phi = np.linspace(0.0, 2.0 * np.pi, n + 1)
    az = np.radians(orientation_deg)
    major = np.array([np.sin(az), np.cos(az)])
    minor = np.array([np.cos(az), -np.sin(az)])
    pts = (probability_radius * (sd_major * np.cos(phi))[:, None] * major
           + probability_radius * (sd_minor * np.sin(phi))[:, None] * minor)
    pts[-1] = pts[0]
    return pts + np.array([x, y])


def mahalanobis2(cov, dx, dy):
    """Squared Mahalanobis distance of offsets (dx, dy) under covariances (n, 2, 2)."""
    a, b, c = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    det = a * c - b * b
    return (c * dx * dx - 2 * b * dx * dy + a * dy * dy) / det
