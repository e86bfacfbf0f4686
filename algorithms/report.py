"""geotagger:report: one self-contained, interactive HTML file that shows a geotagging run."""
import json
import os

import numpy as np
from qgis.core import (
    QgsCoordinateTransform,
    QgsFeatureRequest,
    QgsGeometry,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterLayer,
    QgsProviderRegistry,
    QgsRectangle,
    QgsWkbTypes,
)

from ..core.evidence import read_index
from ..core.geodesy import LocalFrame
from ..core.progress import Cancelled
from ..core.report import Assets, ReportData, heat_png, render_html
from .base import GeotaggerAlgorithm
from .layers import WGS84, PointTable, is_blank, is_null

HELP = """Writes an interactive HTML report of a geotagging run: one self-contained file, readable offline in any browser, without QGIS.

A map of the raw and corrected cameras, the assets with their 95 % ellipses, evidence crops and rays, and the ground truth with its matches; below it Table 1, the metrics within THRESHOLD, the error CDF, precision and recall against the threshold, the correction histograms and a per-asset table.

Every input but ASSETS is optional. Output: OUTPUT, the HTML file.

Values from the inputs are shown as text, never run; the page loads nothing from elsewhere (a Content-Security-Policy forbids it).
"""

#: Asset fields beyond the standard ones shown when an asset layer has them (issue 12's and evidence's).
EXTRA_FIELDS = ("n_sites", "n_rays", "residual", "residual_m", "prior_shift_m", "spread_m")
#: How far around the assets and cameras the roads and buildings are drawn (m).
CONTEXT_MARGIN_M = 80.0


