"""geotagger:correctcameras: camera positions and headings corrected by Structure from Motion."""
import hashlib
import json
import os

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
    QgsProcessingParameterString,
    QgsProcessingUtils,
    QgsWkbTypes,
)

from ..compat import FieldType
from ..core import sfm_geometry, sfm_job
from ..core.geodesy import LocalFrame
from ..core.metadata import EQUIRECTANGULAR, MetadataError, read_image_metadata
from ..core.sfm_client import corrected_camera, run_worker, sfm_camera
from ..core.sfm_tiles import correct_in_tiles
from ..dependencies import python_executable, require
from .base import CameraFields, GeotaggerAlgorithm, progress_bridge, style_on_load
from .layers import PointTable, from_wgs84, make_fields

CAMERA_FIELDS = (("pano_id", FieldType.String), ("image", FieldType.String),
                 ("heading", FieldType.Double), ("heading_raw", FieldType.Double),
                 ("heading_delta_deg", FieldType.Double), ("shift_m", FieldType.Double),
                 ("registered", FieldType.Bool), ("n_observations", FieldType.Int),
                 ("reprojection_error_px", FieldType.Double), ("tile", FieldType.Int),
                 ("tile_disagreement_m", FieldType.Double))
CORRECTION_FIELDS = (("pano_id", FieldType.String), ("shift_m", FieldType.Double),
                     ("heading_delta_deg", FieldType.Double))
MODES = ("Position only (τ)", "Position and heading (R and τ)")

HELP = """Corrects the noisy GPS positions and headings of street-view cameras with Structure from Motion (pycolmap), the camera correction of the paper "Context Aware Object Geotagging".

Use it before triangulate. MODE: position only (τ) or position and heading (R and τ), the two corrections of the paper's Table 1.

Outputs: CAMERAS (pano_id, image, heading, heading_raw, heading_delta_deg, shift_m, registered, n_observations, reprojection_error_px; a camera SfM cannot register keeps its raw metadata) and CORRECTIONS (a line from each raw to each corrected position).

Headings: degrees clockwise from true north of the panorama's centre column. Needs pycolmap and OpenCV. WORKSPACE keeps features and matches for a rerun; TILE_LENGTH splits a large survey into tiles on Dask.
"""

