"""geotagger:evaluate through processing.run."""
import math

import pytest
import processing
from qgis.core import QgsProcessingException, QgsWkbTypes

from helpers import point_layer
from street_asset_geotagger.core.geodesy import destination

LON, LAT = -6.26, 53.35


def truth_and_predictions(pred_crs="EPSG:4326", truth_crs="EPSG:4326"):
    """Four reference objects 50 m apart; predictions 1 m, 2 m, 3 m off three of them, and
    one false positive far away."""
    truth, pred = [], []
    for i in range(4):
        lon, lat = destination(LON, LAT, 90.0, 50.0 * i)
        truth.append((float(lon), float(lat), i))
        if i < 3:
            plon, plat = destination(lon, lat, 0.0, float(i + 1))
            pred.append((float(plon), float(plat), i))
    plon, plat = destination(LON, LAT, 180.0, 500.0)
    pred.append((float(plon), float(plat), 99))
    return (point_layer(pred_crs, [("k", int)], pred, "pred"),
            point_layer(truth_crs, [("k", int)], truth, "truth"))


def run(pred, truth, context, **extra):
    params = {"PREDICTED": pred, "GROUND_TRUTH": truth, "METRICS": "memory:", "MATCHES": "memory:"}
    params.update(extra)
    return processing.run("geotagger:evaluate", params, context=context)


@pytest.mark.parametrize("pred_crs,truth_crs", [("EPSG:4326", "EPSG:4326"), ("EPSG:2157", "EPSG:32629")])
def test_metrics_table_results_and_matches(context, pred_crs, truth_crs):
    pred, truth = truth_and_predictions(pred_crs, truth_crs)
    res = run(pred, truth, context)
    assert res["N_ACTUAL"] == 4 and res["N_DETECTED"] == 4 and res["TP"] == 3
    assert res["PRECISION"] == pytest.approx(0.75) and res["RECALL"] == pytest.approx(0.75)
    assert res["F_MEASURE"] == pytest.approx(0.75)
    assert res["MEAN_ERROR_M"] == pytest.approx(2.0, abs=1e-3)
    assert res["MEDIAN_ERROR_M"] == pytest.approx(2.0, abs=1e-3)
    table = res["METRICS"]
    assert table.wkbType() == QgsWkbTypes.NoGeometry and table.featureCount() == 1
    row = next(table.getFeatures())
    assert row["tp"] == 3 and row["mean_error_m"] == pytest.approx(2.0, abs=1e-3)
    matches = res["MATCHES"]
    assert matches.featureCount() == 3 and matches.crs().authid() == pred_crs
    errors = sorted(f["error_m"] for f in matches.getFeatures())
    assert errors == pytest.approx([1.0, 2.0, 3.0], abs=1e-3)
    for f in matches.getFeatures():
        assert f.geometry().wkbType() in (QgsWkbTypes.LineString, QgsWkbTypes.LineString25D)


def test_threshold_changes_what_counts(context):
    pred, truth = truth_and_predictions()
    res = run(pred, truth, context, THRESHOLD=2.5)
    assert res["TP"] == 2 and res["MEAN_ERROR_M"] == pytest.approx(1.5, abs=1e-3)


def test_one_to_one_beats_greedy(context):
    # truth A at 0 m and B at 4 m on a line; p1 at 3 m (1 m from B), p2 at 9.5 m (5.5 m
    # from B). Greedy nearest-first takes p1→B and leaves p2 without a partner within 6 m;
    # the one-to-one optimum is p1→A, p2→B.
    alon, alat = destination(LON, LAT, 90.0, 0.0)
    blon, blat = destination(LON, LAT, 90.0, 4.0)
    p1 = destination(LON, LAT, 90.0, 3.0)
    p2 = destination(LON, LAT, 90.0, 9.5)
    truth = point_layer("EPSG:4326", [("k", int)], [(float(alon), float(alat), 0), (float(blon), float(blat), 1)])
    pred = point_layer("EPSG:4326", [("k", int)], [(float(p1[0]), float(p1[1]), 0), (float(p2[0]), float(p2[1]), 1)])
    res = run(pred, truth, context)
    assert res["TP"] == 2


def test_no_predictions(context):
    _, truth = truth_and_predictions()
    empty = point_layer("EPSG:4326", [("k", int)], [])
    res = run(empty, truth, context)
    assert res["TP"] == 0 and res["RECALL"] == 0 and res["F_MEASURE"] == 0
    assert res["PRECISION"] is None or math.isnan(res["PRECISION"])
    assert res["MEAN_ERROR_M"] is None or math.isnan(res["MEAN_ERROR_M"])


def test_not_a_point_layer_is_refused(context):
    from qgis.core import QgsVectorLayer

    lines = QgsVectorLayer("LineString?crs=EPSG:4326", "l", "memory")
    _, truth = truth_and_predictions()
    with pytest.raises(QgsProcessingException):
        run(lines, truth, context)
