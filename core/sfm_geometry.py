"""Geometry of the SfM correction that needs only numpy and scipy: which cameras and views to
match, headings from rotations, similarity fits (Umeyama, a robust planar one), levelling a
model, fusing the metadata's headings with a registration. Unit-tested without pycolmap.
"""
import numpy as np
from scipy.spatial import cKDTree

from .geodesy import heading_difference


def camera_pairs(x, y, neighbours, max_distance):
    """Pairs (i < j) of cameras to match: each camera's `neighbours` nearest within
    `max_distance`, made symmetric. Counted per panorama, not per view image."""
    pts = np.column_stack([x, y])
    n = len(pts)
    if n < 2:
        return np.empty((0, 2), np.int64)
    k = min(neighbours + 1, n)
    dist, idx = cKDTree(pts).query(pts, k=k, distance_upper_bound=max_distance)
    rows = np.repeat(np.arange(n), k)
    cols = idx.ravel()
    ok = (cols < n) & (cols != rows) & np.isfinite(dist.ravel())
    a, b = np.minimum(rows[ok], cols[ok]), np.maximum(rows[ok], cols[ok])
    pairs = np.unique(np.column_stack([a, b]), axis=0)
    return pairs.astype(np.int64)


def angle_difference(a_deg, b_deg):
    """|a − b| of compass angles, in [0, 180]."""
    return np.abs(heading_difference(a_deg, b_deg))


def view_pairs(pairs, heading, view_yaws, max_angle):
    """(pano a, view i, pano b, view j) whose look directions (heading + yaw) differ by at most
    max_angle: views that can see the same façade. Unknown headings pair every view."""
    yaws = np.asarray(view_yaws, float)
    out = []
    for a, b in np.asarray(pairs).tolist():
        ha, hb = heading[a], heading[b]
        for i, ya in enumerate(yaws):
            for j, yb in enumerate(yaws):
                if ha is None or hb is None or angle_difference(ha + ya, hb + yb) <= max_angle:
                    out.append((a, i, b, j))
    return out


def facade_view_pairs(pairs, xy, heading, view_yaws, fov_deg, max_angle, depths_m=(8.0, 25.0), per_view=3):
    """(pano a, view i, pano b, view j) of views that look at the same façade: directions at
    most `max_angle` apart (surfaces seen from one side), and the point at a nominal depth on
    each view's centre ray (a street's kerb-side façades, and farther down the street) inside
    the other view's field of view. Each view keeps the `per_view`
    pairs whose points lie nearest the other's centre; a pair stays when either view keeps
    it. Unknown headings pair every view (view_pairs)."""
    yaws = np.asarray(view_yaws, float)
    xy = np.asarray(xy, float)
    half = fov_deg / 2.0
    scored, unranked = [], []
    for a, b in np.asarray(pairs).tolist():
        if heading[a] is None or heading[b] is None:
            unranked.extend((a, i, b, j) for i in range(len(yaws)) for j in range(len(yaws)))
            continue
        da, db = np.radians(heading[a] + yaws), np.radians(heading[b] + yaws)
        dir_a = np.column_stack([np.sin(da), np.cos(da)])  # compass bearings: x east, y north
        dir_b = np.column_stack([np.sin(db), np.cos(db)])
        cost = np.full((len(yaws), len(yaws)), np.inf)
        for d in depths_m:
            # angle, seen from b's views, of a's centre-ray points (and the other way round)
            seen_b = _off_axis_deg(xy[a] + d * dir_a[:, None, :] - xy[b], dir_b[None, :, :])
            seen_a = _off_axis_deg(xy[b] + d * dir_b[None, :, :] - xy[a], dir_a[:, None, :])
            cost = np.minimum(cost, np.maximum(seen_a, seen_b))
        cost[angle_difference(np.degrees(da)[:, None], np.degrees(db)[None, :]) > max_angle] = np.inf
        scored.extend((float(cost[i, j]), a, i, b, j) for i, j in zip(*np.nonzero(cost <= half)))
    keep = set()
    by_view = {}
    for k, (cost, a, i, b, j) in enumerate(scored):
        by_view.setdefault((a, i), []).append((cost, k))
        by_view.setdefault((b, j), []).append((cost, k))
    for ranked in by_view.values():
        keep.update(k for _, k in sorted(ranked)[:per_view])
    return unranked + [scored[k][1:] for k in sorted(keep)]


