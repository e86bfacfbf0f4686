"""geotagger:triangulate: detections (camera position + bearing + depth) → MRF nodes and
assets."""
import functools
from dataclasses import dataclass
from typing import Optional

import numpy as np
from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingOutputString,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterField,
    QgsProcessingParameterNumber,
    QgsWkbTypes,
)

from ..core.geodesy import compass_from_grid
from ..core.map_prior import DEFAULT_CUTOFF, class_priors
from ..core.metadata import MetadataError, read_image_metadata
from ..core.mrf import MRFOptions
from ..core.panorama import column_to_bearing
from ..core.rays import camera_index
from ..core.triangulation import triangulate_by_class
from ..core.triangulation_tiles import triangulate_by_class_in_cells
from .base import ClassesAndNoise, GeotaggerAlgorithm, progress_bridge, style_on_load
from .layers import PointTable, from_wgs84, is_null, make_fields, read_prior, write_ellipses, write_points
from .schemas import ASSET_FIELDS, ELLIPSE_FIELDS, NODE_FIELDS, SITE_FIELDS, asset_rows

HELP = """Finds where objects stand from detections seen by several cameras: where the rays from the cameras towards the detections agree, an asset is placed.

Input: points at the camera positions with a bearing (degrees clockwise from true north) and optionally a depth; or, with CAMERAS, a table of pano_id and pixel column, whose rays turn with the cameras' (corrected) headings.

METHOD multiview (the default) forms one asset per object from all its rays, in units of BEARING_SD, CAMERA_SD and DEPTH_SD (its only tuning); paper is the MRF of Krylov et al. 2018. A PRIOR (Build a map prior) keeps the assets off roads and walls.

Outputs, in the input CRS: ASSETS (asset_id, class, n_views, sd_major_m, sd_minor_m, orientation_deg, confidence, …), NODES, SITES (the rays of the assets, for refineassets, evidence and report) and ELLIPSES.
"""

#: Each parameter's own help: what it is and why one would change it.
PARAMETER_HELP = {
    "INPUT": "The detections: points at the cameras with a bearing, or a table of pano_id and column with CAMERAS.",
    "BEARING_FIELD": "Compass bearing of each detection, degrees clockwise from true north (points at the cameras).",
    "DEPTH_FIELD": "Estimated camera-to-object distance (× DEPTH_SCALE = metres); NULL or ≤ 0: no depth term.",
    "CAMERA_FIELD": "Detections with the same id come from one camera, whose rays never intersect each other; "
                    "without it, detections at one position do.",
    "METHOD": "multiview: tracks of all the rays of each asset, least squares; paper: the MRF of Krylov et al. 2018.",
    "MAX_DISTANCE": "Objects farther than this from a camera are not looked for: bounds the rays and the search.",
    "MIN_CAMERA_SEPARATION": "Two cameras closer than this are not intersected (their rays are nearly parallel).",
    "MAX_CAMERA_SEPARATION": "Two cameras farther apart than this are not intersected (empty: 1.5 × MAX_DISTANCE).",
    "DEPTH_SCALE": "Multiplies the depth field to give metres (a detector's relative depths).",
    "DEPTH_WEIGHT": "paper: α, the weight of the depth term in the MRF energy.",
    "MULTIVIEW_WEIGHT": "paper: β, the weight of the spread of a ray's active distances in the MRF energy.",
    "ICM_ITERATIONS": "paper: the sweeps of iterated conditional modes.",
    "SEED": "paper: the order of the ICM sweeps; the same input and seed give the same output.",
    "CLUSTER_DISTANCE": "Sites (paper) or tracks (multiview) closer than this are one asset.",
    "MIN_VIEWS": "An asset needs at least this many cameras seeing it.",
    "CAMERAS": "A cameras layer (pano_id, heading, width or image): the detections then name a panorama and a column, "
               "and a heading correction turns their rays.",
    "PANO_ID_FIELD": "With CAMERAS: the detection's panorama (a pano_id of the cameras layer).",
    "COLUMN_FIELD": "With CAMERAS: the detection's pixel column x in its W-wide panorama, bearing "
                    "heading + ((x + 0.5)/W − 0.5)·360.",
    "PRIOR": "Map-prior nodes (Build a map prior): objects are kept off roads and walls.",
    "KERNEL_CUTOFF": "Prior nodes farther than this many σ from a point are ignored (speed, not accuracy).",
    "CLASS_FIELD": "Rays of different classes never intersect; each asset carries its class.",
    "DRIVE_FIELD": "multiview: the drive (capture sequence) of each detection's camera, of the detections or with "
                   "CAMERAS of the cameras; GPS errors correlate along a drive only, which the ellipses use.",
    "NODES": "paper: every admissible intersection and its label; multiview: one node per asset.",
    "SITES": "One point per ray of an asset: what refineassets, evidence and the report read.",
    "ASSETS": "The geotagged objects, with their class and uncertainty.",
    "TILE_SIZE": "Large surveys (multiview): square cells of this many metres, each a job of its own on Dask, seeing "
                 "the detections within a margin of 10 × MAX_DISTANCE and keeping the assets standing in it: the "
                 "one job's assets exactly, at a fraction of the memory per worker. 0: one job.",
}
#: The MRF's tuning and the search's bounds: the toolbox shows them under Advanced parameters.
ADVANCED = ("MIN_CAMERA_SEPARATION", "MAX_CAMERA_SEPARATION", "DEPTH_WEIGHT", "MULTIVIEW_WEIGHT", "ICM_ITERATIONS",
            "SEED", "KERNEL_CUTOFF", "TILE_SIZE", "SCHEDULER")


