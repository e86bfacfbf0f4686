#!/usr/bin/python3
"""Benchmark of core.detections: a detector's boxes on the 8 views of many panoramas → the
detections triangulate takes (CSV parsing, geometry, depth from box height, overlap merge).

Each panorama (heading random) has 8 views of 512 px (90°, focal 256 px); each of its objects
(poles at random bearings and distances 3–25 m) is boxed in every view that sees it: two, since
views 45° apart are 90° wide — the merge must make them one detection again. Each size runs in a fresh
process (this script re-invoked with --child) for a clean peak-memory reading.

Usage:  /usr/bin/python3 bench/bench_importdetections.py [--sizes 1000,10000,100000]
Target (not asserted): 100k boxes in under 30 s.
"""
import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, machine_line, maxrss_mb  # noqa: E402

OBJECTS_PER_PANORAMA = 6


def write_boxes(path, n_boxes, seed=0):
    """A CSV of about n_boxes boxes; returns the number of panoramas."""
    rng = np.random.default_rng(seed)
    lines = ["image,x_min,y_min,x_max,y_max,class,score"]
    pano = 0
    while len(lines) - 1 < n_boxes:
        for _ in range(OBJECTS_PER_PANORAMA):
            bearing = rng.uniform(0, 360)  # relative to the heading
            d = rng.uniform(3, 25)
            for v in range(8):
                a = (bearing - 45.0 * v + 180) % 360 - 180
                if abs(a) >= 45:
                    continue
                x = 256 + 256 * math.tan(math.radians(a))
                r = math.hypot(256, x - 256)
                top, bottom = 256 - r * 1.5 / d, 256 + r * 2.5 / d
                dx = r * 0.15 / d
                lines.append(f"p{pano}_v{v}.jpg,{max(0, x - dx):.2f},{max(0, top):.2f},{min(512, x + dx):.2f},"
                             f"{min(512, bottom):.2f},pole,0.9")
        pano += 1
    Path(path).write_text("\n".join(lines) + "\n")
    return pano


def child(path, n_panos):
    import_package()
    from street_asset_geotagger.core.detections import ImageGeometry, import_boxes, read_boxes

    rng = np.random.default_rng(1)
    geoms = {f"p{p}_v{v}": ImageGeometry(f"p{p}", 512, 512, float(h), 2048, v, 45.0 * v, 256.0)
             for p, h in zip(range(n_panos), rng.uniform(0, 360, n_panos)) for v in range(8)}
    baseline = maxrss_mb()
    t0 = time.perf_counter()
    boxes = read_boxes(path)
    t1 = time.perf_counter()
    dets, skipped = import_boxes(boxes, geoms)
    t2 = time.perf_counter()
    print(json.dumps({"boxes": len(boxes), "detections": len(dets), "skipped": len(skipped), "read_s": t1 - t0,
                      "import_s": t2 - t1, "rss": maxrss_mb(), "baseline": baseline}))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1000,10000,100000")
    parser.add_argument("--child", nargs=2)
    args = parser.parse_args()
    if args.child:
        return child(args.child[0], int(args.child[1]))
    print("| boxes | panoramas | detections (after merge) | read CSV (s) | boxes → detections (s) | peak RSS (MB) |")
    print("|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            path = Path(tmp) / f"boxes_{n}.csv"
            panos = write_boxes(path, n)
            out = subprocess.run([sys.executable, __file__, "--child", str(path), str(panos)],
                                 capture_output=True, text=True, check=True).stdout
            r = json.loads(out.strip().splitlines()[-1])
            print(f"| {r['boxes']:,} | {panos:,} | {r['detections']:,} | {r['read_s']:.2f} | {r['import_s']:.2f} "
                  f"| {r['rss']:.0f} |")
    print(f"\n{machine_line()}")


if __name__ == "__main__":
    main()
