"""Image evidence (geotagger:evidence) and the interactive report (geotagger:report), on
rendered panoramas: crops per asset, the assets' evidence field, a self-contained page that
works offline, checked in a real headless Chromium (markers, a click that shows the crops and
draws the rays, no remote load, nothing from the inputs runs)."""
import json
import re
import shutil
import time
from pathlib import Path

import numpy as np
import processing
import pytest
from qgis.core import QgsFeature, QgsProcessingContext, QgsProcessingFeedback, QgsVectorLayer

from browser import Chromium, find_chromium
from conftest import REPO
from helpers import point_layer
from sfm_scenes import FRAME, render_survey
from street_asset_geotagger.testing import render
from street_asset_geotagger.testing.survey import detected_columns

ARTEFACTS = REPO / ".build" / "artefacts"
#: A class label and an image name that would run or break the HTML if written unescaped.
EVIL_CLASS = "<img src=x onerror=alert(1)>"
QUOTED_IMAGE = "pano \"q\" 'x'.jpg"
N_PANORAMAS = 6


def vector(path, name="layer"):
    layer = QgsVectorLayer(str(path), name, "ogr")
    assert layer.isValid(), path
    return layer


@pytest.fixture(scope="module")
def run(tmp_path_factory, qgis_plugin):
    """A small geotagging run with evidence: 6 rendered panoramas, a perfect detector's boxes
    (class EVIL_CLASS; image names resolved through IMAGES, but for one panorama's image renamed
    QUOTED_IMAGE and given as a path), triangulate with sites,
    then evidence; raw cameras = the GPS of the metadata, corrected = the true poses."""
    context = QgsProcessingContext()
    tmp = tmp_path_factory.mktemp("report")
    survey = render_survey(tmp / "panoramas", n=N_PANORAMAS, width=1024, gps_sd=0.5, heading_sd=1.0, seed=3)
    scene = render.default_scene(seed=0, length_m=5.0 * (N_PANORAMAS + 1))
    images = {p: p for p in survey.pano_ids}  # image names, as a detector's files give them: IMAGES has the paths
    quoted = tmp / "panoramas" / QUOTED_IMAGE
    shutil.copyfile(survey.images[0], quoted)
    images[survey.pano_ids[0]] = str(quoted)
    det = QgsVectorLayer("None?field=pano_id:string&field=column:double&field=depth:double&field=class:string"
                         "&field=image:string&field=x_min:double&field=y_min:double&field=x_max:double"
                         "&field=y_max:double&field=score:double", "detections", "memory")
    feats = []
    for pano_id, column, depth, _ in detected_columns(survey, FRAME, scene.objects):
        f = QgsFeature(det.fields())
        f.setAttributes([pano_id, column, depth, EVIL_CLASS, images[pano_id], column - 5, 180.0, column + 5, 260.0,
                         0.9])
        feats.append(f)
    det.dataProvider().addFeatures(feats)
    cameras = processing.run("geotagger:importpanoramas", {"FOLDER": str(survey.folder), "RECURSIVE": False,
                                                           "CAMERAS": str(tmp / "cameras.gpkg")},
                             context=context)["CAMERAS"]
    cameras = vector(cameras, "cameras")
    tri = processing.run("geotagger:triangulate", {
        "INPUT": det, "CAMERAS": cameras, "NODES": "memory:", "SITES": str(tmp / "sites.gpkg"),
        "ASSETS": str(tmp / "assets.gpkg"), "ELLIPSES": "memory:"}, context=context)
    assert tri["ASSET_COUNT"] >= 3
    ev = processing.run("geotagger:evidence", {
        "ASSETS": tri["ASSETS"], "SITES": tri["SITES"], "DETECTIONS": det, "IMAGES": cameras, "CAMERAS": cameras,
        "FOLDER": str(tmp / "evidence"), "OUTPUT": str(tmp / "assets_evidence.gpkg")}, context=context)
    lon, lat = FRAME.to_lonlat(survey.true_xy[:, 0], survey.true_xy[:, 1])
    corrected = point_layer("EPSG:4326", [("pano_id", str), ("shift_m", float), ("heading_delta_deg", float)],
                            [(a, b, p, float(np.hypot(*(g - t))), 1.0) for a, b, p, g, t in zip(
                                lon, lat, survey.pano_ids, survey.gps_xy, survey.true_xy)])
    seen = [p for p in scene.objects if np.min(np.hypot(*(survey.true_xy - p).T)) < 25]
    tlon, tlat = FRAME.to_lonlat(np.array([p[0] for p in seen]), np.array([p[1] for p in seen]))
    truth = point_layer("EPSG:4326", [("id", int)], [(a, b, k) for k, (a, b) in enumerate(zip(tlon, tlat))])
    llon, llat = FRAME.to_lonlat(scene.centreline[:, 0], scene.centreline[:, 1])
    (tmp / "roads.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [
            [float(a), float(b)] for a, b in zip(llon, llat)]}}]}))
    bx, by = FRAME.to_lonlat([0.0, 20.0, 20.0, 0.0, 0.0], [12.0, 12.0, 20.0, 20.0, 12.0])
    (tmp / "buildings.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [
            [[float(a), float(b)] for a, b in zip(bx, by)]]}}]}))
    (tmp / "table1.json").write_text(json.dumps({"rows": [
        {"correction": "R and τ", "osm": True, "n_actual": 5, "n_detected": 6, "tp": 5, "precision": 0.83,
         "recall": 1.0, "f_measure": 0.91, "mean_error_m": 0.4}]}))
    report = tmp / "report.html"
    res = processing.run("geotagger:report", {
        "ASSETS": ev["OUTPUT"], "SITES": tri["SITES"], "RAW_CAMERAS": cameras, "CAMERAS": corrected,
        "GROUND_TRUTH": truth, "ROADS": str(tmp / "roads.geojson"), "BUILDINGS": str(tmp / "buildings.geojson"),
        "TABLE1": str(tmp / "table1.json"), "OUTPUT": str(report)}, context=context)
    assert res["OUTPUT"] == str(report)
    return {"tmp": tmp, "assets": vector(ev["OUTPUT"], "assets"), "sites": vector(tri["SITES"], "sites"),
            "report": report, "evidence": tmp / "evidence", "n_truth": len(seen), "context": context, "detections": det,
            "inputs": {"ASSETS": ev["OUTPUT"], "SITES": tri["SITES"], "RAW_CAMERAS": cameras, "CAMERAS": corrected,
                       "GROUND_TRUTH": truth}}


