"""Evaluation against ground truth (method step 6): one-to-one matching within a threshold,
precision, recall, F-measure and geo-localisation errors."""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .geodesy import LocalFrame, ellipsoidal_distance


def match_one_to_one(pred_xy, truth_xy, threshold):
    """Pairs (pred index, truth index) maximising the number of matches within `threshold`,
    then minimising their summed distance.

    The problem splits into the connected components of the "within threshold" graph; each
    is solved exactly by linear assignment, so large sets never build a full cost matrix.
    """
    pred_xy = np.asarray(pred_xy, float).reshape(-1, 2)
    truth_xy = np.asarray(truth_xy, float).reshape(-1, 2)
    n_p, n_t = len(pred_xy), len(truth_xy)
    near = cKDTree(pred_xy).query_ball_tree(cKDTree(truth_xy), threshold)
    rows = np.repeat(np.arange(n_p), [len(t) for t in near])
    cols = np.fromiter((j for t in near for j in t), np.int64, count=len(rows))
    if len(rows) == 0:  # no pair within the threshold (no prediction or no truth, too)
        return np.empty(0, np.int64), np.empty(0, np.int64)
    graph = coo_matrix((np.ones(len(rows)), (rows, n_p + cols)), shape=(n_p + n_t, n_p + n_t))
    # no mutate: directed=True finds weakly connected components, the same ones
    _, comp = connected_components(graph, directed=False)  # pragma: no mutate
    dist = np.hypot(*(pred_xy[rows] - truth_xy[cols]).T)
    edge_comp = comp[rows]
    order = np.argsort(edge_comp, kind="stable")
    bounds = np.flatnonzero(np.diff(edge_comp[order])) + 1
    out_p, out_t = [], []
    for group in np.split(order, bounds):
        r, c, d = rows[group], cols[group], dist[group]
        ur, ri = np.unique(r, return_inverse=True)
        uc, ci = np.unique(c, return_inverse=True)
        # a non-edge costs more than all the component's edges together: maximum cardinality first
        big = d.sum() + 1.0
        cost = np.full((len(ur), len(uc)), big)
        cost[ri, ci] = d
        pi, ti = linear_sum_assignment(cost)
        ok = cost[pi, ti] < big
        out_p.append(ur[pi[ok]])
        out_t.append(uc[ti[ok]])
    p = np.concatenate(out_p)
    t = np.concatenate(out_t)
    order = np.argsort(p)
    return p[order].astype(np.int64), t[order].astype(np.int64)


@dataclass
class Evaluation:
    n_actual: int
    n_detected: int
    tp: int
    precision: float
    recall: float
    f_measure: float
    mean_error_m: float
    median_error_m: float
    pred_index: np.ndarray
    truth_index: np.ndarray
    error_m: np.ndarray

    def metrics(self):
        """The scalar metrics as a plain dict (NaN where undefined)."""
        return {k: getattr(self, k) for k in (
            "n_actual", "n_detected", "tp", "precision", "recall", "f_measure",
            "mean_error_m", "median_error_m")}


def evaluate(pred_lon, pred_lat, truth_lon, truth_lat, threshold=6.0) -> Evaluation:
    """Match predictions to ground truth in a local metric frame; errors are ellipsoidal."""
    if not threshold > 0:
        raise ValueError("the matching threshold must be positive")
    pred_lon, pred_lat = np.asarray(pred_lon, float), np.asarray(pred_lat, float)
    truth_lon, truth_lat = np.asarray(truth_lon, float), np.asarray(truth_lat, float)
    n_p, n_t = len(pred_lon), len(truth_lon)
    if n_p and n_t:  # else nothing to match (and no points for a frame)
        frame = LocalFrame.around(np.concatenate([pred_lon, truth_lon]), np.concatenate([pred_lat, truth_lat]))
        pred_xy = np.column_stack(frame.to_local(pred_lon, pred_lat))
        truth_xy = np.column_stack(frame.to_local(truth_lon, truth_lat))
        pi, ti = match_one_to_one(pred_xy, truth_xy, threshold)
    else:
        pi = ti = np.empty(0, np.int64)
    err = ellipsoidal_distance(pred_lon[pi], pred_lat[pi], truth_lon[ti], truth_lat[ti]) if len(pi) else np.empty(0)
    tp = len(pi)
    precision = tp / n_p if n_p else float("nan")
    recall = tp / n_t if n_t else float("nan")
    f = 2 * precision * recall / (precision + recall) if tp else 0.0
    return Evaluation(
        n_actual=n_t, n_detected=n_p, tp=tp, precision=precision, recall=recall, f_measure=f,
        mean_error_m=float(err.mean()) if tp else float("nan"),
        median_error_m=float(np.median(err)) if tp else float("nan"),
        pred_index=pi, truth_index=ti, error_m=err,
    )
