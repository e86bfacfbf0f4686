"""Both methods on the DublinTL simulation (the real 1,307 panorama positions and 192 real
lights, simulated detections): the multiview method's accuracy and calibrated ellipses, and
the paper's method reproducing the results it gave before the multiview method existed."""
import json

import numpy as np
import pytest
import processing
from qgis.core import QgsProcessingException
from scipy.stats import norm

from conftest import SAMPLE
from street_asset_geotagger.core.metrics import evaluate
from street_asset_geotagger.core.synthetic import SimulationOptions, simulate_detections
from street_asset_geotagger.core.triangulation import triangulate
from street_asset_geotagger.core.uncertainty import CHI2_95_2D, UncertaintyOptions, mahalanobis2

LIGHTS = SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson"
CAMERAS = SAMPLE / "dublin_tl" / "panoramas_2015.geojson"


def _points(path):
    feats = json.loads(path.read_text())["features"]
    xy = np.array([f["geometry"]["coordinates"][:2] for f in feats], float)
    return xy[:, 0], xy[:, 1], feats


@pytest.fixture(scope="module")
def dublin():
    olon, olat, _ = _points(LIGHTS)
    clon, clat, feats = _points(CAMERAS)
    drive = np.array([f["properties"]["year"] * 100 + f["properties"]["month"] for f in feats])
    return olon, olat, clon, clat, drive


def _simulate(dublin, gps, bearing, depth, seed, **knobs):
    olon, olat, clon, clat, drive = dublin
    return simulate_detections(clon, clat, olon, olat, SimulationOptions(
        gps_sd_m=gps, bearing_sd_deg=bearing, depth_sd_fraction=depth, seed=seed, **knobs), camera_drive=drive)


def _run(det, method, gps, bearing, depth, drives=False):
    """With drives: each detection's drive (the survey's capture month) given, as a user gives a sequence field;
    without: all cameras one drive, as for a user without one."""
    noise = UncertaintyOptions(bearing_sd_deg=bearing, camera_sd_m=gps, depth_sd_fraction=depth)
    return triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, method=method, uncertainty=noise,
                       drive=det.drive if drives else None)


def _score(dublin, res):
    ev = evaluate(*res.objects_lonlat(), dublin[0], dublin[1], 6.0)
    tx, ty = res.frame.to_local(dublin[0][ev.truth_index], dublin[1][ev.truth_index])
    px, py = res.objects_xy()
    m2 = mahalanobis2(res.uncertainty.cov[ev.pred_index], tx - px[ev.pred_index], ty - py[ev.pred_index])
    return ev, np.nan_to_num(m2, nan=np.inf) <= CHI2_95_2D


def test_multiview_meets_the_targets_at_gps_1m_bearing_2deg_depth_20pc(dublin):
    covered = []
    for seed in (0, 1, 2):
        det = _simulate(dublin, 1.0, 2.0, 0.2, seed)  # 10 % missed, 0.05 false detections per camera
        res = _run(det, "multiview", 1.0, 2.0, 0.2)
        ev, inside = _score(dublin, res)
        covered.append(inside)
        print(f"seed {seed}: {ev.n_detected} assets, P {ev.precision:.3f} R {ev.recall:.3f} "
              f"F {ev.f_measure:.3f}, error {ev.mean_error_m:.3f} m, coverage {inside.mean():.3f}")
        assert ev.n_actual == 192
        # every light is seen by ≥ 2 of its ~9 cameras unless 8 of 9 rays are missed (0.1⁸): all are found
        assert ev.recall >= 0.97
        assert ev.precision >= 0.88  # measured 0.90–0.92: a duplicate or ghost per ~11 lights at most
        assert 192 <= ev.n_detected <= 192 / 0.88
        assert ev.f_measure >= 0.90
        # per axis √(σc² + (t σb)²) / √(k/2) ≈ √(1 + 0.12) / √4.5 ≈ 0.5 m (k ≈ 9 cameras): a 2-D mean of
        # 1.25 × 0.5 ≈ 0.63 m, plus rays of neighbouring lights 2–4 m away: at most 1.0 m (the target)
        assert ev.mean_error_m <= 1.0
        assert ev.median_error_m <= ev.mean_error_m
        est = res.multiview.noise_estimated.as_dict()
        assert est["depth_sd_fraction"] == pytest.approx(0.2, abs=0.03)
        assert est["depth_scale"] == pytest.approx(1.0, abs=0.05)
        assert 1.0 <= est["bearing_sd_deg"] <= 3.0
    # the 95 % ellipses, pooled over the seeds: 90–98 % of the matched lights inside
    assert 0.90 <= np.mean(np.concatenate(covered)) <= 0.98


