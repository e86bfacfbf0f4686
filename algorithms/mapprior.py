"""geotagger:mapprior: OpenStreetMap roads and buildings → map-prior nodes (and a heat map)."""
import os
import shutil
from typing import NamedTuple, Optional

import numpy as np
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterCrs,
    QgsProcessingParameterExpression,
    QgsProcessingParameterExtent,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
    QgsProcessingUtils,
    QgsRectangle,
    QgsUnitTypes,
    QgsVectorLayer,
    QgsWkbTypes,
)

from ..core.geodesy import LocalFrame
from ..core.map_prior import DEFAULT_CUTOFF, Grid, MapPrior, dedupe_nodes, heat_grid
from ..core.progress import Cancelled
from ..resources import STYLES
from .base import ChildRunner, GeotaggerAlgorithm, progress_bridge, style_on_load
from .schemas import PRIOR_FIELDS
from .layers import WGS84, from_wgs84, make_fields, transform_arrays, write_points


#: OSM highway values of carriageways that vehicles use (and their _link forms).
ROAD_HIGHWAYS = ("motorway", "trunk", "primary", "secondary", "tertiary", "unclassified",
                 "residential", "service", "living_street", "motorway_link", "trunk_link",
                 "primary_link", "secondary_link", "tertiary_link")
#: The largest heat map written, in cells (a float32 GeoTIFF of 800 MB).
MAX_HEATMAP_CELLS = 200_000_000

HELP = """Builds the map prior of the paper's context-aware refinement: traffic lights, poles and signs stand beside the carriageway, not on its centre line nor on a building's wall.

Give ROADS (lines) and/or BUILDINGS (polygons) in any CRS: an OSM file opened directly, a QuickOSM result, a GeoPackage; left empty, the filters pick OSM carriageways and buildings.

Outputs: PRIOR, nodes every NODE_SPACING metres along the roads and walls (kind = road or building, sigma_m), which triangulate and refineassets take; HEATMAP (optional), a GeoTIFF of the weight W(x) in [0, 1]: 0 on a road centre line or a wall, 1 away from them.

Spacings and σ are true metres whatever the layers' CRS (the work is done in a local metric frame).
"""


def osm_tag(fields, tag):
    """An expression for an OSM tag: its own column, else a key of other_tags (hstore)."""
    names = fields.names()
    if tag in names:
        return f'"{tag}"'
    if "other_tags" in names:
        return f"map_get(hstore_to_map(\"other_tags\"), '{tag}')"
    return None


def default_filter(kind, fields):
    if kind == "road":
        tag = osm_tag(fields, "highway")
        return None if tag is None else f"{tag} IN ({', '.join(repr(v) for v in ROAD_HIGHWAYS)})"
    tag = osm_tag(fields, "building")
    return None if tag is None else f"{tag} IS NOT NULL AND {tag} <> 'no'"


def utm_crs(lon, lat):
    zone = int(np.floor((lon + 180.0) / 6.0)) % 60 + 1
    return QgsCoordinateReferenceSystem(f"EPSG:{32600 + zone if lat >= 0 else 32700 + zone}")

#: Each parameter's own help: what it is and why one would change it.
PARAMETER_HELP = {
    "ROADS": "Road lines (an OSM file's lines layer is enough): objects are kept off carriageways.",
    "ROAD_FILTER": "Which of the lines are roads (an expression); empty: OSM carriageways by their highway tag.",
    "BUILDINGS": "Building polygons (an OSM file's multipolygons layer is enough): objects are kept off walls.",
    "BUILDING_FILTER": "Which of the polygons are buildings (an expression); empty: those whose building tag is set.",
    "EXTENT": "Only the roads and buildings within this extent (faster for a large OSM file).",
    "NODE_SPACING": "The lines and outlines are sampled every this many metres: the prior's nodes.",
    "ROAD_SIGMA": "How far a road's pull reaches (the kernel's σ at each road node).",
    "BUILDING_SIGMA": "How far a wall's pull reaches (the kernel's σ at each building node).",
    "KERNEL_CUTOFF": "Nodes farther than this many σ are ignored in the heat map (speed, not accuracy).",
    "TARGET_CRS": "The CRS of the prior layer; empty: the first input's.",
    "CELL_SIZE": "The heat map's cell size: smaller cells, larger files.",
    "PRIOR": "The prior's nodes (kind, sigma_m): what triangulate and refineassets take.",
    "HEATMAP": "W(x) = 1 − min(1, Σ exp(−|x − μ|²/2σ²)) over the nodes μ, 0 on roads and walls and 1 away from "
               "them, as a GeoTIFF to look at (with a .qml style beside it).",
}


