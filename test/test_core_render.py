"""Synthetic panoramas of testing.render: the pixel conventions, the geometry of the ray
casting, world-anchored deterministic texture, and enough texture for SIFT to match."""

import numpy as np
import pytest

from street_asset_geotagger.testing import render
from street_asset_geotagger.testing.render import StreetScene

W, H = 1024, 512
CAM = np.array([0.0, 20.0, 2.5])


def _straight(objects=(), seed=0, heads=False):
    """A 60 m street running north from the origin, façades at x = ±8 m."""
    return StreetScene(np.array([[0.0, 0.0], [0.0, 60.0]]), objects=np.array(objects, float),
                       seed=seed, traffic_light_heads=heads)


def _direction(heading, col, row, width=W, height=H):
    b = np.radians(heading + ((col + 0.5) / width - 0.5) * 360.0)
    p = np.radians((0.5 - (row + 0.5) / height) * 180.0)
    return np.array([np.cos(p) * np.sin(b), np.cos(p) * np.cos(b), np.sin(p)])


def _grey(img):
    return img.astype(float) @ np.array([0.299, 0.587, 0.114])


def _bilinear(img, col, row):
    """Bilinear samples of an (H, W[, C]) image at continuous pixel coordinates (columns
    wrap around)."""
    h, w = img.shape[:2]
    c0, r0 = np.floor(col).astype(int), np.floor(row).astype(int)
    fc, fr = col - c0, row - r0
    r0 = np.clip(r0, 0, h - 2)
    if img.ndim == 3:
        fc, fr = fc[:, None], fr[:, None]
    img = img.astype(float)
    v00, v01 = img[r0, c0 % w], img[r0, (c0 + 1) % w]
    v10, v11 = img[r0 + 1, c0 % w], img[r0 + 1, (c0 + 1) % w]
    return (v00 * (1 - fc) + v01 * fc) * (1 - fr) + (v10 * (1 - fc) + v11 * fc) * fr


@pytest.fixture(scope="module")
def cv2():
    from street_asset_geotagger.dependencies import require

    return require("cv2")  # a pinned requirement: missing is a failure, not a skip


# --------------------------------------------------------------------------- conventions


@pytest.mark.parametrize("heading", [0.0, 137.0])
def test_pole_lies_at_the_column_and_rows_of_its_bearing(heading):
    bearing, dist = 60.0, 5.0
    pole = CAM[:2] + dist * np.array([np.sin(np.radians(bearing)), np.cos(np.radians(bearing))])
    with_pole = render.render_panorama(_straight([pole]), CAM, heading, W)
    without = render.render_panorama(_straight([]), CAM, heading, W)
    changed = np.any(with_pole != without, axis=2)
    cols = np.nonzero(changed.any(axis=0))[0]
    expected = (((bearing - heading) / 360.0 + 0.5) % 1.0) * W - 0.5
    assert abs(cols.mean() - expected) < 2.0
    # the pole is as wide as it should be (0.24 m at 5 m: ~8 px at 1024)
    width_px = 2 * np.degrees(np.arcsin(0.12 / dist)) / 360 * W
    assert abs(len(cols) - width_px) <= 2
    # and it spans the rows from its foot to its top (4 m)
    rows = np.nonzero(changed[:, round(expected)])[0]
    near = dist - 0.12
    top = (0.5 - np.degrees(np.arctan2(4.0 - 2.5, near)) / 180) * H - 0.5
    foot = (0.5 - np.degrees(np.arctan2(-2.5, near)) / 180) * H - 0.5
    assert abs(rows.min() - top) < 2.0 and abs(rows.max() - foot) < 2.0


