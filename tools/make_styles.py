#!/usr/bin/python3
"""Write resources/styles/*.qml, the styles the algorithms' output layers are loaded with.

Run with QGIS's Python (QT_QPA_PLATFORM=offscreen /usr/bin/python3 tools/make_styles.py): the
styles are built with PyQGIS renderers and saved as QML, so they load in any QGIS ≥ 3.22.
"""
import os
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
STYLES = Path(__file__).resolve().parents[1] / "resources" / "styles"


def load_core_module(name):
    """A module of core/ (pure Python, no QGIS) loaded from its file, without the package."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"geotagger_core_{name}", STYLES.parents[1] / "core" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main():
    from qgis.core import (
        QgsAction, QgsApplication, QgsArrowSymbolLayer, QgsCategorizedSymbolRenderer, QgsFillSymbol, QgsLineSymbol,
        QgsMarkerSymbol, QgsProperty, QgsRendererCategory, QgsSingleSymbolRenderer, QgsSymbolLayer,
        QgsVectorLayer)

    app = QgsApplication([], False)
    app.initQgis()

    def save(layer, name):
        msg, ok = layer.saveNamedStyle(str(STYLES / f"{name}.qml"))
        assert ok, msg

    def marker(color, size, shape="circle", outline="#222222"):
        return QgsMarkerSymbol.createSimple({"name": shape, "color": color, "size": str(size),
                                             "outline_color": outline, "outline_width": "0.2"})

    # cameras: registered (corrected) vs kept raw
    cams = QgsVectorLayer("Point?field=registered:boolean", "cameras", "memory")
    cams.setRenderer(QgsCategorizedSymbolRenderer("registered", [
        QgsRendererCategory(True, marker("#2b6cb0", 2.6), "corrected (registered)"),
        QgsRendererCategory(False, marker("#e53e3e", 2.6, "triangle"), "raw metadata (not registered)")]))
    save(cams, "cameras")

    # raw cameras (the metadata as imported): hollow grey arrows pointing along the heading
    raw = QgsVectorLayer("Point?field=heading:double", "cameras_raw", "memory")
    sym = QgsMarkerSymbol.createSimple({"name": "arrowhead", "color": "0,0,0,0", "outline_color": "#4a5568",
                                        "outline_width": "0.4", "size": "3.2"})
    sym.symbolLayer(0).setDataDefinedProperty(
        QgsSymbolLayer.PropertyAngle, QgsProperty.fromExpression('coalesce("heading", 0)'))
    raw.setRenderer(QgsSingleSymbolRenderer(sym))
    save(raw, "cameras_raw")

    # corrections: an arrow from the raw to the corrected position
    lines = QgsVectorLayer("LineString?field=shift_m:double", "corrections", "memory")
    arrow = QgsArrowSymbolLayer()
    arrow.setIsCurved(False)
    arrow.setArrowWidth(0.4)
    arrow.setArrowStartWidth(0.4)
    arrow.setHeadLength(1.8)
    arrow.setHeadThickness(1.2)
    arrow.setSubSymbol(QgsFillSymbol.createSimple({"color": "#dd6b20", "outline_style": "no"}))
    symbol = QgsLineSymbol()
    symbol.changeSymbolLayer(0, arrow)
    lines.setRenderer(QgsSingleSymbolRenderer(symbol))
    save(lines, "corrections")

    # MRF nodes by label
    nodes = QgsVectorLayer("Point?field=label:integer", "nodes", "memory")
    nodes.setRenderer(QgsCategorizedSymbolRenderer("label", [
        QgsRendererCategory(1, marker("#e53e3e", 1.6, outline="#e53e3e"), "object (label 1)"),
        QgsRendererCategory(0, marker("#a0aec0", 0.8, outline="#a0aec0"), "no object (label 0)")]))
    save(nodes, "nodes")

    # assets sized by the number of views
    assets = QgsVectorLayer("Point?field=n_views:integer", "assets", "memory")
    sym = marker("#38a169", 3.0, "star")
    sym.symbolLayer(0).setDataDefinedProperty(
        QgsSymbolLayer.PropertySize, QgsProperty.fromExpression('2 + 0.6 * min("n_views", 12)'))
    assets.setRenderer(QgsSingleSymbolRenderer(sym))
    # the image evidence (geotagger:evidence): a map tip with the crops, an action opening the asset's page
    evidence = load_core_module("evidence")
    assets.setMapTipTemplate(evidence.map_tip_template())
    assets.setDisplayExpression("'asset ' || \"asset_id\"")
    assets.actions().addAction(QgsAction(
        QgsAction.OpenUrl, "Open the asset's image evidence (the panoramas at its detections)",
        evidence.action_url_expression(), "", False, "Open evidence", {"Feature", "Canvas"}))
    save(assets, "assets")

    # ground truth: hollow black circles
    truth = QgsVectorLayer("Point", "ground_truth", "memory")
    truth.setRenderer(QgsSingleSymbolRenderer(QgsMarkerSymbol.createSimple(
        {"name": "circle", "color": "0,0,0,0", "outline_color": "#000000", "outline_width": "0.5",
         "size": "4"})))
    save(truth, "ground_truth")
    # OpenStreetMap context: roads as grey lines, buildings as a light fill
    roads = QgsVectorLayer("LineString", "osm_roads", "memory")
    roads.setRenderer(QgsSingleSymbolRenderer(QgsLineSymbol.createSimple(
        {"line_color": "#718096", "line_width": "0.5"})))
    save(roads, "osm_roads")
    buildings = QgsVectorLayer("Polygon", "osm_buildings", "memory")
    buildings.setRenderer(QgsSingleSymbolRenderer(QgsFillSymbol.createSimple(
        {"color": "#e2e8f0", "outline_color": "#a0aec0", "outline_width": "0.2"})))
    save(buildings, "osm_buildings")
    # map-prior nodes: small dots, roads and buildings apart
    prior = QgsVectorLayer("Point?field=kind:string", "osm_prior", "memory")
    prior.setRenderer(QgsCategorizedSymbolRenderer("kind", [
        QgsRendererCategory("road", marker("#805ad5", 0.9, outline="#805ad5"), "road node (5 m)"),
        QgsRendererCategory("building", marker("#d69e2e", 0.9, outline="#d69e2e"), "building node (5 m)")]))
    save(prior, "prior")
    # 95 % error ellipses: outline only
    ellipses = QgsVectorLayer("Polygon", "ellipses", "memory")
    ellipses.setRenderer(QgsSingleSymbolRenderer(QgsFillSymbol.createSimple(
        {"color": "56,161,105,40", "outline_color": "#2f855a", "outline_width": "0.3"})))
    save(ellipses, "ellipses")
    # detections: a thin line along each ray's bearing from its camera (what the detector saw)
    dets = QgsVectorLayer("Point?field=bearing:double&field=class:string", "detections", "memory")
    ray = QgsMarkerSymbol.createSimple({"name": "line", "color": "#c05621", "outline_color": "#c05621",
                                        "outline_width": "0.25", "size": "6", "offset": "0,-3"})
    ray.symbolLayer(0).setDataDefinedProperty(
        QgsSymbolLayer.PropertyAngle, QgsProperty.fromExpression('coalesce("bearing", 0)'))
    dets.setRenderer(QgsSingleSymbolRenderer(ray))
    save(dets, "detections")
    # views: small triangles along each view's bearing
    views = QgsVectorLayer("Point?field=bearing:double", "views", "memory")
    tri = QgsMarkerSymbol.createSimple({"name": "triangle", "color": "#90cdf4", "outline_color": "#2c5282",
                                        "outline_width": "0.2", "size": "1.8", "offset": "0,-1.5"})
    tri.symbolLayer(0).setDataDefinedProperty(
        QgsSymbolLayer.PropertyAngle, QgsProperty.fromExpression('coalesce("bearing", 0)'))
    views.setRenderer(QgsSingleSymbolRenderer(tri))
    save(views, "views")
    # sites: one dot per ray with active nodes, grey when its cluster was not kept
    sites = QgsVectorLayer("Point?field=cluster_id:integer", "sites", "memory")
    sites.setRenderer(QgsCategorizedSymbolRenderer("kept", [
        QgsRendererCategory(True, marker("#d53f8c", 1.2, outline="#97266d"), "site of an asset"),
        QgsRendererCategory(False, marker("#cbd5e0", 0.9, outline="#a0aec0"), "site left out")]))
    sites.renderer().setClassAttribute('"cluster_id" IS NOT NULL')
    save(sites, "sites")
    # matches: a dashed line from each asset to the ground truth it was matched with
    matches = QgsVectorLayer("LineString?field=error_m:double", "matches", "memory")
    matches.setRenderer(QgsSingleSymbolRenderer(QgsLineSymbol.createSimple(
        {"line_color": "#2d3748", "line_width": "0.3", "line_style": "dash"})))
    save(matches, "matches")
    print("\n".join(sorted(p.name for p in STYLES.glob("*.qml"))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
