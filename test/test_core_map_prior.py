"""The OpenStreetMap map prior of core.map_prior (method step 5) on hand cases: kernel weights
W(x), the W-weighted refinement of objects, the heat-map grid and the dedupe of map nodes.

Hand values: a node μ of kernel σ adds exp(−d²/2σ²) to the kernel sum at a place d metres away
when d ≤ cutoff·σ (4σ by default), and W = 1 − min(1, sum)."""
import math

import numpy as np
import pytest

from street_asset_geotagger.core import map_prior as mp
from street_asset_geotagger.core.map_prior import Grid, MapPrior
from street_asset_geotagger.core.progress import Cancelled


def _road(x0, x1, y, step=5.0, sigma=2.0):
    """An east-west road centre line at `y`, densified to a node every `step` metres."""
    x = np.arange(x0, x1 + 1e-9, step)
    return x, np.full(len(x), float(y)), np.full(len(x), sigma)


def _prior(*parts):
    return MapPrior(np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                    np.concatenate([p[2] for p in parts]))


# --------------------------------------------------------------------------- weight()

def test_weight_zero_on_dense_road_line():
    prior = _prior(_road(-100.0, 100.0, 0.0))
    # at a node: 1 + 2·exp(−25/8) = 1.0879 ≥ 1 → W = 0 exactly
    np.testing.assert_allclose(mp.kernel_sum(prior, [0.0], [0.0]), [1.0 + 2 * math.exp(-25 / 8)])
    assert mp.weight(prior, [0.0, 5.0, -35.0], [0.0, 0.0, 0.0]).tolist() == [0.0, 0.0, 0.0]
    # the line between nodes: the sum dips to its minimum half-way between two nodes, where the
    # nodes at ±2.5 m and ±7.5 m (≤ 8 m) count: 2·exp(−6.25/8) + 2·exp(−56.25/8) = 0.91743
    xs = np.linspace(-20.0, 20.0, 161)  # every 0.25 m, nodes and midpoints included
    w = mp.weight(prior, xs, np.zeros_like(xs))
    assert w.max() == pytest.approx(0.0825656238, abs=1e-9)
    assert w[np.isclose(np.mod(xs, 5.0), 2.5)] == pytest.approx(0.0825656238, abs=1e-9)
    assert np.all(w < 0.1)
    # 1 m from a node: exp(−1/8) + exp(−16/8) + exp(−36/8) + exp(−49/8) = 1.031 → W = 0
    near = mp.weight(prior, [-1.0, 1.0, 4.0, 6.0, 9.0, 0.5], np.zeros(6))
    assert np.all(near < 0.05)
    assert near[:5].tolist() == [0.0] * 5
    # averaged along the line the sum is the integral of the kernel per node spacing,
    # σ√(2π)/5 = 1.0027
    s = mp.kernel_sum(prior, np.linspace(-20.0, 20.0, 4001)[:-1], np.zeros(4000))
    assert s.mean() == pytest.approx(2.0 * math.sqrt(2 * math.pi) / 5.0, rel=1e-3)


def test_weight_one_far_from_every_node():
    prior = _prior(_road(-100.0, 100.0, 0.0))
    xs = np.linspace(-50.0, 50.0, 41)
    w = mp.weight(prior, xs, np.full_like(xs, 10.0))  # 10 m = 5σ from the line: nothing counts
    assert np.all(w > 0.999)
    assert np.all(w == 1.0)
    # 7 m from the line (within 4σ) the nearest node does count: W < 1
    assert np.all(mp.weight(prior, xs, np.full_like(xs, 7.0)) < 1.0)


