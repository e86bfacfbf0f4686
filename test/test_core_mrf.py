"""MRF nodes, energy and ICM of core.mrf on hand-made rays (no geodesy involved)."""
import itertools
import math

import numpy as np
import pytest

from street_asset_geotagger.core import mrf
from street_asset_geotagger.core.mrf import MRFOptions, Nodes
from street_asset_geotagger.core.rays import Rays
from street_asset_geotagger.core.progress import Cancelled

S2 = math.sqrt(2.0)


def make_rays(rows):
    """Rays from (x, y, compass bearing in degrees, depth, camera) rows."""
    x, y, b, d, c = (np.asarray(v) for v in zip(*rows))
    r = np.radians(b.astype(float))
    return Rays(x=x.astype(float), y=y.astype(float), dx=np.sin(r), dy=np.cos(r),
                depth=d.astype(float), camera=c.astype(np.int64))


def pairs_of(nodes):
    return list(zip(nodes.ray_a.tolist(), nodes.ray_b.tolist()))


# --------------------------------------------------------------------------- intersect

def test_intersect_hand_case():
    rays = make_rays([(0, 0, 45, 7, 0), (10, 0, 315, 7, 1)])
    t_a, t_b = mrf.intersect(rays, 0, 1)
    assert float(t_a) == pytest.approx(5 * S2, abs=1e-12)
    assert float(t_b) == pytest.approx(5 * S2, abs=1e-12)
    px, py = rays.point_at(0, t_a)
    assert (float(px), float(py)) == pytest.approx((5.0, 5.0), abs=1e-12)
    # swapping the rays swaps the distances
    t_b2, t_a2 = mrf.intersect(rays, 1, 0)
    assert (float(t_a2), float(t_b2)) == pytest.approx((5 * S2, 5 * S2), abs=1e-12)


def test_intersect_unequal_distances_and_negative_behind():
    # ray 0 along y = x, ray 1 the vertical x = 4 going up from (4, -3)
    rays = make_rays([(0, 0, 45, 1, 0), (4, -3, 0, 1, 1), (4, 10, 0, 1, 2)])
    t_a, t_b = mrf.intersect(rays, np.array([0, 0]), np.array([1, 2]))
    np.testing.assert_allclose(t_a, [4 * S2, 4 * S2], atol=1e-12)
    np.testing.assert_allclose(t_b, [7.0, -6.0], atol=1e-12)  # (4, 4) is behind camera 2


def test_intersect_parallel_is_nan():
    rays = make_rays([(0, 0, 0, 1, 0), (5, 0, 0, 1, 1), (5, 10, 180, 1, 2)])
    t_a, t_b = mrf.intersect(rays, np.array([0, 0]), np.array([1, 2]))
    assert np.all(np.isnan(t_a)) and np.all(np.isnan(t_b))


# --------------------------------------------------------------------------- admissibility

def test_admissible_node_hand_case():
    rays = make_rays([(0, 0, 45, 7, 0), (10, 0, 315, 7, 1)])
    nodes = mrf.admissible_intersections(rays, MRFOptions())
    assert pairs_of(nodes) == [(0, 1)]
    assert nodes.dist_a[0] == pytest.approx(5 * S2, abs=1e-12)
    assert nodes.dist_b[0] == pytest.approx(5 * S2, abs=1e-12)
    assert (nodes.x[0], nodes.y[0]) == pytest.approx((5.0, 5.0), abs=1e-12)


@pytest.mark.parametrize("bearing_a, bearing_b", [(45, 135), (225, 315), (225, 135)])
def test_no_node_behind_a_camera(bearing_a, bearing_b):
    # the lines still cross at (5, 5), but behind one camera or both
    rays = make_rays([(0, 0, bearing_a, 7, 0), (10, 0, bearing_b, 7, 1)])
    t_a, t_b = mrf.intersect(rays, 0, 1)
    assert np.isfinite(t_a) and np.isfinite(t_b) and min(t_a, t_b) < 0
    assert len(mrf.admissible_intersections(rays, MRFOptions())) == 0


def test_no_node_beyond_max_distance():
    # cameras 40 m apart meet at (20, 20): 28.28 m along each ray
    rays = make_rays([(0, 0, 45, 7, 0), (40, 0, 315, 7, 1)])
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_distance=25.0))) == 0
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_distance=28.0))) == 0
    nodes = mrf.admissible_intersections(rays, MRFOptions(max_distance=28.5))
    assert pairs_of(nodes) == [(0, 1)]
    assert nodes.dist_a[0] == pytest.approx(20 * S2)


