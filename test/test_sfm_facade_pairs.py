"""core.sfm_geometry.facade_view_pairs: which views of neighbouring panoramas are matched."""
import numpy as np

from street_asset_geotagger.core.sfm_geometry import camera_pairs, facade_view_pairs, view_pairs

YAWS = np.arange(8) * 45.0  # the 8 views of 90°: 0 ahead, 2 right, 4 behind, 6 left


def street(n=6, spacing=5.0):
    """Cameras every `spacing` metres along a street running north, all heading north."""
    xy = np.column_stack([np.zeros(n), np.arange(n) * spacing])
    return xy, [0.0] * n, camera_pairs(xy[:, 0], xy[:, 1], 4, 40.0)


def test_side_views_pair_with_the_same_side_only():
    xy, heading, pairs = street()
    chosen = facade_view_pairs(pairs, xy, heading, YAWS, 90.0, 60.0)
    right, left = {1, 2, 3}, {5, 6, 7}
    for a, i, b, j in chosen:
        assert not (i in right and j in left) and not (i in left and j in right), (a, i, b, j)
    # the right-hand view of each camera is matched to a right-hand view of the next one
    assert all(any(p[:3] == (a, 2, a + 1) and p[3] in right for p in chosen) for a in range(5))


def test_views_facing_each_other_are_not_paired():
    xy, heading, pairs = street()
    for a, i, b, j in facade_view_pairs(pairs, xy, heading, YAWS, 90.0, 60.0):
        assert abs((YAWS[i] - YAWS[j] + 180) % 360 - 180) <= 60.0


def test_each_pair_is_among_the_best_of_one_of_its_views():
    xy, heading, pairs = street(n=10)
    chosen = facade_view_pairs(pairs, xy, heading, YAWS, 90.0, 60.0, per_view=2)
    wide = facade_view_pairs(pairs, xy, heading, YAWS, 90.0, 60.0, per_view=64)
    assert set(chosen) < set(wide)
    count = {}
    for a, i, b, j in chosen:
        count[(a, i)] = count.get((a, i), 0) + 1
        count[(b, j)] = count.get((b, j), 0) + 1
    # a view holds its own 2 best and, at most, those its 4 neighbours' views each kept
    assert max(count.values()) <= 2 + 4 * 2
    # fewer pairs than every view within 60° (3 per view and panorama pair)
    assert len(chosen) < len(view_pairs(pairs, heading, YAWS, 60.0)) / 2


def test_unknown_headings_pair_every_view():
    xy, heading, pairs = street(n=2)
    chosen = facade_view_pairs(pairs, xy, [None, 0.0], YAWS, 90.0, 60.0)
    assert len(chosen) == 64
