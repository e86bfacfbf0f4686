"""triangulate() end to end on simulated detections along a straight street."""
import numpy as np
import pytest

from street_asset_geotagger.core import synthetic, triangulation
from street_asset_geotagger.core.geodesy import LocalFrame
from street_asset_geotagger.core.mrf import MRFOptions
from street_asset_geotagger.core.progress import Cancelled

#: Objects beside a 100 m street along x (local metres), cameras every 5 m on its axis.
OBJECTS = np.array([(10.0, 6.0), (35.0, -5.0), (60.0, 7.0), (85.0, -6.0)]) - (50.0, 0.0)
CAMERAS = np.column_stack([np.arange(0.0, 101.0, 5.0) - 50.0, np.zeros(21)])

SIM = dict(bearing_sd_deg=0.3, depth_sd_fraction=0.05, miss_rate=0.0, false_per_camera=0.0)


def _scene(lon0, lat0, seed=1, **sim):
    """Detections of the street built in the local frame centred on (lon0, lat0)."""
    frame = LocalFrame(lon0, lat0)
    clon, clat = frame.to_lonlat(CAMERAS[:, 0], CAMERAS[:, 1])
    olon, olat = frame.to_lonlat(OBJECTS[:, 0], OBJECTS[:, 1])
    options = synthetic.SimulationOptions(seed=seed, **{**SIM, **sim})
    return frame, synthetic.simulate_detections(clon, clat, olon, olat, options)


def _objects_in(frame, result):
    """Found objects in the scene's own frame, sorted along the street."""
    lon, lat = result.objects_lonlat()
    x, y = frame.to_local(lon, lat)
    xy = np.column_stack([x, y])
    return xy[np.argsort(xy[:, 0])]


def _run(det, **kwargs):
    return triangulation.triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, **kwargs)


def test_all_objects_found_within_a_metre():
    frame, det = _scene(-6.26, 53.35)
    assert len(det) > 20 and np.all(det.object >= 0)
    result = _run(det)
    found = _objects_in(frame, result)
    assert len(found) == len(OBJECTS)
    err = np.hypot(*(found - OBJECTS).T)
    # a single ray's lateral error is range × bearing σ: 3σ at the 25 m reach and 0.3° is 0.39 m
    assert err.max() < 25.0 * np.radians(0.3) * 3
    assert np.all(result.objects.n_views >= 2)
    # the result holds together: one label per node, energy never rising, nodes positive
    # only where they belong to an object or a dropped cluster
    assert len(result.labels) == len(result.nodes) == len(result.node_object)
    assert all(b <= a + 1e-9 for a, b in zip(result.energy_history, result.energy_history[1:]))
    assert np.all(result.node_object[result.labels == 0] == -1)
    assert set(result.node_object.tolist()) <= set(range(len(found))) | {-1}


def test_all_objects_found_with_noisier_detections():
    frame, det = _scene(13.4, 52.5, seed=4, bearing_sd_deg=0.5, depth_sd_fraction=0.1,
                        miss_rate=0.1, false_per_camera=0.05)
    found = _objects_in(frame, _run(det))
    assert len(found) == len(OBJECTS)  # the false detections (5 % a camera) make no ghost asset
    for ox, oy in OBJECTS:
        # 3σ of one ray's lateral error at the 25 m reach with 0.5° bearing noise: 0.65 m
        assert np.min(np.hypot(found[:, 0] - ox, found[:, 1] - oy)) < 25.0 * np.radians(0.5) * 3


def test_deterministic_for_a_seed():
    _, det = _scene(13.4, 52.5, seed=2)
    a = _run(det, options=MRFOptions(seed=3))
    b = _run(det, options=MRFOptions(seed=3))
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.objects.x, b.objects.x)
    np.testing.assert_array_equal(a.objects.y, b.objects.y)
    assert a.energy_history == b.energy_history


def test_camera_key_as_coordinates():
    _, det = _scene(13.4, 52.5)
    by_id = _run(det)
    by_xy = triangulation.triangulate(det.lon, det.lat, det.bearing, det.depth,
                                      np.column_stack([det.lon, det.lat]))
    np.testing.assert_array_equal(by_id.rays.camera, by_xy.rays.camera)
    np.testing.assert_allclose(np.sort(by_xy.objects.x), np.sort(by_id.objects.x))


