"""What an SfM run is given and what it leaves, without pycolmap: the job (cameras in the local
metric frame, options), the per-camera result, and the workspace folder's cache (the manifest
of stage keys that lets a second run reuse features and matches, atomic JSON, cleaning up what an
interrupted run left). The caller (correctcameras, in QGIS's process) and the worker
(core/sfm_worker.py, which runs core.sfm.Pipeline) both read this module.
"""
import hashlib
import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import List, Optional

from .images import safe_name

PANORAMA = "panorama"
PERSPECTIVE = "perspective"
#: Folder (inside the workspace) of the images COLMAP reads.
IMAGES = "images"
DATABASE = "database.db"
MANIFEST = "manifest.json"
RESULT = "result.json"
GLOBAL = "global"
INCREMENTAL = "incremental"


@dataclass
class SfmCamera:
    """One panorama or photo: its metadata in the local metric frame (x east, y north, z up)."""

    pano_id: str
    image: str
    x: float
    y: float
    z: float
    heading: Optional[float]  # compass degrees of the centre column (grid-corrected by caller)
    width: int = 0
    height: int = 0
    focal_px: Optional[float] = None


@dataclass
class SfmOptions:
    kind: str = PANORAMA  # or PERSPECTIVE
    n_views: int = 8
    fov_deg: float = 90.0
    view_size: int = 0  # 0: pano width · fov / 360
    max_features: int = 6000
    first_octave: Optional[int] = None  # SIFT's first octave: -1 doubles the view; None: by size (Pipeline)
    gps_sigma_m: float = 2.0
    heading_sigma_deg: float = 5.0  # expected error of the metadata's headings
    altitude_sigma_m: float = 5.0
    neighbours: int = 4  # matched panoramas (photos) per panorama (photo), by GPS distance
    max_pair_distance_m: float = 40.0
    max_view_angle_deg: float = 60.0  # views whose directions differ more are not matched
    pairs_per_view: int = 6  # each view's best pairs of views on the same façade (0: every pair)
    num_threads: int = 0  # 0: every core of the machine
    seed: int = 0
    mapper: str = ""  # GLOBAL or INCREMENTAL; empty: the one measured best for the kind (Pipeline)
    prior_adjustment: bool = True  # bundle adjustment with the GPS priors after registration

    def validate(self):
        if self.kind not in (PANORAMA, PERSPECTIVE):
            raise ValueError(f"unknown camera kind {self.kind!r}")
        if self.n_views < 1 or not 0 < self.fov_deg < 180:
            raise ValueError("the views need n ≥ 1 and a field of view in (0°, 180°)")
        if not self.gps_sigma_m > 0:
            raise ValueError("the GPS sigma must be positive")
        if not self.heading_sigma_deg > 0:
            raise ValueError("the heading sigma must be positive")
        if self.max_features < 100:
            raise ValueError("at least 100 features per image are needed")
        if self.neighbours < 1:
            raise ValueError("each camera needs at least one neighbour to match")
        if self.num_threads < 0:
            raise ValueError("the number of threads must be 0 (every core) or more")
        if self.pairs_per_view < 0:
            raise ValueError("the pairs per view must be 0 (every pair) or more")
        if self.first_octave not in (None, -1, 0, 1):
            raise ValueError("SIFT's first octave is -1, 0 or 1")
        if self.mapper not in ("", GLOBAL, INCREMENTAL):
            raise ValueError(f"unknown mapper {self.mapper!r}")


@dataclass
class SfmJob:
    workspace: str
    cameras: List[SfmCamera]
    options: SfmOptions = field(default_factory=SfmOptions)

    def to_json(self):
        return json.dumps({"workspace": self.workspace, "cameras": [asdict(c) for c in self.cameras],
                           "options": asdict(self.options)})

    @classmethod
    def from_json(cls, text):
        d = json.loads(text)
        return cls(workspace=d["workspace"], cameras=[SfmCamera(**c) for c in d["cameras"]],
                   options=SfmOptions(**d["options"]))


@dataclass
class CameraResult:
    pano_id: str
    registered: bool
    x: float
    y: float
    z: float
    heading: Optional[float]  # grid bearing in the local frame; the caller adds convergence
    n_observations: int = 0
    reprojection_error_px: Optional[float] = None


# ----------------------------------------------------------------------------- pure helpers

def colmap_stem(pano_id):
    """The stem of a camera's COLMAP image names: its id's safe name (core.images.safe_name,
    shortened) and a digest of the id, so that two ids never share a name."""
    digest = hashlib.sha1(str(pano_id).encode()).hexdigest()[:8]
    return f"{safe_name(pano_id)[:80]}-{digest}"


# ----------------------------------------------------------------------------- workspace

def file_signature(path):
    """What identifies an image's content for the cache: its path, size and modification time
    to the nanosecond (whole seconds missed an image rewritten with the same size within the
    second it was first written)."""
    st = os.stat(path)
    return [str(path), st.st_size, st.st_mtime_ns]


def stage_key(job: SfmJob, stage):
    """A hash of what a stage's output depends on: unchanged inputs → reuse the stage."""
    o = job.options
    base = {"kind": o.kind, "n_views": o.n_views, "fov": o.fov_deg, "view_size": o.view_size,
            "images": sorted([c.pano_id, colmap_stem(c.pano_id), *file_signature(c.image)] for c in job.cameras),
            "max_features": o.max_features, "first_octave": o.first_octave}
    if stage == "matches":
        base.update(neighbours=o.neighbours, max_pair_distance=o.max_pair_distance_m,
                    max_view_angle=o.max_view_angle_deg, pairs_per_view=o.pairs_per_view,
                    positions=[[round(c.x, 2), round(c.y, 2), None if c.heading is None else round(c.heading, 2)]
                               for c in job.cameras])
    return hashlib.sha256(json.dumps(base, sort_keys=True).encode()).hexdigest()


def read_manifest(workspace):
    path = Path(workspace) / MANIFEST
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def write_json_atomic(path, data):
    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def clean_partial(workspace):
    """Remove what an interrupted run left half-written (every *.partial)."""
    ws = Path(workspace)
    for p in ws.glob("**/*.partial"):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
