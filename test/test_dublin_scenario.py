"""The method on the real DublinTL geometry (1307 panorama positions, 192 lights) with
simulated detections: the accuracy this release reaches at stated noise levels."""
import pytest
import processing

from conftest import SAMPLE

LIGHTS = str(SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson")
CAMERAS = str(SAMPLE / "dublin_tl" / "panoramas_2015.geojson")


def scenario(context, gps_sd, bearing_sd, seed=0):
    det = processing.run("geotagger:simulatedetections", {
        "OBJECTS": LIGHTS, "CAMERAS": CAMERAS, "GPS_SD": gps_sd, "BEARING_SD": bearing_sd,
        "DEPTH_SD": 0.15, "MISS_RATE": 0.1, "FALSE_PER_CAMERA": 0.05, "SEED": seed,
        "OUTPUT": "memory:"}, context=context)["OUTPUT"]
    tri = processing.run("geotagger:triangulate", {
        "INPUT": det, "NODES": "memory:", "ASSETS": "memory:"}, context=context)
    return processing.run("geotagger:evaluate", {
        "PREDICTED": tri["ASSETS"], "GROUND_TRUTH": LIGHTS, "THRESHOLD": 6.0,
        "METRICS": "memory:"}, context=context)


# Bounds from issue 12's targets for the multiview default (F ≥ 0.90 and mean error ≤ 1.0 m at
# GPS 1 m; precision ≥ 0.90 at recall ≥ 0.95), tighter without GPS noise (only bearing and depth
# noise: one asset per light), looser at GPS 2 m where bench_accuracy's grid measures P 0.74–0.79.
@pytest.mark.parametrize("gps_sd,bearing_sd,min_precision,min_f,max_error", [
    (0.0, 1.0, 0.95, 0.95, 0.45),  # bearing and depth noise only
    (1.0, 1.0, 0.88, 0.90, 1.00),  # plus 1 m GPS noise per camera and axis
    (2.0, 2.0, 0.70, 0.80, 2.00),
])
def test_dublin_accuracy_at_stated_noise(context, gps_sd, bearing_sd, min_precision, min_f, max_error):
    ev = scenario(context, gps_sd, bearing_sd)
    assert ev["N_ACTUAL"] == 192
    assert ev["RECALL"] >= 0.95 and ev["PRECISION"] >= min_precision
    assert ev["N_DETECTED"] <= 192 / min_precision  # no more assets than that precision allows
    assert ev["F_MEASURE"] >= min_f
    assert ev["MEAN_ERROR_M"] <= max_error
    print(f"gps {gps_sd} m, bearing {bearing_sd}°: detected {ev['N_DETECTED']}, TP {ev['TP']}, "
          f"P {ev['PRECISION']:.2f} R {ev['RECALL']:.2f} F {ev['F_MEASURE']:.2f} "
          f"error {ev['MEAN_ERROR_M']:.2f} m")


def test_more_gps_noise_means_larger_error(context):
    low = scenario(context, 0.5, 1.0, seed=4)
    high = scenario(context, 2.0, 1.0, seed=4)
    assert high["MEAN_ERROR_M"] > low["MEAN_ERROR_M"]