@pytest.mark.parametrize("gps,bearing,depth", [(0.5, 1.0, 0.1), (0.5, 4.0, 0.3), (1.0, 1.0, 0.3)])
def test_multiview_beats_the_paper_and_its_ellipses_hold_with_false_heads_and_twins(dublin, gps, bearing, depth):
    # the grid's real-survey knobs: 5 % of all detections false, 10 % of the lights two heads 0.3 m apart
    det = _simulate(dublin, gps, bearing, depth, 0, false_rate=0.05, twin_rate=0.1)
    mv, inside = _score(dublin, _run(det, "multiview", gps, bearing, depth))
    paper, _ = _score(dublin, _run(det, "paper", gps, bearing, depth))
    print(f"GPS {gps} m, {bearing}°, {depth:.0%}: multiview P {mv.precision:.2f} R {mv.recall:.2f} "
          f"error {mv.mean_error_m:.2f} m, coverage {inside.mean():.2f}; paper P {paper.precision:.2f} "
          f"R {paper.recall:.2f} error {paper.mean_error_m:.2f} m")
    # 5 % false rays and twin heads leave some ghost and duplicate assets: measured P 0.79–0.94
    assert mv.recall >= 0.97 and mv.precision >= 0.75
    assert mv.f_measure > paper.f_measure + 0.2  # one asset per light instead of a few fragments each
    assert mv.mean_error_m < paper.mean_error_m
    # ~190 matched lights: 3 binomial sd of a calibrated 95 % ellipse (1.6 %) below the target's 90 % floor is
    # 0.85; the 90 % floor itself is asserted (the upper end over the whole grid's corners, below)
    assert inside.mean() >= 0.90


#: The noise grid's corners: GPS σ (m), bearing σ (°), depth σ, GPS correlated along the drive (30 m)
GRID_CORNERS = [(gps, bearing, depth, correlated) for gps in (0.5, 2.0) for bearing in (1.0, 4.0)
                for depth in (0.1, 0.3) for correlated in (False, True)]


@pytest.mark.parametrize("drives", [True, False], ids=["drives", "one-drive"])
def test_ellipses_are_calibrated_at_every_corner_of_the_noise_grid(dublin, drives):
    # the covariance must hold what the rays cannot see — the GPS error the cameras of a drive share moves an
    # asset as a whole (before the common part was added: 66–88 % with correlated GPS, 83–87 % at GPS 2 m) — and
    # no more (the common part as σc² less the first pass's camera σ², which is 5–18 % low: 99–100 %); and the
    # neighbours' rays that tracks take (before the replicates formed their assets again: 86–92 % at 1 m, 4°, 30 %)
    coverage, common = {}, {}
    for gps, bearing, depth, correlated in GRID_CORNERS:
        det = _simulate(dublin, gps, bearing, depth, 0, false_rate=0.05, twin_rate=0.1,
                        gps_correlation_m=30.0 if correlated else 0.0)
        res = _run(det, "multiview", gps, bearing, depth, drives)
        _, inside = _score(dublin, res)
        coverage[gps, bearing, depth, correlated] = inside
        common[gps, bearing, depth, correlated] = res.multiview.common_camera_sd / gps
        print(f"GPS {gps} m {'correlated' if correlated else 'independent'}, {bearing}°, {depth:.0%}: coverage "
              f"{inside.mean():.3f} of {len(inside)} (common camera σ {res.multiview.common_camera_sd:.2f} m, "
              f"J⁻¹ × {res.multiview.ellipse_calibration:.2f})")
    pooled = np.mean(np.concatenate(list(coverage.values())))
    assert 0.90 <= pooled <= 0.98  # the band, over ~3,000 matched lights
    # a calibrated 95 % ellipse covers each of its n matched lights with probability 0.95: the share inside is
    # binomial, sd √(0.95 × 0.05 / n); for all 16 corners to lie within 0.95 ± z sd but for a 1 % chance,
    # z = Φ⁻¹(1 − 0.01 / 32) ≈ 3.4 (n ≈ 190: 0.896–1.0; measured 0.909–0.968 with the drives, 0.914–0.984 without)
    z = norm.ppf(1 - 0.01 / (2 * len(coverage)))
    for key, inside in coverage.items():
        sd = np.sqrt(0.95 * 0.05 / len(inside))
        assert 0.95 - z * sd <= inside.mean() <= 0.95 + z * sd, key
    # where the GPS σ dominates the rays' lateral noise (2 m against t σb ≤ 1 m at 15 m and 4°) the rays' scatter
    # tells the two apart: with GPS correlated along the drive more of the σ is common than with independent GPS
    for gps, bearing, depth, _ in GRID_CORNERS[::2]:
        if gps == 2.0:
            assert common[gps, bearing, depth, True] > common[gps, bearing, depth, False]


