#!/usr/bin/python3
"""Accuracy of both methods (paper: the Krylov MRF; multiview: track formation) on the
DublinTL simulation over a grid of noise, and on the 100k-detection city.

DublinTL: the real 1,307 panorama positions and 192 real lights (testing/sample/dublin_tl),
simulated detections (core.synthetic: 10 % missed, 0.05 false per camera, plus the grid's
false rate, correlated GPS along each drive — a drive = the panoramas of one capture month —
and two heads 0.3 m apart on a share of the poles, counted as one light). Each method runs
with the noise it is told (BEARING_SD, CAMERA_SD, DEPTH_SD = the simulation's) and each
camera's drive (DRIVE_FIELD, as a user gives Mapillary's sequence; --no-drives: none), through
core.triangulation.triangulate: the code the algorithm runs. P/R/F at 6 m (one-to-one),
mean and median error of the matches, and the 95 % ellipse coverage of the matched assets.

The city: bench_triangulate.py's synthetic city at ~100k detections (1 m GPS, 1° bearing),
through the real qgis_process (`--city`): wall time and peak RSS of geotagger:triangulate,
then P/R/F against the city's objects.

Usage: /usr/bin/python3 bench/bench_accuracy.py [--seeds 3] [--quick] [--city] [--prior] [--adjust] [--no-drives]
       [--cell GPS,BEARING,DEPTH[,correlated]]
  --no-drives: the runs are not told each camera's drive (capture month, triangulate's DRIVE_FIELD): all
  cameras are one drive to them, as for a user without a sequence field
  --cell: one cell of the grid, multiview only, per seed: the noise estimated, the camera σ split,
  the replicates' calibration and the 95 % coverage by number of cameras and by neighbour rays
  --quick: the grid's corners only (GPS 0.5/2 m × bearing 1/4° × depth 10/30 %, no correlation) and 1 seed
  default grid: GPS 0.5/1/2 m × bearing 1/2/4° × depth 10/30 % × GPS independent/correlated
  (30 m) × seeds: 36 × seeds runs of each method, about 6 s per run pair here (2 cores), so
  ~11 minutes for 3 seeds.
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, machine_line  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "testing" / "sample" / "dublin_tl"
THRESHOLD = 6.0


def points(path):
    feats = json.loads(Path(path).read_text())["features"]
    xy = np.array([f["geometry"]["coordinates"][:2] for f in feats], float)
    return xy[:, 0], xy[:, 1], feats


def dublin():
    lights = points(SAMPLE / "traffic_lights_2015.geojson")
    cams = points(SAMPLE / "panoramas_2015.geojson")
    drive = np.array([f["properties"].get("year", 0) * 100 + f["properties"].get("month", 0) for f in cams[2]])
    return (lights[0], lights[1]), (cams[0], cams[1]), drive


def simulate(scene, gps, bearing, depth, seed, correlated=False, false_rate=0.05, twin_rate=0.1):
    from street_asset_geotagger.core.synthetic import SimulationOptions, simulate_detections

    (olon, olat), (clon, clat), drive = scene
    return simulate_detections(clon, clat, olon, olat, SimulationOptions(
        gps_sd_m=gps, bearing_sd_deg=bearing, depth_sd_fraction=depth, seed=seed, miss_rate=0.1,
        false_per_camera=0.05, false_rate=false_rate, gps_correlation_m=30.0 if correlated else 0.0,
        twin_rate=twin_rate), camera_drive=drive)


#: whether the runs are given each detection's drive (the capture month), as a user gives a sequence field
GIVE_DRIVES = True


def run_method(det, method, gps, bearing, depth, prior=None):
    from street_asset_geotagger.core.triangulation import triangulate
    from street_asset_geotagger.core.uncertainty import UncertaintyOptions

    noise = UncertaintyOptions(bearing_sd_deg=bearing, camera_sd_m=max(gps, 0.1), depth_sd_fraction=depth)
    t0 = time.perf_counter()
    res = triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, method=method, uncertainty=noise,
                      prior=prior, drive=det.drive if GIVE_DRIVES else None)
    return res, time.perf_counter() - t0


def error_of_all_assets(res, truth_lon, truth_lat):
    """Mean distance of every asset within THRESHOLD of a light to its nearest light: unlike the
    one-to-one matches' error, it does not pick the best of several fragments of one light."""
    from scipy.spatial import cKDTree

    tx, ty = res.frame.to_local(np.asarray(truth_lon), np.asarray(truth_lat))
    d, _ = cKDTree(np.column_stack([tx, ty])).query(np.column_stack(res.objects_xy()))
    d = d[d <= THRESHOLD]
    return float(np.mean(d)) if len(d) else float("nan")


