"""The map-prior refinement in square cells of space, on Dask or in this process (issue 16).

An asset's refinement depends on its own sites and the prior nodes near them only, so a cell
takes the assets whose unrefined position it holds, their sites, and the prior nodes within a
margin: the kernel's reach (KERNEL_CUTOFF × the largest σ) beyond the farthest point the fit can
visit. The cells' results put together are the one job's, to the last bit (core.map_prior sums
each point's nodes in their order).
"""
from dataclasses import fields, replace
from typing import Callable, Optional

import numpy as np

from .map_prior import DEFAULT_CUTOFF, Refinement
from .refinement import Sites, refine_by_class
from .tile_runner import TileSession
from .tiles import space_cells, take_items

#: Beyond its sites' extent, how far the fit of an asset may wander while the prior pulls it (m):
#: the prior moves assets by millimetres to decimetres (README), so this is generous.
_WANDER_M = 25.0


def _refine_cell(payload):
    sites, asset_class, priors, mean_x, mean_y, frame, method, noise, cutoff = payload
    return refine_by_class(sites, asset_class, priors, mean_x, mean_y, frame, method, noise, cutoff)


def refine_by_class_in_cells(sites: Sites, asset_class, priors, mean_x, mean_y, frame, method="paper", noise=None,
                             cutoff=DEFAULT_CUTOFF, cell_size=1000.0, scheduler: Optional[str] = "", python=None,
                             n_workers=None, progress: Callable = None, log: Callable = None):
    """refine_by_class over cells of `cell_size` metres (same arguments and result)."""
    n = len(mean_x)
    asset_class = list(asset_class)
    cells = space_cells(mean_x, mean_y, cell_size, 0.0)
    reach = max((float(np.max(p[2])) for p in priors.values() if len(p[2])), default=0.0) * cutoff
    spread = np.hypot(sites.x - mean_x[sites.asset], sites.y - mean_y[sites.asset])
    node_xy = {name: np.column_stack(frame.to_local(p[0], p[1])) for name, p in priors.items()}
    payloads, owned = [], []
    for cell in cells:
        mine = cell.owns(mean_x, mean_y)
        index = np.flatnonzero(mine)
        if not len(index):
            continue
        local = np.full(n, -1, np.int64)
        local[index] = np.arange(len(index))
        keep = mine[sites.asset]
        grow = reach + float(spread[keep].max(initial=0.0)) + _WANDER_M
        cell_priors = {}
        for name, (lon, lat, sigma) in priors.items():
            x, y = node_xy[name][:, 0], node_xy[name][:, 1]
            near = cell.near(x, y, grow)
            sigma = np.broadcast_to(np.asarray(sigma, float), x.shape)
            cell_priors[name] = (np.asarray(lon)[near], np.asarray(lat)[near], sigma[near])
        # a class without a node near the cell still needs an entry (refine_by_class refines classes it has)
        cell_sites = replace(take_items(sites, keep, len(sites.x)), asset=local[sites.asset[keep]])
        payloads.append((cell_sites, [asset_class[i] for i in index],
                         cell_priors, mean_x[index], mean_y[index], frame, method, noise, cutoff))
        owned.append((index, keep))
    if log:
        log(f"{len(payloads)} cell(s) of {cell_size:g} m refine {n} asset(s)")
    with TileSession(scheduler, n_workers, python, log) as session:
        results = session.gather(session.submit(_refine_cell, [(p,) for p in payloads]), progress)
    out = Refinement(x=np.array(mean_x, float), y=np.array(mean_y, float), unweighted_x=np.array(mean_x, float),
                     unweighted_y=np.array(mean_y, float), weight_sum=np.zeros(n), zero_weight=np.zeros(n, bool),
                     shift_m=np.zeros(n), site_weight=np.full(len(sites.x), np.nan))
    residual = np.full(n, np.nan) if method == "multiview" else None
    for (index, keep), (refinement, cell_residual) in zip(owned, results):
        for f in fields(Refinement):
            if f.name != "site_weight":
                getattr(out, f.name)[index] = getattr(refinement, f.name)
        out.site_weight[keep] = refinement.site_weight
        if residual is not None:
            residual[index] = cell_residual
    return out, residual
