"""Run inside real QGIS desktop (qgis --code): after start-up, look for the geotagger provider
in the Processing toolbox, save a screenshot with the toolbox filtered on it, write what was
found to $GEOTAGGER_DESKTOP_OUT/result.json, and quit."""
import json
import os

from qgis.core import QgsApplication
from qgis.PyQt.QtCore import QModelIndex, QTimer
from qgis.utils import active_plugins, iface, plugins

OUT = os.environ["GEOTAGGER_DESKTOP_OUT"]


def toolbox_algorithms(toolbox):
    tree = toolbox.algorithmTree
    tree.setFilterString("geotagger")
    tree.expandAll()
    model = tree.model()
    found = []

    def walk(parent):
        for row in range(model.rowCount(parent)):
            index = model.index(row, 0, parent)
            alg = tree.algorithmForIndex(index)
            if alg is not None:
                found.append(alg.id())
            walk(index)

    walk(QModelIndex())
    return sorted(set(found))


def check():
    result = {"active": "street_asset_geotagger" in active_plugins}
    provider = QgsApplication.processingRegistry().providerById("geotagger")
    result["provider"] = provider is not None
    try:
        toolbox = plugins["processing"].toolbox
        toolbox.setVisible(True)
        toolbox.raise_()
        result["toolbox"] = toolbox_algorithms(toolbox)
    except Exception as exc:  # noqa: BLE001 (reported to the test)
        result["toolbox_error"] = repr(exc)
    result["install_action"] = [a.text() for a in iface.pluginMenu().actions()
                                if "Street Asset Geotagger" in a.text()]
    result["install_items"] = [b.text() for a in iface.pluginMenu().actions() if a.menu()
                               for b in a.menu().actions()]
    window = iface.mainWindow()
    window.resize(1280, 800)
    QgsApplication.processEvents()
    result["screenshot"] = window.grab().save(os.path.join(OUT, "qgis_desktop_toolbox.png"))
    with open(os.path.join(OUT, "result.json"), "w") as f:
        json.dump(result, f)
    QgsApplication.exit(0)


QTimer.singleShot(3000, check)