def score(res, truth_lon, truth_lat):
    from street_asset_geotagger.core.metrics import evaluate
    from street_asset_geotagger.core.uncertainty import CHI2_95_2D, mahalanobis2

    lon, lat = res.objects_lonlat()
    ev = evaluate(lon, lat, truth_lon, truth_lat, THRESHOLD)
    coverage = float("nan")
    if ev.tp:
        tx, ty = res.frame.to_local(np.asarray(truth_lon)[ev.truth_index], np.asarray(truth_lat)[ev.truth_index])
        px, py = res.objects_xy()
        cov = res.uncertainty.cov[ev.pred_index]
        m2 = mahalanobis2(cov, tx - px[ev.pred_index], ty - py[ev.pred_index])
        coverage = float(np.mean(np.nan_to_num(m2, nan=np.inf) <= CHI2_95_2D))
    return ev, coverage


def grid(quick, seeds):
    if quick:
        return [(g, b, d, False, s) for g in (0.5, 2.0) for b in (1.0, 4.0) for d in (0.1, 0.3) for s in range(seeds)]
    return [(g, b, d, c, s) for c in (False, True) for g in (0.5, 1.0, 2.0) for b in (1.0, 2.0, 4.0)
            for d in (0.1, 0.3) for s in range(seeds)]


def dublin_grid(args):
    scene = dublin()
    truth = scene[0]
    rows = []
    cases = grid(args.quick, args.seeds)
    started = time.time()
    for gps, bearing, depth, corr, seed in cases:
        det = simulate(scene, gps, bearing, depth, seed, corr)
        out = {"gps": gps, "bearing": bearing, "depth": depth, "correlated": corr, "seed": seed,
               "detections": len(det)}
        for method in ("paper", "multiview"):
            res, secs = run_method(det, method, gps, bearing, depth)
            ev, coverage = score(res, *truth)
            out[method] = dict(p=ev.precision, r=ev.recall, f=ev.f_measure, mean=ev.mean_error_m,
                               median=ev.median_error_m, n=ev.n_detected, coverage=coverage, s=secs,
                               every=error_of_all_assets(res, *truth))
        rows.append(out)
        if args.verbose:
            print(json.dumps(out), flush=True)
    return rows, time.time() - started


