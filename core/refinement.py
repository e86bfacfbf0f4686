"""The map-prior refinement of assets (method step 4), one class at a time: each class's assets
moved by the prior nodes that act on it (core.map_prior.class_priors), either to the W-weighted
mean of their sites (the paper) or by as much as the prior moves their least-squares position
on their rays under the rays' noise (multiview). Mirrors core.triangulation.triangulate_by_class.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .map_prior import DEFAULT_CUTOFF, MapPrior, Refinement, refine_objects, weight
from .multiview import Noise, place, point_of_feet
from .rays import Rays


@dataclass
class Sites:
    """The sites of the assets in a local frame: where each site is, the asset (0…n−1) it belongs
    to, the camera it was seen from and, with rays, the direction and range of its ray."""

    x: np.ndarray
    y: np.ndarray
    asset: np.ndarray
    camera: np.ndarray  # camera keys (str)
    dx: Optional[np.ndarray] = None  # unit direction of the ray towards the site
    dy: Optional[np.ndarray] = None
    range_m: Optional[np.ndarray] = None  # camera → site along the ray
    depth: Optional[np.ndarray] = None

    def rays(self):
        """The ray of each site: its camera range_m back along its direction, its depth (NaN
        where none is known)."""
        depth = np.full(len(self.x), np.nan) if self.depth is None else self.depth
        depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
        _, cam = np.unique(self.camera.astype(str), return_inverse=True)
        return Rays(x=self.x - self.range_m * self.dx, y=self.y - self.range_m * self.dy, dx=self.dx, dy=self.dy,
                    depth=depth, camera=cam.astype(np.int64))


def refine_by_class(sites: Sites, asset_class, priors, mean_x, mean_y, frame, method="paper", noise=None,
                    cutoff=DEFAULT_CUTOFF):
    """(Refinement, residual) of the assets whose sites are `sites`: asset_class the class of
    each asset, priors {class: (lon, lat, sigma) of its prior nodes} (every class present must
    have some), mean_x/mean_y the assets' unweighted positions, frame the core LocalFrame of x/y.
    method "multiview" needs the sites' rays and noise (a core.uncertainty.UncertaintyOptions);
    its residual is the rays' normalised residual per asset (None for "paper")."""
    n = len(mean_x)
    asset_class = list(asset_class)
    rx, ry = mean_x.copy(), mean_y.copy()
    ux, uy = mean_x.copy(), mean_y.copy()
    shift, wsum, zero = np.zeros(n), np.zeros(n), np.zeros(n, bool)
    residual = np.full(n, np.nan)
    rays = sites.rays() if method == "multiview" else None
    obj = sites.asset
    for name, node_set in priors.items():
        members = np.flatnonzero(np.array([c == name for c in asset_class], bool))
        if not len(members):
            continue
        local = np.full(n, -1)
        local[members] = np.arange(len(members))
        in_class = local[obj] >= 0
        map_prior = MapPrior(*frame.to_local(node_set[0], node_set[1]), node_set[2])
        if method == "multiview":
            ray = np.flatnonzero(in_class)
            fx, fy, px, py, residual[members] = place(
                rays, local[obj][in_class], ray, mean_x[members], mean_y[members],
                Noise(np.radians(noise.bearing_sd_deg), noise.camera_sd_m, max(noise.depth_sd_fraction, 1e-3)),
                len(members), map_prior, cutoff)
            # the asset as triangulate placed it (its sites are its feet on its rays), moved by the prior
            # as much as the prior moves the least-squares position under this noise model
            ax, ay = point_of_feet(sites.x[in_class], sites.y[in_class], rays.dx[ray], rays.dy[ray],
                                   local[obj][in_class], len(members))
            ux[members], uy[members] = ax, ay
            rx[members], ry[members] = ax + (px - fx), ay + (py - fy)
            shift[members] = np.hypot(px - fx, py - fy)
            wsum[members] = np.bincount(local[obj][in_class],
                                        weights=weight(map_prior, sites.x[in_class], sites.y[in_class], cutoff),
                                        minlength=len(members))
            continue
        ref = refine_objects(map_prior, sites.x[in_class], sites.y[in_class], local[obj][in_class], len(members),
                             cutoff)
        rx[members], ry[members] = ref.x, ref.y
        shift[members], wsum[members], zero[members] = ref.shift_m, ref.weight_sum, ref.zero_weight
    refinement = Refinement(x=rx, y=ry, unweighted_x=ux, unweighted_y=uy, weight_sum=wsum, zero_weight=zero,
                            shift_m=shift, site_weight=np.full(len(sites.x), np.nan))
    return refinement, residual if method == "multiview" else None