class ReportAlgorithm(GeotaggerAlgorithm):
    NAME = "report"
    DISPLAY_NAME = "Report (HTML)"
    GROUP = "Evaluation"
    HELP = HELP

    RAW_CAMERAS = "RAW_CAMERAS"
    CAMERAS = "CAMERAS"
    ASSETS = "ASSETS"
    SITES = "SITES"
    GROUND_TRUTH = "GROUND_TRUTH"
    ROADS = "ROADS"
    BUILDINGS = "BUILDINGS"
    HEATMAP = "HEATMAP"
    TABLE1 = "TABLE1"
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
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.SITES, self.tr("Sites (the assets' rays)"), point, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.ROADS, self.tr("Roads (lines)"), [QgsProcessing.TypeVectorLine], optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.BUILDINGS, self.tr("Buildings (polygons)"), [QgsProcessing.TypeVectorPolygon], optional=True))
        self.addParameter(QgsProcessingParameterFile(
            self.TABLE1, self.tr("Table 1 (JSON rows)"), extension="json", optional=True))
        self.addParameter(QgsProcessingParameterFileDestination(
            self.OUTPUT, self.tr("Report"), "HTML files (*.html)"))
        self.describe_parameters({
            self.ASSETS: "The assets to show, each with its uncertainty and, from Image evidence of assets, its crops.",
            self.RAW_CAMERAS: "The cameras as their metadata put them.",
            self.CAMERAS: "The corrected cameras: shown with their shift from the raw ones.",
            self.GROUND_TRUTH: "Where the objects really are: the report then scores the assets.",
            self.HEATMAP: "The map prior's heat map W(x), drawn under the assets.",
            self.THRESHOLD: "A predicted and a true object farther apart than this are never matched.",
            self.SITES: "The assets' rays, drawn when an asset is clicked.",
            self.ROADS: "Road lines drawn as context.",
            self.BUILDINGS: "Building polygons drawn as context.",
            self.TABLE1: "Rows of the paper's Table 1 (a JSON list, as the demo writes it), shown as a table.",
            self.OUTPUT: "One self-contained HTML page (no remote load).",
        })

    def _table(self, parameters, name, context, feedback, fields=()):
        """(PointTable, {field: index}) of an optional point source; (None, {}) when not given."""
        source = self.parameterAsSource(parameters, name, context)
        if source is None:
            return None, {}
        indices = {f: source.fields().lookupField(f) for f in fields}
        table = PointTable(source, context, feedback, tuple(i for i in indices.values() if i >= 0))
        return table, indices

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self.parameterAsSource(parameters, self.ASSETS, context) is None:
            raise QgsProcessingException(self.invalidSourceError(parameters, self.ASSETS))
        read = {}
        for name, fields in ((self.ASSETS, ("asset_id", "class", "n_views", "confidence", "sd_major_m", "sd_minor_m",
                                            "orientation_deg", "shift_m", "evidence") + EXTRA_FIELDS),
                             (self.SITES, ("cluster_id", "bearing", "range_m")),
                             (self.RAW_CAMERAS, ("pano_id",)),
                             (self.CAMERAS, ("pano_id", "shift_m", "heading_delta_deg")),
                             (self.GROUND_TRUTH, ())):
            read[name] = self._table(parameters, name, context, feedback, fields)
        assets_t, a_f = read[self.ASSETS]
        sites, s_f = read[self.SITES]
        raw, raw_f = read[self.RAW_CAMERAS]
        cams, cam_f = read[self.CAMERAS]
        truth, _ = read[self.GROUND_TRUTH]

        data = ReportData(assets=self._assets(parameters, context, assets_t, a_f, feedback),
                          threshold=self.parameterAsDouble(parameters, self.THRESHOLD, context))
        if raw is not None and len(raw):
            data.raw_cameras = (raw.lon, raw.lat, self._texts(raw, raw_f.get("pano_id", -1)))
        if cams is not None and len(cams):
            data.corrected_cameras = (cams.lon, cams.lat, self._texts(cams, cam_f.get("pano_id", -1)))
            data.shift_m = cams.numbers(cam_f["shift_m"])
            data.heading_delta_deg = cams.numbers(cam_f["heading_delta_deg"])
            if data.raw_cameras is not None and raw_f["pano_id"] >= 0 and cam_f["pano_id"] >= 0:
                order = {str(p): k for k, p in enumerate(data.raw_cameras[2])}
                pairs = [(order[str(p)], k) for k, p in enumerate(data.corrected_cameras[2]) if str(p) in order]
                if pairs:
                    r, c = np.array(pairs).T
                    data.raw_cameras = (raw.lon[r], raw.lat[r], [data.raw_cameras[2][i] for i in r])
                    data.corrected_cameras = (cams.lon[c], cams.lat[c], [data.corrected_cameras[2][i] for i in c])
                    data.shift_m, data.heading_delta_deg = data.shift_m[c], data.heading_delta_deg[c]
                    data.paired = True
        if truth is not None and len(truth):
            data.truth = (truth.lon, truth.lat)
        if sites is not None and len(sites) and s_f["cluster_id"] >= 0 and s_f["bearing"] >= 0 \
                and s_f["range_m"] >= 0:
            data.rays = self._rays(sites, s_f)
        if feedback.isCanceled():
            raise Cancelled()

        lon = np.concatenate([t.lon for t in (assets_t, raw, cams, truth) if t is not None and len(t)] or [[]])
        lat = np.concatenate([t.lat for t in (assets_t, raw, cams, truth) if t is not None and len(t)] or [[]])
        ok = np.isfinite(lon) & np.isfinite(lat)
        if ok.any():
            box = self._extent(lon[ok], lat[ok])
            for name, kind in ((self.ROADS, "lines"), (self.BUILDINGS, "polygons")):
                source = self.parameterAsSource(parameters, name, context)
                if source is not None:
                    shapes = self._shapes(source, box, kind, context, feedback)
                    setattr(data, "roads" if kind == "lines" else "buildings", shapes)
        heat = self.parameterAsRasterLayer(parameters, self.HEATMAP, context)
        if heat is not None:
            data.heat = self._heat(heat)
        table1 = self.parameterAsFile(parameters, self.TABLE1, context)
        if table1:
            try:
                with open(table1, encoding="utf-8") as f:
                    rows = json.load(f)
                data.table1 = rows.get("rows", []) if isinstance(rows, dict) else list(rows)
            except (OSError, ValueError, AttributeError) as exc:
                raise QgsProcessingException(f"TABLE1 {table1}: not a JSON file of rows ({exc}).") from exc
        if feedback.isCanceled():
            raise Cancelled()
        path = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        with open(path, "w", encoding="utf-8") as f:
            f.write(render_html(data))
        n_crops = sum(len(c) for c in data.assets.crops)
        feedback.pushInfo(f"Report written to {path} ({len(data.assets)} assets, {n_crops} evidence crops).")
        return {self.OUTPUT: path}

    @staticmethod
    def _texts(table, index):
        return [None] * len(table) if index < 0 else [None if is_null(v) else str(v) for v in table.values(index)]

    def _assets(self, parameters, context, table, f, feedback):
        num = lambda name: table.numbers(f[name]) if f.get(name, -1) >= 0 else None  # noqa: E731
        ids = num("asset_id")
        ids = np.arange(1, len(table) + 1) if ids is None else np.where(np.isfinite(ids), ids, -1).astype(np.int64)
        assets = Assets(lon=table.lon, lat=table.lat, asset_id=ids,
                        asset_class=self._texts(table, f["class"]) if f["class"] >= 0 else None,
                        n_views=num("n_views"), confidence=num("confidence"), sd_major_m=num("sd_major_m"),
                        sd_minor_m=num("sd_minor_m"), orientation_deg=num("orientation_deg"), shift_m=num("shift_m"),
                        extra={n: num(n) for n in EXTRA_FIELDS if f.get(n, -1) >= 0})
        assets.crops = [[] for _ in range(len(table))]
        if f["evidence"] < 0:
            return assets
        layer = self.parameterAsVectorLayer(parameters, self.ASSETS, context)
        base = None
        if layer is not None:
            parts = QgsProviderRegistry.instance().decodeUri(layer.providerType(), layer.source())
            if parts.get("path"):
                base = os.path.dirname(os.path.abspath(parts["path"]))
        captions, missing = {}, 0
        for k, value in enumerate(table.values(f["evidence"])):
            if is_blank(value):
                continue
            for crop in str(value).split(";"):
                path = crop if os.path.isabs(crop) or base is None else os.path.join(base, crop)
                try:
                    with open(path, "rb") as fh:
                        jpeg = fh.read()
                except OSError:
                    missing += 1
                    continue
                folder = os.path.dirname(path)
                if folder not in captions:
                    captions[folder] = read_index(folder)
                support = captions[folder].get(int(ids[k]), {}).get(os.path.basename(path))
                assets.crops[k].append((jpeg, self._caption(support, os.path.basename(path))))
        if missing:
            feedback.reportError(f"{missing} evidence crop(s) named in the assets' evidence field are not there.")
        return assets

    @staticmethod
    def _caption(support, name):
        if not support:
            return name
        parts = [f"panorama {support.get('pano_id')}" if support.get("pano_id") is not None else None,
                 f"view {support.get('view')}" if support.get("view") is not None else None,
                 f"score {support['score']:.2f}" if support.get("score") is not None else None,
                 f"residual {support['residual_m']:.2f} m" if support.get("residual_m") is not None else None,
                 os.path.basename(str(support.get("image"))) if support.get("image") else None]
        return " · ".join(p for p in parts if p)

    @staticmethod
    def _rays(sites, f):
        """asset_id → the rays of its sites, from the camera to 3 m past the site (WGS84)."""
        cluster, bearing, rng = (sites.numbers(f[n]) for n in ("cluster_id", "bearing", "range_m"))
        ok = np.isfinite(cluster) & np.isfinite(bearing) & np.isfinite(rng)
        if not ok.any():
            return {}
        frame = LocalFrame.around(sites.lon[ok], sites.lat[ok])
        x, y = frame.to_local(sites.lon[ok], sites.lat[ok])
        dx, dy = frame.bearing_to_direction(bearing[ok], sites.lon[ok], sites.lat[ok])
        r = rng[ok]
        lon0, lat0 = frame.to_lonlat(x - r * dx, y - r * dy)
        lon1, lat1 = frame.to_lonlat(x + 3.0 * dx, y + 3.0 * dy)
        rays = {}
        for c, a, b, p, q in zip(cluster[ok].astype(np.int64).tolist(), lon0.tolist(), lat0.tolist(),
                                 lon1.tolist(), lat1.tolist()):
            rays.setdefault(c, []).append(((a, b), (p, q)))
        return rays

    @staticmethod
    def _extent(lon, lat):
        frame = LocalFrame.around(lon, lat)
        x, y = frame.to_local(lon, lat)
        m = CONTEXT_MARGIN_M
        blon, blat = frame.to_lonlat([x.min() - m, x.max() + m], [y.min() - m, y.max() + m])
        return QgsRectangle(float(blon[0]), float(blat[0]), float(blon[1]), float(blat[1]))

    @staticmethod
    def _shapes(source, box, kind, context, feedback):
        """Lines ([[(lon, lat)]]) or polygons ([[ring]]) of a source within box (WGS84)."""
        to_wgs = QgsCoordinateTransform(source.sourceCrs(), WGS84, context.transformContext())
        request = QgsFeatureRequest().setNoAttributes()
        try:
            request.setFilterRect(to_wgs.transformBoundingBox(box, QgsCoordinateTransform.ReverseTransform))
        except Exception:  # noqa: BLE001 (a transform that fails on the box: read every feature)
            pass
        shapes = []
        for n, feature in enumerate(source.getFeatures(request)):
            if n % 500 == 0 and feedback.isCanceled():
                raise Cancelled()
            geom = QgsGeometry(feature.geometry())
            if geom.isNull() or geom.transform(to_wgs) != 0:
                continue
            geom = geom.clipped(box)
            if geom.isEmpty():
                continue
            if kind == "lines" and geom.type() == QgsWkbTypes.LineGeometry:
                parts = geom.asMultiPolyline() if geom.isMultipart() else [geom.asPolyline()]
                shapes.extend([[(p.x(), p.y()) for p in part] for part in parts if len(part) > 1])
            elif kind == "polygons" and geom.type() == QgsWkbTypes.PolygonGeometry:
                polys = geom.asMultiPolygon() if geom.isMultipart() else [geom.asPolygon()]
                shapes.extend([[[(p.x(), p.y()) for p in ring] for ring in poly] for poly in polys if poly])
        return shapes

    @staticmethod
    def _heat(layer, max_cells=800):
        """The heat map warped to Web Mercator (the map's projection) as a PNG and its WGS84
        bounds, or None when GDAL cannot read it."""
        from osgeo import gdal, osr

        ds = gdal.Open(layer.source())
        if ds is None:
            return None
        step = max(1, int(np.ceil(max(ds.RasterXSize, ds.RasterYSize) / max_cells)))
        warped = gdal.Warp("", ds, format="MEM", dstSRS="EPSG:3857", dstNodata=np.nan,
                           width=max(1, ds.RasterXSize // step), height=max(1, ds.RasterYSize // step))
        if warped is None:
            return None
        w = warped.GetRasterBand(1).ReadAsArray().astype(float)
        gt = warped.GetGeoTransform()
        x0, y1 = gt[0], gt[3]
        x1, y0 = x0 + gt[1] * warped.RasterXSize, y1 + gt[5] * warped.RasterYSize
        merc, wgs = osr.SpatialReference(), osr.SpatialReference()
        merc.ImportFromEPSG(3857)
        wgs.ImportFromEPSG(4326)
        wgs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
        to_wgs = osr.CoordinateTransformation(merc, wgs)
        west, south, _ = to_wgs.TransformPoint(x0, y0)
        east, north, _ = to_wgs.TransformPoint(x1, y1)
        return heat_png(w), (south, west, north, east)