def cell_diagnostics(args):
    """One cell of the grid (`--cell GPS,BEARING,DEPTH[,correlated]`), multiview, per seed: the
    noise estimated, the camera σ split into its part that differs between an asset's cameras and
    the part they share, the replicates' calibration of J⁻¹, and the 95 % coverage split by the
    number of cameras of the matched asset and by whether it holds a ray of another light."""
    from street_asset_geotagger.core.uncertainty import CHI2_95_2D, mahalanobis2
    from street_asset_geotagger.core.metrics import evaluate

    parts = args.cell.split(",")
    gps, bearing, depth = (float(v) for v in parts[:3])
    corr = len(parts) > 3 and parts[3].strip().lower() in ("1", "true", "correlated")
    scene = dublin()
    for seed in range(args.seeds):
        det = simulate(scene, gps, bearing, depth, seed, corr)
        res, secs = run_method(det, "multiview", gps, bearing, depth)
        mv = res.multiview
        ev = evaluate(*res.objects_lonlat(), *scene[0], THRESHOLD)
        tx, ty = res.frame.to_local(np.asarray(scene[0][0])[ev.truth_index], np.asarray(scene[0][1])[ev.truth_index])
        pi = ev.pred_index
        m2 = mahalanobis2(res.uncertainty.cov[pi], tx - mv.x[pi], ty - mv.y[pi])
        inside = np.nan_to_num(m2, nan=np.inf) <= CHI2_95_2D
        members = np.flatnonzero(mv.ray_asset >= 0)
        light = np.full(len(mv), -2)
        light[pi] = ev.truth_index
        foreign = np.bincount(mv.ray_asset[members], weights=det.object[members] != light[mv.ray_asset[members]],
                              minlength=len(mv))[pi] > 0
        est = mv.noise_estimated.as_dict() if mv.noise_estimated else {}
        split = [f"{label} {inside[sel].mean():.0%} of {sel.sum()}" for label, sel in (
            ("2–4 cameras", mv.n_views[pi] <= 4), ("5–8", (mv.n_views[pi] >= 5) & (mv.n_views[pi] <= 8)),
            ("≥ 9", mv.n_views[pi] >= 9), ("holding another light's ray", foreign), ("not", ~foreign)) if sel.any()]
        print(f"seed {seed}: F {ev.f_measure:.3f}, error {ev.mean_error_m:.3f} m, coverage {inside.mean():.1%}; "
              f"estimated σb {est.get('bearing_sd_deg', float('nan')):.2f}°, camera σ "
              f"{est.get('camera_sd_m', float('nan')):.2f} m; differing {mv.independent_camera_sd:.2f} m, common "
              f"{mv.common_camera_sd:.2f} m, J⁻¹ × {mv.ellipse_calibration:.2f}; " + ", ".join(split)
              + f" ({secs:.1f} s)", flush=True)


