"""core.panorama: bearings of panorama columns, directions, the views' rotations and remap
tables, and the split of synthetic panoramas whose pixels encode where they look."""
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import PLUGIN_PATH
from street_asset_geotagger.core import panorama as P
from street_asset_geotagger.dependencies import require

import coded_panorama  # noqa: E402

W, H = 512, 256


# --- columns and bearings ------------------------------------------------------------------

def test_column_bearings_by_hand():
    # W = 512: one column spans 360/512 = 0.703125°; column 0's centre is half a column
    # right of the left edge (heading − 180°), column W−1's half a column left of the right edge.
    step = 360.0 / W
    assert P.column_to_bearing(0, W, 0.0) == pytest.approx(180.0 + step / 2)
    assert P.column_to_bearing(W - 1, W, 0.0) == pytest.approx(180.0 - step / 2)
    assert P.column_to_bearing(0, W, 90.0) == pytest.approx(270.0 + step / 2)
    # the centre of the image (column W/2 − 0.5, between two pixels) looks along the heading
    for heading in (0.0, 37.5, 350.0):
        assert P.column_to_bearing(W / 2 - 0.5, W, heading) == pytest.approx(heading)
    assert P.column_to_bearing(W / 2, W, 350.0) == pytest.approx(350.0 + step / 2)
    # the left edge (column −0.5) looks backwards
    assert P.column_to_bearing(-0.5, W, 10.0) == pytest.approx(190.0)


def test_bearings_are_in_range_and_vectorised():
    cols = np.arange(W)
    for heading in (0.0, 179.0, 350.0, -10.0, 725.0):
        b = P.column_to_bearing(cols, W, heading)
        assert b.shape == (W,)
        assert np.all((b >= 0.0) & (b < 360.0))
    # a value a hair below a multiple of 360 must not come out as 360.0, but as (about) 0
    assert P.column_to_bearing(W / 2 - 0.5, W, -1e-15) == pytest.approx(0.0, abs=1e-9)
    assert P.views(pano_width=W)[0].bearing_of_column(63.5, -1e-15) == pytest.approx(0.0, abs=1e-9)


def test_wrap_unit_is_in_0_1():
    # np.mod(−1e-17, 1) is 1.0 in floating point: _wrap_unit's contract is [0, 1)
    np.testing.assert_array_equal(P._wrap_unit(np.array([-1e-17, 0.0, 0.25, 1.0, 3.5, -0.25])),
                                  [0.0, 0.0, 0.25, 0.0, 0.5, 0.75])


@pytest.mark.parametrize("heading", [0.0, 90.0, 350.0, 359.9, -45.0])
def test_round_trips_with_wrap_around(heading):
    cols = np.concatenate([np.arange(W, dtype=float), [-0.5, -0.25, W - 0.75, 12.3]])
    back = P.bearing_to_column(P.column_to_bearing(cols, W, heading), W, heading)
    assert np.allclose(back, cols, atol=1e-9)
    bearings = np.linspace(0.0, 360.0, 1441)[:-1]
    cols2 = P.bearing_to_column(bearings, W, heading)
    assert np.all((cols2 >= -0.5) & (cols2 < W - 0.5))
    assert np.allclose(P.column_to_bearing(cols2, W, heading), bearings, atol=1e-9)


def test_wrap_around_at_heading_350():
    # heading 350°: bearing 10° is 20° right of the centre, bearing 170° is 180° from it
    assert P.bearing_to_column(10.0, W, 350.0) == pytest.approx(W / 2 - 0.5 + 20.0 / 360.0 * W)
    assert P.bearing_to_column(350.0, W, 350.0) == pytest.approx(W / 2 - 0.5)
    assert P.bearing_to_column(170.0, W, 350.0) == pytest.approx(-0.5)
    assert P.bearing_to_column(170.01, W, 350.0) == pytest.approx(-0.5 + 0.01 / 360 * W)
    assert P.bearing_to_column(169.99, W, 350.0) == pytest.approx(W - 0.5 - 0.01 / 360 * W)
    assert P.column_to_bearing(W - 1, W, 350.0) == pytest.approx(170.0 - 360.0 / W / 2)


