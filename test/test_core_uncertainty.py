"""core.uncertainty against computations in the test: the information matrix of each object's
rays summed ray by ray and inverted with numpy, axes and orientation from numpy's eigenvectors,
Mahalanobis distances by solving the linear system, the ellipse ring checked point by point."""
import math

import numpy as np
import pytest

from street_asset_geotagger.core.uncertainty import (CHI2_95_2D, UncertaintyOptions, ellipse_ring, mahalanobis2,
                                                     object_uncertainty, summarise)


def rays_at(objects, cameras, depth, site_offset=None):
    """Sites of rays from `cameras` (k, 2) aimed at `objects` (k, 2), each site on its ray at
    the object's range plus site_offset (m along the ray); directions are unit vectors."""
    objects, cameras = np.asarray(objects, float), np.asarray(cameras, float)
    u = objects - cameras
    rng = np.hypot(*u.T)
    u = u / rng[:, None]
    site_range = rng + (0.0 if site_offset is None else np.asarray(site_offset, float))
    site = cameras + u * site_range[:, None]
    return site[:, 0], site[:, 1], u[:, 0], u[:, 1], site_range, np.asarray(depth, float)


def information(px, py, ox, oy, ux, uy, depth, opt):
    """J = Σ n nᵀ / ((t σ_b)² + σ_c²) + Σ u uᵀ / ((σ_d d)² + σ_c²) for one object, ray by ray,
    and the χ² of its residuals and the number of its terms (the module docstring's model)."""
    sb, sc = np.radians(opt.bearing_sd_deg), opt.camera_sd_m
    j, chi2, terms = np.zeros((2, 2)), 0.0, 0
    for o_x, o_y, u_x, u_y, d in zip(ox, oy, ux, uy, depth):
        u, nrm, v = np.array([u_x, u_y]), np.array([-u_y, u_x]), np.array([px - o_x, py - o_y])
        t = max(v @ u, 0.1)
        var_l = (t * sb) ** 2 + sc ** 2
        j += np.outer(nrm, nrm) / var_l
        chi2 += (v @ nrm) ** 2 / var_l
        terms += 1
        if np.isfinite(d) and d > 0:
            var_a = (opt.depth_sd_fraction * d) ** 2 + sc ** 2
            j += np.outer(u, u) / var_a
            chi2 += (t - d) ** 2 / var_a
            terms += 1
    return j, chi2, terms


def test_covariance_is_the_inverse_information_of_each_objects_rays():
    # object 0: three rays, one with a depth; object 1: two rays at right angles, both with
    # depths (one a bad 0, which counts as none); a site of no object (−1) is ignored
    objects = np.array([[0.0, 20.0], [30.0, 5.0]])
    cams = np.array([[-5.0, 0.0], [3.0, 1.0], [10.0, 10.0], [30.0, -10.0], [15.0, 5.0], [0.0, 0.0]])
    obj = np.array([0, 0, 0, 1, 1, -1])
    depth = np.array([np.nan, 19.0, -3.0, 14.0, 0.0, 5.0])  # a negative depth counts as none, too
    sx, sy, ux, uy, rng, depth = rays_at(objects[np.maximum(obj, 0)], cams, depth)
    opt = UncertaintyOptions(bearing_sd_deg=0.8, camera_sd_m=0.4, depth_sd_fraction=0.1, scale_by_residuals=False)
    unc = object_uncertainty(objects[:, 0], objects[:, 1], sx, sy, ux, uy, rng, depth, obj, [3, 2], opt)
    assert len(unc) == 2 and unc.cov.shape == (2, 2, 2)
    for k in range(2):
        on = obj == k
        j, _, _ = information(*objects[k], cams[on, 0], cams[on, 1], ux[on], uy[on], depth[on], opt)
        np.testing.assert_allclose(unc.cov[k], np.linalg.inv(j), rtol=1e-9)


def test_a_site_nearer_than_10_cm_counts_its_range_as_10_cm():
    # two rays at right angles whose cameras stand 1 cm from the object: t is clamped to 0.1 m
    objects = np.array([[0.0, 0.0], [0.0, 0.0]])
    cams = np.array([[0.0, -0.01], [-0.01, 0.0]])
    sx, sy, ux, uy, rng, depth = rays_at(objects, cams, [np.nan, np.nan])
    opt = UncertaintyOptions(bearing_sd_deg=30.0, camera_sd_m=0.01, scale_by_residuals=False)
    unc = object_uncertainty([0.0], [0.0], sx, sy, ux, uy, rng, depth, [0, 0], [2], opt)
    j, _, _ = information(0.0, 0.0, cams[:, 0], cams[:, 1], ux, uy, depth, opt)
    np.testing.assert_allclose(unc.cov[0], np.linalg.inv(j), rtol=1e-9)
    # σ² = (0.1 m · 30°)² + (1 cm)² on both axes
    assert unc.cov[0, 0, 0] == pytest.approx((0.1 * np.radians(30.0)) ** 2 + 0.01 ** 2)


