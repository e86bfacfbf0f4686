"""geotagger:refineassets: objects moved to the probable places of a map prior."""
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
from ..core.geodesy import LocalFrame
from ..core.map_prior import DEFAULT_CUTOFF, MapPrior, refine_objects
from .base import GeotaggerAlgorithm, run_core, style_on_load
from .layers import PointTable, from_wgs84, make_fields, read_prior, write_points
from .schemas import ASSET_FIELDS, ASSETS_HELP, asset_rows

HELP = """Moves geotagged objects away from improbable places (a road's centre line, a building's wall) with a map prior, as in the paper's context-aware refinement.

Inputs
- SITES: the Sites output of "Geotag objects from detections" (geotagger:triangulate): one point per ray with active MRF nodes, with cluster_id (the asset it belongs to; sites with NULL are ignored) and camera.
- PRIOR: the map-prior nodes of "Build a map prior" (geotagger:mapprior), each with its sigma_m.
- KERNEL_CUTOFF (4): prior nodes farther than this many σ from a site are ignored.

Each site x gets the weight W(x) = 1 − min(1, Σ exp(−|x − μ|²/2σ²)) over the nearby prior nodes μ, and each asset is placed at the W-weighted mean of its sites. An asset whose sites all have W = 0 is neither lost nor moved: it keeps the plain mean and zero_weight is true.

Output ASSETS, in the sites' CRS: """ + ASSETS_HELP + """. The same as triangulate with a PRIOR gives in one step.
"""


class RefineAssetsAlgorithm(GeotaggerAlgorithm):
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
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.ASSETS, self.tr("Refined assets"), QgsProcessing.TypeVectorPoint))
        for name, text in (("ASSET_COUNT", "Assets"), ("MEAN_SHIFT_M", "Mean shift (m)"),
                           ("ZERO_WEIGHT_COUNT", "Assets whose sites all had weight 0")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        source = self.source_or_raise(parameters, self.SITES, context)
        fields = source.fields()
        missing = [f for f in ("cluster_id", "camera") if fields.lookupField(f) < 0]
        if missing:
            raise QgsProcessingException(
                f"The sites layer has no {' or '.join(missing)} field: use the Sites output of "
                "geotagger:triangulate.")
        i_cluster, i_camera = fields.lookupField("cluster_id"), fields.lookupField("camera")
        sites = PointTable(source, context, feedback, (i_cluster, i_camera), (0.0, 30.0))
        if sites.cancelled:
            return {}
        prior = read_prior(self.source_or_raise(parameters, self.PRIOR, context), context, feedback)
        if prior is None:
            return {}
        cutoff = self.parameterAsDouble(parameters, self.KERNEL_CUTOFF, context)

        cluster = sites.numbers(i_cluster)
        keep = np.isfinite(cluster)
        if not keep.any():
            feedback.reportError("No site belongs to an asset (every cluster_id is NULL): no assets.")
        ids, obj = np.unique(cluster[keep].astype(np.int64), return_inverse=True)
        camera = np.array([str(v) for v in sites.values(i_camera)], dtype=object)[keep]
        lon, lat = sites.lon[keep], sites.lat[keep]

        out_fields = make_fields(ASSET_FIELDS)
        sink, dest = self.parameterAsSink(parameters, self.ASSETS, context, out_fields,
                                          QgsWkbTypes.Point, sites.crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, self.ASSETS))
        outputs = {self.ASSETS: dest, "ASSET_COUNT": len(ids), "MEAN_SHIFT_M": None, "ZERO_WEIGHT_COUNT": 0}
        if not len(ids):
            return outputs

        frame = LocalFrame.around(lon, lat)
        x, y = frame.to_local(lon, lat)
        _, _, n_sites, n_views, spread = cluster_summary(x, y, obj, camera, len(ids))
        map_prior = MapPrior(*frame.to_local(prior[0], prior[1]), prior[2])
        refinement = run_core(feedback, refine_objects, map_prior, x, y, obj, len(ids), cutoff)
        rows = asset_rows(ids, n_views, n_sites, spread, refinement)
        if not write_points(sink, out_fields, *frame.to_lonlat(refinement.x, refinement.y), rows,
                            from_wgs84(sites.crs, context), feedback, (60.0, 100.0)):
            return {}
        style_on_load(context, dest, "assets")
        outputs.update(MEAN_SHIFT_M=float(refinement.shift_m.mean()),
                       ZERO_WEIGHT_COUNT=int(refinement.zero_weight.sum()))
        feedback.pushInfo(f"{len(ids)} asset(s) refined: mean shift {outputs['MEAN_SHIFT_M']:.2f} m, "
                          f"{outputs['ZERO_WEIGHT_COUNT']} with all site weights 0.")
        return outputs
