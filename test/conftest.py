"""Test set-up: the plugin importable as `street_asset_geotagger`, and one real QGIS
application (offscreen) for the whole session with the provider registered."""
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TEST_DATA = REPO / "test" / "data"
SAMPLE = REPO / "testing" / "sample"

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
#: Packages only the tests use (requirements-test.txt, installed there by `make test-deps`).
TEST_DEPS = REPO / ".deps" / f"test-python{sys.version_info[0]}.{sys.version_info[1]}"
if TEST_DEPS.is_dir():
    os.environ.setdefault("GEOTAGGER_DEPS", str(TEST_DEPS))
sys.path.insert(0, str(REPO / "tools"))
import bootstrap  # noqa: E402

bootstrap.import_package()
#: The folder that holds the package (a link to the repository), for subprocesses' PYTHONPATH.
PLUGIN_PATH = bootstrap.plugins_folder()
#: QGIS's own Processing plugin, which test modules import when they are collected.
sys.path.append("/usr/share/qgis/python/plugins")


@pytest.fixture(scope="session")
def qgis_plugin():
    """A real QgsApplication with Processing, and the plugin loaded as qgis_process loads it
    (iface None); yields the plugin object."""
    from street_asset_geotagger.testing.headless import start_qgis

    app, plugin = start_qgis()
    yield plugin
    plugin.unload()
    del app


@pytest.fixture(scope="session")
def city_detections(tmp_path_factory, qgis_plugin):
    """100k simulated detections of a city (bench/bench_triangulate.py's), in a GeoPackage."""
    sys.path.insert(0, str(REPO / "bench"))
    import bench_triangulate as city
    from bench_triangulate_algorithm import write_detections

    det = city.city_of_size(100_000)[0]
    path = tmp_path_factory.mktemp("city") / "detections.gpkg"
    write_detections(det, path)
    return path


@pytest.fixture
def qgis_app(qgis_plugin):
    from qgis.core import QgsApplication

    return QgsApplication.instance()


@pytest.fixture
def context(qgis_app):
    from qgis.core import QgsProcessingContext, QgsProject

    ctx = QgsProcessingContext()
    ctx.setProject(QgsProject.instance())
    return ctx