@pytest.mark.parametrize("lon0, lat0", [(179.9995, 10.0), (179.99995, 10.0), (-179.9998, -30.0), (20.0, 70.0)])
def test_invariant_under_moving_the_scene(lon0, lat0):
    """The same local scene near the antimeridian (crossing it) or at lat 70 gives the
    same objects, to the centimetre, in the scene's own frame."""
    ref_frame, ref_det = _scene(-6.26, 53.35)
    ref = _objects_in(ref_frame, _run(ref_det))
    frame, det = _scene(lon0, lat0)
    assert len(det) == len(ref_det)
    np.testing.assert_array_equal(det.object, ref_det.object)
    if abs(lon0) > 179.9997:
        assert det.lon.min() < 0 < det.lon.max()  # the street does cross the antimeridian
    found = _objects_in(frame, _run(det))
    assert found.shape == ref.shape
    assert np.max(np.hypot(*(found - ref).T)) < 0.01


def test_errors():
    with pytest.raises(ValueError):
        triangulation.triangulate([], [], [], [], [])
    _, det = _scene(13.4, 52.5)
    with pytest.raises(ValueError):
        _run(det, cluster_distance=0.0)
    with pytest.raises(ValueError):
        _run(det, options=MRFOptions(depth_weight=0.7, multiview_weight=0.7))


def test_progress_and_cancel():
    _, det = _scene(13.4, 52.5)
    seen = []
    _run(det, progress=lambda f: seen.append(f))
    assert seen and seen == sorted(seen) and seen[-1] == pytest.approx(1.0)
    assert all(0.0 <= f <= 1.0 for f in seen)
    with pytest.raises(Cancelled):
        _run(det, progress=lambda f: False)


def test_progress_stages_end_at_their_shares():
    """paper: the intersections take the bar to 0.3 (_STAGES[0]), ICM to 0.95 (+ 0.65), then 1;
    multiview: its rays and tracks fill [0, 0.95], then 1. A stage never runs past its share."""
    _, det = _scene(13.4, 52.5)
    for method, ends in (("paper", (0.3, 0.95, 1.0)), ("multiview", (0.95, 1.0))):
        seen = []
        _run(det, method=method, progress=seen.append)
        assert seen == sorted(seen) and seen[0] >= 0.0 and seen[-1] == 1.0, method
        for end in ends:
            assert any(f == pytest.approx(end, abs=1e-12) for f in seen), (method, end)
        inner = [f for f in seen if f < 1.0]
        assert max(inner) == pytest.approx(0.95, abs=1e-12)
        if method == "paper":  # the intersections report within their 30 %
            first_stage = seen[:seen.index(next(f for f in seen if f == pytest.approx(0.3, abs=1e-12))) + 1]
            assert all(f <= 0.3 + 1e-12 for f in first_stage)
        else:  # the candidates are the first 2 % of multiview's 95 %
            assert any(0.0 < f <= 0.02 * 0.95 + 1e-12 for f in seen)
        with pytest.raises(Cancelled):
            _run(det, method=method, progress=lambda f: False)


def test_multiview_refuses_no_detections_and_bad_noise():
    with pytest.raises(ValueError, match="no detections"):
        triangulation.triangulate([], [], [], [], [], method="multiview")
    _, det = _scene(13.4, 52.5)
    from street_asset_geotagger.core.uncertainty import UncertaintyOptions

    with pytest.raises(ValueError):
        _run(det, method="multiview", uncertainty=UncertaintyOptions(bearing_sd_deg=-1.0))


def test_multiview_ellipses_are_its_covariance_with_or_without_the_residuals():
    _, det = _scene(13.4, 52.5)
    from street_asset_geotagger.core.uncertainty import UncertaintyOptions, summarise

    for scale in (True, False):
        result = _run(det, method="multiview", uncertainty=UncertaintyOptions(scale_by_residuals=scale))
        mv = result.multiview
        # the rays' J⁻¹ (× the jackknife inflation when the residuals are trusted) + the cameras' common error
        expected = (mv.model_cov * (mv.inflation[:, None, None] if scale else 1.0)
                    + mv.common_var[:, None, None] * np.eye(2))
        np.testing.assert_allclose(result.uncertainty.cov, expected, rtol=1e-12)
        np.testing.assert_allclose(result.uncertainty.sd_major_m,
                                   summarise(expected, result.objects.n_views).sd_major_m)