#: Each parameter's own help: what it is and why one would change it.
PARAMETER_HELP = {
    "INPUT": "The cameras to correct: Import panoramas' output, or any point layer with an image path field.",
    "MODE": "Position only (τ) keeps the metadata's headings; position and heading (R and τ) corrects them too.",
    "GPS_SIGMA": "How far the metadata's positions are off (standard deviation): the prior of the registration "
                 "and of the bundle adjustment.",
    "HEADING_SIGMA": "How far the metadata's headings are off (standard deviation): how much they count against "
                     "the GPS positions when the model is turned.",
    "MAX_FEATURES": "SIFT features per image: more register more cameras, and take longer.",
    "NEIGHBOURS": "Each camera is matched with this many of its nearest GPS neighbours (never all pairs).",
    "MAX_PAIR_DISTANCE": "Cameras farther apart than this are never matched.",
    "N_VIEWS": "A panorama is cut into this many 90° views, one rig frame.",
    "SEED": "The random seed of matching and mapping: the same input and seed give the same result.",
    "WORKSPACE": "Keeps the features and matches: a second run on the same images reuses them.",
    "CAMERAS": "The cameras with corrected positions and headings (one not registered keeps its metadata).",
    "CORRECTIONS": "A line from each raw to each corrected position.",
}
#: The matching's tuning: the toolbox shows it under Advanced parameters.
ADVANCED = ("NEIGHBOURS", "MAX_PAIR_DISTANCE", "N_VIEWS", "SEED")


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
    TILE_LENGTH = "TILE_LENGTH"
    TILE_OVERLAP = "TILE_OVERLAP"
    SCHEDULER = "SCHEDULER"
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
        self.addParameter(QgsProcessingParameterNumber(
            self.TILE_LENGTH, self.tr("Tile length along the trajectories (m) [0: one job]"), double, 0.0,
            minValue=0.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.TILE_OVERLAP, self.tr("Overlap of neighbouring tiles (m)"), double, 50.0, minValue=0.0))
        self.addParameter(QgsProcessingParameterString(
            self.SCHEDULER, self.tr("Dask scheduler of the tiles [empty: this machine's cores]"), "", optional=True))
        self.describe_parameters({
            self.TILE_LENGTH: "Large surveys: split the cameras along their trajectories into tiles of about this "
                              "many metres, each an SfM job of its own, run on Dask (faster than one job from about 100 "
                              "panoramas here; 60 m measured). 0: one job.",
            self.TILE_OVERLAP: "Metres of trajectory neighbouring tiles share: their cameras are reconstructed in "
                               "both, and tile_disagreement_m says how far apart the two poses lie.",
            self.SCHEDULER: "Where the tiles run: empty for a Dask cluster of this machine's cores, or the address "
                            "of a running scheduler (tcp://host:8786) whose workers run the plugin's dask_worker.",
        }, advanced=(self.TILE_LENGTH, self.TILE_OVERLAP, self.SCHEDULER))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.CAMERAS, self.tr("Corrected cameras"), QgsProcessing.TypeVectorPoint))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.CORRECTIONS, self.tr("Corrections"), QgsProcessing.TypeVectorLine))
        for name, text in (("REGISTERED", "Registered cameras"), ("CAMERA_COUNT", "Cameras"),
                           ("MEAN_SHIFT_M", "Mean position change (m)"),
                           ("MEAN_HEADING_DELTA_DEG", "Mean absolute heading change (degrees)")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.describe_parameters({**CameraFields.PARAMETER_HELP, **PARAMETER_HELP}, ADVANCED)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        require("pycolmap")
        require("cv2")
        source = self.source_or_raise(parameters, self.INPUT, context)
        fields = {}
        for name, label, required in ((self.PANO_ID_FIELD, "camera id", False),
                                      (self.IMAGE_FIELD, "image path", True),
                                      (self.HEADING_FIELD, "heading", False)):
            fields[name] = self.field_index(parameters, context, source, name, label, required)
        table = PointTable(source, context, feedback, tuple(fields.values()), (0.0, 2.0))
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
        cameras, kinds, usable = [], set(), np.zeros(len(table), bool)
        for i, (pano_id, image) in enumerate(zip(ids, images)):
            try:
                meta = read_image_metadata(image)
            except (MetadataError, OSError) as exc:
                feedback.reportError(f"{pano_id}: image {image!r} is not usable ({exc}); its raw metadata is kept.")
                continue
            kind = sfm_job.PANORAMA if meta.projection == EQUIRECTANGULAR else sfm_job.PERSPECTIVE
            if kind == sfm_job.PANORAMA and meta.width != 2 * meta.height:
                feedback.reportError(f"{pano_id}: {image} is not a 2:1 panorama; its raw metadata is kept.")
                continue
            kinds.add(kind)
            cameras.append(sfm_camera(frame, pano_id, image, table.lon[i], table.lat[i], heading_raw[i], meta))
            usable[i] = True
        if len(kinds) > 1:
            raise QgsProcessingException("The layer mixes panoramas and perspective photos: correct them in "
                                         "two runs (filter the layer on its projection field).")
        if len(cameras) < 2:
            raise QgsProcessingException(
                f"Structure from Motion needs at least two usable cameras; this layer has {len(cameras)}.")
        options = sfm_job.SfmOptions(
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
        job = sfm_job.SfmJob(workspace=workspace, cameras=cameras, options=options)
        options.validate()
        if not len(sfm_geometry.camera_pairs([c.x for c in cameras], [c.y for c in cameras], options.neighbours,
                                    options.max_pair_distance_m)):
            raise QgsProcessingException(
                f"No two cameras are close enough to be matched (within {options.max_pair_distance_m} m): "
                "raise the maximum distance of matched cameras, or check the positions.")
        feedback.pushInfo(f"{len(cameras)} {options.kind} camera(s); workspace {workspace}")
        results, tiles = self._correct(job, parameters, context, feedback)
        return self._write(parameters, context, feedback, table, ids, images, heading_raw, usable,
                           results, tiles, frame, mode)

    def _correct(self, job, parameters, context, feedback):
        """{pano_id: CameraResult}, and the TiledCorrection when it ran in tiles (else None)."""
        length = self.parameterAsDouble(parameters, self.TILE_LENGTH, context)
        progress = progress_bridge(feedback, 2.0, 95.0)
        if length <= 0:
            return run_worker(job, progress, feedback.pushInfo), None
        require("distributed")
        tiled = correct_in_tiles(job, length, self.parameterAsDouble(parameters, self.TILE_OVERLAP, context),
                                 scheduler=(self.parameterAsString(parameters, self.SCHEDULER, context) or "").strip(),
                                 python=python_executable(), progress=progress, log=feedback.pushInfo)
        for failure in tiled.failures:
            feedback.reportError(f"SfM {failure}")
        return tiled.results, tiled

    def _write(self, parameters, context, feedback, table, ids, images, heading_raw, usable, results,
               tiles, frame, mode):
        crs = table.crs
        cam_fields = make_fields(CAMERA_FIELDS)
        cor_fields = make_fields(CORRECTION_FIELDS)
        cams_sink, cams_id = self.sink_or_raise(parameters, self.CAMERAS, context, cam_fields, QgsWkbTypes.Point, crs)
        cor_sink, cor_id = self.sink_or_raise(parameters, self.CORRECTIONS, context, cor_fields,
                                              QgsWkbTypes.LineString, crs)
        back = from_wgs84(crs, context)
        shifts, deltas, n_registered = [], [], 0
        for i, pano_id in enumerate(ids):
            c = corrected_camera(frame, table.lon[i], table.lat[i], heading_raw[i],
                                 results.get(pano_id) if usable[i] else None, correct_heading=mode == 1)
            raw = QgsPointXY(table.x[i], table.y[i])
            if c.registered:
                n_registered += 1
                shifts.append(c.shift_m)
                if c.heading_delta_deg is not None:
                    deltas.append(abs(c.heading_delta_deg))
            point = back.transform(QgsPointXY(c.lon, c.lat))
            tile_number = tiles.tile_of.get(pano_id, -1) + 1 if tiles else 0  # 0: one job, or no tile registered it
            f = QgsFeature(cam_fields)
            f.setGeometry(QgsGeometry.fromPointXY(point))
            f.setAttributes([pano_id, images[i], c.heading,
                             float(heading_raw[i]) if np.isfinite(heading_raw[i]) else None,
                             c.heading_delta_deg, c.shift_m, c.registered, c.n_observations, c.reprojection_error_px,
                             tile_number or None, tiles.disagreement_m.get(pano_id) if tiles else None])
            if not cams_sink.addFeature(f, QgsFeatureSink.FastInsert):
                raise QgsProcessingException(f"Could not write camera {pano_id}: {cams_sink.lastError()}")
            line = QgsFeature(cor_fields)
            line.setGeometry(QgsGeometry.fromPolylineXY([raw, point]))
            line.setAttributes([pano_id, c.shift_m, c.heading_delta_deg])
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