def test_every_asset_has_its_crops_beside_the_layer(run):
    assets = list(run["assets"].getFeatures())
    assert assets and all(f["n_evidence"] >= 2 for f in assets)  # each asset is seen from ≥ 2 cameras
    index = json.loads((run["evidence"] / "evidence.json").read_text())
    for f in assets:
        crops = f["evidence"].split(";")
        assert len(crops) == f["n_evidence"] and all(c.startswith("evidence/") for c in crops)  # relative
        for c in crops:
            path = run["tmp"] / c
            assert path.read_bytes()[:3] == b"\xff\xd8\xff" and path.stat().st_size < 30_000  # small JPEGs
        assert (run["tmp"] / f["evidence_page"]).exists()
    entry = next(a for a in index["assets"] if a["asset_id"] == assets[0]["asset_id"])
    assert entry["asset_class"] == EVIL_CLASS and entry["n_views"] == assets[0]["n_views"]
    # the rays pass near their asset: within 3σ of a ray's lateral error under this survey's noise
    # (GPS 0.5 m per axis, heading 1°, at up to 25 m): 3·√(0.5² + (25·sin 1°)²) ≈ 2.0 m
    assert all(s["residual_m"] < 3 * np.hypot(0.5, 25 * np.sin(np.radians(1.0))) for s in entry["supports"])
    # every detection's image name was found (through IMAGES, or as a path) and its box cut out
    supports = [s for a in index["assets"] for s in a["supports"]]
    assert all(Path(s["image"]).is_file() and s["box"] for s in supports)
    assert any(Path(s["image"]).name == QUOTED_IMAGE and s["crop"] for s in supports)
    assert entry["confidence"] == pytest.approx(assets[0]["confidence"])
    # the page of an asset: the label and the quoted image name as text, never as markup
    pages = "".join(p.read_text() for p in run["evidence"].glob("asset_*.html"))
    assert EVIL_CLASS not in pages and "&lt;img src=x onerror=alert(1)&gt;" in pages
    assert QUOTED_IMAGE not in pages and "pano%20%22q%22%20%27x%27.jpg" in pages
    assert "Content-Security-Policy" in pages