def test_result_pieces_agree_with_the_detections():
    frame, det = _scene(13.4, 52.5)
    result = _run(det)
    sites = result.sites
    cam_x, cam_y = result.frame.to_local(det.lon, det.lat)  # each detection's camera, in the result's frame
    # a site lies on its ray ahead of the camera: its range is its distance from the camera
    ranges = np.hypot(sites.x - cam_x[sites.ray], sites.y - cam_y[sites.ray])
    np.testing.assert_allclose(result.site_ranges(), ranges, rtol=1e-9)
    # sites and nodes in lon/lat are the same points
    for (lon, lat), (x, y) in ((result.sites_lonlat(), (sites.x, sites.y)),
                               (result.nodes_lonlat(), (result.nodes.x, result.nodes.y))):
        bx, by = result.frame.to_local(lon, lat)
        np.testing.assert_allclose(bx, x, atol=1e-6)
        np.testing.assert_allclose(by, y, atol=1e-6)
    # the uncertainty is that of each object's sites on their rays (camera → site directions)
    from street_asset_geotagger.core.uncertainty import UncertaintyOptions, object_uncertainty
    options = UncertaintyOptions(bearing_sd_deg=0.3, camera_sd_m=0.2)
    result = _run(det, uncertainty=options)
    expected = object_uncertainty(result.objects.x, result.objects.y, sites.x, sites.y,
                                  (sites.x - cam_x[sites.ray]) / ranges, (sites.y - cam_y[sites.ray]) / ranges, ranges,
                                  det.depth[sites.ray], result.objects.site_object,
                                  result.objects.n_views, options)
    np.testing.assert_allclose(result.uncertainty.cov, expected.cov, rtol=1e-6)
    assert result.method == "paper" and result.refinement is None


def test_a_map_prior_moves_objects_to_the_weighted_mean_of_their_sites():
    frame, det = _scene(13.4, 52.5)
    plain = _run(det)
    # map nodes (σ 2 m) 1 m beside each object: its sites nearer the node weigh less
    node_x, node_y = OBJECTS[:, 0], OBJECTS[:, 1] + 1.0
    nlon, nlat = frame.to_lonlat(node_x, node_y)
    result = _run(det, prior=(nlon, nlat, np.full(len(OBJECTS), 2.0)))
    assert result.refinement is not None and len(result.objects) == len(plain.objects) == len(OBJECTS)
    from street_asset_geotagger.core.map_prior import MapPrior, weight
    prior = MapPrior(*result.frame.to_local(nlon, nlat), np.full(len(OBJECTS), 2.0))
    s = result.sites
    w = weight(prior, s.x, s.y)
    on = result.objects.site_object >= 0
    obj = result.objects.site_object[on]
    wx = np.bincount(obj, weights=w[on] * s.x[on]) / np.bincount(obj, weights=w[on])
    wy = np.bincount(obj, weights=w[on] * s.y[on]) / np.bincount(obj, weights=w[on])
    x, y = result.objects_xy()
    np.testing.assert_allclose(x, wx, atol=1e-9)
    np.testing.assert_allclose(y, wy, atol=1e-9)
    lon, lat = result.objects_lonlat()
    np.testing.assert_allclose(result.frame.to_local(lon, lat), (wx, wy), atol=1e-6)
    assert np.any(np.hypot(x - result.objects.x, y - result.objects.y) > 1e-3)  # it did move them


def test_cluster_distance_and_min_views_reach_the_clustering():
    _, det = _scene(13.4, 52.5)
    result = _run(det, min_views=6)
    assert np.all(result.objects.n_views >= 6)
    # every object of 4 cameras or more is still found with min_views 4, none with fewer views
    assert len(_run(det, min_views=4).objects) == int(np.sum(_run(det).objects.n_views >= 4))
    # a cut of 200 m merges the whole street into one object
    assert len(_run(det, cluster_distance=200.0).objects) == 1


