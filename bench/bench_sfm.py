#!/usr/bin/python3
"""Time per stage of the SfM camera correction (core.sfm.Pipeline, the code correctcameras
runs in its worker) against COLMAP's own panorama pipeline (pycolmap.panorama, stock options)
on the same rendered street panoramas, in the same run.

Usage: /usr/bin/python3 bench/bench_sfm.py [--sizes 34] [--width 2048] [--features 6000]
       [--stock-max 34] [--cache /tmp/geotagger_bench_sfm]
Panoramas are rendered once into the cache folder (render time is reported apart). The stock
pipeline (12 views a panorama, masks, 8192 SIFT features a view, sequential matching with rig
verification, incremental mapping; pycolmap.panorama.run_perspective stage by stage) runs for
sizes up to --stock-max, and its model is registered to the GPS the same way as ours (levelled,
robust 2-D similarity), so both are scored alike. `uptime`'s load is printed beside each run:
compare only numbers of one run.
"""
import argparse
import os
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import import_package, load_average, machine_line  # noqa: E402

import_package()
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

import numpy as np  # noqa: E402

from street_asset_geotagger.dependencies import add_vendor_paths  # noqa: E402

add_vendor_paths()

STAGES = ("split", "extract", "match", "verify", "map", "bundle_adjust", "register")
LABELS = ("splitting", "extraction", "matching", "geometric verification", "mapping", "bundle adjustment",
          "registration")


def load():
    return f"load {load_average()}"


def survey(n, width, cache):
    from sfm_scenes import render_survey

    t = time.perf_counter()
    s = render_survey(Path(cache) / f"{n}_{width}", n=n, width=width)
    return s, time.perf_counter() - t


def scores(s, xy, heading):
    """Registered count, position RMSE, its floor, heading RMSE (degrees, grid)."""
    from street_asset_geotagger.core import sfm_geometry
    from street_asset_geotagger.testing import reference

    ok = np.isfinite(xy[:, 0])
    rmse = float(np.sqrt(np.mean(np.sum((xy[ok] - s.true_xy[ok]) ** 2, axis=1)))) if ok.any() else float("nan")
    floor = reference.registration_floor(s.true_xy, s.gps_xy)
    dh = sfm_geometry.angle_difference(heading[ok], s.true_grid_heading[ok])
    return int(ok.sum()), rmse, floor, float(np.sqrt(np.mean(dh ** 2))) if ok.any() else float("nan")


def with_grid_headings(s):
    from sfm_scenes import FRAME

    lon, lat = FRAME.to_lonlat(s.gps_xy[:, 0], s.gps_xy[:, 1])
    north = np.degrees(FRAME.north_angle(lon, lat))
    s.gps_grid_heading = (s.gps_heading - north) % 360
    tlon, tlat = FRAME.to_lonlat(s.true_xy[:, 0], s.true_xy[:, 1])
    s.true_grid_heading = (s.true_heading - np.degrees(FRAME.north_angle(tlon, tlat))) % 360
    return s