@pytest.mark.parametrize("drives", [True, False], ids=["drives", "one-drive"])
def test_ellipses_hold_where_tracks_take_neighbours_rays(dublin, drives):
    # 1 m, 4°, 30 % (independent GPS): over half the matched assets hold a ray of another light, and those are off
    # by more than their rays say. Replicates whose rays were handed to the true assets missed it (89 % here); the
    # replicates form their assets again from their rays as the data's were, and take such rays too
    inside = []
    for seed in (0, 1, 2):
        det = _simulate(dublin, 1.0, 4.0, 0.3, seed, false_rate=0.05, twin_rate=0.1)
        res = _run(det, "multiview", 1.0, 4.0, 0.3, drives)
        inside.append(_score(dublin, res)[1])
        assert res.multiview.ellipse_calibration > 1.0  # the neighbours' rays raise the errors (measured 1.4–1.5)
    pooled = np.mean(np.concatenate(inside))
    print(f"coverage {pooled:.3f} ({'with' if drives else 'without'} the drives)")
    assert 0.90 <= pooled <= 0.98  # measured 0.942 with the drives, 0.928 without


def test_knowing_the_drives_keeps_the_ellipses_of_lights_seen_from_several_drives_calibrated(dublin):
    # the survey's drives (capture months) pass the same lights: their GPS errors are independent, so a light seen
    # from two drives is off by less than its cameras' errors correlated by distance alone say. Measured on
    # 1 m, 1°, 10 %, GPS correlated along each drive (the grid cell where this matters most): 99.3 % coverage
    # without the drives, 95.8 % with them (seeds 0–2)
    inside = {True: [], False: []}
    for seed in (0, 1, 2):
        det = _simulate(dublin, 1.0, 1.0, 0.1, seed, false_rate=0.05, twin_rate=0.1, gps_correlation_m=30.0)
        for drives in (True, False):
            inside[drives].append(_score(dublin, _run(det, "multiview", 1.0, 1.0, 0.1, drives))[1])
    with_drives, without = (np.mean(np.concatenate(inside[k])) for k in (True, False))
    print(f"coverage {with_drives:.3f} with the drives, {without:.3f} without")
    assert 0.90 <= with_drives <= 0.98 < without


@pytest.mark.parametrize("gps,bearing,seed,expected", [
    # computed with commit cc7ff3d (before METHOD existed): nodes, positive, assets, TP, mean error, Σ sd_major
    (1.0, 1.0, 0, (23340, 790, 505, 192, 0.9321919499138914, 623.8510082995392)),
    (2.0, 2.0, 1, (22516, 711, 564, 190, 1.4975183689160894, 736.3293934887328)),
])
def test_the_paper_method_reproduces_the_results_before_multiview(dublin, gps, bearing, seed, expected):
    olon, olat, clon, clat, _ = dublin
    det = simulate_detections(clon, clat, olon, olat, SimulationOptions(gps_sd_m=gps, bearing_sd_deg=bearing,
                                                                        seed=seed))
    res = triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, method="paper")
    ev = evaluate(*res.objects_lonlat(), olon, olat, 6.0)
    got = (len(res.nodes), int(res.labels.sum()), ev.n_detected, ev.tp, ev.mean_error_m,
           float(res.uncertainty.sd_major_m.sum()))
    assert got[:4] == expected[:4]
    # exact counts; floats to 1e-6 (numpy 1.24 and 2.2 sum in other orders: 1e-9 apart)
    assert got[4:] == pytest.approx(expected[4:], rel=1e-6)