def _off_axis_deg(offsets, axes):
    """Angle (degrees) between offset vectors and unit axis vectors (broadcast, last axis xy)."""
    offsets, axes = np.broadcast_arrays(offsets, axes)
    cos = np.sum(offsets * axes, axis=-1) / np.maximum(np.linalg.norm(offsets, axis=-1), 1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def heading_from_rotation(cam_from_world_rotation):
    """Grid bearing (degrees clockwise from the frame's +y) of a camera's optical axis."""
    r = np.asarray(cam_from_world_rotation)
    forward = r.T @ np.array([0.0, 0.0, 1.0])
    return float(np.degrees(np.arctan2(forward[0], forward[1])) % 360.0)


def fit_similarity(src, dst, with_scale=True):
    """Least-squares similarity (Umeyama): dst ≈ s·R·src + t. Returns (s, R, t)."""
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / len(src)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(src.shape[1])
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[-1, -1] = -1
    rot = u @ sign @ vt
    var = (a ** 2).sum() / len(src)
    scale = float(np.trace(np.diag(d) @ sign) / var) if with_scale and var > 0 else 1.0
    return scale, rot, mu_d - scale * rot @ mu_s


def up_in_model(cam_from_world_rotations):
    """The model's up direction: street cameras are held level, so the mean of their
    image-down axes (camera +y) points down."""
    downs = np.array([np.asarray(r).T @ np.array([0.0, 1.0, 0.0]) for r in cam_from_world_rotations])
    up = -downs.mean(axis=0)
    return up / np.linalg.norm(up)


def rotation_between(a, b):
    """The rotation taking unit vector a onto unit vector b (Rodrigues)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k * (1.0 / (1.0 + c))


def robust_similarity_2d(src, dst, threshold, seed=0, trials=500):
    """dst ≈ s·R(θ)·src + t in the plane, by RANSAC over camera pairs then least squares on
    the inliers. Camera tracks along a street are nearly collinear: a 3-D similarity is
    degenerate there (roll about the street is free), a levelled 2-D one is not."""
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    n = len(src)
    rng = np.random.default_rng(seed)
    best = np.ones(n, bool)
    # no mutate: any start below 2 is the same, a trial always has its own two points as inliers
    best_count = -1  # pragma: no mutate
    for _ in range(trials if n > 2 else 0):
        i, j = rng.choice(n, 2, replace=False)
        if np.linalg.norm(src[i] - src[j]) < 1e-9:
            continue
        s, r, t = fit_similarity(src[[i, j]], dst[[i, j]])
        res = np.linalg.norm((s * (r @ src.T)).T + t - dst, axis=1)
        inliers = res <= threshold
        if inliers.sum() > best_count:
            best, best_count = inliers, int(inliers.sum())
    if best.sum() < 2:
        best = np.ones(n, bool)
    return fit_similarity(src[best], dst[best]) + (best,)


def fused_yaw_correction(model_heading, raw_heading, positions, gps_sigma_m, heading_sigma_deg):
    """The yaw (degrees, clockwise) to add to a model registered on GPS positions so that it
    also agrees with the metadata's headings, each source weighted by its precision.

    A similarity fitted to positions alone turns the model by about σ_gps / √Σ|pᵢ − p̄|²
    radians (a short track, a large angle); the mean heading difference has σ_h / √n. The
    inverse-variance mean of the two is better than either."""
    model_heading = np.asarray(model_heading, float)
    raw_heading = np.asarray(raw_heading, float)
    ok = np.isfinite(raw_heading) & np.isfinite(model_heading)
    if ok.sum() == 0:
        return 0.0
    delta = heading_difference(raw_heading[ok], model_heading[ok])
    centre = np.median(delta)
    keep = np.abs(delta - centre) <= 3 * heading_sigma_deg
    if not keep.any():
        return 0.0
    mean_delta = float(np.mean(delta[keep]))
    p = np.asarray(positions, float)
    spread = np.sqrt(np.sum((p - p.mean(axis=0)) ** 2))
    var_positions = np.degrees(gps_sigma_m / max(spread, 1e-9)) ** 2
    var_headings = heading_sigma_deg ** 2 / keep.sum()
    return mean_delta * var_positions / (var_positions + var_headings)
