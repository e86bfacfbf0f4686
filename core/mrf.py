"""The MRF of Krylov et al. over ray intersections, optimised by ICM (method step 4).

Nodes are intersections of two rays of different cameras; a binary label per node says
whether an object stands there. The energy is a sum over rays, so flipping one node only
changes the cost of its two rays: ICM evaluates that local change and nothing else.
"""
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy.spatial import cKDTree

from .progress import report
from .rays import Rays

#: Ray pairs tested per vectorised chunk: bounds peak memory on city-scale inputs.
_PAIR_CHUNK = 1 << 20  # pragma: no mutate (it bounds memory only: any chunk gives the same nodes)
#: ICM steps between two progress reports (and cancel checks).
_ICM_REPORT_EVERY = 1 << 13  # pragma: no mutate (how often it reports, not what ICM does)
#: Rays closer to parallel than this (|sin| of the angle between them) do not intersect.
_MIN_SIN_ANGLE = 1e-9


@dataclass
class MRFOptions:
    max_distance: float = 25.0
    min_camera_separation: float = 0.5
    max_camera_separation: Optional[float] = None  # None: 1.5 × max_distance
    depth_weight: float = 0.2  # α
    multiview_weight: float = 0.2  # β
    icm_iterations: int = 15
    seed: int = 0

    @property
    def camera_separation_limit(self):
        if self.max_camera_separation is None:
            return 1.5 * self.max_distance
        return self.max_camera_separation

    @property
    def unexplained_cost(self):
        return 1.0 - self.depth_weight - self.multiview_weight

    def validate(self):
        if not self.max_distance > 0:
            raise ValueError("the maximum distance must be positive")
        if self.min_camera_separation < 0:
            raise ValueError("the minimum camera separation must not be negative")
        if self.camera_separation_limit <= self.min_camera_separation:
            raise ValueError("the maximum camera separation must exceed the minimum")
        if self.depth_weight < 0 or self.multiview_weight < 0:
            raise ValueError("the depth and multi-view weights must not be negative")
        if self.depth_weight + self.multiview_weight > 1:
            raise ValueError("the depth and multi-view weights must sum to at most 1")
        if self.icm_iterations < 0:
            raise ValueError("the number of ICM iterations must not be negative")


@dataclass
class Nodes:
    """Admissible intersections: rays a < b by index, distances along each, position."""

    ray_a: np.ndarray
    ray_b: np.ndarray
    dist_a: np.ndarray
    dist_b: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def __len__(self):
        return len(self.ray_a)


def candidate_camera_pairs(rays: Rays, options: MRFOptions):
    """Camera pairs whose separation is admissible, from a k-d tree (never all pairs)."""
    cx, cy = rays.camera_positions()
    if len(cx) < 2:
        return np.empty((0, 2), dtype=np.int64)
    tree = cKDTree(np.column_stack([cx, cy]))
    pairs = tree.query_pairs(options.camera_separation_limit, output_type="ndarray")
    if len(pairs) == 0:
        return pairs.reshape(0, 2).astype(np.int64)
    sep = np.hypot(cx[pairs[:, 0]] - cx[pairs[:, 1]], cy[pairs[:, 0]] - cy[pairs[:, 1]])
    pairs = pairs[sep >= options.min_camera_separation]
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))].astype(np.int64)


def intersect(rays: Rays, ray_a, ray_b):
    """Distances along ray a and ray b to the intersection of their lines (NaN if parallel)."""
    ox = rays.x[ray_b] - rays.x[ray_a]
    oy = rays.y[ray_b] - rays.y[ray_a]
    ax, ay, bx, by = rays.dx[ray_a], rays.dy[ray_a], rays.dx[ray_b], rays.dy[ray_b]
    denom = ax * by - ay * bx
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(np.abs(denom) > _MIN_SIN_ANGLE, 1.0 / denom, np.nan)
        t_a = (ox * by - oy * bx) * inv
        t_b = (ox * ay - oy * ax) * inv
    return t_a, t_b