@pytest.mark.parametrize("offsets, depth", [([3.0, -2.0, 4.0], [np.nan, 21.0, np.nan]),
                                            ([3.0, -2.0, 4.0], [np.nan, np.nan, np.nan]),  # 1 dof
                                            ([0.01, 0.0, -0.01], [np.nan, np.nan, np.nan])])
def test_covariance_grows_by_chi2_per_degree_of_freedom_when_residuals_exceed_the_noise(offsets, depth):
    # three rays at an object, their sites pushed sideways by `offsets` metres: χ²/dof from the
    # residuals computed in the test, and the covariance scaled by it when it exceeds 1
    px, py = 0.0, 20.0
    cams = np.array([[-8.0, 0.0], [2.0, 0.0], [15.0, 5.0]])
    u = np.array([px, py]) - cams
    u /= np.hypot(*u.T)[:, None]
    rng = np.hypot(*(np.array([px, py]) - cams).T)
    ox, oy = cams[:, 0] + np.asarray(offsets) * -u[:, 1], cams[:, 1] + np.asarray(offsets) * u[:, 0]
    sx, sy = ox + u[:, 0] * rng, oy + u[:, 1] * rng
    depth = np.asarray(depth, float)
    opt = UncertaintyOptions(bearing_sd_deg=0.5, camera_sd_m=0.2, depth_sd_fraction=0.1)
    unc = object_uncertainty([px], [py], sx, sy, u[:, 0], u[:, 1], rng, depth, [0, 0, 0], [3], opt)
    j, chi2, terms = information(px, py, ox, oy, u[:, 0], u[:, 1], depth, opt)
    factor = max(chi2 / (terms - 2), 1.0)
    assert (factor > 10) == (offsets[0] > 1)  # the first case is far off the noise, the second within it
    np.testing.assert_allclose(unc.cov[0], np.linalg.inv(j) * factor, rtol=1e-9)
    unscaled = object_uncertainty([px], [py], sx, sy, u[:, 0], u[:, 1], rng, depth, [0, 0, 0], [3],
                                  UncertaintyOptions(bearing_sd_deg=0.5, camera_sd_m=0.2, depth_sd_fraction=0.1,
                                                     scale_by_residuals=False))
    np.testing.assert_allclose(unscaled.cov[0], np.linalg.inv(j), rtol=1e-9)


def test_two_rays_without_depth_have_no_degree_of_freedom_left_so_no_scaling():
    # 2 lateral terms − 2 unknowns = 0 dof: the residuals say nothing, the covariance stays J⁻¹
    cams = np.array([[-10.0, 0.0], [10.0, 0.0]])
    sx, sy, ux, uy, rng, depth = rays_at([[0.0, 10.0], [0.0, 10.0]], cams, [np.nan, np.nan])
    opt = UncertaintyOptions(bearing_sd_deg=0.5, camera_sd_m=0.2)
    unc = object_uncertainty([1.0], [12.0], sx, sy, ux, uy, rng, depth, [0, 0], [2], opt)  # object 2.2 m off
    j, _, _ = information(1.0, 12.0, cams[:, 0], cams[:, 1], ux, uy, depth, opt)
    np.testing.assert_allclose(unc.cov[0], np.linalg.inv(j), rtol=1e-9)


def test_a_single_ray_without_depth_has_no_covariance_and_no_confidence():
    sx, sy, ux, uy, rng, depth = rays_at([[0.0, 10.0]], [[0.0, 0.0]], [np.nan])
    unc = object_uncertainty([0.0], [10.0], sx, sy, ux, uy, rng, depth, [0], [1])
    assert np.isnan(unc.cov[0]).all() and np.isnan(unc.sd_major_m[0])
    assert unc.confidence[0] == 0.0
    # with a depth the one ray places it: finite, and σ along the ray from the depth's noise alone
    sx, sy, ux, uy, rng, depth = rays_at([[0.0, 10.0]], [[0.0, 0.0]], [10.0])
    opt = UncertaintyOptions(bearing_sd_deg=1.0, camera_sd_m=0.5, depth_sd_fraction=0.2, scale_by_residuals=False)
    unc = object_uncertainty([0.0], [10.0], sx, sy, ux, uy, rng, depth, [0], [1], opt)
    assert unc.cov[0, 1, 1] == pytest.approx((0.2 * 10.0) ** 2 + 0.5 ** 2)  # along +y, the ray
    assert unc.cov[0, 0, 0] == pytest.approx((10.0 * np.radians(1.0)) ** 2 + 0.5 ** 2)


