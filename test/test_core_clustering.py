"""Sites, single-linkage clusters and objects of core.clustering on hand cases."""
import numpy as np
import pytest

from street_asset_geotagger.core import clustering
from street_asset_geotagger.core.clustering import Sites
from street_asset_geotagger.core.mrf import Nodes


def _nodes():
    """Four rays; nodes (0,1) at (0,0), (0,2) at (2,0), (1,2) at (10,10), (2,3) at (4,4)."""
    return Nodes(ray_a=np.array([0, 0, 1, 2]), ray_b=np.array([1, 2, 2, 3]),
                 dist_a=np.array([1.0, 2.0, 3.0, 4.0]), dist_b=np.array([1.0, 2.0, 3.0, 4.0]),
                 x=np.array([0.0, 2.0, 10.0, 4.0]), y=np.array([0.0, 0.0, 10.0, 4.0]))


def test_ray_sites_are_means_of_active_nodes():
    camera = np.array([7, 8, 9, 5])
    sites = clustering.ray_sites(_nodes(), [1, 1, 0, 0], camera)
    assert sites.ray.tolist() == [0, 1, 2]
    np.testing.assert_allclose(sites.x, [1.0, 0.0, 2.0])  # ray 0: mean of (0,0) and (2,0)
    np.testing.assert_allclose(sites.y, [0.0, 0.0, 0.0])
    assert sites.camera.tolist() == [7, 8, 9]
    assert len(sites) == 3


def test_ray_sites_three_nodes_on_one_ray():
    sites = clustering.ray_sites(_nodes(), [0, 1, 1, 1], np.arange(4))
    assert sites.ray.tolist() == [0, 1, 2, 3]
    # ray 2 holds (2,0), (10,10), (4,4)
    np.testing.assert_allclose(sites.x, [2.0, 10.0, 16.0 / 3.0, 4.0])
    np.testing.assert_allclose(sites.y, [0.0, 10.0, 14.0 / 3.0, 4.0])


def test_ray_sites_none_active():
    sites = clustering.ray_sites(_nodes(), [0, 0, 0, 0], np.arange(4))
    assert len(sites) == 0 and len(sites.x) == 0 and len(sites.camera) == 0


def _n_clusters(label):
    return len(np.unique(label))


def test_single_linkage_chain_below_cut_is_one_cluster():
    x = np.arange(20) * 0.9  # 17.1 m end to end, every step 0.9 m
    label = clustering.single_linkage(x, np.zeros(20), 1.0)
    assert _n_clusters(label) == 1


def test_single_linkage_chain_above_cut_is_separate():
    x = np.arange(20) * 1.1
    label = clustering.single_linkage(x, np.zeros(20), 1.0)
    assert _n_clusters(label) == 20


def test_single_linkage_mixed_chain_and_diagonal():
    # two chains 0.9 m apart, a 1.1 m gap between them, and a diagonal step of 0.95 m
    x = np.array([0.0, 0.9, 1.8, 2.9, 3.8, 3.8 + 0.95 / np.sqrt(2)])
    y = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.95 / np.sqrt(2)])
    label = clustering.single_linkage(x, y, 1.0)
    assert label[0] == label[1] == label[2]
    assert label[3] == label[4] == label[5]
    assert label[2] != label[3]
    assert _n_clusters(clustering.single_linkage(x, y, 1.2)) == 1
    assert _n_clusters(clustering.single_linkage(x, y, 0.5)) == 6


def test_single_linkage_empty_and_single():
    assert len(clustering.single_linkage(np.empty(0), np.empty(0), 1.0)) == 0
    assert clustering.single_linkage(np.array([3.0]), np.array([4.0]), 1.0).tolist() == [0]


def _sites(xy, camera):
    xy = np.asarray(xy, float)
    return Sites(ray=np.arange(len(xy)), x=xy[:, 0], y=xy[:, 1], camera=np.asarray(camera))


