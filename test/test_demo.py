"""The README's main command as a newcomer runs it: `make demo` in a fresh `git clone` of this
working tree (on a shorter stretch of Moss Street), then Table 1, the GeoPackage, the QGIS project
(every layer styled, paths relative) and the HTML report it leaves."""
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest import REPO

sys.path.insert(0, str(REPO / "demo"))
import dublin_street  # noqa: E402
import make_project  # noqa: E402

ARTEFACTS = REPO / ".build" / "artefacts"


def fresh_clone(dest):
    """`git clone` of this checkout, with its uncommitted changes and untracked files laid on
    top (what CI's clean clone holds once committed), and none of its ignored files: no .build
    link, no .deps, no demo/out."""
    if not (REPO / ".git").exists():
        pytest.skip("the checkout is not a git repository: nothing to clone")
    git = ["git", "-c", "advice.detachedHead=false"]
    subprocess.run([*git, "clone", "--quiet", str(REPO), str(dest)], check=True)
    diff = subprocess.run([*git, "-C", str(REPO), "diff", "HEAD", "--binary"], check=True, capture_output=True).stdout
    if diff:
        subprocess.run([*git, "-C", str(dest), "apply", "--whitespace=nowarn", "-"], input=diff, check=True)
    untracked = subprocess.run([*git, "-C", str(REPO), "ls-files", "--others", "--exclude-standard", "-z"],
                               check=True, capture_output=True, text=True).stdout.split("\0")
    for name in filter(None, untracked):
        (dest / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, dest / name)
    return dest


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    clone = fresh_clone(tmp_path_factory.mktemp("newcomer") / "street-asset-geotagger")
    assert not (clone / ".build").exists() and not (clone / ".deps").exists()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MAKEFLAGS", "MAKELEVEL", "MFLAGS")}
    # the pinned packages this checkout installed, so that the clone does not download them again
    env["GEOTAGGER_DEPS"] = str(REPO / ".deps" / f"python{sys.version_info[0]}.{sys.version_info[1]}")
    proc = subprocess.run(["make", "demo", "DEMO_ARGS=--seed 0 --panoramas 10 --width 1024 --max-features 2000"],
                          cwd=clone, env=env, capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "Traceback" not in proc.stdout + proc.stderr
    assert "The pinned packages are in GEOTAGGER_DEPS" in proc.stdout  # nothing downloaded
    out = clone / "demo" / "out"
    for name in ("moss_street.gpkg", "moss_street.qgz", "report.html", "table1.md"):
        assert (out / name).is_file(), name
    return out, proc.stdout


def test_the_street_is_real_dublintl_data():
    street = dublin_street.load()
    assert 24 <= len(street.pano_ids) <= 40 and len(street.light_ids) >= 10
    # cameras in driving order, 2 to 15 m apart, as the Street View car took them
    gaps = [float(((a - b) ** 2).sum() ** 0.5) for a, b in zip(street.camera_xy[1:], street.camera_xy[:-1])]
    assert min(gaps) > 1.0 and max(gaps) < 16.0
    # every light stands inside the rendered street
    from shapely.geometry import LineString, Point

    centre = LineString(street.scene.centreline)
    assert all(centre.distance(Point(p)) < street.scene.half_width_m - 1.0 for p in street.light_xy)


def test_table_1(demo):
    out, stdout = demo
    table = json.loads((out / "table1.json").read_text())
    rows = table["rows"]
    assert [(r["correction"], r["osm"]) for r in rows] == [
        (c, osm) for c in ("No correction", "τ only", "R and τ") for osm in (False, True)]
    assert all(r["n_actual"] == rows[0]["n_actual"] > 0 for r in rows)
    assert all(0 <= r["precision"] <= 1 and 0 <= r["recall"] <= 1 for r in rows)
    raw, corrected = rows[0], rows[4]
    # correcting R and τ moves the assets closer to the real lights and keeps them
    assert corrected["mean_error_m"] < 0.8 * raw["mean_error_m"]
    assert corrected["recall"] >= 0.8
    # and leaves no more duplicates than the raw metadata but one: multiview gives one asset per light from the
    # raw metadata of these 10 panoramas already (6 for 6 lights; R and τ 7: two detections of one light in
    # some panoramas, 1.6 m apart); the 28-panorama street: 21 raw, 15 corrected (README, demo)
    assert corrected["n_detected"] <= raw["n_detected"] + 1
    assert "| R and τ | yes |" in stdout and (out / "table1.md").read_text() in stdout


def test_geopackage_holds_every_layer(demo):
    from osgeo import ogr

    out, _ = demo
    tables = set(make_project.gpkg_tables(out / "moss_street.gpkg"))
    for key in ("none", "tau", "rtau"):
        assert {f"nodes_{key}", f"assets_{key}", f"assets_osm_{key}", f"ellipses_{key}", f"metrics_{key}",
                f"metrics_osm_{key}"} <= tables
    assert {"cameras_tau", "corrections_tau", "cameras_rtau", "corrections_rtau", "cameras_raw", "views",
            "detections", "ground_truth", "osm_roads", "osm_buildings", "osm_prior", "sites_rtau",
            "assets_evidence_rtau"} <= tables
    ds = ogr.Open(str(out / "moss_street.gpkg"))
    assert all(f["registered"] for f in ds.GetLayerByName("cameras_rtau"))
    assert ds.GetLayerByName("views").GetFeatureCount() == 80  # 10 panoramas × 8 views
    # the detector's boxes on the views became one detection per light per panorama, with a
    # depth from the heads' box height
    table = json.loads((out / "table1.json").read_text())
    dets = list(ds.GetLayerByName("detections"))
    assert len(dets) == table["detections"] < table["boxes"]
    assert sum(d["merged"] > 1 for d in dets) > 0
    assert sum(d["depth_source"] == "box_height" for d in dets) >= 0.9 * len(dets)
    assert {d["class"] for d in dets} == {"traffic_light"}


def test_project_opens_with_every_layer_styled(demo, qgis_app, tmp_path):
    from qgis.core import (QgsMapRendererParallelJob, QgsMapSettings, QgsProject, QgsVectorLayer)
    from qgis.PyQt.QtCore import QSize

    out, _ = demo
    moved = tmp_path / "moved"  # relative paths: the folder can move
    moved.mkdir()
    for name in ("moss_street.gpkg", "moss_street.qgz", "osm_prior_heatmap.tif", "osm_prior_heatmap.qml"):
        if (out / name).exists():
            (moved / name).write_bytes((out / name).read_bytes())
    project = QgsProject()
    assert project.read(str(moved / "moss_street.qgz"))
    layers = list(project.mapLayers().values())
    assert len(layers) >= 20
    styled = 0
    for layer in layers:
        assert layer.isValid(), layer.name()
        assert str(moved) in layer.source()
        if isinstance(layer, QgsVectorLayer) and layer.isSpatial():
            style = make_project.style_for(layer.name())
            assert style is not None, layer.name()
            reference = QgsVectorLayer(layer.source(), "reference", "ogr")
            reference.loadNamedStyle(str(style))
            assert layer.renderer().dump() == reference.renderer().dump(), layer.name()
            styled += 1
    assert styled >= 20
    heat = project.mapLayersByName("osm_prior_heatmap")[0]
    assert heat.renderer().type() == "singlebandpseudocolor"
    visible = [g.name() for g in project.layerTreeRoot().children() if g.isVisible()]
    assert visible == ["R and τ corrected", "Inputs and OpenStreetMap"]

    settings = QgsMapSettings()
    settings.setDestinationCrs(project.crs())
    settings.setLayers([n.layer() for n in project.layerTreeRoot().findLayers() if n.isVisible()])
    settings.setExtent(project.viewSettings().defaultViewExtent())
    settings.setOutputSize(QSize(600, 900))
    job = QgsMapRendererParallelJob(settings)
    job.start()
    job.waitForFinished()
    image = job.renderedImage()
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    image.save(str(ARTEFACTS / "demo_project.png"))
    colours = {image.pixel(x, y) for x in range(0, 600, 20) for y in range(0, 900, 20)}
    assert len(colours) > 5  # heat map, roads, cameras, assets drawn


def test_report(demo):
    """The report of the R and τ run: the interactive map with the image evidence of its assets."""
    out, _ = demo
    html = (out / "report.html").read_text()
    assert "Content-Security-Policy" in html and "default-src 'none'" in html
    data = json.loads(re.search(r"<script type='application/json' id='report-data'>(.*?)</script>", html,
                                re.S).group(1))
    assert data["assets"] and sum(bool(a["crops"]) for a in data["assets"]) >= 0.8 * len(data["assets"])
    assert data["roads"] and data["buildings"] and data["corrections"] and data["matches"]
    assert "Table 1" in html and "R and τ" in html
    assert len(list((out / "evidence").glob("a*_*.jpg"))) >= len(data["assets"])
