"""Triangulation in square cells of space (issue 16), on Dask or in this process.

A cell's job sees every detection whose camera lies within the margin of the cell and keeps
only what stands in the cell: its assets (by position), their sites and nodes, and the nodes
and sites of no asset that lie in it. With a margin wide enough that nothing outside it can
change a decision inside the cell, the union over the cells is the one-job result: the rays'
reach (the maximum distance) bounds one ray pair, and the joint camera adjustment couples an
asset to the other assets of its cameras, one reach further per iteration, so the margin is
CELL_MARGIN_REACHES reaches. All cells share one local frame and one noise model: the noise is
estimated once from the whole survey (multiview's first pass), not per cell.
"""
from dataclasses import fields, replace
from typing import Callable, List, Optional

import numpy as np

from .clustering import Objects, Sites
from .geodesy import LocalFrame
from .mrf import Nodes
from .multiview import noise_from_data
from .progress import report
from .rays import camera_index, rays_from_detections
from .tiles import SpaceCell, space_cells
from .triangulation import TriangulationResult, multiview_options_for, triangulate

#: The cells' margin in reaches (maximum distances): a ray pair spans one, the camera adjustment's
#: four iterations one more each way and back. Measured: at 6 reaches the 100k city's assets agree
#: with the one job within 0.02 mm, at 10 exactly.
CELL_MARGIN_REACHES = 10
#: MultiviewResult fields that are not per asset.
_NOT_PER_ASSET = {"ray_asset", "camera_offset_x", "camera_offset_y", "candidate_a", "candidate_b"}


def _take(dataclass_value, keep, n, skip=()):
    """A copy with every array field of length n (per item) restricted to `keep`."""
    changes = {}
    for f in fields(dataclass_value):
        value = getattr(dataclass_value, f.name)
        if f.name not in skip and isinstance(value, np.ndarray) and value.ndim and value.shape[0] == n:
            changes[f.name] = value[keep]
    return replace(dataclass_value, **changes)


def _renumber(index, keep):
    """Old → new index of the kept items (−1 for the others) applied to `index` (−1 stays −1)."""
    new = np.full(len(keep) + 1, -1, np.int64)
    new[:-1][keep] = np.arange(int(keep.sum()))
    return new[np.where(index >= 0, index, len(keep))]


def restrict(result: TriangulationResult, cell: SpaceCell) -> TriangulationResult:
    """What of a cell's result the cell owns: its assets (by their unrefined position), their
    sites and nodes, and the sites and nodes of no asset that stand in the cell."""
    objects, sites, nodes = result.objects, result.sites, result.nodes
    n_obj = len(objects)
    keep_obj = cell.owns(objects.x, objects.y)
    site_obj = objects.site_object
    keep_site = np.where(site_obj >= 0, keep_obj[np.maximum(site_obj, 0)] if n_obj else False,
                         cell.owns(sites.x, sites.y))
    node_obj = result.node_object
    keep_node = np.where(node_obj >= 0, keep_obj[np.maximum(node_obj, 0)] if n_obj else False,
                         cell.owns(nodes.x, nodes.y))
    new_objects = _take(objects, keep_obj, n_obj, skip={"site_object"})
    new_objects = replace(new_objects, site_object=_renumber(site_obj[keep_site], keep_obj))
    new_sites = Sites(**{f.name: (getattr(sites, f.name)[keep_site] if getattr(sites, f.name) is not None else None)
                         for f in fields(sites)})
    new_nodes = Nodes(**{f.name: getattr(nodes, f.name)[keep_node] for f in fields(nodes)})
    refinement = result.refinement
    if refinement is not None:
        refinement = _take(refinement, keep_obj, n_obj, skip={"site_weight"})
        refinement = replace(refinement, site_weight=refinement.site_weight[keep_site])
    uncertainty = None if result.uncertainty is None else _take(result.uncertainty, keep_obj, n_obj)
    mv = result.multiview
    if mv is not None:
        mv = _take(mv, keep_obj, n_obj, skip=_NOT_PER_ASSET)
        mv = replace(mv, ray_asset=_renumber(mv.ray_asset, keep_obj))
    return replace(result, nodes=new_nodes, labels=result.labels[keep_node], sites=new_sites, objects=new_objects,
                   node_object=_renumber(node_obj[keep_node], keep_obj), refinement=refinement,
                   uncertainty=uncertainty, multiview=mv)


def cell_margin(max_distance):
    return CELL_MARGIN_REACHES * max_distance


def triangulate_cell(payload):
    """One cell's job (on a Dask worker or here): triangulate its detections, keep what it owns."""
    cell, arrays, kwargs = payload
    result = triangulate(*arrays, **kwargs)
    return restrict(result, cell)


