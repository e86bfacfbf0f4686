"""Triangulation in square cells of space (issue 16), on Dask or in this process.

A cell's job sees every detection whose camera lies within the margin of the cell and keeps
only what stands in it: its assets (by position), their sites and nodes. multiview's local steps
run in the cells (the greedy pass, the regrouping of rays after each camera adjustment, the final
fit); its global step, the joint adjustment of cameras and assets, runs in the client over the
cells' assets put together, numbered by position as in the one job, and so do the noise model
and the ellipses' survey-wide model. So the union of what the cells own is the one job's result
to the last bit, when the margin (CELL_MARGIN_REACHES reaches) holds everything a local decision
inside the cell depends on.
"""
from dataclasses import dataclass, fields, replace
from typing import Callable, List, Optional

import numpy as np

from .clustering import Objects
from .geodesy import LocalFrame
from .map_prior import DEFAULT_CUTOFF, MapPrior
from .mrf import admissible_intersections
from .multiview import (Adjusted, Assets, EllipseModel, Formed, MultiviewOptions, NoiseModel, adjust_and_regroup,
                        canonical, ellipse_model, finish, form_assets, noise_from_data, regroup)
from .rays import Rays, camera_index, rays_from_detections
from .tile_runner import TileSession
from .tiles import SpaceCell, space_cells, take_items
from .triangulation import TriangulationResult, multiview_options_for, multiview_triangulation
from .uncertainty import UncertaintyOptions

#: The cells' margin in reaches (maximum distances). What a cell decides locally (the greedy pass,
#: the regrouping, the final fit) depends on rays a few reaches away: a ray pair spans one, and the
#: greedy rounds and the rays' deferred acceptance chain through shared rays. Measured on the 100k
#: city with the joint adjustment in the client: 4 and 6 reaches already give the one job's assets
#: to the last bit; 10 leaves room for longer chains than that city has.
CELL_MARGIN_REACHES = 10
#: MultiviewResult fields that are not per asset.
_NOT_PER_ASSET = {"ray_asset", "camera_offset_x", "camera_offset_y", "candidate_a", "candidate_b"}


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
    new_objects = take_items(objects, keep_obj, n_obj, skip={"site_object"})
    new_objects = replace(new_objects, site_object=_renumber(site_obj[keep_site], keep_obj))
    new_sites = take_items(sites, keep_site, len(sites.x))
    new_nodes = take_items(nodes, keep_node, len(nodes.x))
    refinement = result.refinement
    if refinement is not None:
        refinement = take_items(refinement, keep_obj, n_obj, skip={"site_weight"})
        refinement = replace(refinement, site_weight=refinement.site_weight[keep_site])
    uncertainty = None if result.uncertainty is None else take_items(result.uncertainty, keep_obj, n_obj)
    mv = result.multiview
    if mv is not None:
        mv = take_items(mv, keep_obj, n_obj, skip=_NOT_PER_ASSET)
        mv = replace(mv, ray_asset=_renumber(mv.ray_asset, keep_obj))
    return replace(result, nodes=new_nodes, labels=result.labels[keep_node], sites=new_sites, objects=new_objects,
                   node_object=_renumber(node_obj[keep_node], keep_obj), refinement=refinement,
                   uncertainty=uncertainty, multiview=mv)


def cell_margin(max_distance):
    return CELL_MARGIN_REACHES * max_distance


@dataclass
class _CellState:
    """A cell's state on its worker between rounds: its rays (cameras numbered within the cell)
    and where they are in the survey, and its current assets (over its own rays)."""

    cell: SpaceCell
    rays: Rays
    camera_id: np.ndarray  # the survey's index of each of the cell's cameras
    options: MultiviewOptions
    noise_model: NoiseModel
    formed: Formed = None
    assets: Assets = None


def _cell_start(state: _CellState) -> _CellState:
    """The greedy pass over the cell's rays (multiview.form_assets)."""
    candidates = admissible_intersections(state.rays, state.options.mrf_options())
    formed = form_assets(state.rays, state.options, state.noise_model.noise, candidates)
    return replace(state, formed=formed, assets=formed.assets)


def _cell_owned(state: _CellState):
    """The assets the cell owns (by position): x, y, and the survey's rays with their asset."""
    a = state.assets
    keep = state.cell.owns(a.x, a.y)
    members, asset = a.members()
    take = keep[asset]
    return a.x[keep], a.y[keep], state.cell.members[members[take]], _renumber(asset[take], keep)