def test_the_report_is_one_offline_file_and_escapes_the_inputs(run):
    text = run["report"].read_text()
    assert text.startswith("<!DOCTYPE html>")
    csp = re.search(r'http-equiv=\'Content-Security-Policy\' content="([^"]+)"', text).group(1)
    assert "default-src 'none'" in csp and "img-src data:" in csp and "unsafe-inline" not in csp
    # nothing to fetch: every src/href is data: (or an in-page anchor)
    html_only = re.sub(r"<script\b[^>]*>.*?</script>", "", text, flags=re.S)
    assert all(v.startswith("data:") for v in re.findall(r"\b(?:src|href)\s*=\s*['\"]([^'\"]*)", html_only))
    assert EVIL_CLASS not in text and "&lt;img src=x onerror=alert(1)&gt;" in text
    assert QUOTED_IMAGE not in html_only
    data = json.loads(re.search(r"<script type='application/json' id='report-data'>(.*?)</script>", text,
                                re.S).group(1))
    assert len(data["assets"]) == run["assets"].featureCount()
    assert all(a["class"] == EVIL_CLASS and len(a["crops"]) >= 2 and a["rays"] for a in data["assets"])
    assert any(QUOTED_IMAGE in c["caption"] for a in data["assets"] for c in a["crops"])
    assert len(data["corrections"]) == N_PANORAMAS and data["roads"] and data["buildings"]
    assert len(data["truth"]) == run["n_truth"] and data["matches"]
    assert "Table 1" in html_only and "R and τ" in html_only
    for title in ("Error CDF", "Precision and recall against the matching threshold", "Position corrections",
                  "Heading corrections"):
        assert f"<figcaption>{title}" in html_only
    within = re.search(r"<table class='grid' id='within'>(.*?)</table>", text).group(1)
    assert within.count("<tr>") == 4 and "1 m" in within and "5 m" in within


def test_the_report_uses_no_pyplot_and_leaves_the_backend_alone(run):
    import matplotlib

    backend = matplotlib.get_backend()
    processing.run("geotagger:report", {**run["inputs"], "OUTPUT": str(run["tmp"] / "again.html")},
                   context=run["context"])
    assert matplotlib.get_backend() == backend
    for source in (REPO / "core" / "report.py", REPO / "algorithms" / "report.py"):
        assert "pyplot" not in re.sub(r'""".*?"""', "", source.read_text(), flags=re.S), source


def test_a_cancelled_report_returns_without_a_traceback(run):
    feedback = QgsProcessingFeedback()
    feedback.cancel()
    out = run["tmp"] / "cancelled.html"
    t0 = time.monotonic()
    res = processing.run("geotagger:report", {**run["inputs"], "OUTPUT": str(out)}, context=run["context"],
                         feedback=feedback)
    assert time.monotonic() - t0 < 2.0 and not out.exists() and "OUTPUT" not in res


def test_evidence_into_temporary_outputs_and_a_cancelled_one(run):
    res = processing.run("geotagger:evidence", {
        "ASSETS": run["inputs"]["ASSETS"], "SITES": run["inputs"]["SITES"], "DETECTIONS": run["detections"],
        "IMAGES": run["inputs"]["RAW_CAMERAS"], "FOLDER": "TEMPORARY_OUTPUT", "OUTPUT": "memory:"},
        context=run["context"])
    assert res["CROP_COUNT"] > 0 and Path(res["FOLDER"]).is_dir()
    layer = res["OUTPUT"]  # processing.run gives the memory layer itself
    assert all(Path(p).is_absolute() and Path(p).is_file() for f in layer.getFeatures()
               for p in f["evidence"].split(";"))  # no folder beside a memory layer: absolute paths
    feedback = QgsProcessingFeedback()
    feedback.cancel()
    res = processing.run("geotagger:evidence", {
        "ASSETS": run["inputs"]["ASSETS"], "SITES": run["inputs"]["SITES"], "DETECTIONS": run["detections"],
        "FOLDER": str(run["tmp"] / "cancelled"), "OUTPUT": "memory:"}, context=run["context"], feedback=feedback)
    assert "OUTPUT" not in res