def test_weight_single_node_hand_value():
    prior = MapPrior([10.0], [20.0], [2.0])
    # (11.5, 22): d² = 1.5² + 2² = 6.25 → W = 1 − exp(−6.25/8) = 0.5421666382
    w = mp.weight(prior, [11.5], [22.0])
    assert w[0] == pytest.approx(1.0 - math.exp(-6.25 / 8.0), rel=1e-12)
    assert w[0] == pytest.approx(0.5421666382, abs=1e-9)
    # symmetric places around the node have the same W
    w4 = mp.weight(prior, [8.5, 11.5, 8.5, 10.0 + 2.5], [18.0, 18.0, 22.0, 20.0])
    np.testing.assert_allclose(w4, 1.0 - math.exp(-6.25 / 8.0), rtol=1e-12)
    # right on the node: exp(0) = 1 → W = 0
    assert mp.weight(prior, [10.0], [20.0])[0] == 0.0


def test_weight_keeps_the_input_shape():
    prior = MapPrior([0.0], [0.0], [2.0])
    x = np.array([[1.0, 2.0, 3.0], [0.0, 20.0, -1.0]])
    w = mp.weight(prior, x, np.zeros_like(x))
    assert w.shape == (2, 3)
    np.testing.assert_allclose(w, 1.0 - np.exp(-x ** 2 / 8.0) * (np.abs(x) <= 8.0), rtol=1e-12)


def test_weight_cutoff_ignores_far_nodes():
    sigma = 2.0
    beyond = MapPrior([4.01 * sigma], [0.0], [sigma])
    within = MapPrior([3.99 * sigma], [0.0], [sigma])
    assert mp.weight(beyond, [0.0], [0.0])[0] == 1.0
    assert mp.kernel_sum(beyond, [0.0], [0.0])[0] == 0.0
    w = mp.weight(within, [0.0], [0.0])[0]
    assert w < 1.0
    assert w == pytest.approx(1.0 - math.exp(-3.99 ** 2 / 2.0), rel=1e-12)  # 0.9996508643
    # a wider cut-off takes the 4.01σ node in
    assert mp.weight(beyond, [0.0], [0.0], cutoff=5.0)[0] == pytest.approx(
        1.0 - math.exp(-4.01 ** 2 / 2.0), rel=1e-12)


def test_weight_mixed_sigma_groups_use_their_own_sigma_and_cutoff():
    # a road node (σ 2 m) at the origin and a building node (σ 1 m) at (6, 0)
    prior = MapPrior([0.0, 6.0], [0.0, 0.0], [2.0, 1.0])
    # at (3, 0): road exp(−9/8) + building exp(−9/2) = 0.33576 → W = 0.6642385361
    w = mp.weight(prior, [3.0], [0.0])[0]
    assert w == pytest.approx(1.0 - math.exp(-9 / 8) - math.exp(-4.5), rel=1e-12)
    assert w == pytest.approx(0.6642385361, abs=1e-9)
    # 5 m west of the road node (≤ 8 m) counts; 5 m east of the building node (> 4 m) does not
    assert mp.weight(prior, [-5.0], [0.0])[0] == pytest.approx(1.0 - math.exp(-25 / 8), rel=1e-12)
    assert mp.weight(prior, [11.0], [0.0])[0] == 1.0
    # 3.5 m north of the building node: within its 4 m cut-off, with its own σ 1 m;
    # the road node is √(36 + 12.25) = 6.95 m away, within its 8 m
    w = mp.weight(prior, [6.0], [3.5])[0]
    assert w == pytest.approx(1.0 - math.exp(-3.5 ** 2 / 2) - math.exp(-(36 + 12.25) / 8), rel=1e-12)


def test_weight_always_in_unit_interval():
    rng = np.random.default_rng(3)
    n = 400
    prior = MapPrior(rng.uniform(0, 50, n), rng.uniform(0, 50, n), rng.choice([1.0, 2.0, 0.5], n))
    x, y = rng.uniform(-10, 60, (2, 5000))
    w = mp.weight(prior, x, y)
    assert np.all((w >= 0.0) & (w <= 1.0))
    assert np.any(w == 0.0)  # saturated sums are clipped, not negative
    assert np.any(w == 1.0)  # places beyond every cut-off
    assert np.any((w > 0.0) & (w < 1.0))


