"""core.multiview: greedy multi-view track formation, its least-squares fit, the noise
estimate, the map prior inside the fit; and the simulation's real-survey knobs."""
import numpy as np
import pytest
from scipy.optimize import least_squares

from street_asset_geotagger.core import multiview as M
from street_asset_geotagger.core import synthetic, triangulation
from street_asset_geotagger.core.geodesy import LocalFrame
from street_asset_geotagger.core.map_prior import MapPrior, kernel_sum, kernel_sum_and_gradient
from street_asset_geotagger.core.rays import Rays, camera_index, rays_from_detections
from street_asset_geotagger.core.uncertainty import UncertaintyOptions

#: Objects beside a 200 m street along x (local metres), cameras every 4 m on its axis.
OBJECTS = np.array([(10.0, 6.0), (35.0, -5.0), (60.0, 7.0), (85.0, -6.0), (110.0, 5.0), (135.0, -7.0),
                    (160.0, 6.0), (185.0, -5.0)]) - (100.0, 0.0)
CAMERAS = np.column_stack([np.arange(0.0, 201.0, 4.0) - 100.0, np.zeros(51)])
FRAME = LocalFrame(-6.26, 53.35)


def _scene(seed=1, objects=OBJECTS, drive=None, **sim):
    clon, clat = FRAME.to_lonlat(CAMERAS[:, 0], CAMERAS[:, 1])
    olon, olat = FRAME.to_lonlat(objects[:, 0], objects[:, 1])
    options = synthetic.SimulationOptions(seed=seed, **{"miss_rate": 0.0, "false_per_camera": 0.0, **sim})
    return synthetic.simulate_detections(clon, clat, olon, olat, options, camera_drive=drive)


def _run(det, bearing=1.0, camera=0.5, depth=0.15, **kwargs):
    noise = UncertaintyOptions(bearing_sd_deg=bearing, camera_sd_m=camera, depth_sd_fraction=depth)
    return triangulation.triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, method="multiview",
                                     uncertainty=noise, **kwargs)


def _found(result):
    x, y = FRAME.to_local(*result.objects_lonlat())
    return np.column_stack([x, y])


def _nearest(found, truth):
    return np.array([np.min(np.hypot(*(found - t).T)) for t in truth])


def test_one_asset_per_object_placed_by_all_its_rays():
    det = _scene(bearing_sd_deg=1.0, depth_sd_fraction=0.15, gps_sd_m=0.5)
    res = _run(det)
    found = _found(res)
    assert len(found) == len(OBJECTS)  # no fragments, no ghosts: every object once
    # per-axis sd ≈ √(σc² + (t σb)²)/√(k/2) ≈ √(0.25 + 0.03)/√5 ≈ 0.24 m with k ≈ 10 cameras: 4 sd = 1.0 m
    assert _nearest(found, OBJECTS).max() < 1.0
    mv = res.multiview
    # every ray of an object within range is used once, and no asset holds two rays of one camera
    seen = np.bincount(det.object, minlength=len(OBJECTS))
    assert mv.n_rays.sum() >= 0.9 * seen.sum()
    assert np.array_equal(mv.n_rays, mv.n_views)
    member = mv.ray_asset >= 0
    assert len(set(zip(mv.ray_asset[member], res.rays.camera[member]))) == member.sum()
    # under the true noise the residuals are about 1 in units of the noise (χ²/terms)
    assert 0.3 < np.median(mv.residual) < 1.5
    # NODES: one per asset, a pair of its own rays of two cameras; sites on their rays
    assert len(res.nodes) == len(found)
    assert np.all(mv.ray_asset[res.nodes.ray_a] == mv.ray_asset[res.nodes.ray_b])
    assert np.all(res.rays.camera[res.nodes.ray_a] != res.rays.camera[res.nodes.ray_b])
    assert np.array_equal(res.node_object, mv.ray_asset[res.nodes.ray_a])


def test_false_detections_make_no_assets_and_misses_lose_none():
    det = _scene(seed=3, bearing_sd_deg=1.0, depth_sd_fraction=0.15, gps_sd_m=0.5, miss_rate=0.2, false_rate=0.2)
    # the false rate is a share of all detections (over seeds: Poisson counts of a few per camera)
    share = np.mean([np.mean(_scene(seed=k, miss_rate=0.2, false_rate=0.2).object < 0) for k in range(8)])
    assert share == pytest.approx(0.2, abs=0.04)
    res = _run(det)
    found = _found(res)
    assert len(OBJECTS) <= len(found) <= len(OBJECTS) + 1  # a fifth of all rays false: at most one ghost
    assert _nearest(found, OBJECTS).max() < 1.0
    # false rays (random bearings) rarely fit an object: at most a few are taken in
    assert np.mean(det.object[res.multiview.ray_asset >= 0] < 0) < 0.05