def test_the_report_in_headless_chromium(run):
    """Debian's chromium (the Makefile's apt step installs it): the map has one marker per asset,
    a click shows that asset's crops and draws its rays, the table sorts, nothing is loaded from
    elsewhere and nothing from the inputs runs. The screenshot is kept in .build/artefacts."""
    if find_chromium() is None:
        pytest.fail("chromium is not installed: `make system` installs it (Makefile APT_PACKAGES)")
    n_assets = run["assets"].featureCount()
    first = min(run["assets"].getFeatures(), key=lambda f: f["asset_id"])
    n_rays = sum(1 for s in run["sites"].getFeatures() if s["cluster_id"] == first["asset_id"])
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    with Chromium(width=1280, height=1000) as browser:
        browser.open(run["report"])
        assert browser.evaluate("document.querySelectorAll('path.asset-marker').length") == n_assets
        assert browser.evaluate("document.querySelectorAll('path.truth-marker').length") == run["n_truth"]
        assert browser.evaluate("document.querySelectorAll('#asset-panel img').length") == 0
        browser.click_element(f"path.asset-{first['asset_id']}")
        time.sleep(0.2)
        crops = browser.evaluate("Array.from(document.querySelectorAll('#asset-panel img.crop'))"
                                 ".map(function (i) { return [i.complete, i.naturalWidth, i.src.slice(0, 23)]; })")
        assert len(crops) == first["n_evidence"]
        assert all(c[0] and c[1] > 0 and c[2] == "data:image/jpeg;base64," for c in crops), crops
        assert browser.evaluate("document.querySelectorAll('path.ray').length") == n_rays
        panel = browser.evaluate("document.getElementById('asset-panel').textContent")
        assert f"Asset {first['asset_id']}" in panel and EVIL_CLASS in panel  # shown as text
        browser.screenshot(ARTEFACTS / "report_chromium.png")
        # sortable by confidence: a click on the header sorts the rows (descending on a second click)
        browser.click_element("#assets-table th[data-key='confidence']")
        browser.click_element("#assets-table th[data-key='confidence']")
        values = browser.evaluate("Array.from(document.querySelectorAll('#assets-table tbody tr'))"
                                  ".map(function (r) { return parseFloat(r.cells[3].dataset.sort); })")
        assert len(values) == n_assets and values == sorted(values, reverse=True)
        # nothing from the inputs ran, nothing was blocked, nothing came from elsewhere
        assert browser.evaluate("document.querySelectorAll('img[src=\"x\"], [onerror]').length") == 0
        assert browser.evaluate("window.__alerts") == []
        assert browser.evaluate("window.__csp") == []
        urls = browser.requested_urls()
        assert urls and all(u.startswith(("file://", "data:")) for u in urls), urls
        errors = [e for e in browser.log_entries() if e.get("level") == "error"]
        assert not errors, errors
    assert (ARTEFACTS / "report_chromium.png").stat().st_size > 10_000
    # the page the layer action opens: the crops, and each panorama shown at its detection
    with Chromium(width=1000, height=800) as browser:
        browser.open(run["tmp"] / first["evidence_page"])
        images = browser.evaluate("Array.from(document.images).map(function (i) {"
                                  " return [i.className || i.alt, i.naturalWidth]; })")
        assert sum(1 for kind, w in images if kind == "crop" and w > 0) == first["n_evidence"]
        assert sum(1 for kind, w in images if kind == "panorama" and w > 0) == n_rays
        assert browser.evaluate("window.__csp") == [] and EVIL_CLASS in browser.evaluate("document.body.textContent")


def expanded_map_tip(layer, feature):
    """The map tip's HTML as QgsMapTip expands it, and the layer's 'Open evidence' URL."""
    from qgis.core import QgsExpression, QgsExpressionContext, QgsExpressionContextUtils

    ctx = QgsExpressionContext(QgsExpressionContextUtils.globalProjectLayerScopes(layer))
    ctx.setFeature(feature)
    action = next(a for a in layer.actions().actions() if a.shortTitle() == "Open evidence")
    return (QgsExpression.replaceExpressionText(layer.mapTipTemplate(), ctx),
            QgsExpression.replaceExpressionText(action.command(), ctx))


