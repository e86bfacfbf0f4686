#!/usr/bin/python3
"""Benchmark of core.triangulation.triangulate on synthetic cities of growing size.

A city is a grid of streets (blocks of BLOCK_M metres), with a camera every ~CAMERA_STEP_M
metres along every street (jittered), traffic lights at the corners of every crossing and
poles along both sides of every street. Detections come from core.synthetic with 1 m GPS
noise and 1° bearing noise. The number of blocks is chosen so that the number of
detections is close to each target size.

Each size is measured in a fresh child process (this script re-invoked with --child), so
that sizes do not contaminate each other's memory high-water mark. The parent simulates
the detections and hands them over in an .npz file; the child imports everything, loads the
detections, records its RSS high-water mark (the baseline), then runs triangulate once.
"peak RSS" is the child's getrusage(RUSAGE_SELF).ru_maxrss at the end (whole process,
imports and input included); "Δ" is that minus the baseline, i.e. what triangulate added.
1 MB here is 2**20 bytes.

Stage times come from wrapping the functions triangulate calls (in the child only, by
rebinding the names in core.triangulation): the code measured is the code users run.

Usage:  /usr/bin/python3 bench/bench_triangulate.py [--sizes 1000,10000,100000] [--seed 0]
        [--profile]   (cProfile the triangulate call in each child, print the top entries)
Target (not asserted): 100k detections under 60 s and under 2 GB on 2 cores.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, machine_line, maxrss_mb  # noqa: E402


#: City layout, in metres.
BLOCK_M = 80.0
CAMERA_STEP_M = 8.0
CAMERA_JITTER_ALONG_M = 1.0  # uniform ± along the street
CAMERA_JITTER_ACROSS_M = 0.5  # sd across the street (lane changes)
SIDE_OFFSET_M = 7.0  # street axis → kerb-side objects
POLE_STEP_M = 20.0  # poles along each side of a street
OBJECT_JITTER_M = 0.5
LON0, LAT0 = -6.26, 53.35




# --------------------------------------------------------------------------- the city

def city(nx, ny, seed):
    """Cameras and objects (local metres) of a city of nx × ny blocks."""
    import numpy as np

    rng = np.random.default_rng(seed)
    width, height = nx * BLOCK_M, ny * BLOCK_M
    cams, objs = [], []

    def street(x0, y0, length, horizontal):
        # cameras along the axis
        s = np.arange(0.0, length + 1e-9, CAMERA_STEP_M)
        s = np.clip(s + rng.uniform(-CAMERA_JITTER_ALONG_M, CAMERA_JITTER_ALONG_M, len(s)), 0, length)
        a = rng.normal(0.0, CAMERA_JITTER_ACROSS_M, len(s))
        cams.append(np.column_stack([x0 + s, y0 + a]) if horizontal else np.column_stack([x0 + a, y0 + s]))
        # poles along both sides, staggered, away from the crossings (the corners have lights)
        for side, phase in ((1.0, 0.5), (-1.0, 0.0)):
            p = np.arange((phase + 0.5) * POLE_STEP_M, length - 0.5 * POLE_STEP_M + 1e-9, POLE_STEP_M)
            blockpos = np.mod(p, BLOCK_M)
            p = p[(blockpos > SIDE_OFFSET_M + 3) & (blockpos < BLOCK_M - SIDE_OFFSET_M - 3)]
            q = np.full(len(p), side * SIDE_OFFSET_M)
            objs.append(np.column_stack([x0 + p, y0 + q]) if horizontal else np.column_stack([x0 + q, y0 + p]))

    for j in range(ny + 1):
        street(0.0, j * BLOCK_M, width, True)
    for i in range(nx + 1):
        street(i * BLOCK_M, 0.0, height, False)
    # traffic lights on the four corners of every crossing
    gx, gy = np.meshgrid(np.arange(nx + 1) * BLOCK_M, np.arange(ny + 1) * BLOCK_M)
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            objs.append(np.column_stack([gx.ravel() + sx * SIDE_OFFSET_M, gy.ravel() + sy * SIDE_OFFSET_M]))
    cams = np.concatenate(cams)
    objs = np.concatenate(objs)
    objs = objs + rng.normal(0.0, OBJECT_JITTER_M, objs.shape)
    return cams, objs


def simulate(nx, ny, seed):
    from street_asset_geotagger.core.geodesy import LocalFrame
    from street_asset_geotagger.core.synthetic import SimulationOptions, simulate_detections

    cams, objs = city(nx, ny, seed)
    frame = LocalFrame(lon0=LON0, lat0=LAT0)
    # centre the city on the frame's origin
    centre = [nx * BLOCK_M / 2, ny * BLOCK_M / 2]
    clon, clat = frame.to_lonlat(cams[:, 0] - centre[0], cams[:, 1] - centre[1])
    olon, olat = frame.to_lonlat(objs[:, 0] - centre[0], objs[:, 1] - centre[1])
    det = simulate_detections(clon, clat, olon, olat,
                              SimulationOptions(gps_sd_m=1.0, bearing_sd_deg=1.0, seed=seed))
    return det, len(cams), len(objs)


def _n_segments(nx, ny):
    return (ny + 1) * nx + (nx + 1) * ny


def city_for(target, seed, per_segment):
    """Simulate the city (aspect ratio ≤ 2) whose detection count is closest to target."""
    candidates = []
    for nx in range(1, 400):
        for ny in range((nx + 1) // 2, nx + 1):
            est = _n_segments(nx, ny) * per_segment
            if 0.8 * target <= est <= 1.25 * target or nx == ny == 1:
                candidates.append((abs(est - target) + 1e-3 * (nx - ny), nx, ny))
    candidates.sort()
    best = None
    for _, nx, ny in candidates[:4]:  # the estimate is close; settle among the best four
        det, n_cam, n_obj = simulate(nx, ny, seed)
        if best is None or abs(len(det) - target) < abs(len(best[0]) - target):
            best = (det, n_cam, n_obj, nx, ny)
    return best


def detections_per_segment(seed):
    """Detections per street segment (one block side), from a 4 × 4 pilot city."""
    pilot, _, _ = simulate(4, 4, seed)
    return len(pilot) / _n_segments(4, 4)


def city_of_size(target, seed=0):
    """city_for with the detections per segment of a pilot city (detections_per_segment)."""
    return city_for(target, seed, detections_per_segment(seed))


# --------------------------------------------------------------------------- the child

def child(path, profile):
    import numpy as np

    import_package()
    from street_asset_geotagger.core import triangulation as T

    data = np.load(path)
    lon, lat, bearing, depth, camera = (data[k] for k in ("lon", "lat", "bearing", "depth", "camera"))
    times, rss = {}, {}

    def timed(stage, fn):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            out = fn(*args, **kwargs)
            times[stage] = times.get(stage, 0.0) + time.perf_counter() - t0
            rss[stage] = maxrss_mb()
            return out
        return wrapper

    for name, stage in (("camera_index", "rays"), ("rays_from_detections", "rays"),
                        ("admissible_intersections", "intersections"), ("icm", "icm"),
                        ("ray_sites", "clustering"), ("cluster_sites", "clustering"),
                        ("node_objects", "clustering")):
        setattr(T, name, timed(stage, getattr(T, name)))

    baseline = maxrss_mb()
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    if profile:
        import cProfile
        import io
        import pstats

        prof = cProfile.Profile()
        result = prof.runcall(T.triangulate, lon, lat, bearing, depth, camera)
    else:
        result = T.triangulate(lon, lat, bearing, depth, camera)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    peak = maxrss_mb()
    if profile:
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(15)
        sys.stderr.write(out.getvalue())
    report = dict(
        detections=len(lon), cameras=int(result.rays.n_cameras), nodes=len(result.nodes),
        positive=int(np.count_nonzero(result.labels)), assets=len(result.objects),
        sites=len(result.sites), time=wall, cpu=cpu, stages=times, stage_rss=rss,
        baseline_mb=baseline, peak_mb=peak,
        energy=[result.energy_history[0], result.energy_history[-1]],
    )
    print("RESULT " + json.dumps(report))


# --------------------------------------------------------------------------- the parent


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="1000,10000,100000",
                        help="target numbers of detections, comma-separated")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="cProfile each triangulate call (slower)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.profile)
        return

    import numpy as np

    import_package()
    sizes = [int(float(s)) for s in args.sizes.split(",") if s.strip()]
    if any(s <= 0 for s in sizes):
        parser.error("sizes must be positive")
    print(machine_line(), flush=True)

    per_segment = detections_per_segment(args.seed)

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_triangulate_") as tmp:
        for target in sizes:
            t0 = time.perf_counter()
            det, n_cam, n_obj, nx, ny = city_for(target, args.seed, per_segment)
            gen = time.perf_counter() - t0
            seen2 = {}
            real = det.object >= 0
            for o, c in zip(det.object[real].tolist(), det.camera[real].tolist()):
                seen2.setdefault(o, set()).add(c)
            n_true = sum(len(c) >= 2 for c in seen2.values())
            print(f"target {target}: {nx}×{ny} blocks ({nx * BLOCK_M:.0f} m × {ny * BLOCK_M:.0f} m), "
                  f"{n_cam} cameras, {n_obj} objects ({n_true} seen by ≥2 cameras), "
                  f"{len(det)} detections ({len(det) / max(n_cam, 1):.1f}/camera, "
                  f"{np.mean(det.object < 0):.1%} false); simulated in {gen:.1f} s", flush=True)
            path = os.path.join(tmp, f"det_{target}.npz")
            np.savez(path, lon=det.lon, lat=det.lat, bearing=det.bearing, depth=det.depth, camera=det.camera)
            del det
            cmd = [sys.executable, os.path.abspath(__file__), "--child", path, "--seed", str(args.seed)]
            if args.profile:
                cmd.append("--profile")
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
            line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
            if proc.returncode != 0 or not line:
                print(f"  child failed (exit {proc.returncode})\n{proc.stdout}", flush=True)
                continue
            r = json.loads(line[-1][len("RESULT "):])
            r.update(target=target, true_objects=n_true, grid=f"{nx}×{ny}")
            rows.append(r)
            print(f"  done in {r['time']:.2f} s, peak RSS {r['peak_mb']:.0f} MB", flush=True)

    print()
    print(machine_line())
    print()
    print("| detections | cameras | nodes | positive | assets | time (s) | peak RSS (MB) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['detections']:,} | {r['cameras']:,} | {r['nodes']:,} | {r['positive']:,} | "
              f"{r['assets']:,} | {r['time']:.2f} | {r['peak_mb']:.0f} |")
    print()
    print("Stages (s; wall clock, each in a fresh process). Δ RSS = peak − baseline after imports and input;")
    print("'RSS after' = the high-water mark when the stage returned.")
    print()
    print("| detections | grid | true objects (≥2 cams) | rays | intersections | ICM | clustering | other "
          "| CPU (s) | baseline RSS (MB) | Δ RSS (MB) | RSS after intersections / ICM (MB) |")
    print("|---:|:--|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        st, sr = r["stages"], r["stage_rss"]
        other = r["time"] - sum(st.values())
        print(f"| {r['detections']:,} | {r['grid']} | {r['true_objects']:,} | {st.get('rays', 0):.2f} | "
              f"{st.get('intersections', 0):.2f} | {st.get('icm', 0):.2f} | {st.get('clustering', 0):.2f} | "
              f"{other:.2f} | {r['cpu']:.2f} | {r['baseline_mb']:.0f} | {r['peak_mb'] - r['baseline_mb']:.0f} | "
              f"{sr.get('intersections', 0):.0f} / {sr.get('icm', 0):.0f} |")
    big = [r for r in rows if r["detections"] >= 50_000]
    for r in big:
        flag = "OK" if r["time"] < 60 and r["peak_mb"] < 2048 else "MISSED"
        print(f"\nTarget (100k detections < 60 s, < 2 GB): {r['detections']:,} detections took "
              f"{r['time']:.1f} s, {r['peak_mb']:.0f} MB peak RSS → {flag}")


if __name__ == "__main__":
    main()