def test_triangulate_by_class_keeps_classes_apart_and_reports_progress_over_all():
    frame, det = _scene(13.4, 52.5)
    n = len(det)
    # the same detections twice, as "sign" and "light": each class finds the same objects alone
    lon, lat = np.tile(det.lon, 2), np.tile(det.lat, 2)
    classes = ["sign"] * n + ["light"] * n
    seen = []
    out = triangulation.triangulate_by_class(lon, lat, np.tile(det.bearing, 2), np.tile(det.depth, 2),
                                             np.tile(det.camera, 2), classes, progress=seen.append)
    assert [name for name, _, _ in out] == ["light", "sign"]
    assert out[0][1].tolist() == list(range(n, 2 * n)) and out[1][1].tolist() == list(range(n))
    alone = _objects_in(frame, _run(det))
    for _, idx, result in out:
        np.testing.assert_allclose(_objects_in(frame, result), alone, atol=1e-9)
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0)
    assert any(0.45 < f < 0.55 for f in seen)  # the first class ends half way
    # a prior for one class only
    nlon, nlat = frame.to_lonlat(OBJECTS[:, 0], OBJECTS[:, 1] + 1.0)
    out = triangulation.triangulate_by_class(lon, lat, np.tile(det.bearing, 2), np.tile(det.depth, 2),
                                             np.tile(det.camera, 2), classes,
                                             priors={"sign": (nlon, nlat, np.full(4, 2.0))})
    assert out[0][2].refinement is None and out[1][2].refinement is not None


def test_unknown_method():
    _, det = _scene(13.4, 52.5)
    with pytest.raises(ValueError, match="unknown method"):
        _run(det, method="magic")


def test_multiview_result_pieces_agree_with_its_assets_and_rays():
    _, det = _scene(13.4, 52.5)
    result = _run(det, method="multiview")
    rays, sites, objects = result.rays, result.sites, result.objects
    assert result.method == "multiview" and len(objects) == len(OBJECTS)
    # a site is the foot of its asset on its ray: on the ray, ahead, and the asset square off it
    asset = objects.site_object
    ox, oy = rays.x[sites.ray], rays.y[sites.ray]
    dx, dy = rays.dx[sites.ray], rays.dy[sites.ray]
    along = (sites.x - ox) * dx + (sites.y - oy) * dy
    np.testing.assert_allclose((sites.x - ox) * dy - (sites.y - oy) * dx, 0.0, atol=1e-9)
    assert np.all(along > 0)
    np.testing.assert_allclose((objects.x[asset] - sites.x) * dx + (objects.y[asset] - sites.y) * dy, 0.0,
                               atol=1e-9)
    np.testing.assert_allclose(result.site_ranges(), along, rtol=1e-9)
    # spread: the RMS distance of an asset's sites from it
    d2 = (sites.x - objects.x[asset]) ** 2 + (sites.y - objects.y[asset]) ** 2
    np.testing.assert_allclose(objects.spread_m, np.sqrt(np.bincount(asset, weights=d2) / np.bincount(asset)),
                               rtol=1e-9)
    # one node an asset: two of its rays from different cameras (a < b), crossing at the node
    nodes = result.nodes
    assert len(nodes) == len(objects) and np.all(nodes.ray_a < nodes.ray_b)
    member = np.full(len(rays), -1)
    member[sites.ray] = asset
    assert np.array_equal(member[nodes.ray_a], member[nodes.ray_b])
    assert np.array_equal(result.node_object, member[nodes.ray_a])
    assert np.all(rays.camera[nodes.ray_a] != rays.camera[nodes.ray_b])
    for r, t in ((nodes.ray_a, nodes.dist_a), (nodes.ray_b, nodes.dist_b)):
        np.testing.assert_allclose(rays.x[r] + t * rays.dx[r], nodes.x, atol=1e-6)
        np.testing.assert_allclose(rays.y[r] + t * rays.dy[r], nodes.y, atol=1e-6)
    # the pair crossing most squarely of the asset's rays from its nearest one (brute force here)
    for k in range(len(objects)):
        mine = sites.ray[asset == k]
        r0 = mine[np.argmin(along[asset == k])]
        other = mine[rays.camera[mine] != rays.camera[r0]]
        sin = np.abs(rays.dx[r0] * rays.dy[other] - rays.dy[r0] * rays.dx[other])
        assert {int(nodes.ray_a[k]), int(nodes.ray_b[k])} == {int(r0), int(other[np.argmax(sin)])}
