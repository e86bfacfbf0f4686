"""The demo: traffic lights of Moss Street, Dublin, geotagged from street-view panoramas with
noisy metadata, through the real qgis_process, and the paper's Table 1 for them.

Real geometry from DublinTL (the Street View panorama positions along the street and the
traffic lights beside it; demo/dublin_street.py), panoramas rendered there by the project's
renderer and saved with GPS and heading noise in their EXIF/XMP, a detector's boxes of the
traffic-light heads on the panoramas' 8 views (YOLO txt files; the renderer's masks with a
pixel of noise on each edge), the real OpenStreetMap clip. Then, through qgis_process:
importpanoramas, splitpanoramas, importdetections (depth from the heads' box height),
mapprior (with the heat map), geotagobjects with no correction,
position only (τ) and position and heading (R and τ) — the structure from motion runs once,
the second correction reuses its features and matches — and evaluate, with and without the OSM
prior. Leaves demo/out/: moss_street.gpkg (every layer), moss_street.qgz (a QGIS project with
every layer styled), evidence/ (the crops of every R and τ asset), report.html, table1.md and table1.json.
"""
import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bootstrap  # noqa: E402
import dublin_street  # noqa: E402

OSM = REPO / "testing" / "sample" / "osm" / "dublin_tl_osm.gpkg"
CORRECTIONS = (("none", "No correction"), ("tau", "τ only"), ("rtau", "R and τ"))


def write_yolo(street, survey, folder, seed, box_sd_px=1.0, min_height_px=4.0):
    """What a detector would write for each of the 8 views of each panorama (named as
    splitpanoramas names the views): a YOLO line per traffic-light head it sees — class 0,
    the box of the head's pixels with N(0, box_sd_px) on each edge — leaving out heads under
    min_height_px tall. Returns the number of boxes."""
    import numpy as np

    from street_asset_geotagger.core.images import safe_name
    from street_asset_geotagger.testing import render
    from street_asset_geotagger.core.panorama import views
    from street_asset_geotagger.testing.survey import object_boxes, view_of

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed + 1000)
    n = 0
    for k, pano_id in enumerate(survey.pano_ids):
        labels = render.object_panorama(street.scene, (*survey.true_xy[k], 2.5), street.camera_grid_heading[k],
                                        width=survey.width, kinds=(render.HEAD,))
        for view in views(8, 90.0, pano_width=survey.width):
            lines = []
            for x0, y0, x1, y1 in object_boxes(view_of(labels, view)).values():
                x0, y0, x1, y1 = np.clip(np.array([x0, y0, x1, y1]) + rng.normal(0, box_sd_px, 4), 0, view.width)
                if y1 - y0 < min_height_px or x1 <= x0:
                    continue
                lines.append(f"0 {(x0 + x1) / 2 / view.width:.6f} {(y0 + y1) / 2 / view.height:.6f} "
                             f"{(x1 - x0) / view.width:.6f} {(y1 - y0) / view.height:.6f} 0.9")
            (folder / f"{safe_name(pano_id)}_v{view.index}.txt").write_text("\n".join(lines) + "\n" if lines else "")
            n += len(lines)
    return n


def extent(street, margin_m=60.0):
    """The street's bounding box + margin, as a Processing extent string (WGS84)."""
    xy = street.scene.centreline
    lon, lat = street.frame.to_lonlat([xy[:, 0].min() - margin_m, xy[:, 0].max() + margin_m],
                                      [xy[:, 1].min() - margin_m, xy[:, 1].max() + margin_m])
    return f"{lon[0]},{lon[1]},{lat[0]},{lat[1]} [EPSG:4326]"


def table1(rows, paper_rows=None):
    """Table 1 (METHOD multiview, the default); with paper_rows, the paper's method beside it."""
    head = ("| Correction | OSM prior | #actual | #detected | TP | precision | recall | F-measure "
            "| error (m) |")
    rule = "|---|---|---|---|---|---|---|---|---|"
    if paper_rows:
        head += " paper: #detected | TP | precision | recall | F-measure | error (m) |"
        rule += "---|---|---|---|---|---|"
    lines = [head, rule]
    for k, r in enumerate(rows):
        line = (f"| {r['correction']} | {'yes' if r['osm'] else 'no'} | {r['n_actual']} | {r['n_detected']} "
                f"| {r['tp']} | {r['precision']:.2f} | {r['recall']:.2f} | {r['f_measure']:.2f} "
                f"| {r['mean_error_m']:.2f} |")
        if paper_rows:
            p = paper_rows[k]
            line += (f" {p['n_detected']} | {p['tp']} | {p['precision']:.2f} | {p['recall']:.2f} "
                     f"| {p['f_measure']:.2f} | {p['mean_error_m']:.2f} |")
        lines.append(line)
    return "\n".join(lines) + "\n"


