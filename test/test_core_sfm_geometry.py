"""The SfM geometry that correctcameras' accuracy claims rest on, against known answers."""
import numpy as np
import pytest

from sfm_scenes import registration_floor_lsq
from street_asset_geotagger.core.sfm_geometry import (angle_difference, fit_similarity, fused_yaw_correction,
                                                      rotation_between, up_in_model)
from street_asset_geotagger.testing.reference import registration_floor


def rotation_2d(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("dim", [2, 3])
def test_fit_similarity_recovers_a_known_transform(dim):
    rng = np.random.default_rng(dim)
    src = rng.normal(0, 20, (30, dim))
    if dim == 2:
        rot = rotation_2d(0.7)
    else:
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rot = q * np.sign(np.linalg.det(q))  # a proper rotation
    t = rng.normal(0, 100, dim)
    dst = (1.7 * (rot @ src.T)).T + t
    s, r, tt = fit_similarity(src, dst)
    assert s == pytest.approx(1.7, rel=1e-10)
    assert np.allclose(r, rot, atol=1e-10) and np.allclose(tt, t, atol=1e-8)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_fit_similarity_never_reflects():
    """A mirrored point set: the best *rotation* is returned, never a reflection (which would
    mirror a street's lateral offsets)."""
    src = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 5.0], [3.0, 7.0]])
    dst = src * [1.0, -1.0]
    _, r, _ = fit_similarity(src, dst)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # in 3-D: an octahedron of half-axes 30, 20, 10 m mirrored in z. Umeyama's best rotation
    # keeps the two long axes and gives up the short one: R = I, s = (30² + 20² − 10²)/(30² + 20² + 10²)
    src3 = np.array([[30.0, 0, 0], [-30.0, 0, 0], [0, 20.0, 0], [0, -20.0, 0], [0, 0, 10.0], [0, 0, -10.0]])
    s, r, t = fit_similarity(src3, src3 * [1.0, 1.0, -1.0])
    assert np.allclose(r, np.eye(3), atol=1e-12) and np.allclose(t, 0.0, atol=1e-12)
    assert s == pytest.approx(1200.0 / 1400.0)


def test_fit_similarity_without_scale_keeps_scale_one():
    src = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    s, r, t = fit_similarity(src, 2.0 * src + 5.0, with_scale=False)
    assert s == 1.0 and np.allclose(r, np.eye(2), atol=1e-12)


def test_registration_floor_equals_an_independent_least_squares():
    rng = np.random.default_rng(4)
    true_xy = np.column_stack([np.linspace(0, 100, 20), rng.normal(0, 1.5, 20)])
    gps_xy = true_xy + rng.normal(0, 2.0, true_xy.shape)
    floor = registration_floor(true_xy, gps_xy)
    assert floor == pytest.approx(registration_floor_lsq(true_xy, gps_xy), rel=1e-4)
    # the fitted similarity is the GPS projected onto a 4-dimensional (linear in s·cos, s·sin,
    # tx, ty) subspace of R^2n, so E[floor²] = 4σ²/n (σ = 2 m per axis, n = 20): 0.89 m
    raw = np.sqrt(np.mean(np.sum((gps_xy - true_xy) ** 2, axis=1)))
    assert 0 < floor < raw
    assert floor == pytest.approx(np.sqrt(4 * 2.0 ** 2 / 20), rel=0.35)


def test_registration_floor_of_gps_off_by_a_similarity_is_all_of_it():
    """GPS off by a whole similarity: registering to it moves every camera by that much."""
    true_xy = np.array([[0.0, 0.0], [5.0, 1.0], [9.0, -2.0], [15.0, 0.5]])
    gps_xy = (1.01 * (rotation_2d(0.2) @ true_xy.T)).T + [3.0, -2.0]
    rms = np.sqrt(np.mean(np.sum((gps_xy - true_xy) ** 2, axis=1)))
    assert registration_floor(true_xy, gps_xy) == pytest.approx(rms, rel=1e-9)
    assert registration_floor(true_xy, true_xy) == pytest.approx(0.0, abs=1e-12)


