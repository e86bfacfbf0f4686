"""Running the plugin's algorithms through the real `qgis_process`, with a private QGIS
profile so that nothing is changed in the user's own: used by the demo and the tests.

No qgis import: this drives the qgis_process binary as a user would.
"""
import json
import os
import shutil
import subprocess
from pathlib import Path

PLUGIN = "street_asset_geotagger"
#: The folder this package was imported from (kept unresolved: it may be a link named PLUGIN).
PACKAGE_DIR = Path(os.path.abspath(__file__)).parent.parent


def find_qgis_process():
    """qgis_process.bin first: Debian 12's qgis_process wrapper passes --noversioncheck,
    which QGIS 3.22's qgis_process rejects."""
    for name in ("qgis_process.bin", "qgis_process"):
        path = shutil.which(name)
        if path:
            return path
    raise FileNotFoundError("qgis_process was not found: install QGIS (apt-get install qgis)")


class QgisProcess:
    """qgis_process with a private profile in `workdir`, the plugin on QGIS_PLUGINPATH and
    enabled. `plugins` is a folder holding the plugin as a folder named PLUGIN; by default the
    one this package was imported from."""

    def __init__(self, workdir, executable=None, plugins=None):
        self.executable = executable or find_qgis_process()
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        plugins = Path(plugins) if plugins else PACKAGE_DIR.parent
        if not (plugins / PLUGIN / "metadata.txt").is_file():
            raise RuntimeError(f"{plugins} holds no plugin folder named {PLUGIN}: import the plugin from such a "
                               "folder (tools/bootstrap.py makes one for a checkout) or pass `plugins`")
        self.env = dict(os.environ)
        self.env.update(
            QT_QPA_PLATFORM="offscreen",
            QGIS_CUSTOM_CONFIG_PATH=str(self.workdir / "config"),
            QGIS_PLUGINPATH=str(plugins),
            XDG_RUNTIME_DIR=str(self.workdir / "runtime"),
        )
        (self.workdir / "runtime").mkdir(mode=0o700, exist_ok=True)
        proc = self._call(["plugins", "enable", PLUGIN], check=False)
        if proc.returncode != 0 and "already enabled" not in proc.stdout + proc.stderr:
            raise RuntimeError(f"qgis_process could not enable {PLUGIN}:\n{proc.stdout}\n{proc.stderr}")

    def _call(self, args, check=True):
        proc = subprocess.run([self.executable, *args], env=self.env, capture_output=True,
                              text=True, stdin=subprocess.DEVNULL)
        if check and proc.returncode != 0:
            raise RuntimeError(
                f"qgis_process {' '.join(args)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        return proc

    def run(self, algorithm, check=True, **parameters):
        """Run an algorithm with --json; returns the parsed JSON (results, log, inputs)."""
        args = ["--json", "run", algorithm, "--"]
        args += [f"{key}={value}" for key, value in parameters.items()]
        proc = self._call(args, check=check)
        if proc.returncode != 0:
            return {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr}
        out = proc.stdout
        return json.loads(out[out.index("{"):])

    def list_algorithms(self):
        return self._call(["list"]).stdout


def start_qgis():
    """A headless QgsApplication with Processing and this plugin loaded as qgis_process loads
    it (iface None), in this process: for scripts and tests. Returns (app, plugin); keep both."""
    import sys

    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from qgis.core import QgsApplication

    app = QgsApplication([], False)
    app.initQgis()
    processing_plugins = os.path.join(QgsApplication.pkgDataPath(), "python", "plugins")  # QGIS's own
    if processing_plugins not in sys.path:
        sys.path.append(processing_plugins)
    from processing.core.Processing import Processing

    Processing.initialize()
    from .. import classFactory

    plugin = classFactory(None)
    plugin.initProcessing()
    return app, plugin


def gpkg_layer(path, table):
    """A Processing destination that writes `table` into the GeoPackage at `path`, spelled as
    the plugin spells it (algorithms.layers.gpkg_table; imported here, when first needed, so
    that this module stays free of qgis for scripts that only drive qgis_process)."""
    from ..algorithms.layers import gpkg_table

    return gpkg_table(path, table)
