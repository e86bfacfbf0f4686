"""Where the plugin finds its Python dependencies, and clear errors when one is missing.

numpy, scipy and pyproj come with QGIS (Debian packages, OSGeo4W, the macOS bundle) and must
not be shadowed: Debian's scipy and GDAL are built against its numpy 1.24. The heavy optional
packages (pycolmap, opencv) are installed without their dependencies into a folder of the
plugin's own, which is *appended* to sys.path so it never takes precedence over QGIS's
packages. No qgis import: core code and tests use this module too.
"""
import importlib
import os
import sys

PLUGIN_DIR = os.path.dirname(os.path.abspath(__file__))
#: Environment variable that points at an extra folder of dependencies.
VENDOR_ENV = "GEOTAGGER_DEPS"


def vendor_dirs():
    """Folders searched for vendored packages, most specific first."""
    tag = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    dirs = []
    if os.environ.get(VENDOR_ENV):
        dirs.append(os.environ[VENDOR_ENV])
    dirs.append(os.path.join(PLUGIN_DIR, ".deps", tag))
    return dirs


def add_vendor_paths():
    for d in vendor_dirs():
        if os.path.isdir(d) and d not in sys.path:
            sys.path.append(d)


class MissingDependency(ImportError):
    pass


#: import name → (pip requirement, what needs it)
OPTIONAL = {
    "pycolmap": ("pycolmap==4.2.1", "Structure from Motion (camera correction)"),
    "cv2": ("opencv-python-headless==4.10.0.84", "panorama splitting"),
}


def require(module):
    """Import an optional dependency, or raise MissingDependency saying how to install it."""
    add_vendor_paths()
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        requirement, purpose = OPTIONAL.get(module, (module, "this algorithm"))
        target = vendor_dirs()[-1]
        raise MissingDependency(
            f"The Python package '{module}' is needed for {purpose} but cannot be imported "
            f"({exc}). Install it for QGIS's Python without its dependencies, e.g.\n"
            f"  {sys.executable if 'python' in os.path.basename(sys.executable) else 'python3'} "
            f"-m pip install --no-deps --target '{target}' {requirement}\n"
            f"or run 'make deps' in the plugin's folder."
        ) from exc
