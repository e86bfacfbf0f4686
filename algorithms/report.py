"""geotagger:report: one HTML file (plots embedded) that shows a geotagging run."""
import numpy as np
from qgis.core import (
    QgsCoordinateTransform,
    QgsPointXY,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterLayer,
)

from ..core.geodesy import LocalFrame
from ..core.metrics import evaluate
from ..core.report import ReportData, render_html
from .base import GeotaggerAlgorithm
from .layers import WGS84, PointTable

HELP = """Writes an HTML report of a geotagging run, readable in any browser without QGIS: a map of the raw and corrected cameras with their correction vectors and of the assets against the ground truth over the map prior's heat map, histograms of the position (metres) and heading (degrees) corrections, and the metrics table (precision, recall, F-measure, mean and median error within THRESHOLD metres, as Compare geotagged objects with ground truth computes them). Every input but ASSETS is optional; plots are PNG images embedded in the one HTML file.

Inputs: RAW_CAMERAS (e.g. Import panoramas' output), CAMERAS (Correct camera positions and headings' output: its shift_m and heading_delta_deg fields feed the histograms; raw and corrected cameras are paired by pano_id), ASSETS, GROUND_TRUTH, HEATMAP (Build a map prior's heat map).
"""


class ReportAlgorithm(GeotaggerAlgorithm):
    NAME = "report"
    DISPLAY_NAME = "Report (HTML)"
    GROUP = "Evaluation"
    HELP = HELP

    RAW_CAMERAS = "RAW_CAMERAS"
    CAMERAS = "CAMERAS"
    ASSETS = "ASSETS"
    GROUND_TRUTH = "GROUND_TRUTH"
    HEATMAP = "HEATMAP"
    THRESHOLD = "THRESHOLD"
    OUTPUT = "OUTPUT"

    def initAlgorithm(self, config=None):  # noqa: N802
        point = [QgsProcessing.TypeVectorPoint]
        self.addParameter(QgsProcessingParameterFeatureSource(self.ASSETS, self.tr("Assets"), point))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.RAW_CAMERAS, self.tr("Raw cameras"), point, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.CAMERAS, self.tr("Corrected cameras"), point, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.GROUND_TRUTH, self.tr("Ground truth"), point, optional=True))
        self.addParameter(QgsProcessingParameterRasterLayer(
            self.HEATMAP, self.tr("Map-prior heat map"), optional=True))
        self.addParameter(QgsProcessingParameterNumber(
            self.THRESHOLD, self.tr("Match threshold (m)"), QgsProcessingParameterNumber.Double, 6.0,
            minValue=0.001))
        self.addParameter(QgsProcessingParameterFileDestination(
            self.OUTPUT, self.tr("Report"), "HTML files (*.html)"))

    def _table(self, parameters, name, context, feedback, fields=()):
        source = self.parameterAsSource(parameters, name, context)
        if source is None:
            return None, {}
        indices = {f: source.fields().lookupField(f) for f in fields}
        table = PointTable(source, context, feedback, tuple(i for i in indices.values() if i >= 0))
        return table, indices

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        assets, _ = self._table(parameters, self.ASSETS, context, feedback)
        if assets is None:
            raise QgsProcessingException(self.invalidSourceError(parameters, self.ASSETS))
        raw, raw_f = self._table(parameters, self.RAW_CAMERAS, context, feedback, ("pano_id",))
        cams, cam_f = self._table(parameters, self.CAMERAS, context, feedback,
                                  ("pano_id", "shift_m", "heading_delta_deg"))
        truth, _ = self._table(parameters, self.GROUND_TRUTH, context, feedback)
        lon = np.concatenate([t.lon for t in (assets, raw, cams, truth) if t is not None and len(t)] or [[0.0]])
        lat = np.concatenate([t.lat for t in (assets, raw, cams, truth) if t is not None and len(t)] or [[0.0]])
        frame = LocalFrame.around(lon, lat)

        def xy(table):
            return None if table is None or not len(table) else np.column_stack(frame.to_local(table.lon, table.lat))

        data = ReportData(assets_xy=xy(assets), truth_xy=xy(truth), corrected_xy=xy(cams), raw_xy=xy(raw))
        if cams is not None:
            data.shift_m = cams.numbers(cam_f["shift_m"])
            data.heading_delta_deg = cams.numbers(cam_f["heading_delta_deg"])
            if raw is not None and raw_f["pano_id"] >= 0 and cam_f["pano_id"] >= 0:
                order = {str(p): k for k, p in enumerate(raw.values(raw_f["pano_id"]))}
                pairs = [(order[str(p)], k) for k, p in enumerate(cams.values(cam_f["pano_id"])) if str(p) in order]
                if pairs:
                    r, c = np.array(pairs).T
                    data.raw_xy, data.corrected_xy = data.raw_xy[r], data.corrected_xy[c]
        if truth is not None and len(truth):
            ev = evaluate(assets.lon, assets.lat, truth.lon, truth.lat,
                          self.parameterAsDouble(parameters, self.THRESHOLD, context))
            data.metrics = ev.metrics()
        else:
            data.metrics = {"n_detected": len(assets)}
        heat = self.parameterAsRasterLayer(parameters, self.HEATMAP, context)
        if heat is not None:
            data.heat = self._heat(heat, frame, context)
        path = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        with open(path, "w", encoding="utf-8") as f:
            f.write(render_html(data))
        feedback.pushInfo(f"Report written to {path}")
        return {self.OUTPUT: path}

    @staticmethod
    def _heat(layer, frame, context, max_cells=600):
        """The heat map's cell centres in the local frame (subsampled), and its values."""
        from osgeo import gdal

        ds = gdal.Open(layer.source())
        if ds is None:
            return None
        step = max(1, int(np.ceil(max(ds.RasterXSize, ds.RasterYSize) / max_cells)))
        w = ds.GetRasterBand(1).ReadAsArray()[::step, ::step]
        gt = ds.GetGeoTransform()
        cols = np.arange(0, ds.RasterXSize, step)[: w.shape[1]] + 0.5
        rows = np.arange(0, ds.RasterYSize, step)[: w.shape[0]] + 0.5
        cc, rr = np.meshgrid(cols, rows)
        gx = gt[0] + cc * gt[1] + rr * gt[2]
        gy = gt[3] + cc * gt[4] + rr * gt[5]
        to_wgs = QgsCoordinateTransform(layer.crs(), WGS84, context.transformContext())
        lon = np.empty(gx.size)
        lat = np.empty(gx.size)
        for k, (a, b) in enumerate(zip(gx.ravel().tolist(), gy.ravel().tolist())):
            p = to_wgs.transform(QgsPointXY(a, b))
            lon[k], lat[k] = p.x(), p.y()
        x, y = frame.to_local(lon, lat)
        return x.reshape(w.shape), y.reshape(w.shape), w