def admissible_intersections(rays: Rays, options: MRFOptions, progress: Callable = None) -> Nodes:
    """All intersections in front of both rays within max_distance, for admissible cameras."""
    pairs = candidate_camera_pairs(rays, options)
    order = np.argsort(rays.camera, kind="stable")
    count = np.bincount(rays.camera, minlength=rays.n_cameras).astype(np.int64)
    start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    ci, cj = pairs[:, 0], pairs[:, 1]
    n_pairs = count[ci] * count[cj]
    cum = np.cumsum(n_pairs)
    total = int(cum[-1]) if len(cum) else 0
    parts = []
    done_pairs = 0
    while done_pairs < len(pairs):
        # camera pairs [done_pairs, stop) hold at most _PAIR_CHUNK ray pairs (or a single pair)
        base = cum[done_pairs - 1] if done_pairs else 0
        stop = int(np.searchsorted(cum, base + _PAIR_CHUNK, side="right"))
        stop = max(stop, done_pairs + 1)
        sel = slice(done_pairs, stop)
        n = n_pairs[sel]
        owner = np.repeat(np.arange(done_pairs, stop), n)
        k = np.arange(int(n.sum()), dtype=np.int64) - np.repeat(np.cumsum(n) - n, n)
        nj = count[cj[owner]]
        ra = order[start[ci[owner]] + k // nj]
        rb = order[start[cj[owner]] + k % nj]
        t_a, t_b = intersect(rays, ra, rb)
        keep = (t_a > 0) & (t_a <= options.max_distance) & (t_b > 0) & (t_b <= options.max_distance)
        ra, rb, t_a, t_b = ra[keep], rb[keep], t_a[keep], t_b[keep]
        swap = ra > rb
        ra, rb = np.where(swap, rb, ra), np.where(swap, ra, rb)
        t_a, t_b = np.where(swap, t_b, t_a), np.where(swap, t_a, t_b)
        parts.append((ra, rb, t_a, t_b))
        done_pairs = stop
        report(progress, float(cum[stop - 1]) / total)
    if parts:
        ra, rb, t_a, t_b = (np.concatenate(p) for p in zip(*parts))
    else:
        ra = rb = np.empty(0, np.int64)
        t_a = t_b = np.empty(0, float)
    sort = np.lexsort((rb, ra))
    report(progress, 1.0)  # a cancel check after each long step
    ra, rb, t_a, t_b = ra[sort], rb[sort], t_a[sort], t_b[sort]
    x, y = rays.point_at(ra, t_a)
    return Nodes(ray_a=ra, ray_b=rb, dist_a=t_a, dist_b=t_b, x=x, y=y)


def ray_costs(rays: Rays, nodes: Nodes, labels, options: MRFOptions):
    """Energy of each ray for a labelling (vectorised; the reference for ICM's local updates)."""
    n = len(rays)
    labels = np.asarray(labels, bool)
    ray = np.concatenate([nodes.ray_a[labels], nodes.ray_b[labels]])
    dist = np.concatenate([nodes.dist_a[labels], nodes.dist_b[labels]])
    active = np.bincount(ray, minlength=n)
    dev = np.abs(dist - rays.depth[ray])
    dev = np.where(np.isnan(dev), 0.0, dev)
    dev_sum = np.bincount(ray, weights=dev, minlength=n)
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, ray, dist)
    np.maximum.at(hi, ray, dist)
    explained = options.depth_weight * dev_sum + options.multiview_weight * np.where(active > 0, hi - lo, 0.0)
    return np.where(active > 0, explained, options.unexplained_cost)


def energy(rays: Rays, nodes: Nodes, labels, options: MRFOptions):
    return float(ray_costs(rays, nodes, labels, options).sum())


def _incidence(n_rays, nodes: Nodes):
    """CSR lists of the nodes on each ray."""
    ray = np.concatenate([nodes.ray_a, nodes.ray_b])
    node = np.concatenate([np.arange(len(nodes)), np.arange(len(nodes))])
    order = np.argsort(ray, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(ray, minlength=n_rays))])
    return ptr, node[order]


