#!/usr/bin/python3
"""A QGIS project (.qgz) of the demo's GeoPackage: every layer styled with
resources/styles, one group per camera correction (R and τ shown, the others hidden), the
inputs and the OSM context below, in Irish Transverse Mercator, zoomed on the street.

Usage: make_project.py GEOPACKAGE HEATMAP.tif PROJECT.qgz (run with QGIS's Python). Paths in
the project are relative, so the output folder can be moved or zipped as a whole.
"""
import os
import sys
from pathlib import Path

STYLES = Path(__file__).resolve().parents[1] / "resources" / "styles"
#: Table-name prefix → style (first match wins).
STYLE_OF = (("cameras_raw", "cameras_raw"), ("cameras_", "cameras"), ("corrections_", "corrections"),
            ("nodes_", "nodes"), ("assets_", "assets"), ("ellipses_", "ellipses"), ("ground_truth", "ground_truth"),
            ("osm_roads", "osm_roads"), ("osm_buildings", "osm_buildings"), ("osm_prior", "prior"),
            ("detections", "detections"), ("views", "views"), ("sites_", "sites"), ("matches_", "matches"))
#: Group name and table suffix, top to bottom; the first group is visible.
GROUPS = (("R and τ corrected", "rtau"), ("τ (position) corrected", "tau"), ("No correction", "none"))
PROJECT_CRS = "EPSG:2157"  # Irish Transverse Mercator


def style_for(table):
    """The resources/styles QML of a demo table, or None (attribute tables)."""
    for prefix, style in STYLE_OF:
        if table.startswith(prefix):
            return STYLES / f"{style}.qml"
    return None


def gpkg_tables(gpkg):
    from osgeo import ogr

    ds = ogr.Open(str(gpkg))
    return [ds.GetLayerByIndex(i).GetName() for i in range(ds.GetLayerCount())]


def build(gpkg, heatmap, project_path):
    from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsProject, QgsRasterLayer,
                           QgsRectangle, QgsReferencedRectangle, QgsVectorLayer)

    gpkg, heatmap, project_path = Path(gpkg).resolve(), Path(heatmap).resolve(), Path(project_path).resolve()
    project = QgsProject.instance()
    project.clear()
    project.setCrs(QgsCoordinateReferenceSystem(PROJECT_CRS))
    project.setEllipsoid("EPSG:7030")  # WGS 84
    project.setTitle("Street Asset Geotagger demo: Moss Street, Dublin")
    root = project.layerTreeRoot()
    tables = gpkg_tables(gpkg)

    def vector(table, group):
        layer = QgsVectorLayer(f"{gpkg}|layername={table}", table, "ogr")
        if not layer.isValid():
            raise RuntimeError(f"{gpkg}: table {table} does not load")
        style = style_for(table)
        if style is not None:
            msg, ok = layer.loadNamedStyle(str(style))
            if not ok:
                raise RuntimeError(f"{style}: {msg}")
        project.addMapLayer(layer, False)
        group.addLayer(layer)
        return layer

    order = ("assets_evidence_", "assets_osm_", "ellipses_", "assets_", "nodes_", "corrections_", "cameras_")
    for k, (name, suffix) in enumerate(GROUPS):
        group = root.addGroup(name)
        for prefix in order:
            if f"{prefix}{suffix}" in tables:
                vector(f"{prefix}{suffix}", group)
        metrics = [t for t in tables if t.startswith("metrics_") and t.endswith(f"_{suffix}")]
        for t in sorted(metrics):
            vector(t, group)
        group.setItemVisibilityChecked(k == 0)
        group.setExpanded(k == 0)
    context = root.addGroup("Inputs and OpenStreetMap")
    extent_layers = []
    for table in ("ground_truth", "detections", "views", "cameras_raw", "osm_prior", "osm_roads", "osm_buildings"):
        if table in tables:
            layer = vector(table, context)
            if table in ("ground_truth", "cameras_raw"):
                extent_layers.append(layer)
            if table in ("osm_prior", "views", "detections"):  # there to inspect, off to keep the map legible
                context.findLayer(layer.id()).setItemVisibilityChecked(False)
    heat = QgsRasterLayer(str(heatmap), "osm_prior_heatmap")
    if not heat.isValid():
        raise RuntimeError(f"{heatmap} does not load")
    heat.loadNamedStyle(str(STYLES / "prior_heatmap.qml"))
    project.addMapLayer(heat, False)
    context.addLayer(heat)

    extent = QgsRectangle()
    extent.setMinimal()
    for layer in extent_layers:
        to_project = QgsCoordinateTransform(layer.crs(), project.crs(), project)
        extent.combineExtentWith(to_project.transformBoundingBox(layer.extent()))
    extent.grow(30.0)
    project.viewSettings().setDefaultViewExtent(QgsReferencedRectangle(extent, project.crs()))
    if not project.write(str(project_path)):
        raise RuntimeError(f"{project_path}: {project.error()}")
    return project_path


def main(argv):
    if len(argv) != 4:
        sys.exit(__doc__.split("\n\n")[1])
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from qgis.core import QgsApplication

    app = QgsApplication([], False)
    app.initQgis()
    path = build(*argv[1:])
    print(f"QGIS project: {path}")
    app.exitQgis()


if __name__ == "__main__":
    main(sys.argv)
