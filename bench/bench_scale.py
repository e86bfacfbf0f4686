#!/usr/bin/python3
"""Scale (issue 16): SfM time per panorama, one job against tiles on a Dask LocalCluster, and
triangulate in cells on the LocalCluster at a city's size: wall time, peak memory per worker.

Usage: /usr/bin/python3 bench/bench_scale.py [--sfm-sizes 20,40] [--sfm-modes one,tiles] [--width 1024]
       [--tile-length 60] [--detections 1000000] [--cell-size 1000] [--workers 2] [--skip-sfm] [--skip-triangulate]
The issue's sizes are --sfm-sizes 100,300,1000 (hours on 2 cores: panoramas are rendered first).
"""
import argparse
import resource
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, load_average, machine_line, maxrss_mb  # noqa: E402

import_package()
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))



def _worker_peak_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def sfm_rows(sizes, width, tile_length, overlap, workers, cache, modes=("one", "tiles")):
    from sfm_scenes import render_survey
    from street_asset_geotagger.core.sfm import Pipeline
    from street_asset_geotagger.core.sfm_job import SfmCamera, SfmJob, SfmOptions
    from street_asset_geotagger.core.sfm_tiles import correct_in_tiles
    from street_asset_geotagger.dependencies import python_executable

    rows = ["| panoramas | one job (s) | s / panorama | registered | tiles | tiled (s) | s / panorama | registered "
            "| load (1, 5, 15 min) before → after |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for n in sizes:
        t0 = time.perf_counter()
        s = render_survey(Path(cache) / f"pano_{n}_{width}", n=n, width=width)
        print(f"{n} panoramas rendered (or found) in {time.perf_counter() - t0:.0f} s, not counted", flush=True)
        before = load_average()
        cams = [SfmCamera(pano_id=f"p{i:04d}", image=str(img), x=float(s.gps_xy[i, 0]), y=float(s.gps_xy[i, 1]),
                          z=2.5, heading=None, width=width, height=width // 2) for i, img in enumerate(s.images)]
        cells = []
        for mode in ("one", "tiles"):
            if mode not in modes:  # not run: its cells stay empty
                cells += ["—"] * (4 if mode == "tiles" else 3)
                continue
            ws = Path(cache) / f"ws_{mode}_{n}_{width}"
            shutil.rmtree(ws, ignore_errors=True)
            job = SfmJob(str(ws), cams, SfmOptions(max_features=2000, gps_sigma_m=2.0))
            t0 = time.perf_counter()
            if mode == "one":
                results = {r.pano_id: r for r in Pipeline(job).run()}
                tiles = 1
            else:
                tiled = correct_in_tiles(job, tile_length, overlap, python=python_executable(), n_workers=workers)
                results, tiles = tiled.results, 1 + max(tiled.tile_of.values())
            wall = time.perf_counter() - t0
            cells += [f"{wall:.0f}", f"{wall / n:.2f}", str(sum(r.registered for r in results.values()))]
            if mode == "tiles":
                cells.insert(len(cells) - 3, str(tiles))
        rows.append(f"| {n} | " + " | ".join(cells) + f" | {before} → {load_average()} |")
        print(rows[-1], flush=True)
    return rows


def triangulate_rows(target, cell_size, workers):
    import distributed

    import bench_triangulate as city
    from street_asset_geotagger.core.triangulation_tiles import merged_objects, triangulate_in_cells
    from street_asset_geotagger.dependencies import python_executable

    per_segment = city.detections_per_segment(0)
    t0 = time.perf_counter()
    det = city.city_for(target, 0, per_segment)[0]
    simulate_s = time.perf_counter() - t0
    import multiprocessing

    multiprocessing.get_context("spawn").set_executable(python_executable())
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40, memory_limit=0) as cluster, distributed.Client(cluster) as client:
        t0 = time.perf_counter()
        parts = triangulate_in_cells(det.lon, det.lat, det.bearing, det.depth, det.camera, cell_size,
                                     scheduler=cluster.scheduler_address, method="multiview")
        wall = time.perf_counter() - t0
        peaks = sorted(client.run(_worker_peak_mb).values())
    assets = len(merged_objects(parts))
    return ["| detections | cells | wall (s) | assets | peak RSS per worker (MB) | client peak RSS (MB) |",
            "|---:|---:|---:|---:|---:|---:|",
            f"| {len(det):,} | {len(parts)} of {cell_size:g} m | {wall:.0f} | {assets:,} | "
            f"{' / '.join(f'{p:.0f}' for p in peaks)} | {maxrss_mb():.0f} |",
            f"(simulating the city took {simulate_s:.0f} s, not counted)"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sfm-sizes", default="20,40")
    parser.add_argument("--sfm-modes", default="one,tiles", help="one job, tiles, or both (comma separated)")
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--tile-length", type=float, default=60.0)
    parser.add_argument("--tile-overlap", type=float, default=20.0)
    parser.add_argument("--detections", type=int, default=1_000_000)
    parser.add_argument("--cell-size", type=float, default=1000.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cache", default="/tmp/geotagger_bench_scale")
    parser.add_argument("--skip-sfm", action="store_true")
    parser.add_argument("--skip-triangulate", action="store_true")
    args = parser.parse_args()
    lines = []
    if not args.skip_sfm:
        lines += ["SfM, panoramas every 5 m, GPS σ 2 m, 2000 features a view, "
                  f"{args.width}×{args.width // 2}, tiles of {args.tile_length:g} m sharing {args.tile_overlap:g} m "
                  f"on {args.workers} workers:", ""]
        lines += sfm_rows([int(s) for s in args.sfm_sizes.split(",")], args.width, args.tile_length,
                          args.tile_overlap, args.workers, args.cache, args.sfm_modes.split(","))
        lines.append("")
    if not args.skip_triangulate:
        lines += [f"triangulate (multiview) in cells on a LocalCluster of {args.workers} workers:", ""]
        lines += triangulate_rows(args.detections, args.cell_size, args.workers)
    lines += ["", machine_line()]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
