"""Structure from Motion to correct camera metadata (method step 2), with pycolmap.

The GPS positions and headings of street-view cameras are noisy. The views of each panorama
(8 rectilinear views, one rig frame) or each perspective photo are reconstructed with pycolmap:
SIFT features, pairs chosen from GPS neighbours and views that look at the same façade (never
all pairs), geometric verification, incremental mapping, then a similarity transform that
registers the model to the GPS frame and a bundle adjustment with the GPS positions as priors
of a stated covariance. Corrected positions and headings come from the registered poses.
Pipeline.timings holds each stage's time (bench/bench_sfm.py).

pycolmap is only imported inside the functions that need it, which run in a worker process
(core/sfm_worker.py): its bundled libraries never meet QGIS's, and a cancel ends the worker.
The pure geometry (pairing, headings, similarity fits) is in core/sfm_geometry.py; the job, its
results and the workspace's cache in core/sfm_job.py (re-exported here).
"""
import os
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np

from .sfm_geometry import (camera_pairs, fused_yaw_correction, heading_from_rotation, robust_similarity_2d,
                           facade_view_pairs, rotation_between, up_in_model, view_pairs)

from .sfm_job import (DATABASE, GLOBAL, IMAGES, INCREMENTAL, MANIFEST, PANORAMA, PERSPECTIVE, RESULT,  # noqa: F401
                      CameraResult, SfmCamera, SfmJob, SfmOptions, clean_partial, colmap_stem, read_manifest,
                      stage_key, write_json_atomic)


# ----------------------------------------------------------------------------- the pipeline