def test_the_shipped_assets_style_has_the_evidence_map_tip_and_action(run):
    from qgis.PyQt.QtCore import QUrl

    layer = vector(run["assets"].source(), "assets")
    assert layer.loadNamedStyle(str(REPO / "resources" / "styles" / "assets.qml"))[1]
    feature = min(layer.getFeatures(), key=lambda f: f["asset_id"])
    tip, url = expanded_map_tip(layer, feature)
    assert EVIL_CLASS not in tip and "&lt;img src=x onerror=alert(1)&gt;" in tip
    sources = re.findall(r'<img src="([^"]+)"', tip)
    assert len(sources) == feature["n_evidence"]
    assert all(Path(QUrl(s).toLocalFile()).is_file() for s in sources), sources
    assert Path(QUrl(url).toLocalFile()) == run["tmp"] / feature["evidence_page"]
    # an asset layer without evidence (triangulate's) still gets a valid tip
    plain = vector(run["tmp"] / "assets.gpkg", "plain")
    plain.loadNamedStyle(str(REPO / "resources" / "styles" / "assets.qml"))
    assert "no image evidence" in expanded_map_tip(plain, next(plain.getFeatures()))[0]


def test_the_map_tip_in_qgis_desktop(run, tmp_path):
    """QGIS's own map tip (Xvfb, real desktop, its web view) on an asset: the crops load, the
    label shows as text, the action points at the asset's page."""
    from test_desktop import needs_desktop_reason, run_desktop

    if needs_desktop_reason():
        pytest.skip(needs_desktop_reason())
    try:
        import qgis.PyQt.QtWebKitWidgets  # noqa: F401 (the map tip's web view, inspected by the script)
    except ImportError:
        pytest.skip("this QGIS has no QtWebKit (Debian 13 ships none: python3-pyqt5.qtwebkit is gone), so its "
                    "map tip is no web view to inspect; the tip's HTML is checked without it above")
    out, proc = run_desktop(tmp_path, REPO / "test" / "desktop" / "maptip_check.py",
                            {"GEOTAGGER_MAPTIP_LAYER": run["assets"].source()})
    assert (out / "result.json").exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads((out / "result.json").read_text())
    assert "error" not in result and result["valid"] and result["style"], result
    assert EVIL_CLASS not in result["expanded"]
    assert result["web_views"] >= 1, result
    images = result["tip_images"]
    assert len(images) == result["n_evidence"] and all(ok and width > 0 for _, ok, width in images), images
    assert EVIL_CLASS in result["tip_text"] and result["injected"] == 0
    assert Path(result["action_file"]).name == f"asset_{result['asset_id']}.html"
    assert Path(result["action_file"]).is_file()
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "qgis_map_tip.png", ARTEFACTS / "qgis_map_tip.png")


def test_crop_windows_and_a_crop_from_a_column_alone(tmp_path):
    from PIL import Image

    from street_asset_geotagger.core.evidence import crop_window, ray_residual, write_crop

    assert crop_window(1000, 500, box=(100, 100, 110, 140)) == (45, 60, 165, 180)  # grown by its size, square
    assert crop_window(1000, 500, box=(0, 0, 4, 4))[:2] == (0, 0)  # clipped to the image
    assert crop_window(2048, 1024, column=1000.0) == (914, 204, 1086, 615)  # panorama: above the horizon
    assert crop_window(100, 100) is None and crop_window(100, 100, box=(500, 500, 510, 510)) is None
    assert ray_residual(3.0, 4.0, 0.0, 0.0, 1.0, 0.0) == 4.0
    Image.new("RGB", (2048, 1024), (90, 120, 200)).save(tmp_path / "pano.jpg")
    assert write_crop(str(tmp_path / "pano.jpg"), str(tmp_path / "c.jpg"), column=1000.0, size=120)
    with Image.open(tmp_path / "c.jpg") as crop:
        assert max(crop.size) == 120
    assert not write_crop(str(tmp_path / "missing.jpg"), str(tmp_path / "d.jpg"), column=10.0)
