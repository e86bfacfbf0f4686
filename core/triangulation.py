"""Detections → objects: rays, MRF nodes, ICM, sites and clusters in one call.

The Processing algorithm and the benchmark both run this, so what is measured is what
users run.
"""
from dataclasses import dataclass, field
from typing import Callable, List, Optional

import numpy as np

from .clustering import Objects, Sites, cluster_sites, node_objects, ray_sites
from .geodesy import LocalFrame
from .map_prior import DEFAULT_CUTOFF, MapPrior, Refinement, refine_objects, weight
from .mrf import MRFOptions, Nodes, admissible_intersections, icm, intersect
from .multiview import MultiviewOptions, MultiviewResult, NoiseModel, multiview
from .rays import Rays, camera_index, rays_from_detections
from .uncertainty import Uncertainty, UncertaintyOptions, object_uncertainty, summarise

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
    method: str = "paper"
    multiview: Optional[MultiviewResult] = None  # the track formation's own result (method multiview)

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


METHODS = ("multiview", "paper")


def triangulate(lon, lat, bearing_deg, depth_m, camera_key, options: MRFOptions = None,
                cluster_distance=1.0, min_views=2, progress: Callable = None,
                prior=None, kernel_cutoff=DEFAULT_CUTOFF,
                uncertainty: UncertaintyOptions = None, method="paper",
                multiview_options: MultiviewOptions = None, frame: LocalFrame = None,
                noise_model: NoiseModel = None, drive=None) -> TriangulationResult:
    """Geotag objects from detections given as camera lon/lat, bearing and depth in metres.

    `camera_key` identifies the camera of each detection (ids, or an (n, 2) array of
    coordinates). `prior`, optional, is (lon, lat, sigma_m) of map-prior nodes: objects are
    then placed at the W-weighted mean of their sites. `progress(fraction)` may return False
    to cancel (raises progress.Cancelled). Each object gets its covariance (core.uncertainty)
    under the noise model `uncertainty` (defaults: 1°, 1 m, 20 %).

    `method` "paper" is the Krylov MRF as above; "multiview" forms the objects by greedy
    multi-view track formation over the rays (core.multiview), with the map prior inside the
    least-squares fit and the noise estimated from the data; its noise model is `uncertainty`,
    its geometry limits those of `options`, `cluster_distance` merges tracks (two heads on one
    pole) and `multiview_options` overrides the rest.

    `frame`: the local metric frame to compute in (default: one around the detections) and
    `noise_model`: the multiview first pass's noise (default: estimated here); the cells of one
    survey share both (core.triangulation_tiles). `drive` (optional, multiview): any key of each
    detection's drive (capture sequence); GPS errors are then taken to correlate within a drive
    only, which the ellipses use (core.multiview.common_share).
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}: one of {', '.join(METHODS)}")
    if method == "multiview":
        return _triangulate_multiview(lon, lat, bearing_deg, depth_m, camera_key, options, cluster_distance,
                                      min_views, progress, prior, kernel_cutoff, uncertainty, multiview_options,
                                      frame, noise_model, drive)
    options = options or MRFOptions()
    options.validate()
    if cluster_distance <= 0:
        raise ValueError("the cluster distance must be positive")
    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    if lon.size == 0:
        raise ValueError("there are no detections")
    frame = frame or LocalFrame.around(lon, lat)
    camera = camera_index(camera_key)
    rays = rays_from_detections(frame, lon, lat, bearing_deg, depth_m, camera, progress)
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


def multiview_options_for(options: MRFOptions = None, uncertainty: UncertaintyOptions = None, cluster_distance=1.0,
                          min_views=2) -> MultiviewOptions:
    """The multiview method's options from triangulate's: the MRF's geometry limits, the noise
    model, the merge distance."""
    mrf = options or MRFOptions()
    uncertainty = uncertainty or UncertaintyOptions()
    mv = MultiviewOptions(
        max_distance=mrf.max_distance, min_camera_separation=mrf.min_camera_separation,
        max_camera_separation=mrf.max_camera_separation, bearing_sd_deg=uncertainty.bearing_sd_deg,
        camera_sd_m=uncertainty.camera_sd_m, depth_sd_fraction=uncertainty.depth_sd_fraction,
        merge_distance=cluster_distance, min_views=min_views)
    mv.validate()
    return mv


def _triangulate_multiview(lon, lat, bearing_deg, depth_m, camera_key, options, cluster_distance, min_views,
                           progress, prior, kernel_cutoff, uncertainty, multiview_options, frame=None,
                           noise_model=None, drive=None):
    uncertainty = uncertainty or UncertaintyOptions()
    uncertainty.validate()
    mv = multiview_options or multiview_options_for(options, uncertainty, cluster_distance, min_views)
    mv.validate()
    lon = np.asarray(lon, float)
    lat = np.asarray(lat, float)
    if lon.size == 0:
        raise ValueError("there are no detections")
    frame = frame or LocalFrame.around(lon, lat)
    rays = rays_from_detections(frame, lon, lat, bearing_deg, depth_m, camera_index(camera_key), progress, drive)
    map_prior = None
    if prior is not None:
        map_prior = MapPrior(*frame.to_local(prior[0], prior[1]), prior[2])
    mv_result = multiview(rays, mv, map_prior, kernel_cutoff, _stage(progress, 0.0, 0.95), noise_model)
    result = multiview_triangulation(frame, rays, mv_result, map_prior, kernel_cutoff, uncertainty)
    if progress is not None:
        progress(1.0)
    return result


def multiview_triangulation(frame, rays, mv_result, map_prior, kernel_cutoff, uncertainty: UncertaintyOptions):
    """A multiview result as triangulate's result: a site per member ray (its asset's foot on
    it), one node per asset (_asset_nodes), the prior's refinement, the uncertainty."""
    n = len(mv_result)
    member = np.flatnonzero(mv_result.ray_asset >= 0)
    asset = mv_result.ray_asset[member]
    # a site per member ray: the foot of its asset on the ray
    t = ((mv_result.x[asset] - rays.x[member]) * rays.dx[member]
         + (mv_result.y[asset] - rays.y[member]) * rays.dy[member])
    sx, sy = rays.point_at(member, t)
    nodes = _asset_nodes(rays, mv_result)
    per_ray = np.bincount(np.concatenate([nodes.ray_a, nodes.ray_b]), minlength=len(rays))
    sites = Sites(ray=member, x=sx, y=sy, camera=rays.camera[member], n_nodes=per_ray[member])
    spread = np.sqrt(np.bincount(asset, weights=(sx - mv_result.x[asset]) ** 2 + (sy - mv_result.y[asset]) ** 2,
                                 minlength=n) / np.maximum(mv_result.n_rays, 1))
    objects = Objects(x=mv_result.x, y=mv_result.y, n_views=mv_result.n_views, n_sites=mv_result.n_rays,
                      spread_m=spread, site_object=asset)
    refinement = None
    if map_prior is not None:
        w = weight(map_prior, sx, sy, kernel_cutoff)
        refinement = Refinement(x=mv_result.x, y=mv_result.y, unweighted_x=mv_result.unrefined_x,
                                unweighted_y=mv_result.unrefined_y,
                                weight_sum=np.bincount(asset, weights=w, minlength=n),
                                zero_weight=np.zeros(n, bool), shift_m=mv_result.prior_shift_m, site_weight=w)
    ray_asset = mv_result.ray_asset
    node_object = ray_asset[nodes.ray_a]
    result = TriangulationResult(frame, rays, nodes, np.ones(len(nodes), np.uint8), sites, objects, node_object,
                                 [], refinement, method="multiview", multiview=mv_result)
    result.uncertainty = summarise(mv_result.covariance(uncertainty.scale_by_residuals), objects.n_views)
    return result