def icm(rays: Rays, nodes: Nodes, options: MRFOptions, labels=None, progress: Callable = None):
    """Iterated conditional modes as in Krylov et al.: random ray, random node, keep the flip
    if the summed energy of the node's two rays does not increase.

    Returns the labels (uint8) and the total energy after each sweep.
    """
    n_rays = len(rays)
    labels = np.zeros(len(nodes), np.uint8) if labels is None else np.asarray(labels, np.uint8).copy()
    history = [energy(rays, nodes, labels, options)]
    if len(nodes) == 0 or options.icm_iterations == 0:
        return labels, history
    ptr, incident = _incidence(n_rays, nodes)
    report(progress, 0.0)  # the set-up below takes seconds at a million nodes: cancel checks between
    degree = np.diff(ptr)
    rays_with_nodes = np.flatnonzero(degree)
    alpha, beta, unexplained = options.depth_weight, options.multiview_weight, options.unexplained_cost

    # Per-ray state in plain Python lists for the hot loop: the active distances, the sum of
    # their depth deviations (0 for a ray without depth) and the ray's cost.
    ra_l, rb_l = nodes.ray_a.tolist(), nodes.ray_b.tolist()
    da_l, db_l = nodes.dist_a.tolist(), nodes.dist_b.tolist()
    dev_a = np.abs(nodes.dist_a - rays.depth[nodes.ray_a])
    dev_b = np.abs(nodes.dist_b - rays.depth[nodes.ray_b])
    va_l = np.where(np.isnan(dev_a), 0.0, dev_a).tolist()
    vb_l = np.where(np.isnan(dev_b), 0.0, dev_b).tolist()
    lab = labels.tolist()
    report(progress, 0.0)
    active = [[] for _ in range(n_rays)]
    dev = [0.0] * n_rays
    for k in np.flatnonzero(labels).tolist():
        active[ra_l[k]].append(da_l[k])
        active[rb_l[k]].append(db_l[k])
        dev[ra_l[k]] += va_l[k]
        dev[rb_l[k]] += vb_l[k]
    ray_cost = ray_costs(rays, nodes, labels, options).tolist()
    ptr_l, inc_l, deg_l = ptr.tolist(), incident.tolist(), degree.tolist()
    report(progress, 0.0)

    def cost(dists, deviation):
        n = len(dists)
        if n == 0:
            return unexplained
        if n == 1:
            return alpha * deviation
        return alpha * deviation + beta * (max(dists) - min(dists))

    rng = np.random.default_rng(options.seed)
    steps_total = options.icm_iterations * len(rays_with_nodes)
    step = 0
    for _ in range(options.icm_iterations):
        sweep = rng.permutation(rays_with_nodes).tolist()
        picks = rng.random(len(sweep)).tolist()
        for r, u in zip(sweep, picks):
            k = inc_l[ptr_l[r] + int(u * deg_l[r])]
            a, b = ra_l[k], rb_l[k]
            act_a, act_b = active[a], active[b]
            if lab[k]:
                act_a.remove(da_l[k])
                act_b.remove(db_l[k])
                dev_new_a = dev[a] - va_l[k] if act_a else 0.0
                dev_new_b = dev[b] - vb_l[k] if act_b else 0.0
            else:
                act_a.append(da_l[k])
                act_b.append(db_l[k])
                dev_new_a = dev[a] + va_l[k]
                dev_new_b = dev[b] + vb_l[k]
            new_a, new_b = cost(act_a, dev_new_a), cost(act_b, dev_new_b)
            if new_a + new_b <= ray_cost[a] + ray_cost[b]:
                lab[k] ^= 1
                ray_cost[a], ray_cost[b] = new_a, new_b
                dev[a], dev[b] = dev_new_a, dev_new_b
            elif lab[k]:  # undo the tentative removal
                act_a.append(da_l[k])
                act_b.append(db_l[k])
            else:  # undo the tentative addition
                act_a.pop()
                act_b.pop()
            step += 1
            if step % _ICM_REPORT_EVERY == 0:
                report(progress, step / steps_total)
        history.append(float(sum(ray_cost)))
    report(progress, 1.0)
    return np.asarray(lab, np.uint8), history