def test_max_distance_applies_to_each_ray():
    # (4, 4): 5.66 m along ray 0 but 27 m along ray 1 from (4, -23)
    rays = make_rays([(0, 0, 45, 7, 0), (4, -23, 0, 7, 1)])
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_distance=25.0))) == 0
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_distance=27.5))) == 1


def test_no_node_for_cameras_too_close():
    # cameras 0.4 m apart, rays meeting at (0.2, 0.2), well within range
    rays = make_rays([(0, 0, 45, 1, 0), (0.4, 0, 315, 1, 1)])
    assert len(mrf.admissible_intersections(rays, MRFOptions())) == 0  # min 0.5 m
    nodes = mrf.admissible_intersections(rays, MRFOptions(min_camera_separation=0.3))
    assert pairs_of(nodes) == [(0, 1)]
    assert (nodes.x[0], nodes.y[0]) == pytest.approx((0.2, 0.2), abs=1e-12)


def test_no_node_for_cameras_too_far_apart():
    # cameras 40 m apart, rays at 80° / 280° meet at (20, 3.53), 20.3 m along each:
    # within max_distance, but beyond the default separation limit 1.5 × 25 = 37.5 m
    rays = make_rays([(0, 0, 80, 20, 0), (40, 0, 280, 20, 1)])
    t_a, t_b = mrf.intersect(rays, 0, 1)
    assert float(t_a) == pytest.approx(20 / math.sin(math.radians(80)))
    assert float(t_a) < 25 and float(t_b) < 25
    assert MRFOptions().camera_separation_limit == pytest.approx(37.5)
    assert len(mrf.admissible_intersections(rays, MRFOptions())) == 0
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_camera_separation=39.0))) == 0
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_camera_separation=41.0))) == 1
    # the separation limit follows max_distance when not given
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_distance=27.0))) == 1


def test_rays_of_one_camera_never_intersect():
    # rays 0 and 1 belong to camera 0 (even with different origins) and cross at (5, 5);
    # ray 2 of camera 1 crosses both
    rays = make_rays([(0, 0, 45, 7, 0), (10, 0, 315, 7, 0), (5, -3, 0, 8, 1)])
    t_a, t_b = mrf.intersect(rays, 0, 1)
    assert float(t_a) > 0 and float(t_b) > 0
    nodes = mrf.admissible_intersections(rays, MRFOptions())
    assert pairs_of(nodes) == [(0, 2), (1, 2)]
    np.testing.assert_allclose(nodes.dist_a, [5 * S2, 5 * S2])
    np.testing.assert_allclose(nodes.dist_b, [8.0, 8.0])
    # and one camera alone gives nothing at all
    alone = make_rays([(0, 0, 45, 7, 0), (10, 0, 315, 7, 0)])
    assert len(mrf.admissible_intersections(alone, MRFOptions())) == 0


def test_parallel_rays_no_node():
    rays = make_rays([(0, 0, 0, 1, 0), (5, 0, 0, 1, 1), (5, 30, 180, 1, 2)])
    assert len(mrf.admissible_intersections(rays, MRFOptions(max_distance=40))) == 0


def test_node_ray_order_and_positions_with_unsorted_cameras():
    # camera ids not in ray order: ray_a < ray_b by ray index, distances follow the rays
    rays = make_rays([(10, 0, 315, 6, 1), (4, -3, 0, 7, 2), (0, 0, 45, 5, 0)])
    nodes = mrf.admissible_intersections(rays, MRFOptions())
    assert pairs_of(nodes) == [(0, 1), (0, 2), (1, 2)]
    np.testing.assert_allclose(nodes.dist_a, [6 * S2, 5 * S2, 7.0], atol=1e-12)
    np.testing.assert_allclose(nodes.dist_b, [9.0, 5 * S2, 4 * S2], atol=1e-12)
    np.testing.assert_allclose(nodes.x, [4.0, 5.0, 4.0], atol=1e-12)
    np.testing.assert_allclose(nodes.y, [6.0, 5.0, 4.0], atol=1e-12)


# --------------------------------------------------------------------------- options

def test_options_defaults():
    o = MRFOptions()
    o.validate()
    assert o.camera_separation_limit == pytest.approx(37.5)
    assert o.unexplained_cost == pytest.approx(0.6)
    MRFOptions(depth_weight=0.5, multiview_weight=0.5).validate()  # sum exactly 1 is allowed
    MRFOptions(icm_iterations=0, min_camera_separation=0.0).validate()
    MRFOptions(depth_weight=0.0, multiview_weight=0.0).validate()  # weights of 0 are allowed
    MRFOptions(max_distance=0.5, max_camera_separation=10.0).validate()  # any positive reach


