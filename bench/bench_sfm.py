#!/usr/bin/python3
"""Time per stage of the SfM camera correction (core.sfm.Pipeline, the code correctcameras
runs in its worker) on rendered street surveys of 2048×1024 panoramas, against exhaustive
matching of the same views.

Usage: /usr/bin/python3 bench/bench_sfm.py [--sizes 10,50,112] [--width 2048] [--features 6000]
       [--exhaustive-max 10] [--cache /tmp/geotagger_bench_sfm]
Panoramas are rendered once into the cache folder (render time is reported apart). Exhaustive
matching (every pair of views, what COLMAP's exhaustive matcher does) is timed on the same
features for sizes up to --exhaustive-max; for larger sizes its time is extrapolated from the
measured time per pair and said so.
"""
import argparse
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, machine_line  # noqa: E402

import_package()
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

import numpy as np  # noqa: E402

from street_asset_geotagger.dependencies import add_vendor_paths  # noqa: E402

add_vendor_paths()


def survey(n, width, cache):
    from sfm_scenes import render_survey

    t = time.perf_counter()
    s = render_survey(Path(cache) / f"{n}_{width}", n=n, width=width)
    return s, time.perf_counter() - t


def run(n, width, features, cache):
    from street_asset_geotagger.core import sfm
    from street_asset_geotagger.testing import reference
    from sfm_scenes import FRAME

    s, render_s = survey(n, width, cache)
    lon, lat = FRAME.to_lonlat(s.gps_xy[:, 0], s.gps_xy[:, 1])
    north = np.degrees(FRAME.north_angle(lon, lat))
    cams = [sfm.SfmCamera(pano_id=f"p{i:03d}", image=img, x=float(s.gps_xy[i, 0]), y=float(s.gps_xy[i, 1]),
                          z=2.5, heading=float((s.gps_heading[i] - north[i]) % 360), width=width,
                          height=width // 2) for i, img in enumerate(s.images)]
    ws = Path(cache) / f"ws_{n}_{width}_{features}"
    shutil.rmtree(ws, ignore_errors=True)
    job = sfm.SfmJob(str(ws), cams, sfm.SfmOptions(max_features=features, gps_sigma_m=2.0))
    marks = {}

    def report(stage, fraction, message=""):
        marks[stage] = time.perf_counter()  # the stage's last report

    pipeline = sfm.Pipeline(job, report)
    t0 = time.perf_counter()
    results = pipeline.run()
    total = time.perf_counter() - t0
    order = ["split", "extract", "match", "map", "register"]
    # a stage runs from the end of the one before it to its own last report
    times, prev = {}, t0
    for k in order:
        times[k] = marks.get(k, prev) - prev
        prev = marks.get(k, prev)
    n_pairs = len(pipeline.pair_list())
    reg = sum(r.registered for r in results)
    true = s.true_xy
    xy = np.array([[r.x, r.y] for r in results])
    rmse = float(np.sqrt(np.mean(np.sum((xy - true) ** 2, axis=1))))
    floor = reference.registration_floor(true, s.gps_xy)
    return dict(n=n, render=render_s, times=times, total=total, pairs=n_pairs, registered=reg, rmse=rmse,
                floor=floor, ws=ws, n_views=len(cams) * job.options.n_views)


def exhaustive(ws):
    import pycolmap

    db = ws / "exhaustive.db"
    shutil.copyfile(ws / "database.db", db)
    with pycolmap.Database.open(db) as d:
        d.clear_matches()
        d.clear_two_view_geometries()
    mo = pycolmap.FeatureMatchingOptions()
    mo.num_threads = 2
    t = time.perf_counter()
    pycolmap.match_exhaustive(db, matching_options=mo, device=pycolmap.Device.cpu)
    return time.perf_counter() - t


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,50,112")
    parser.add_argument("--width", type=int, default=2048)
    parser.add_argument("--features", type=int, default=6000)
    parser.add_argument("--exhaustive-max", type=int, default=10)
    parser.add_argument("--cache", default="/tmp/geotagger_bench_sfm")
    args = parser.parse_args()
    rows = []
    per_pair = None
    for n in [int(v) for v in args.sizes.split(",")]:
        r = run(n, args.width, args.features, args.cache)
        all_pairs = r["n_views"] * (r["n_views"] - 1) // 2
        if n <= args.exhaustive_max:
            ex = exhaustive(r["ws"])
            per_pair = ex / all_pairs
            ex_text = f"{ex:.0f}"
        else:
            ex_text = f"≈{per_pair * all_pairs:.0f} (extrapolated)" if per_pair else "not run"
        rows.append((r, all_pairs, ex_text))
        print(f"done {n}: {r['total']:.0f} s", flush=True)
    print(f"\nSfM camera correction, {args.width}×{args.width // 2} panoramas, 8 views each, "
          f"{args.features} features per view, GPS σ 2 m, heading σ 5°\n")
    print("| panoramas | render (s) | split | extract | match | map | register | total (s) | view pairs "
          "| exhaustive pairs | exhaustive match (s) | registered | position RMSE / floor (m) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r, all_pairs, ex_text in rows:
        t = r["times"]
        print(f"| {r['n']} | {r['render']:.0f} | {t['split']:.0f} | {t['extract']:.0f} | {t['match']:.0f} "
              f"| {t['map']:.0f} | {t['register']:.0f} | {r['total']:.0f} | {r['pairs']:,} | {all_pairs:,} "
              f"| {ex_text} | {r['registered']}/{r['n']} | {r['rmse']:.2f} / {r['floor']:.2f} |")
    print("\n" + machine_line())


if __name__ == "__main__":
    main()
