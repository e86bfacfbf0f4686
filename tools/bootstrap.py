"""The one place that makes this repository importable as the plugin package
`street_asset_geotagger`, for the tests, benchmarks, demo and tools (QGIS itself finds the
plugin in its plugins folder and needs none of this).

The repository's folder can have any name, so a link named like the package is made in
.build/plugins first and only then is that folder put on sys.path: Python remembers a sys.path
entry that did not exist when it was first searched and never looks in it again.

Use from a script:  sys.path.insert(0, str(REPO / "tools")); import bootstrap; bootstrap.import_package()
"""
import importlib
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "street_asset_geotagger"
#: A folder holding only a link named like the package → the repository.
PLUGINS = REPO / ".build" / "plugins"


def plugins_folder():
    """The folder holding `street_asset_geotagger` → the repository, made if needed: for sys.path,
    QGIS_PLUGINPATH or a QGIS profile's plugins folder."""
    PLUGINS.mkdir(parents=True, exist_ok=True)
    link = PLUGINS / PACKAGE
    if link.is_symlink() and link.resolve() != REPO:  # a moved or copied checkout
        link.unlink()
    if not link.is_symlink():
        try:
            link.symlink_to(REPO, target_is_directory=True)
        except FileExistsError:  # made by a process beside this one
            pass
    return PLUGINS


def import_package(dependencies=True):
    """Import and return the package; with `dependencies`, also put the plugin's vendored
    packages (pycolmap, cv2) on sys.path, as the plugin does when QGIS loads it."""
    folder = str(plugins_folder())
    if folder not in sys.path:
        sys.path.insert(0, folder)
        importlib.invalidate_caches()
    package = importlib.import_module(PACKAGE)
    if Path(package.__file__).resolve().parent != REPO:
        raise ImportError(f"{PACKAGE} was imported from {os.path.dirname(package.__file__)}, "
                          f"not from this repository ({REPO})")
    if dependencies:
        importlib.import_module(f"{PACKAGE}.dependencies").add_vendor_paths()
    return package