@pytest.mark.parametrize("kwargs", [
    dict(depth_weight=0.6, multiview_weight=0.5),
    dict(depth_weight=1.2, multiview_weight=0.0),
    dict(depth_weight=-0.1),
    dict(multiview_weight=-0.1),
    dict(max_distance=0.0),
    dict(max_distance=-5.0),
    dict(max_distance=0.0, max_camera_separation=10.0),  # refused for itself, not for the separation
    dict(max_distance=-5.0, max_camera_separation=10.0),
    dict(min_camera_separation=-0.1),
    dict(max_camera_separation=0.5),  # equal to the minimum
    dict(max_camera_separation=0.2),
    dict(max_distance=0.3),  # default separation limit 0.45 < minimum 0.5
    dict(icm_iterations=-1),
])
def test_options_validate_errors(kwargs):
    with pytest.raises(ValueError):
        MRFOptions(**kwargs).validate()


# --------------------------------------------------------------------------- energy

def _three_ray_scene():
    """Ray 0 along y = x from (0, 0), ray 1 along y = 10 − x from (10, 0), ray 2 up x = 4.

    Nodes: (0,1) at (5,5): 5√2, 5√2; (0,2) at (4,4): 4√2, 7; (1,2) at (4,6): 6√2, 9.
    """
    rays = make_rays([(0, 0, 45, 7.0, 0), (10, 0, 315, 7.5, 1), (4, -3, 0, np.nan, 2)])
    nodes = mrf.admissible_intersections(rays, MRFOptions())
    assert pairs_of(nodes) == [(0, 1), (0, 2), (1, 2)]
    np.testing.assert_allclose(nodes.dist_a, [5 * S2, 4 * S2, 6 * S2], atol=1e-12)
    np.testing.assert_allclose(nodes.dist_b, [5 * S2, 7.0, 9.0], atol=1e-12)
    return rays, nodes


ALPHA, BETA = 0.3, 0.1
U = 1 - ALPHA - BETA


@pytest.mark.parametrize("labels, per_ray", [
    ([0, 0, 0], [U, U, U]),
    ([1, 0, 0], [ALPHA * abs(5 * S2 - 7), ALPHA * abs(5 * S2 - 7.5), U]),
    ([1, 1, 0], [ALPHA * (abs(5 * S2 - 7) + abs(4 * S2 - 7)) + BETA * S2,
                 ALPHA * abs(5 * S2 - 7.5), 0.0]),
    ([0, 0, 1], [U, ALPHA * abs(6 * S2 - 7.5), 0.0]),
    # ray 2 has no depth: only its spread 9 − 7 counts
    ([0, 1, 1], [ALPHA * abs(4 * S2 - 7), ALPHA * abs(6 * S2 - 7.5), BETA * 2.0]),
    ([1, 1, 1], [ALPHA * (abs(5 * S2 - 7) + abs(4 * S2 - 7)) + BETA * S2,
                 ALPHA * (abs(5 * S2 - 7.5) + abs(6 * S2 - 7.5)) + BETA * S2, BETA * 2.0]),
])
def test_energy_hand_computed(labels, per_ray):
    rays, nodes = _three_ray_scene()
    opts = MRFOptions(depth_weight=ALPHA, multiview_weight=BETA)
    np.testing.assert_allclose(mrf.ray_costs(rays, nodes, labels, opts), per_ray, atol=1e-12)
    assert mrf.energy(rays, nodes, labels, opts) == pytest.approx(sum(per_ray), abs=1e-12)


def test_energy_with_hand_built_nodes():
    # Nodes given directly: two nodes on ray 0 at 3 and 6 m (depth 4), one on ray 1
    rays = make_rays([(0, 0, 90, 4.0, 0), (3, 5, 180, 5.0, 1), (6, 5, 180, np.nan, 2), (0, 9, 0, 1, 3)])
    nodes = Nodes(ray_a=np.array([0, 0]), ray_b=np.array([1, 2]), dist_a=np.array([3.0, 6.0]),
                  dist_b=np.array([5.0, 5.0]), x=np.array([3.0, 6.0]), y=np.array([0.0, 0.0]))
    opts = MRFOptions()
    e = mrf.energy(rays, nodes, [1, 1], opts)
    # ray 0: 0.2 (1 + 2) + 0.2 (6 − 3); ray 1: 0.2·0; ray 2: no depth, one node: 0; ray 3: 0.6
    assert e == pytest.approx(0.6 + 0.6 + 0.0 + 0.0 + 0.6)