def summarise(rows):
    """Mean over seeds per (gps, bearing, depth, correlated) and method."""
    keys = sorted({(r["correlated"], r["gps"], r["bearing"], r["depth"]) for r in rows})
    lines = ["| GPS σ | bearing σ | depth σ | GPS along drive | method | P | R | F | mean error (m) "
             "| median error (m) | every asset's error (m) | 95 % ellipse coverage |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for corr, gps, bearing, depth in keys:
        sel = [r for r in rows if (r["correlated"], r["gps"], r["bearing"], r["depth"]) == (corr, gps, bearing, depth)]
        for method in ("paper", "multiview"):
            m = {k: float(np.nanmean([r[method][k] for r in sel])) for k in ("p", "r", "f", "mean", "median",
                                                                            "every", "coverage")}
            lines.append(f"| {gps:g} m | {bearing:g}° | {depth:.0%} | {'correlated' if corr else 'independent'} "
                         f"| {method} | {m['p']:.2f} | {m['r']:.2f} | {m['f']:.2f} | {m['mean']:.2f} "
                         f"| {m['median']:.2f} | {m['every']:.2f} | {m['coverage']:.0%} |")
    for method in ("paper", "multiview"):
        cov = [r[method]["coverage"] for r in rows]
        cells = {}
        for r in rows:
            cells.setdefault((r["correlated"], r["gps"], r["bearing"], r["depth"]), []).append(r[method]["coverage"])
        cell_cov = [np.nanmean(v) for v in cells.values()]
        lines.append(f"\n{method}: F mean {np.mean([r[method]['f'] for r in rows]):.3f}, "
                     f"mean error {np.nanmean([r[method]['mean'] for r in rows]):.3f} m, 95 % ellipse coverage "
                     f"{np.nanmin(cell_cov):.1%}–{np.nanmax(cell_cov):.1%} (min–max over cells, means over seeds), "
                     f"{np.nanmin(cov):.0%}–{np.nanmax(cov):.0%} (min–max over runs), "
                     f"{np.mean([r[method]['s'] for r in rows]):.2f} s a run")
    return "\n".join(lines)


def target_row(seeds):
    """The issue's target scenario: GPS 1 m, bearing 2°, depth 20 %, both methods."""
    scene = dublin()
    lines = ["| method | seed | detections | assets | P | R | F | mean error (m) | median error (m) | coverage |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for seed in range(seeds):
        det = simulate(scene, 1.0, 2.0, 0.2, seed, False, false_rate=0.0, twin_rate=0.0)
        for method in ("paper", "multiview"):
            res, _ = run_method(det, method, 1.0, 2.0, 0.2)
            ev, cov = score(res, *scene[0])
            lines.append(f"| {method} | {seed} | {len(det)} | {ev.n_detected} | {ev.precision:.2f} | {ev.recall:.2f} "
                         f"| {ev.f_measure:.2f} | {ev.mean_error_m:.2f} | {ev.median_error_m:.2f} | {cov:.0%} |")
            if method == "multiview" and res.multiview.log:
                lines.append("|  | " + "; ".join(res.multiview.log) + " |||||||||")
    return "\n".join(lines)


def write_points_gpkg(path, lon, lat, fields):
    """Points (EPSG:4326) with numeric fields into a GeoPackage, through GDAL's ogr."""
    from osgeo import ogr, osr

    ogr.UseExceptions()
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    layer = ds.CreateLayer("detections", srs, ogr.wkbPoint)
    for name, values in fields.items():
        layer.CreateField(ogr.FieldDefn(name, ogr.OFTInteger64 if values.dtype.kind in "iu" else ogr.OFTReal))
    layer.StartTransaction()
    defn = layer.GetLayerDefn()
    cols = {k: v.tolist() for k, v in fields.items()}
    for i, (x, y) in enumerate(zip(lon.tolist(), lat.tolist())):
        f = ogr.Feature(defn)
        for k, v in cols.items():
            f.SetField(k, v[i])
        f.SetGeometry(ogr.CreateGeometryFromWkt(f"POINT ({x!r} {y!r})"))
        layer.CreateFeature(f)
    layer.CommitTransaction()
    ds = None


def read_points_gpkg(path, name):
    from osgeo import ogr

    ds = ogr.Open(str(path))
    layer = ds.GetLayerByName(name)
    pts = [f.GetGeometryRef().GetPoint_2D() for f in layer]
    xy = np.array(pts, float).reshape(-1, 2)
    return xy[:, 0], xy[:, 1]


def city(args):
    """The 100k-detection city of bench_triangulate.py through the real qgis_process."""
    import resource
    import subprocess
    import tempfile

    import bench_triangulate as C
    from street_asset_geotagger.core.geodesy import LocalFrame
    from street_asset_geotagger.core.metrics import evaluate
    from street_asset_geotagger.testing.headless import QgisProcess

    det, n_cam, n_obj, nx, ny = C.city_of_size(args.city_size)
    cams, objs = C.city(nx, ny, 0)
    frame = LocalFrame(lon0=C.LON0, lat0=C.LAT0)
    centre = [nx * C.BLOCK_M / 2, ny * C.BLOCK_M / 2]
    olon, olat = frame.to_lonlat(objs[:, 0] - centre[0], objs[:, 1] - centre[1])
    seen = {}
    for o, c in zip(det.object.tolist(), det.camera.tolist()):
        if o >= 0:
            seen.setdefault(o, set()).add(c)
    visible = np.array(sorted(k for k, v in seen.items() if len(v) >= 2))
    tmp = Path(tempfile.mkdtemp(prefix="bench_accuracy_"))
    src = tmp / "detections.gpkg"
    write_points_gpkg(src, det.lon, det.lat, {"bearing": det.bearing, "depth": det.depth,
                                              "camera_id": det.camera.astype(np.int64)})
    qp = QgisProcess(REPO / ".build" / "bench-qgis")
    lines = [f"{len(det):,} detections from {n_cam:,} cameras, {len(visible):,} objects seen by ≥ 2 cameras "
             f"(GPS 1 m, bearing 1°, depth 15 %, 10 % missed, 0.05 false per camera)", "",
             "| method | wall time (s) | CPU time (s) | peak RSS (MB) | assets | P | R | F | mean error (m) "
             "| median error (m) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for code, method in ((1, "paper"), (0, "multiview")):
        out = tmp / f"out_{method}.gpkg"
        # each run in a fresh child: its own peak RSS (the largest child so far, so paper runs first)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run([qp.executable, "--json", "run", "geotagger:triangulate", "--", f"INPUT={src}",
                               f"METHOD={code}", f"NODES=ogr:dbname='{out}' table=\"nodes\" (geom)",
                               f"ASSETS=ogr:dbname='{out}' table=\"assets\" (geom)"],
                              env=qp.env, capture_output=True, text=True, stdin=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        rss = after.ru_maxrss / 1024.0
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        if proc.returncode:
            lines.append(f"| {method} | failed: {proc.stderr[-300:]} |")
            continue
        lon, lat = read_points_gpkg(out, "assets")
        ev = evaluate(lon, lat, olon[visible], olat[visible], THRESHOLD)
        lines.append(f"| {method} | {wall:.1f} | {cpu:.1f} | {rss:.0f} | {ev.n_detected:,} | {ev.precision:.3f} "
                     f"| {ev.recall:.3f} "
                     f"| {ev.f_measure:.3f} | {ev.mean_error_m:.2f} | {ev.median_error_m:.2f} |")
        print(lines[-1], flush=True)
    lines.append("\nCPU time: user + system of the qgis_process child (the wall time depends on the machine's load); "
                 f"load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return "\n".join(lines)


def osm_prior_nodes():
    """The DublinTL OSM extract's map prior (geotagger:mapprior in this process): lon, lat, sigma."""
    from street_asset_geotagger.testing.headless import start_qgis

    global _QGIS
    _QGIS = start_qgis()  # kept alive
    import processing
    from qgis.core import QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsProcessingContext, QgsProject

    osm = REPO / "testing" / "sample" / "osm" / "dublin_tl_osm.gpkg"
    res = processing.run("geotagger:mapprior", {"ROADS": f"{osm}|layername=lines",
                                                "BUILDINGS": f"{osm}|layername=multipolygons", "PRIOR": "memory:"},
                         context=QgsProcessingContext())
    layer = res["PRIOR"]
    tr = QgsCoordinateTransform(layer.crs(), QgsCoordinateReferenceSystem("EPSG:4326"), QgsProject.instance())
    pts, sigma = [], []
    for f in layer.getFeatures():
        p = tr.transform(f.geometry().asPoint())
        pts.append((p.x(), p.y()))
        sigma.append(f["sigma_m"])
    pts = np.array(pts)
    return pts[:, 0], pts[:, 1], np.array(sigma, float)


def prior_effect(seeds):
    """Mean error with and without the OSM prior at GPS 1 m, bearing 2°, depth 20 %, both methods."""
    from street_asset_geotagger.core.geodesy import LocalFrame
    from street_asset_geotagger.core.map_prior import MapPrior, kernel_sum

    scene = dublin()
    prior = osm_prior_nodes()
    lines = ["| method | seed | error without prior (m) | with prior (m) | change | mean prior shift (m) |",
             "|---|---|---|---|---|---|"]
    change = {"paper": [], "multiview": []}
    for seed in range(seeds):
        det = simulate(scene, 1.0, 2.0, 0.2, seed, False, false_rate=0.0, twin_rate=0.0)
        for method in ("paper", "multiview"):
            plain, _ = run_method(det, method, 1.0, 2.0, 0.2)
            with_prior, _ = run_method(det, method, 1.0, 2.0, 0.2, prior=prior)
            e0, e1 = score(plain, *scene[0])[0].mean_error_m, score(with_prior, *scene[0])[0].mean_error_m
            change[method].append(e1 / e0 - 1.0)
            lines.append(f"| {method} | {seed} | {e0:.3f} | {e1:.3f} | {e1 / e0 - 1.0:+.1%} "
                         f"| {np.mean(with_prior.refinement.shift_m):.3f} |")
    frame = LocalFrame.around(*scene[0])
    k = kernel_sum(MapPrior(*frame.to_local(prior[0], prior[1]), prior[2]), *frame.to_local(*scene[0]))
    lines.append(f"\nK (the prior's kernel sum) at the 192 true lights: median {np.median(k):.2f}, "
                 f"{np.mean(k > 0.5):.0%} above 0.5 (W = 1 − K below 0.5: the prior counts them improbable). "
                 "Mean change: " + ", ".join(f"{m} {np.mean(v):+.1%}" for m, v in change.items()))
    return "\n".join(lines)


def adjustment_effect(seeds):
    """Multiview's mean error with the joint camera adjustment off and on, over the grid."""
    from street_asset_geotagger.core.metrics import evaluate
    from street_asset_geotagger.core.multiview import MultiviewOptions
    from street_asset_geotagger.core.triangulation import triangulate

    scene = dublin()
    lines = ["| GPS σ | bearing σ | depth σ | GPS along drive | mean error, cameras not adjusted (m) | adjusted (m) "
             "| change | F not adjusted | F adjusted |", "|---|---|---|---|---|---|---|---|---|"]
    changes = []
    for gps, bearing, depth, corr, _ in grid(False, 1):
        err, f = [], []
        for adjust in (False, True):
            e, ff = [], []
            for seed in range(seeds):
                det = simulate(scene, gps, bearing, depth, seed, corr)
                options = MultiviewOptions(bearing_sd_deg=bearing, camera_sd_m=gps, depth_sd_fraction=depth,
                                           adjust_cameras=adjust)
                res = triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, method="multiview",
                                  multiview_options=options)
                ev = evaluate(*res.objects_lonlat(), *scene[0], THRESHOLD)
                e.append(ev.mean_error_m)
                ff.append(ev.f_measure)
            err.append(np.mean(e))
            f.append(np.mean(ff))
        changes.append(err[1] / err[0] - 1.0)
        lines.append(f"| {gps:g} m | {bearing:g}° | {depth:.0%} | {'correlated' if corr else 'independent'} "
                     f"| {err[0]:.2f} | {err[1]:.2f} | {changes[-1]:+.1%} | {f[0]:.2f} | {f[1]:.2f} |")
        print(lines[-1], flush=True)
    lines.append(f"\nchange of the mean error: {min(changes):+.1%} to {max(changes):+.1%}, "
                 f"mean {np.mean(changes):+.1%}")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="the grid's corners, 1 seed unless --seeds")
    parser.add_argument("--target-only", action="store_true", help="only the target scenario rows")
    parser.add_argument("--city", action="store_true", help="also the 100k city through qgis_process")
    parser.add_argument("--city-only", action="store_true", help="only the 100k city")
    parser.add_argument("--city-size", type=int, default=100000)
    parser.add_argument("--prior", action="store_true", help="the OSM prior's effect on the error (needs QGIS)")
    parser.add_argument("--adjust", action="store_true", help="multiview with the camera adjustment off and on")
    parser.add_argument("--cell", help="one cell, GPS,BEARING,DEPTH[,correlated]: multiview's ellipse diagnostics "
                                       "per seed")
    parser.add_argument("--verbose", action="store_true")
    parser.add_argument("--no-drives", action="store_true", help="do not give the runs the cameras' drives")
    args = parser.parse_args()
    global GIVE_DRIVES
    GIVE_DRIVES = not args.no_drives
    import_package()
    print(machine_line(), flush=True)
    if args.cell:
        cell_diagnostics(args)
        return
    if args.city or args.city_only:
        print("\nThe city through qgis_process (geotagger:triangulate, GeoPackage in and out):\n")
        print(city(args), flush=True)
        if args.city_only:
            return
    if args.adjust:
        print("\nThe joint camera adjustment (multiview), means over seeds:\n")
        print(adjustment_effect(args.seeds), flush=True)
        return
    if args.prior:
        print("\nThe OSM prior (testing/sample/osm) at GPS 1 m, bearing 2°, depth 20 %:\n")
        print(prior_effect(args.seeds), flush=True)
        return
    print("\nDublinTL simulation at GPS 1 m, bearing 2°, depth 20 % (10 % missed, 0.05 false per camera):\n")
    print(target_row(args.seeds), flush=True)
    if args.target_only:
        return
    rows, secs = dublin_grid(args)
    print(f"\nDublinTL grid ({len(rows)} simulations, {secs:.0f} s; plus false rate 5 %, 10 % of lights "
          "two heads 0.3 m apart; correlated = 30 m correlation length per drive):\n")
    print(summarise(rows), flush=True)


if __name__ == "__main__":
    main()