@dataclass
class Detections:
    """The detections as read: a ray per feature from its camera (lon, lat) along its compass
    bearing, and which of them are usable (`usable`: indices; `fid`: their feature ids)."""

    lon: np.ndarray
    lat: np.ndarray
    bearing: np.ndarray
    depth: np.ndarray
    camera_key: np.ndarray  # a camera id per detection, or its (x, y) where there is no id
    has_camera_ids: bool  # camera_key holds ids (written to the sites' camera field)
    classes: Optional[np.ndarray]  # None without a class field
    usable: np.ndarray
    fid: np.ndarray
    total: int  # features read, usable or not
    crs: object  # the CRS the outputs are written in
    drive: Optional[np.ndarray] = None  # per detection read, its camera's drive; None without a drive field

    def class_labels(self):
        """The class of each usable detection as text ('' for all without a class field)."""
        if self.classes is None:
            return np.full(len(self.usable), "")
        return np.array([str(c) for c in self.classes[self.usable]], object)


@dataclass
class SinkCounts:
    """What has been written to the sinks so far, so that the next class's ids follow on."""

    nodes: int = 0
    sites: int = 0
    assets: int = 0
    positive_nodes: int = 0


class TriangulateAlgorithm(ClassesAndNoise, GeotaggerAlgorithm):
    NAME = "triangulate"
    DISPLAY_NAME = "Geotag objects from detections (MRF)"
    HELP = HELP

    INPUT = "INPUT"
    BEARING_FIELD = "BEARING_FIELD"
    DEPTH_FIELD = "DEPTH_FIELD"
    CAMERA_FIELD = "CAMERA_FIELD"
    MAX_DISTANCE = "MAX_DISTANCE"
    MIN_CAMERA_SEPARATION = "MIN_CAMERA_SEPARATION"
    MAX_CAMERA_SEPARATION = "MAX_CAMERA_SEPARATION"
    DEPTH_SCALE = "DEPTH_SCALE"
    DEPTH_WEIGHT = "DEPTH_WEIGHT"
    MULTIVIEW_WEIGHT = "MULTIVIEW_WEIGHT"
    ICM_ITERATIONS = "ICM_ITERATIONS"
    SEED = "SEED"
    CLUSTER_DISTANCE = "CLUSTER_DISTANCE"
    MIN_VIEWS = "MIN_VIEWS"
    CAMERAS = "CAMERAS"
    PANO_ID_FIELD = "PANO_ID_FIELD"
    COLUMN_FIELD = "COLUMN_FIELD"
    PRIOR = "PRIOR"
    KERNEL_CUTOFF = "KERNEL_CUTOFF"
    CLASS_FIELD = "CLASS_FIELD"
    DRIVE_FIELD = "DRIVE_FIELD"
    NODES = "NODES"
    SITES = "SITES"
    ASSETS = "ASSETS"

    DEFAULT_FIELDS = {BEARING_FIELD: "bearing", DEPTH_FIELD: "depth", CAMERA_FIELD: "camera_id",
                      PANO_ID_FIELD: "pano_id", COLUMN_FIELD: "column", CLASS_FIELD: "class",
                      DRIVE_FIELD: "sequence"}

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.INPUT, self.tr("Detections (points at the camera positions, or a table with CAMERAS)"),
            [QgsProcessing.TypeVector]))
        numeric, any_kind = QgsProcessingParameterField.Numeric, QgsProcessingParameterField.Any
        self.add_field_parameters(self.INPUT, (
            (self.BEARING_FIELD, "Bearing field (degrees clockwise from north) [empty: bearing]", numeric),
            (self.DEPTH_FIELD, "Depth field (estimated distance to the object)", numeric),
            (self.CAMERA_FIELD, "Camera id field", any_kind)))
        self.add_method_parameter()
        double = QgsProcessingParameterNumber.Double
        integer = QgsProcessingParameterNumber.Integer
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_DISTANCE, self.tr("Maximum distance from a camera to an object (m)"),
            double, 25.0, minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.MIN_CAMERA_SEPARATION, self.tr("Minimum separation of two cameras (m)"),
            double, 0.5, minValue=0.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_CAMERA_SEPARATION,
            self.tr("Maximum separation of two cameras (m) [empty: 1.5 × maximum distance]"),
            double, None, optional=True, minValue=0.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.DEPTH_SCALE, self.tr("Depth scale (depth values × scale = metres)"),
            double, 1.0, minValue=0.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.DEPTH_WEIGHT, self.tr("Depth weight α"), double, 0.2, minValue=0.0, maxValue=1.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.MULTIVIEW_WEIGHT, self.tr("Multi-view weight β"), double, 0.2, minValue=0.0, maxValue=1.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.ICM_ITERATIONS, self.tr("ICM sweeps"), integer, 15, minValue=0))
        self.addParameter(QgsProcessingParameterNumber(
            self.SEED, self.tr("Random seed"), integer, 0, minValue=0))
        self.addParameter(QgsProcessingParameterNumber(
            self.CLUSTER_DISTANCE, self.tr("Cluster distance (m)"), double, 1.0, minValue=0.001))
        self.addParameter(QgsProcessingParameterNumber(
            self.MIN_VIEWS, self.tr("Minimum number of cameras per asset"), integer, 2, minValue=1))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.CAMERAS, self.tr("Cameras (pano_id, heading, width): detections then give pano_id and column"),
            [QgsProcessing.TypeVectorPoint], optional=True))
        self.add_field_parameters(self.INPUT, (
            (self.PANO_ID_FIELD, "Panorama id field of the detections [empty: pano_id]", any_kind),
            (self.COLUMN_FIELD, "Pixel column field of the detections [empty: column]", numeric)))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.PRIOR, self.tr("Map prior (from Build a map prior)"), [QgsProcessing.TypeVectorPoint],
            optional=True))
        self.addParameter(QgsProcessingParameterNumber(
            self.KERNEL_CUTOFF, self.tr("Map-prior kernel cut-off (σ)"), double, DEFAULT_CUTOFF,
            minValue=0.5))
        self.add_field_parameters(self.INPUT, (
            (self.CLASS_FIELD, "Class field [empty: class, when there is one]", any_kind),
            (self.DRIVE_FIELD, "Drive (capture sequence) field [empty: sequence, when there is one]", any_kind)))
        self.add_class_prior_and_noise_parameters()
        self.add_cell_parameters()
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.NODES, self.tr("MRF nodes"), QgsProcessing.TypeVectorPoint))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.SITES, self.tr("Sites"), QgsProcessing.TypeVectorPoint, optional=True,
            createByDefault=False))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.ASSETS, self.tr("Assets"), QgsProcessing.TypeVectorPoint))
        self.add_ellipses_sink()
        for name, text in (("DETECTIONS", "Detections used"), ("SKIPPED", "Detections skipped"),
                           ("NODE_COUNT", "Admissible nodes"), ("POSITIVE_NODES", "Positive nodes"),
                           ("ASSET_COUNT", "Assets"),
                           ("BEARING_SD_ESTIMATED", "Bearing noise estimated from the data (degrees; multiview)"),
                           ("CAMERA_SD_ESTIMATED", "Camera position noise estimated from the data (m; multiview)"),
                           ("DEPTH_SD_ESTIMATED", "Depth noise estimated from the data (fraction; multiview)"),
                           ("DEPTH_SCALE_ESTIMATED", "Scale of the depths estimated from the data (multiview)")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.addOutput(QgsProcessingOutputString("METHOD_USED", self.tr("Method")))
        self.describe_parameters({**ClassesAndNoise.PARAMETER_HELP, **PARAMETER_HELP}, ADVANCED)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        """Read the detections (and the prior), triangulate each class, write the sinks."""
        options = self._mrf_options(parameters, context)
        noise = self.noise_options(parameters, context)
        method = self.method(parameters, context)
        prior_source = self.parameterAsSource(parameters, self.PRIOR, context)
        prior = read_prior(prior_source, context, feedback) if prior_source is not None else None
        det = self._read_detections(parameters, context, feedback)
        per_class = class_priors(prior, self.parameterAsMatrix(parameters, self.CLASS_PRIOR, context),
                                 None if det.classes is None else sorted(set(det.class_labels().tolist())))
        results = None
        if len(det.usable):
            results = self._triangulator(parameters, context, method, feedback)(
                det.lon[det.usable], det.lat[det.usable], det.bearing[det.usable],
                det.depth[det.usable] * self.parameterAsDouble(parameters, self.DEPTH_SCALE, context),
                det.camera_key[det.usable], det.class_labels(), per_class,
                progress_bridge(feedback, 10.0, 80.0), options=options,
                cluster_distance=self.parameterAsDouble(parameters, self.CLUSTER_DISTANCE, context),
                min_views=self.parameterAsInt(parameters, self.MIN_VIEWS, context),
                kernel_cutoff=self.parameterAsDouble(parameters, self.KERNEL_CUTOFF, context), uncertainty=noise,
                method=method, drive=None if det.drive is None else det.drive[det.usable])
            n_cameras = int(camera_index(det.camera_key[det.usable]).max()) + 1
            feedback.pushInfo(f"{len(det.usable)} detection(s) from {n_cameras} camera(s)"
                              + (f", {len(results)} class(es): " + ", ".join(c for c, _, _ in results)
                                 if det.classes is not None else "") + ".")
        else:
            feedback.reportError("There are no usable detections: the outputs are empty.")

        sinks = self._open_sinks(parameters, context, det.crs)
        done = SinkCounts()
        transform = from_wgs84(det.crs, context)
        for cls, idx, result in results or []:
            ids = det.camera_key[det.usable][idx] if det.has_camera_ids else None
            self._write(result, det.fid[idx], ids, None if det.classes is None else cls, sinks, done, transform,
                        feedback)
        for name, style in ((self.NODES, "nodes"), (self.ASSETS, "assets"), (self.ELLIPSES, "ellipses"),
                            (self.SITES, "sites")):
            if name in sinks:
                style_on_load(context, sinks[name][1], style)
        feedback.setProgress(100)
        return {**{name: dest for name, (_, dest, _) in sinks.items()}, "DETECTIONS": len(det.usable),
                "SKIPPED": det.total - len(det.usable), "METHOD_USED": method, "NODE_COUNT": done.nodes,
                "POSITIVE_NODES": done.positive_nodes, "ASSET_COUNT": done.assets, **self._estimates(results)}

    def _triangulator(self, parameters, context, method, feedback):
        """triangulate_by_class, or its tiled form (core.triangulation_tiles) when TILE_SIZE > 0."""
        cells = self.cell_run(parameters, context, feedback)
        if cells is None:
            return triangulate_by_class
        if method != "multiview":
            raise QgsProcessingException("TILE_SIZE needs METHOD multiview: the paper's MRF couples its decisions "
                                         "along chains of shared rays of any length, so cells would not add up to "
                                         "one job's result.")
        return functools.partial(triangulate_by_class_in_cells, **cells)

    def _mrf_options(self, parameters, context):
        """The MRF's options (core.mrf.MRFOptions), checked."""
        max_sep = parameters.get(self.MAX_CAMERA_SEPARATION)
        options = MRFOptions(
            max_distance=self.parameterAsDouble(parameters, self.MAX_DISTANCE, context),
            min_camera_separation=self.parameterAsDouble(parameters, self.MIN_CAMERA_SEPARATION, context),
            max_camera_separation=None if max_sep in (None, "") else
            self.parameterAsDouble(parameters, self.MAX_CAMERA_SEPARATION, context),
            depth_weight=self.parameterAsDouble(parameters, self.DEPTH_WEIGHT, context),
            multiview_weight=self.parameterAsDouble(parameters, self.MULTIVIEW_WEIGHT, context),
            icm_iterations=self.parameterAsInt(parameters, self.ICM_ITERATIONS, context),
            seed=self.parameterAsInt(parameters, self.SEED, context),
        )
        options.validate()
        return options

    def _read_detections(self, parameters, context, feedback):
        """The Detections of INPUT (with CAMERAS: of the panoramas they name), those without a
        class left out where there is a class field."""
        source = self.source_or_raise(parameters, self.INPUT, context)
        cameras_source = self.parameterAsSource(parameters, self.CAMERAS, context)
        i_depth = self.field_index(parameters, context, source, self.DEPTH_FIELD, "depth", False)
        i_class = self.field_index(parameters, context, source, self.CLASS_FIELD, "class", False)
        i_drive, c_drive = self._drive_fields(parameters, context, source, cameras_source)
        feedback.pushInfo("Reading detections…")
        if cameras_source is None:
            det = self._detections_with_bearings(parameters, context, source, i_depth, i_class, i_drive, feedback)
        else:
            det = self._detections_in_panoramas(parameters, context, source, cameras_source, i_depth, i_class,
                                                i_drive, c_drive, feedback)
        if det.drive is not None:
            feedback.pushInfo(f"{len(set(det.drive[det.usable].tolist()))} drive(s): multiview's ellipses take the "
                              "GPS errors to correlate within a drive only.")
        if det.classes is not None:
            missing = np.array([is_null(c) for c in det.classes], bool)[det.usable]
            if missing.any():
                feedback.reportError(f"Skipped {int(missing.sum())} detection(s) whose class is NULL.")
                det.usable, det.fid = det.usable[~missing], det.fid[~missing]
        return det

    def _open_sinks(self, parameters, context, crs):
        """{name: (sink, destination, fields)} of the nodes, sites, assets and ellipses asked for."""
        sinks = {}
        for name, schema, optional, kind in (
                (self.NODES, NODE_FIELDS, False, QgsWkbTypes.Point), (self.SITES, SITE_FIELDS, True, QgsWkbTypes.Point),
                (self.ASSETS, ASSET_FIELDS, False, QgsWkbTypes.Point),
                (self.ELLIPSES, ELLIPSE_FIELDS, True, QgsWkbTypes.Polygon)):
            fields = make_fields(schema)
            sink, dest = self.sink_or_raise(parameters, name, context, fields, kind, crs, optional)
            if sink is not None:
                sinks[name] = (sink, dest, fields)
        return sinks

    @staticmethod
    def _estimates(results):
        """The noise multiview estimated, over the classes weighted by their detections (None each
        without an estimate). The cells of a class share its estimate: it is taken once."""
        per_class = {}
        for name, idx, r in results or []:
            if r.multiview is not None and r.multiview.noise_estimated is not None:
                noise, seen = per_class.setdefault(name, (r.multiview.noise_estimated, []))
                seen.append(idx)
        estimated = [(noise, len(np.unique(np.concatenate(seen)))) for noise, seen in per_class.values()]
        out = {}
        for key, attr in (("BEARING_SD_ESTIMATED", "bearing_sd_deg"), ("CAMERA_SD_ESTIMATED", "camera_sd_m"),
                          ("DEPTH_SD_ESTIMATED", "depth_sd_fraction"), ("DEPTH_SCALE_ESTIMATED", "depth_scale")):
            out[key] = (float(np.average([e.as_dict()[attr] for e, _ in estimated], weights=[n for _, n in estimated]))
                        if estimated else None)
        return out

    def _detections_with_bearings(self, parameters, context, source, i_depth, i_class, i_drive, feedback):
        """Detections as points at their cameras with a bearing field."""
        i_bearing = self.field_index(parameters, context, source, self.BEARING_FIELD, "bearing", True)
        i_camera = self.field_index(parameters, context, source, self.CAMERA_FIELD, "camera id", False)
        table = PointTable(source, context, feedback, (i_bearing, i_depth, i_camera, i_class, i_drive), (0.0, 10.0))
        bearing = table.numbers(i_bearing)
        usable = np.isfinite(bearing)
        if (~usable).any():
            feedback.reportError(
                f"Skipped {int((~usable).sum())} detection(s) whose bearing is NULL or not a number.")
        if table.skipped_geometry:
            feedback.reportError(
                f"Skipped {table.skipped_geometry} detection(s) without a single point geometry.")
        if i_camera >= 0:
            values = table.values(i_camera)
            missing = np.array([is_null(v) for v in values], bool)
            if missing.any():
                feedback.reportError(f"Skipped {int(missing.sum())} detection(s) whose camera id is NULL.")
                usable &= ~missing
            keys = np.array([str(v) for v in values], dtype=object)
        else:
            keys = np.column_stack([table.x, table.y])
        sel = np.flatnonzero(usable)
        return Detections(table.lon, table.lat, bearing, table.numbers(i_depth), keys, i_camera >= 0,
                          self._classes(table, i_class), sel, table.fid[sel], len(table) + table.skipped_geometry,
                          source.sourceCrs(), table.drives(i_drive))

    def _drive_fields(self, parameters, context, source, cameras_source):
        """(index in the detections, index in the cameras) of DRIVE_FIELD: the detections' field,
        else with CAMERAS the cameras'; -1 where not read. A name given and in neither is an error."""
        if cameras_source is None:
            return self.field_index(parameters, context, source, self.DRIVE_FIELD, "drive", False), -1
        default = self.DEFAULT_FIELDS[self.DRIVE_FIELD]
        name = self.parameterAsString(parameters, self.DRIVE_FIELD, context) or default
        i_drive, c_drive = source.fields().lookupField(name), cameras_source.fields().lookupField(name)
        if i_drive < 0 and c_drive < 0 and name != default:
            raise QgsProcessingException(f"Neither the detections nor the cameras have the drive field '{name}'.")
        return i_drive, -1 if i_drive >= 0 else c_drive

    def _detections_in_panoramas(self, parameters, context, source, cameras_source, i_depth, i_class, i_drive,
                                 c_drive, feedback):
        """Detections that name a panorama and a pixel column: the ray starts at the camera of
        the CAMERAS layer and its bearing comes from that camera's (corrected) heading, so a
        heading correction turns the rays. The drive: the detections' DRIVE_FIELD, else the
        cameras' field of that name."""
        i_pano = self.field_index(parameters, context, source, self.PANO_ID_FIELD, "panorama id", True)
        i_column = self.field_index(parameters, context, source, self.COLUMN_FIELD, "pixel column", True)
        cam_fields = cameras_source.fields()
        c_pano, c_heading, c_width = (cam_fields.lookupField(n) for n in ("pano_id", "heading", "width"))
        c_image = cam_fields.lookupField("image")
        if c_pano < 0 or c_heading < 0 or (c_width < 0 and c_image < 0):
            raise QgsProcessingException(
                "The cameras layer needs pano_id, heading and width (or image) fields, as written by "
                "Import panoramas and Correct camera positions and headings.")
        cams = PointTable(cameras_source, context, feedback, (c_pano, c_heading, c_width, c_image, c_drive), (0.0, 3.0))
        widths = cams.numbers(c_width) if c_width >= 0 else np.full(len(cams), np.nan)
        images = cams.values(c_image) if c_image >= 0 else [None] * len(cams)
        for k in np.flatnonzero(~np.isfinite(widths)):
            try:
                widths[k] = read_image_metadata(str(images[k])).width
            except (MetadataError, OSError, TypeError):
                pass
        camera = {str(p): k for k, p in enumerate(cams.values(c_pano))}
        table = PointTable(source, context, feedback, (i_pano, i_column, i_depth, i_class, i_drive), (3.0, 10.0),
                           geometry=False)
        index = np.array([camera.get(str(v), -1) for v in table.values(i_pano)], np.int64)
        column = table.numbers(i_column)
        heading = cams.numbers(c_heading)
        found = index >= 0
        if (~found).any():
            feedback.reportError(f"Skipped {int((~found).sum())} detection(s) whose pano_id is not in the cameras layer.")
        k = np.where(found, index, 0)
        usable = found & np.isfinite(column) & np.isfinite(heading[k]) & np.isfinite(widths[k])
        if (found & ~usable).any():
            feedback.reportError(f"Skipped {int((found & ~usable).sum())} detection(s) without a column, or "
                                 "whose camera has no heading or width.")
        bearing = np.where(usable, column_to_bearing(np.where(usable, column, 0.0), np.where(usable, widths[k], 1.0),
                                                     np.where(usable, heading[k], 0.0)), np.nan)
        keys = np.array([str(v) for v in table.values(i_pano)], dtype=object)
        sel = np.flatnonzero(usable)
        camera_drive = cams.drives(c_drive)
        drive = table.drives(i_drive) if i_drive >= 0 else None if camera_drive is None else camera_drive[k]
        return Detections(cams.lon[k], cams.lat[k], bearing, table.numbers(i_depth), keys, True,
                          self._classes(table, i_class), sel, table.fid[sel], len(table), cameras_source.sourceCrs(),
                          drive)

    @staticmethod
    def _classes(table, i_class):
        return None if i_class < 0 else np.array(table.values(i_class), dtype=object)

    @staticmethod
    def _write(result, fid, camera_ids, asset_class, sinks, done, transform, feedback):
        """Write one class's nodes, sites, assets (and ellipses) after those already written
        (a SinkCounts, updated)."""
        nodes, sites, objects, refinement = result.nodes, result.sites, result.objects, result.refinement
        label = f"{asset_class}: " if asset_class is not None else ""
        if result.multiview is None:
            feedback.pushInfo(f"{label}{len(nodes)} admissible node(s), {int(result.labels.sum())} positive, "
                              f"{len(objects)} asset(s); energy {result.energy_history[0]:.2f} → "
                              f"{result.energy_history[-1]:.2f}.")
        else:
            mv = result.multiview
            for line in mv.log:
                feedback.pushInfo(f"{label}{line}.")
            used = mv.noise_used.as_dict()
            feedback.pushInfo(f"{label}{len(mv.candidate_a)} candidate intersection(s), {mv.rounds} greedy round(s), "
                              f"{len(objects)} asset(s) from {int(objects.n_sites.sum())} ray(s) (noise used: "
                              f"bearing {used['bearing_sd_deg']:.2f}°, camera {used['camera_sd_m']:.2f} m, "
                              f"depth {used['depth_sd_fraction']:.0%}); {len(nodes)} node(s) (one per asset).")
        if refinement is not None and len(objects):
            feedback.pushInfo(f"{label}map prior: mean shift {refinement.shift_m.mean():.2f} m, "
                              f"{int(refinement.zero_weight.sum())} asset(s) with all site weights 0.")
        n0, s0, a0 = done.nodes, done.sites, done.assets
        asset_id = lambda k: None if k < 0 else a0 + k + 1  # noqa: E731
        sink, _, fields = sinks[TriangulateAlgorithm.NODES]
        rows = zip(range(n0 + 1, n0 + len(nodes) + 1), fid[nodes.ray_a].tolist(), fid[nodes.ray_b].tolist(),
                   nodes.dist_a.tolist(), nodes.dist_b.tolist(), result.labels.tolist(),
                   [asset_id(c) for c in result.node_object.tolist()])
        write_points(sink, fields, *result.nodes_lonlat(), rows, transform, feedback, (80.0, 97.0))
        frame, rays = result.frame, result.rays
        if TriangulateAlgorithm.SITES in sinks:
            sink, _, fields = sinks[TriangulateAlgorithm.SITES]
            cameras = (camera_ids[sites.ray] if camera_ids is not None else sites.camera).tolist()
            weights = [None] * len(sites) if refinement is None else \
                [None if w != w else w for w in refinement.site_weight.tolist()]
            lon, lat = result.sites_lonlat()
            bearing = compass_from_grid(frame, lon, lat, np.degrees(np.arctan2(rays.dx[sites.ray], rays.dy[sites.ray])))
            depth = [None if not d > 0 else d for d in rays.depth[sites.ray].tolist()]
            rows = zip(range(s0 + 1, s0 + len(sites) + 1), fid[sites.ray].tolist(), [str(c) for c in cameras],
                       sites.n_nodes.tolist(), [asset_id(c) for c in objects.site_object.tolist()], weights,
                       [asset_class] * len(sites), bearing.tolist(), result.site_ranges().tolist(), depth)
            write_points(sink, fields, lon, lat, rows, transform, feedback, (97.0, 99.0))
        sink, _, fields = sinks[TriangulateAlgorithm.ASSETS]
        lon, lat = result.objects_lonlat()
        unc = result.uncertainty
        orientation = compass_from_grid(frame, lon, lat, unc.orientation_deg) % 180.0
        ids = np.arange(a0 + 1, a0 + len(objects) + 1)
        rows = asset_rows(ids, objects.n_views, objects.n_sites, objects.spread_m, refinement, asset_class, unc,
                          orientation, None if result.multiview is None else result.multiview.residual)
        write_points(sink, fields, lon, lat, rows, transform, feedback, (99.0, 100.0))
        if TriangulateAlgorithm.ELLIPSES in sinks:
            sink, _, fields = sinks[TriangulateAlgorithm.ELLIPSES]
            write_ellipses(sink, fields, frame, *result.objects_xy(), unc, ids, asset_class, orientation, transform,
                           feedback)
        done.nodes, done.sites, done.assets = n0 + len(nodes), s0 + len(sites), a0 + len(objects)
        done.positive_nodes += int(result.labels.sum())