# --- directions ----------------------------------------------------------------------------

def test_pano_directions_by_hand():
    # centre of the image: forward (+z); a quarter turn right: +x; top row: nearly up (−y)
    d = P.pano_directions([W / 2 - 0.5, 3 * W / 4 - 0.5, W / 4 - 0.5, -0.5],
                          [H / 2 - 0.5] * 4, W, H)
    assert np.allclose(d, [[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 0, -1]], atol=1e-12)
    up = P.pano_directions(W / 2 - 0.5, -0.5, W, H)
    assert np.allclose(up, [[0, -1, 0]], atol=1e-12)
    row0 = P.pano_directions(W / 2 - 0.5, 0, W, H)[0]
    assert row0[1] < 0 and math.degrees(math.asin(-row0[1])) == pytest.approx(90 - 180 / H / 2)


def test_directions_pixel_round_trip():
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, W - 0.5, 2000)
    y = rng.uniform(0.0, H - 1.0, 2000)
    d = P.pano_directions(x, y, W, H)
    assert d.shape == (2000, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    x2, y2 = P.direction_to_pano_pixel(d, W, H)
    assert np.allclose(x2, x, atol=1e-9) and np.allclose(y2, y, atol=1e-9)
    # scale does not matter, and the x range is [−0.5, W − 0.5)
    x3, _ = P.direction_to_pano_pixel(5.0 * d, W, H)
    assert np.allclose(x3, x, atol=1e-9)
    # one direction alone, or a grid of them (..., 3)
    one = P.direction_to_pano_pixel([0.0, 0.0, 1.0], W, H)
    assert one == pytest.approx((W / 2 - 0.5, H / 2 - 0.5))
    gx, gy = P.direction_to_pano_pixel(d[:12].reshape(2, 2, 3, 3), W, H)
    assert gx.shape == (2, 2, 3) and np.allclose(gx.ravel(), x[:12]) and np.allclose(gy.ravel(), y[:12])
    xb, _ = P.direction_to_pano_pixel([[0.0, 0.0, -1.0], [-1e-17, 0.0, -1.0]], W, H)
    assert np.all((xb >= -0.5) & (xb < W - 0.5))


# --- views ---------------------------------------------------------------------------------

def test_views_defaults_and_focal():
    vs = P.views(pano_width=W)
    assert [v.index for v in vs] == list(range(8))
    assert [v.yaw_deg for v in vs] == [0, 45, 90, 135, 180, 225, 270, 315]
    assert all(v.width == 128 and v.height == 128 and v.fov_deg == 90 for v in vs)
    assert vs[0].focal_px == pytest.approx(64.0)
    v = P.views(4, 120.0, pano_width=W)
    assert [x.yaw_deg for x in v] == [0, 90, 180, 270]
    assert v[0].width == 170 and v[0].width % 2 == 0  # 512·120/360 = 170.7 → even 170
    assert v[0].focal_px == pytest.approx(85.0 / math.tan(math.radians(60.0)))
    r = P.views(3, 60.0, width=100, height=50)
    assert (r[1].width, r[1].height, r[1].yaw_deg) == (100, 50, 120.0)
    assert hash(r[1]) == hash(P.View(1, 120.0, 60.0, 100, 50))  # frozen, usable as a key


def test_view_rays_reach_the_field_of_view():
    # a square 90° view: the corners of its image lie at tan 45° = 1 off the axis, both ways
    view = P.View(0, 0.0, 90.0, 128, 128)
    np.testing.assert_allclose(view.rays([-0.5, 127.5], [-0.5, 127.5]), [[-1.0, -1.0, 1.0], [1.0, 1.0, 1.0]])
    # a 2:1 view of 120°: its top edge is tan 60° / 2 above the axis
    wide = P.View(0, 0.0, 120.0, 200, 100)
    np.testing.assert_allclose(wide.rays(99.5, -0.5), [[0.0, -math.tan(math.radians(60.0)) / 2, 1.0]])


def test_remap_table_of_a_view_reaching_the_poles_is_clamped_to_the_first_and_last_rows():
    # 4000 px high and 16 wide at 90°: its top and bottom rows look 89.8° up and down, beyond
    # the panorama's first and last row centres (89.65° at H = 256)
    map_x, map_y = P.remap_table(P.View(0, 0.0, 90.0, 16, 4000), W, H)
    assert map_y.min() == 0.0 and map_y.max() == H - 1.0
    assert np.all(np.diff(map_y[:, 8]) >= 0)  # down the view is down the panorama


def test_cam_from_pano_of_view_2_looks_right():
    view = P.views(pano_width=W)[2]
    assert view.yaw_deg == 90.0
    R = view.cam_from_pano
    assert np.allclose(R @ [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], atol=1e-12)
    assert np.allclose(R @ [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], atol=1e-12)  # the heading is to its left
    assert np.allclose(R @ [0.0, 1.0, 0.0], [0.0, 1.0, 0.0])
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    theta = math.radians(-90.0)  # R_y(θ) as written in the convention
    expected = [[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]]
    assert np.allclose(R, expected)


def _pycolmap_panorama():
    """pycolmap is pinned (requirements.txt): missing is a failure, not a skip."""
    require("pycolmap")
    from pycolmap import panorama

    return panorama


def test_same_conventions_as_pycolmap_panorama():
    pp = _pycolmap_panorama()
    ours = [v.cam_from_pano for v in P.views(pano_width=W)]
    theirs = pp.get_virtual_rotations(8, [0.0])
    assert len(theirs) == 8
    assert all(np.allclose(a, b, atol=1e-12) for a, b in zip(ours, theirs))
    # pycolmap's panorama pixels are COLMAP's (top-left pixel centre at 0.5, 0.5): ours + 0.5
    rng = np.random.default_rng(1)
    d = rng.normal(size=(500, 3))
    x, y = P.direction_to_pano_pixel(d, W, H)
    uv = pp.spherical_img_from_cam((W, H), d)
    assert np.allclose(np.mod(uv[:, 0] - (x + 0.5) + W / 2, W) - W / 2, 0.0, atol=1e-9)
    assert np.allclose(uv[:, 1], y + 0.5, atol=1e-9)


def test_bearing_of_column():
    view = P.views(pano_width=W)[2]  # yaw 90°, f = 64, w = 128
    assert view.bearing_of_column(63.5, 10.0) == pytest.approx(100.0)
    assert view.bearing_of_column(127.5, 10.0) == pytest.approx(145.0)  # right edge: +fov/2
    assert view.bearing_of_column(-0.5, 300.0) == pytest.approx(345.0)
    assert view.bearing_of_column(127.5, 300.0) == pytest.approx(75.0)   # wraps past north
    b = view.bearing_of_column(np.arange(128), 0.0)
    assert b.shape == (128,) and np.all(np.diff(b) > 0)


def test_remap_table_of_view_0_maps_its_centre_to_the_panorama_centre():
    view = P.views(pano_width=W)[0]
    map_x, map_y = P.remap_table(view, W, H)
    assert map_x.shape == map_y.shape == (128, 128)
    assert map_x.dtype == map_y.dtype == np.float32
    # an even view has its centre between pixels 63 and 64, symmetric about the pano centre
    cx = map_x[63:65, 63:65].mean()
    cy = map_y[63:65, 63:65].mean()
    assert cx == pytest.approx(W / 2 - 0.5, abs=1e-3) and cy == pytest.approx(H / 2 - 0.5, abs=1e-3)
    # an odd view has a centre pixel, which samples the panorama's centre exactly
    odd = P.View(0, 0.0, 90.0, 129, 129)
    ox, oy = P.remap_table(odd, W, H)
    assert ox[64, 64] == pytest.approx(W / 2 - 0.5, abs=1e-4)
    assert oy[64, 64] == pytest.approx(H / 2 - 0.5, abs=1e-4)
    # up is up, right is right
    assert map_y[0, 64] < map_y[127, 64] and map_x[64, 0] < map_x[64, 127]
    # the horizontal edges of a 90° view are 45° either side: 64 panorama columns
    assert ox[64, 0] == pytest.approx(W / 2 - 0.5 + math.degrees(math.atan(-64 / 64.5)) * W / 360, abs=1e-3)
    assert ox[64, 0] == pytest.approx(W / 2 - 0.5 - 64, abs=0.5)


def test_remap_table_of_the_back_view_crosses_the_seam():
    view = P.views(pano_width=W)[4]  # yaw 180°: the panorama's left and right edges
    map_x, map_y = P.remap_table(view, W, H)
    assert np.all((map_x >= -0.5) & (map_x < W - 0.5)) and np.all((map_y >= 0) & (map_y <= H - 1))
    assert map_x[64, :64].min() > W / 2 and map_x[64, 64:].max() < W / 2


def synthetic_panorama():
    return coded_panorama.synthetic_panorama(W, H)


def decoded_column(pixels):
    return coded_panorama.decoded_column(pixels, W)


def circular_px(a, b):
    return np.abs((a - b + W / 2) % W - W / 2)


def test_split_samples_the_right_columns_for_all_views():
    image = synthetic_panorama()
    heading = 350.0
    vs = P.views(pano_width=W)
    out = P.split_panorama(image, vs)
    assert len(out) == 8
    for view, crop in zip(vs, out):
        assert crop.shape == (128, 128, 3) and crop.dtype == np.uint8
        map_x, _ = P.remap_table(view, W, H)
        centre_row = crop[view.height // 2]
        # the centre column samples the panorama column the view's yaw points at
        # (column w/2 is half a pixel right of the view's axis)
        expected = P.bearing_to_column(heading + view.yaw_deg, W, heading) + W / 360 * math.degrees(
            math.atan(0.5 / view.focal_px))
        assert circular_px(decoded_column(centre_row[view.width // 2]), expected) <= 1.0, view
        # every column of the centre row samples the column of its remap table, within 1 px
        assert circular_px(decoded_column(centre_row), map_x[view.height // 2]).max() <= 1.0, view
        # the bearing of each view column is the bearing of the panorama column it samples
        sampled = map_x[view.height // 2].astype(float)
        b_view = view.bearing_of_column(np.arange(view.width), heading)
        b_pano = P.column_to_bearing(sampled, W, heading)
        assert np.abs((b_view - b_pano + 180) % 360 - 180).max() < 0.2, view
        # the centre row looks at the horizon, the top row above it
        assert abs(int(crop[view.height // 2, view.width // 2, 2]) - H / 2) <= 1
        assert crop[0, view.width // 2, 2] < crop[-1, view.width // 2, 2]


def test_split_keeps_channels():
    gray = synthetic_panorama()[:, :, 0].copy()
    out = P.split_panorama(gray, P.views(2, 90.0, pano_width=W))
    assert out[0].shape == (128, 128) and out[0].dtype == np.uint8
    one = gray[:, :, None]
    assert P.split_panorama(one, P.views(1, 60.0, width=32))[0].shape == (32, 32, 1)
    rgba = np.dstack([synthetic_panorama(), np.full((H, W), 255, np.uint8)])
    assert P.split_panorama(rgba, P.views(1, 60.0, width=32))[0].shape == (32, 32, 4)


def test_remap_tables_are_shared():
    tables = P.RemapTables()
    vs = P.views(pano_width=W)
    first = [tables.get(v, W, H) for v in vs]
    assert len(tables) == 8
    for _ in range(5):  # more panoramas of the same size: the same table objects
        assert all(tables.get(v, W, H) is t for v, t in zip(vs, first))
    again = P.views(pano_width=W)  # equal views, built anew, share them too
    assert tables.get(again[3], W, H) is first[3]
    image = synthetic_panorama()
    P.split_panorama(image, vs, tables)
    P.split_panorama(image, vs, tables)
    assert len(tables) == 8
    tables.get(vs[0], 2 * W, 2 * H)  # another size: another table
    assert len(tables) == 9


@pytest.mark.parametrize("call", [
    lambda: P.split_panorama(np.zeros((100, 300, 3), np.uint8), P.views(pano_width=300)),
    lambda: P.split_panorama(np.zeros((256, 256, 3), np.uint8), P.views(pano_width=256)),
    lambda: P.split_panorama(np.zeros((H, W, 3), np.float32), P.views(pano_width=W)),
    lambda: P.split_panorama(np.zeros((H, W, 3), np.uint8), []),
    lambda: P.split_panorama("not an image", P.views(pano_width=W)),
    lambda: P.remap_table(P.views(pano_width=W)[0], 500, 256),
    lambda: P.pano_directions(0, 0, 300, 100),
    lambda: P.direction_to_pano_pixel([[0, 0, 1]], 300, 100),
    lambda: P.direction_to_pano_pixel([0, 1], W, H),
    lambda: P.views(0, pano_width=W),
    lambda: P.views(8, 0.0, pano_width=W),
    lambda: P.views(8, 180.0, pano_width=W),
    lambda: P.views(8, -10.0, pano_width=W),
    lambda: P.views(8, 90.0),
    lambda: P.View(0, 0.0, 90.0, 0, 10),
    lambda: P.View(0, 0.0, 90.0, 10, 0),
    lambda: P.View(0, 0.0, 90.0, 10.5, 10),
    lambda: P.View(0, 0.0, 0.0, 10, 10),
    lambda: P.View(0, 0.0, 180.0, 10, 10),
    lambda: P.View(0, 0.0, -10.0, 10, 10),
    lambda: P.View(0, 0.0, 200.0, 10, 10),
    lambda: P.views(2.5, pano_width=W),
    lambda: P.views(8, 90.0, pano_width=0),
    lambda: P.views(8, 90.0, pano_width=-512),
    lambda: P.pano_directions(0, 0, 512.5, 256.25),
    lambda: P.pano_directions(0, 0, 1, 0.5),
    lambda: P.pano_directions(0, 0, 0, 0),
    lambda: P.split_panorama(np.zeros((0, 0, 3), np.uint8), P.views(pano_width=W)),
    lambda: P.split_panorama(np.zeros((H, W, 2), np.uint8), P.views(pano_width=W)),
    lambda: P.split_panorama(np.zeros((H, W, 3, 1), np.uint8), P.views(pano_width=W)),
    lambda: P.split_panorama(np.zeros(W, np.uint8), P.views(pano_width=W)),
])
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()


def test_smallest_sizes_are_accepted():
    P.check_pano_size(2, 1)  # the smallest equirectangular panorama
    P.check_pano_size(2.0, 1.0)  # whole numbers given as floats
    assert P.View(0, 0.0, 179.9, 1, 1).width == 1 and P.View(0, 0.0, 0.1, 1, 1).fov_deg == 0.1
    assert len(P.views(1, 90.0, width=2)) == 1 and len(P.views(4.0, 90.0, width=8)) == 4
    # a tiny panorama still gets views of at least 2 pixels (an even width)
    assert P.views(4, 10.0, pano_width=8)[0].width == 2
    assert P.views(4, 90.0, pano_width=1)[0].width == 2
    assert P.views(4, 90.0, pano_width=40)[0].width == 10  # a quarter of 40 px, even already
    assert P.views(4, 90.0, pano_width=44)[0].width in (10, 12)  # 11 px: an even neighbour


def test_not_2_to_1_message_is_clear():
    with pytest.raises(ValueError, match=r"twice as wide.*300×100 \(width/height = 3.000, not 2\)"):
        P.split_panorama(np.zeros((100, 300, 3), np.uint8), P.views(pano_width=300))


def test_core_panorama_imports_without_qgis_or_cv2():
    code = ("import sys\n"
            "import street_asset_geotagger.core.panorama\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('qgis', 'PyQt5', 'cv2')]\n"
            "assert not bad, bad\nprint('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(PLUGIN_PATH), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr
