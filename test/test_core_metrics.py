"""One-to-one matching and the evaluation of core.metrics on hand cases."""
import math

import numpy as np
import pytest

from street_asset_geotagger.core import geodesy, metrics


def _pairs(p, t):
    return sorted(zip(p.tolist(), t.tolist()))


def test_match_beats_greedy_nearest_first():
    # P0–T0 1.0 m is the closest pair; greedy takes it and P1 (reaching only T0) is lost.
    # Optimal: P0–T1 (1.5 m) and P1–T0 (1.2 m).
    pred = [(0.0, 0.0), (2.2, 0.0)]
    truth = [(1.0, 0.0), (-1.5, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=2.0)
    assert _pairs(p, t) == [(0, 1), (1, 0)]


def test_match_count_before_distance():
    # one match at 0.1 m, or two at 1.9 m each (3.8 m in all): two matches win
    pred = [(0.0, 0.0), (2.0, 0.0)]
    truth = [(0.1, 0.0), (-1.9, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=2.0)
    assert _pairs(p, t) == [(0, 1), (1, 0)]


def test_match_respects_threshold():
    p, t = metrics.match_one_to_one([(0.0, 0.0)], [(2.01, 0.0)], threshold=2.0)
    assert len(p) == 0 and len(t) == 0
    p, t = metrics.match_one_to_one([(0.0, 0.0)], [(1.99, 0.0)], threshold=2.0)
    assert _pairs(p, t) == [(0, 0)]
    # a pair beyond the threshold is never used to raise the count
    p, t = metrics.match_one_to_one([(0.0, 0.0), (0.5, 0.0)], [(0.2, 0.0), (9.0, 0.0)], threshold=2.0)
    assert _pairs(p, t) == [(0, 0)]


def test_match_is_one_to_one_and_prefers_nearest():
    pred = [(0.0, 0.0), (0.3, 0.0), (-0.5, 0.0)]
    truth = [(0.25, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=6.0)
    assert _pairs(p, t) == [(1, 0)]
    # the other way round: one prediction, several truths
    p, t = metrics.match_one_to_one(truth, pred, threshold=6.0)
    assert _pairs(p, t) == [(0, 1)]


def test_match_minimises_summed_distance_at_full_cardinality():
    # both assignments match 2; crossing costs 0.9 + 1.1 = 2.0 vs straight 0.1 + 0.1
    pred = [(0.0, 0.0), (1.0, 0.0)]
    truth = [(1.1, 0.0), (0.1, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=5.0)
    assert _pairs(p, t) == [(0, 1), (1, 0)]


def test_match_many_components_against_brute_force():
    rng = np.random.default_rng(2)
    pred = rng.uniform(0, 40, (12, 2))
    truth = rng.uniform(0, 40, (10, 2))
    thr = 5.0
    p, t = metrics.match_one_to_one(pred, truth, thr)
    assert len(set(p.tolist())) == len(p) and len(set(t.tolist())) == len(t)
    assert np.all(np.hypot(*(pred[p] - truth[t]).T) <= thr)
    # maximum matching size by brute force over truths (Kuhn's augmenting paths)
    adj = [[j for j in range(len(truth)) if math.dist(pred[i], truth[j]) <= thr] for i in range(len(pred))]
    owner = [-1] * len(truth)

    def augment(i, seen):
        for j in adj[i]:
            if j not in seen:
                seen.add(j)
                if owner[j] < 0 or augment(owner[j], seen):
                    owner[j] = i
                    return True
        return False

    best = sum(augment(i, set()) for i in range(len(pred)))
    assert best >= 3
    assert len(p) == best
    assert p.tolist() == sorted(p.tolist())


def test_match_empty():
    for pred, truth in [([], [(0, 0)]), ([(0, 0)], []), ([], [])]:
        p, t = metrics.match_one_to_one(pred, truth, 6.0)
        assert len(p) == 0 and len(t) == 0


# --------------------------------------------------------------------------- evaluate

LON0, LAT0 = -6.26, 53.35  # Dublin


def _truths():
    """Five reference objects 100 m apart along a bearing of 60°."""
    lon, lat = geodesy.destination(np.full(5, LON0), np.full(5, LAT0), np.full(5, 60.0),
                                   np.arange(5) * 100.0)
    return lon, lat


def test_evaluate_hand_case():
    tlon, tlat = _truths()
    # predictions 1 m, 2 m and 4.5 m from truths 0, 1, 3 (various bearings), a false one
    # 50 m from any truth; truths 2 and 4 are missed
    offsets = [(0, 10.0, 1.0), (1, 200.0, 2.0), (3, 300.0, 4.5)]
    plon, plat = [], []
    for i, b, d in offsets:
        lo, la = geodesy.destination(tlon[i], tlat[i], b, d)
        plon.append(float(lo))
        plat.append(float(la))
    lo, la = geodesy.destination(tlon[2], tlat[2], 150.0, 50.0)
    plon.append(float(lo))
    plat.append(float(la))
    ev = metrics.evaluate(plon, plat, tlon, tlat, threshold=6.0)
    assert (ev.n_actual, ev.n_detected, ev.tp) == (5, 4, 3)
    assert ev.precision == pytest.approx(0.75)
    assert ev.recall == pytest.approx(0.6)
    assert ev.f_measure == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    assert _pairs(ev.pred_index, ev.truth_index) == [(0, 0), (1, 1), (2, 3)]
    np.testing.assert_allclose(ev.error_m, [1.0, 2.0, 4.5], atol=1e-6)
    assert ev.mean_error_m == pytest.approx(2.5, abs=1e-6)
    assert ev.median_error_m == pytest.approx(2.0, abs=1e-6)
    m = ev.metrics()
    assert set(m) == {"n_actual", "n_detected", "tp", "precision", "recall", "f_measure",
                      "mean_error_m", "median_error_m"}
    assert m["tp"] == 3 and m["mean_error_m"] == pytest.approx(2.5, abs=1e-6)
    # a tighter threshold drops the 4.5 m match
    ev = metrics.evaluate(plon, plat, tlon, tlat, threshold=4.0)
    assert ev.tp == 2 and ev.mean_error_m == pytest.approx(1.5, abs=1e-6)


def test_evaluate_across_antimeridian():
    tlon = np.array([179.9999, -179.9998])  # 32 m apart
    tlat = np.array([-16.5, -16.5])
    plon, plat = geodesy.destination(tlon, tlat, np.array([90.0, 270.0]), np.array([3.0, 5.0]))
    ev = metrics.evaluate(plon, plat, tlon, tlat)
    assert ev.tp == 2
    np.testing.assert_allclose(np.sort(ev.error_m), [3.0, 5.0], atol=1e-6)


def test_evaluate_perfect():
    tlon, tlat = _truths()
    ev = metrics.evaluate(tlon, tlat, tlon, tlat)
    assert ev.tp == 5 and ev.precision == 1.0 and ev.recall == 1.0 and ev.f_measure == 1.0
    assert ev.mean_error_m == pytest.approx(0.0, abs=1e-9)


def test_evaluate_empty_predictions():
    tlon, tlat = _truths()
    ev = metrics.evaluate([], [], tlon, tlat)
    assert (ev.n_actual, ev.n_detected, ev.tp) == (5, 0, 0)
    assert math.isnan(ev.precision)
    assert ev.recall == 0.0 and ev.f_measure == 0.0
    assert math.isnan(ev.mean_error_m) and math.isnan(ev.median_error_m)
    assert len(ev.error_m) == 0


def test_evaluate_no_match_and_nothing_at_all():
    tlon, tlat = _truths()
    plon, plat = geodesy.destination(tlon[0], tlat[0], 240.0, 30.0)
    ev = metrics.evaluate([float(plon)], [float(plat)], tlon, tlat)
    assert ev.tp == 0 and ev.precision == 0.0 and ev.recall == 0.0 and ev.f_measure == 0.0
    ev = metrics.evaluate([], [], [], [])
    assert ev.tp == 0 and math.isnan(ev.precision) and math.isnan(ev.recall)


@pytest.mark.parametrize("threshold", [0.0, -1.0, float("nan")])
def test_evaluate_bad_threshold(threshold):
    tlon, tlat = _truths()
    with pytest.raises(ValueError):
        metrics.evaluate(tlon, tlat, tlon, tlat, threshold=threshold)


def test_evaluate_default_threshold_is_the_papers_6_m():
    frame = geodesy.LocalFrame(lon0=-6.26, lat0=53.35)
    tlon, tlat = frame.to_lonlat(np.array([0.0, 100.0]), np.array([0.0, 0.0]))
    plon, plat = frame.to_lonlat(np.array([5.9, 106.1]), np.array([0.0, 0.0]))  # 5.9 m and 6.1 m off
    ev = metrics.evaluate(plon, plat, tlon, tlat)
    assert ev.tp == 1 and ev.precision == 0.5 and ev.recall == 0.5
    assert ev.error_m[0] == pytest.approx(5.9, abs=0.01)


def test_evaluate_accepts_a_small_threshold():
    frame = geodesy.LocalFrame(lon0=-6.26, lat0=53.35)
    tlon, tlat = frame.to_lonlat(np.array([0.0]), np.array([0.0]))
    plon, plat = frame.to_lonlat(np.array([0.3]), np.array([0.0]))
    assert metrics.evaluate(plon, plat, tlon, tlat, threshold=0.5).tp == 1
    assert metrics.evaluate(plon, plat, tlon, tlat, threshold=0.4).tp == 1
    assert metrics.evaluate(plon, plat, tlon, tlat, threshold=0.2).tp == 0


def test_match_components_split_where_their_edges_end():
    # component A: P0 reaches T0 (1.5 m) and T1 (0.5 m), 2 edges; component B far away: P1–T2.
    # Each prediction and truth is used once: P0–T1 (nearer), P1–T2
    pred = [(0.0, 0.0), (100.0, 0.0)]
    truth = [(1.5, 0.0), (0.5, 0.0), (100.5, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=2.0)
    assert _pairs(p, t) == [(0, 1), (1, 2)]
    # component A of 3 edges (P0 reaches T0, T1, T2), B of 2 (P1 reaches T3, T4)
    pred = [(0.0, 0.0), (100.0, 0.0)]
    truth = [(0.5, 0.0), (1.0, 0.0), (1.5, 0.0), (101.5, 0.0), (100.5, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=2.0)
    assert _pairs(p, t) == [(0, 0), (1, 4)]


def test_match_count_before_distance_at_a_wide_threshold():
    # the hand case of test_match_count_before_distance scaled by 10: one match at 1 m, or two
    # at 19 m each (38 m in all) within 20 m: two matches still win
    pred = [(0.0, 0.0), (20.0, 0.0)]
    truth = [(1.0, 0.0), (-19.0, 0.0)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=20.0)
    assert _pairs(p, t) == [(0, 1), (1, 0)]


def test_match_never_reports_a_pair_beyond_the_threshold_in_a_deficient_component():
    # one component of 3 predictions and 3 truths whose largest matching has 2 pairs: P1, P2
    # reach only T0; P0 reaches T0, T1, T2 (1 m, 1 m, 1.118 m). The nearest choice of 2 pairs:
    # P0–T1 and P1–T0; the third assignment the solver makes is no pair
    pred = [(1.0, 0.0), (-1.0, 0.0), (-1.0, 0.5)]
    truth = [(0.0, 0.0), (2.0, 0.0), (2.0, 0.5)]
    p, t = metrics.match_one_to_one(pred, truth, threshold=1.2)
    assert _pairs(p, t) == [(0, 1), (1, 0)]