def _cell_regroup(state: _CellState, region: Adjusted) -> _CellState:
    """multiview.regroup over the survey's adjusted assets near the cell."""
    return replace(state, assets=regroup(state.rays, region, state.noise_model.noise, state.options))


def _cell_finish(state: _CellState, region: Optional[Adjusted], ellipses: EllipseModel, frame, prior, cutoff,
                 uncertainty):
    """multiview.finish and the triangulation result of the cell, restricted to what it owns."""
    assets = state.assets if region is None else region.assets
    mv_result = finish(state.rays, assets, state.noise_model, state.formed, region, ellipses, prior, cutoff)
    return restrict(multiview_triangulation(frame, state.rays, mv_result, prior, cutoff, uncertainty), state.cell)


def _union(owned, n_rays) -> Assets:
    """The cells' owned assets as one set over the survey's rays, in canonical order."""
    xs, ys, ray_asset, offset = [], [], np.full(n_rays, -1, np.int64), 0
    for x, y, ray_id, asset in owned:
        ray_asset[ray_id] = asset + offset
        xs.append(x)
        ys.append(y)
        offset += len(x)
    return canonical(np.concatenate(xs) if xs else np.empty(0), np.concatenate(ys) if ys else np.empty(0), ray_asset)


def _region(adjusted: Adjusted, state: _CellState, grow) -> Adjusted:
    """What a cell needs of the survey's adjusted assets: those within `grow` of it (every ray of
    such an asset starts within the cell's margin), over the cell's rays, and its cameras'
    offsets. The assets keep their canonical order."""
    a, camera_id = adjusted.assets, state.camera_id
    near = state.cell.near(a.x, a.y, grow)
    local = a.ray_asset[state.cell.members]
    local = np.where((local >= 0) & near[np.maximum(local, 0)], local, -1)
    assets = Assets(a.x[near], a.y[near], _renumber(local, near))
    return Adjusted(assets, adjusted.offset_x[camera_id], adjusted.offset_y[camera_id],
                    adjusted.camera_var[camera_id])


def _restricted_prior(prior: Optional[MapPrior], cell: SpaceCell, grow):
    if prior is None:
        return None
    near = cell.near(prior.x, prior.y, grow)
    return MapPrior(prior.x[near], prior.y[near], prior.sigma[near])