class PriorInput(NamedTuple):
    """A ROADS or BUILDINGS input: its node kind, parameter name, source and filter (None: all)."""

    kind: str
    name: str
    source: object
    expression: Optional[str]


def vertices_xy(layer):
    xs, ys = [], []
    for f in layer.getFeatures():
        p = f.geometry().constGet()
        xs.append(p.x())
        ys.append(p.y())
    return np.asarray(xs, float), np.asarray(ys, float)


def local_crs(frame):
    return QgsCoordinateReferenceSystem.fromProj(frame.proj_string)


class MapPriorAlgorithm(GeotaggerAlgorithm):
    NAME = "mapprior"
    DISPLAY_NAME = "Build a map prior from roads and buildings"
    GROUP = "Map prior"
    HELP = HELP

    ROADS = "ROADS"
    ROAD_FILTER = "ROAD_FILTER"
    BUILDINGS = "BUILDINGS"
    BUILDING_FILTER = "BUILDING_FILTER"
    EXTENT = "EXTENT"
    NODE_SPACING = "NODE_SPACING"
    ROAD_SIGMA = "ROAD_SIGMA"
    BUILDING_SIGMA = "BUILDING_SIGMA"
    KERNEL_CUTOFF = "KERNEL_CUTOFF"
    TARGET_CRS = "TARGET_CRS"
    CELL_SIZE = "CELL_SIZE"
    PRIOR = "PRIOR"
    HEATMAP = "HEATMAP"

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.ROADS, self.tr("Roads (lines)"), [QgsProcessing.TypeVectorLine], optional=True))
        self.addParameter(QgsProcessingParameterExpression(
            self.ROAD_FILTER, self.tr("Road filter [empty: OSM carriageways]"), None, self.ROADS,
            optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.BUILDINGS, self.tr("Buildings (polygons)"), [QgsProcessing.TypeVectorPolygon],
            optional=True))
        self.addParameter(QgsProcessingParameterExpression(
            self.BUILDING_FILTER, self.tr("Building filter [empty: OSM building is set]"), None,
            self.BUILDINGS, optional=True))
        self.addParameter(QgsProcessingParameterExtent(
            self.EXTENT, self.tr("Clip to extent"), optional=True))
        double = QgsProcessingParameterNumber.Double
        self.addParameter(QgsProcessingParameterNumber(
            self.NODE_SPACING, self.tr("Node spacing (m)"), double, 5.0, minValue=0.01))
        self.addParameter(QgsProcessingParameterNumber(
            self.ROAD_SIGMA, self.tr("Road kernel σ (m)"), double, 2.0, minValue=0.001))
        self.addParameter(QgsProcessingParameterNumber(
            self.BUILDING_SIGMA, self.tr("Building kernel σ (m)"), double, 1.0, minValue=0.001))
        self.addParameter(QgsProcessingParameterNumber(
            self.KERNEL_CUTOFF, self.tr("Kernel cut-off (σ)"), double, DEFAULT_CUTOFF, minValue=0.5))
        self.addParameter(QgsProcessingParameterCrs(
            self.TARGET_CRS, self.tr("Output CRS [empty: the first input's]"), optional=True))
        self.addParameter(QgsProcessingParameterNumber(
            self.CELL_SIZE, self.tr("Heat-map cell size (m)"), double, 0.25, minValue=0.01))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.PRIOR, self.tr("Map prior nodes"), QgsProcessing.TypeVectorPoint))
        self.addParameter(QgsProcessingParameterRasterDestination(
            self.HEATMAP, self.tr("Prior heat map W(x)"), optional=True, createByDefault=False))
        for name, text in (("ROAD_NODES", "Road nodes"), ("BUILDING_NODES", "Building nodes")):
            self.addOutput(QgsProcessingOutputNumber(name, self.tr(text)))
        self.describe_parameters(PARAMETER_HELP, (self.NODE_SPACING, self.KERNEL_CUTOFF, self.CELL_SIZE))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        """The roads' and buildings' vertices (child algorithms), written as the prior's nodes,
        then the heat map."""
        inputs = self._inputs(parameters, context, feedback)
        target = self.parameterAsCrs(parameters, self.TARGET_CRS, context)
        if not target.isValid():
            target = inputs[0].source.sourceCrs()
        extent = None
        if parameters.get(self.EXTENT):
            extent = self.parameterAsExtent(parameters, self.EXTENT, context, WGS84)
            if extent.isEmpty():
                raise QgsProcessingException("The extent is empty.")
        heat_dest = self.parameterAsOutputLayer(parameters, self.HEATMAP, context) \
            if parameters.get(self.HEATMAP) else None

        runner = ChildRunner(context, feedback, (4 + (extent is not None)) * len(inputs) + 2)
        frame, x, y, kind = self._nodes(parameters, context, feedback, inputs, extent, runner)
        counts = {k: int((kind == k).sum()) for k in ("road", "building")}
        sigma = {"road": self.parameterAsDouble(parameters, self.ROAD_SIGMA, context),
                 "building": self.parameterAsDouble(parameters, self.BUILDING_SIGMA, context)}
        node_sigma = np.where(kind == "road", sigma["road"], sigma["building"])

        runner.multi.setCurrentStep(runner.step)
        fields = make_fields(PRIOR_FIELDS)
        sink, prior_id = self.sink_or_raise(parameters, self.PRIOR, context, fields, QgsWkbTypes.Point, target)
        lon, lat = frame.to_lonlat(x, y)
        write_points(sink, fields, lon, lat, zip(kind.tolist(), node_sigma.tolist()), from_wgs84(target, context),
                     runner.multi)
        style_on_load(context, prior_id, "prior")
        outputs = {self.PRIOR: prior_id, "ROAD_NODES": counts["road"], "BUILDING_NODES": counts["building"]}
        feedback.pushInfo(f"{counts['road']} road node(s), {counts['building']} building node(s).")

        if heat_dest:
            runner.multi.setCurrentStep(runner.step + 1)
            cutoff = self.parameterAsDouble(parameters, self.KERNEL_CUTOFF, context)
            cell = self.parameterAsDouble(parameters, self.CELL_SIZE, context)
            self._heatmap(heat_dest, lon, lat, node_sigma, cutoff, cell, target, extent, frame, context, runner.multi)
            outputs[self.HEATMAP] = heat_dest
        return outputs

    def _inputs(self, parameters, context, feedback):
        """The PriorInputs given (roads, buildings or both), each with its filter expression."""
        inputs = []
        for kind, name, filt, geometry in (
                ("road", self.ROADS, self.ROAD_FILTER, QgsWkbTypes.LineGeometry),
                ("building", self.BUILDINGS, self.BUILDING_FILTER, QgsWkbTypes.PolygonGeometry)):
            source = self.parameterAsSource(parameters, name, context)
            if source is None:
                continue
            if QgsWkbTypes.geometryType(source.wkbType()) != geometry:
                raise QgsProcessingException(
                    f"{name} must be a {'line' if kind == 'road' else 'polygon'} layer; "
                    f"'{source.sourceName()}' has {QgsWkbTypes.displayString(source.wkbType())} geometries.")
            expression = self.parameterAsExpression(parameters, filt, context) or \
                default_filter(kind, source.fields())
            if expression is None:
                feedback.reportError(
                    f"{name}: no '{'highway' if kind == 'road' else 'building'}' tag (column or "
                    "other_tags): every feature is used.")
            inputs.append(PriorInput(kind, name, source, expression))
        if not inputs:
            raise QgsProcessingException("Give ROADS, BUILDINGS or both: there is nothing to build a prior from.")
        return inputs

    def _nodes(self, parameters, context, feedback, inputs, extent, runner):
        """(frame, x, y, kind) of the prior's nodes: each input filtered (and clipped to the
        extent), reprojected into the local frame, densified and its vertices taken once, by
        child algorithms."""
        def output_of(algorithm, **params):
            return runner.run(algorithm, {**params, "OUTPUT": QgsProcessing.TEMPORARY_OUTPUT})["OUTPUT"]

        selected = []
        for given in inputs:
            layer = parameters[given.name]
            if given.expression:
                layer = output_of("native:extractbyexpression", INPUT=layer, EXPRESSION=given.expression)
            if extent is not None:
                layer = output_of("native:extractbyextent", INPUT=layer, EXTENT=parameters[self.EXTENT], CLIP=True)
            if given.expression or extent is not None:  # a child algorithm's output: a layer held by the context
                layer = QgsProcessingUtils.mapLayerFromString(layer, context)
            selected.append(layer)
        frame = self._frame([(given.source, layer) for given, layer in zip(inputs, selected)], extent, context)
        spacing = self.parameterAsDouble(parameters, self.NODE_SPACING, context)
        xs, ys, kinds = [], [], []
        for given, layer in zip(inputs, selected):
            layer = output_of("native:reprojectlayer", INPUT=layer, TARGET_CRS=local_crs(frame))
            layer = output_of("native:densifygeometriesgivenaninterval", INPUT=layer, INTERVAL=spacing)
            layer = output_of("native:extractvertices", INPUT=layer)
            x, y = vertices_xy(QgsProcessingUtils.mapLayerFromString(layer, context))
            keep = dedupe_nodes(x, y)
            if len(keep) == 0:
                feedback.reportError(f"{given.name}: the filter (and extent) left no features: no {given.kind} nodes.")
            xs.append(x[keep])
            ys.append(y[keep])
            kinds.append(np.full(len(keep), given.kind, dtype=object))
        x, y, kind = np.concatenate(xs), np.concatenate(ys), np.concatenate(kinds)
        if len(x) == 0:
            raise QgsProcessingException(
                "The map prior is empty: the filters (and extent) matched no road or building.")
        return frame, x, y, kind

    def _frame(self, pairs, extent, context):
        """The local metric frame: centred on the extent, else on the selected features.

        The extent of the filtered layer is used when there is one: an OSM file does not
        know its own extent before it has been read.
        """
        if extent is None:
            extent = QgsRectangle()
            for source, layer in pairs:
                if isinstance(layer, QgsVectorLayer):
                    crs, box = layer.crs(), layer.extent()
                else:
                    crs, box = source.sourceCrs(), source.sourceExtent()
                if box.isNull() or not np.isfinite(box.xMinimum()):
                    continue
                transform = QgsCoordinateTransform(crs, WGS84, context.transformContext())
                extent.combineExtentWith(transform.transformBoundingBox(box))
        if extent.isNull():
            raise QgsProcessingException(
                "The map prior is empty: the filters (and extent) matched no road or building.")
        c = extent.center()
        return LocalFrame(lon0=c.x(), lat0=c.y())

    def _heatmap(self, path, lon, lat, node_sigma, cutoff, cell, target, extent, frame, context, feedback):
        from osgeo import gdal, osr

        if target.isGeographic() or target.mapUnits() != QgsUnitTypes.DistanceMeters:
            crs = utm_crs(frame.lon0, frame.lat0)
            feedback.pushInfo(f"The heat map is in {crs.authid()} (a metric CRS for {cell} m cells).")
        else:
            crs = target
        x, y = transform_arrays(from_wgs84(crs, context), lon, lat)
        if extent is not None:
            box = QgsCoordinateTransform(WGS84, crs, context.transformContext()).transformBoundingBox(extent)
            bounds = (box.xMinimum(), box.yMinimum(), box.xMaximum(), box.yMaximum())
        else:  # the nodes' extent and the reach of their kernels
            margin = cutoff * float(node_sigma.max())
            bounds = (x.min() - margin, y.min() - margin, x.max() + margin, y.max() + margin)
        grid = Grid.covering(*bounds, cell)
        if grid.width * grid.height > MAX_HEATMAP_CELLS:
            raise QgsProcessingException(
                f"A heat map of {grid.width} × {grid.height} cells is too large: choose a larger "
                f"cell size or a smaller extent (at most {MAX_HEATMAP_CELLS:,} cells).")
        w = heat_grid(MapPrior(x, y, node_sigma), grid, cutoff, progress_bridge(feedback, 0.0, 80.0))
        if feedback.isCanceled():  # pressed after heat_grid's last progress check: nothing written
            raise Cancelled()
        tmp = path + ".part.tif"
        driver = gdal.GetDriverByName("GTiff")
        ds = driver.Create(tmp, grid.width, grid.height, 1, gdal.GDT_Float32,
                           ["COMPRESS=DEFLATE", "PREDICTOR=3", "TILED=YES", "BIGTIFF=IF_SAFER"])
        ds.SetGeoTransform(grid.geotransform)
        srs = osr.SpatialReference()
        srs.ImportFromWkt(crs.toWkt(QgsCoordinateReferenceSystem.WKT_PREFERRED_GDAL))
        ds.SetProjection(srs.ExportToWkt())
        band = ds.GetRasterBand(1)
        band.SetDescription("W(x): map-prior weight, 0 on roads and walls, 1 away from them")
        band.WriteArray(w)
        band.ComputeStatistics(False)
        ds.FlushCache()
        ds = None
        if feedback.isCanceled():  # during the write: the heat map is not left behind
            os.remove(tmp)
            raise Cancelled()
        os.replace(tmp, path)
        shutil.copyfile(os.path.join(STYLES, "prior_heatmap.qml"), os.path.splitext(path)[0] + ".qml")
        feedback.setProgress(100)
