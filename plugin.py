"""The QGIS plugin object: registers the Processing provider; works with iface None
(qgis_process, tests)."""
from qgis.core import QgsApplication

from .dependencies import add_vendor_paths


class StreetAssetGeotaggerPlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None
        add_vendor_paths()

    def initProcessing(self):  # noqa: N802 (QGIS's name)
        if self.provider is None:
            from .provider import GeotaggerProvider

            self.provider = GeotaggerProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802
        self.initProcessing()

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
