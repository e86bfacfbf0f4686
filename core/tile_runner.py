"""Run independent tiles on Dask distributed: a LocalCluster on this machine's cores, or the
cluster whose scheduler address the user gives (issue 16).

Tiles run core/ code only (never QGIS). A tile whose worker dies is rescheduled by Dask on
another worker (the scheduler's allowed-failures); a tile that raises is reported and the others
are kept; a cancel (progress returning False) cancels the pending tiles and raises Cancelled.
"""
import multiprocessing
import os
import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Callable, List, Optional, Sequence

from .progress import report

#: Seconds between two looks at the tiles' state (progress and cancel).
_POLL_S = 0.2


@dataclass
class TileFailure:
    index: int   # position of the tile in the payloads
    error: str   # what went wrong, one line for the log


@dataclass
class TileRun:
    results: List[Any]                      # per tile, None where it failed
    failures: List[TileFailure] = field(default_factory=list)
    workers: int = 0                        # workers the cluster had when the run started


def local_workers(n_workers=None):
    """Workers of a LocalCluster: those asked for, else one per core (at most 8)."""
    return n_workers or max(1, min(os.cpu_count() or 1, 8))


def _local_cluster(n_workers, python):
    import distributed
    if python:
        # Dask starts local workers with multiprocessing's spawn: inside QGIS (qgis_process, the
        # desktop) sys.executable is not always QGIS's interpreter, so name it
        multiprocessing.get_context("spawn").set_executable(python)
    return distributed.LocalCluster(n_workers=local_workers(n_workers), threads_per_worker=1, processes=True,
                                    dashboard_address=None, silence_logs=40)


def run_tiles(function: Callable, payloads: Sequence, scheduler: str = "", n_workers: Optional[int] = None,
              python: Optional[str] = None, progress: Callable = None, log: Callable = None,
              connect_timeout: float = 30.0) -> TileRun:
    """function(payload) for every payload, as Dask tasks; results in the payloads' order.

    scheduler: "" for a LocalCluster of n_workers processes (default: the cores), else the
    address of a running scheduler (tcp://host:8786). python: the interpreter local workers run
    on. progress(fraction) is told the share of tiles finished; returning False cancels.
    connect_timeout: seconds to wait for the scheduler to answer."""
    try:
        import distributed
    except ImportError as exc:
        raise ValueError(f"Running tiles needs the Python package 'distributed' (Dask): {exc}") from exc
    payloads = list(payloads)
    cluster = None
    try:
        if scheduler:
            try:
                client = distributed.Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"No Dask scheduler answers at {scheduler}: {exc}") from exc
        else:
            cluster = _local_cluster(n_workers, python)
            client = distributed.Client(cluster)
        with client:
            return _run(client, function, payloads, progress, log)
    finally:
        if cluster is not None:
            cluster.close()


def _run(client, function, payloads, progress, log):
    import distributed
    workers = len(client.scheduler_info().get("workers", {}))
    if log:
        log(f"{len(payloads)} tiles on {workers} Dask workers ({client.scheduler.address}).")
    run = uuid.uuid4().hex[:8]
    futures = [client.submit(function, payload, pure=False, key=f"tile-{run}-{i}")
               for i, payload in enumerate(payloads)]
    index = {f.key: i for i, f in enumerate(futures)}
    results: List[Any] = [None] * len(futures)
    failures = []
    finished = 0
    completed = distributed.as_completed(futures)
    try:
        while finished < len(futures):
            batch = completed.next_batch(block=False)
            if not batch:
                report(progress, finished / len(futures))
                time.sleep(_POLL_S)
                continue
            for future in batch:
                finished += 1
                i = index[future.key]
                if future.status == "finished":
                    results[i] = future.result()
                    continue
                if future.status == "error":
                    error = future.exception()
                    message = f"{type(error).__name__}: {error}"
                else:  # cancelled or lost by the cluster, not by us
                    message = f"the cluster reports the tile {future.status}"
                failures.append(TileFailure(i, message))
                if log:
                    log(f"Tile {i + 1} of {len(futures)} failed: {message}")
        report(progress, 1.0)
    except BaseException:
        client.cancel([f for f in futures if not f.done()], force=True)
        raise
    failures.sort(key=lambda f: f.index)
    return TileRun(results, failures, workers)