def triangulate_in_cells(lon, lat, bearing_deg, depth_m, camera_key, cell_size, scheduler=None,
                         python=None, n_workers=None, progress: Callable = None, log: Callable = None,
                         frame: Optional[LocalFrame] = None, **kwargs) -> List[tuple]:
    """triangulate() over square cells of `cell_size` metres: [(cell, detection indices, the
    cell's restricted TriangulationResult)] in the cells' order. scheduler None runs the cells
    here one after the other; "" on a Dask LocalCluster; an address on that cluster."""
    lon, lat = np.asarray(lon, float), np.asarray(lat, float)
    if lon.size == 0:
        raise ValueError("there are no detections")
    if kwargs.get("method", "paper") != "multiview":
        raise ValueError("Tiles need the multiview method: the paper's MRF couples its ICM decisions along "
                         "chains of shared rays of any length, so its cells would not add up to one job.")
    frame = frame or LocalFrame.around(lon, lat)
    camera_key = np.asarray(camera_key)
    bearing_deg, depth_m = np.asarray(bearing_deg, float), np.asarray(depth_m, float)
    # one noise model for all cells, from the whole survey (a sample of it when large), as one job has
    options = kwargs.get("multiview_options") or multiview_options_for(
        kwargs.get("options"), kwargs.get("uncertainty"), kwargs.get("cluster_distance", 1.0),
        kwargs.get("min_views", 2))
    rays = rays_from_detections(frame, lon, lat, bearing_deg, depth_m, camera_index(camera_key))
    noise_model = noise_from_data(rays, options)
    if log:
        for line in noise_model.log:
            log(f"Noise of the survey: {line}")
    # a ray starts at its detection's camera: the cells take the detections by their cameras
    cells = space_cells(rays.x, rays.y, cell_size, cell_margin(options.max_distance))
    payloads = [(cell, (lon[cell.members], lat[cell.members], bearing_deg[cell.members], depth_m[cell.members],
                        camera_key[cell.members]), dict(kwargs, frame=frame, noise_model=noise_model))
                for cell in cells]
    if log:
        sizes = [len(c.members) for c in cells]
        log(f"{len(cells)} cell(s) of {cell_size:g} m with a {cell_margin(options.max_distance):g} m margin, "
            f"{min(sizes)}–{max(sizes)} detections each ({sum(sizes) / len(lon):.2f}× the detections)")
    if scheduler is None:
        out = []
        for k, payload in enumerate(payloads):
            out.append(triangulate_cell(payload))
            report(progress, (k + 1) / len(payloads))
        results = out
    else:
        from .tile_runner import run_tiles

        run = run_tiles(triangulate_cell, payloads, scheduler=scheduler, n_workers=n_workers, python=python,
                        progress=progress, log=log)
        if run.failures:
            raise ValueError("triangulation failed in {} cell(s): {}".format(
                len(run.failures), "; ".join(f.error for f in run.failures[:3])))
        results = run.results
    return [(cell, cell.members, result) for cell, result in zip(cells, results)]


def merged_objects(parts) -> Objects:
    """The assets of all cells as one Objects (site_object dropped): for counts and comparisons."""
    chosen = [r.objects for _, _, r in parts]
    return Objects(**{f.name: (np.concatenate([getattr(o, f.name) for o in chosen]) if chosen else np.empty(0))
                      for f in fields(Objects) if f.name != "site_object"}, site_object=np.empty(0, np.int64))


def triangulate_by_class_in_cells(lon, lat, bearing_deg, depth_m, camera_key, classes, priors=None, progress=None,
                                  cell_size=1000.0, scheduler="", python=None, n_workers=None, log=None, **kwargs):
    """triangulate_by_class in cells: [(class, detection indices, a cell's restricted result)], the
    cells of each class in order; rays of different classes never meet, as in one job."""
    classes = np.asarray([str(c) for c in classes], dtype=object)
    names = sorted(set(classes.tolist()))
    total, done, out = max(len(classes), 1), 0, []
    frame = LocalFrame.around(np.asarray(lon, float), np.asarray(lat, float))
    for name in names:
        idx = np.flatnonzero(classes == name)
        step = None if progress is None else \
            (lambda f, lo=done / total, span=len(idx) / total: progress(lo + span * f))
        parts = triangulate_in_cells(
            np.asarray(lon)[idx], np.asarray(lat)[idx], np.asarray(bearing_deg)[idx], np.asarray(depth_m)[idx],
            np.asarray(camera_key)[idx], cell_size, scheduler=scheduler, python=python, n_workers=n_workers,
            progress=step, log=log, frame=frame, prior=(priors or {}).get(name), **kwargs)
        out += [(name, idx[members], result) for _, members, result in parts]
        done += len(idx)
    return out
