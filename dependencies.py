"""Where the plugin finds its Python dependencies, which interpreter runs its worker processes,
and clear errors when a package is missing.

numpy, scipy and pyproj come with QGIS (Debian packages, OSGeo4W, the macOS bundle) and must
not be shadowed: Debian's scipy and GDAL are built against its numpy 1.24. The heavy optional
packages (pycolmap, opencv) are installed without their dependencies into a folder of the
user's QGIS profile (`<profile>/python/dependencies/pythonX.Y`, which survives a plugin upgrade,
unlike the plugin's own folder), or for development into the checkout's `.deps/pythonX.Y`;
those folders are *appended* to sys.path so they never take precedence over QGIS's packages.
No qgis import: core code and tests use this module too (plugin.py tells it the profile).
"""
import importlib
import json
import os
import subprocess
import sys

PLUGIN_DIR = os.path.dirname(os.path.abspath(__file__))
#: Environment variable naming extra folders of dependencies (os.pathsep-separated).
VENDOR_ENV = "GEOTAGGER_DEPS"
PYTHON_TAG = f"python{sys.version_info[0]}.{sys.version_info[1]}"
#: The QGIS profile's folder of dependencies, once plugin.py has said where the profile is.
_profile_dir = None


def use_profile(profile_path):
    """Install into and import from `<profile>/python/dependencies/pythonX.Y` (QGIS's
    QgsApplication.qgisSettingsDirPath()); returns that folder."""
    global _profile_dir
    _profile_dir = os.path.join(profile_path, "python", "dependencies", PYTHON_TAG)
    add_vendor_paths()
    return _profile_dir


def vendor_dirs():
    """Folders searched for vendored packages, most specific first: GEOTAGGER_DEPS, the QGIS
    profile's, the plugin's own .deps (a development checkout)."""
    dirs = [d for d in os.environ.get(VENDOR_ENV, "").split(os.pathsep) if d]
    if _profile_dir:
        dirs.append(_profile_dir)
    dirs.append(os.path.join(PLUGIN_DIR, ".deps", PYTHON_TAG))
    return dirs


def install_target():
    """Where the installer writes: the QGIS profile's folder when known, else the plugin's .deps."""
    return _profile_dir or vendor_dirs()[-1]


def add_vendor_paths():
    for d in vendor_dirs():
        if os.path.isdir(d) and d not in sys.path:
            sys.path.append(d)
            importlib.invalidate_caches()


# ----------------------------------------------------------------------------- the interpreter


def _interpreter_candidates():
    """Where the interpreter of this Python may be. Embedded in QGIS, sys.executable is QGIS
    itself (desktop) or whatever `python3` comes first on PATH (qgis_process: pyenv, conda, a
    venv), so the installation's own layout comes first."""
    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    prefixes = [sys.base_exec_prefix, sys.exec_prefix, sys.base_prefix]
    library = _loaded_libpython()
    if library:  # /usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0 → /usr
        parts = library.split(os.sep)
        if "lib" in parts:
            prefixes.append(os.sep.join(parts[:parts.index("lib")]) or os.sep)
    names = []
    for prefix in dict.fromkeys(prefixes):
        names += [os.path.join(prefix, "bin", f"python{version}"),  # Linux, macOS framework
                  os.path.join(prefix, "bin", "python3"),
                  os.path.join(prefix, "python.exe"),  # Windows, OSGeo4W (apps/Python3X)
                  os.path.join(prefix, "python3.exe")]
    names += [getattr(sys, "_base_executable", ""), sys.executable]
    return [n for n in dict.fromkeys(names) if n and os.path.isfile(n)]


def _loaded_libpython():
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            for line in maps:
                path = line.split()[-1]
                if "libpython" in os.path.basename(path):
                    return path
    except OSError:
        pass
    return None


_interpreter = None


def python_executable():
    """The Python interpreter of the installation QGIS runs on: the first candidate that runs,
    isolated, with this very standard library (not merely a `python3` of the same version)."""
    global _interpreter
    if _interpreter:
        return _interpreter
    stdlib = os.path.dirname(os.__file__)
    tried = []
    for candidate in _interpreter_candidates():
        try:
            proc = subprocess.run([candidate, "-I", "-c", "import os; print(os.path.dirname(os.__file__))"],
                                  capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL,
                                  **no_window())
        except (OSError, subprocess.TimeoutExpired) as exc:
            tried.append(f"{candidate} ({exc})")
            continue
        if proc.returncode == 0 and os.path.normcase(proc.stdout.strip()) == os.path.normcase(stdlib):
            _interpreter = candidate
            return candidate
        tried.append(f"{candidate} ({'exit ' + str(proc.returncode) if proc.returncode else proc.stdout.strip()})")
    raise FileNotFoundError(f"Cannot find the Python interpreter of this QGIS (standard library {stdlib}); tried: "
                            + (", ".join(tried) or "nothing found"))


def no_window():
    """subprocess keyword arguments that keep a console window from opening on Windows."""
    if sys.platform == "win32":
        return {"creationflags": getattr(subprocess, "CREATE_NO_WINDOW", 0x08000000)}
    return {}