# --------------------------------------------------------------------------- ICM

def _random_scene(seed, n_cameras=40, n_objects=12, size=60.0):
    """Cameras and objects at random; each camera sees objects within 25 m, plus clutter."""
    rng = np.random.default_rng(seed)
    cams = rng.uniform(0, size, (n_cameras, 2))
    objs = rng.uniform(0, size, (n_objects, 2))
    rows = []
    for c, (cx, cy) in enumerate(cams):
        for ox, oy in objs:
            d = math.hypot(ox - cx, oy - cy)
            if 1.0 < d < 25.0:
                b = math.degrees(math.atan2(ox - cx, oy - cy)) + rng.normal(0, 1.0)
                depth = d * math.exp(rng.normal(0, 0.1)) if rng.random() > 0.2 else np.nan
                rows.append((cx, cy, b, depth, c))
        for _ in range(rng.poisson(0.5)):
            rows.append((cx, cy, rng.uniform(0, 360), rng.uniform(2, 25), c))
    rng.shuffle(rows)  # rays of a camera not contiguous
    return make_rays(rows), objs


def test_icm_history_never_increases_and_ends_at_recomputed_energy():
    rays, _ = _random_scene(3)
    opts = MRFOptions(icm_iterations=10, seed=5)
    nodes = mrf.admissible_intersections(rays, opts)
    assert len(nodes) > 100
    labels, history = mrf.icm(rays, nodes, opts)
    assert len(history) == opts.icm_iterations + 1
    assert history[0] == pytest.approx(len(rays) * opts.unexplained_cost)
    for before, after in zip(history, history[1:]):
        assert after <= before + 1e-9
    assert history[-1] < history[0]
    assert labels.dtype == np.uint8 and set(np.unique(labels)) <= {0, 1}
    assert history[-1] == pytest.approx(mrf.energy(rays, nodes, labels, opts), abs=1e-6)


def test_icm_from_given_labels_never_increases():
    rays, _ = _random_scene(4)
    opts = MRFOptions(icm_iterations=5)
    nodes = mrf.admissible_intersections(rays, opts)
    start = np.random.default_rng(0).random(len(nodes)) < 0.5
    labels, history = mrf.icm(rays, nodes, opts, labels=start)
    assert history[0] == pytest.approx(mrf.energy(rays, nodes, start, opts))
    assert all(b <= a + 1e-9 for a, b in zip(history, history[1:]))
    assert history[-1] == pytest.approx(mrf.energy(rays, nodes, labels, opts), abs=1e-6)


def test_icm_same_seed_same_labels():
    rays, _ = _random_scene(5)
    nodes = mrf.admissible_intersections(rays, MRFOptions())
    a, ha = mrf.icm(rays, nodes, MRFOptions(seed=11))
    b, hb = mrf.icm(rays, nodes, MRFOptions(seed=11))
    np.testing.assert_array_equal(a, b)
    assert ha == hb
    c, _ = mrf.icm(rays, nodes, MRFOptions(seed=12))
    assert not np.array_equal(a, c)  # the seed is actually used


def test_icm_zero_iterations_and_no_nodes():
    rays = make_rays([(0, 0, 0, 1, 0), (5, 0, 0, 1, 1)])
    nodes = mrf.admissible_intersections(rays, MRFOptions())
    labels, history = mrf.icm(rays, nodes, MRFOptions())
    assert len(labels) == 0 and history == [pytest.approx(1.2)]
    rays, nodes = _three_ray_scene()
    labels, history = mrf.icm(rays, nodes, MRFOptions(icm_iterations=0), labels=[1, 0, 1])
    np.testing.assert_array_equal(labels, [1, 0, 1])
    assert len(history) == 1
    # one sweep: the energy before and after it
    _, history = mrf.icm(rays, nodes, MRFOptions(icm_iterations=1), labels=[1, 0, 1])
    assert len(history) == 2 and history[1] <= history[0]


