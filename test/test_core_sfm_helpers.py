"""core.sfm_geometry alone (issue 11): robust_similarity_2d, heading_from_rotation and
camera_pairs, each checked against an independent computation in the test (a known
transform, a camera built from its axes, brute-force nearest neighbours). No QGIS, no
pycolmap: numpy only. (fit_similarity and registration_floor: test_core_sfm_geometry.py.) The
RANSAC tests, the slowest, come last: the mutation run stops at the first failing test."""
import itertools

import numpy as np
import pytest

from street_asset_geotagger.core.sfm_geometry import (camera_pairs, heading_from_rotation, robust_similarity_2d,
                                                      view_pairs)


def rot2(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def apply(s, r, t, pts):
    return (s * (r @ np.asarray(pts, float).T)).T + t


def angle_of(r):
    return float(np.arctan2(r[1, 0], r[0, 0]))


# ----------------------------------------------------------------------------- heading_from_rotation

def camera(heading_deg, pitch_deg=0.0, roll_deg=0.0):
    """cam_from_world rotation of a camera (COLMAP: x right, y down, z forward) at a grid
    heading (clockwise from +y), pitched up by pitch_deg and rolled clockwise by roll_deg,
    built from its axes in world coordinates (x east, y north, z up)."""
    h, p, q = np.radians([heading_deg, pitch_deg, roll_deg])
    forward = np.array([np.sin(h) * np.cos(p), np.cos(h) * np.cos(p), np.sin(p)])
    right0 = np.array([np.cos(h), -np.sin(h), 0.0])
    down0 = np.cross(forward, right0)
    right = np.cos(q) * right0 + np.sin(q) * down0
    down = np.cross(forward, right)
    r = np.array([right, down, forward])  # rows: the camera axes in the world
    assert r @ r.T == pytest.approx(np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    return r


@pytest.mark.parametrize("heading", [0.0, 0.5, 45.0, 90.0, 179.9, 180.0, 270.0, 359.5])
def test_heading_of_a_level_camera(heading):
    got = heading_from_rotation(camera(heading))
    assert 0.0 <= got < 360.0
    assert (got - heading + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("pitch,roll", [(10.0, 0.0), (-25.0, 0.0), (0.0, 15.0), (20.0, -30.0)])
def test_heading_ignores_pitch_and_roll(pitch, roll):
    """The bearing of the optical axis' horizontal part: tilting the camera up or down, or
    rolling it about that axis, does not change it."""
    for heading in (30.0, 200.0):
        got = heading_from_rotation(camera(heading, pitch, roll))
        assert (got - heading + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)


def test_heading_is_that_of_the_inverse_not_the_rotation_itself():
    """The argument is cam_from_world (COLMAP's): read as world_from_cam, the same matrix
    gives another bearing."""
    r = camera(60.0, pitch_deg=5.0)
    assert heading_from_rotation(r) == pytest.approx(60.0)
    assert heading_from_rotation(r.T) != pytest.approx(60.0, abs=1.0)


# ----------------------------------------------------------------------------- camera_pairs

def brute_force_pairs(pts, neighbours, max_distance):
    """Each camera's `neighbours` nearest others (no ties in the tests) within max_distance,
    made symmetric, as sorted (i < j) tuples."""
    out = set()
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    for i in range(len(pts)):
        order = [j for j in np.argsort(d[i]) if j != i][:neighbours]
        out.update((min(i, j), max(i, j)) for j in order if d[i, j] <= max_distance)
    return out


@pytest.mark.parametrize("neighbours,max_distance", [(1, 40.0), (2, 40.0), (4, 12.0), (3, 1e9)])
def test_camera_pairs_are_the_nearest_neighbours_made_symmetric(neighbours, max_distance):
    rng = np.random.default_rng(neighbours)
    pts = np.column_stack([np.sort(rng.uniform(0, 120, 25)), rng.normal(0, 3, 25)])
    pairs = camera_pairs(pts[:, 0], pts[:, 1], neighbours, max_distance)
    assert pairs.dtype == np.int64 and pairs.shape[1] == 2
    got = [tuple(p) for p in pairs.tolist()]
    assert len(got) == len(set(got))  # no pair twice
    assert all(i < j for i, j in got)  # ordered, never a camera with itself
    assert set(got) == brute_force_pairs(pts, neighbours, max_distance)


def test_camera_pairs_never_exceed_the_maximum_distance():
    x = np.array([0.0, 5.0, 10.0, 100.0, 104.0, 300.0])
    pairs = camera_pairs(x, np.zeros_like(x), neighbours=4, max_distance=20.0)
    assert set(map(tuple, pairs.tolist())) == {(0, 1), (0, 2), (1, 2), (3, 4)}  # 300 m: alone


def test_camera_pairs_with_more_neighbours_than_cameras_are_all_pairs_in_range():
    x = np.array([0.0, 3.0, 7.0, 12.0])
    pairs = camera_pairs(x, np.zeros(4), neighbours=10, max_distance=50.0)
    assert set(map(tuple, pairs.tolist())) == set(itertools.combinations(range(4), 2))


@pytest.mark.parametrize("n", [0, 1])
def test_camera_pairs_of_fewer_than_two_cameras_are_none(n):
    pairs = camera_pairs(np.zeros(n), np.zeros(n), 4, 40.0)
    assert pairs.shape == (0, 2) and pairs.dtype == np.int64


def test_camera_pairs_of_two_cameras_is_their_pair_when_in_range():
    assert camera_pairs(np.array([0.0, 8.0]), np.zeros(2), 4, 10.0).tolist() == [[0, 1]]
    assert camera_pairs(np.array([0.0, 12.0]), np.zeros(2), 4, 10.0).shape == (0, 2)


# ----------------------------------------------------------------------------- view_pairs

def test_view_pairs_are_the_views_looking_the_same_way():
    # four views 90° apart; pano 0 heads 0°, pano 1 heads 100°: view i of pano 0 looks at 90·i,
    # view j of pano 1 at 100 + 90·j; within 10° exactly where 90·i = 100 + 90·j − 10 (mod 360)
    yaws = [0.0, 90.0, 180.0, 270.0]
    got = view_pairs([(0, 1)], [0.0, 100.0], yaws, max_angle=10.0)
    expected = [(0, i, 1, j) for i in range(4) for j in range(4)
                if abs((90.0 * i - 100.0 - 90.0 * j + 180.0) % 360.0 - 180.0) <= 10.0]
    assert sorted(got) == sorted(expected) and len(expected) == 4
    assert view_pairs([(0, 1)], [0.0, 100.0], yaws, max_angle=9.9) == []
    # the next nearest look directions differ by 80°: up to 79° the same four pairs
    assert sorted(view_pairs([(0, 1)], [0.0, 100.0], yaws, max_angle=79.0)) == sorted(expected)


def test_view_pairs_across_north_and_without_a_heading():
    # headings 350° and 20°: the front views differ by 30°, across north
    assert (0, 0, 1, 0) in view_pairs([(0, 1)], [350.0, 20.0], [0.0, 180.0], max_angle=30.0)
    assert (0, 0, 1, 0) not in view_pairs([(0, 1)], [350.0, 20.0], [0.0, 180.0], max_angle=29.0)
    # pano 2 has no heading: each of its views pairs with each view of the other
    for heading in ([10.0, 0.0, None], [10.0, None, 0.0]):
        pairs = [(1, 2)] if heading[2] is None else [(2, 1)]
        got = view_pairs(pairs, heading, [0.0, 120.0, 240.0], max_angle=5.0)
        a, b = pairs[0]
        assert sorted(got) == [(a, i, b, j) for i in range(3) for j in range(3)]


# ----------------------------------------------------------------------------- robust_similarity_2d

def survey_track(n, rng, lateral=1.0):
    """Camera centres of a model along a street: 5 m apart along x, a little either side."""
    return np.column_stack([np.arange(n) * 5.0, rng.normal(0, lateral, n)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_robust_similarity_recovers_a_known_transform_despite_outliers(seed):
    rng = np.random.default_rng(seed)
    n, sigma = 16, 0.05
    src = survey_track(n, rng)
    s0, theta0, t0 = 1.7, np.radians(123.0), np.array([250.0, -40.0])
    dst = apply(s0, rot2(theta0), t0, src) + rng.normal(0, sigma, (n, 2))
    outliers = np.array([2, 9, 13])
    dst[outliers] += np.array([[15.0, 0.0], [0.0, -12.0], [10.0, 10.0]])  # GPS jumps of 10–15 m
    s, r, t, inliers = robust_similarity_2d(src, dst, threshold=0.5, seed=seed)
    expected = np.ones(n, bool)
    expected[outliers] = False
    assert inliers.dtype == bool and inliers.tolist() == expected.tolist()
    assert np.linalg.det(r) == pytest.approx(1.0) and r.T @ r == pytest.approx(np.eye(2))
    # least squares on the 13 inliers: the angle and log-scale errors have sd σ/(s0·√Σ|p − p̄|²),
    # the fitted points σ·√(4/n) at most; 5 sd bounds, independent of the code under test
    spread = np.sqrt(np.sum((src[expected] - src[expected].mean(0)) ** 2))
    angle_sd = sigma / (s0 * spread)
    assert abs((angle_of(r) - theta0 + np.pi) % (2 * np.pi) - np.pi) < 5 * angle_sd
    assert abs(np.log(s / s0)) < 5 * angle_sd
    fitted = apply(s, r, t, src[expected])
    truth = apply(s0, rot2(theta0), t0, src[expected])
    assert np.sqrt(np.mean(np.sum((fitted - truth) ** 2, axis=1))) < 5 * sigma * np.sqrt(4 / expected.sum())
    # a plain least-squares fit of all points is pulled metres off by the three jumps
    plain = np.linalg.lstsq(np.column_stack([src, np.ones(n)]), dst, rcond=None)[0]
    plain_fit = np.column_stack([src[expected], np.ones(expected.sum())]) @ plain
    assert np.sqrt(np.mean(np.sum((plain_fit - truth) ** 2, axis=1))) > 10 * sigma


def test_robust_similarity_of_a_straight_track_is_not_mirrored():
    """Cameras exactly on a line: a 2-D similarity (a rotation, never a reflection) keeps
    which side of the line an offset point lies on."""
    src = np.column_stack([np.arange(10) * 5.0, np.zeros(10)])
    src[4, 1] = 2.0  # one camera 2 m left of the line
    s0, theta0, t0 = 1.0, np.radians(-30.0), np.array([10.0, 20.0])
    dst = apply(s0, rot2(theta0), t0, src)
    s, r, t, inliers = robust_similarity_2d(src, dst, threshold=0.1)
    assert inliers.all()
    assert apply(s, r, t, src) == pytest.approx(dst, abs=1e-9)
    assert s == pytest.approx(s0) and angle_of(r) == pytest.approx(theta0)


def test_robust_similarity_of_two_points_is_their_exact_fit():
    src = np.array([[0.0, 0.0], [10.0, 0.0]])
    dst = np.array([[5.0, 5.0], [5.0, 25.0]])  # twice as long, turned +90°
    s, r, t, inliers = robust_similarity_2d(src, dst, threshold=0.01)
    assert inliers.tolist() == [True, True]
    assert s == pytest.approx(2.0) and angle_of(r) == pytest.approx(np.pi / 2)
    assert apply(s, r, t, src) == pytest.approx(dst, abs=1e-9)


def test_robust_similarity_without_a_consensus_uses_every_point():
    """All sources at one place: every RANSAC pair is degenerate and skipped, so no
    hypothesis is found and every point is kept for the least-squares fit."""
    src = np.zeros((5, 2))
    dst = np.random.default_rng(0).normal(0, 5, (5, 2))
    s, r, t, inliers = robust_similarity_2d(src, dst, threshold=0.1)
    assert inliers.all()
    assert s == 1.0  # no spread: no scale can be estimated
    assert t == pytest.approx(dst.mean(0))


def test_robust_similarity_is_deterministic_for_a_seed():
    rng = np.random.default_rng(7)
    src = survey_track(12, rng)
    dst = apply(1.0, rot2(0.3), np.zeros(2), src) + rng.normal(0, 0.5, (12, 2))
    a = robust_similarity_2d(src, dst, threshold=0.6, seed=3)
    b = robust_similarity_2d(src, dst, threshold=0.6, seed=3)
    assert a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[3], b[3])


def test_robust_similarity_of_three_points_keeps_a_pair():
    # three cameras, the third 10 m off a translation of the others: every pair has an exact
    # similarity, and under none does the third point come within 0.5 m, so two are inliers
    src = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 1.0]])
    dst = src + [3.0, 4.0]
    dst[2] += [0.0, 10.0]
    for i, j in itertools.combinations(range(3), 2):
        k = 3 - i - j
        s, r, t, _ = robust_similarity_2d(src[[i, j]], dst[[i, j]], threshold=0.5)
        assert np.linalg.norm(apply(s, r, t, src[[k]]) - dst[k]) > 0.5
    s, r, t, inliers = robust_similarity_2d(src, dst, threshold=0.5)
    assert inliers.sum() == 2
    assert apply(s, r, t, src[inliers]) == pytest.approx(dst[inliers], abs=1e-9)