#: Run by `python -I -c` (no PYTHONPATH, no user site, no current folder): the plugin's folders
#: first and last on sys.path, then a module as __main__.
_LAUNCHER = ("import json, runpy, sys; paths = json.loads(sys.argv[1]); sys.path[:0] = paths['first']; "
             "sys.path += paths['last']; sys.argv = sys.argv[2:]; "
             "runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)")


def module_command(package_root, module, *args):
    """The command that runs `python -m module args…` on QGIS's own interpreter, isolated from
    the user's environment: only `package_root` (the folder holding the plugin package) and the
    vendored folders are added to the installation's own sys.path."""
    paths = {"first": [package_root], "last": vendor_dirs()}
    return [python_executable(), "-I", "-c", _LAUNCHER, json.dumps(paths), module, *args]


# ----------------------------------------------------------------------------- pins and install


def requirements_file(version=None, stem="requirements"):
    """The pins for this Python: requirements-pyXY.txt where the plugin has one (3.13: wheels
    built for numpy 2, as Debian 13 / QGIS 3.40 ship), else requirements.txt (3.11, numpy 1.24)."""
    major, minor = (version or sys.version_info)[:2]
    specific = os.path.join(PLUGIN_DIR, f"{stem}-py{major}{minor}.txt")
    return specific if os.path.isfile(specific) else os.path.join(PLUGIN_DIR, f"{stem}.txt")


REQUIREMENTS = requirements_file()


def pinned_requirements(path=None):
    """The `name==version` pins of a requirements file (comments, hashes and line
    continuations dropped)."""
    with open(path or requirements_file(), encoding="utf-8") as f:
        text = f.read().replace("\\\n", " ")
    pins = []
    for line in text.splitlines():
        words = line.split("#")[0].split()
        pins += [w for w in words if not w.startswith("--")]
    return pins


def missing():
    """(import name, requirement, purpose) of each pinned package (requirements.txt) that
    cannot be imported. onnxruntime, for detectobjects only, is not one: users add it if they
    want that algorithm."""
    add_vendor_paths()
    out = []
    for module, (distribution, purpose) in OPTIONAL.items():
        requirement = pinned_requirement(distribution)
        if "==" not in requirement:
            continue
        try:
            importlib.import_module(module)
        except ImportError:
            out.append((module, requirement, purpose))
    return out


def pinned_requirement(distribution):
    """`distribution==version` as the running Python's pins say, or the bare name when unpinned."""
    for pin in pinned_requirements():
        if pin.split("==")[0].lower() == distribution.lower():
            return pin
    return distribution


def install_command(target=None, requirements=None):
    """The pip command that installs the pins, hash-checked and without their dependencies
    (numpy and the rest stay QGIS's own), into `target`."""
    return [python_executable(), "-m", "pip", "install", "--no-deps", "--disable-pip-version-check",
            "--no-input", "--upgrade", "--require-hashes", "--target", target or install_target(),
            "-r", requirements or requirements_file()]


class InstallResult:
    def __init__(self, returncode, output, cancelled=False):
        self.returncode, self.output, self.cancelled = returncode, output, cancelled

    @property
    def stderr(self):  # what callers show when pip failed
        return self.output


def install(target=None, requirements=None, on_line=None, is_cancelled=None):
    """Run install_command; `on_line(text)` gets pip's output line by line, `is_cancelled()`
    is polled and ends pip when true. Returns an InstallResult."""
    import threading

    target = target or install_target()
    os.makedirs(target, exist_ok=True)
    proc = subprocess.Popen(install_command(target, requirements), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, **no_window())
    lines = []

    def read():
        for line in proc.stdout:
            lines.append(line)
            if on_line:
                on_line(line.rstrip())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    cancelled = False
    while proc.poll() is None:
        if is_cancelled and is_cancelled():
            proc.kill()
            cancelled = True
            break
        reader.join(0.1)
    proc.wait()
    reader.join(5)
    add_vendor_paths()
    importlib.invalidate_caches()
    return InstallResult(proc.returncode, "".join(lines), cancelled)


class MissingDependency(ImportError):
    pass


#: import name → (pip distribution, what needs it); versions come from the pins.
OPTIONAL = {
    "pycolmap": ("pycolmap", "Structure from Motion (camera correction)"),
    "cv2": ("opencv-python-headless", "panorama splitting"),
    "onnxruntime": ("onnxruntime", "running an ONNX detection model (Detect objects)"),
    "distributed": ("distributed", "running work in tiles on Dask (TILE_LENGTH, TILE_SIZE)"),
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
        distribution, purpose = OPTIONAL.get(module, (module, "this algorithm"))
        requirement = pinned_requirement(distribution)
        target = install_target()
        raise MissingDependency(
            f"The Python package '{module}' is needed for {purpose} but cannot be imported "
            f"({exc}). Install it for QGIS's Python without its dependencies, e.g.\n"
            f"  {_python_or_python3()} -m pip install --no-deps --target '{target}' {requirement}\n"
            f"or, in QGIS desktop, Plugins ▸ Street Asset Geotagger ▸ Install Python dependencies…, "
            f"or run 'make deps' in the plugin's folder."
        ) from exc
