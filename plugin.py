"""The QGIS plugin object: registers the Processing provider; works with iface None
(qgis_process, tests). In QGIS desktop it also offers to install the pinned Python packages
that QGIS does not ship (pycolmap, opencv) into the plugin's own folder."""
from qgis.core import QgsApplication

from .dependencies import add_vendor_paths

MENU = "Street Asset Geotagger"
INSTALL_ACTION = "Install Python dependencies…"


class StreetAssetGeotaggerPlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None
        self.install_action = None
        add_vendor_paths()

    def initProcessing(self):  # noqa: N802 (QGIS's name)
        if self.provider is None:
            from .provider import GeotaggerProvider

            self.provider = GeotaggerProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802
        self.initProcessing()
        if self.iface is not None:
            from qgis.PyQt.QtWidgets import QAction

            self.install_action = QAction(INSTALL_ACTION, self.iface.mainWindow())
            self.install_action.triggered.connect(self.offer_install)
            self.iface.addPluginToMenu(MENU, self.install_action)

    def offer_install(self):
        """Say what is missing, what would be installed and where; install on confirmation."""
        from qgis.PyQt.QtCore import Qt
        from qgis.PyQt.QtWidgets import QApplication, QMessageBox

        from . import dependencies
        from .compat import qt_enum

        window = self.iface.mainWindow()
        missing = dependencies.missing()
        if not missing:
            QMessageBox.information(window, MENU, "All the optional Python packages are installed.")
            return
        target = dependencies.vendor_dirs()[-1]
        command = dependencies.install_command(target)
        text = ("Missing: " + ", ".join(f"{m} (for {purpose})" for m, _, purpose in missing) +
                f"\n\nThis will run pip to install, without their dependencies (QGIS's own numpy, scipy "
                f"and GDAL stay in charge):\n  {', '.join(dependencies.pinned_requirements())}\n\n"
                f"into the plugin's own folder:\n  {target}\n\nCommand:\n  {' '.join(command)}")
        if QMessageBox.question(window, MENU, text) != qt_enum(QMessageBox, "StandardButton", "Yes"):
            return
        QApplication.setOverrideCursor(qt_enum(Qt, "CursorShape", "WaitCursor"))
        try:
            proc = dependencies.install(target)
        finally:
            QApplication.restoreOverrideCursor()
        if proc.returncode == 0 and not dependencies.missing():
            QMessageBox.information(window, MENU, f"Installed into {target}.")
        else:
            QMessageBox.warning(window, MENU, f"pip failed ({proc.returncode}):\n{proc.stderr[-2000:]}")

    def unload(self):
        if self.install_action is not None:
            self.iface.removePluginMenu(MENU, self.install_action)
            self.install_action = None
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
