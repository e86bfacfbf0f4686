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


def python_executable():
    """The Python interpreter QGIS runs on (sys.executable is QGIS itself in the desktop)."""
    name = os.path.basename(sys.executable).lower()
    if name.startswith("python"):
        return sys.executable
    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    for candidate in (os.path.join(sys.exec_prefix, "bin", f"python{version}"),
                      os.path.join(sys.exec_prefix, "bin", "python3"),
                      os.path.join(sys.exec_prefix, "python.exe"),
                      os.path.join(sys.exec_prefix, "python3.exe")):
        if os.path.isfile(candidate):
            return candidate
    raise FileNotFoundError(f"Cannot find the Python interpreter of this QGIS (looked in {sys.exec_prefix}).")


def requirements_file(version=None, stem="requirements"):
    """The pins for this Python: requirements-pyXY.txt where the plugin has one (3.13: wheels
    built for numpy 2, as Debian 13 / QGIS 3.40 ship), else requirements.txt (3.11, numpy 1.24)."""
    major, minor = (version or sys.version_info)[:2]
    specific = os.path.join(PLUGIN_DIR, f"{stem}-py{major}{minor}.txt")
    return specific if os.path.isfile(specific) else os.path.join(PLUGIN_DIR, f"{stem}.txt")


REQUIREMENTS = requirements_file()


def pinned_requirements(path=REQUIREMENTS):
    """The pinned requirements ("name==version") of a requirements file, comments, line
    continuations and per-requirement options (--hash=sha256:…) dropped."""
    with open(path, encoding="utf-8") as f:
        text = f.read().replace("\\\n", " ")
    words = (line.split("#")[0].split() for line in text.splitlines())
    return [w[0] for w in words if w and not w[0].startswith("-")]


def missing():
    """(import name, requirement, purpose) of each pinned package (requirements.txt) that
    cannot be imported. onnxruntime, for detectobjects only, is not one: users add it if they
    want that algorithm."""
    add_vendor_paths()
    out = []
    pinned = set(pinned_requirements())
    for module, (requirement, purpose) in OPTIONAL.items():
        if requirement not in pinned:
            continue
        try:
            importlib.import_module(module)
        except ImportError:
            out.append((module, requirement, purpose))
    return out


def install_command(target=None, requirements=None):
    """The pip command that installs the pinned packages, without their dependencies (numpy
    and the rest stay QGIS's own), into the plugin's folder."""
    target = target or vendor_dirs()[-1]
    return [python_executable(), "-m", "pip", "install", "--no-deps", "--disable-pip-version-check",
            "--upgrade", "--target", target, *(requirements or pinned_requirements())]


def install(target=None, requirements=None):
    """Run install_command; returns the finished process (returncode, stdout, stderr)."""
    import subprocess

    os.makedirs(target or vendor_dirs()[-1], exist_ok=True)
    proc = subprocess.run(install_command(target, requirements), capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)
    add_vendor_paths()
    importlib.invalidate_caches()
    return proc


class MissingDependency(ImportError):
    pass


#: import name → (pip requirement, what needs it)
OPTIONAL = {
    "pycolmap": ("pycolmap==4.2.1", "Structure from Motion (camera correction)"),
    "cv2": ("opencv-python-headless==4.10.0.84", "panorama splitting"),
    "onnxruntime": ("onnxruntime==1.19.2", "running an ONNX detection model (Detect objects)"),
}


def _python_or_python3():
    try:
        return python_executable()
    except FileNotFoundError:
        return "python3"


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
            f"  {_python_or_python3()} -m pip install --no-deps --target '{target}' {requirement}\n"
            f"or, in QGIS desktop, Plugins ▸ Street Asset Geotagger ▸ Install Python dependencies…, "
            f"or run 'make deps' in the plugin's folder."
        ) from exc