def triangulate_in_cells(lon, lat, bearing_deg, depth_m, camera_key, cell_size, scheduler=None,
                         python=None, n_workers=None, progress: Callable = None, log: Callable = None,
                         frame: Optional[LocalFrame] = None, prior=None, kernel_cutoff=DEFAULT_CUTOFF,
                         uncertainty: UncertaintyOptions = None, drive=None, **kwargs) -> List[tuple]:
    """triangulate(method="multiview") over square cells of `cell_size` metres: [(cell, detection
    indices, the cell's restricted TriangulationResult)] in the cells' order. scheduler None runs
    the cells here one after the other; "" on a Dask LocalCluster; an address on that cluster.

    multiview's local steps (the greedy pass, the regrouping of rays after each adjustment, the
    final fit) run in the cells; its one global step, the joint adjustment of cameras and assets,
    runs here over the cells' assets put together in canonical order, so the cells hand it the
    one job's problem, and the union of what the cells own is the one job's result."""
    lon, lat = np.asarray(lon, float), np.asarray(lat, float)
    if lon.size == 0:
        raise ValueError("there are no detections")
    if kwargs.get("method", "paper") != "multiview":
        raise ValueError("Tiles need the multiview method: the paper's MRF couples its ICM decisions along "
                         "chains of shared rays of any length, so its cells would not add up to one job.")
    frame = frame or LocalFrame.around(lon, lat)
    uncertainty = uncertainty or UncertaintyOptions()
    uncertainty.validate()
    options = kwargs.get("multiview_options") or multiview_options_for(
        kwargs.get("options"), uncertainty, kwargs.get("cluster_distance", 1.0), kwargs.get("min_views", 2))
    options.validate()
    rays = rays_from_detections(frame, lon, lat, bearing_deg, depth_m, camera_index(camera_key), drive=drive)
    map_prior = None if prior is None else MapPrior(*frame.to_local(prior[0], prior[1]), prior[2])

    def stage(lo, span):
        return None if progress is None else (lambda f: progress(lo + span * f))

    # one noise model for all cells, from the whole survey (a sample of it when large), as one job has
    noise_model = noise_from_data(rays, options, progress=stage(0.0, 0.1))
    if log:
        for line in noise_model.log:
            log(f"Noise of the survey: {line}")
    margin = cell_margin(options.max_distance)
    grow = margin - options.max_distance  # an asset this near has every ray in the cell
    # a ray starts at its detection's camera: the cells take the detections by their cameras
    cells = space_cells(rays.x, rays.y, cell_size, margin)
    if log:
        sizes = [len(c.members) for c in cells]
        log(f"{len(cells)} cell(s) of {cell_size:g} m with a {margin:g} m margin, "
            f"{min(sizes)}–{max(sizes)} detections each ({sum(sizes) / len(lon):.2f}× the detections)")
    states = [_CellState(cell, *rays.take(cell.members), options, noise_model) for cell in cells]
    steps = 1 + options.reassign_rounds if options.adjust_cameras else 0
    span = 0.9 / (1.0 + 0.4 * steps)  # the greedy pass costs about as much as the rest together
    loop = (0.1 + span, 0.4 * span * steps)  # where the adjustments and regroupings report
    with TileSession(scheduler, n_workers, python, log) as session:
        handles = session.submit(_cell_start, [(st,) for st in states])
        owned = session.gather(session.submit(_cell_owned, [(h,) for h in handles]), stage(0.1, span))

        reached = [loop[0]]

        def in_loop(lo, width):  # adjust_and_regroup's stages (0.9–1.0 of its range) onto the loop's
            start, extent = loop[0] + loop[1] * (lo - 0.9) / 0.1, loop[1] * width / 0.1

            def told(f):
                reached[0] = start + extent * f
                return None if progress is None else progress(reached[0])
            return told

        def regroup_in_cells(adjusted):
            nonlocal handles
            handles = session.submit(_cell_regroup, [(h, _region(adjusted, st, grow))
                                                     for h, st in zip(handles, states)])
            # a cancel point at the progress reached: the rounds are short
            owned = session.gather(session.submit(_cell_owned, [(h,) for h in handles]),
                                   None if progress is None else (lambda f: progress(reached[0])))
            return _union(owned, len(rays))

        assets, adjusted = adjust_and_regroup(rays, _union(owned, len(rays)), noise_model.noise, options, in_loop,
                                              regroup_in_cells)
        done = loop[0] + loop[1]
        # the ellipses' survey-wide model, from the survey's assets as the one job computes it
        ellipses = ellipse_model(rays, assets, adjusted, noise_model, options, stage(done, 0.05))
        done += 0.05
        regions = [None if adjusted is None else _region(adjusted, st, grow) for st in states]
        results = session.gather(session.submit(
            _cell_finish, [(h, region, ellipses, frame, _restricted_prior(map_prior, st.cell, margin), kernel_cutoff,
                            uncertainty) for h, region, st in zip(handles, regions, states)]), stage(done, 1.0 - done))
    return [(cell, cell.members, result) for cell, result in zip(cells, results)]


def merged_objects(parts) -> Objects:
    """The assets of all cells as one Objects (site_object dropped): for counts and comparisons."""
    chosen = [r.objects for _, _, r in parts]
    return Objects(**{f.name: (np.concatenate([getattr(o, f.name) for o in chosen]) if chosen else np.empty(0))
                      for f in fields(Objects) if f.name != "site_object"}, site_object=np.empty(0, np.int64))


def triangulate_by_class_in_cells(lon, lat, bearing_deg, depth_m, camera_key, classes, priors=None, progress=None,
                                  cell_size=1000.0, scheduler="", python=None, n_workers=None, log=None, drive=None,
                                  **kwargs):
    """triangulate_by_class in cells: [(class, detection indices, a cell's restricted result)], the
    cells of each class in order; rays of different classes never meet, as in one job."""
    classes = np.asarray([str(c) for c in classes], dtype=object)
    names = sorted(set(classes.tolist()))
    total, done, out = max(len(classes), 1), 0, []
    for name in names:  # each class in its own frame, as triangulate_by_class
        idx = np.flatnonzero(classes == name)
        step = None if progress is None else \
            (lambda f, lo=done / total, span=len(idx) / total: progress(lo + span * f))
        parts = triangulate_in_cells(
            np.asarray(lon)[idx], np.asarray(lat)[idx], np.asarray(bearing_deg)[idx], np.asarray(depth_m)[idx],
            np.asarray(camera_key)[idx], cell_size, scheduler=scheduler, python=python, n_workers=n_workers,
            progress=step, log=log, prior=(priors or {}).get(name),
            drive=None if drive is None else np.asarray(drive)[idx], **kwargs)
        out += [(name, idx[members], result) for _, members, result in parts]
        done += len(idx)
    return out