def test_parallel_rays_without_depth_have_no_covariance():
    # two cameras on one line of sight: no information along it (J singular)
    sx, sy, ux, uy, rng, depth = rays_at([[0.0, 20.0], [0.0, 20.0]], [[0.0, 0.0], [0.0, 5.0]], [np.nan, np.nan])
    unc = object_uncertainty([0.0], [20.0], sx, sy, ux, uy, rng, depth, [0, 0], [2])
    assert np.isnan(unc.cov[0]).all() and unc.confidence[0] == 0.0


def test_nearly_parallel_rays_count_as_parallel():
    # rays 1 µrad apart: det J / (tr J)² = sin²θ / 4 = 2.5e-13, below the 1e-12 the module
    # treats as singular (at 1e-4 rad, 2.5e-9, it is not)
    for theta, singular in ((1e-6, True), (1e-4, False)):
        u = np.array([[0.0, 1.0], [np.sin(theta), np.cos(theta)]])
        unc = object_uncertainty([0.0], [20.0], [0.0, 0.0], [20.0, 20.0], u[:, 0], u[:, 1], [20.0, 20.0],
                                 [np.nan, np.nan], [0, 0], [2],
                                 UncertaintyOptions(bearing_sd_deg=0.01, camera_sd_m=0.001, scale_by_residuals=False))
        assert np.isnan(unc.cov[0]).all() == singular


def test_chi2_95_is_that_of_two_degrees_of_freedom():
    # χ²₂ has the CDF 1 − exp(−x/2): its 95 % point is −2 ln 0.05
    assert CHI2_95_2D == pytest.approx(-2.0 * math.log(0.05), rel=1e-12)


@pytest.mark.parametrize("a, b, c", [(0.04, 0.0, 0.01), (0.02, 0.005, 0.03), (4.0, 0.0, 1.0), (1.0, 0.0, 9.0),
                                     (5.0, 2.0, 2.0), (2.0, -1.5, 3.0),
                                     (3.0, 0.0, 3.0)])
def test_summary_axes_and_orientation_are_the_eigenvectors(a, b, c):
    cov = np.array([[[a, b], [b, c]]])
    s = summarise(cov, [3])
    w, v = np.linalg.eigh(cov[0])
    assert s.sd_major_m[0] == pytest.approx(np.sqrt(w[1])) and s.sd_minor_m[0] == pytest.approx(np.sqrt(w[0]))
    assert 0.0 <= s.orientation_deg[0] < 180.0
    if w[1] > w[0] * (1 + 1e-9):  # a circle has no major axis
        ex, ey = v[:, 1]
        bearing = np.degrees(np.arctan2(ex, ey)) % 180.0  # grid bearing, clockwise from +y
        assert abs((s.orientation_deg[0] - bearing + 90.0) % 180.0 - 90.0) < 1e-9
    # confidence: (1 − 2^−(n_views − 1)) / (1 + sd_major)
    assert s.confidence[0] == pytest.approx(0.75 / (1.0 + np.sqrt(w[1])))


@pytest.mark.parametrize("bearing", [0.5, 45.0, 90.0, 135.0, 179.5])
def test_summary_orientation_is_the_major_axis_bearing(bearing):
    # a covariance built from its axes: sd 2 m along the grid bearing, 0.5 m across
    e = np.array([np.sin(np.radians(bearing)), np.cos(np.radians(bearing))])
    cov = 4.0 * np.outer(e, e) + 0.25 * (np.eye(2) - np.outer(e, e))
    s = summarise(cov[None], [2])
    assert s.orientation_deg[0] == pytest.approx(bearing)
    assert (s.sd_major_m[0], s.sd_minor_m[0]) == pytest.approx((2.0, 0.5))


def test_summary_of_a_flat_covariance_has_a_zero_minor_axis():
    # rank 1: v vᵀ, whose smaller eigenvalue often comes out a hair below 0 in floating point
    v = np.random.default_rng(0).normal(size=(200, 2))
    s = summarise(np.einsum("ni,nj->nij", v, v), np.full(200, 2))
    # never NaN; at most √(rounding of the eigenvalue, a few ε·sd_major²): √(4ε) ≈ 3e-8 of sd_major
    assert np.all(np.isfinite(s.sd_minor_m)) and np.all(s.sd_minor_m <= 1e-7 * s.sd_major_m)
    np.testing.assert_allclose(s.sd_major_m, np.linalg.norm(v, axis=1), rtol=1e-9)


