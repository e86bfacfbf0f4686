"""The caller's side of the SfM worker (core/sfm_worker.py): start it on QGIS's own interpreter,
isolated, relay its progress, end it at once on cancel, read the results it left in the
workspace, and turn a camera's result into its corrected metadata. No qgis import:
correctcameras gives it a progress callback and an info sink.
"""
import json
import os
import queue
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..dependencies import module_command, no_window
from .geodesy import compass_from_grid, ellipsoidal_distance, grid_from_compass, heading_difference
from .progress import Cancelled
from .sfm_job import RESULT, CameraResult, SfmCamera, clean_partial

#: Share of the progress bar per worker stage.
STAGE_SHARE = {"split": 0.08, "extract": 0.32, "match": 0.3, "map": 0.25, "register": 0.05}
#: Seconds between two cancel checks while the worker says nothing.
POLL_S = 0.1


class SfmFailed(ValueError):
    """The worker could not start, reported an error or ended without a result; `trace` is
    its traceback when it sent one (for the debug log, not for the user)."""

    def __init__(self, message, trace=None):
        super().__init__(message)
        self.trace = trace


def package_root():
    """The folder that holds the plugin package, and the package's name (for `python -m`)."""
    root = __name__.split(".")[0]
    return os.path.dirname(os.path.dirname(os.path.abspath(sys.modules[root].__file__))), root


def run_worker(job, progress=None, info=None):
    """Run core.sfm.Pipeline on `job` in a worker process; {pano_id: CameraResult}.

    progress(fraction of the whole run) may return False: the worker is ended, what its
    interrupted stage left half-written is removed (the workspace keeps the completed stages)
    and Cancelled is raised. info(text) gets each of the stages' messages once."""
    os.makedirs(job.workspace, exist_ok=True)
    job_path = os.path.join(job.workspace, "job.json")
    with open(job_path, "w", encoding="utf-8") as f:
        f.write(job.to_json())
    result_path = os.path.join(job.workspace, RESULT)
    if os.path.exists(result_path):
        os.remove(result_path)
    root, package = package_root()
    try:  # QGIS's own interpreter, isolated from the user's PATH python3, PYTHONPATH and site
        command = module_command(root, f"{package}.core.sfm_worker", job_path)
    except FileNotFoundError as exc:
        raise SfmFailed(str(exc)) from exc
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            text=True, start_new_session=True, **no_window())
    lines = queue.Queue()
    errors = []
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    threading.Thread(target=lambda: [errors.append(line) for line in proc.stderr], daemon=True).start()
    done_share = {stage: 0.0 for stage in STAGE_SHARE}
    said = set()
    outcome = None
    while True:
        if progress is not None and progress(sum(done_share.values())) is False:
            end(proc)
            clean_partial(job.workspace)
            raise Cancelled()
        try:
            line = lines.get(timeout=POLL_S)
        except queue.Empty:
            if proc.poll() is not None and lines.empty():
                break
            continue
        try:
            msg = json.loads(line)
        except ValueError:
            continue
        if "stage" in msg:
            done_share[msg["stage"]] = STAGE_SHARE.get(msg["stage"], 0.0) * msg["fraction"]
            text = f"{msg['stage']}: {msg['message']}" if msg.get("message") else None
            if text and text not in said and info is not None:
                said.add(text)
                info(text)
        elif "error" in msg or "done" in msg:
            outcome = msg
    proc.wait()
    if outcome is None or "error" in outcome:
        detail = outcome.get("error") if outcome else "".join(errors[-20:]) or f"exit code {proc.returncode}"
        raise SfmFailed(f"Structure from Motion failed: {detail}", outcome.get("trace") if outcome else None)
    with open(result_path, encoding="utf-8") as f:
        result = json.load(f)
    if result.get("reused_features") and info is not None:
        info("Reused the workspace's features" + (" and matches." if result.get("reused_matches") else "."))
    return {r["pano_id"]: CameraResult(**r) for r in result["cameras"]}


def end(proc):
    """End the worker and whatever it started (its process group)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (AttributeError, ProcessLookupError, PermissionError):
        proc.kill()
    proc.wait()


def sfm_camera(frame, pano_id, image, lon, lat, heading, meta):
    """The SfmCamera of a camera at (lon, lat) with compass `heading` (None or NaN: unknown) and
    its image's core.metadata.ImageMetadata, in `frame` (the job's local metric frame)."""
    x, y = frame.to_local(lon, lat)
    known = heading is not None and np.isfinite(heading)
    return SfmCamera(pano_id=pano_id, image=os.path.abspath(image), x=float(x), y=float(y),
                     z=float(meta.altitude or 0.0),
                     heading=float(grid_from_compass(frame, lon, lat, heading)) if known else None,
                     width=meta.width, height=meta.height, focal_px=meta.focal_length_px)


@dataclass
class CorrectedCamera:
    """A camera's metadata after the SfM: where it is and which way it looks (compass degrees),
    how far it moved and how much its heading turned (corrected − raw, None without both)."""

    lon: float
    lat: float
    heading: Optional[float]
    heading_delta_deg: Optional[float] = None
    shift_m: float = 0.0
    registered: bool = False
    n_observations: int = 0
    reprojection_error_px: Optional[float] = None


def corrected_camera(frame, lon, lat, heading_raw, result, correct_heading):
    """The metadata the SfM `result` (a CameraResult in `frame`, or None) gives a camera whose
    raw metadata is (lon, lat, compass heading_raw; None or NaN: unknown). correct_heading False
    (the paper's τ) keeps the raw heading where there is one; a camera not registered keeps all
    of its raw metadata."""
    raw = float(heading_raw) if heading_raw is not None and np.isfinite(heading_raw) else None
    if result is None or not result.registered:
        return CorrectedCamera(float(lon), float(lat), raw)
    clon, clat = (float(v) for v in frame.to_lonlat(result.x, result.y))
    heading = float(compass_from_grid(frame, clon, clat, result.heading))
    delta = None if raw is None else float(heading_difference(heading, raw))
    return CorrectedCamera(clon, clat, heading if correct_heading or raw is None else raw, delta,
                           float(ellipsoidal_distance(lon, lat, clon, clat)), True, result.n_observations,
                           result.reprojection_error_px)