def run_ours(s, width, features, cache):
    from street_asset_geotagger.core import sfm

    cams = [sfm.SfmCamera(pano_id=f"p{i:03d}", image=img, x=float(s.gps_xy[i, 0]), y=float(s.gps_xy[i, 1]),
                          z=2.5, heading=float(s.gps_grid_heading[i]), width=width, height=width // 2)
            for i, img in enumerate(s.images)]
    ws = Path(cache) / f"ws_{len(cams)}_{width}_{features}"
    shutil.rmtree(ws, ignore_errors=True)
    job = sfm.SfmJob(str(ws), cams, sfm.SfmOptions(max_features=features, gps_sigma_m=2.0))
    pipeline = sfm.Pipeline(job)
    before = load()
    t0, c0 = time.perf_counter(), time.process_time()
    results = pipeline.run()
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    xy = np.array([[r.x, r.y] if r.registered else [np.nan, np.nan] for r in results])
    heading = np.array([r.heading if r.registered else np.nan for r in results], float)
    view = pipeline.view_list()[0]
    setup = (f"{job.options.n_views} views of {view.width} px, SIFT first octave {pipeline.first_octave()}, "
             f"at most {features} features a view, {pipeline.mapper()} mapping, "
             f"{'with' if job.options.prior_adjustment else 'no'} bundle adjustment with GPS priors")
    return dict(times=dict(pipeline.timings), cpu=dict(pipeline.cpu_timings), total=total, total_cpu=cpu,
                pairs=len(pipeline.pair_list()),
                score=scores(s, xy, heading), load=f"{before} → {load()}", setup=setup)


def run_stock(s, cache):
    """pycolmap.panorama.run_perspective with its default options, stage by stage (matching
    with the verification split off, as ours), then the same GPS registration as ours."""
    import pycolmap
    from pycolmap import panorama as pano

    from street_asset_geotagger.core import sfm_geometry

    out = Path(cache) / f"stock_{len(s.images)}_{s.width}"
    shutil.rmtree(out, ignore_errors=True)
    src = out / "panoramas"  # the survey folder holds only panoramas, but stock reads all it finds
    src.mkdir(parents=True)
    names = []
    for img in s.images:
        os.symlink(img, src / Path(img).name)
        names.append(Path(img).name)
    options = pano.PanoramaReconstructionOptions(use_gpu=False, show_progress=False)
    pycolmap.set_random_seed(options.random_seed)
    db = out / "database.db"
    times, cpu = dict.fromkeys(STAGES, 0.0), dict.fromkeys(STAGES, 0.0)
    before = load()
    t0, c0 = time.perf_counter(), time.process_time()
    t, c = t0, c0

    def lap(stage):
        nonlocal t, c
        now, now_cpu = time.perf_counter(), time.process_time()
        times[stage] += now - t
        cpu[stage] += now_cpu - c
        t, c = now, now_cpu

    image_dir, mask_dir = out / "images", out / "masks"
    processor = pano.render_perspective_images(sorted(names), src, image_dir, mask_dir,
                                               pano.PANO_RENDER_OPTIONS[options.render_type], False)
    lap("split")
    camera = processor.rig_config.cameras[0].camera
    eo = pycolmap.FeatureExtractionOptions(use_gpu=False, num_threads=options.num_threads)
    pycolmap.extract_features(db, image_dir, reader_options=pycolmap.ImageReaderOptions(
        mask_path=mask_dir, camera_model=camera.model_name, camera_params=camera.params_to_string()),
        camera_mode=pycolmap.CameraMode.PER_FOLDER, extraction_options=eo, device=pycolmap.Device.cpu)
    with pycolmap.Database.open(db) as d:
        pycolmap.apply_rig_config([processor.rig_config], d)
    lap("extract")
    mo = pycolmap.FeatureMatchingOptions(use_gpu=False, num_threads=options.num_threads)
    mo.skip_image_pairs_in_same_frame = True
    mo.skip_geometric_verification = True
    pycolmap.match_sequential(db, pairing_options=pycolmap.SequentialPairingOptions(), matching_options=mo,
                              device=pycolmap.Device.cpu)
    lap("match")
    pycolmap.geometric_verification(db, verifier_options=pycolmap.GeometricVerifierOptions(
        num_threads=options.num_threads, rig_verification=True))
    lap("verify")
    with pycolmap.Database.open(db) as d:
        pairs = d.num_matched_image_pairs()
    opts = pycolmap.IncrementalPipelineOptions(
        num_threads=options.num_threads, random_seed=options.random_seed, ba_refine_sensor_from_rig=False,
        ba_refine_focal_length=False, ba_refine_principal_point=False, ba_refine_extra_params=False)
    (out / "sparse").mkdir()
    recs = pycolmap.incremental_mapping(db, image_dir, out / "sparse", opts)
    lap("map")  # the incremental mapper's bundle adjustments are inside
    rec = max(recs.values(), key=lambda r: r.num_reg_images()) if recs else None
    xy = np.full((len(names), 2), np.nan)
    heading = np.full(len(names), np.nan)
    if rec is not None:
        ref = {rec.image(i).name: rec.image(i) for i in rec.reg_image_ids()}
        found = [(k, ref[f"pano_camera0/{n}"]) for k, n in enumerate(names) if f"pano_camera0/{n}" in ref]
        idx = np.array([k for k, _ in found])
        rots = [im.cam_from_world().rotation.matrix() for _, im in found]
        level = sfm_geometry.rotation_between(sfm_geometry.up_in_model(rots), [0.0, 0.0, 1.0])
        centres = (level @ np.array([im.projection_center() for _, im in found]).T).T
        scale, rot2, t2, _ = sfm_geometry.robust_similarity_2d(centres[:, :2], s.gps_xy[idx], 6.0, 0)
        xy[idx] = scale * centres[:, :2] @ rot2.T + t2
        rotation = np.eye(3)
        rotation[:2, :2] = rot2
        rotation = rotation @ level
        # a camera's rotation in the registered frame: cam_from_world · rotationᵀ
        model_heading = np.array([sfm_geometry.heading_from_rotation(r @ rotation.T) for r in rots])
        # stock has no heading fusion: the model's yaw is the GPS similarity's
        heading[idx] = model_heading
    lap("register")
    total = time.perf_counter() - t0
    return dict(times=times, cpu=cpu, total=total, total_cpu=time.process_time() - c0, pairs=pairs,
                score=scores(s, xy, heading),
                load=f"{before} → {load()}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="34")
    parser.add_argument("--width", type=int, default=2048)
    parser.add_argument("--features", type=int, default=6000)
    parser.add_argument("--stock-max", type=int, default=34)
    parser.add_argument("--cache", default="/tmp/geotagger_bench_sfm")
    args = parser.parse_args()
    for n in [int(v) for v in args.sizes.split(",")]:
        s, render_s = survey(n, args.width, args.cache)
        s = with_grid_headings(s)
        runs = [("correctcameras (core.sfm.Pipeline)", run_ours(s, args.width, args.features, args.cache))]
        print(f"done {n} ours: {runs[0][1]['total']:.0f} s ({runs[0][1]['load']})", flush=True)
        if n <= args.stock_max:
            runs.append(("stock pycolmap.panorama", run_stock(s, args.cache)))
            print(f"done {n} stock: {runs[1][1]['total']:.0f} s ({runs[1][1]['load']})", flush=True)
        print(f"\n{n} panoramas {args.width}×{args.width // 2}, 5 m apart, GPS σ 2 m, heading σ 5° "
              f"(rendered in {render_s:.0f} s, not counted); ours: {runs[0][1]['setup']}; stock: 12 views "
              f"of {args.width // 4} px (masked), SIFT first octave -1, at most 8192 features a view\n")
        print("Stages: wall / CPU seconds (CPU: this process's threads together)\n")
        print("| pipeline | " + " | ".join(LABELS) + " | total (s) | s / panorama | image pairs | registered "
              "| position RMSE / floor (m) | heading RMSE (°) | load (1, 5, 15 min) before → after |")
        print("|---|" + "---:|" * (len(LABELS) + 6) + "---|")
        for name, r in runs:
            t, c = r["times"], r["cpu"]
            reg, rmse, floor, h = r["score"]
            print(f"| {name} | " + " | ".join(f"{t[k]:.1f} / {c[k]:.1f}" for k in STAGES)
                  + f" | {r['total']:.0f} / {r['total_cpu']:.0f} | {r['total'] / n:.2f} | {r['pairs']:,} | {reg}/{n} "
                    f"| {rmse:.2f} / {floor:.2f} | {h:.2f} | {r['load']} |")
        if len(runs) == 2:
            print(f"\nratio correctcameras / stock: {runs[0][1]['total'] / runs[1][1]['total']:.2f}")
    print("\n" + machine_line())


if __name__ == "__main__":
    main()
