"""geotagger:correctcameras: camera positions and headings corrected by Structure from Motion."""
import hashlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading

import numpy as np
from qgis.core import (
    QgsFeature,
    QgsFeatureSink,
    QgsGeometry,
    QgsPointXY,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFile,
    QgsProcessingParameterNumber,
    QgsProcessingUtils,
    QgsWkbTypes,
)

from ..compat import FieldType
from ..core import sfm, sfm_geometry
from ..core.geodesy import LocalFrame, ellipsoidal_distance
from ..core.metadata import EQUIRECTANGULAR, MetadataError, read_image_metadata
from ..dependencies import MissingDependency, module_command, no_window, require
from .base import CameraFields, GeotaggerAlgorithm, style_on_load
from .layers import PointTable, from_wgs84, make_fields

CAMERA_FIELDS = (("pano_id", FieldType.String), ("image", FieldType.String),
                 ("heading", FieldType.Double), ("heading_raw", FieldType.Double),
                 ("heading_delta_deg", FieldType.Double), ("shift_m", FieldType.Double),
                 ("registered", FieldType.Bool), ("n_observations", FieldType.Int),
                 ("reprojection_error_px", FieldType.Double))
CORRECTION_FIELDS = (("pano_id", FieldType.String), ("shift_m", FieldType.Double),
                     ("heading_delta_deg", FieldType.Double))
#: Share of the progress bar per worker stage.
STAGE_SHARE = {"split": 0.08, "extract": 0.32, "match": 0.3, "map": 0.25, "register": 0.05}
MODES = ("Position only (τ)", "Position and heading (R and τ)")

HELP = """Corrects the noisy GPS positions and headings of street-view cameras with Structure from Motion (pycolmap), as in the paper "Context Aware Object Geotagging".

Input: a cameras layer (from "Import panoramas", or any point layer with an image path field, and optionally pano_id, heading and projection fields), in any CRS. Panoramas (equirectangular, width = 2 × height) are split into N_VIEWS rectilinear views of 90° (yaw every 45° from the heading: view 0 looks at the panorama's centre column), the views of one panorama forming one rig frame; perspective photos (phones, dash cams) are each one image, grouped into one camera per device (size and EXIF focal length, which starts the camera but is not trusted). SIFT features (MAX_FEATURES per image), pairs chosen from each camera's NEIGHBOURS nearest GPS neighbours within MAX_PAIR_DISTANCE (and, for panoramas, views that look at the same façade: directions at most 60° apart, the 6 best pairs per view), never all pairs; geometric verification; incremental mapping; registration of the model to the GPS positions (levelled, robust similarity); bundle adjustment with the GPS positions as priors of standard deviation GPS_SIGMA metres; finally the model's yaw is set where the GPS positions and the metadata's headings (HEADING_SIGMA degrees) agree best, each weighted by its precision.

MODE: position only (τ) keeps the metadata's headings, position and heading (R and τ) also corrects the headings — the two corrections of the paper's Table 1. Heading: compass bearing of the panorama's centre column (the photo's optical axis), degrees clockwise from true north.

Outputs
- CAMERAS (input CRS): pano_id, image, heading (corrected, or the raw one in τ mode), heading_raw, heading_delta_deg (corrected − raw), shift_m (raw → corrected position), registered, n_observations (3-D points seen), reprojection_error_px. A camera SfM cannot register, or whose image is missing or not a panorama, keeps its raw metadata with registered = false: none is dropped.
- CORRECTIONS: a line from each raw to each corrected position.

WORKSPACE keeps the COLMAP database (features and matches) and model: a second run on the same images reuses the features and matches. pycolmap runs in a worker process, so a cancel ends it at once and leaves the workspace as it was before the interrupted stage.
"""


def package_root():
    """The folder that holds the plugin package, and the package's name (for `python -m`)."""
    root = __name__.split(".")[0]
    return os.path.dirname(os.path.dirname(os.path.abspath(sys.modules[root].__file__))), root