def test_confidence_grows_with_views_and_falls_with_size():
    cov = np.repeat(np.diag([4.0, 1.0])[None], 4, axis=0)
    cov[3] *= 4.0  # sd_major 4 m instead of 2 m
    s = summarise(cov, [1, 2, 5, 5])
    np.testing.assert_allclose(s.confidence, [0.0, 0.5 / 3.0, (1 - 0.5 ** 4) / 3.0, (1 - 0.5 ** 4) / 5.0])
    assert summarise(cov[:1], [0]).confidence[0] == 0.0  # no view: no confidence, never negative


@pytest.mark.parametrize("orientation", [0.0, 30.0, 90.0, 145.0])
def test_ellipse_ring_points_lie_at_the_probability_radius(orientation):
    major, minor, x, y, n = 3.0, 1.0, 100.0, -50.0, 48
    ring = ellipse_ring(x, y, major, minor, orientation, n=n)
    assert ring.shape == (n + 1, 2) and np.array_equal(ring[0], ring[-1])
    assert np.array_equal(*ellipse_ring(0.0, 0.0, major, minor, orientation, n=n)[[0, -1]])  # closed exactly
    # the whole ellipse, evenly: the n-gon's area is (n/2)·sin(2π/n)·(r·major)·(r·minor)
    area = 0.5 * abs(np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1]))
    assert area == pytest.approx(n / 2 * math.sin(2 * math.pi / n) * CHI2_95_2D * major * minor, rel=1e-9)
    # the covariance of these axes at this bearing, built in the test, gives Mahalanobis radius √χ²
    az = np.radians(orientation)
    axis = np.array([np.sin(az), np.cos(az)])  # the major axis' direction (x east, y north)
    other = np.array([np.cos(az), -np.sin(az)])
    cov = major ** 2 * np.outer(axis, axis) + minor ** 2 * np.outer(other, other)
    d = ring - [x, y]
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)
    np.testing.assert_allclose(m2, CHI2_95_2D, rtol=1e-9)
    # the farthest point is along the major axis, √χ² · major from the centre
    far = d[np.argmax(np.hypot(*d.T))]
    assert np.hypot(*far) == pytest.approx(np.sqrt(CHI2_95_2D) * major)
    assert abs(far @ axis) == pytest.approx(np.sqrt(CHI2_95_2D) * major)
    # by default the 95 % ellipse, in 48 segments
    np.testing.assert_allclose(ellipse_ring(x, y, major, minor, orientation), ring, atol=1e-9)
    # another radius scales the ring
    np.testing.assert_allclose(ellipse_ring(x, y, major, minor, orientation, probability_radius=1.0, n=n) - [x, y],
                               d / np.sqrt(CHI2_95_2D), atol=1e-9)


def test_mahalanobis2_solves_the_covariance():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(5, 2, 2))
    cov = a @ np.transpose(a, (0, 2, 1)) + 0.1 * np.eye(2)
    d = rng.normal(size=(5, 2))
    expected = [d[k] @ np.linalg.solve(cov[k], d[k]) for k in range(5)]
    np.testing.assert_allclose(mahalanobis2(cov, d[:, 0], d[:, 1]), expected, rtol=1e-9)


@pytest.mark.parametrize("options", [UncertaintyOptions(bearing_sd_deg=-1.0), UncertaintyOptions(camera_sd_m=-0.1),
                                     UncertaintyOptions(depth_sd_fraction=-0.2),
                                     UncertaintyOptions(depth_sd_fraction=float("nan")),
                                     UncertaintyOptions(bearing_sd_deg=0.0, camera_sd_m=0.0)])
def test_bad_options_are_refused(options):
    with pytest.raises(ValueError):
        options.validate()
    with pytest.raises(ValueError):
        object_uncertainty([0.0], [0.0], [0.0], [1.0], [0.0], [1.0], [1.0], [np.nan], [0], [1], options)


def test_default_noise_model_is_the_documented_one():
    # triangulate's docstring: 1° bearing, 1 m camera position, 20 % depth, scaled by residuals
    o = UncertaintyOptions()
    assert (o.bearing_sd_deg, o.camera_sd_m, o.depth_sd_fraction, o.scale_by_residuals) == (1.0, 1.0, 0.2, True)


def test_zero_noise_on_one_source_is_allowed():
    for options in (UncertaintyOptions(bearing_sd_deg=0.0), UncertaintyOptions(camera_sd_m=0.0),
                    UncertaintyOptions(depth_sd_fraction=0.0)):
        options.validate()