def test_the_algorithm_runs_multiview_by_default_and_paper_on_request(context):
    det = processing.run("geotagger:simulatedetections", {
        "OBJECTS": str(LIGHTS), "CAMERAS": str(CAMERAS), "GPS_SD": 1.0, "BEARING_SD": 2.0, "DEPTH_SD": 0.2,
        "SEED": 0, "OUTPUT": "memory:"}, context=context)["OUTPUT"]
    common = {"INPUT": det, "NODES": "memory:", "ASSETS": "memory:", "SITES": "memory:", "BEARING_SD": 2.0,
              "DEPTH_SD": 0.2}
    mv = processing.run("geotagger:triangulate", common, context=context)
    paper = processing.run("geotagger:triangulate", {**common, "METHOD": 1}, context=context)
    assert mv["METHOD_USED"] == "multiview" and paper["METHOD_USED"] == "paper"
    assert mv["DEPTH_SD_ESTIMATED"] == pytest.approx(0.2, abs=0.03) and paper["DEPTH_SD_ESTIMATED"] is None
    assert mv["NODE_COUNT"] == mv["ASSET_COUNT"] == mv["ASSETS"].featureCount()  # a node per asset
    assets = list(mv["ASSETS"].getFeatures())
    assert all(a["n_rays"] == a["n_sites"] >= 2 and 0 < a["residual"] < 3 for a in assets)
    assert mv["SITES"].featureCount() == sum(a["n_rays"] for a in assets)
    scores = [processing.run("geotagger:evaluate", {"PREDICTED": r["ASSETS"], "GROUND_TRUTH": str(LIGHTS),
                                                     "METRICS": "memory:"}, context=context) for r in (mv, paper)]
    assert scores[0]["F_MEASURE"] >= 0.90 > scores[1]["F_MEASURE"]
    assert scores[0]["MEAN_ERROR_M"] <= 1.0


def test_a_sequence_field_of_the_cameras_carries_the_drives_from_simulation_to_the_ellipses(context):
    cameras = processing.run("native:fieldcalculator", {
        "INPUT": str(CAMERAS), "FIELD_NAME": "sequence", "FIELD_TYPE": 2, "FIELD_LENGTH": 10,
        "FORMULA": 'to_string("year" * 100 + "month")', "OUTPUT": "memory:"}, context=context)["OUTPUT"]
    det = processing.run("geotagger:simulatedetections", {
        "OBJECTS": str(LIGHTS), "CAMERAS": cameras, "GPS_SD": 1.0, "BEARING_SD": 1.0, "DEPTH_SD": 0.1,
        "GPS_CORRELATION": 30.0, "SEED": 0, "OUTPUT": "memory:"}, context=context)["OUTPUT"]
    assert len({f["sequence"] for f in det.getFeatures()}) == 8  # the survey's capture months
    bare = processing.run("native:deletecolumn", {"INPUT": det, "COLUMN": ["sequence"], "OUTPUT": "memory:"},
                          context=context)["OUTPUT"]
    sd = []
    for layer in (det, bare):  # triangulate reads the field named sequence when DRIVE_FIELD is left empty
        assets = processing.run("geotagger:triangulate", {
            "INPUT": layer, "NODES": "memory:", "ASSETS": "memory:", "BEARING_SD": 1.0, "CAMERA_SD": 1.0,
            "DEPTH_SD": 0.1}, context=context)["ASSETS"]
        sd.append(np.mean([a["sd_major_m"] for a in assets.getFeatures()]))
    print(f"mean sd_major {sd[0]:.3f} m with the drives, {sd[1]:.3f} m without")
    # a light seen from two drives is placed by their independent errors: smaller ellipses than by distance alone
    assert sd[0] < 0.97 * sd[1]
    with pytest.raises(QgsProcessingException, match="no drive field 'run'"):
        processing.run("geotagger:triangulate", {"INPUT": det, "DRIVE_FIELD": "run", "NODES": "memory:",
                                                 "ASSETS": "memory:"}, context=context)


@pytest.mark.parametrize("correlated", [False, True])
def test_joint_camera_adjustment_helps_and_correlated_gps_does_not_make_it_worse(dublin, correlated):
    from street_asset_geotagger.core.multiview import MultiviewOptions

    det = _simulate(dublin, 1.0, 2.0, 0.2, 1, gps_correlation_m=30.0 if correlated else 0.0)
    errors = []
    for adjust in (False, True):
        options = MultiviewOptions(bearing_sd_deg=2.0, camera_sd_m=1.0, depth_sd_fraction=0.2, adjust_cameras=adjust)
        res = triangulate(det.lon, det.lat, det.bearing, det.depth, det.camera, method="multiview",
                          multiview_options=options)
        errors.append(evaluate(*res.objects_lonlat(), dublin[0], dublin[1], 6.0).mean_error_m)
    print(f"correlated {correlated}: mean error {errors[0]:.3f} m → {errors[1]:.3f} m with the cameras adjusted")
    # cameras that see several lights are moved to where their rays agree, and the rays given again to the
    # assets from the moved cameras: measured −13 % (independent) and −14 % (correlated) here, −25 % to +0.7 %
    # over the grid (bench_accuracy --adjust). A common shift along a drive leaves the residuals alone: what differs
    # between a drive's cameras is still found
    assert errors[1] <= errors[0] * 0.95
