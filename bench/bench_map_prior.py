#!/usr/bin/python3
"""Benchmark of core.map_prior on a synthetic city of 1 km²: the heat map and W at sites.

The city prior: a grid of streets (centre lines every BLOCK_M metres, both ways, across the
square km), densified to a node every NODE_STEP_M metres with σ ROAD_SIGMA_M; and in every
block rows of terraced buildings along its four sides (façades SETBACK_M from the street
centre lines, random widths and depths), each outline densified every NODE_STEP_M metres with
σ BUILDING_SIGMA_M. Coincident nodes (closing vertices, junctions, shared corners) are removed
with core.map_prior.dedupe_nodes, as the plugin does.

Cases:
  heat    heat_grid of the square km at CELL_M (4000 × 4000 = 16 million cells at 0.25 m)
  weight  weight() of N_SITES sites, uniformly random in the same square km

Each case runs in a fresh child process (this script re-invoked with --child), so that cases
do not contaminate each other's memory high-water mark. The parent builds the prior (and the
sites) and hands them over in an .npz file; the child imports everything, loads the input,
records its RSS high-water mark (the baseline), then times the call (building the MapPrior
included; for `weight` that includes the k-d trees). "peak RSS" is the child's
getrusage(RUSAGE_SELF).ru_maxrss at the end (whole process, imports and input included);
"Δ" is that minus the baseline. 1 MB here is 2**20 bytes.

Usage:  /usr/bin/python3 bench/bench_map_prior.py [--cell 0.25] [--sites 100000] [--seed 0]
Target (not asserted): each case under 30 s on 2 cores.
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
EXTENT_M = 1000.0
BLOCK_M = 100.0  # street centre lines at 0, 100, …, 1000 both ways
NODE_STEP_M = 5.0
ROAD_SIGMA_M = 2.0
BUILDING_SIGMA_M = 1.0
SETBACK_M = 9.0  # street centre line → façade (half carriageway + pavement)
BUILDING_WIDTH_M = (6.0, 15.0)  # uniform, along the street
BUILDING_DEPTH_M = (10.0, 16.0)  # uniform, into the block
TARGET_S = 30.0




# --------------------------------------------------------------------------- the city

def densify_ring(xs, ys, step):
    """Nodes every ≤ step metres along a closed polygon (vertices given without closing one);
    every edge's both ends are emitted, as a QGIS densify-and-extract-vertices would."""
    import numpy as np

    out_x, out_y = [], []
    n = len(xs)
    for i in range(n + 1):  # the closing vertex included, as in a ring's vertex list
        j = i % n
        out_x.append(xs[j])
        out_y.append(ys[j])
        if i == n:
            break
        k = (i + 1) % n
        length = float(np.hypot(xs[k] - xs[j], ys[k] - ys[j]))
        m = int(np.ceil(length / step - 1e-9))
        for t in np.arange(1, m) / max(m, 1):
            out_x.append(xs[j] + t * (xs[k] - xs[j]))
            out_y.append(ys[j] + t * (ys[k] - ys[j]))
    return out_x, out_y


def city_prior(seed):
    """(x, y, sigma, counts) of the map nodes of the synthetic square km."""
    import numpy as np

    from street_asset_geotagger.core.map_prior import dedupe_nodes

    rng = np.random.default_rng(seed)
    lines = np.arange(0.0, EXTENT_M + 1e-9, BLOCK_M)
    s = np.arange(0.0, EXTENT_M + 1e-9, NODE_STEP_M)
    rx, ry = [], []
    for c in lines:  # every street as one way, its junctions shared with the crossing ways
        rx += [s, np.full(len(s), c)]
        ry += [np.full(len(s), c), s]
    rx, ry = np.concatenate(rx[0::2] + rx[1::2]), np.concatenate(ry[0::2] + ry[1::2])
    raw_road = len(rx)
    keep = dedupe_nodes(rx, ry)
    rx, ry = rx[keep], ry[keep]

    bx, by, n_buildings = [], [], 0

    def row(u0, u1, depth_sign, place):
        """Buildings side by side from u0 to u1 along a block side; place(u, d) → (x, y)."""
        nonlocal n_buildings
        u = u0
        while u1 - u > 1e-9:
            w = rng.uniform(*BUILDING_WIDTH_M)
            if u1 - (u + w) < BUILDING_WIDTH_M[0]:  # no sliver at the end of the row
                w = u1 - u
            d = rng.uniform(*BUILDING_DEPTH_M) * depth_sign
            corners = [place(u, 0.0), place(u + w, 0.0), place(u + w, d), place(u, d)]
            xs, ys = densify_ring([c[0] for c in corners], [c[1] for c in corners], NODE_STEP_M)
            bx.extend(xs)
            by.extend(ys)
            n_buildings += 1
            u += w

    for x0 in lines[:-1]:
        for y0 in lines[:-1]:
            lo, hi = SETBACK_M, BLOCK_M - SETBACK_M
            depth = BUILDING_DEPTH_M[1]
            # south and north rows span the block; west and east rows fit between them
            row(lo, hi, 1.0, lambda u, d, x0=x0, y0=y0: (x0 + u, y0 + lo + d))
            row(lo, hi, -1.0, lambda u, d, x0=x0, y0=y0: (x0 + u, y0 + hi + d))
            row(lo + depth, hi - depth, 1.0, lambda u, d, x0=x0, y0=y0: (x0 + lo + d, y0 + u))
            row(lo + depth, hi - depth, -1.0, lambda u, d, x0=x0, y0=y0: (x0 + hi + d, y0 + u))
    bx, by = np.asarray(bx), np.asarray(by)
    raw_building = len(bx)
    keep = dedupe_nodes(bx, by)
    bx, by = bx[keep], by[keep]

    x = np.concatenate([rx, bx])
    y = np.concatenate([ry, by])
    sigma = np.concatenate([np.full(len(rx), ROAD_SIGMA_M), np.full(len(bx), BUILDING_SIGMA_M)])
    counts = dict(road_nodes=len(rx), road_raw=raw_road, building_nodes=len(bx),
                  building_raw=raw_building, buildings=n_buildings, streets=2 * len(lines))
    return x, y, sigma, counts