def _asset_nodes(rays, mv_result):
    """What NODES holds for the multiview method: one node per asset, the intersection of the
    two of its rays that cross most squarely (its ray nearest to it, and the ray of another
    camera most nearly perpendicular to that one): the asset's best-conditioned pair. Assets
    whose rays are all parallel have none."""
    member = np.flatnonzero(mv_result.ray_asset >= 0)
    asset = mv_result.ray_asset[member]
    n = len(mv_result)
    empty = Nodes(*(np.empty(0, np.int64),) * 2, *(np.empty(0),) * 4)
    if not len(member):
        return empty
    t = ((mv_result.x[asset] - rays.x[member]) * rays.dx[member]
         + (mv_result.y[asset] - rays.y[member]) * rays.dy[member])
    order = np.lexsort((t, asset))
    first = np.ones(len(order), bool)
    first[1:] = asset[order][1:] != asset[order][:-1]
    ref = np.full(n, -1, np.int64)
    ref[asset[order][first]] = member[order][first]
    r0 = ref[asset]
    sin = np.abs(rays.dx[r0] * rays.dy[member] - rays.dy[r0] * rays.dx[member])
    sin = np.where(rays.camera[r0] != rays.camera[member], sin, -1.0)
    order = np.lexsort((-sin, asset))
    first = np.ones(len(order), bool)
    first[1:] = asset[order][1:] != asset[order][:-1]
    pick = order[first]
    ok = sin[pick] > 1e-3
    ra, rb = r0[pick][ok], member[pick][ok]
    swap = ra > rb
    ra, rb = np.where(swap, rb, ra), np.where(swap, ra, rb)
    t_a, t_b = intersect(rays, ra, rb)
    x, y = rays.point_at(ra, t_a)
    return Nodes(ray_a=ra, ray_b=rb, dist_a=t_a, dist_b=t_b, x=x, y=y)


def triangulate_by_class(lon, lat, bearing_deg, depth_m, camera_key, classes, priors=None, progress=None,
                         drive=None, **kwargs):
    """One MRF per class: rays of different classes never intersect. `classes` gives each
    detection's class; `priors` maps a class to its map prior ((lon, lat, sigma) or None);
    `drive` (optional) each detection's drive (triangulate).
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
                                            progress=step, prior=prior,
                                            drive=None if drive is None else np.asarray(drive)[idx], **kwargs)))
        done += count
    return out