def test_traffic_light_head_is_a_box_on_top_of_the_pole():
    pole = CAM[:2] + [0.0, 5.0]  # due north, 5 m
    col = W // 2  # heading 0: bearing 0 lies between columns W/2 − 1 and W/2
    with_head = _straight([pole], heads=True)
    rows = np.arange(H)
    pitch = (0.5 - (rows + 0.5) / H) * np.pi
    face = 5.0 - render.HEAD_HALF_M  # the south face of the box
    z = CAM[2] + face * np.tan(pitch)
    in_box = (z > 4.05) & (z < 4.0 + render.HEAD_HEIGHT_M - 0.05)
    depth = render.depth_panorama(with_head, CAM, 0.0, W, H)[:, col]
    assert in_box.sum() > 5
    assert np.allclose(depth[in_box], face / np.cos(pitch[in_box]), rtol=1e-3)
    # without the head those rays go on to the end wall 40 m away
    bare = render.depth_panorama(_straight([pole], heads=False), CAM, 0.0, W, H)[:, col]
    assert np.all(bare[in_box] > 30)
    # heads chosen per object
    two = StreetScene(np.array([[0.0, 0.0], [0.0, 60.0]]), objects=[pole, pole + [3.0, 0]],
                      traffic_light_heads=[False, True])
    assert two.heads().tolist() == [False, True]
    with pytest.raises(ValueError):
        StreetScene(np.array([[0.0, 0.0], [0.0, 60.0]]), objects=[pole],
                    traffic_light_heads=[True, False])


def test_project_inverts_the_pixel_directions():
    rng = np.random.default_rng(1)
    col, row = rng.uniform(0, W - 1, 50), rng.uniform(0, H - 1, 50)
    pts = np.array([CAM + 7.0 * _direction(33.0, c, r) for c, r in zip(col, row)])
    pc, pr = render.project(CAM, 33.0, pts, W, H)
    assert np.allclose(pc, col, atol=1e-6) and np.allclose(pr, row, atol=1e-6)


# --------------------------------------------------------------------------- geometry


