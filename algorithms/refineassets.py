"""geotagger:refineassets: objects moved to the probable places of a map prior."""
from dataclasses import dataclass

import numpy as np
from qgis.core import (
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterNumber,
    QgsWkbTypes,
)

from ..core.clustering import cluster_summary
from ..core.geodesy import LocalFrame, compass_from_grid
from ..core.map_prior import DEFAULT_CUTOFF, class_priors
from ..core.refinement import Sites, refine_by_class
from ..core.refinement_tiles import refine_by_class_in_cells
from ..core.uncertainty import object_uncertainty
from .base import ClassesAndNoise, GeotaggerAlgorithm, progress_bridge, style_on_load
from .layers import PointTable, from_wgs84, make_fields, read_prior, write_ellipses, write_points
from .schemas import ASSET_FIELDS, ELLIPSE_FIELDS, asset_rows

HELP = """Moves geotagged objects away from improbable places (a road's centre line, a building's wall) with a map prior, as in the paper's context-aware refinement.

Give the SITES of a triangulate run and the PRIOR of Build a map prior. Triangulate with a PRIOR does the same in one step; this step applies another prior or method to a run.

METHOD multiview moves each asset as far as the prior moves the least-squares fit of its rays; paper places it at the prior-weighted mean of its sites. CLASS_PRIOR gives each class its own kinds of prior nodes.

Outputs: ASSETS (triangulate's fields, with shift_m, weight_sum, zero_weight and the uncertainty at the new place) and ELLIPSES (optional: the 95 % error ellipses).
"""

#: Each parameter's own help: what it is and why one would change it.
PARAMETER_HELP = {
    "SITES": "The Sites output of Geotag objects from detections: the rays of the assets.",
    "PRIOR": "The map-prior nodes of Build a map prior (roads and walls, each with its σ).",
    "KERNEL_CUTOFF": "Prior nodes farther than this many σ from a site are ignored (speed, not accuracy).",
    "METHOD": "multiview: the prior moves each asset's least-squares position on its rays; paper: the W-weighted "
              "mean of its sites.",
    "ASSETS": "The assets moved off roads and walls, with their uncertainty.",
}


@dataclass
class SiteLayer:
    """The sites of the assets as read (WGS84), each with its asset (cluster_id), camera, class
    and, with has_rays, its ray's bearing, range and depth (NaN where unknown)."""

    lon: np.ndarray
    lat: np.ndarray
    cluster: np.ndarray
    camera: np.ndarray
    site_class: np.ndarray
    has_rays: bool
    bearing: np.ndarray
    range_m: np.ndarray
    depth: np.ndarray
    crs: object


