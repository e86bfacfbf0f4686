"""The real qgis_process binary, as batch users run it."""
import os
import shutil
import subprocess

import pytest

from street_asset_geotagger.testing.headless import QgisProcess, gpkg_layer

from conftest import SAMPLE


@pytest.fixture(scope="module")
def qgis_process(tmp_path_factory):
    return QgisProcess(tmp_path_factory.mktemp("qgis_process"))


def test_algorithms_listed_with_help(qgis_process):
    listing = qgis_process.list_algorithms()
    for alg in ("geotagger:triangulate", "geotagger:evaluate", "geotagger:simulatedetections"):
        assert alg in listing
    helptext = qgis_process._call(["help", "geotagger:triangulate"]).stdout
    assert "MAX_DISTANCE" in helptext and "degrees clockwise from true north" in helptext


def test_chain_with_json_results(qgis_process, tmp_path):
    gpkg = tmp_path / "run.gpkg"
    lights = SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson"
    cameras = SAMPLE / "dublin_tl" / "panoramas_2015.geojson"
    sim = qgis_process.run("geotagger:simulatedetections", OBJECTS=lights, CAMERAS=cameras,
                           SEED=2, OUTPUT=gpkg_layer(gpkg, "detections"))
    assert sim["results"]["DETECTIONS"] > 1500
    tri = qgis_process.run("geotagger:triangulate", INPUT=f"{gpkg}|layername=detections",
                           NODES=gpkg_layer(gpkg, "nodes"), ASSETS=gpkg_layer(gpkg, "assets"))
    res = tri["results"]
    assert res["DETECTIONS"] == sim["results"]["DETECTIONS"] and res["SKIPPED"] == 0
    assert res["ASSET_COUNT"] > 150 and res["POSITIVE_NODES"] > 0
    assert res["ASSETS"].endswith("layername=assets")
    ev = qgis_process.run("geotagger:evaluate", PREDICTED=res["ASSETS"], GROUND_TRUTH=lights,
                          METRICS=gpkg_layer(gpkg, "metrics"))["results"]
    # issue 12's targets for the multiview default: precision ≥ 0.90 at recall ≥ 0.95, error ≤ 1.0 m
    assert ev["N_ACTUAL"] == 192 and ev["RECALL"] > 0.95 and ev["PRECISION"] >= 0.90
    assert ev["MEAN_ERROR_M"] < 1.0


def test_bad_input_fails_with_a_message(qgis_process, tmp_path):
    lights = SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson"
    out = qgis_process.run("geotagger:triangulate", check=False, INPUT=lights,
                           NODES=tmp_path / "n.gpkg", ASSETS=tmp_path / "a.gpkg")
    assert out["returncode"] != 0
    assert "no bearing field 'bearing'" in out["stdout"] + out["stderr"]


