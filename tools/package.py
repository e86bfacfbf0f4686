#!/usr/bin/env python3
"""Build the plugin ZIP that QGIS's "Install from ZIP" takes: the package folder
street_asset_geotagger/ with the plugin's code, metadata and resources — no tests, benchmarks,
demo, build folders or caches.

Usage: python3 tools/package.py [OUTPUT.zip]   (default: dist/street_asset_geotagger-<version>.zip)
"""
import configparser
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "street_asset_geotagger"
#: What goes into the ZIP, relative to the repository.
INCLUDE = ("LICENSE", "metadata.txt", "__init__.py", "plugin.py", "provider.py", "compat.py", "dependencies.py",
           "dask_worker.py", "requirements.txt", "requirements-py*.txt", "README.md", "algorithms", "core", "resources")
EXCLUDED_PARTS = {"__pycache__", ".pytest_cache"}
EXCLUDED_SUFFIXES = {".pyc", ".pyo"}


def version():
    meta = configparser.ConfigParser()
    meta.read(REPO / "metadata.txt")
    return meta["general"]["version"]


def files():
    for pattern in INCLUDE:  # a name or a glob pattern
        candidates = []
        for path in sorted(REPO.glob(pattern)):
            candidates += [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        for p in candidates:
            rel = p.relative_to(REPO)
            if EXCLUDED_PARTS & set(rel.parts) or p.suffix in EXCLUDED_SUFFIXES:
                continue
            yield p, rel


def build(output=None):
    output = Path(output) if output else REPO / "dist" / f"{PACKAGE}-{version()}.zip"
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(output.name + ".partial")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for path, rel in files():
            zf.write(path, f"{PACKAGE}/{rel.as_posix()}")
    tmp.replace(output)
    return output


if __name__ == "__main__":
    print(build(sys.argv[1] if len(sys.argv) > 1 else None))