def test_weight_empty_prior_is_one_everywhere():
    prior = MapPrior([], [], [])
    assert len(prior) == 0
    x = np.linspace(-5, 5, 12).reshape(3, 4)
    w = mp.weight(prior, x, x)
    assert w.shape == (3, 4) and np.all(w == 1.0)
    assert mp.weight(prior, [], []).shape == (0,)


def test_map_prior_rejects_non_positive_sigma():
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError):
            MapPrior([0.0, 1.0], [0.0, 1.0], [2.0, bad])
    with pytest.raises(ValueError):
        MapPrior([0.0], [0.0], 0.0)
    prior = MapPrior([0.0, 1.0, 2.0], [0.0, 0.0, 0.0], 2.0)  # a scalar σ is broadcast
    assert prior.sigma.tolist() == [2.0, 2.0, 2.0]


# --------------------------------------------------------------------------- refine_objects()

def test_refine_object_straddling_a_road_moves_off_the_line():
    prior = _prior(_road(-50.0, 50.0, 0.0))
    # sites 2 m south and 3 m north of the node at x = 0 (nodes at ±5 m count too):
    # W(0,−2) = 1 − exp(−4/8) − 2exp(−29/8) = 0.3401711456
    # W(0, 3) = 1 − exp(−9/8) − 2exp(−34/8) = 0.6468190648
    r = mp.refine_objects(prior, [0.0, 0.0], [-2.0, 3.0], [0, 0], 1)
    wa, wb = 0.3401711456, 0.6468190648
    np.testing.assert_allclose(r.site_weight, [wa, wb], atol=1e-9)
    assert r.unweighted_y[0] == pytest.approx(0.5)
    assert r.y[0] == pytest.approx((wa * -2.0 + wb * 3.0) / (wa + wb), abs=1e-8)  # 1.2767248
    assert r.y[0] > r.unweighted_y[0]  # towards the side with the higher W, away from y = 0
    assert r.x[0] == 0.0
    assert r.shift_m[0] == pytest.approx(1.2767248245 - 0.5, abs=1e-8)
    assert not r.zero_weight[0]
    assert r.weight_sum[0] == pytest.approx(wa + wb, abs=1e-9)