class RefineAssetsAlgorithm(ClassesAndNoise, GeotaggerAlgorithm):
    NAME = "refineassets"
    DISPLAY_NAME = "Refine object positions with a map prior"
    GROUP = "Map prior"
    HELP = HELP

    SITES = "SITES"
    PRIOR = "PRIOR"
    KERNEL_CUTOFF = "KERNEL_CUTOFF"
    ASSETS = "ASSETS"

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.SITES, self.tr("Sites (from Geotag objects from detections)"),
            [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.PRIOR, self.tr("Map prior (from Build a map prior)"), [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterNumber(
            self.KERNEL_CUTOFF, self.tr("Kernel cut-off (σ)"), QgsProcessingParameterNumber.Double,
            DEFAULT_CUTOFF, minValue=0.5))
        self.add_method_parameter()
        self.add_class_prior_and_noise_parameters()
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.ASSETS, self.tr("Refined assets"), QgsProcessing.TypeVectorPoint))
        self.add_ellipses_sink()
        self.add_cell_parameters()
        for name, text in (("ASSET_COUNT", "Assets"), ("MEAN_SHIFT_M", "Mean shift (m)"),
                           ("ZERO_WEIGHT_COUNT", "Assets whose sites all had weight 0")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.describe_parameters({**ClassesAndNoise.PARAMETER_HELP, **PARAMETER_HELP},
                                 (self.KERNEL_CUTOFF, self.TILE_SIZE, self.SCHEDULER))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        """Read the sites and the prior, refine each class's assets (core.refinement), write them."""
        sites = self._read_sites(parameters, context, feedback)
        prior = read_prior(self.source_or_raise(parameters, self.PRIOR, context), context, feedback)
        noise = self.noise_options(parameters, context)
        method = self.method(parameters, context)
        if method == "multiview" and not sites.has_rays:
            feedback.reportError("The sites have no bearing and range_m fields (older triangulate output): "
                                 "the paper's weighted mean is used.")
            method = "paper"
        ids, obj = np.unique(sites.cluster.astype(np.int64), return_inverse=True)

        out_fields = make_fields(ASSET_FIELDS)
        sink, dest = self.sink_or_raise(parameters, self.ASSETS, context, out_fields, QgsWkbTypes.Point, sites.crs)
        e_fields = make_fields(ELLIPSE_FIELDS)
        e_sink, e_dest = self.sink_or_raise(parameters, self.ELLIPSES, context, e_fields, QgsWkbTypes.Polygon,
                                            sites.crs, optional=True)
        outputs = {self.ASSETS: dest, "ASSET_COUNT": len(ids), "MEAN_SHIFT_M": None, "ZERO_WEIGHT_COUNT": 0}
        if e_sink is not None:
            outputs[self.ELLIPSES] = e_dest
        if not len(ids):
            return outputs

        frame = LocalFrame.around(sites.lon, sites.lat)
        x, y = frame.to_local(sites.lon, sites.lat)
        mean_x, mean_y, n_sites, n_views, spread = cluster_summary(x, y, obj, sites.camera, len(ids))
        # the class of an asset: that of its sites (triangulate never mixes them)
        asset_class = np.full(len(ids), None, dtype=object)
        asset_class[obj] = sites.site_class
        names = sorted({c for c in asset_class.tolist() if c is not None})
        priors = class_priors(prior, self.parameterAsMatrix(parameters, self.CLASS_PRIOR, context),
                              names + ([None] if any(c is None for c in asset_class.tolist()) else []))
        site_data = Sites(x, y, obj, sites.camera)
        if sites.has_rays:
            site_data.dx, site_data.dy = frame.bearing_to_direction(sites.bearing, sites.lon, sites.lat)
            site_data.range_m, site_data.depth = sites.range_m, sites.depth
        # every class has prior nodes here: the prior is required and class_priors rejects kinds it lacks
        cutoff = self.parameterAsDouble(parameters, self.KERNEL_CUTOFF, context)
        cells = self.cell_run(parameters, context, feedback)
        if cells is None:
            refinement, residual = refine_by_class(site_data, asset_class.tolist(), priors, mean_x, mean_y, frame,
                                                   method, noise, cutoff)
        else:
            refinement, residual = refine_by_class_in_cells(site_data, asset_class.tolist(), priors, mean_x, mean_y,
                                                            frame, method, noise, cutoff,
                                                            progress=progress_bridge(feedback, 30.0, 60.0), **cells)
        out_lon, out_lat = frame.to_lonlat(refinement.x, refinement.y)
        unc = orientation = None
        if sites.has_rays:
            unc = object_uncertainty(refinement.x, refinement.y, x, y, site_data.dx, site_data.dy, sites.range_m,
                                     sites.depth, obj, n_views, noise)
            orientation = compass_from_grid(frame, out_lon, out_lat, unc.orientation_deg) % 180.0
        elif e_sink is not None:
            feedback.reportError("The sites have no bearing and range_m fields (older triangulate output): "
                                 "no uncertainty, no ellipses.")
        rows = asset_rows(ids, n_views, n_sites, spread, refinement, asset_class.tolist(), unc, orientation, residual)
        transform = from_wgs84(sites.crs, context)
        write_points(sink, out_fields, out_lon, out_lat, rows, transform, feedback, (60.0, 95.0))
        if e_sink is not None and unc is not None:
            write_ellipses(e_sink, e_fields, frame, refinement.x, refinement.y, unc, ids, asset_class.tolist(),
                           orientation, transform, feedback)
        style_on_load(context, dest, "assets")
        if e_sink is not None:
            style_on_load(context, e_dest, "ellipses")
        outputs.update(MEAN_SHIFT_M=float(refinement.shift_m.mean()), ZERO_WEIGHT_COUNT=int(refinement.zero_weight.sum()))
        feedback.pushInfo(f"{len(ids)} asset(s) refined ({method}): mean shift {outputs['MEAN_SHIFT_M']:.2f} m, "
                          f"{outputs['ZERO_WEIGHT_COUNT']} with all site weights 0.")
        return outputs

    def _read_sites(self, parameters, context, feedback):
        """The SiteLayer of SITES: the sites that belong to an asset (cluster_id not NULL)."""
        source = self.source_or_raise(parameters, self.SITES, context)
        fields = source.fields()
        missing = [f for f in ("cluster_id", "camera") if fields.lookupField(f) < 0]
        if missing:
            raise QgsProcessingException(
                f"The sites layer has no {' or '.join(missing)} field: use the Sites output of "
                "geotagger:triangulate.")
        idx = {n: fields.lookupField(n) for n in ("cluster_id", "camera", "class", "bearing", "range_m", "depth")}
        table = PointTable(source, context, feedback, tuple(i for i in idx.values() if i >= 0), (0.0, 30.0))
        cluster = table.numbers(idx["cluster_id"])
        keep = np.isfinite(cluster)
        if not keep.any():
            feedback.reportError("No site belongs to an asset (every cluster_id is NULL): no assets.")
        site_class = table.texts(idx["class"])
        return SiteLayer(
            lon=table.lon[keep], lat=table.lat[keep], cluster=cluster[keep],
            camera=np.array([str(v) for v in table.values(idx["camera"])], dtype=object)[keep],
            site_class=site_class[keep], has_rays=all(idx[n] >= 0 for n in ("bearing", "range_m")),
            bearing=table.numbers(idx["bearing"])[keep], range_m=table.numbers(idx["range_m"])[keep],
            depth=table.numbers(idx["depth"])[keep], crs=table.crs)
