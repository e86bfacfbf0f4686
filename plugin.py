"""The QGIS plugin object: registers the Processing provider; works with iface None
(qgis_process, tests). In QGIS desktop it also offers to install the pinned Python packages
that QGIS does not ship (pycolmap, opencv) into the QGIS profile, where a plugin upgrade leaves
them, in a background task with progress and cancel."""
from qgis.core import Qgis, QgsApplication, QgsMessageLog, QgsTask

from . import dependencies

MENU = "Street Asset Geotagger"
INSTALL_ACTION = "Install Python dependencies…"


class StreetAssetGeotaggerPlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None
        self.install_action = None
        self.install_task = None
        dependencies.use_profile(QgsApplication.qgisSettingsDirPath())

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
        from qgis.PyQt.QtWidgets import QMessageBox

        from .compat import qt_enum

        window = self.iface.mainWindow()
        missing = dependencies.missing()
        if not missing:
            QMessageBox.information(window, MENU, "All the optional Python packages are installed.")
            return
        if self.install_task is not None:
            QMessageBox.information(window, MENU, "The installation is already running (see the task bar).")
            return
        target = dependencies.install_target()
        command = dependencies.install_command(target)
        text = ("Missing: " + ", ".join(f"{m} (for {purpose})" for m, _, purpose in missing) +
                f"\n\nThis will run pip to install, hash-checked and without their dependencies (QGIS's own "
                f"numpy, scipy and GDAL stay in charge):\n  {', '.join(dependencies.pinned_requirements())}\n\n"
                f"into your QGIS profile, where upgrading the plugin leaves them:\n  {target}\n\n"
                f"Command:\n  {' '.join(command)}")
        yes, no = (qt_enum(QMessageBox, "StandardButton", b) for b in ("Yes", "No"))
        if QMessageBox.question(window, MENU, text, yes | no) != yes:
            return
        self.install_task = InstallTask(target, on_finished=self._installed)
        QgsApplication.taskManager().addTask(self.install_task)

    def _installed(self, task):
        from qgis.PyQt.QtWidgets import QMessageBox

        self.install_task = None
        if self.iface is None:
            return
        window = self.iface.mainWindow()
        if task.result.cancelled:
            QMessageBox.information(window, MENU, "The installation was cancelled.")
        elif task.result.returncode == 0 and not dependencies.missing():
            QMessageBox.information(window, MENU, f"Installed into {task.target}.")
        else:
            QMessageBox.warning(window, MENU, f"pip failed ({task.result.returncode}):\n{task.result.output[-2000:]}")

    def unload(self):
        if self.install_action is not None:
            self.iface.removePluginMenu(MENU, self.install_action)
            self.install_action = None
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None


class InstallTask(QgsTask):
    """pip in QGIS's task manager, off the GUI thread: progress from pip's output, cancel ends it."""

    def __init__(self, target, requirements=None, on_finished=None):
        super().__init__(INSTALL_ACTION.rstrip("…"), QgsTask.CanCancel)
        self.target, self.requirements, self.on_finished = target, requirements, on_finished
        self.result = None
        self._expected = max(1, len(dependencies.pinned_requirements(requirements)))

    def run(self):
        seen = []

        def on_line(line):
            QgsMessageLog.logMessage(line, MENU, Qgis.Info)
            if line.startswith(("Collecting", "Processing")):
                seen.append(line)
                self.setProgress(min(90.0, 90.0 * len(seen) / self._expected))

        self.result = dependencies.install(self.target, self.requirements, on_line=on_line,
                                           is_cancelled=self.isCanceled)
        self.setProgress(100.0)
        return self.result.returncode == 0 and not self.result.cancelled

    def finished(self, ok):
        if self.result is None:  # cancelled before it started
            self.result = dependencies.InstallResult(-1, "", cancelled=True)
        if self.on_finished:
            self.on_finished(self)
