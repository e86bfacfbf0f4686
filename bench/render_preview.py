#!/usr/bin/python3
"""Preview of testing.render: one 2048×1024 panorama of the default street, timed.

Usage:  /usr/bin/python3 bench/render_preview.py [--width 2048] [--aa 1] [--bend]
        [--seed 0] [--camera 2] [--out /tmp/render_preview.jpg]
Prints the render time (best of --repeat runs) and writes the panorama with cv2.imwrite.
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, machine_line, maxrss_mb  # noqa: E402



def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=2048)
    ap.add_argument("--aa", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bend", action="store_true")
    ap.add_argument("--camera", type=int, default=2, help="index into street_cameras")
    ap.add_argument("--heading-offset", type=float, default=0.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out", default="/tmp/render_preview.jpg")
    args = ap.parse_args()

    import_package()
    import cv2
    from street_asset_geotagger.testing import render

    scene = render.default_scene(seed=args.seed, bend=args.bend)
    pos, heading = render.street_cameras(scene, spacing_m=5.0)
    p, h = pos[args.camera], heading[args.camera] + args.heading_offset
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        img = render.render_panorama(scene, p, h, width=args.width, aa=args.aa)
        best = min(best, time.perf_counter() - t0)
    print(f"{img.shape[1]}×{img.shape[0]} aa={args.aa}: {best:.2f} s "
          f"(camera {args.camera} at {p.round(2).tolist()}, heading {h:.1f}°), "
          f"peak RSS {maxrss_mb():.0f} MB")
    print(machine_line())
    cv2.imwrite(args.out, cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
    print("written", args.out)


if __name__ == "__main__":
    main()
