"""Run inside real QGIS desktop (qgis --code): load $GEOTAGGER_MAPTIP_LAYER (assets with
evidence) with the shipped style (resources/styles/assets.qml), show QGIS's own map tip on its
first asset, read the tip's HTML and images back from the tip's web view, expand the layer's
"Open evidence" action, save a screenshot, write $GEOTAGGER_DESKTOP_OUT/result.json and quit."""
import json
import os

from qgis.core import QgsApplication, QgsExpression, QgsExpressionContext, QgsExpressionContextUtils, QgsProject
from qgis.core import QgsVectorLayer
from qgis.gui import QgsMapTip
from qgis.PyQt.QtCore import QPoint, QTimer, QUrl
from qgis.utils import iface

OUT = os.environ["GEOTAGGER_DESKTOP_OUT"]
import street_asset_geotagger  # noqa: E402  (the plugin as QGIS loaded it from the profile)

STYLE = os.path.join(os.path.dirname(street_asset_geotagger.__file__), "resources", "styles", "assets.qml")
result = {}
state = {}


def write():
    with open(os.path.join(OUT, "result.json"), "w") as f:
        json.dump(result, f)
    QgsApplication.exit(0)


def start():
    try:
        layer = QgsVectorLayer(os.environ["GEOTAGGER_MAPTIP_LAYER"], "assets", "ogr")
        result["valid"] = layer.isValid()
        result["style"] = layer.loadNamedStyle(STYLE)[1]
        QgsProject.instance().addMapLayer(layer)
        canvas = iface.mapCanvas()
        canvas.setDestinationCrs(layer.crs())
        feature = min(layer.getFeatures(), key=lambda f: f["asset_id"])
        point = feature.geometry().asPoint()
        canvas.setExtent(layer.extent().buffered(20.0 if layer.crs().isGeographic() is False else 2e-4))
        canvas.refresh()
        QgsApplication.processEvents()
        ctx = QgsExpressionContext(QgsExpressionContextUtils.globalProjectLayerScopes(layer))
        ctx.setFeature(feature)
        result["template"] = layer.mapTipTemplate()
        result["expanded"] = QgsExpression.replaceExpressionText(layer.mapTipTemplate(), ctx)
        actions = [a for a in layer.actions().actions() if a.shortTitle() == "Open evidence"]
        result["action_url"] = QgsExpression.replaceExpressionText(actions[0].command(), ctx) if actions else None
        result["action_file"] = QUrl(result["action_url"] or "").toLocalFile()
        result["asset_id"] = feature["asset_id"]
        result["n_evidence"] = feature["n_evidence"]
        pixel = canvas.getCoordinateTransform().transform(point)
        tip = QgsMapTip()
        state.update(tip=tip, canvas=canvas)
        tip.showMapTip(layer, point, QPoint(int(pixel.x()), int(pixel.y())), canvas)
    except Exception as exc:  # noqa: BLE001 (reported to the test)
        result["error"] = repr(exc)
        write()
        return
    QTimer.singleShot(2500, inspect)


def inspect():
    try:
        from qgis.PyQt.QtWebKitWidgets import QWebView

        views = [v for v in state["canvas"].findChildren(QWebView)]
        result["web_views"] = len(views)
        if views:
            frame = views[-1].page().mainFrame()
            result["tip_html"] = frame.toHtml()
            result["tip_text"] = frame.toPlainText()
            result["tip_images"] = frame.evaluateJavaScript(
                "(function () { var out = []; for (var i = 0; i < document.images.length; i++) {"
                " var im = document.images[i]; out.push([im.getAttribute('src'), im.complete, im.naturalWidth]); }"
                " return out; })()")
            result["injected"] = frame.evaluateJavaScript(
                "document.querySelectorAll('img[src=\"x\"], [onerror]').length")
        window = iface.mainWindow()
        window.resize(1280, 800)
        QgsApplication.processEvents()
        result["screenshot"] = window.grab().save(os.path.join(OUT, "qgis_map_tip.png"))
    except Exception as exc:  # noqa: BLE001
        result["error"] = repr(exc)
    write()


QTimer.singleShot(3000, start)
