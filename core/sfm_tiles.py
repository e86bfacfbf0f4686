"""Camera correction in tiles along the trajectories (issue 16): one SfM job per tile, each in a
workspace of its own named by its cameras, so a rerun redoes only the tiles whose inputs changed
(the Pipeline's manifest decides what is reused inside a tile).

A camera in several tiles takes its pose from the tile where it lies most central (its home
tile; the next most central registered tile when home failed). How far the tiles' poses of one
camera lie apart, `tile_disagreement_m`, is a measure of the correction's own uncertainty there.
"""
import hashlib
import math
import os
from dataclasses import asdict, dataclass, replace
from typing import Dict, List, Optional

import numpy as np

from .sfm_job import CameraResult, SfmJob
from .tiles import TrajectoryTiles, trajectory_tiles

#: Fewest cameras an SfM tile may have; smaller tiles join their nearest neighbour's cameras.
MIN_TILE_CAMERAS = 3


@dataclass
class TiledCorrection:
    results: Dict[str, CameraResult]        # pano_id → the pose taken (from its home tile)
    disagreement_m: Dict[str, float]        # pano_id → largest distance between tiles' poses (cameras in ≥ 2)
    tile_of: Dict[str, int]                 # pano_id → the tile its pose came from (-1: none registered it)
    failures: List[str]                     # one line per tile that failed


def tile_workspace(root, pano_ids):
    """A tile's workspace, named by its cameras: the same cameras find the same folder."""
    digest = hashlib.sha1("\n".join(sorted(pano_ids)).encode()).hexdigest()[:12]
    return os.path.join(root, "tiles", f"tile-{digest}")


def tile_jobs(job: SfmJob, length, overlap, threads_per_tile=None):
    """(TrajectoryTiles, [SfmJob per tile]). Tiles smaller than MIN_TILE_CAMERAS take the
    cameras nearest to them so that each can be reconstructed."""
    cams = job.cameras
    x = np.array([c.x for c in cams], float)
    y = np.array([c.y for c in cams], float)
    tiles = trajectory_tiles(x, y, length, overlap)
    members = []
    for m in tiles.members:
        if len(m) < MIN_TILE_CAMERAS and len(cams) >= MIN_TILE_CAMERAS:
            seed = tiles.seeds[len(members)]
            near = np.argsort(np.hypot(x - x[seed], y - y[seed]), kind="stable")[:MIN_TILE_CAMERAS]
            m = np.union1d(m, near)
        members.append(np.asarray(m, np.int64))
    tiles = TrajectoryTiles(members, tiles.home, tiles.seeds)
    options = job.options if threads_per_tile is None else replace(job.options, num_threads=threads_per_tile)
    jobs = [SfmJob(workspace=tile_workspace(job.workspace, [cams[i].pano_id for i in m]),
                   cameras=[cams[i] for i in m], options=options) for m in members]
    return tiles, jobs


def run_tile(job_json):
    """One tile's SfM, on a Dask worker (no QGIS there): the CameraResults as dicts."""
    from ..dependencies import add_vendor_paths

    add_vendor_paths()
    from .sfm import Pipeline

    return [asdict(r) for r in Pipeline(SfmJob.from_json(job_json)).run()]


def combine(job: SfmJob, tiles: TrajectoryTiles, tile_results: List[Optional[list]],
            failures=()) -> TiledCorrection:
    """One pose per camera from the tiles' results (dicts or CameraResults; None: the tile failed)."""
    cams = job.cameras
    x = np.array([c.x for c in cams], float)
    y = np.array([c.y for c in cams], float)
    poses: List[Dict[int, CameraResult]] = [dict() for _ in cams]
    index = {c.pano_id: i for i, c in enumerate(cams)}
    for t, results in enumerate(tile_results):
        for r in results or ():
            r = r if isinstance(r, CameraResult) else CameraResult(**r)
            if r.registered:
                poses[index[r.pano_id]][t] = r
    out, disagreement, tile_of = {}, {}, {}
    for i, c in enumerate(cams):
        registered = poses[i]
        if not registered:
            out[c.pano_id] = CameraResult(c.pano_id, False, c.x, c.y, c.z, c.heading)
            tile_of[c.pano_id] = -1
            continue
        home = int(tiles.home[i])
        if home in registered:
            best = home
        else:  # the registered tile whose seed is nearest: where the camera is most central
            best = min(registered, key=lambda t: (math.hypot(x[i] - x[tiles.seeds[t]], y[i] - y[tiles.seeds[t]]), t))
        out[c.pano_id] = registered[best]
        tile_of[c.pano_id] = best
        if len(registered) > 1:
            p = np.array([[r.x, r.y] for r in registered.values()])
            disagreement[c.pano_id] = float(np.max(np.hypot(p[:, None, 0] - p[None, :, 0],
                                                            p[:, None, 1] - p[None, :, 1])))
    return TiledCorrection(out, disagreement, tile_of, list(failures))


def correct_in_tiles(job: SfmJob, length, overlap, scheduler="", python=None, progress=None, log=None,
                     n_workers=None) -> TiledCorrection:
    """The SfM of `job` as tiles on Dask (core.tile_runner): a LocalCluster of this machine's
    cores when `scheduler` is empty, else the cluster at that address. Raises ValueError when no
    tile could be reconstructed; tiles that failed are in the result's `failures`."""
    from .tile_runner import local_workers, run_tiles

    workers = n_workers if scheduler else local_workers(n_workers)
    # pycolmap's threads per tile: the local cores shared by the local workers
    threads = max(1, (os.cpu_count() or 1) // workers) if workers else job.options.num_threads
    tiles, jobs = tile_jobs(job, length, overlap, threads_per_tile=threads)
    if log:
        sizes = [len(j.cameras) for j in jobs]
        log(f"{len(jobs)} SfM tile(s) of {min(sizes)}–{max(sizes)} cameras along the trajectories "
            f"({length:g} m, {overlap:g} m shared)")
    run = run_tiles(run_tile, [j.to_json() for j in jobs], scheduler=scheduler, n_workers=workers, python=python,
                    progress=progress, log=log)
    failures = [f"tile {f.index + 1} ({len(jobs[f.index].cameras)} cameras): {f.error}" for f in run.failures]
    if len(run.failures) == len(jobs):
        raise ValueError("Structure from Motion failed in every tile: " + "; ".join(failures))
    return combine(job, tiles, run.results, failures)
