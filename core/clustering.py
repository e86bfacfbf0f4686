"""Positive MRF nodes → sites → objects (method step 4, last part).

Each ray with active intersections yields one site, the mean of those intersections. Sites
are merged by single-linkage clustering cut at a distance, which is exactly the connected
components of the graph "closer than the cut": a k-d tree finds those edges without the
n × n distance matrix of a dendrogram.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .mrf import Nodes


@dataclass
class Sites:
    ray: np.ndarray
    x: np.ndarray
    y: np.ndarray
    camera: np.ndarray
    n_nodes: Optional[np.ndarray] = None  # active intersections averaged into the site

    def __len__(self):
        return len(self.ray)


@dataclass
class Objects:
    """Clusters kept as objects, and for each site the object it belongs to (−1: none)."""

    x: np.ndarray
    y: np.ndarray
    n_views: np.ndarray
    n_sites: np.ndarray
    spread_m: np.ndarray
    site_object: np.ndarray

    def __len__(self):
        return len(self.x)


def ray_sites(nodes: Nodes, labels, camera):
    """One site per ray with active nodes: the mean of its active intersections."""
    on = np.asarray(labels, bool)
    ray = np.concatenate([nodes.ray_a[on], nodes.ray_b[on]])
    x = np.concatenate([nodes.x[on], nodes.x[on]])
    y = np.concatenate([nodes.y[on], nodes.y[on]])
    rays, inverse, counts = np.unique(ray, return_inverse=True, return_counts=True)
    sx = np.bincount(inverse, weights=x, minlength=len(rays)) / counts  # every ray here has ≥ 1 node
    sy = np.bincount(inverse, weights=y, minlength=len(rays)) / counts
    return Sites(ray=rays.astype(np.int64), x=sx, y=sy, camera=np.asarray(camera)[rays],
                 n_nodes=counts.astype(np.int64))


def single_linkage(x, y, cut):
    """Cluster label per point: single linkage cut at `cut` metres."""
    n = len(x)
    if n == 0:
        return np.empty(0, np.int64)
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(cut, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    # no mutate: directed=True finds weakly connected components, the same ones
    _, label = connected_components(graph, directed=False)  # pragma: no mutate
    return label.astype(np.int64)


def cluster_summary(x, y, label, camera, n=None):
    """Per cluster label: centre (mean), n_sites, n_views (distinct cameras) and spread_m
    (RMS distance of the sites from the centre)."""
    label = np.asarray(label, np.int64)
    n = n or 0  # bincount's arrays reach the largest label + 1 anyway
    n_sites = np.bincount(label, minlength=n)
    safe = np.maximum(n_sites, 1)
    cx = np.bincount(label, weights=x, minlength=n) / safe
    cy = np.bincount(label, weights=y, minlength=n) / safe
    sq = (x - cx[label]) ** 2 + (y - cy[label]) ** 2
    spread = np.sqrt(np.bincount(label, weights=sq, minlength=n) / safe)
    _, cam = np.unique(np.asarray(camera), return_inverse=True)
    views = np.unique(np.column_stack([label, cam]), axis=0) if len(label) else np.empty((0, 2), np.int64)
    n_views = np.bincount(views[:, 0], minlength=n)
    return cx, cy, n_sites, n_views, spread


def cluster_sites(sites: Sites, cut=1.0, min_views=2) -> Objects:
    """Objects at the mean of their clustered sites, kept when seen from ≥ min_views cameras."""
    label = single_linkage(sites.x, sites.y, cut)
    cx, cy, n_sites, n_views, spread = cluster_summary(sites.x, sites.y, label, sites.camera)
    keep = n_views >= min_views
    new_id = np.full(len(keep), -1, np.int64)
    new_id[keep] = np.arange(int(keep.sum()))
    return Objects(
        x=cx[keep], y=cy[keep], n_views=n_views[keep], n_sites=n_sites[keep],
        spread_m=spread[keep], site_object=new_id[label] if len(label) else label,
    )


def node_objects(nodes: Nodes, labels, sites: Sites, objects: Objects, n_rays):
    """Object index of each positive node (−1 for negative nodes or dropped clusters).

    A node lies in the sites of both its rays; it takes ray a's object, or ray b's when ray
    a's cluster was dropped.
    """
    # no mutate: the fill reaches only rays without a site, and no positive node has such a ray
    ray_object = np.full(n_rays, -1, np.int64)  # pragma: no mutate
    ray_object[sites.ray] = objects.site_object
    obj = np.where(ray_object[nodes.ray_a] >= 0, ray_object[nodes.ray_a], ray_object[nodes.ray_b])
    return np.where(np.asarray(labels, bool), obj, -1)