@pytest.mark.parametrize("excess, expected", [(0.02, 0), (-0.02, 1)])
def test_icm_keeps_a_flip_only_if_energy_does_not_increase(excess, expected):
    """One node, 5√2 m along both rays. Off: 2 × 0.6 = 1.2. On: 0.2 (|5√2 − d0| + |5√2 − d1|),
    set to 1.2 + excess with d0 = d1 = 5√2 + (1.2 + excess) / 0.4."""
    d = 5 * S2 + (1.2 + excess) / 0.4
    rays = make_rays([(0, 0, 45, d, 0), (10, 0, 315, d, 1)])
    opts = MRFOptions()
    nodes = mrf.admissible_intersections(rays, opts)
    assert len(nodes) == 1
    assert mrf.energy(rays, nodes, [1], opts) == pytest.approx(1.2 + excess)
    for start in ([0], [1]):
        labels, history = mrf.icm(rays, nodes, opts, labels=start)
        assert labels.tolist() == [expected]
        assert history[-1] == pytest.approx(min(1.2, 1.2 + excess))


def _rays_at(cams, objs, depth=True):
    rows = []
    for c, (cx, cy) in enumerate(cams):
        for ox, oy in objs:
            b = math.degrees(math.atan2(ox - cx, oy - cy)) % 360
            rows.append((cx, cy, b, math.hypot(ox - cx, oy - cy) if depth else np.nan, c))
    return make_rays(rows)


def test_icm_three_cameras_one_object():
    cams = [(0.0, 0.0), (10.0, 0.0), (5.0, -8.0)]
    rays = _rays_at(cams, [(5.0, 5.0)])
    opts = MRFOptions()
    nodes = mrf.admissible_intersections(rays, opts)
    assert len(nodes) == 3
    np.testing.assert_allclose(np.hypot(nodes.x - 5, nodes.y - 5), 0, atol=1e-9)
    for seed in range(5):
        opts.seed = seed
        labels, history = mrf.icm(rays, nodes, opts)
        # every ray explained by a node at the object, at no cost
        assert labels.sum() >= 2
        explained = set(nodes.ray_a[labels == 1]) | set(nodes.ray_b[labels == 1])
        assert explained == {0, 1, 2}
        assert history[-1] == pytest.approx(0.0, abs=1e-9)
        assert history[0] == pytest.approx(3 * opts.unexplained_cost)


def test_icm_two_objects_ghosts_stay_off():
    """Three cameras, two objects: rays also cross at 'ghost' points where no object is;
    with depths, the nodes switched on are those at the objects."""
    objs = [(5.0, 5.0), (12.0, 9.0)]
    rays = _rays_at([(0.0, 0.0), (10.0, 0.0), (5.0, -8.0)], objs)
    opts = MRFOptions()
    nodes = mrf.admissible_intersections(rays, opts)
    near = np.min([np.hypot(nodes.x - ox, nodes.y - oy) for ox, oy in objs], axis=0) < 1e-6
    assert near.sum() == 6 and (~near).sum() >= 3  # 3 camera pairs × 2 objects, plus ghosts
    for seed in range(6):
        opts.seed = seed
        labels, history = mrf.icm(rays, nodes, opts)
        on = labels == 1
        assert on.any() and np.all(near[on])
        explained = set(nodes.ray_a[on]) | set(nodes.ray_b[on])
        assert explained == set(range(len(rays)))
        assert history[-1] == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------- brute force

def _brute_camera_pairs(rays, opts):
    cx, cy = rays.camera_positions()
    out = set()
    for i, j in itertools.combinations(range(len(cx)), 2):
        d = math.hypot(cx[i] - cx[j], cy[i] - cy[j])
        if opts.min_camera_separation <= d <= opts.camera_separation_limit:
            out.add((i, j))
    return out


def _brute_nodes(rays, opts):
    """All ray pairs, each intersection solved as a 2 × 2 linear system."""
    cx, cy = rays.camera_positions()
    out = {}
    for a, b in itertools.combinations(range(len(rays)), 2):
        ca, cb = rays.camera[a], rays.camera[b]
        if ca == cb:
            continue
        sep = math.hypot(cx[ca] - cx[cb], cy[ca] - cy[cb])
        if not opts.min_camera_separation <= sep <= opts.camera_separation_limit:
            continue
        m = np.array([[rays.dx[a], -rays.dx[b]], [rays.dy[a], -rays.dy[b]]])
        if abs(np.linalg.det(m)) < 1e-6:
            continue
        ta, tb = np.linalg.solve(m, [rays.x[b] - rays.x[a], rays.y[b] - rays.y[a]])
        if 0 < ta <= opts.max_distance and 0 < tb <= opts.max_distance:
            out[(a, b)] = (ta, tb)
    return out


