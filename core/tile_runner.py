"""Run independent tiles on Dask distributed: a LocalCluster on this machine's cores, or the
cluster whose scheduler address the user gives (issue 16).

Tiles run core/ code only (never QGIS). A tile whose worker dies is rescheduled by Dask on
another worker (the scheduler's allowed-failures); a tile that raises is reported and the others
are kept; a cancel (progress returning False) cancels the pending tiles and raises Cancelled.
run_tiles runs independent tiles once (the SfM tiles); TileSession runs rounds over the same
tiles with a global step between them, each tile's state kept on its worker (the cells of
triangulate).
"""
import multiprocessing
import os
import time
import uuid
from contextlib import contextmanager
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


@contextmanager
def _client(scheduler, n_workers, python, connect_timeout):
    """A Dask client: of the scheduler at `scheduler`, or of a LocalCluster ("") closed after."""
    try:
        import distributed
    except ImportError as exc:
        raise ValueError(f"Running tiles needs the Python package 'distributed' (Dask): {exc}") from exc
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
            yield client
    finally:
        if cluster is not None:
            cluster.close()


def run_tiles(function: Callable, payloads: Sequence, scheduler: str = "", n_workers: Optional[int] = None,
              python: Optional[str] = None, progress: Callable = None, log: Callable = None,
              connect_timeout: float = 30.0) -> TileRun:
    """function(payload) for every payload, as Dask tasks; results in the payloads' order.

    scheduler: "" for a LocalCluster of n_workers processes (default: the cores), else the
    address of a running scheduler (tcp://host:8786). python: the interpreter local workers run
    on. progress(fraction) is told the share of tiles finished; returning False cancels.
    connect_timeout: seconds to wait for the scheduler to answer."""
    with _client(scheduler, n_workers, python, connect_timeout) as client:
        return _run(client, function, list(payloads), progress, log)


class _Deferred:
    """A tile's task run in this process when first asked for (TileSession without a cluster)."""

    def __init__(self, function, args):
        self.function, self.args, self.done, self.result = function, args, False, None

    def value(self):
        if not self.done:
            args = [a.value() if isinstance(a, _Deferred) else a for a in self.args]
            self.result, self.done, self.function, self.args = self.function(*args), True, None, None
        return self.result


class TileSession:
    """Several rounds of tasks over the same tiles on one cluster, with global steps in between:
    a round's results stay where they were computed (a Dask future per tile) and the next round
    takes them as arguments, so a tile's state never travels through the client; a worker that
    dies mid-run has its tiles recomputed from their lineage. scheduler None runs every task in
    this process, in order, when gathered."""

    def __init__(self, scheduler: Optional[str] = "", n_workers=None, python=None, log: Callable = None,
                 connect_timeout: float = 30.0):
        self.scheduler, self.n_workers, self.python, self.log = scheduler, n_workers, python, log
        self.connect_timeout = connect_timeout
        self.client, self._context, self._run = None, None, uuid.uuid4().hex[:8]
        self._count = 0

    def __enter__(self):
        if self.scheduler is not None:
            self._context = _client(self.scheduler, self.n_workers, self.python, self.connect_timeout)
            self.client = self._context.__enter__()
            if self.log:
                self.log("Tiles on {} Dask workers ({}).".format(
                    len(self.client.scheduler_info().get("workers", {})), self.client.scheduler.address))
        return self

    def __exit__(self, *exc):
        if self._context is not None:
            return self._context.__exit__(*exc)
        return False

    def submit(self, function: Callable, per_tile_args: Sequence[tuple]) -> list:
        """function(*args) for each tile's args (which may hold handles of an earlier round)."""
        self._count += 1
        if self.client is None:
            return [_Deferred(function, args) for args in per_tile_args]
        return [self.client.submit(function, *args, pure=False, key=f"tile-{self._run}-{self._count}-{i}")
                for i, args in enumerate(per_tile_args)]

    def gather(self, handles: list, progress: Callable = None) -> list:
        """The handles' results in order; progress is told the share finished (False cancels the
        pending tasks). A tile that fails fails the round: ValueError naming the first."""
        if self.client is None:
            out = []
            for k, handle in enumerate(handles):
                out.append(handle.value())
                report(progress, (k + 1) / max(len(handles), 1))
            return out
        results, failures = _collect(self.client, handles, progress)
        if failures:
            raise ValueError("{} of {} tile(s) failed: {}".format(
                len(failures), len(handles), "; ".join(f"tile {f.index + 1}: {f.error}" for f in failures[:3])))
        return results


def _run(client, function, payloads, progress, log):
    workers = len(client.scheduler_info().get("workers", {}))
    if log:
        log(f"{len(payloads)} tiles on {workers} Dask workers ({client.scheduler.address}).")
    run = uuid.uuid4().hex[:8]
    futures = [client.submit(function, payload, pure=False, key=f"tile-{run}-{i}")
               for i, payload in enumerate(payloads)]
    results, failures = _collect(client, futures, progress, log)
    return TileRun(results, failures, workers)


def _collect(client, futures, progress, log=None):
    """Each future's result (None where it failed) and the failures, in the futures' order;
    progress told the share finished; on a cancel (or any error here) the pending ones cancelled."""
    import distributed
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
    return results, failures