def test_classes_never_mix():
    det = _scene(bearing_sd_deg=0.5, depth_sd_fraction=0.1, gps_sd_m=0.3)
    # the same detections twice, as two classes: each class finds every object, alone
    lon, lat = np.tile(det.lon, 2), np.tile(det.lat, 2)
    classes = np.repeat(["pole", "sign"], len(det))
    out = triangulation.triangulate_by_class(lon, lat, np.tile(det.bearing, 2), np.tile(det.depth, 2),
                                             np.tile(det.camera, 2), classes, method="multiview")
    assert [c for c, _, _ in out] == ["pole", "sign"]
    for _, idx, res in out:
        assert len(res.objects) == len(OBJECTS)
        assert np.all(np.isin(idx, np.flatnonzero(classes == classes[idx[0]])))


def test_two_heads_on_one_pole_are_one_asset():
    det = _scene(seed=2, bearing_sd_deg=0.5, depth_sd_fraction=0.1, gps_sd_m=0.3, twin_rate=1.0)
    # each object is seen twice per camera (two heads 0.3 m apart) and both count as the object
    assert np.bincount(det.object).min() >= 2 * 5
    found = _found(_run(det))
    assert len(found) == len(OBJECTS)
    assert _nearest(found, OBJECTS).max() < 1.0


def test_noise_is_estimated_from_the_data_whatever_the_depth_unit():
    # depths in decimetres (scale 10) and told 20 % depth noise when it is 10 %
    det = _scene(seed=4, bearing_sd_deg=1.0, depth_sd_fraction=0.10, gps_sd_m=0.5, depth_scale=10.0)
    res = _run(det, bearing=1.0, camera=0.5, depth=0.2)
    est = res.multiview.noise_estimated.as_dict()
    assert est["depth_scale"] == pytest.approx(0.1, rel=0.05)  # metres per depth unit
    assert est["depth_sd_fraction"] == pytest.approx(0.10, abs=0.03)
    assert 0.4 < est["bearing_sd_deg"] < 2.0  # poorly separable from the camera noise at these ranges
    assert res.multiview.log and "estimated" in res.multiview.log[0]
    found = _found(res)
    assert len(found) == len(OBJECTS) and _nearest(found, OBJECTS).max() < 1.0


def test_fit_is_the_least_squares_solution():
    rng = np.random.default_rng(0)
    ox, oy = rng.uniform(-15, 15, 6), rng.uniform(-15, 15, 6)
    p = np.array([1.0, 2.0])
    ang = np.arctan2(p[0] - ox, p[1] - oy) + rng.normal(0, 0.02, 6)
    dist = np.hypot(p[0] - ox, p[1] - oy) * np.exp(rng.normal(0, 0.1, 6))
    rays = Rays(x=ox, y=oy, dx=np.sin(ang), dy=np.cos(ang), depth=dist, camera=np.arange(6))
    noise = M.Noise(np.radians(1.0), 0.5, 0.1)
    track, ray = np.zeros(6, np.int64), np.arange(6)
    x, y = M.fit(rays, track, ray, [0.0], [0.0], noise, 1, iterations=20)

    def resid(q):
        _, lat, _, _, _ = M.residuals(rays, ray, np.full(6, q[0]), np.full(6, q[1]), noise)
        t = np.maximum((q[0] - ox) * rays.dx + (q[1] - oy) * rays.dy, 0.5)
        return np.concatenate([lat / np.sqrt(noise.lateral_var(t)), np.log(t / dist) / np.sqrt(noise.log_depth_var(t))])

    ref = least_squares(resid, [0.0, 0.0]).x
    # Gauss–Newton holds each ray's variance at its current range (the weights of IRLS), which least_squares
    # differentiates too: the two optima differ by a small fraction of the 0.2 m position sd
    assert (x[0], y[0]) == pytest.approx(tuple(ref), abs=0.01)


def test_kernel_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    prior = MapPrior(rng.uniform(-10, 10, 40), rng.uniform(-10, 10, 40), np.where(np.arange(40) < 20, 2.0, 1.0))
    x, y = rng.uniform(-8, 8, 25), rng.uniform(-8, 8, 25)
    k, kx, ky = kernel_sum_and_gradient(prior, x, y)
    assert k == pytest.approx(kernel_sum(prior, x, y))
    h = 1e-5
    assert kx == pytest.approx((kernel_sum(prior, x + h, y) - kernel_sum(prior, x - h, y)) / (2 * h), abs=1e-5)
    assert ky == pytest.approx((kernel_sum(prior, x, y + h) - kernel_sum(prior, x, y - h)) / (2 * h), abs=1e-5)