def test_cluster_sites_hand_case():
    # cluster B first (two sites of camera 3 only: dropped), then cluster A of 3 cameras
    sites = _sites([(10.0, 0.0), (10.5, 0.0), (0.0, 0.0), (0.6, 0.0), (0.0, 0.6)],
                   [3, 3, 0, 1, 2])
    objects = clustering.cluster_sites(sites, cut=1.0, min_views=2)
    assert len(objects) == 1
    assert (objects.x[0], objects.y[0]) == pytest.approx((0.2, 0.2))
    assert objects.n_views.tolist() == [3]
    assert objects.n_sites.tolist() == [3]
    # squared distances from (0.2, 0.2): 0.08, 0.20, 0.20 → RMS √0.16 = 0.4
    assert objects.spread_m[0] == pytest.approx(0.4)
    assert objects.site_object.tolist() == [-1, -1, 0, 0, 0]


def test_cluster_sites_min_views_counts_cameras_not_sites():
    # three sites of one camera and one of another, then two of one camera
    sites = _sites([(0, 0), (0.3, 0), (0.6, 0), (0.9, 0), (20, 0), (20.2, 0)], [4, 4, 4, 5, 6, 6])
    objects = clustering.cluster_sites(sites, cut=1.0, min_views=2)
    assert len(objects) == 1
    assert objects.n_views.tolist() == [2] and objects.n_sites.tolist() == [4]
    assert objects.x[0] == pytest.approx(0.45)
    assert objects.site_object.tolist() == [0, 0, 0, 0, -1, -1]
    # min_views = 1 keeps both, in cluster order
    both = clustering.cluster_sites(sites, cut=1.0, min_views=1)
    assert len(both) == 2
    assert both.n_views.tolist() == [2, 1]
    assert both.spread_m[1] == pytest.approx(0.1)
    assert both.site_object.tolist() == [0, 0, 0, 0, 1, 1]
    # min_views = 3 drops everything
    none = clustering.cluster_sites(sites, cut=1.0, min_views=3)
    assert len(none) == 0 and none.site_object.tolist() == [-1] * 6


def test_cluster_sites_empty():
    objects = clustering.cluster_sites(_sites(np.empty((0, 2)), np.empty(0, np.int64)))
    assert len(objects) == 0 and len(objects.site_object) == 0


def test_node_objects_mapping():
    nodes = _nodes()
    labels = np.array([1, 1, 0, 1])
    # sites: ray 0 (1,0) cam 0; ray 1 (0,0) cam 1; ray 2 mean of (2,0),(4,4) = (3,2) cam 2;
    # ray 3 (4,4) cam 2
    sites = clustering.ray_sites(nodes, labels, np.array([0, 1, 2, 2]))
    np.testing.assert_allclose(np.column_stack([sites.x, sites.y]), [(1, 0), (0, 0), (3, 2), (4, 4)])
    objects = clustering.cluster_sites(sites, cut=1.5, min_views=2)
    # rays 0 and 1 (1 m apart, cameras 0 and 1) form one object; rays 2 and 3 are 2.24 m
    # apart: two single-camera clusters, dropped
    assert len(objects) == 1
    assert (objects.x[0], objects.y[0]) == pytest.approx((0.5, 0.0))
    assert objects.site_object.tolist() == [0, 0, -1, -1]
    node_obj = clustering.node_objects(nodes, labels, sites, objects, n_rays=4)
    # node (0,2): ray 0 in object 0; node (1,2) is negative; node (2,3): both dropped
    assert node_obj.tolist() == [0, 0, -1, -1]


