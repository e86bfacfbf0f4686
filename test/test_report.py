"""geotagger:report: one self-contained HTML file with the map, histograms and metrics."""
import re

import processing

from conftest import SAMPLE
from helpers import point_layer

LIGHTS = str(SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson")
CAMERAS = str(SAMPLE / "dublin_tl" / "panoramas_2015.geojson")


def test_report_html(context, tmp_path):
    det = processing.run("geotagger:simulatedetections", {"OBJECTS": LIGHTS, "CAMERAS": CAMERAS, "GPS_SD": 1.0,
                                                          "OUTPUT": "memory:"}, context=context)["OUTPUT"]
    tri = processing.run("geotagger:triangulate", {"INPUT": det, "NODES": "memory:", "ASSETS": "memory:"},
                         context=context)
    # corrected cameras: a few panoramas moved by known amounts, as correctcameras writes them
    raw = point_layer("EPSG:4326", [("pano_id", str)], [(-6.2523 + 1e-4 * i, 53.3440, f"p{i}") for i in range(6)])
    corrected = point_layer("EPSG:4326", [("pano_id", str), ("shift_m", float), ("heading_delta_deg", float)],
                            [(-6.2523 + 1e-4 * i, 53.34401, f"p{i}", 1.1, float(i) - 2.5) for i in range(6)])
    roads = processing.run("geotagger:mapprior", {
        "ROADS": f"{SAMPLE / 'osm' / 'dublin_tl_osm.gpkg'}|layername=lines", "CELL_SIZE": 2.0,
        "EXTENT": "-6.2540,-6.2500,53.3430,53.3450 [EPSG:4326]", "PRIOR": "memory:",
        "HEATMAP": str(tmp_path / "heat.tif")}, context=context)
    out = tmp_path / "report.html"
    res = processing.run("geotagger:report", {
        "ASSETS": tri["ASSETS"], "RAW_CAMERAS": raw, "CAMERAS": corrected, "GROUND_TRUTH": LIGHTS,
        "HEATMAP": roads["HEATMAP"], "OUTPUT": str(out)}, context=context)
    assert res["OUTPUT"] == str(out)
    text = out.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.count("<img") == 3
    assert len(re.findall(r'src="data:image/png;base64,[A-Za-z0-9+/=]{1000,}"', text)) == 3
    assert "http://" not in text and "https://" not in text  # nothing to fetch: readable offline
    assert "<th>recall</th>" in text and "<th>f_measure</th>" in text
    assert "Position corrections" in text and "Heading corrections" in text
    (tmp_path / "map.png").write_bytes(__import__("base64").b64decode(
        re.search(r'src="data:image/png;base64,([^"]+)"', text).group(1)))