def test_the_map_prior_moves_assets_off_the_road_and_reports_by_how_much():
    det = _scene(seed=5, bearing_sd_deg=1.0, depth_sd_fraction=0.3, gps_sd_m=0.5)
    plain = _run(det, depth=0.3)
    # two carriageways' centre lines 3 m either side of the street axis, between it and the objects (nodes
    # every 5 m, σ 2 m), a wall far away
    road = np.arange(-110.0, 111.0, 5.0)
    px = np.concatenate([road, road, [0.0]])
    py = np.concatenate([np.full(len(road), 3.0), np.full(len(road), -3.0), [500.0]])
    sigma = np.concatenate([np.full(2 * len(road), 2.0), [1.0]])
    lon, lat = FRAME.to_lonlat(px, py)
    prior = _run(det, depth=0.3, prior=(lon, lat, sigma))
    a, b = _found(plain), _found(prior)
    assert len(a) == len(b)
    shift = prior.multiview.prior_shift_m
    assert np.all(shift > 0) and np.all(shift < 0.5)  # a nudge against the rays' information
    assert np.all(np.abs(b[:, 1]) > np.abs(a[:, 1]) + 1e-3)  # away from the roads' centre lines
    assert prior.refinement.shift_m == pytest.approx(shift)


def test_correlated_gps_is_smooth_along_a_drive_and_independent_across_drives():
    rng = np.random.default_rng(0)
    x = np.arange(0.0, 2000.0, 5.0)
    drive = (x >= 1000).astype(int)
    ex, ey = synthetic.correlated_gps_error(x, np.zeros(len(x)), 1.0, 30.0, drive, rng, n_waves=256)
    assert np.std(ex) == pytest.approx(1.0, abs=0.25) and np.std(ey) == pytest.approx(1.0, abs=0.25)
    step = np.diff(ex[drive == 0])
    # a squared-exponential field of length 30 m: var(e(x + 5) − e(x)) = 2σ²(1 − exp(−5²/(2·30²))) ≈ 0.028
    assert np.var(step) < 0.1
    # two drives over the same places: their errors are independent, var(e₀ − e₁) = 2σ²
    both = np.concatenate([x, x])
    ex2, _ = synthetic.correlated_gps_error(both, np.zeros(len(both)), 1.0, 30.0, np.repeat([0, 1], len(x)), rng,
                                            n_waves=256)
    assert np.var(ex2[:len(x)] - ex2[len(x):]) > 1.0


def test_simulation_defaults_are_unchanged_by_the_new_knobs():
    base = _scene(seed=7, gps_sd_m=1.0)
    again = _scene(seed=7, gps_sd_m=1.0, false_rate=0.0, twin_rate=0.0, gps_correlation_m=0.0)
    assert np.array_equal(base.bearing, again.bearing) and np.array_equal(base.lon, again.lon)


def test_multiview_refuses_bad_options():
    with pytest.raises(ValueError, match="gate"):
        M.MultiviewOptions(gate_probability=1.5).validate()
    with pytest.raises(ValueError, match="unknown method"):
        triangulation.triangulate([0.0], [0.0], [0.0], [1.0], [0], method="nope")


def test_a_handful_of_detections_gives_no_noise_estimate_but_assets():
    det = _scene(seed=1, objects=OBJECTS[:1], bearing_sd_deg=0.5, depth_sd_fraction=0.1, gps_sd_m=0.2)
    res = _run(det)
    assert res.multiview.noise_estimated is None and "too few" in res.multiview.log[0]
    assert len(res.objects) == 1


def test_rays_from_detections_keep_cameras_apart():
    frame = LocalFrame(0.0, 0.0)
    rays = rays_from_detections(frame, [0.0, 0.0], [0.0, 0.0], [0.0, 90.0], [5.0, 5.0], camera_index([1, 1]))
    res = M.multiview(rays)
    assert len(res) == 0  # two rays of one camera never make an asset


def test_a_heading_error_turns_all_of_a_cameras_bearings_alike():
    plain = _scene(seed=3, gps_sd_m=0.5)
    turned = _scene(seed=3, gps_sd_m=0.5, heading_sd_deg=3.0)
    # drawn after every other draw: the same detections, each camera's bearings turned by one angle
    assert np.array_equal(plain.camera, turned.camera) and np.array_equal(plain.depth, turned.depth)
    turn = np.mod(turned.bearing - plain.bearing + 180.0, 360.0) - 180.0
    per_camera = [turn[plain.camera == c] for c in np.unique(plain.camera)]
    assert max(np.ptp(t) for t in per_camera) < 1e-9
    # the sd of 51 draws of σ 3°: 3 × (1 ± 3/√100) = 2.1–3.9
    assert 2.1 < np.std([t[0] for t in per_camera]) < 3.9


