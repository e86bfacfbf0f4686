"""Detections → objects: rays, MRF nodes, ICM, sites and clusters in one call.

The Processing algorithm and the benchmark both run this, so what is measured is what
users run.
"""
from dataclasses import dataclass, field
from typing import Callable, List, Optional

import numpy as np

from .clustering import Objects, Sites, cluster_sites, node_objects, ray_sites
from .geodesy import LocalFrame
from .map_prior import DEFAULT_CUTOFF, MapPrior, Refinement, refine_objects
from .mrf import MRFOptions, Nodes, admissible_intersections, icm
from .progress import report
from .rays import Rays, camera_index, rays_from_detections
from .uncertainty import Uncertainty, UncertaintyOptions, object_uncertainty

#: Share of the progress bar for each stage (intersections, ICM, clustering).
_STAGES = (0.3, 0.65, 0.05)


@dataclass
class TriangulationResult:
    frame: LocalFrame
    rays: Rays
    nodes: Nodes
    labels: np.ndarray
    sites: Sites
    objects: Objects
    node_object: np.ndarray
    energy_history: List[float] = field(default_factory=list)
    refinement: Optional[Refinement] = None
    uncertainty: Optional[Uncertainty] = None

    def objects_xy(self):
        """The objects' positions in the local frame: refined by the map prior when one was given."""
        if self.refinement is not None:
            return self.refinement.x, self.refinement.y
        return self.objects.x, self.objects.y

    def objects_lonlat(self):
        return self.frame.to_lonlat(*self.objects_xy())

    def site_ranges(self):
        """Distance of each site from its ray's camera, along the ray."""
        r, s = self.rays, self.sites
        return (s.x - r.x[s.ray]) * r.dx[s.ray] + (s.y - r.y[s.ray]) * r.dy[s.ray]

    def sites_lonlat(self):
        return self.frame.to_lonlat(self.sites.x, self.sites.y)

    def nodes_lonlat(self):
        return self.frame.to_lonlat(self.nodes.x, self.nodes.y)


def _stage(progress, lo, span):
    if progress is None:
        return None
    return lambda f: progress(lo + span * f)


def triangulate(lon, lat, bearing_deg, depth_m, camera_key, options: MRFOptions = None,
                cluster_distance=1.0, min_views=2, progress: Callable = None,
                prior=None, kernel_cutoff=DEFAULT_CUTOFF,
                uncertainty: UncertaintyOptions = None) -> TriangulationResult:
    """Geotag objects from detections given as camera lon/lat, bearing and depth in metres.

    `camera_key` identifies the camera of each detection (ids, or an (n, 2) array of
    coordinates). `prior`, optional, is (lon, lat, sigma_m) of map-prior nodes: objects are
    then placed at the W-weighted mean of their sites. `progress(fraction)` may return False
    to cancel (raises progress.Cancelled). Each object gets its covariance (core.uncertainty)
    under the noise model `uncertainty` (defaults: 1°, 1 m, 20 %).
    """
    options = options or MRFOptions()
    options.validate()
    if cluster_distance <= 0:
        raise ValueError("the cluster distance must be positive")
    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    if lon.size == 0:
        raise ValueError("there are no detections")
    frame = LocalFrame.around(lon, lat)
    camera = camera_index(camera_key)
    rays = rays_from_detections(frame, lon, lat, bearing_deg, depth_m, camera)
    report(progress, 0.0)  # a cancel check after the set-up
    nodes = admissible_intersections(rays, options, _stage(progress, 0.0, _STAGES[0]))
    labels, history = icm(rays, nodes, options, progress=_stage(progress, _STAGES[0], _STAGES[1]))
    sites = ray_sites(nodes, labels, rays.camera)
    objects = cluster_sites(sites, cluster_distance, min_views)
    node_object = node_objects(nodes, labels, sites, objects, len(rays))
    refinement = None
    if prior is not None:
        prior_lon, prior_lat, prior_sigma = prior
        map_prior = MapPrior(*frame.to_local(prior_lon, prior_lat), prior_sigma)
        refinement = refine_objects(map_prior, sites.x, sites.y, objects.site_object,
                                    len(objects), kernel_cutoff)
    result = TriangulationResult(frame, rays, nodes, labels, sites, objects, node_object, history, refinement)
    px, py = result.objects_xy()
    result.uncertainty = object_uncertainty(
        px, py, sites.x, sites.y, rays.dx[sites.ray], rays.dy[sites.ray], result.site_ranges(),
        rays.depth[sites.ray], objects.site_object, objects.n_views, uncertainty)
    if progress is not None:
        progress(1.0)
    return result


def triangulate_by_class(lon, lat, bearing_deg, depth_m, camera_key, classes, priors=None, progress=None,
                         **kwargs):
    """One MRF per class: rays of different classes never intersect. `classes` gives each
    detection's class; `priors` maps a class to its map prior ((lon, lat, sigma) or None).
    Returns [(class, detection indices, TriangulationResult)] in sorted class order."""
    classes = np.asarray([str(c) for c in classes], dtype=object)
    names = sorted(set(classes.tolist()))
    counts = [int((classes == c).sum()) for c in names]
    total, done, out = max(sum(counts), 1), 0, []
    for name, count in zip(names, counts):
        idx = np.flatnonzero(classes == name)
        step = None if progress is None else \
            (lambda f, lo=done / total, span=count / total: progress(lo + span * f))
        prior = (priors or {}).get(name)
        out.append((name, idx, triangulate(np.asarray(lon)[idx], np.asarray(lat)[idx], np.asarray(bearing_deg)[idx],
                                            np.asarray(depth_m)[idx], np.asarray(camera_key)[idx],
                                            progress=step, prior=prior, **kwargs)))
        done += count
    return out