def test_node_objects_falls_back_to_ray_b():
    nodes = _nodes()
    labels = np.array([0, 1, 0, 1])  # nodes (0,2) and (2,3)
    # ray 0's site alone (one camera: dropped), rays 2 and 3 one object of cameras 1, 2
    sites = Sites(ray=np.array([0, 2, 3]), x=np.array([2.0, 3.0, 3.5]), y=np.array([0.0, 2.0, 2.0]),
                  camera=np.array([0, 1, 2]))
    objects = clustering.cluster_sites(sites, cut=1.0, min_views=2)
    assert len(objects) == 1 and objects.site_object.tolist() == [-1, 0, 0]
    node_obj = clustering.node_objects(nodes, labels, sites, objects, n_rays=4)
    # node (0,2): ray a's cluster was dropped, so it takes ray b's object
    assert node_obj.tolist() == [-1, 0, -1, 0]


def test_cluster_sites_defaults_are_the_methods_1_m_and_two_views():
    # method step 4: single linkage cut at 1 m, an object needs ≥ 2 views
    near = clustering.cluster_sites(_sites([(0, 0), (0.9, 0)], [0, 1]))
    assert len(near) == 1 and near.n_views.tolist() == [2]
    assert len(clustering.cluster_sites(_sites([(0, 0), (1.1, 0)], [0, 1]))) == 0  # two one-view clusters
    assert len(clustering.cluster_sites(_sites([(0, 0), (0.9, 0)], [0, 0]))) == 0  # one camera


def test_cluster_summary_single_sites_and_empty_clusters():
    # labels 0 and 2 hold one site each, label 1 none (refineassets passes n = number of assets)
    cx, cy, n_sites, n_views, spread = clustering.cluster_summary(
        np.array([3.0, -1.0]), np.array([4.0, 2.0]), np.array([0, 2]), np.array([5, 6]), n=4)
    np.testing.assert_allclose(cx, [3.0, 0.0, -1.0, 0.0])  # a site alone is its centre; no NaN
    np.testing.assert_allclose(cy, [4.0, 0.0, 2.0, 0.0])
    assert n_sites.tolist() == [1, 0, 1, 0] and n_views.tolist() == [1, 0, 1, 0]
    np.testing.assert_allclose(spread, 0.0)
    # without n: one entry per label up to the largest
    assert len(clustering.cluster_summary(np.zeros(3), np.zeros(3), np.array([0, 2, 2]), np.zeros(3))[0]) == 3
    assert all(len(a) == 0 for a in clustering.cluster_summary(np.empty(0), np.empty(0), [], np.empty(0)))


def test_node_objects_second_object():
    # two objects, A at x ≈ 0 (rays 0, 1) and B at x ≈ 10 (rays 2, 3); node 1 (rays 2, 3) is in B
    nodes = Nodes(ray_a=np.array([0, 2]), ray_b=np.array([1, 3]), dist_a=np.ones(2), dist_b=np.ones(2),
                  x=np.array([0.0, 10.0]), y=np.array([0.0, 0.0]))
    sites = clustering.ray_sites(nodes, [1, 1], np.array([0, 1, 0, 1]))
    objects = clustering.cluster_sites(sites, cut=1.0, min_views=2)
    assert len(objects) == 2 and objects.x.tolist() == pytest.approx([0.0, 10.0])
    assert clustering.node_objects(nodes, [1, 1], sites, objects, n_rays=4).tolist() == [0, 1]


def test_node_objects_takes_ray_as_object_when_its_rays_differ():
    # hand-made sites: rays 0, 2 form object 0 at x ≈ 0, rays 1, 3 object 1 at x ≈ 10; a node
    # of rays 1 (object 1) and 2 (object 0) takes ray a's object, 1
    nodes = Nodes(ray_a=np.array([1]), ray_b=np.array([2]), dist_a=np.ones(1), dist_b=np.ones(1),
                  x=np.array([5.0]), y=np.array([0.0]))
    sites = Sites(ray=np.arange(4), x=np.array([0.0, 10.0, 0.5, 10.5]), y=np.zeros(4), camera=np.array([0, 0, 1, 1]))
    objects = clustering.cluster_sites(sites, cut=1.0, min_views=2)
    assert objects.site_object.tolist() == [0, 1, 0, 1]
    assert clustering.node_objects(nodes, [1], sites, objects, n_rays=4).tolist() == [1]