def test_make_install_plugin_links_and_enables_it(tmp_path):
    """After `make install-plugin` plain qgis_process (no QGIS_PLUGINPATH) runs the algorithms;
    here into a throw-away profile instead of the user's."""
    import os
    import subprocess

    from conftest import REPO
    from street_asset_geotagger.testing.headless import find_qgis_process

    env = {k: v for k, v in os.environ.items() if k != "QGIS_PLUGINPATH"}
    env.update(QGIS_CUSTOM_CONFIG_PATH=str(tmp_path), QT_QPA_PLATFORM="offscreen")
    profile = tmp_path / "profiles" / "default"
    make = subprocess.run(["make", "-s", "install-plugin", f"QGIS_PROFILE_DIR={profile}"], cwd=REPO,
                          env=env, capture_output=True, text=True)
    assert make.returncode == 0, make.stdout + make.stderr
    link = profile / "python" / "plugins" / "street_asset_geotagger"
    assert link.is_symlink() and link.resolve() == REPO
    listing = subprocess.run([find_qgis_process(), "list"], env=env, capture_output=True, text=True)
    assert "geotagger:triangulate" in listing.stdout
    again = subprocess.run(["make", "-s", "install-plugin", f"QGIS_PROFILE_DIR={profile}"], cwd=REPO,
                           env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stdout + again.stderr  # idempotent


def test_correctcameras_runs_its_worker_on_qgis_own_python(tmp_path):
    """The SfM worker is started from qgis_process, whose embedded Python takes sys.executable
    from the first `python3` on PATH: with a broken one there, the worker still runs, on the
    interpreter of QGIS's own installation."""
    from sfm_scenes import render_survey

    fake = tmp_path / "fake-bin"
    fake.mkdir()
    for name in ("python3", "python", "python3.11"):
        (fake / name).write_text("#!/bin/sh\necho 'not QGIS Python' >&2\nexit 3\n")
        (fake / name).chmod(0o755)
    qgis_process = QgisProcess(tmp_path / "qp")
    qgis_process.env["PATH"] = f"{fake}:{qgis_process.env['PATH']}"
    survey = render_survey(tmp_path / "survey", n=5, width=768)
    cams = tmp_path / "cams.gpkg"
    imp = qgis_process.run("geotagger:importpanoramas", FOLDER=survey.folder, CAMERAS=cams)["results"]
    assert imp["IMPORTED"] == 5
    res = qgis_process.run("geotagger:correctcameras", INPUT=cams, MAX_FEATURES=1500,
                           WORKSPACE=tmp_path / "ws", CAMERAS=tmp_path / "corrected.gpkg",
                           CORRECTIONS=tmp_path / "corrections.gpkg")["results"]
    assert res["REGISTERED"] == res["CAMERA_COUNT"] == 5
    assert res["MEAN_SHIFT_M"] > 0.3


def test_plugin_zip_installs_into_a_fresh_profile(tmp_path):
    """`make package`'s ZIP, unpacked into a new profile's plugins folder as QGIS's "Install
    from ZIP" does, loads in qgis_process without the repository on any path."""
    import os
    import subprocess
    import sys
    import zipfile

    from conftest import REPO
    from street_asset_geotagger.testing.headless import find_qgis_process

    out = tmp_path / "plugin.zip"
    subprocess.run([sys.executable, str(REPO / "tools" / "package.py"), str(out)], check=True,
                   capture_output=True)
    with zipfile.ZipFile(out) as zf:
        names = zf.namelist()
        plugins = tmp_path / "profiles" / "default" / "python" / "plugins"
        zf.extractall(plugins)
    assert "street_asset_geotagger/metadata.txt" in names
    assert "street_asset_geotagger/LICENSE" in names
    assert "street_asset_geotagger/resources/icons/geotagger.svg" in names
    assert not [n for n in names if "/test/" in n or "/testing/" in n or "__pycache__" in n or n.endswith(".pyc")
                or "/bench/" in n or "/.deps/" in n]
    env = {k: v for k, v in os.environ.items() if k not in ("QGIS_PLUGINPATH", "PYTHONPATH")}
    env.update(QGIS_CUSTOM_CONFIG_PATH=str(tmp_path), QT_QPA_PLATFORM="offscreen")
    qp = find_qgis_process()
    enable = subprocess.run([qp, "plugins", "enable", "street_asset_geotagger"], env=env,
                            capture_output=True, text=True)
    assert enable.returncode == 0, enable.stdout + enable.stderr
    listing = subprocess.run([qp, "list"], env=env, capture_output=True, text=True).stdout
    for alg in ("geotagger:triangulate", "geotagger:correctcameras", "geotagger:mapprior"):
        assert alg in listing


@pytest.mark.skipif(not (shutil.which("qgis_process") and shutil.which("qgis_process.bin")),
                    reason="no Debian qgis_process wrapper beside qgis_process.bin here")
def test_debian_qgis_process_wrapper(qgis_app, tmp_path):
    """Debian's /usr/bin/qgis_process passes QGIS_OPTS (--noversioncheck) to qgis_process.bin:
    QGIS 3.22 rejects it, hence headless.find_qgis_process's qgis_process.bin; Debian 13's
    wrapper (QGIS 3.40) drops it for qgis_process, so the wrapper works there as it is."""
    from qgis.core import Qgis

    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", XDG_RUNTIME_DIR=str(tmp_path))
    env.pop("QGIS_OPTS", None)
    proc = subprocess.run(["qgis_process", "--version"], capture_output=True, text=True, env=env,
                          stdin=subprocess.DEVNULL, timeout=120)
    if Qgis.versionInt() >= 34000:
        assert proc.returncode == 0 and "QGIS 3." in proc.stdout, proc.stdout + proc.stderr
    else:
        assert proc.returncode != 0 and "--noversioncheck" in proc.stdout + proc.stderr