# --------------------------------------------------------------------------- the child

def child(path, case, cell):
    import numpy as np

    import_package()
    from street_asset_geotagger.core import map_prior as mp

    data = np.load(path)
    x, y, sigma = data["x"], data["y"], data["sigma"]
    sx, sy = (data["sx"], data["sy"]) if case == "weight" else (None, None)
    baseline = maxrss_mb()
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    prior = mp.MapPrior(x, y, sigma)
    if case == "heat":
        grid = mp.Grid.covering(0.0, 0.0, EXTENT_M, EXTENT_M, cell)
        out = mp.heat_grid(prior, grid)
        size = f"{grid.width} × {grid.height} = {grid.width * grid.height:,} cells"
    else:
        out = mp.weight(prior, sx, sy)
        size = f"{len(sx):,} sites"
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    peak = maxrss_mb()
    report = dict(case=case, size=size, time=wall, cpu=cpu, baseline_mb=baseline, peak_mb=peak,
                  w_zero=float(np.mean(out == 0)), w_one=float(np.mean(out == 1)),
                  w_mean=float(np.mean(out)), w_min=float(out.min()), w_max=float(out.max()))
    print("RESULT " + json.dumps(report))


# --------------------------------------------------------------------------- the parent


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cell", type=float, default=0.25, help="heat-map cell size (m)")
    parser.add_argument("--sites", type=int, default=100_000, help="sites for the W case")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--case", choices=("heat", "weight"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.case, args.cell)
        return
    if not args.cell > 0 or args.sites <= 0:
        parser.error("--cell and --sites must be positive")

    import numpy as np

    import_package()
    print(machine_line(), flush=True)
    t0 = time.perf_counter()
    x, y, sigma, n = city_prior(args.seed)
    rng = np.random.default_rng(args.seed + 1)
    sx, sy = rng.uniform(0.0, EXTENT_M, (2, args.sites))
    print(f"City of {EXTENT_M:.0f} m × {EXTENT_M:.0f} m: {n['streets']} streets (every "
          f"{BLOCK_M:.0f} m) → {n['road_nodes']:,} road nodes (σ {ROAD_SIGMA_M:g} m; "
          f"{n['road_raw']:,} before dedupe); {n['buildings']:,} buildings → "
          f"{n['building_nodes']:,} building nodes (σ {BUILDING_SIGMA_M:g} m; "
          f"{n['building_raw']:,} before dedupe); {len(x):,} map nodes in all; "
          f"built in {time.perf_counter() - t0:.1f} s", flush=True)

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_map_prior_") as tmp:
        path = os.path.join(tmp, "prior.npz")
        np.savez(path, x=x, y=y, sigma=sigma, sx=sx, sy=sy)
        for case in ("heat", "weight"):
            cmd = [sys.executable, os.path.abspath(__file__), "--child", path, "--case", case,
                   "--cell", repr(args.cell)]
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
            line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
            if proc.returncode != 0 or not line:
                print(f"  {case}: child failed (exit {proc.returncode})\n{proc.stdout}", flush=True)
                continue
            r = json.loads(line[-1][len("RESULT "):])
            rows.append(r)
            print(f"  {case}: {r['size']} in {r['time']:.2f} s, peak RSS {r['peak_mb']:.0f} MB",
                  flush=True)

    label = {"heat": f"heat map, 1 km² at {args.cell:g} m", "weight": "W at random sites"}
    print()
    print(machine_line())
    print(f"Prior: {len(x):,} map nodes ({n['road_nodes']:,} road σ {ROAD_SIGMA_M:g} m, "
          f"{n['building_nodes']:,} building σ {BUILDING_SIGMA_M:g} m, {n['buildings']:,} buildings)")
    print()
    print("| case | size | time (s, wall) | CPU (s) | peak RSS (MB) | baseline RSS (MB) | Δ RSS (MB) "
          "| W = 0 | W = 1 | mean W |")
    print("|:--|:--|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {label[r['case']]} | {r['size']} | {r['time']:.2f} | {r['cpu']:.2f} | "
              f"{r['peak_mb']:.0f} | {r['baseline_mb']:.0f} | {r['peak_mb'] - r['baseline_mb']:.0f} | "
              f"{r['w_zero']:.1%} | {r['w_one']:.1%} | {r['w_mean']:.3f} |")
    for r in rows:
        flag = "OK" if r["time"] < TARGET_S else "MISSED"
        print(f"\nTarget ({label[r['case']]} < {TARGET_S:.0f} s): {r['time']:.1f} s → {flag}")


if __name__ == "__main__":
    main()