class CorrectCamerasAlgorithm(CameraFields, GeotaggerAlgorithm):
    NAME = "correctcameras"
    DISPLAY_NAME = "Correct camera positions and headings (SfM)"
    GROUP = "Cameras"
    HELP = HELP

    INPUT = "INPUT"
    MODE = "MODE"
    GPS_SIGMA = "GPS_SIGMA"
    HEADING_SIGMA = "HEADING_SIGMA"
    MAX_FEATURES = "MAX_FEATURES"
    NEIGHBOURS = "NEIGHBOURS"
    MAX_PAIR_DISTANCE = "MAX_PAIR_DISTANCE"
    N_VIEWS = "N_VIEWS"
    SEED = "SEED"
    WORKSPACE = "WORKSPACE"
    CAMERAS = "CAMERAS"
    CORRECTIONS = "CORRECTIONS"

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.INPUT, self.tr("Cameras"), [QgsProcessing.TypeVectorPoint]))
        self.add_camera_field_parameters()
        self.addParameter(QgsProcessingParameterEnum(
            self.MODE, self.tr("Correction"), list(MODES), defaultValue=1))
        double = QgsProcessingParameterNumber.Double
        integer = QgsProcessingParameterNumber.Integer
        self.addParameter(QgsProcessingParameterNumber(
            self.GPS_SIGMA, self.tr("GPS error of the metadata, standard deviation (m)"), double, 2.0,
            minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.HEADING_SIGMA, self.tr("Heading error of the metadata, standard deviation (degrees)"),
            double, 5.0, minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_FEATURES, self.tr("Features per image"), integer, 6000, minValue=100))
        self.addParameter(QgsProcessingParameterNumber(
            self.NEIGHBOURS, self.tr("Neighbours matched per camera"), integer, 4, minValue=1))
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_PAIR_DISTANCE, self.tr("Maximum distance of matched cameras (m)"), double, 40.0,
            minValue=0.1))
        self.addParameter(QgsProcessingParameterNumber(
            self.N_VIEWS, self.tr("Views per panorama"), integer, 8, minValue=4, maxValue=16))
        self.addParameter(QgsProcessingParameterNumber(
            self.SEED, self.tr("Random seed"), integer, 0, minValue=0))
        self.addParameter(QgsProcessingParameterFile(
            self.WORKSPACE, self.tr("Workspace folder (kept between runs) [empty: a temporary one]"),
            QgsProcessingParameterFile.Folder, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.CAMERAS, self.tr("Corrected cameras"), QgsProcessing.TypeVectorPoint))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.CORRECTIONS, self.tr("Corrections"), QgsProcessing.TypeVectorLine))
        for name, text in (("REGISTERED", "Registered cameras"), ("CAMERA_COUNT", "Cameras"),
                           ("MEAN_SHIFT_M", "Mean position change (m)"),
                           ("MEAN_HEADING_DELTA_DEG", "Mean absolute heading change (degrees)")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        try:
            require("pycolmap")
            require("cv2")
        except MissingDependency as exc:
            raise QgsProcessingException(str(exc)) from exc
        source = self.source_or_raise(parameters, self.INPUT, context)
        fields = {}
        for name, label, required in ((self.PANO_ID_FIELD, "camera id", False),
                                      (self.IMAGE_FIELD, "image path", True),
                                      (self.HEADING_FIELD, "heading", False)):
            fields[name] = self.field_index(parameters, context, source, name, label, required)
        table = PointTable(source, context, feedback, tuple(fields.values()), (0.0, 2.0))
        if table.cancelled:
            return {}
        if len(table) == 0:
            raise QgsProcessingException("The cameras layer has no point features.")
        ids = [str(v) for v in table.values(fields[self.PANO_ID_FIELD])] \
            if fields[self.PANO_ID_FIELD] >= 0 else [str(f) for f in table.fid.tolist()]
        if len(set(ids)) != len(ids):
            raise QgsProcessingException("Camera ids are not unique: choose another camera id field.")
        images = [str(v) if v is not None else "" for v in table.values(fields[self.IMAGE_FIELD])]
        heading_raw = table.numbers(fields[self.HEADING_FIELD])
        mode = self.parameterAsEnum(parameters, self.MODE, context)

        frame = LocalFrame.around(table.lon, table.lat)
        x, y = frame.to_local(table.lon, table.lat)
        north = np.degrees(frame.north_angle(table.lon, table.lat))
        cameras, kinds, usable = [], set(), np.zeros(len(table), bool)
        for i, (pano_id, image) in enumerate(zip(ids, images)):
            try:
                meta = read_image_metadata(image)
            except (MetadataError, OSError) as exc:
                feedback.reportError(f"{pano_id}: image {image!r} is not usable ({exc}); its raw metadata is kept.")
                continue
            kind = sfm.PANORAMA if meta.projection == EQUIRECTANGULAR else sfm.PERSPECTIVE
            if kind == sfm.PANORAMA and meta.width != 2 * meta.height:
                feedback.reportError(f"{pano_id}: {image} is not a 2:1 panorama; its raw metadata is kept.")
                continue
            kinds.add(kind)
            grid_heading = None if not np.isfinite(heading_raw[i]) else float((heading_raw[i] - north[i]) % 360)
            cameras.append(sfm.SfmCamera(
                pano_id=pano_id, image=os.path.abspath(image), x=float(x[i]), y=float(y[i]),
                z=float(meta.altitude or 0.0), heading=grid_heading, width=meta.width,
                height=meta.height, focal_px=meta.focal_length_px))
            usable[i] = True
        if len(kinds) > 1:
            raise QgsProcessingException("The layer mixes panoramas and perspective photos: correct them in "
                                         "two runs (filter the layer on its projection field).")
        if len(cameras) < 2:
            raise QgsProcessingException(
                f"Structure from Motion needs at least two usable cameras; this layer has {len(cameras)}.")
        options = sfm.SfmOptions(
            kind=kinds.pop(), n_views=self.parameterAsInt(parameters, self.N_VIEWS, context),
            max_features=self.parameterAsInt(parameters, self.MAX_FEATURES, context),
            gps_sigma_m=self.parameterAsDouble(parameters, self.GPS_SIGMA, context),
            heading_sigma_deg=self.parameterAsDouble(parameters, self.HEADING_SIGMA, context),
            neighbours=self.parameterAsInt(parameters, self.NEIGHBOURS, context),
            max_pair_distance_m=self.parameterAsDouble(parameters, self.MAX_PAIR_DISTANCE, context),
            seed=self.parameterAsInt(parameters, self.SEED, context))
        workspace = self.parameterAsFile(parameters, self.WORKSPACE, context) or os.path.join(
            QgsProcessingUtils.tempFolder(), "geotagger_sfm_" + hashlib.sha1(
                json.dumps(sorted(c.image for c in cameras)).encode()).hexdigest()[:12])
        job = sfm.SfmJob(workspace=workspace, cameras=cameras, options=options)
        try:
            options.validate()
        except ValueError as exc:
            raise QgsProcessingException(str(exc)) from exc
        if not len(sfm_geometry.camera_pairs([c.x for c in cameras], [c.y for c in cameras], options.neighbours,
                                    options.max_pair_distance_m)):
            raise QgsProcessingException(
                f"No two cameras are close enough to be matched (within {options.max_pair_distance_m} m): "
                "raise the maximum distance of matched cameras, or check the positions.")
        feedback.pushInfo(f"{len(cameras)} {options.kind} camera(s); workspace {workspace}")
        results = self._run_worker(job, feedback)
        if results is None:
            return {}
        return self._write(parameters, context, feedback, table, ids, images, heading_raw, usable,
                           results, frame, mode)

    def _run_worker(self, job, feedback):
        """Run core.sfm_worker; relay its progress; end it on cancel. None when cancelled."""
        os.makedirs(job.workspace, exist_ok=True)
        job_path = os.path.join(job.workspace, "job.json")
        with open(job_path, "w", encoding="utf-8") as f:
            f.write(job.to_json())
        result_path = os.path.join(job.workspace, sfm.RESULT)
        if os.path.exists(result_path):
            os.remove(result_path)
        root, package = package_root()
        try:  # QGIS's own interpreter, isolated from the user's PATH python3, PYTHONPATH and site
            command = module_command(root, f"{package}.core.sfm_worker", job_path)
        except FileNotFoundError as exc:
            raise QgsProcessingException(str(exc)) from exc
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
            if feedback.isCanceled():
                self._end(proc)
                sfm.clean_partial(job.workspace)
                feedback.pushInfo("Cancelled: the SfM worker was ended; the workspace keeps the completed stages.")
                return None
            try:
                line = lines.get(timeout=0.1)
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
                feedback.setProgress(2.0 + 93.0 * sum(done_share.values()))
                text = f"{msg['stage']}: {msg['message']}" if msg.get("message") else None
                if text and text not in said:
                    said.add(text)
                    feedback.pushInfo(text)
            elif "error" in msg or "done" in msg:
                outcome = msg
        proc.wait()
        if outcome is None or "error" in outcome:
            detail = outcome.get("error") if outcome else "".join(errors[-20:]) or f"exit code {proc.returncode}"
            if outcome and outcome.get("trace"):
                feedback.pushDebugInfo(outcome["trace"])
            raise QgsProcessingException(f"Structure from Motion failed: {detail}")
        with open(result_path, encoding="utf-8") as f:
            result = json.load(f)
        if result.get("reused_features"):
            feedback.pushInfo("Reused the workspace's features" +
                              (" and matches." if result.get("reused_matches") else "."))
        return {r["pano_id"]: sfm.CameraResult(**r) for r in result["cameras"]}

    @staticmethod
    def _end(proc):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (AttributeError, ProcessLookupError, PermissionError):
            proc.kill()
        proc.wait()

    def _write(self, parameters, context, feedback, table, ids, images, heading_raw, usable, results,
               frame, mode):
        crs = table.crs
        cam_fields = make_fields(CAMERA_FIELDS)
        cor_fields = make_fields(CORRECTION_FIELDS)
        cams_sink, cams_id = self.parameterAsSink(parameters, self.CAMERAS, context, cam_fields,
                                                  QgsWkbTypes.Point, crs)
        if cams_sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, self.CAMERAS))
        cor_sink, cor_id = self.parameterAsSink(parameters, self.CORRECTIONS, context, cor_fields,
                                                QgsWkbTypes.LineString, crs)
        if cor_sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, self.CORRECTIONS))
        back = from_wgs84(crs, context)
        shifts, deltas, n_registered = [], [], 0
        for i, pano_id in enumerate(ids):
            r = results.get(pano_id) if usable[i] else None
            raw = QgsPointXY(table.x[i], table.y[i])
            lon, lat = table.lon[i], table.lat[i]
            heading = float(heading_raw[i]) if np.isfinite(heading_raw[i]) else None
            delta, shift, registered, n_obs, reproj = None, 0.0, False, 0, None
            if r is not None and r.registered:
                n_registered += 1
                registered, n_obs, reproj = True, r.n_observations, r.reprojection_error_px
                clon, clat = frame.to_lonlat(r.x, r.y)
                lon, lat = float(clon), float(clat)
                shift = float(ellipsoidal_distance(table.lon[i], table.lat[i], lon, lat))
                corrected = (r.heading + float(np.degrees(frame.north_angle(lon, lat)))) % 360.0
                if heading is not None:
                    delta = float((corrected - heading + 180.0) % 360.0 - 180.0)
                    deltas.append(abs(delta))
                if mode == 1 or heading is None:
                    heading = corrected
                shifts.append(shift)
            point = back.transform(QgsPointXY(lon, lat))
            f = QgsFeature(cam_fields)
            f.setGeometry(QgsGeometry.fromPointXY(point))
            f.setAttributes([pano_id, images[i], heading,
                             float(heading_raw[i]) if np.isfinite(heading_raw[i]) else None,
                             delta, shift, registered, n_obs, reproj])
            if not cams_sink.addFeature(f, QgsFeatureSink.FastInsert):
                raise QgsProcessingException(f"Could not write camera {pano_id}: {cams_sink.lastError()}")
            line = QgsFeature(cor_fields)
            line.setGeometry(QgsGeometry.fromPolylineXY([raw, point]))
            line.setAttributes([pano_id, shift, delta])
            cor_sink.addFeature(line, QgsFeatureSink.FastInsert)
        unregistered = len(ids) - n_registered
        if unregistered:
            feedback.reportError(f"{unregistered} camera(s) could not be registered and keep their raw metadata.")
        feedback.pushInfo(f"{n_registered} of {len(ids)} camera(s) registered; mean shift "
                          f"{np.mean(shifts) if shifts else 0:.2f} m, mean |heading change| "
                          f"{np.mean(deltas) if deltas else 0:.2f}°.")
        style_on_load(context, cams_id, "cameras")
        style_on_load(context, cor_id, "corrections")
        feedback.setProgress(100)
        return {self.CAMERAS: cams_id, self.CORRECTIONS: cor_id, "REGISTERED": n_registered,
                "CAMERA_COUNT": len(ids), "MEAN_SHIFT_M": float(np.mean(shifts)) if shifts else None,
                "MEAN_HEADING_DELTA_DEG": float(np.mean(deltas)) if deltas else None}