def test_refine_equal_weights_keep_the_mean():
    prior = MapPrior([0.0], [0.0], [2.0])
    # both sites 3 m from the single node: the same W; an object far from it: W = 1
    r = mp.refine_objects(prior, [3.0, 0.0, 40.0, 44.0], [0.0, 3.0, 40.0, 46.0], [0, 0, 1, 1], 2)
    np.testing.assert_allclose(r.x, [1.5, 42.0], atol=1e-12)
    np.testing.assert_allclose(r.y, [1.5, 43.0], atol=1e-12)
    np.testing.assert_allclose(r.shift_m, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(r.weight_sum, [2 * (1 - math.exp(-9 / 8)), 2.0], rtol=1e-12)


def test_refine_weighted_mean_hand_case():
    prior = MapPrior([0.0], [0.0], [2.0])
    # site A (2, 0): W = 1 − exp(−1/2) = 0.3934693403; site B (10, 4): beyond 8 m, W = 1
    r = mp.refine_objects(prior, [2.0, 10.0], [0.0, 4.0], [0, 0], 1)
    wa = 1.0 - math.exp(-0.5)
    assert r.x[0] == pytest.approx((wa * 2.0 + 10.0) / (wa + 1.0), rel=1e-12)
    assert r.x[0] == pytest.approx(7.7410663936, abs=1e-9)
    assert r.y[0] == pytest.approx(4.0 / (wa + 1.0), rel=1e-12)  # 2.8705…
    assert r.unweighted_x[0] == 6.0 and r.unweighted_y[0] == 2.0
    assert r.shift_m[0] == pytest.approx(math.hypot(r.x[0] - 6.0, r.y[0] - 2.0), rel=1e-12)
    np.testing.assert_allclose(r.site_weight, [wa, 1.0], rtol=1e-12)


def test_refine_all_zero_weight_keeps_unweighted_mean_and_flags():
    prior = _prior(_road(-50.0, 50.0, 0.0))
    # object 0: two sites on road nodes (W = 0); object 1: one site on a node, one far away
    r = mp.refine_objects(prior, [0.0, 5.0, 10.0, 10.0], [0.0, 0.0, 0.0, 20.0], [0, 0, 1, 1], 2)
    assert r.zero_weight.tolist() == [True, False]
    assert r.weight_sum[0] == 0.0
    assert (r.x[0], r.y[0]) == (2.5, 0.0)
    assert (r.unweighted_x[0], r.unweighted_y[0]) == (2.5, 0.0)
    assert r.shift_m[0] == 0.0
    assert np.all(np.isfinite([r.x, r.y]))
    # object 1: the site on the road has no weight, the object goes all the way to the other
    assert (r.x[1], r.y[1]) == pytest.approx((10.0, 20.0))
    assert r.shift_m[1] == pytest.approx(10.0)


def test_refine_shift_is_distance_between_means():
    rng = np.random.default_rng(5)
    prior = _prior(_road(-50.0, 50.0, 0.0), _road(-50.0, 50.0, 12.0, sigma=1.0))
    n_obj = 30
    obj = np.repeat(np.arange(n_obj), 4)
    cx, cy = rng.uniform(-30, 30, n_obj), rng.uniform(-3, 15, n_obj)
    sx = cx[obj] + rng.normal(0, 1.5, len(obj))
    sy = cy[obj] + rng.normal(0, 1.5, len(obj))
    r = mp.refine_objects(prior, sx, sy, obj, n_obj)
    np.testing.assert_allclose(r.shift_m, np.hypot(r.x - r.unweighted_x, r.y - r.unweighted_y))
    np.testing.assert_allclose(r.unweighted_x, sx.reshape(n_obj, 4).mean(axis=1))
    w = mp.weight(prior, sx, sy).reshape(n_obj, 4)
    ok = w.sum(axis=1) > 0
    np.testing.assert_allclose(r.x[ok], (w * sx.reshape(n_obj, 4)).sum(1)[ok] / w.sum(1)[ok])
    assert np.any(r.shift_m > 0.01)


def test_refine_ignores_sites_without_object():
    prior = MapPrior([0.0], [0.0], [2.0])
    x = [20.0, 1000.0, 24.0, -500.0]
    y = [0.0, 1000.0, 0.0, 3.0]
    r = mp.refine_objects(prior, x, y, [0, -1, 0, -1], 1)
    assert (r.x[0], r.y[0]) == (22.0, 0.0)
    assert (r.unweighted_x[0], r.unweighted_y[0]) == (22.0, 0.0)
    assert len(r.x) == 1
    assert np.isnan(r.site_weight[[1, 3]]).all()
    assert r.site_weight[[0, 2]].tolist() == [1.0, 1.0]


def test_refine_object_without_site_raises():
    prior = MapPrior([0.0], [0.0], [2.0])
    with pytest.raises(ValueError):
        mp.refine_objects(prior, [1.0, 2.0], [1.0, 2.0], [0, 2], 3)  # object 1 has no site
    with pytest.raises(ValueError):
        mp.refine_objects(prior, [1.0, 2.0], [1.0, 2.0], [0, -1], 2)  # object 1's site is noise
    with pytest.raises(ValueError, match="beyond"):
        mp.refine_objects(prior, [1.0, 2.0], [1.0, 2.0], [0, 1], 1)  # object 1 of only 1
    # one site an object is enough: it stays at its site
    r = mp.refine_objects(prior, [10.0, 20.0], [1.0, 2.0], [0, 1], 2)
    assert r.x.tolist() == [10.0, 20.0] and r.y.tolist() == [1.0, 2.0]


def test_kernel_sum_and_gradient_against_finite_differences():
    # two kernels of σ 2 m and one of σ 5 m; points near them, one beyond every cutoff: the
    # gradient is the central difference of kernel_sum (step 1 mm: error ~ step² × the third
    # derivative, below 1e-6)
    prior = MapPrior([0.0, 6.0, -3.0], [0.0, 1.0, 8.0], [2.0, 2.0, 5.0])
    x = np.array([1.0, 4.5, -2.0, 0.3, 300.0])
    y = np.array([0.5, -1.0, 6.0, 3.0, 300.0])
    k, kx, ky = mp.kernel_sum_and_gradient(prior, x, y)
    np.testing.assert_allclose(k, mp.kernel_sum(prior, x, y), rtol=1e-12)
    h = 1e-3
    fx = (mp.kernel_sum(prior, x + h, y) - mp.kernel_sum(prior, x - h, y)) / (2 * h)
    fy = (mp.kernel_sum(prior, x, y + h) - mp.kernel_sum(prior, x, y - h)) / (2 * h)
    np.testing.assert_allclose(kx, fx, atol=1e-6)
    np.testing.assert_allclose(ky, fy, atol=1e-6)
    assert k[-1] == kx[-1] == ky[-1] == 0.0 and np.all(np.abs(kx[:-1]) + np.abs(ky[:-1]) > 1e-3)
    # a scalar point, an empty prior, no points
    k1, kx1, ky1 = mp.kernel_sum_and_gradient(prior, 1.0, 0.5)
    assert (k1[0], kx1[0], ky1[0]) == (k[0], kx[0], ky[0])
    empty = mp.kernel_sum_and_gradient(MapPrior([], [], []), [0.0, 1.0], [0.0, 1.0])
    assert all(a.tolist() == [0.0, 0.0] for a in empty)
    assert all(len(a) == 0 for a in mp.kernel_sum_and_gradient(prior, [], []))
    assert mp.kernel_sum(prior, np.empty((0, 3)), np.empty((0, 3))).shape == (0, 3)


# --------------------------------------------------------------------------- Grid, heat_grid()

def test_grid_covering_size_and_geotransform():
    g = Grid.covering(100.0, 200.0, 110.5, 203.2, 0.5)
    # 10.5 / 0.5 = 21 columns; 3.2 / 0.5 = 6.4 → 7 rows, so the top edge is 200 + 7·0.5
    assert (g.width, g.height) == (21, 7)
    assert (g.x0, g.y1, g.cell) == (100.0, 203.5, 0.5)
    assert g.geotransform == (100.0, 0.5, 0.0, 203.5, 0.0, -0.5)
    k = Grid.covering(0.0, 0.0, 1000.0, 1000.0, 0.25)
    assert (k.width, k.height, k.y1) == (4000, 4000, 1000.0)


def _centres(grid):
    cx = grid.x0 + (np.arange(grid.width) + 0.5) * grid.cell
    cy = grid.y1 - (np.arange(grid.height) + 0.5) * grid.cell
    return np.meshgrid(cx, cy)  # row 0 at the top


def test_heat_grid_equals_weight_at_cell_centres():
    rng = np.random.default_rng(11)
    roads = [_road(-20.0, 90.0, 10.0), _road(-20.0, 90.0, 47.3)]
    ns = (np.arange(-20.0, 70.0, 5.0))
    roads.append((np.full(len(ns), 31.7), ns, np.full(len(ns), 2.0)))  # a north-south road
    nb = 600
    buildings = (rng.uniform(-10, 80, nb), rng.uniform(-10, 60, nb), np.full(nb, 1.0))
    prior = _prior(*roads, buildings)
    grid = Grid.covering(3.1, -2.2, 63.1, 51.0, 0.25)  # 240 × 213 cells, nodes off the grid too
    heat = mp.heat_grid(prior, grid)
    assert heat.shape == (grid.height, grid.width) and heat.dtype == np.float32
    cx, cy = _centres(grid)
    idx = rng.choice(heat.size, 400, replace=False)
    w = mp.weight(prior, cx.ravel()[idx], cy.ravel()[idx])
    assert np.max(np.abs(heat.ravel()[idx] - w)) < 1e-6
    assert np.any(w == 0.0) and np.any(w == 1.0) and np.any((w > 0.01) & (w < 0.99))
    # and on every cell, with a cell size that does not divide σ
    grid = Grid.covering(3.1, -2.2, 63.1, 51.0, 0.37)
    cx, cy = _centres(grid)
    full = mp.weight(prior, cx, cy)
    assert np.max(np.abs(mp.heat_grid(prior, grid) - full)) < 1e-6


def test_heat_grid_nodes_outside_the_grid_contribute():
    grid = Grid.covering(0.0, 0.0, 10.0, 10.0, 1.0)
    prior = MapPrior([-3.0], [5.0], [2.0])
    heat = mp.heat_grid(prior, grid)
    # row 4 has centres at y = 5.5; column c at x = c + 0.5: d² = (c + 3.5)² + 0.25
    assert heat[4, 0] == pytest.approx(1.0 - math.exp(-12.5 / 8), abs=1e-7)  # 0.7903886
    assert heat[4, 4] == pytest.approx(1.0 - math.exp(-56.5 / 8), abs=1e-7)  # d = 7.52 m ≤ 8
    assert heat[4, 5] == 1.0  # d = 8.51 m > 8
    assert heat[4, 0] < 0.8 and heat[4, 4] < 1.0
    far = mp.heat_grid(MapPrior([-9.0], [5.0], [2.0]), grid)  # 9.5 m from every centre
    assert np.all(far == 1.0)
    assert np.all(mp.heat_grid(MapPrior([], [], []), grid) == 1.0)


def test_heat_grid_progress_and_cancel():
    prior = _prior(_road(0.0, 100.0, 5.0), _road(0.0, 100.0, 15.0, sigma=1.0))
    grid = Grid.covering(0.0, 0.0, 100.0, 20.0, 0.5)
    seen = []
    mp.heat_grid(prior, grid, progress=lambda f: seen.append(f))
    assert seen and seen[-1] == pytest.approx(1.0)
    assert all(a <= b for a, b in zip(seen, seen[1:]))
    with pytest.raises(Cancelled):
        mp.heat_grid(prior, grid, progress=lambda f: False)


def test_bad_grids_raise():
    for cell in (0.0, -0.25, np.nan):
        with pytest.raises(ValueError):
            Grid.covering(0.0, 0.0, 10.0, 10.0, cell)
    for extent in ((0.0, 0.0, 0.0, 10.0), (0.0, 0.0, 10.0, 0.0), (5.0, 0.0, 1.0, 10.0),
                   (0.0, 5.0, 10.0, 1.0)):
        with pytest.raises(ValueError):
            Grid.covering(*extent, 0.25)


# --------------------------------------------------------------------------- dedupe_nodes()

def test_dedupe_nodes_ring_and_junction():
    # a closed ring (the closing vertex repeats the first), then a way starting at the ring's
    # corner (10, 0): the junction node appears twice; (20, 0) and a node 5 cm away are distinct
    x = [0.0, 10.0, 10.0, 0.0, 0.0, 10.0, 20.0, 20.05, 20.0]
    y = [0.0, 0.0, 10.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    keep = mp.dedupe_nodes(x, y)
    assert keep.tolist() == [0, 1, 2, 3, 6, 7]  # the first of each coincident set, in order
    # float noise from two ways' transforms is still the same node
    keep = mp.dedupe_nodes([5.0, 3.0, 5.0 + 1e-9, 3.0 - 1e-9], [7.0, 1.0, 7.0, 1.0])
    assert keep.tolist() == [0, 1]
    assert mp.dedupe_nodes([1.0, 2.0, 3.0], [0.0, 0.0, 0.0]).tolist() == [0, 1, 2]


def test_dedupe_nodes_merges_nodes_within_tolerance_across_rounding_boundary():
    keep = mp.dedupe_nodes([0.00499, 0.00501], [0.0, 0.0])  # 0.02 mm apart, tolerance 10 mm
    assert keep.tolist() == [0]