def test_rotation_between_maps_a_onto_b():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        r = rotation_between(a, b)
        assert np.allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-10)
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-10) and np.linalg.det(r) == pytest.approx(1.0)
    opposite = rotation_between([0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    assert np.allclose(opposite @ [0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    assert np.allclose(rotation_between([1.0, 2.0, 3.0], [2.0, 4.0, 6.0]), np.eye(3))


def test_up_in_model_is_minus_the_mean_image_down_axis():
    # level cameras looking along x or y of a world whose up is +z: image down (camera +y) is −z
    def cam_from_world(yaw):
        c, s = np.cos(yaw), np.sin(yaw)
        forward, right = np.array([c, s, 0.0]), np.array([s, -c, 0.0])
        down = np.cross(forward, right)
        return np.array([right, down, forward])
    rotations = [cam_from_world(y) for y in (0.0, 1.0, 2.5)]
    assert np.allclose(rotations[0] @ rotations[0].T, np.eye(3))
    assert np.allclose(up_in_model(rotations), [0.0, 0.0, 1.0], atol=1e-12)


def test_angle_difference_wraps():
    assert angle_difference(359.0, 1.0) == pytest.approx(2.0)
    assert angle_difference(10.0, 190.0) == pytest.approx(180.0)
    assert np.allclose(angle_difference([0.0, 720.0], [-30.0, 30.0]), [30.0, 30.0])


def test_fused_yaw_correction_weights_each_source_by_its_precision():
    positions = np.column_stack([np.linspace(0, 50, 11), np.zeros(11)])
    model = np.full(11, 90.0)
    raw = np.full(11, 93.0)  # the metadata says +3°
    # var_positions = (σ_gps/spread)² in degrees², var_headings = σ_h²/n: the weight of the
    # headings is var_positions / (var_positions + var_headings)
    spread = np.sqrt(np.sum((positions - positions.mean(0)) ** 2))
    vp, vh = np.degrees(2.0 / spread) ** 2, 5.0 ** 2 / 11
    assert fused_yaw_correction(model, raw, positions, 2.0, 5.0) == pytest.approx(3.0 * vp / (vp + vh))
    # perfect GPS → trust the positions (no turn); no headings → 0; an outlier heading is left out
    assert fused_yaw_correction(model, raw, positions, 1e-9, 5.0) == pytest.approx(0.0, abs=1e-9)
    assert fused_yaw_correction(model, np.full(11, np.nan), positions, 2.0, 5.0) == 0.0
    outlier = raw.copy()
    outlier[0] = 150.0
    assert fused_yaw_correction(model, outlier, positions, 2.0, 5.0) == pytest.approx(
        3.0 * vp / (vp + 5.0 ** 2 / 10))


def test_rotation_between_opposite_vectors_is_a_half_turn():
    # antiparallel a and −a (one along x, where the helper axis must change, and inexact ones):
    # a proper rotation taking a onto −a
    for a in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 3.0], [-0.95, 0.1, 0.3]):
        a = np.asarray(a) / np.linalg.norm(a)
        r = rotation_between(a, -a)
        assert np.allclose(r @ a, -a, atol=1e-10)
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-10) and np.linalg.det(r) == pytest.approx(1.0)


def test_up_in_model_of_tilted_cameras_is_a_unit_vector():
    # two cameras rolled ±20° about their forward axis: their image-down axes average to a
    # vector shorter than 1, along −up; the result is normalised
    def rolled(roll):
        c, s = np.cos(roll), np.sin(roll)
        forward = np.array([1.0, 0.0, 0.0])
        right = np.array([0.0, -c, -s])
        return np.array([right, np.cross(forward, right), forward])
    up = up_in_model([rolled(np.radians(20.0)), rolled(np.radians(-20.0))])
    assert np.allclose(up, [0.0, 0.0, 1.0], atol=1e-12)
    # the same rig in a model turned 30° about x: up turns with it
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    q = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # model from world
    up = up_in_model([rolled(np.radians(20.0)) @ q.T, rolled(np.radians(-20.0)) @ q.T])
    assert np.allclose(up, q @ [0.0, 0.0, 1.0], atol=1e-12)


def test_fused_yaw_correction_across_north_with_a_missing_and_an_outlying_heading():
    # model headings near north, metadata ~6.5° more, one heading missing; the median difference
    # is 7°: 12.5° (5.5° off) is kept within 3σ = 6°, 14° (7° off) and 40° are left out; the mean
    # of the kept differences fused with the positions' variance, computed here
    positions = np.column_stack([np.linspace(0, 30, 9), np.linspace(0, 10, 9)])
    model = np.array([10.0, 12.0, 355.0, 8.0, 11.0, 9.0, 350.0, 10.0, 5.0])
    delta = np.array([6.0, 7.0, 6.5, 7.0, 6.0, 12.5, 14.0, 40.0, 0.0])
    raw = (model + delta) % 360.0
    raw[8] = np.nan
    kept = delta[:6]
    spread = np.sqrt(np.sum((positions - positions.mean(0)) ** 2))
    vp, vh = np.degrees(1.5 / spread) ** 2, 2.0 ** 2 / len(kept)
    got = fused_yaw_correction(model, raw, positions, 1.5, 2.0)
    assert got == pytest.approx(kept.mean() * vp / (vp + vh))
    # turned the other way (the metadata 3° less): a negative correction
    got = fused_yaw_correction(model[:4], (model[:4] - 3.0) % 360.0, positions[:4], 1.5, 2.0)
    spread4 = np.sqrt(np.sum((positions[:4] - positions[:4].mean(0)) ** 2))
    vp4 = np.degrees(1.5 / spread4) ** 2
    assert got == pytest.approx(-3.0 * vp4 / (vp4 + 2.0 ** 2 / 4))
    # two headings 20° apart with σ 2°: both are 10° off their median, more than 3σ: no turn
    assert fused_yaw_correction([0.0, 0.0], [0.0, 20.0], positions[:2], 1.5, 2.0) == 0.0


def test_fused_yaw_correction_without_spread_trusts_the_headings():
    # every position the same (one place): the positions say nothing about the heading
    positions = np.zeros((5, 2))
    got = fused_yaw_correction(np.full(5, 100.0), np.full(5, 104.0), positions, 1.0, 2.0)
    assert got == pytest.approx(4.0)


def test_fit_similarity_of_a_small_layout_finds_its_scale():
    # points within half a metre (variance below 1 m²): the scale is still estimated
    src = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.3]])
    s, r, t = fit_similarity(src, 2.0 * src + 1.0)
    assert s == pytest.approx(2.0) and np.allclose(r, np.eye(2)) and np.allclose(t, 1.0)
