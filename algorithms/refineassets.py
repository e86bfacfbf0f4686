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
from ..core.uncertainty import object_uncertainty
from .base import ClassesAndNoise, GeotaggerAlgorithm, style_on_load
from .layers import PointTable, from_wgs84, is_null, make_fields, read_prior, write_ellipses, write_points
from .schemas import ASSET_FIELDS, ASSETS_HELP, ELLIPSE_FIELDS, asset_rows

HELP = """Moves geotagged objects away from improbable places (a road's centre line, a building's wall) with a map prior, as in the paper's context-aware refinement.

Inputs
- SITES: the Sites output of "Geotag objects from detections" (geotagger:triangulate): one point per ray with active MRF nodes, with cluster_id (the asset it belongs to; sites with NULL are ignored) and camera.
- PRIOR: the map-prior nodes of "Build a map prior" (geotagger:mapprior), each with its sigma_m.
- KERNEL_CUTOFF (4): prior nodes farther than this many σ from a site are ignored.

METHOD multiview (the default): each asset — where triangulate placed it, the point whose feet on its rays its sites are — is moved as far as the map prior moves its least-squares position over its sites' rays (each site gives its ray: the camera at range_m back along bearing, and its depth) when the prior is a term of the same objective, 2·ln(1 + K(p)), K(p) = Σ exp(−|p − μ|²/2σ²) over the nearby prior nodes μ: −2 ln of a prior density ∝ 1/(1 + K), in the χ² units of the rays' residuals under BEARING_SD, CAMERA_SD and DEPTH_SD (as in triangulate), minimised with its gradient. shift_m and prior_shift_m: that move. Needs the sites' bearing and range_m fields (triangulate writes them); without them, paper is used.

METHOD paper: each site x gets the weight W(x) = 1 − min(1, K(x)), and each asset is placed at the W-weighted mean of its sites. An asset whose sites all have W = 0 is neither lost nor moved: it keeps the plain mean and zero_weight is true.

With a class field in the sites (triangulate writes one), each class is refined with its own prior: CLASS_PRIOR (a table of class and node kinds, as in triangulate, e.g. pole | building) chooses the kinds of prior nodes acting on a class; classes not in it use every node.

Uncertainty: with the sites' bearing, range_m and depth fields (triangulate writes them), each refined asset gets its error ellipse at its new position from the geometry of its rays under the noise model BEARING_SD, CAMERA_SD, DEPTH_SD (as in triangulate); ELLIPSES (optional) draws the 95 % ellipses.

Output ASSETS, in the sites' CRS: """ + ASSETS_HELP + """. The same as triangulate with a PRIOR gives in one step.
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
        for name, text in (("ASSET_COUNT", "Assets"), ("MEAN_SHIFT_M", "Mean shift (m)"),
                           ("ZERO_WEIGHT_COUNT", "Assets whose sites all had weight 0")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.describe_parameters({**ClassesAndNoise.PARAMETER_HELP, **PARAMETER_HELP}, (self.KERNEL_CUTOFF,))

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
        refinement, residual = refine_by_class(site_data, asset_class.tolist(), priors, mean_x, mean_y, frame,
                                               method, noise, self.parameterAsDouble(parameters, self.KERNEL_CUTOFF,
                                                                                     context))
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
        site_class = (np.array([None if is_null(v) else str(v) for v in table.values(idx["class"])], dtype=object)
                      if idx["class"] >= 0 else np.full(len(table), None, dtype=object))
        return SiteLayer(
            lon=table.lon[keep], lat=table.lat[keep], cluster=cluster[keep],
            camera=np.array([str(v) for v in table.values(idx["camera"])], dtype=object)[keep],
            site_class=site_class[keep], has_rays=all(idx[n] >= 0 for n in ("bearing", "range_m")),
            bearing=table.numbers(idx["bearing"])[keep], range_m=table.numbers(idx["range_m"])[keep],
            depth=table.numbers(idx["depth"])[keep], crs=table.crs)