def test_the_joint_adjustment_finds_the_cameras_gps_errors():
    # precise bearings and depths: what is left to explain the rays' disagreement is each camera's GPS error
    det = _scene(seed=4, gps_sd_m=1.0, bearing_sd_deg=0.2, depth_sd_fraction=0.05)
    res = _run(det, bearing=0.2, camera=1.0, depth=0.05)
    mv = res.multiview
    first = np.unique(res.rays.camera, return_index=True)[1]  # a ray of each camera, in camera order
    tx, ty = res.frame.to_local(*FRAME.to_lonlat(CAMERAS[det.camera[first], 0], CAMERAS[det.camera[first], 1]))
    err_x, err_y = res.rays.x[first] - tx, res.rays.y[first] - ty
    seen = np.bincount(res.rays.camera[mv.ray_asset >= 0], minlength=res.rays.n_cameras)[np.arange(len(first))] >= 2
    left = np.sqrt(np.mean((err_x + mv.camera_offset_x)[seen] ** 2 + (err_y + mv.camera_offset_y)[seen] ** 2) / 2)
    before = np.sqrt(np.mean(err_x[seen] ** 2 + err_y[seen] ** 2) / 2)
    print(f"GPS error per axis of the cameras seeing ≥ 2 assets: {before:.2f} m, after the adjustment {left:.2f} m")
    # a camera seeing ≥ 2 objects from different directions is pinned to about the objects' own error,
    # σc/√k ≈ 1/√5 ≈ 0.45 m per axis (k ≈ 10 cameras an object, half of the error along the rays):
    # under 0.6 of σc
    assert before > 0.7 and left < 0.6 * before


def test_a_ray_refused_by_one_asset_goes_to_its_next_best():
    # camera 0 has rays 0 and 1; both fit asset 0 best, ray 1 better; ray 0 also fits asset 1
    cand, ray, zn = np.array([0, 1, 0]), np.array([0, 0, 1]), np.array([0.3, 0.5, 0.2])
    kept = M._match_rays(cand, ray, zn, camera=np.array([0, 0]), n_cameras=1)
    assert sorted(zip(cand[kept].tolist(), ray[kept].tolist())) == [(0, 1), (1, 0)]
    # rays of two cameras never compete: each keeps its best
    kept = M._match_rays(cand, ray, zn, camera=np.array([0, 1]), n_cameras=2)
    assert sorted(zip(cand[kept].tolist(), ray[kept].tolist())) == [(0, 0), (0, 1)]


def test_the_gps_error_the_cameras_share_enters_the_covariance():
    # ρ(d) by distance bin: an asset whose cameras all lie in the first bin shares ρ₀ of the GPS variance, one
    # whose cameras lie 0 and 100 m apart shares ρ of the 100 m bin
    rays = Rays(x=np.array([0.0, 1.0, 2.0, 0.0, 100.0]), y=np.zeros(5), dx=np.zeros(5), dy=np.ones(5),
                depth=np.full(5, 10.0), camera=np.arange(5))
    edges, rho = np.array([0.0, 5.0, 1000.0]), np.array([0.8, 0.1])
    share = M.common_share(rays, np.array([0, 0, 0, 1, 1]), np.zeros(5), np.zeros(5), 2, edges, rho)
    assert share == pytest.approx([0.8, 0.1])
    # two drives' GPS errors are independent: a pair of cameras of two drives shares nothing, wherever they are
    rays.drive = np.array([7, 7, 3, 3, 3])
    share = M.common_share(rays, np.array([0, 0, 0, 1, 1]), np.zeros(5), np.zeros(5), 2, edges, rho)
    assert share == pytest.approx([0.8 / 3, 0.1])
    sub, _ = rays.take(np.array([4, 2, 0]))
    assert sub.drive.tolist() == [3, 3, 7] and sub.camera_drive().tolist() == [7, 3, 3]
    assert M.shifted(rays, np.ones(5), np.zeros(5)).drive is rays.drive
    # a drive's cameras off alike (60 m correlation): their adjusted offsets differ less than independent ones would,
    # and the rest of the given σ moves assets whole
    drive = np.zeros(len(CAMERAS), np.int64)
    det = _scene(seed=5, gps_sd_m=1.0, gps_correlation_m=60.0, bearing_sd_deg=0.5, drive=drive)
    mv = _run(det, bearing=0.5, camera=1.0).multiview
    assert mv.common_camera_sd > 0.5
    added = mv.covariance() - mv.model_cov * mv.inflation[:, None, None]
    assert np.allclose(added, mv.common_var[:, None, None] * np.eye(2)[None])
    assert np.allclose(mv.covariance(scale_by_residuals=False) - mv.model_cov, added)