def test_depth_matches_the_facades_the_ground_and_the_end_wall():
    scene = _straight()
    heading = 20.0
    depth = render.depth_panorama(scene, CAM, heading, W, H)
    assert depth.shape == (H, W) and depth.dtype == np.float32
    # east façade (x = +8) near bearing 90°, a little above the horizon
    col, row = int((70 / 360 + 0.5) * W), H // 2 - 20
    d = _direction(heading, col, row)
    assert depth[row, col] == pytest.approx(8.0 / d[0], rel=0.01)
    # west façade (x = −8)
    col = int((-110 / 360 + 0.5) * W)
    d = _direction(heading, col, row)
    assert depth[row, col] == pytest.approx(-8.0 / d[0], rel=0.01)
    # ground, well below the horizon
    col, row = W // 3, int(0.8 * H)
    d = _direction(heading, col, row)
    assert depth[row, col] == pytest.approx(2.5 / -d[2], rel=0.01)
    # the end wall 40 m north, near the horizon
    col, row = int((-20 / 360 + 0.5) * W), H // 2 - 2
    d = _direction(heading, col, row)
    assert depth[row, col] == pytest.approx(40.0 / d[1], rel=0.01)
    # and the sky, steeply up
    assert np.all(np.isinf(depth[: H // 8]))


def test_bent_street_is_closed_and_its_hits_lie_on_surfaces():
    scene = render.default_scene(bend=True)
    pos, heading = render.street_cameras(scene, spacing_m=5.0)
    for i in (2, len(pos) // 2, len(pos) - 2):
        depth = render.depth_panorama(scene, pos[i], heading[i], 512, 256)
        # every ray below the horizon ends on something; none travels further than the street
        assert np.all(np.isfinite(depth[128:]))
        assert np.nanmax(np.where(np.isfinite(depth), depth, np.nan)) < 120
        # the hit points of the central rays are on the ground, a façade, a pole or a head
        rows, cols = np.mgrid[0:256, 0:512]
        ok = np.isfinite(depth)
        dirs = np.stack([_direction(heading[i], c, r, 512, 256)
                         for r, c in zip(rows[ok][::37], cols[ok][::37])])
        hits = pos[i] + depth[ok][::37, None] * dirs
        assert np.all(hits[:, 2] > -1e-6)
        assert np.all(hits[:, 2] < scene.facade_height_m + render.HEAD_HEIGHT_M + 1e-6)


def test_street_cameras_along_a_bend():
    scene = render.default_scene(bend=True)
    pos, heading = render.street_cameras(scene, spacing_m=5.0, height_m=2.0,
                                         lateral_offset_m=1.0)
    assert pos.shape == (len(heading), 3) and np.all(pos[:, 2] == 2.0)
    assert len(pos) == int(np.ceil((scene.length_m - 2.5) / 5.0))
    assert heading[0] == pytest.approx(0.0) and heading[-1] == pytest.approx(35.0)
    # one metre to the right of travel: east while heading north
    assert pos[0, 0] == pytest.approx(1.0) and pos[0, 1] == pytest.approx(2.5)
    step = np.hypot(*np.diff(pos[:3, :2], axis=0).T)
    assert np.allclose(step, 5.0)


# --------------------------------------------------------------------------- texture


def test_same_point_same_colour_from_two_cameras():
    """World-anchored texture: façade points seen from panoramas 4 m apart look alike."""
    scene = render.default_scene(seed=5)
    a, b = CAM + [1.0, 0, 0], CAM + [1.0, 4.0, 0]
    img_a = render.render_panorama(scene, a, 0.0, W)
    img_b = render.render_panorama(scene, b, 0.0, W)
    depth_a = render.depth_panorama(scene, a, 0.0, W, H)
    rng = np.random.default_rng(2)
    cols = rng.integers(0, W, 4000)
    rows = rng.integers(H // 2 - 120, H // 2 + 40, 4000)
    dirs = np.stack([_direction(0.0, c, r) for c, r in zip(cols, rows)])
    pts = a + depth_a[rows, cols][:, None] * dirs
    on_facade = (np.abs(np.abs(pts[:, 0]) - 8.0) < 1e-3) & (pts[:, 2] > 0.2) & (
        pts[:, 2] < 11.5) & (np.abs(pts[:, 1] - 22) < 8)
    # visible from b as well: b's depth towards the point equals the distance to it
    pc, pr = render.project(b, 0.0, pts, W)
    depth_b = np.minimum(render.depth_panorama(scene, b, 0.0, W, H), 1e6)  # sky: far
    seen = np.abs(_bilinear(depth_b, pc, pr) - np.linalg.norm(pts - b, axis=1)) < 0.05
    keep = on_facade & seen
    assert keep.sum() > 300
    colour_a = img_a[rows[keep], cols[keep]].astype(float)
    colour_b = _bilinear(img_b, pc[keep], pr[keep])
    diff = np.abs(colour_a - colour_b).mean(axis=1)
    assert np.median(diff) < 5
    # the same comparison with the points shuffled differs a lot (the test can fail)
    shuffled = np.abs(colour_a - colour_b[rng.permutation(len(colour_b))]).mean(axis=1)
    assert np.median(shuffled) > 4 * np.median(diff) + 10


def test_same_seed_same_image_other_seed_differs():
    scene = render.default_scene(seed=3)
    one = render.render_panorama(scene, CAM, 10.0, 512)
    two = render.render_panorama(render.default_scene(seed=3), CAM, 10.0, 512)
    other = render.render_panorama(render.default_scene(seed=4), CAM, 10.0, 512)
    assert one.shape == (256, 512, 3) and one.dtype == np.uint8
    assert np.array_equal(one, two)
    assert np.abs(one.astype(int) - other).mean() > 10


def test_facades_have_contrast_and_the_image_has_all_parts():
    scene = render.default_scene()
    img = render.render_panorama(scene, CAM, 0.0, W)
    depth = render.depth_panorama(scene, CAM, 0.0, W, H)
    rows, cols = np.mgrid[0:H, 0:W]
    dirs = np.stack([_direction(0.0, cols, rows)[i] for i in range(3)], axis=-1)
    pts = CAM + np.where(np.isfinite(depth), depth, 0)[..., None] * dirs
    grey = _grey(img)
    facade = np.isfinite(depth) & (np.abs(np.abs(pts[..., 0]) - 8.0) < 1e-3)
    ground = np.isfinite(depth) & (np.abs(pts[..., 2]) < 1e-3)
    sky = np.isinf(depth)
    assert facade.mean() > 0.15 and ground.mean() > 0.25 and sky.mean() > 0.15
    assert grey[facade].std() > 30
    assert grey[ground].std() > 20
    # the sky is smooth: little local contrast compared with the façades
    gy, gx = np.gradient(grey)
    grad = np.hypot(gx, gy)
    assert np.median(grad[sky]) < 2 and np.median(grad[facade]) > 3 * np.median(grad[sky])


def test_antialiasing_and_size_options():
    scene = render.default_scene()
    plain = render.render_panorama(scene, CAM, 0.0, 256)
    smooth = render.render_panorama(scene, CAM, 0.0, 256, aa=2)
    tall = render.render_panorama(scene, CAM, 0.0, 256, height=100)
    assert smooth.shape == plain.shape == (128, 256, 3) and tall.shape == (100, 256, 3)
    assert 0 < np.abs(plain.astype(int) - smooth).mean() < 20
    # the 2× supersampled image is the box-filtered 2× image
    big = render.render_panorama(scene, CAM, 0.0, 512).astype(float)
    box = big.reshape(128, 2, 256, 2, 3).mean(axis=(1, 3))
    assert np.abs(box - smooth).max() <= 1.0


def test_invalid_input_is_refused():
    with pytest.raises(ValueError):
        StreetScene(np.array([[0.0, 0.0]]))
    with pytest.raises(ValueError):
        StreetScene(np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 5.0]]))
    with pytest.raises(ValueError):
        StreetScene(np.array([[0.0, 0.0], [0.0, 5.0]]), half_width_m=0)
    with pytest.raises(ValueError):
        render.render_panorama(_straight(), [0.0, 20.0, -1.0], 0.0, 64)
    with pytest.raises(ValueError):
        render.street_cameras(_straight(), spacing_m=0)


# --------------------------------------------------------------------------- SIFT


def test_sift_finds_and_matches_thousands_of_features(cv2):
    scene = render.default_scene(seed=1)
    pos, heading = render.street_cameras(scene, spacing_m=3.0, lateral_offset_m=0.5)
    i, j = 4, 5
    img_a = render.render_panorama(scene, pos[i], heading[i], W)
    img_b = render.render_panorama(scene, pos[j], heading[j], W)
    sift = cv2.SIFT_create()
    ka, da = sift.detectAndCompute(cv2.cvtColor(img_a, cv2.COLOR_RGB2GRAY), None)
    kb, db = sift.detectAndCompute(cv2.cvtColor(img_b, cv2.COLOR_RGB2GRAY), None)
    assert len(ka) > 2000 and len(kb) > 2000
    pairs = cv2.BFMatcher().knnMatch(da, db, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
    assert len(good) > 200
    # most matches agree with the geometry: a's keypoint, lifted to 3-D with a's depth and
    # projected into b, lands within 3 px of b's keypoint
    depth = render.depth_panorama(scene, pos[i], heading[i], W, H)
    xa = np.array([ka[m.queryIdx].pt for m in good])
    xb = np.array([kb[m.trainIdx].pt for m in good])
    # (OpenCV's keypoint coordinates, like project's, put pixel centres at integers)
    near = np.rint(xa).astype(int)
    d = depth[np.clip(near[:, 1], 0, H - 1), near[:, 0] % W]
    fin = np.isfinite(d)
    dirs = np.stack([_direction(heading[i], c, r) for c, r in xa[fin]])
    pts = pos[i] + d[fin, None] * dirs
    pc, pr = render.project(pos[j], heading[j], pts, W)
    err_c = np.abs((pc - xb[fin, 0] + W / 2) % W - W / 2)
    err = np.hypot(err_c, pr - xb[fin, 1])
    print(f"SIFT: {len(ka)} and {len(kb)} keypoints, {len(good)} matches, "
          f"{(err < 3).mean():.0%} within 3 px of the geometry")
    assert (err < 3).sum() > 0.7 * len(good)