def metrics_row(qp, assets, truth, metrics, label, osm):
    ev = qp.run("geotagger:evaluate", PREDICTED=assets, GROUND_TRUTH=truth, THRESHOLD=6, METRICS=metrics)["results"]
    return {"correction": label, "osm": osm, "n_actual": int(ev["N_ACTUAL"]), "n_detected": int(ev["N_DETECTED"]),
            "tp": int(ev["TP"]), "precision": ev["PRECISION"], "recall": ev["RECALL"], "f_measure": ev["F_MEASURE"],
            "mean_error_m": ev["MEAN_ERROR_M"]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--qgis-process", default=None, help="qgis_process executable")
    parser.add_argument("--out", default=str(REPO / "demo" / "out"), help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--panoramas", type=int, default=None, help="only the first N panoramas")
    parser.add_argument("--width", type=int, default=1536, help="panorama width (pixels)")
    parser.add_argument("--gps-sd", type=float, default=2.0, help="GPS noise of the metadata (m)")
    parser.add_argument("--heading-sd", type=float, default=4.0, help="heading noise of the metadata (°)")
    parser.add_argument("--max-features", type=int, default=3000, help="SIFT features per view")
    args = parser.parse_args()

    bootstrap.import_package()
    from street_asset_geotagger.testing.survey import render_survey
    from street_asset_geotagger.testing.headless import QgisProcess, gpkg_layer

    started = time.time()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gpkg = out / "moss_street.gpkg"
    for old in (gpkg, out / "panoramas", out / "views", out / "yolo", out / "sfm_workspace", out / "evidence"):
        if old.is_dir():
            shutil.rmtree(old)
        elif old.exists():
            old.unlink()

    street = dublin_street.load(args.panoramas)
    print(f"Moss Street, Dublin: {len(street.pano_ids)} DublinTL panorama positions, "
          f"{len(street.light_ids)} traffic lights; rendering {args.width}×{args.width // 2} panoramas "
          f"(GPS noise {args.gps_sd:g} m, heading noise {args.heading_sd:g}°) …", flush=True)
    survey = render_survey(out / "panoramas", street.scene, street.frame, street.camera_xy,
                           street.camera_grid_heading, width=args.width, gps_sd=args.gps_sd,
                           heading_sd=args.heading_sd, seed=args.seed, names=street.pano_ids)
    n_boxes = write_yolo(street, survey, out / "yolo", args.seed)
    truth = dublin_street.lights_geojson(street, out / "ground_truth.geojson")

    qp = QgisProcess(REPO / ".build" / "demo-qgis", args.qgis_process)
    layer = lambda name: gpkg_layer(gpkg, name)  # noqa: E731  (a destination)
    table = lambda name: f"{gpkg}|layername={name}"  # noqa: E731  (a source)
    qp.run("native:reprojectlayer", INPUT=truth, TARGET_CRS="EPSG:4326", OUTPUT=layer("ground_truth"))
    box = extent(street)
    for osm_layer, name in (("lines", "osm_roads"), ("multipolygons", "osm_buildings")):
        qp.run("native:extractbyextent", INPUT=f"{OSM}|layername={osm_layer}", EXTENT=box, CLIP="true",
               OUTPUT=layer(name))
    roads, buildings = table("osm_roads"), table("osm_buildings")
    cameras = qp.run("geotagger:importpanoramas", FOLDER=survey.folder, CAMERAS=layer("cameras_raw"))["results"]
    qp.run("geotagger:splitpanoramas", INPUT=table("cameras_raw"), OUTPUT_FOLDER=out / "views", VIEWS=layer("views"))
    imported = qp.run("geotagger:importdetections", YOLO_FOLDER=out / "yolo", IMAGES=table("views"),
                      CLASS_MAP="0=traffic_light", OUTPUT=layer("detections"))["results"]
    detections = table("detections")
    print(f"  {n_boxes} boxes on {8 * len(survey.pano_ids)} views → {imported['DETECTION_COUNT']:.0f} detections "
          f"({imported['MERGED']:.0f} boxes merged across the views' overlap)", flush=True)
    heatmap = out / "osm_prior_heatmap.tif"
    qp.run("geotagger:mapprior", ROADS=roads, BUILDINGS=buildings, EXTENT=box, PRIOR=layer("osm_prior"),
           HEATMAP=heatmap)

    rows, paper_rows, timings = [], [], {}
    for mode, (key, label) in enumerate(CORRECTIONS):
        t0 = time.time()
        outputs = {"NODES": layer(f"nodes_{key}"), "SITES": layer(f"sites_{key}"), "ASSETS": layer(f"assets_{key}"),
                   "REFINED_ASSETS": layer(f"assets_osm_{key}"), "ELLIPSES": layer(f"ellipses_{key}")}
        if mode:
            outputs.update(CORRECTED_CAMERAS=layer(f"cameras_{key}"), CORRECTIONS=layer(f"corrections_{key}"))
        res = qp.run("geotagger:geotagobjects", CAMERAS=cameras["CAMERAS"], DETECTIONS=detections,
                     ROADS=roads, BUILDINGS=buildings, CORRECTION=mode, GPS_SIGMA=args.gps_sd,
                     HEADING_SIGMA=args.heading_sd, MAX_FEATURES=args.max_features,
                     WORKSPACE=out / "sfm_workspace", SEED=args.seed, **outputs)["results"]
        timings[key] = time.time() - t0
        print(f"  {label}: {res['ASSET_COUNT']:.0f} assets"
              + (f", {res['REGISTERED']:.0f}/{len(survey.pano_ids)} cameras registered" if mode else "")
              + f" ({timings[key]:.0f} s)", flush=True)
        for osm, assets in ((False, res["ASSETS"]), (True, res["REFINED_ASSETS"])):
            rows.append(metrics_row(qp, assets, table("ground_truth"), layer(f"metrics_{'osm_' if osm else ''}{key}"),
                                    label, osm))
        # the paper's method (METHOD 1) on the same cameras, beside it
        tri = qp.run("geotagger:triangulate", INPUT=detections,
                     CAMERAS=table(f"cameras_{key}") if mode else cameras["CAMERAS"], METHOD=1, SEED=args.seed,
                     NODES=layer(f"nodes_paper_{key}"), SITES=layer(f"sites_paper_{key}"),
                     ASSETS=layer(f"assets_paper_{key}"))["results"]
        ref = qp.run("geotagger:refineassets", SITES=tri["SITES"], PRIOR=table("osm_prior"), METHOD=1,
                     ASSETS=layer(f"assets_osm_paper_{key}"))["results"]
        for osm, assets in ((False, tri["ASSETS"]), (True, ref["ASSETS"])):
            paper_rows.append(metrics_row(qp, assets, table("ground_truth"),
                                          layer(f"metrics_paper_{'osm_' if osm else ''}{key}"), label, osm))

    text = table1(rows, paper_rows)
    (out / "table1.md").write_text(text)
    (out / "table1.json").write_text(json.dumps({
        "panoramas": len(survey.pano_ids), "lights": len(street.light_ids), "width": args.width,
        "gps_sd_m": args.gps_sd, "heading_sd_deg": args.heading_sd, "seed": args.seed, "boxes": n_boxes,
        "detections": int(imported["DETECTION_COUNT"]),
        "seconds": timings, "rows": rows, "method": "multiview", "paper_rows": paper_rows}, indent=1))
    # the image evidence of the R and τ assets (with the OSM prior), and the report of that run
    evidence = qp.run("geotagger:evidence", ASSETS=table("assets_osm_rtau"), SITES=table("sites_rtau"),
                      DETECTIONS=detections, IMAGES=table("views"), CAMERAS=table("cameras_raw"),
                      FOLDER=out / "evidence",
                      OUTPUT=layer("assets_evidence_rtau"))["results"]
    qp.run("geotagger:report", ASSETS=table("assets_evidence_rtau"), SITES=table("sites_rtau"),
           RAW_CAMERAS=table("cameras_raw"), CAMERAS=table("cameras_rtau"), GROUND_TRUTH=table("ground_truth"),
           ROADS=roads, BUILDINGS=buildings, HEATMAP=heatmap, TABLE1=out / "table1.json",
           OUTPUT=out / "report.html")
    print(f"  image evidence: {evidence['CROP_COUNT']:.0f} crops in {out / 'evidence'}", flush=True)
    subprocess.run([sys.executable, str(Path(__file__).with_name("make_project.py")), str(gpkg), str(heatmap),
                    str(out / "moss_street.qgz")], check=True)

    print(f"\nTable 1 (threshold 6 m), Moss Street, {len(survey.pano_ids)} panoramas, seed {args.seed}; "
          "METHOD multiview, and the paper's method on the same cameras beside it:\n")
    print(text)
    print(f"{out}: moss_street.gpkg, moss_street.qgz, report.html, table1.md "
          f"({time.time() - started:.0f} s)")


if __name__ == "__main__":
    main()