def _camera_scene(seed, n_cameras=60):
    """Random cameras (some pairs closer than 0.5 m), 1 to 4 random rays each, shuffled."""
    rng = np.random.default_rng(seed)
    cams = rng.uniform(0, 70, (n_cameras, 2))
    cams[1::7] = cams[0::7][: len(cams[1::7])] + rng.uniform(-0.3, 0.3, (len(cams[1::7]), 2))
    rows = []
    for c, (x, y) in enumerate(cams):
        for _ in range(rng.integers(1, 5)):
            rows.append((x, y, rng.uniform(0, 360), rng.uniform(2, 25), c))
    order = rng.permutation(len(rows))
    return make_rays([rows[i] for i in order])


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("opts", [MRFOptions(), MRFOptions(max_distance=15.0, min_camera_separation=2.0),
                                  MRFOptions(max_camera_separation=10.0)])
def test_candidate_camera_pairs_match_brute_force(seed, opts):
    rays = _camera_scene(seed)
    pairs = mrf.candidate_camera_pairs(rays, opts)
    assert pairs.shape[1] == 2 and np.all(pairs[:, 0] < pairs[:, 1])
    got = set(map(tuple, pairs.tolist()))
    assert len(got) == len(pairs)
    expected = _brute_camera_pairs(rays, opts)
    assert len(expected) > 10
    assert got == expected
    # sorted lexicographically
    assert pairs.tolist() == sorted(pairs.tolist())


def _check_nodes_equal_brute(rays, opts, nodes):
    expected = _brute_nodes(rays, opts)
    got = pairs_of(nodes)
    assert len(got) == len(set(got))
    assert set(got) == set(expected)
    assert got == sorted(got)
    for k, (a, b) in enumerate(got):
        ta, tb = expected[(a, b)]
        assert nodes.dist_a[k] == pytest.approx(ta, abs=1e-9)
        assert nodes.dist_b[k] == pytest.approx(tb, abs=1e-9)
        assert nodes.x[k] == pytest.approx(rays.x[a] + ta * rays.dx[a], abs=1e-9)
        assert nodes.y[k] == pytest.approx(rays.y[a] + ta * rays.dy[a], abs=1e-9)
        assert nodes.x[k] == pytest.approx(rays.x[b] + tb * rays.dx[b], abs=1e-6)
        assert nodes.y[k] == pytest.approx(rays.y[b] + tb * rays.dy[b], abs=1e-6)
    return expected


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_admissible_intersections_match_brute_force(seed):
    rays = _camera_scene(seed)
    opts = MRFOptions()
    nodes = mrf.admissible_intersections(rays, opts)
    expected = _check_nodes_equal_brute(rays, opts, nodes)
    assert len(expected) > 50


def test_admissible_intersections_in_small_chunks_match_brute_force(monkeypatch):
    """The chunked pair loop (normally 2^20 ray pairs a chunk) gives the same nodes when a
    chunk holds only a few camera pairs, or a single one larger than the chunk."""
    rays = _camera_scene(7)
    opts = MRFOptions()
    full = mrf.admissible_intersections(rays, opts)
    for chunk in (1, 5, 37):
        monkeypatch.setattr(mrf, "_PAIR_CHUNK", chunk)
        seen = []
        nodes = mrf.admissible_intersections(rays, opts, progress=seen.append)
        _check_nodes_equal_brute(rays, opts, nodes)
        np.testing.assert_array_equal(nodes.ray_a, full.ray_a)
        np.testing.assert_array_equal(nodes.ray_b, full.ray_b)
        assert len(seen) > 1 and seen == sorted(seen) and seen[-1] == pytest.approx(1.0)


# --------------------------------------------------------------------------- progress

def test_progress_false_cancels_intersections():
    rays = _camera_scene(0)
    with pytest.raises(Cancelled):
        mrf.admissible_intersections(rays, MRFOptions(), progress=lambda f: False)
    # None (or anything but False) goes on
    nodes = mrf.admissible_intersections(rays, MRFOptions(), progress=lambda f: None)
    assert len(nodes) > 0


def test_progress_false_cancels_icm():
    rays, _ = _random_scene(3)
    opts = MRFOptions()
    nodes = mrf.admissible_intersections(rays, opts)
    with pytest.raises(Cancelled):
        mrf.icm(rays, nodes, opts, progress=lambda f: False)
    seen = []
    mrf.icm(rays, nodes, opts, progress=lambda f: seen.append(f) or True)
    assert seen and seen[-1] == pytest.approx(1.0) and all(0 <= f <= 1 for f in seen)