class Pipeline:
    """The SfM stages over a workspace folder; `report(stage, fraction, message)` gets progress."""

    STAGES = ("split", "extract", "match", "map", "register")
    #: What `timings` measures: the reported stages, with matching's geometric verification and
    #: the bundle adjustment with GPS priors apart (bench/bench_sfm.py prints them).
    TIMED = ("split", "extract", "match", "verify", "map", "bundle_adjust", "register")

    def __init__(self, job: SfmJob, report: Callable = None):
        job.options.validate()
        if len(job.cameras) < 2:
            raise ValueError("at least two cameras are needed for Structure from Motion")
        self.job = job
        self.options = job.options
        self.ws = Path(job.workspace)
        self.ws.mkdir(parents=True, exist_ok=True)
        self.report = report or (lambda stage, fraction, message="": None)
        self.names = [colmap_stem(c.pano_id) for c in job.cameras]
        if len(set(self.names)) != len(self.names):
            raise ValueError("camera ids must be unique")
        self.timings = {stage: 0.0 for stage in self.TIMED}
        self.cpu_timings = {stage: 0.0 for stage in self.TIMED}
        #: threads of every stage but incremental mapping (one thread, for a seed's own result)
        self.threads = job.options.num_threads or (
            len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)

    @contextmanager
    def timed(self, stage):
        """Add the wall time of the block to timings[stage] and this process's CPU time (all its
        threads) to cpu_timings[stage]: on a shared machine the CPU time says what the wall hides."""
        start, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.timings[stage] += time.perf_counter() - start
            self.cpu_timings[stage] += time.process_time() - cpu

    # -- images --------------------------------------------------------------------------
    #: The largest view SIFT gets (pixels, square) when view_size is 0, and the size from
    #: which it is not doubled (first octave 0). On 34 panoramas 2048×1024 (bench/bench_sfm.py,
    #: two runs in a row): views of 512 not doubled took 62 s to extract, of 384 25 s, at the
    #: same accuracy (position RMSE 0.401 and 0.403 m on a floor of 0.399 m, heading 0.06° and
    #: 0.07°); of 256 not doubled only 12 of the 34 registered. Doubled 512 (the former
    #: default) took 233 s in an earlier run.
    SIFT_VIEW_PX = 384

    def view_list(self):
        from .panorama import views

        o = self.options
        cam = self.job.cameras[0]
        size = o.view_size or None
        if size is None and cam.width * o.fov_deg / 360.0 > self.SIFT_VIEW_PX:
            size = self.SIFT_VIEW_PX
        return views(o.n_views, o.fov_deg, width=size, height=size, pano_width=cam.width)

    def image_names(self, index):
        """COLMAP image names of camera `index` (one per view; one for a photo)."""
        if self.options.kind == PERSPECTIVE:
            return [f"photos/{self.names[index]}.jpg"]
        return [f"pano_camera{v}/{self.names[index]}.jpg" for v in range(self.options.n_views)]

    def split(self):
        """Write the views (or link the photos) under workspace/images."""
        root = self.ws / IMAGES
        cams = self.job.cameras
        if self.options.kind == PERSPECTIVE:
            (root / "photos").mkdir(parents=True, exist_ok=True)
            for i, c in enumerate(cams):
                target = root / self.image_names(i)[0]
                tmp = target.with_name(target.name + ".partial")
                shutil.copyfile(c.image, tmp)
                os.replace(tmp, target)
                self.report("split", (i + 1) / len(cams))
            return
        from .images import read_image, write_jpeg
        from .panorama import RemapTables, split_panorama

        vlist = self.view_list()
        tables = RemapTables()
        for v in range(len(vlist)):
            (root / f"pano_camera{v}").mkdir(parents=True, exist_ok=True)

        def split_one(i):
            c = cams[i]
            pano = read_image(c.image)
            if pano is None:
                raise ValueError(f"cannot read panorama {c.image}")
            if pano.shape[1] != 2 * pano.shape[0]:
                raise ValueError(f"{c.image} is not a 2:1 equirectangular panorama")
            for name, img in zip(self.image_names(i), split_panorama(pano, vlist, tables)):
                write_jpeg(root / name, img, 95)

        split_one(0)  # the remap tables, once, before the threads share them
        self.report("split", 1 / len(cams))
        # OpenCV's decode, remap and encode release the GIL: one panorama per thread
        with ThreadPoolExecutor(self.threads) as pool:
            for done, _ in enumerate(pool.map(split_one, range(1, len(cams))), 2):
                self.report("split", done / len(cams))

    # -- features ------------------------------------------------------------------------
    def extract(self, db_path):
        """SIFT features. One COLMAP camera per rig sensor (view folder) for panoramas, one
        per device (size and EXIF focal length) for photos: one extraction call each."""
        import pycolmap

        o = self.options
        eo = self.extraction_options()
        if o.kind == PANORAMA:
            view = self.view_list()[0]
            params = f"{view.focal_px},{view.width / 2},{view.height / 2}"
            groups = [("SIMPLE_PINHOLE", params, [self.image_names(i)[v] for i in range(len(self.job.cameras))])
                      for v in range(o.n_views)]
        else:
            devices = {}
            for i, c in enumerate(self.job.cameras):
                devices.setdefault((c.width, c.height, c.focal_px), []).append(self.image_names(i)[0])
            groups = [("SIMPLE_RADIAL", f"{f},{w / 2},{h / 2},0" if f else "", names)
                      for (w, h, f), names in devices.items()]
        total = sum(len(g[2]) for g in groups)
        done = 0
        for model, params, names in groups:
            reader = pycolmap.ImageReaderOptions(camera_model=model, camera_params=params)
            pycolmap.extract_features(db_path, self.ws / IMAGES, image_names=names,
                                      camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                                      extraction_options=eo, device=pycolmap.Device.cpu)
            done += len(names)
            self.report("extract", done / total)
        with pycolmap.Database.open(db_path) as db:
            if o.kind == PANORAMA:
                pycolmap.apply_rig_config([self.rig_config()], db)
            else:
                # EXIF focal lengths start the cameras but are not trusted as priors: phone and
                # dash-cam EXIF is often wrong (the Lund photos say 35 mm equivalent, 995 px;
                # bundle adjustment finds 734 px)
                for cam in db.read_all_cameras():
                    cam.has_prior_focal_length = False
                    db.update_camera(cam)

    def extraction_options(self):
        import pycolmap

        eo = pycolmap.FeatureExtractionOptions()
        eo.num_threads = self.threads
        eo.use_gpu = False
        eo.sift.max_num_features = self.options.max_features
        eo.sift.first_octave = self.first_octave()
        return eo

    def first_octave(self):
        """SIFT's first octave: views smaller than SIFT_VIEW_PX are doubled (−1, COLMAP's
        default, kept for photos), larger ones are not (0)."""
        o = self.options
        if o.first_octave is not None:
            return o.first_octave
        if o.kind == PERSPECTIVE:
            return -1
        return 0 if self.view_list()[0].width >= self.SIFT_VIEW_PX else -1

    def rig_config(self):
        import pycolmap

        vlist = self.view_list()
        ref = vlist[0].cam_from_pano
        cameras = []
        for v, view in enumerate(vlist):
            cam_from_rig = None if v == 0 else pycolmap.Rigid3d(
                pycolmap.Rotation3d(view.cam_from_pano @ ref.T), np.zeros((3, 1)))
            cameras.append(pycolmap.RigConfigCamera(ref_sensor=v == 0, image_prefix=f"pano_camera{v}/",
                                                    cam_from_rig=cam_from_rig))
        return pycolmap.RigConfig(cameras=cameras)

    # -- matching ------------------------------------------------------------------------
    def pair_list(self):
        cams = self.job.cameras
        o = self.options
        pairs = camera_pairs([c.x for c in cams], [c.y for c in cams], o.neighbours, o.max_pair_distance_m)
        if o.kind == PERSPECTIVE:
            return [(self.image_names(a)[0], self.image_names(b)[0]) for a, b in pairs.tolist()]
        yaws = [v.yaw_deg for v in self.view_list()]
        heading = [c.heading for c in cams]
        if o.pairs_per_view:
            chosen = facade_view_pairs(pairs, [(c.x, c.y) for c in cams], heading, yaws, o.fov_deg,
                                       o.max_view_angle_deg, per_view=o.pairs_per_view)
        else:
            chosen = view_pairs(pairs, heading, yaws, o.max_view_angle_deg)
        return [(self.image_names(a)[i], self.image_names(b)[j]) for a, i, b, j in chosen]

    def match(self, db_path):
        import pycolmap

        pairs = self.pair_list()
        if not pairs:
            raise ValueError("no two cameras are close enough to be matched "
                             f"(within {self.options.max_pair_distance_m} m)")
        mo = pycolmap.FeatureMatchingOptions()
        mo.num_threads = self.threads
        mo.use_gpu = False
        # verified below in one call over all pairs (timed apart; the same RANSAC per pair)
        mo.skip_geometric_verification = True
        if self.options.kind == PANORAMA:
            mo.skip_image_pairs_in_same_frame = True
        vo = pycolmap.TwoViewGeometryOptions()
        vo.ransac.random_seed = self.options.seed
        chunk = 200
        with self.timed("match"):
            for start in range(0, len(pairs), chunk):
                path = self.ws / "pairs.txt.partial"
                path.write_text("\n".join(f"{a} {b}" for a, b in pairs[start:start + chunk]) + "\n")
                po = pycolmap.ImportedPairingOptions()
                po.match_list_path = path
                pycolmap.match_image_pairs(db_path, matching_options=mo, pairing_options=po,
                                           verification_options=vo, device=pycolmap.Device.cpu)
                self.report("match", min(1.0, (start + chunk) / len(pairs)), f"{len(pairs)} image pairs")
            (self.ws / "pairs.txt.partial").unlink(missing_ok=True)
        with self.timed("verify"):
            verifier = pycolmap.GeometricVerifierOptions(num_threads=self.threads,
                                                         rig_verification=self.options.kind == PANORAMA)
            pycolmap.geometric_verification(db_path, verifier_options=verifier, two_view_geometry_options=vo)
        return len(pairs)

    # -- mapping -------------------------------------------------------------------------
    def write_priors(self, db):
        import pycolmap

        o = self.options
        cov = np.diag([o.gps_sigma_m ** 2, o.gps_sigma_m ** 2, o.altitude_sigma_m ** 2])
        by_name = {img.name: img for img in db.read_all_images()}
        db.clear_pose_priors()
        for i, c in enumerate(self.job.cameras):
            image = by_name.get(self.image_names(i)[0])
            if image is None:
                continue
            # COLMAP keys pose priors by frame (a panorama's rig frame, or a photo's own)
            prior = pycolmap.PosePrior(
                corr_data_id=image.data_id, position=np.array([c.x, c.y, c.z], float),
                position_covariance=cov, coordinate_system=pycolmap.PosePriorCoordinateSystem.CARTESIAN)
            prior.pose_prior_id = image.frame_id
            db.write_pose_prior(prior, use_pose_prior_id=True)

    def map(self, db_path):
        """Incremental mapping, the largest model. The GPS priors are not used here (with them
        COLMAP's mapper registered fewer of the Lund photos): the model is registered to GPS
        afterwards and bundle-adjusted with the priors (prior_bundle_adjust)."""
        import pycolmap

        with pycolmap.Database.open(db_path) as db:
            self.write_priors(db)
        o = self.options
        pycolmap.set_random_seed(o.seed)
        opts = self.incremental_options()
        total = len(self.job.cameras) * (o.n_views if o.kind == PANORAMA else 1)
        done = [0]

        def next_image():
            done[0] += 1
            self.report("map", min(1.0, done[0] / total))

        out = self.ws / "sparse.partial"
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir(parents=True)
        if self.mapper() == GLOBAL:
            recs = pycolmap.global_mapping(db_path, self.ws / IMAGES, out, self.global_options())
            self.report("map", 1.0)
        else:
            recs = pycolmap.incremental_mapping(db_path, self.ws / IMAGES, out, opts,
                                                next_image_callback=next_image)
        shutil.rmtree(out, ignore_errors=True)
        if not recs:
            return None
        return max(recs.values(), key=lambda r: r.num_reg_images())

    #: How much the model grows between two of the incremental mapper's global bundle
    #: adjustments (COLMAP's default 1.1: frames and points 10 % more).
    GLOBAL_BA_GROWTH = 2.0
    #: Iterations of the bundle adjustment with GPS priors. 112 panoramas (bench/bench_sfm.py,
    #: the same model): 5 iterations left position RMSE 0.416 m, 10 and 30 both 0.351 m (5.2
    #: and 11.8 CPU s); 100 (Ceres' default) changed the cost by 0.1 % on 50 panoramas in 72 s.
    PRIOR_BA_ITERATIONS = 10

    def incremental_options(self):
        """COLMAP's incremental mapper, set for a rig of exact views or for photos."""
        import pycolmap

        o = self.options
        opts = pycolmap.IncrementalPipelineOptions()
        # one thread: the incremental mapper's results then depend on the seed alone. Two
        # threads on 112 panoramas: two runs 2.4 cm apart, and slower (mapping 86 CPU s, 1: 55)
        opts.num_threads = 1
        opts.random_seed = o.seed
        opts.multiple_models = True  # a failed first model (bad initial pair) is not the end
        opts.extract_colors = False  # nothing reads the points' colours; it decodes every image
        if o.kind == PANORAMA:
            # a global bundle adjustment each time the model doubles, not each 10 %: the bundle
            # adjustment with the GPS priors ends the run. 112 panoramas 2048×1024
            # (bench/bench_sfm.py, on the same matches): 7 global adjustments instead of 32,
            # mapping 55 → 39 CPU s, the same accuracy (position RMSE 0.351 m, heading 0.091°)
            opts.ba_global_frames_ratio = self.GLOBAL_BA_GROWTH
            opts.ba_global_points_ratio = self.GLOBAL_BA_GROWTH
            opts.ba_refine_sensor_from_rig = False
            opts.ba_refine_focal_length = False
            opts.ba_refine_principal_point = False
            opts.ba_refine_extra_params = False
        else:
            # forward-moving street photos: the next image often sees only 15–30 triangulated
            # points; COLMAP's default 30 inliers / 0.25 left the Lund photos 22–29 unregistered
            opts.mapper.abs_pose_min_num_inliers = 15
            opts.mapper.abs_pose_min_inlier_ratio = 0.1
        return opts

    def mapper(self):
        """Incremental unless asked: on 34 panoramas 2048×1024 (bench/bench_sfm.py) the global
        mapper reached the same accuracy in 3.3× the time (160 s against 48 s, its global
        positioning alone 91 s)."""
        return self.options.mapper or INCREMENTAL

    def global_options(self):
        """GLOMAP (rotation averaging, global positioning, bundle adjustment) with the rig and
        the views' intrinsics held, as pycolmap.panorama does for its virtual cameras."""
        import pycolmap

        o = self.options
        opts = pycolmap.GlobalPipelineOptions(num_threads=self.threads, random_seed=o.seed)
        mapper = opts.mapper
        mapper.num_threads = self.threads
        mapper.random_seed = o.seed
        mapper.refine_sensor_from_rig = o.kind != PANORAMA
        mapper.rotation_averaging.random_seed = o.seed
        mapper.global_positioning.random_seed = o.seed
        mapper.global_positioning.use_gpu = False
        mapper.bundle_adjustment.ceres.use_gpu = False
        mapper.retriangulation.random_seed = o.seed
        if o.kind == PANORAMA:
            mapper.rotation_averaging.refine_sensor_from_rig = False
            mapper.global_positioning.refine_sensor_from_rig = False
            ba = mapper.bundle_adjustment
            ba.refine_sensor_from_rig = False
            ba.refine_focal_length = False
            ba.refine_principal_point = False
            ba.refine_extra_params = False
        opts.mapper = mapper
        return opts

    def prior_bundle_adjust(self, rec, db_path):
        """Bundle adjustment of the registered model with the GPS positions as priors of the
        stated covariance (rig and intrinsics of panorama views held constant)."""
        import pycolmap

        with pycolmap.Database.open(db_path) as db:
            priors = db.read_all_pose_priors()
        # COLMAP first re-aligns the model to the priors in 3-D, which is degenerate for a street
        # of cameras whose priors share one height, and then silently skips the adjustment. The
        # model is registered already: each prior takes the model's own height (z keeps its σ).
        frames = {rec.image(i).frame_id: rec.image(i) for i in rec.reg_image_ids()}
        priors = [p for p in priors if p.pose_prior_id in frames]
        for p in priors:
            position = np.array(p.position, float)
            position[2] = frames[p.pose_prior_id].projection_center()[2]
            p.position = position
        config = pycolmap.BundleAdjustmentConfig()
        for image_id in rec.reg_image_ids():
            config.add_image(image_id)
        if self.options.kind == PANORAMA:
            for camera_id in rec.cameras:
                config.set_constant_cam_intrinsics(camera_id)
        ba = pycolmap.BundleAdjustmentOptions()
        ba.print_summary = False
        if self.options.kind == PANORAMA:  # the rig of views is exact
            ba.refine_sensor_from_rig = False
            ba.refine_focal_length = False
            ba.refine_extra_params = False
        solver = ba.ceres.solver_options
        solver.num_threads = self.threads
        solver.max_num_iterations = self.PRIOR_BA_ITERATIONS  # the registered model is near the optimum
        prior_options = pycolmap.PosePriorBundleAdjustmentOptions()
        prior_options.alignment_ransac.max_error = 3.0 * self.options.gps_sigma_m
        prior_options.alignment_ransac.random_seed = self.options.seed  # -1 (the default) draws a new seed
        adjuster = pycolmap.create_pose_prior_bundle_adjuster(ba, prior_options, config, priors, rec)
        summary = adjuster.solve()
        ok = summary is not None and bool(summary.is_solution_usable())
        if not ok:
            self.report("register", 0.9, "the bundle adjustment with GPS priors did not run: "
                                         "the registered model is kept as it is")
        return ok

    def register(self, rec):
        """Register the model to the GPS frame: level it (cameras are held level), then a
        robust 2-D similarity of the camera centres to the GPS positions plus a vertical
        offset. Returns False when fewer than 3 cameras are registered."""
        import pycolmap

        refs, targets = [], []
        reg = {rec.image(i).name: rec.image(i) for i in rec.reg_image_ids()}
        for i, c in enumerate(self.job.cameras):
            image = reg.get(self.image_names(i)[0])
            if image is not None:
                refs.append(image)
                targets.append([c.x, c.y, c.z])
        if len(refs) < 3:
            return False
        targets = np.array(targets, float)
        level = rotation_between(up_in_model([im.cam_from_world().rotation.matrix() for im in refs]),
                                 [0.0, 0.0, 1.0])
        centres = (level @ np.array([im.projection_center() for im in refs]).T).T
        scale, rot2, t2, _ = robust_similarity_2d(centres[:, :2], targets[:, :2],
                                                  3.0 * self.options.gps_sigma_m, self.options.seed)
        rotation = np.eye(3)
        rotation[:2, :2] = rot2
        rotation = rotation @ level
        tz = float(np.median(targets[:, 2] - scale * centres[:, 2]))
        sim = pycolmap.Sim3d(scale, pycolmap.Rotation3d(rotation), np.array([t2[0], t2[1], tz]))
        rec.transform(sim)
        return True

    @staticmethod
    def tilt_deg(rec):
        """Angle between the model's up direction (from its cameras) and +z."""
        up = up_in_model([rec.image(i).cam_from_world().rotation.matrix() for i in rec.reg_image_ids()])
        return float(np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0))))

    def fuse_headings(self, rec):
        """Turn the registered model about the cameras' centroid by the yaw on which the GPS
        positions and the metadata's headings agree best (fused_yaw_correction)."""
        import pycolmap

        refs, raw = [], []
        reg = {rec.image(i).name: rec.image(i) for i in rec.reg_image_ids()}
        for i, c in enumerate(self.job.cameras):
            image = reg.get(self.image_names(i)[0])
            if image is not None:
                refs.append(image)
                raw.append(np.nan if c.heading is None else c.heading)
        if not refs:
            return 0.0
        model = [heading_from_rotation(im.cam_from_world().rotation.matrix()) for im in refs]
        centres = np.array([im.projection_center() for im in refs])
        yaw = fused_yaw_correction(model, raw, centres[:, :2], self.options.gps_sigma_m,
                                   self.options.heading_sigma_deg)
        if yaw == 0.0:
            return 0.0
        phi = np.radians(-yaw)  # a clockwise heading change is a counter-clockwise turn of -yaw
        rz = np.array([[np.cos(phi), -np.sin(phi), 0.0], [np.sin(phi), np.cos(phi), 0.0], [0.0, 0.0, 1.0]])
        c = centres.mean(axis=0)
        rec.transform(pycolmap.Sim3d(1.0, pycolmap.Rotation3d(rz), c - rz @ c))
        return yaw

    def results(self, rec):
        by_name = {}
        if rec is not None:
            for image_id in rec.reg_image_ids():
                img = rec.image(image_id)
                by_name[img.name] = img
        out = []
        for i, c in enumerate(self.job.cameras):
            imgs = [by_name[n] for n in self.image_names(i) if n in by_name]
            ref = by_name.get(self.image_names(i)[0])
            if ref is None:
                out.append(CameraResult(c.pano_id, False, c.x, c.y, c.z, c.heading))
                continue
            centre = ref.projection_center()
            heading = heading_from_rotation(ref.cam_from_world().rotation.matrix())
            n_obs = sum(img.num_points3D for img in imgs)
            errors = []
            for img in imgs:
                for p2 in img.points2D:
                    if p2.has_point3D():
                        errors.append(rec.point3D(p2.point3D_id).error)
            out.append(CameraResult(c.pano_id, True, float(centre[0]), float(centre[1]), float(centre[2]),
                                    heading, int(n_obs), float(np.mean(errors)) if errors else None))
        return out

    def run(self):
        """All stages; reuses the workspace's features and matches when inputs are unchanged."""
        clean_partial(self.ws)
        manifest = read_manifest(self.ws)
        db_path = self.ws / DATABASE
        features_key, matches_key = stage_key(self.job, "features"), stage_key(self.job, "matches")
        reuse_features = db_path.exists() and manifest.get("features") == features_key
        reuse_matches = reuse_features and manifest.get("matches") == matches_key
        work = self.ws / (DATABASE + ".partial")
        if reuse_matches:
            for stage in ("split", "extract", "match"):
                self.report(stage, 1.0, "reused")
        else:
            import pycolmap

            if reuse_features:
                for stage in ("split", "extract"):
                    self.report(stage, 1.0, "reused")
                shutil.copyfile(db_path, work)
                with pycolmap.Database.open(work) as db:
                    db.clear_matches()
                    db.clear_two_view_geometries()
            else:  # start afresh: nothing old may pass for the new features
                db_path.unlink(missing_ok=True)
                write_json_atomic(self.ws / MANIFEST, {})
                shutil.rmtree(self.ws / IMAGES, ignore_errors=True)
                with self.timed("split"):
                    self.split()
                with self.timed("extract"):
                    self.extract(work)
            self.match(work)
            os.replace(work, db_path)
            write_json_atomic(self.ws / MANIFEST, {"features": features_key, "matches": matches_key})
        # mapping works on a copy: the kept database holds features and matches only
        shutil.copyfile(db_path, work)
        with self.timed("map"):
            rec = self.map(work)
        with self.timed("register"):
            registered = rec is not None and self.register(rec)
        if registered:
            with self.timed("bundle_adjust"):
                adjusted = self.options.prior_adjustment and self.prior_bundle_adjust(rec, work)
            if adjusted and self.tilt_deg(rec) > 1.0:
                # COLMAP's adjuster first re-aligns the model to the priors with a 3-D
                # similarity; for cameras near a line (a street) its RANSAC may pick the model
                # turned about that line (by 180°: lateral offsets mirrored, still within the
                # error bound). The registered model was level: level and register it again
                with self.timed("register"):
                    self.register(rec)
            with self.timed("register"):
                self.fuse_headings(rec)
        work.unlink(missing_ok=True)
        self.report("register", 1.0)
        results = self.results(rec if registered else None)
        if registered:
            model = self.ws / "model"
            tmp = self.ws / "model.partial"
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir()
            rec.write(tmp)
            shutil.rmtree(model, ignore_errors=True)
            os.replace(tmp, model)
        write_json_atomic(self.ws / RESULT, {"cameras": [asdict(r) for r in results],
                                             "reused_features": bool(reuse_features),
                                             "reused_matches": bool(reuse_matches)})
        return results
