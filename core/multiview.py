"""Multi-view track formation: one asset per real object, placed by all its rays.

The MRF of Krylov et al. (core.mrf) pairs rays off almost one to one, so an object seen by
six cameras leaves several coincident pairs that clustering cannot fuse well. Here objects
are formed directly over the rays:

1. Candidates: the admissible intersections of two rays of different cameras (as the MRF's
   nodes, core.mrf.admissible_intersections) whose depths agree with the intersection.
2. Support of a candidate point p: the rays consistent with it, at most one per camera (the
   best). A ray from camera o with unit direction u and normal n is consistent when
       z² = ((p − o)·n)² / ((t σ_b)² + σ_c²)  +  (ln(t / d) − b)² / (σ_d² + (σ_c / t)²)
   (t = (p − o)·u its range, d its depth, b the log-bias of the depths) lies within the gate
   G_k = χ²_k(gate_probability), k = 2 with a depth, 1 without: a bearing error σ_b (radians)
   moves the ray sideways by t σ_b at range t, the camera's GPS error σ_c by σ_c, and a
   relative depth error σ_d is an error σ_d of ln d. So gates and scores are in units of the
   noise, whatever the unit of the depths. Score = Σ (1 − z²/G_k) over the support.
3. Greedy: the best candidate is taken, refitted by weighted least squares over its support,
   rays failing the gate are dropped (worst first, refitting after each), and the track is
   accepted when ≥ min_views cameras remain; its rays are used up and the others rescored.
   Run as rounds: every candidate that is the best of all candidates sharing any of its rays
   is taken in the same round (scores only fall as rays are used up, so this picks exactly
   what the sequential lazy greedy picks), which keeps the work vectorised.
4. Tracks closer than merge_distance (one pole, two heads) are one asset, and so are tracks
   of (nearly) disjoint cameras agreeing within the gate (one object split in two); each ray
   then goes to an asset it fits (reassign: at most one ray per asset and camera, by deferred
   acceptance).
5. Camera offsets are adjusted jointly with the assets (adjust_cameras: one sparse least
   squares over all of them, the GPS σ as the offsets' prior), the rays given again to the
   assets from the moved cameras with each camera's own posterior σ, close assets merged,
   and adjusted again. The map prior (core.map_prior) enters the final fit as a term of the
   same objective, −2 ln of a density ∝ 1 / (1 + K(p)), K the kernel sum of the road and
   wall nodes; prior_shift_m says how far it moved each asset.
6. The covariance (MultiviewResult.covariance): J⁻¹ of the asset's rays with the part of the
   GPS σ that differs between cameras, times the factor that replicates with known truth ask
   for (replicate_calibration: their assets formed again as the data's were, so with the joint
   adjustment's gain and the neighbours' rays that tracks take), inflated where
   the jackknife over its rays says more, plus the part its cameras share: the given σ² times
   the mean over its camera pairs of ρ(d), the correlation of the adjusted camera offsets at
   distance d read against replicates with independent errors (camera_error_correlation).

Noise from the data: run once with the noise given, estimate σ_d and b from the log-depth
residuals and σ_b, σ_c from the lateral residuals against range of tracks with ≥ 4 cameras
(robust: medians; each residual corrected for its leverage), then run again with the
estimated σ_d and b, the larger of the estimated and the given σ_b, and the given σ_c.
"""
from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import chi2

from .map_prior import DEFAULT_CUTOFF, MapPrior, kernel_sum_and_gradient
from .mrf import MRFOptions, Nodes, admissible_intersections
from .progress import report
from .rays import Rays
from .uncertainty import mahalanobis2

#: Smallest range used in a residual's variance (m): a point on a camera has no bearing.
_MIN_RANGE = 0.5
#: Candidate × camera pairs handled per vectorised chunk when building the supports.
_SUPPORT_CHUNK = 1 << 21
#: Tracks need this many cameras to take part in the noise estimate.
_ESTIMATE_MIN_VIEWS = 4
#: Median of χ²(1): the median of a squared standard normal.
_CHI2_1_MEDIAN = 0.45493642311957283
#: Bytes of the joint adjustment's discarded Jacobians that trigger a garbage collection (adjust_cameras).
_GARBAGE_BYTES = 128 << 20
#: What is left of a camera's GPS σ once the joint adjustment has placed it, as a share of it.
_ADJUSTED_SD_SHARE = 0.05
#: Rays the first pass (the noise estimate) runs on at most, about: a random set of tiles.
_ESTIMATE_RAYS = 20000


@dataclass
class MultiviewOptions:
    max_distance: float = 25.0
    min_camera_separation: float = 0.5
    max_camera_separation: Optional[float] = None  # None: 1.5 × max_distance
    bearing_sd_deg: float = 1.0
    camera_sd_m: float = 1.0
    depth_sd_fraction: float = 0.2
    gate_probability: float = 0.99
    merge_distance: float = 1.0
    min_views: int = 2
    estimate_noise: bool = True
    max_rejections: int = 3
    reassign_rounds: int = 2
    merge_fragments: bool = True
    adjust_cameras: bool = True

    def validate(self):
        self.mrf_options().validate()
        for name in ("bearing_sd_deg", "camera_sd_m", "depth_sd_fraction"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must not be negative")
        if self.bearing_sd_deg == 0 and self.camera_sd_m == 0:
            raise ValueError("the bearing and camera noise cannot both be 0")
        if not 0 < self.gate_probability < 1:
            raise ValueError("the gate probability must lie in (0, 1)")
        if self.merge_distance < 0:
            raise ValueError("the merge distance must not be negative")
        if self.min_views < 1:
            raise ValueError("an asset needs at least one camera")

    def mrf_options(self):
        return MRFOptions(max_distance=self.max_distance, min_camera_separation=self.min_camera_separation,
                          max_camera_separation=self.max_camera_separation)

    def noise(self):
        return Noise(np.radians(self.bearing_sd_deg), self.camera_sd_m, max(self.depth_sd_fraction, 1e-3))


@dataclass(frozen=True)
class Noise:
    """The noise model: bearing σ (radians), camera σ per axis (m), σ of ln(depth), and the
    mean of ln(range / depth) (0 when the depths are in metres; exp of it, depth_scale, is
    what the depths must be multiplied by to be metres, as triangulate's DEPTH_SCALE).
    `camera_var`, when set, is each camera's own position variance per axis (m², indexed by
    camera): after the joint adjustment a camera that sees many assets is known better than
    one that sees a single one."""

    bearing_sd: float
    camera_sd: float
    depth_sd: float
    depth_bias: float = 0.0
    camera_var: Optional[np.ndarray] = field(default=None, compare=False, repr=False)

    def _camera_var(self, camera):
        return self.camera_sd ** 2 if self.camera_var is None or camera is None else self.camera_var[camera]

    def lateral_var(self, t, camera=None):
        return (np.maximum(t, _MIN_RANGE) * self.bearing_sd) ** 2 + self._camera_var(camera)

    def log_depth_var(self, t, camera=None):
        return self.depth_sd ** 2 + self._camera_var(camera) / np.maximum(t, _MIN_RANGE) ** 2

    def as_dict(self):
        return {"bearing_sd_deg": float(np.degrees(self.bearing_sd)), "camera_sd_m": float(self.camera_sd),
                "depth_sd_fraction": float(self.depth_sd), "depth_scale": float(np.exp(self.depth_bias))}


@dataclass
class MultiviewResult:
    x: np.ndarray  # asset positions, local frame
    y: np.ndarray
    ray_asset: np.ndarray  # asset of each ray, −1 for none
    n_views: np.ndarray
    n_rays: np.ndarray
    residual: np.ndarray  # RMS normalised residual of the asset's rays (√(χ²/terms))
    inflation: np.ndarray  # jackknife / noise-model covariance (trace ratio, ≥ 1)
    model_cov: np.ndarray  # (n, 2, 2) J⁻¹ of the asset's rays under the rays' own noise × ellipse_calibration
    common_camera_sd: float  # RMS over the assets of common_var's σ (what the log reports)
    camera_offset_x: np.ndarray  # per camera, the joint adjustment's offset (0 when off)
    camera_offset_y: np.ndarray
    prior_shift_m: Optional[np.ndarray]  # how far the map prior moved each asset (None without one)
    unrefined_x: np.ndarray  # positions before the map prior
    unrefined_y: np.ndarray
    candidate_a: np.ndarray  # the candidate intersections (ray pairs) considered
    candidate_b: np.ndarray
    noise_given: Noise
    noise_used: Noise
    noise_estimated: Optional[Noise] = None
    rounds: int = 0
    log: list = field(default_factory=list)
    #: per asset, the variance per axis of the GPS error its cameras share (common_share); None: common_camera_sd²
    common_var: Optional[np.ndarray] = None
    independent_camera_sd: float = float("nan")  # the camera σ that differs between an asset's cameras (in model_cov)
    ellipse_calibration: float = 1.0  # the factor in model_cov from replicates with known truth

    def __len__(self):
        return len(self.x)

    def covariance(self, scale_by_residuals=True):
        """(n, 2, 2) covariance of each asset: the rays' J⁻¹ (calibrated), inflated by the jackknife
        (unless told not to trust the residuals), plus its cameras' common error variance on both
        axes."""
        cov = self.model_cov * (self.inflation[:, None, None] if scale_by_residuals else 1.0)
        common = self.common_camera_sd ** 2 if self.common_var is None else self.common_var[:, None, None]
        return cov + common * np.eye(2)[None]


def _ray_frame(rays: Rays):
    return rays.x, rays.y, rays.dx, rays.dy, np.log(np.where(rays.depth > 0, rays.depth, np.nan))


def residuals(rays: Rays, ray, px, py, noise: Noise):
    """Per (ray, point): range t, lateral z², log-depth z² (0 without depth), has_depth."""
    vx, vy = px - rays.x[ray], py - rays.y[ray]
    ux, uy = rays.dx[ray], rays.dy[ray]
    t = vx * ux + vy * uy
    lat = vx * uy - vy * ux
    cam = rays.camera[ray]
    zl2 = lat ** 2 / noise.lateral_var(t, cam)
    d = rays.depth[ray]
    has = np.isfinite(d)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.log(np.maximum(t, 1e-3) / np.where(has, d, 1.0)) - noise.depth_bias
    za2 = np.where(has, a ** 2 / noise.log_depth_var(t, cam), 0.0)
    return t, lat, zl2, za2, has


class _Gates:
    def __init__(self, probability):
        self.g1 = float(chi2.ppf(probability, 1))
        self.g2 = float(chi2.ppf(probability, 2))

    def of(self, has_depth):
        return np.where(has_depth, self.g2, self.g1)


def _sorted_by_angle(rays: Rays):
    """Rays sorted by (camera, grid angle), the angle repeated at +2π and +4π so that any
    window of width < 2π around an angle in [2π, 4π) is one contiguous run."""
    theta = np.mod(np.arctan2(rays.dx, rays.dy), 2 * np.pi)
    key = rays.camera * 16.0 + theta
    order = np.argsort(key, kind="stable")
    n = len(order)
    per_cam = np.bincount(rays.camera[order], minlength=rays.n_cameras)
    # for each camera its run of rays, three times: angles θ, θ + 2π, θ + 4π
    start = np.concatenate([[0], np.cumsum(per_cam)[:-1]])
    cam_sorted = rays.camera[order]
    pos_in_cam = np.arange(n) - start[cam_sorted]
    keys = np.empty(3 * n)
    rays_out = np.empty(3 * n, np.int64)
    # layout: camera c occupies [3·start[c], 3·start[c] + 3·per_cam[c])
    for copy in range(3):
        slot = 3 * start[cam_sorted] + copy * per_cam[cam_sorted] + pos_in_cam
        keys[slot] = cam_sorted * 16.0 + theta[order] + copy * 2 * np.pi
        rays_out[slot] = order
    return keys, rays_out


def supports(rays: Rays, px, py, noise: Noise, gates: _Gates, max_distance, cam_tree=None, cam_xy=None,
             progress: Callable = None):
    """Sparse (candidate, ray, z²/G) of every ray within the gate of every point, sorted by
    (candidate, camera, z²/G). `progress(fraction)` is told after each chunk (a cancel point)."""
    n_pts = len(px)
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0))
    if n_pts == 0 or len(rays) == 0:
        return empty
    if cam_tree is None:
        cam_xy = np.column_stack(rays.camera_positions())
        cam_tree = cKDTree(cam_xy)
    keys, sorted_rays = _sorted_by_angle(rays)
    reach = max_distance + 3.0 * noise.camera_sd + 1.0
    out_c, out_r, out_z = [], [], []
    pts_per_chunk = max(1, _SUPPORT_CHUNK // 32)
    for s in range(0, n_pts, pts_per_chunk):
        report(progress, s / n_pts)
        e = min(n_pts, s + pts_per_chunk)
        pt_tree = cKDTree(np.column_stack([px[s:e], py[s:e]]))
        pairs = pt_tree.sparse_distance_matrix(cam_tree, reach, output_type="ndarray")
        ci, cam, rho = pairs["i"].astype(np.int64) + s, pairs["j"].astype(np.int64), pairs["v"]
        phi = np.mod(np.arctan2(px[ci] - cam_xy[cam, 0], py[ci] - cam_xy[cam, 1]), 2 * np.pi)
        half = np.sqrt(gates.g2 * noise.lateral_var(rho, cam))
        w = np.where(rho > half, np.arcsin(np.minimum(1.0, half / np.maximum(rho, 1e-9))) * 1.5, np.pi)
        w = np.minimum(w, np.pi - 1e-9)
        centre = cam * 16.0 + phi + 2 * np.pi
        lo = np.searchsorted(keys, centre - w, side="left")
        hi = np.searchsorted(keys, centre + w, side="right")
        cnt = hi - lo
        own = np.repeat(np.arange(len(ci)), cnt)
        k = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ray = sorted_rays[lo[own] + k]
        cand = ci[own]
        t, _, zl2, za2, has = residuals(rays, ray, px[cand], py[cand], noise)
        zn = (zl2 + za2) / gates.of(has)
        ok = (t > 0) & (t <= max_distance) & (zn <= 1.0)
        out_c.append(cand[ok])
        out_r.append(ray[ok])
        out_z.append(zn[ok])
    cand, ray, zn = (np.concatenate(a) for a in (out_c, out_r, out_z))
    order = _sort_groups(cand, rays.camera[ray], rays.n_cameras, zn)
    return cand[order], ray[order], zn[order]


def _sort_groups(major, minor, n_minor, within):
    """The order sorting by (major, minor, within) for integer keys and `within` in [0, 1]:
    one argsort of a float key (exact while major × n_minor < 2**42, far beyond city scale)."""
    key = (major.astype(np.float64) * n_minor + minor) * 2.0 + np.clip(within, 0.0, 1.0)
    return np.argsort(key, kind="stable")


def _first_of_groups(*keys):
    """Mask of the first element of each run of equal key tuples (arrays already sorted)."""
    n = len(keys[0])
    first = np.ones(n, bool)
    if n > 1:
        same = np.ones(n - 1, bool)
        for k in keys:
            same &= k[1:] == k[:-1]
        first[1:] = ~same
    return first


def _group_min(r, c, rank, order, n_rays, n_cand):
    """Per ray, the smallest rank of the candidates whose entries (c, r) hold it; entries are
    sorted by candidate and `order` lists the candidates by rank. No sort, no ufunc.at: the
    entries are laid out worst rank first, so that the last (best) write wins."""
    counts = np.bincount(c, minlength=n_cand)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    worst_first = order[::-1]
    g = counts[worst_first]
    idx = np.repeat(start[worst_first], g) + (np.arange(int(g.sum())) - np.repeat(np.cumsum(g) - g, g))
    best = np.full(n_rays, n_cand, np.int64)
    best[r[idx]] = rank[c[idx]]
    return best


def normal_equations(rays: Rays, track, ray, x, y, noise: Noise, n_tracks):
    """The Gauss–Newton normal matrix (jxx, jxy, jyy) of each track's rays at (x, y) — its
    inverse is the covariance of the position — and half the gradient (gx, gy) of Σ z²."""
    ux, uy = rays.dx[ray], rays.dy[ray]
    has = np.isfinite(rays.depth[ray])
    logd = np.log(np.where(has, rays.depth[ray], 1.0))
    vx, vy = x[track] - rays.x[ray], y[track] - rays.y[ray]
    t = np.maximum(vx * ux + vy * uy, _MIN_RANGE)
    lat = vx * uy - vy * ux  # along the normal (uy, −ux)
    cam = rays.camera[ray]
    wl = 1.0 / noise.lateral_var(t, cam)
    a = np.where(has, np.log(t) - logd - noise.depth_bias, 0.0)
    wa = np.where(has, 1.0 / (noise.log_depth_var(t, cam) * t * t), 0.0)
    nx, ny = uy, -ux

    def acc(w):
        return np.bincount(track, weights=w, minlength=n_tracks)

    return (acc(wl * nx * nx + wa * ux * ux), acc(wl * nx * ny + wa * ux * uy), acc(wl * ny * ny + wa * uy * uy),
            acc(wl * lat * nx + wa * a * t * ux), acc(wl * lat * ny + wa * a * t * uy))


def fit(rays: Rays, track, ray, x0, y0, noise: Noise, n_tracks, prior: MapPrior = None,
        cutoff=DEFAULT_CUTOFF, iterations=6):
    """Weighted least squares of each track's position over its rays (Gauss–Newton on the
    lateral and log-depth residuals; with a prior, its −2 ln density term too, with a
    backtracking step). Returns x, y."""
    x, y = np.array(x0, float), np.array(y0, float)
    use_prior = prior is not None and len(prior) > 0
    active = np.ones(n_tracks, bool)  # tracks still moving: the work shrinks with them

    def objective(sel_tracks, sel_members, x, y):
        tr = track[sel_members]
        _, _, zl2, za2, _ = residuals(rays, ray[sel_members], x[tr], y[tr], noise)
        phi = np.bincount(tr, weights=zl2 + za2, minlength=n_tracks)[sel_tracks]
        if use_prior:
            k, _, _ = kernel_sum_and_gradient(prior, x[sel_tracks], y[sel_tracks], cutoff)
            phi = phi + 2.0 * np.log1p(k)
        return phi

    for _ in range(iterations):
        act = np.flatnonzero(active)
        if not len(act):
            break
        mem = active[track]
        jxx, jxy, jyy, gx, gy = (v[act] for v in normal_equations(rays, track[mem], ray[mem], x, y, noise, n_tracks))
        if use_prior:
            k, kx, ky = kernel_sum_and_gradient(prior, x[act], y[act], cutoff)
            gx = gx + kx / (1.0 + k)  # ½ ∇ 2 ln(1 + K)
            gy = gy + ky / (1.0 + k)
        det = jxx * jyy - jxy ** 2
        ok = det > 1e-12 * np.maximum(jxx + jyy, 1e-12) ** 2
        det = np.where(ok, det, 1.0)
        dx = np.where(ok, -(jyy * gx - jxy * gy) / det, 0.0)
        dy = np.where(ok, -(jxx * gy - jxy * gx) / det, 0.0)
        # backtracking: Gauss–Newton steps on nearly parallel rays (or the prior's slope) can overshoot
        phi0 = objective(act, mem, x, y)
        step = np.ones(len(act))
        trial_x, trial_y = x.copy(), y.copy()
        check = np.ones(len(act), bool)
        for _ in range(8):
            trial_x[act[check]] = x[act[check]] + step[check] * dx[check]
            trial_y[act[check]] = y[act[check]] + step[check] * dy[check]
            in_check = np.zeros(n_tracks, bool)
            in_check[act[check]] = True
            worse = objective(act[check], mem & in_check[track], trial_x, trial_y) > phi0[check] + 1e-12
            if not worse.any():
                break
            idx = np.flatnonzero(check)
            step[idx[worse]] *= 0.5
            check = np.zeros(len(act), bool)
            check[idx[worse]] = True
        dx, dy = dx * step, dy * step
        x[act] += dx
        y[act] += dy
        active[act[np.hypot(dx, dy) < 1e-4]] = False
    return x, y


def _fit_robust(rays: Rays, track, ray, x0, y0, noise: Noise, gates: _Gates, n_tracks, max_rejections):
    """Fit, then drop each track's worst ray while it fails the gate (refitting after each).
    Returns x, y and the mask of the members kept."""
    keep = np.ones(len(track), bool)
    x, y = fit(rays, track, ray, x0, y0, noise, n_tracks)
    for _ in range(max_rejections):
        t, _, zl2, za2, has = residuals(rays, ray, x[track], y[track], noise)
        zn = np.where(keep, (zl2 + za2) / gates.of(has), -1.0)
        zn = np.where(t > 0, zn, np.where(keep, 2.0, -1.0))
        worst = np.full(n_tracks, -1.0)
        np.maximum.at(worst, track, zn)
        bad = (zn > 1.0) & (zn == worst[track])
        if not bad.any():
            break
        # one per track (ties: the first)
        first = np.zeros(len(track), bool)
        idx = np.flatnonzero(bad)
        _, u = np.unique(track[idx], return_index=True)
        first[idx[u]] = True
        keep &= ~first
        sel = keep
        xs, ys = fit(rays, track[sel], ray[sel], x, y, noise, n_tracks)
        changed = np.zeros(n_tracks, bool)
        changed[track[first]] = True
        x, y = np.where(changed, xs, x), np.where(changed, ys, y)
    return x, y, keep


def form_tracks(rays: Rays, options: MultiviewOptions, noise: Noise, candidates=None, progress: Callable = None):
    """One pass of greedy track formation. Returns (track x, y, ray → track, candidate rays a, b, rounds)."""
    gates = _Gates(options.gate_probability)
    n_rays = len(rays)
    if candidates is None:
        candidates = admissible_intersections(rays, options.mrf_options())
    ca, cb = candidates.ray_a, candidates.ray_b
    # a candidate's own two rays must pass the gate at it (the lateral residual is 0 there)
    cx, cy = candidates.x, candidates.y
    ok = np.ones(len(ca), bool)
    for r in (ca, cb):
        t, _, zl2, za2, has = residuals(rays, r, cx, cy, noise)
        ok &= (zl2 + za2) / gates.of(has) <= 1.0
    ca, cb, cx, cy = ca[ok], cb[ok], cx[ok], cy[ok]
    # one candidate per cell of half the camera noise: the k(k − 1)/2 intersections of an object's k rays
    # scatter over about σ_c, and a candidate only chooses the support that the fit then places
    cell = 0.5 * max(noise.camera_sd, 0.2)
    if len(cx):
        ix, iy = np.floor(cx / cell).astype(np.int64), np.floor(cy / cell).astype(np.int64)
        _, first = np.unique((ix - ix.min()) * (iy.max() - iy.min() + 1) + (iy - iy.min()), return_index=True)
        first = np.sort(first)
        ca, cb, cx, cy = ca[first], cb[first], cx[first], cy[first]
    report(progress, 0.2)
    cam_xy = np.column_stack(rays.camera_positions()) if n_rays else np.empty((0, 2))
    cand, ray, zn = supports(rays, cx, cy, noise, gates, options.max_distance,
                             cKDTree(cam_xy) if n_rays else None, cam_xy,
                             None if progress is None else (lambda f: progress(0.2 + 0.3 * f)))
    report(progress, 0.5)
    camera = rays.camera
    used = np.zeros(n_rays, bool)
    dead = np.zeros(len(cx), bool)
    tracks_x, tracks_y, ray_track = [], [], np.full(n_rays, -1, np.int64)
    n_tracks = 0
    rounds = 0
    n_entries0 = max(len(cand), 1)
    while len(cand):
        rounds += 1
        alive = ~used[ray] & ~dead[cand]
        cand, ray, zn = cand[alive], ray[alive], zn[alive]
        if not len(cand):
            break
        best = _first_of_groups(cand, camera[ray])  # best ray per (candidate, camera)
        c, r, z = cand[best], ray[best], zn[best]
        views = np.bincount(c, minlength=len(cx))
        viable = views >= options.min_views
        dead |= ~viable
        keep = viable[c]
        c, r, z = c[keep], r[keep], z[keep]
        if not len(c):
            break
        score = np.bincount(c, weights=1.0 - z, minlength=len(cx))
        order = np.lexsort((np.arange(len(cx)), -score))
        rank = np.empty(len(cx), np.int64)
        rank[order] = np.arange(len(cx))
        ray_best = _group_min(r, c, rank, order, n_rays, len(cx))
        lose = np.bincount(c, weights=(ray_best[r] != rank[c]).astype(float), minlength=len(cx))
        picked = viable & (lose == 0) & (views > 0) & ~dead
        members = picked[c]
        mc, mr = c[members], r[members]
        cands, local = np.unique(mc, return_inverse=True)
        x, y, kept = _fit_robust(rays, local, mr, cx[cands], cy[cands], noise, gates, len(cands),
                                 options.max_rejections)
        n_cam = np.bincount(local[kept], minlength=len(cands))  # one ray per camera: rays = cameras
        accept = n_cam >= options.min_views
        new_id = np.full(len(cands), -1, np.int64)
        new_id[accept] = n_tracks + np.arange(int(accept.sum()))
        take = kept & accept[local]
        ray_track[mr[take]] = new_id[local[take]]
        used[mr[take]] = True
        tracks_x.append(x[accept])
        tracks_y.append(y[accept])
        n_tracks += int(accept.sum())
        dead[cands] = True
        report(progress, 0.5 + 0.5 * (1.0 - len(cand) / n_entries0))
    tx = np.concatenate(tracks_x) if tracks_x else np.empty(0)
    ty = np.concatenate(tracks_y) if tracks_y else np.empty(0)
    return tx, ty, ray_track, ca, cb, rounds


def leverages(rays: Rays, track, ray, x, y, noise: Noise, n_tracks):
    """Per (track, ray) the leverage of the ray's lateral and log-depth terms in its track's
    least-squares fit: w nᵀ J⁻¹ n (w the term's weight, n its gradient, J the normal matrix)."""
    jxx, jxy, jyy, _, _ = normal_equations(rays, track, ray, x, y, noise, n_tracks)
    det = jxx * jyy - jxy ** 2
    det = np.where(det > 0, det, np.inf)
    ixx, ixy, iyy = (jyy / det)[track], (-jxy / det)[track], (jxx / det)[track]
    ux, uy = rays.dx[ray], rays.dy[ray]
    t = np.maximum((x[track] - rays.x[ray]) * ux + (y[track] - rays.y[ray]) * uy, _MIN_RANGE)
    has = np.isfinite(rays.depth[ray])

    def quad(ax, ay):
        return ax * ax * ixx + 2 * ax * ay * ixy + ay * ay * iyy

    lateral = quad(uy, -ux) / noise.lateral_var(t, rays.camera[ray])
    depth = np.where(has, quad(ux, uy) / (noise.log_depth_var(t, rays.camera[ray]) * t * t), 0.0)
    return lateral, depth


def _lateral_noise(t, lat2, bearing_sd, camera_sd):
    """σ_b and σ_c from squared lateral residuals at ranges t: var(t) = σ_c² + t² σ_b²; in 8 range
    bins the median of lat² / median of χ²(1) is the variance there; a least-squares line in t²
    (both terms ≥ 0) gives σ_c and σ_b (the given ones when under 3 bins hold 10 residuals)."""
    edges = np.quantile(t, np.linspace(0.0, 1.0, 9))
    b_idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, 7)
    filled = [k for k in range(8) if (b_idx == k).sum() >= 10]
    if len(filled) < 3:
        return bearing_sd, camera_sd
    from scipy.optimize import nnls

    tb = np.array([np.median(t[b_idx == k] ** 2) for k in filled])
    vb = np.array([np.median(lat2[b_idx == k]) / _CHI2_1_MEDIAN for k in filled])
    (c2, b2), _ = nnls(np.column_stack([np.ones(len(tb)), tb]), vb)
    return float(np.sqrt(b2)), float(np.sqrt(c2))


def estimate_noise(rays: Rays, tx, ty, ray_track, noise: Noise, min_views=_ESTIMATE_MIN_VIEWS):
    """The noise of the data from tracks seen by ≥ min_views cameras: the log-depth bias
    (median) and σ (MAD), corrected for the camera noise's share; the bearing σ that makes
    the median normalised lateral residual that of χ²(1), corrected for the 2 fitted
    coordinates. None when fewer than 5 such tracks exist."""
    members = np.flatnonzero(ray_track >= 0)
    tr = ray_track[members]
    views = np.bincount(tr, minlength=len(tx))
    good = views[tr] >= min_views
    members, tr = members[good], tr[good]
    if len(np.unique(tr)) < 5:
        return None
    t, lat, _, _, has = residuals(rays, members, tx[tr], ty[tr], replace(noise, depth_bias=0.0))
    t = np.maximum(t, _MIN_RANGE)
    # a least-squares fit shrinks each residual's variance by its leverage h (1 − h of it is left; the h of a
    # track's terms sum to its 2 fitted coordinates): each squared residual divided by 1 − h is unbiased
    lateral_leverage, depth_leverage = leverages(rays, tr, members, tx, ty, noise, len(tx))
    inflate_lateral = 1.0 / np.sqrt(np.maximum(1.0 - lateral_leverage, 0.05))
    inflate_depth = 1.0 / np.sqrt(np.maximum(1.0 - depth_leverage, 0.05))
    bias, depth_sd = noise.depth_bias, noise.depth_sd
    dh = has & (rays.depth[members] > 0)
    if dh.sum() >= 20:
        a = np.log(t[dh] / rays.depth[members][dh])
        bias = float(np.median(a))
        mad = 1.4826 * float(np.median(np.abs(a - bias) * inflate_depth[dh]))
        cam_part = float(np.median((noise.camera_sd / t[dh]) ** 2))
        depth_sd = float(np.sqrt(max(mad ** 2 - cam_part, (0.02) ** 2)))
    lat2 = (lat * inflate_lateral) ** 2
    bearing_sd, camera_sd = _lateral_noise(t, lat2, noise.bearing_sd, noise.camera_sd)
    return Noise(bearing_sd, camera_sd, depth_sd, bias)


def merge_tracks(rays: Rays, tx, ty, ray_track, noise: Noise, gates: _Gates, distance, fragments=True,
                 max_reach=np.inf):
    """Track → asset. Tracks closer than `distance` are one asset (two heads on one pole are
    seen by the same cameras); so are tracks with no camera in common whose positions agree
    within the gate (χ²₂ of their difference under the sum of their covariances): one object
    whose rays fell into two tracks (a quarter of the smaller one's cameras in common at
    most: a stray ray of a neighbour). Returns the asset of each track and of each ray."""
    n = len(tx)
    if n == 0:
        return np.arange(0), ray_track.copy()
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    members = np.flatnonzero(ray_track >= 0)
    tr = ray_track[members]
    jxx, jxy, jyy, _, _ = normal_equations(rays, tr, members, tx, ty, noise, n)
    det = np.maximum(jxx * jyy - jxy ** 2, 1e-300)
    cxx, cxy, cyy = jyy / det, -jxy / det, jxx / det
    sd = np.sqrt(np.maximum(cxx + cyy, 0.0))
    # every pair that can join: m² ≤ G₂ needs |d|² ≤ G₂ (sdᵢ² + sdⱼ²), so |d| ≤ √(2 G₂) of the larger sd; each
    # track's own radius (capped at the rays' reach, beyond which a fragment is no evidence) keeps the search
    # local, so a cell of a survey pairs its tracks as the one job does
    radius = np.full(n, float(distance))
    if fragments:
        radius = np.maximum(radius, np.minimum(np.sqrt(2.0 * gates.g2) * sd, max_reach))
    xy = np.column_stack([tx, ty])
    found = cKDTree(xy).query_ball_point(xy, radius, return_sorted=True)
    lengths = np.fromiter((len(f) for f in found), np.int64, n)
    i = np.repeat(np.arange(n), lengths)
    j = np.concatenate(found).astype(np.int64) if lengths.sum() else np.empty(0, np.int64)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    pair_key = np.unique(lo[lo != hi] * n + hi[lo != hi])
    if len(pair_key) == 0:
        return np.arange(n), ray_track.copy()
    i, j = pair_key // n, pair_key % n
    dx, dy = tx[i] - tx[j], ty[i] - ty[j]
    near = np.hypot(dx, dy) < distance
    a, b, c = cxx[i] + cxx[j], cxy[i] + cxy[j], cyy[i] + cyy[j]
    m2 = (c * dx * dx - 2 * b * dx * dy + a * dy * dy) / np.maximum(a * c - b * b, 1e-300)
    incidence = coo_matrix((np.ones(len(tr)), (tr, rays.camera[members])), shape=(n, rays.n_cameras)).tocsr()
    shared = np.asarray(incidence[i].multiply(incidence[j]).sum(axis=1)).ravel()
    size = np.bincount(tr, minlength=n)
    # two objects side by side are seen by the same cameras; two fragments of one object by others (but for
    # a stray ray of a neighbour): at most a quarter of the smaller track's cameras in common
    apart = shared <= 0.25 * np.minimum(size[i], size[j])
    join = near | (apart & (m2 <= gates.g2) & fragments)
    graph = coo_matrix((np.ones(int(join.sum())), (i[join], j[join])), shape=(n, n))
    _, asset = connected_components(graph, directed=False)
    return asset, np.where(ray_track >= 0, asset[np.maximum(ray_track, 0)], -1)


def _match_rays(cand, ray, zn, camera, n_cameras, rounds=8):
    """Rays to assets, at most one ray per (asset, camera), by deferred acceptance over the
    pairs (cand, ray, zn) within the gate: each free ray proposes to its best asset not yet
    refused, each (asset, camera) keeps the best ray proposed so far and refuses the rest,
    whose rays propose again. So a ray that loses its best asset to a better fitting ray of
    the same camera goes to its next best asset instead of being dropped (a camera that sees
    two lights close together, both of whose rays fit the nearer asset best). Returns the
    indices of the pairs kept."""
    alive = np.ones(len(cand), bool)
    held = np.zeros(len(cand), bool)
    for _ in range(rounds):
        free = ~np.isin(ray, ray[held]) & alive
        if not free.any():
            break
        idx = np.flatnonzero(free)
        order = idx[_sort_groups(ray[idx], np.zeros(len(idx), np.int64), 1, zn[idx])]
        proposals = order[_first_of_groups(ray[order])]
        contest = np.concatenate([np.flatnonzero(held), proposals])
        order = contest[_sort_groups(cand[contest], camera[ray[contest]], n_cameras, zn[contest])]
        winner = _first_of_groups(cand[order], camera[ray[order]])
        held[:] = False
        held[order[winner]] = True
        alive[order[~winner]] = False
    return np.flatnonzero(held)


def reassign(rays: Rays, ax, ay, ray_asset, noise: Noise, gates: _Gates, max_distance, min_views, rounds=2):
    """Each ray to an asset it fits within the gate, at most one ray per camera and asset
    (_match_rays: the best fits first, a ray refused by one asset goes to its next best),
    assets refitted, those left with < min_views cameras dropped; repeated. Rays may change
    assets: a track formed early may have taken a ray of a neighbour."""
    for _ in range(rounds):
        if len(ax) == 0:
            break
        cand, ray, zn = supports(rays, ax, ay, noise, gates, max_distance)
        keep = _match_rays(cand, ray, zn, rays.camera, rays.n_cameras)
        cand, ray = cand[keep], ray[keep]
        views = np.bincount(cand, minlength=len(ax))
        ok = views[cand] >= min_views
        cand, ray = cand[ok], ray[ok]
        kept_assets, new = np.unique(cand, return_inverse=True)
        x, y = fit(rays, new, ray, ax[kept_assets], ay[kept_assets], noise, len(kept_assets))
        ax, ay = x, y
        ray_asset = np.full(len(rays), -1, np.int64)
        ray_asset[ray] = new
    return ax, ay, ray_asset


def merge_close(rays: Rays, ax, ay, ray_asset, noise: Noise, gates: _Gates, distance):
    """Assets closer than `distance` made one (merge_tracks by distance only) and refitted over
    all their rays: after a reassignment two heads on one pole can each hold an asset, as each
    (asset, camera) takes one ray and the camera's ray of the other head goes to the other."""
    if len(ax) < 2:
        return ax, ay, ray_asset
    asset_of, ray_asset = merge_tracks(rays, ax, ay, ray_asset, noise, gates, distance, fragments=False)
    n = int(asset_of.max()) + 1
    if n == len(ax):
        return ax, ay, ray_asset
    cnt = np.bincount(asset_of, minlength=n)
    x, y = np.bincount(asset_of, ax, n) / cnt, np.bincount(asset_of, ay, n) / cnt
    # only the merged ones refitted: the others stay as they were, wherever else a merge happened
    members = np.flatnonzero(ray_asset >= 0)
    merged = cnt > 1
    members = members[merged[ray_asset[members]]]
    kept, local = np.unique(ray_asset[members], return_inverse=True)
    x[kept], y[kept] = fit(rays, local, members, x[kept], y[kept], noise, len(kept))
    return x, y, ray_asset


def shifted(rays: Rays, ex, ey):
    """The rays with their cameras moved by (ex, ey) (per camera)."""
    return rays.moved(rays.x + ex[rays.camera], rays.y + ey[rays.camera])


def adjusted_fit(rays: Rays, noise: Noise, ex, ey):
    """The rays from the adjusted cameras and the noise to fit the assets with there: each
    camera's GPS σ cut to what the adjustment leaves of it."""
    return shifted(rays, ex, ey), replace(noise, camera_sd=_ADJUSTED_SD_SHARE * noise.camera_sd)


def adjust_cameras(rays: Rays, asset, ray, ax, ay, noise: Noise, n_assets, start=None, max_evaluations=30,
                   progress: Callable = None):
    """Joint least squares of camera position offsets and asset positions
    (scipy.optimize.least_squares, trust-region reflective with LSMR on the sparse Jacobian):
    each camera's GPS error is shared by all its rays, so a camera that sees several assets is
    moved to where they agree. Unknowns: every asset's (x, y) and every seeing camera's offset
    (ex, ey); residuals: each ray's lateral and log-depth residual under the rays' own noise
    (bearing, depth; the camera term left at 5 % of σc so a ray at its camera keeps a finite
    weight), and each offset over σc, its prior. A ray's residuals depend on its asset and its
    camera only: 4 non-zeros per row. With GPS errors correlated along a drive the independent
    prior is wrong, but a common shift of a drive's cameras leaves every residual as it is, so
    the adjustment does not move the cameras by it (measured on the DublinTL grid, README).
    `start`: offsets (ex, ey) to start from (a previous adjustment's); `progress` is told at
    every evaluation (a cancel point). Returns ax, ay, ex, ey
    (per camera, 0 for unseen ones) and each camera's posterior
    position variance per axis (its 2×2 block of the normal matrix, the assets' own
    covariance projected on its rays; σc² for unseen cameras)."""
    import gc

    from scipy.optimize import least_squares
    from scipy.sparse import csr_matrix

    nc = rays.n_cameras
    ex, ey = np.zeros(nc), np.zeros(nc)
    camera_var = np.full(nc, noise.camera_sd ** 2)
    if not len(ray) or noise.camera_sd <= 0:
        return ax, ay, ex, ey, camera_var
    seen, cam = np.unique(rays.camera[ray], return_inverse=True)
    n_seen, m = len(seen), len(ray)
    ux, uy = rays.dx[ray], rays.dy[ray]
    nx, ny = uy, -ux
    has = np.isfinite(rays.depth[ray])
    logd = np.log(np.where(has, rays.depth[ray], 1.0)) + noise.depth_bias
    inner = replace(noise, camera_sd=_ADJUSTED_SD_SHARE * noise.camera_sd, camera_var=None)
    sc = noise.camera_sd
    n_xy = 2 * n_assets

    def parts(theta):
        vx = theta[0:n_xy:2][asset] - rays.x[ray] - theta[n_xy::2][cam]
        vy = theta[1:n_xy:2][asset] - rays.y[ray] - theta[n_xy + 1::2][cam]
        t = np.maximum(vx * ux + vy * uy, _MIN_RANGE)
        return vx, vy, t, np.sqrt(inner.lateral_var(t)), np.sqrt(inner.log_depth_var(t))

    evaluations = [0]

    def residual_vector(theta):
        evaluations[0] += 1
        report(progress, min(evaluations[0] / max_evaluations, 1.0))
        vx, vy, t, sl, sa = parts(theta)
        return np.concatenate([(vx * nx + vy * ny) / sl, np.where(has, (np.log(t) - logd) / sa, 0.0),
                               theta[n_xy:] / sc])

    cols, indptr = _jacobian_pattern(asset, cam, n_assets, n_seen)

    garbage = [0]
    # what an iteration leaves: its Jacobian and the solver's scaled copies of it (measured: ~2.5 of them)
    jacobian_bytes = int(2.5 * (8 * (8 * m + 2 * n_seen) + cols.nbytes))

    def jacobian(theta):
        # d/d(asset) = n / σ (lateral), u / (t σ) (log-depth); d/d(offset) the same, negated
        # scipy wraps each Jacobian in a MatrixLinearOperator that forms a reference cycle with its adjoint, which
        # only a full collection frees (measured at 100k detections: 183 MB of garbage after one adjustment); a
        # full collection costs ~0.1 s in QGIS, so one runs whenever the Jacobians left behind reach _GARBAGE_BYTES
        garbage[0] += jacobian_bytes
        if garbage[0] > _GARBAGE_BYTES:
            gc.collect()
            garbage[0] = 0
        _, _, t, sl, sa = parts(theta)
        wd = np.where(has, 1.0 / (t * sa), 0.0)
        lat = np.column_stack([nx / sl, ny / sl, -nx / sl, -ny / sl]).ravel()
        dep = np.column_stack([ux * wd, uy * wd, -ux * wd, -uy * wd]).ravel()
        vals = np.concatenate([lat, dep, np.full(2 * n_seen, 1.0 / sc)])
        return csr_matrix((vals, cols, indptr), shape=(2 * m + 2 * n_seen, n_xy + 2 * n_seen))

    theta0 = np.zeros(n_xy + 2 * n_seen)
    theta0[0:n_xy:2], theta0[1:n_xy:2] = ax, ay
    if start is not None:
        theta0[n_xy::2], theta0[n_xy + 1::2] = start[0][seen], start[1][seen]
    solution = least_squares(residual_vector, theta0, jac=jacobian, method="trf", tr_solver="lsmr",
                             x_scale="jac", ftol=1e-6, xtol=1e-6, max_nfev=max_evaluations,
                             tr_options={"atol": 1e-4, "btol": 1e-4})
    theta = solution.x
    ax, ay = theta[0:n_xy:2].copy(), theta[1:n_xy:2].copy()
    ex[seen], ey[seen] = theta[n_xy::2], theta[n_xy + 1::2]
    _, _, t, _, _ = parts(theta)
    camera_var[seen] = _camera_posterior_var(shifted(rays, ex, ey), asset, ray, ax, ay, t, noise, inner, n_assets,
                                             cam, n_seen)
    return ax, ay, ex, ey, camera_var


def _jacobian_pattern(asset, cam, n_assets, n_seen):
    """The joint adjustment's Jacobian pattern as CSR (column indices, row pointers), fixed:
    per ray a lateral then (after all of them) a log-depth row of 4 entries (its asset's x, y,
    its camera's ex, ey), then one row per offset (its prior). Built directly, not from COO: at
    a million rays that halves the adjustment's memory."""
    m, n_xy = len(asset), 2 * n_assets
    cols_ray = np.column_stack([2 * asset, 2 * asset + 1, n_xy + 2 * cam, n_xy + 2 * cam + 1]).ravel()
    index_type = np.int32 if n_xy + 2 * n_seen < 2 ** 31 and 8 * m + 2 * n_seen < 2 ** 31 else np.int64
    cols = np.concatenate([cols_ray, cols_ray, n_xy + np.arange(2 * n_seen)]).astype(index_type)
    indptr = np.concatenate([np.arange(0, 8 * m + 1, 4), 8 * m + np.arange(1, 2 * n_seen + 1)]).astype(index_type)
    return cols, indptr


def _camera_posterior_var(moved: Rays, asset, ray, ax, ay, t, noise: Noise, inner: Noise, n_assets, cam, n_seen):
    """Each seeing camera's posterior position variance per axis (half the trace of its 2×2
    inverse): its prior plus the information of its rays (ranges t), each ray's variance raised
    by its asset's own covariance along the ray's normal (or direction): the asset is estimated,
    not known."""
    ux, uy = moved.dx[ray], moved.dy[ray]
    nx, ny = uy, -ux
    has = np.isfinite(moved.depth[ray])
    cov = asset_covariance(moved, asset, ray, ax, ay, noise, n_assets)
    cxx, cxy, cyy = (np.nan_to_num(cov[asset, i, j], nan=1e6) for i, j in ((0, 0), (0, 1), (1, 1)))
    wl = 1.0 / (inner.lateral_var(t) + nx * nx * cxx + 2 * nx * ny * cxy + ny * ny * cyy)
    wa = np.where(has, 1.0 / (inner.log_depth_var(t) * t * t + ux * ux * cxx + 2 * ux * uy * cxy + uy * uy * cyy),
                  0.0)
    prior = 1.0 / noise.camera_sd ** 2
    pxx = np.bincount(cam, wl * nx * nx + wa * ux * ux, n_seen) + prior
    pxy = np.bincount(cam, wl * nx * ny + wa * ux * uy, n_seen)
    pyy = np.bincount(cam, wl * ny * ny + wa * uy * uy, n_seen) + prior
    return 0.5 * (pxx + pyy) / (pxx * pyy - pxy ** 2)


def jackknife_inflation(rays: Rays, asset, ray, x, y, noise: Noise, n_assets):
    """Per asset, how much larger than the noise model's covariance J⁻¹ its jackknife
    covariance is (trace ratio, ≥ 1; 1 below 3 rays): leaving each ray out moves the
    least-squares position by about (J − Jᵢ)⁻¹ gᵢ (one Gauss–Newton step, gᵢ = ½∇zᵢ²), and
    (m − 1)/m Σ of those moves' outer products estimates the covariance without trusting the
    noise model or the assignment of rays — a ray of a neighbouring object shows up here."""
    one = np.arange(len(ray))
    jxx, jxy, jyy, _, _ = normal_equations(rays, asset, ray, x, y, noise, n_assets)
    ixx, ixy, iyy, gx, gy = normal_equations(rays, one, ray, x[asset], y[asset], noise, len(ray))
    axx, axy, ayy = jxx[asset] - ixx, jxy[asset] - ixy, jyy[asset] - iyy
    det = axx * ayy - axy ** 2
    ok = det > 1e-12 * np.maximum(axx + ayy, 1e-12) ** 2
    det = np.where(ok, det, 1.0)
    dx = np.where(ok, (ayy * gx - axy * gy) / det, 0.0)
    dy = np.where(ok, (axx * gy - axy * gx) / det, 0.0)
    m = np.bincount(asset, minlength=n_assets).astype(float)
    tr_j = (m - 1) / np.maximum(m, 1) * np.bincount(asset, weights=dx * dx + dy * dy, minlength=n_assets)
    d = jxx * jyy - jxy ** 2
    tr_model = np.where(d > 0, (jxx + jyy) / np.where(d > 0, d, 1.0), np.inf)
    return np.where(m >= 3, np.maximum(1.0, tr_j / tr_model), 1.0)


def _offset_semivariance(positions, ex, ey, pairs, edges):
    """Per distance bin (edges, m) the semivariance per axis of the camera offsets (ex, ey) over
    the camera pairs given (indices into positions)."""
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(positions[i, 0] - positions[j, 0], positions[i, 1] - positions[j, 1])
    b = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, len(edges) - 2)
    g = ((ex[i] - ex[j]) ** 2 + (ey[i] - ey[j]) ** 2) / 4.0
    return np.bincount(b, g, len(edges) - 1) / np.maximum(np.bincount(b, minlength=len(edges) - 1), 1)


def camera_error_correlation(rays: Rays, ux, uy, ray_asset, ex, ey, noise: Noise, options: MultiviewOptions,
                             replicates=2, progress: Callable = None):
    """The correlation ρ(d) of the GPS errors of two cameras d apart, from the joint adjustment's
    camera offsets: 1 − their semivariance at d over the same on `replicates` replicates with
    independent errors of the given σ (null_replicate, given to the assets and adjusted as the
    data's were, assign_and_adjust), in [0, 1]. What a replicate with independent errors shows at
    a distance and the data do not is shared by cameras that far apart (GPS error correlated along
    the drive; with the rays' drives known, over pairs of one drive only); the replicate also
    carries what the adjustment itself does to the offsets (the prior's pull, the coupling of
    cameras that see one asset). Bins of 0.2–0.6 max_distance up to
    2.4 max_distance (the cameras of one asset lie within 2 max_distance). `progress` is told 1 before
    each replicate (a cancel point). Returns (edges, ρ)."""
    edges = options.max_distance * np.array([0.0, 0.2, 0.4, 0.8, 1.2, 1.8, 2.4])
    members = np.flatnonzero(ray_asset >= 0)
    seen = np.flatnonzero(np.bincount(rays.camera[members], minlength=rays.n_cameras) > 0)
    cx, cy = rays.camera_positions()
    positions = np.column_stack([cx + ex, cy + ey])
    pairs = seen[cKDTree(positions[seen]).query_pairs(edges[-1], output_type="ndarray")] if len(seen) > 1 else \
        np.empty((0, 2), np.int64)
    drive = rays.camera_drive()
    if drive is not None:  # errors correlate along a drive only: pairs of two drives say nothing of ρ
        pairs = pairs[drive[pairs[:, 0]] == drive[pairs[:, 1]]]
    rho = np.zeros(len(edges) - 1)
    if len(pairs) == 0 or noise.camera_sd <= 0:
        return edges, rho
    measured = _offset_semivariance(positions, ex, ey, pairs, edges)
    expected = np.zeros(len(edges) - 1)
    for seed in range(replicates):
        report(progress, 1.0)  # a cancel point
        null_rays = null_replicate(rays, ux, uy, ray_asset, noise, noise.camera_sd, (ex, ey), seed)
        _, _, _, nex, ney = assign_and_adjust(null_rays, ux, uy, ray_asset, noise, options)
        expected += _offset_semivariance(positions, nex, ney, pairs, edges) / replicates
    rho = np.clip(1.0 - measured / np.where(expected > 0, expected, np.inf), 0.0, 1.0)
    return edges, rho


def common_share(rays: Rays, ray_asset, ex, ey, n_assets, edges, rho):
    """Per asset, the mean of ρ(d) (camera_error_correlation) over the pairs of its cameras (0 for
    a pair of two drives, when the rays know their drives): the share of the GPS variance its
    cameras have in common, which moves it as a whole (for cameras whose errors correlate alike,
    ρ̄: Σ = σ² ((1 − ρ̄) I + ρ̄ 11ᵀ)). An asset seen from several drives is placed by their
    independent errors, which average out."""
    members = np.flatnonzero(ray_asset >= 0)
    asset, cam = ray_asset[members], rays.camera[members]
    order = np.argsort(asset, kind="stable")
    asset, cam = asset[order], cam[order]
    cx, cy = rays.camera_positions()
    px, py = cx + ex, cy + ey
    drive = rays.camera_drive()
    start = np.searchsorted(asset, np.arange(n_assets))
    size = np.bincount(asset, minlength=n_assets)
    total, count = np.zeros(n_assets), np.zeros(n_assets)
    for k in np.unique(size[size >= 2]):
        which = np.flatnonzero(size == k)
        i, j = np.triu_indices(int(k), 1)
        ci, cj = cam[start[which][:, None] + i[None]], cam[start[which][:, None] + j[None]]
        d = np.hypot(px[ci] - px[cj], py[ci] - py[cj])
        b = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, len(edges) - 2)
        same = 1.0 if drive is None else drive[ci] == drive[cj]  # two drives: independent errors
        total[which] = (rho[b] * same).sum(axis=1)
        count[which] = len(i)
    return np.where(count > 0, total / np.maximum(count, 1), 0.0)


def _replicate_sample(rays: Rays, ux, uy, ray_asset, ex, ey):
    """What the replicates run on: for a large input the rays of random tiles (_estimation_rays),
    their assets and cameras' offsets re-indexed, enough for the factors they measure at a
    fraction of the work; else the input as it is."""
    sample = _estimation_rays(rays)
    if sample is None:
        return rays, ux, uy, ray_asset, ex, ey
    sub, new_index, camera_id = sample
    keep = new_index >= 0
    sub_asset = np.full(len(sub), -1, np.int64)
    sub_asset[new_index[keep]] = ray_asset[keep]
    held, sub_asset = np.unique(sub_asset, return_inverse=True)
    sub_asset = sub_asset.astype(np.int64) - int(held[0] < 0)
    held = held[held >= 0]
    return sub, ux[held], uy[held], sub_asset, ex[camera_id], ey[camera_id]


def null_replicate(rays: Rays, ax, ay, ray_asset, noise: Noise, camera_sd, camera_shift=None, seed=0):
    """The rays as `noise` says they would be with GPS errors independent between cameras: the
    assets (or tracks) at (ax, ay) and the cameras (moved by camera_shift = (ex, ey), when given)
    taken as the truth, each ray of an asset drawn again towards it (bearing σb, depth σd about
    the log-scale b), every camera moved by an independent error of `camera_sd` per axis, its
    other rays (false detections, rays no asset holds) with it. Deterministic for a seed."""
    rng = np.random.default_rng(seed)
    nc = rays.n_cameras
    ex, ey = camera_shift if camera_shift is not None else (np.zeros(nc), np.zeros(nc))
    gx, gy = rng.normal(0.0, camera_sd, nc), rng.normal(0.0, camera_sd, nc)
    ray = np.flatnonzero(ray_asset >= 0)
    asset, cam = ray_asset[ray], rays.camera[ray]
    vx, vy = ax[asset] - rays.x[ray] - ex[cam], ay[asset] - rays.y[ray] - ey[cam]
    angle = np.arctan2(vx, vy) + rng.normal(0.0, noise.bearing_sd, len(ray))
    dx, dy, depth = rays.dx.copy(), rays.dy.copy(), rays.depth.copy()
    dx[ray], dy[ray] = np.sin(angle), np.cos(angle)
    log_error = rng.normal(0.0, noise.depth_sd, len(ray))
    depth[ray] = np.where(np.isfinite(depth[ray]), np.hypot(vx, vy) * np.exp(log_error - noise.depth_bias), np.nan)
    return rays.moved(rays.x + (ex + gx)[rays.camera], rays.y + (ey + gy)[rays.camera], dx, dy, depth)


def _replicate_mahalanobis2(rays: Rays, ux, uy, ray_asset, ex, ey, noise: Noise, camera_sd,
                            options: MultiviewOptions, seed):
    """Squared Mahalanobis distances, to their truth, of the assets of a replicate drawn with
    independent GPS errors of camera_sd (null_replicate from the assets and adjusted cameras), its
    assets formed from its rays and the cameras adjusted as the data's were (formed_and_adjusted),
    placed, and given covariances J⁻¹ × jackknife as the data's are; each true asset with its
    nearest replicate asset, where each is the other's nearest."""
    null_rays = null_replicate(rays, ux, uy, ray_asset, noise, camera_sd, (ex, ey), seed)
    nx, ny, null_asset, nex, ney = formed_and_adjusted(null_rays, noise, options)
    members = np.flatnonzero(null_asset >= 0)
    a, n = null_asset[members], len(nx)
    if n == 0:
        return np.empty(0)
    fit_rays, fit_noise = null_rays, noise
    if options.adjust_cameras:
        fit_rays, fit_noise = adjusted_fit(null_rays, noise, nex, ney)
    _, _, px, py, _ = place(fit_rays, a, members, nx, ny, fit_noise, n)
    cov = asset_covariance(null_rays, a, members, px, py, replace(noise, camera_sd=camera_sd), n)
    cov = cov * jackknife_inflation(null_rays, a, members, px, py, noise, n)[:, None, None]
    _, near = cKDTree(np.column_stack([px, py])).query(np.column_stack([ux, uy]))
    _, back = cKDTree(np.column_stack([ux, uy])).query(np.column_stack([px, py]))
    truth = np.flatnonzero(back[near] == np.arange(len(ux)))
    c = cov[near[truth]]
    with np.errstate(invalid="ignore", divide="ignore"):
        d2 = mahalanobis2(c, ux[truth] - px[near[truth]], uy[truth] - py[near[truth]])
    return d2[np.isfinite(d2) & (c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0)]


def replicate_calibration(rays: Rays, ux, uy, ray_asset, ex, ey, noise: Noise, independent_sd,
                          options: MultiviewOptions, replicates=2, progress: Callable = None):
    """The factor on each asset's J⁻¹ × jackknife that replicates of the data with known truth
    ask for (a parametric bootstrap): `replicates` replicates drawn from the assets and adjusted
    cameras with independent GPS errors of independent_sd, their assets formed and the cameras
    adjusted as the data's were (_replicate_mahalanobis2); the 95th percentile of their assets'
    squared Mahalanobis distances to the truth over χ²₂(95 %). The joint adjustment lowers the
    errors by more than one asset's rays show (a camera that sees several assets is placed by all
    of them), a neighbour's ray that a track took raises them: the replicates have both. (With
    the rays handed to the true assets instead, as many assets held a neighbour's ray but were
    less off for it: on the DublinTL grid at 1 m, 4°, 30 %, such assets of the replicates
    covered 90–95 %, those of the data 77–90 %, and the data's ellipses 86–92 % in all.) 1 below
    20 assets. (For a large input the caller passes _replicate_sample's.) `progress` is told 1 before each
    replicate (a cancel point)."""
    if len(ux) < 20:
        return 1.0
    m2 = []
    for seed in range(replicates):
        report(progress, 1.0)  # a cancel point
        m2.append(_replicate_mahalanobis2(rays, ux, uy, ray_asset, ex, ey, noise, independent_sd, options, seed))
    m2 = np.concatenate(m2)
    return float(np.quantile(m2, 0.95) / chi2.ppf(0.95, 2)) if len(m2) >= 20 else 1.0


def assign_and_adjust(rays: Rays, ux, uy, ray_asset, noise: Noise, options: MultiviewOptions,
                      stage: Callable = None):
    """The rays given again to the assets (reassign), then, with options.adjust_cameras, the
    cameras adjusted jointly with them and the rays regrouped in turn (adjust_and_regroup): what
    the data's assets go through after the greedy pass, for a replicate. `stage(lo, span)` makes a
    progress callback (None: none). Returns ux, uy, ray_asset and the cameras' offsets ex, ey."""
    assets, adjusted = adjust_and_regroup(rays, reassigned(rays, ux, uy, ray_asset, noise, options), noise, options,
                                          stage)
    return (assets.x, assets.y, assets.ray_asset) + camera_offsets(adjusted, rays.n_cameras)


def formed_and_adjusted(rays: Rays, noise: Noise, options: MultiviewOptions):
    """The assets formed from the rays as the data's were, from the candidates on (form_assets,
    the greedy pass included), then adjusted and regrouped (adjust_and_regroup), under the noise
    given (not estimated again): for a replicate whose assets must be found, not handed over, so
    that a track that took a neighbour's ray, or two lights made one, happens in it as in the
    data. Returns x, y, ray_asset and the cameras' offsets ex, ey."""
    candidates = admissible_intersections(rays, options.mrf_options())
    formed = form_assets(rays, options, noise, candidates)
    assets, adjusted = adjust_and_regroup(rays, formed.assets, noise, options)
    return (assets.x, assets.y, assets.ray_asset) + camera_offsets(adjusted, rays.n_cameras)


def reassigned(rays: Rays, ux, uy, ray_asset, noise: Noise, options: MultiviewOptions) -> "Assets":
    """The assets after options.reassign_rounds of reassign, in canonical order."""
    if options.reassign_rounds:
        ux, uy, ray_asset = reassign(rays, ux, uy, ray_asset, noise, _Gates(options.gate_probability),
                                     options.max_distance, options.min_views, options.reassign_rounds)
    return canonical(ux, uy, ray_asset)


def camera_offsets(adjusted: Optional["Adjusted"], n_cameras):
    """(ex, ey) per camera: the adjustment's, or 0 without one."""
    if adjusted is None:
        return np.zeros(n_cameras), np.zeros(n_cameras)
    return adjusted.offset_x, adjusted.offset_y


def asset_covariance(rays: Rays, asset, ray, x, y, noise: Noise, n_assets):
    """(n, 2, 2) J⁻¹ of each asset's rays at (x, y) (normal_equations under `noise`): the
    covariance of its least-squares position when the rays' errors are independent of each
    other; NaN where its rays are parallel without depth. (Measured on the DublinTL grid, seeds
    0–2: each ray's camera with the joint adjustment's posterior variance from its other rays,
    in place of the camera σ, gives 77–100 % coverage, against 89–100 % with the σ: assets that
    hold a neighbour's ray are off by more than the adjusted cameras say.)"""
    jxx, jxy, jyy, _, _ = normal_equations(rays, asset, ray, x, y, noise, n_assets)
    det = jxx * jyy - jxy ** 2
    det = np.where(det > 1e-12 * np.maximum(jxx + jyy, 1e-12) ** 2, det, np.nan)
    cov = np.empty((n_assets, 2, 2))
    cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1] = jyy / det, -jxy / det, jxx / det
    cov[:, 1, 0] = cov[:, 0, 1]
    return cov


def place(rays: Rays, asset, ray, x0, y0, noise: Noise, n_assets, prior: MapPrior = None, cutoff=DEFAULT_CUTOFF):
    """Each asset's least-squares position over its rays, without and (when given) with the
    map prior's term; and the RMS of its rays' normalised residuals there (√(Σ z² / terms)).
    Returns ux, uy (without the prior), px, py (with it; the same without one), residual."""
    ux, uy = fit(rays, asset, ray, x0, y0, noise, n_assets)
    px, py = ux, uy
    if prior is not None and len(prior):
        k, _, _ = kernel_sum_and_gradient(prior, ux, uy, cutoff)
        px, py = fit(rays, asset, ray, ux, uy, noise, n_assets, prior, cutoff)
        # no prior node within the cut-off: the prior has neither value nor slope there
        px, py = np.where(k > 0, px, ux), np.where(k > 0, py, uy)
    _, _, zl2, za2, has = residuals(rays, ray, px[asset], py[asset], noise)
    terms = np.bincount(asset, weights=1.0 + has, minlength=n_assets)
    residual = np.sqrt(np.bincount(asset, weights=zl2 + za2, minlength=n_assets) / np.maximum(terms, 1.0))
    return ux, uy, px, py, residual


def point_of_feet(foot_x, foot_y, dir_x, dir_y, asset, n_assets):
    """The point whose feet on the rays (direction dir) are (foot_x, foot_y): Σ u uᵀ (p − sᵢ)
    = 0, solved per asset; the plain mean of the feet where the rays are all parallel. The
    multiview method writes each asset's sites as such feet, so this gives the asset back."""
    def acc(w):
        return np.bincount(asset, weights=w, minlength=n_assets)

    axx, axy, ayy = acc(dir_x * dir_x), acc(dir_x * dir_y), acc(dir_y * dir_y)
    bx = acc(dir_x * dir_x * foot_x + dir_x * dir_y * foot_y)
    by = acc(dir_x * dir_y * foot_x + dir_y * dir_y * foot_y)
    det = axx * ayy - axy ** 2
    ok = det > 1e-6 * np.maximum(axx + ayy, 1e-12) ** 2
    det = np.where(ok, det, 1.0)
    cnt = np.maximum(acc(np.ones(len(asset))), 1.0)
    px = np.where(ok, (ayy * bx - axy * by) / det, acc(foot_x) / cnt)
    py = np.where(ok, (axx * by - axy * bx) / det, acc(foot_y) / cnt)
    return px, py


def _estimation_rays(rays: Rays, target=_ESTIMATE_RAYS, tile=200.0):
    """For large inputs, the rays of a random set of square tiles holding about `target` rays:
    enough for the noise estimate at a fraction of the work; (sub rays, each ray's index among
    them or −1, each sub camera's index in `rays`). None when the input is small enough to use
    whole."""
    n = len(rays)
    if n <= 1.5 * target:
        return None
    ix = np.floor(rays.x / tile).astype(np.int64)
    iy = np.floor(rays.y / tile).astype(np.int64)
    key = (ix - ix.min()) * (iy.max() - iy.min() + 1) + (iy - iy.min())
    tiles, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    order = np.random.default_rng(0).permutation(len(tiles))
    take = order[:int(np.searchsorted(np.cumsum(counts[order]), target)) + 1]
    chosen = np.zeros(len(tiles), bool)
    chosen[take] = True
    keep = chosen[inverse]
    new_index = np.full(n, -1, np.int64)
    new_index[keep] = np.arange(int(keep.sum()))
    sub, camera_id = rays.take(np.flatnonzero(keep))
    return sub, new_index, camera_id


@dataclass(frozen=True)
class NoiseModel:
    """What the first pass decides: the given noise (with the depths' unit), the noise the second
    pass uses, the estimate (None: not estimated) and what to log. Tiles of one survey share one
    (core.triangulation_tiles), computed from the whole survey."""

    given: Noise
    noise: Noise
    estimated: Optional[Noise]
    log: tuple = ()


def noise_from_data(rays: Rays, options: MultiviewOptions, candidates=None, progress: Callable = None) -> NoiseModel:
    """The first pass: the depths' unit and the noise estimated from the data (or the given noise
    when options.estimate_noise is off). `candidates`: the admissible intersections of all rays
    when the caller has them; for a large input only a sample's are needed (and computed here)."""
    given = options.noise()
    if not options.estimate_noise:
        return NoiseModel(given, given, None)
    sample = _estimation_rays(rays)
    if sample is None:
        sub_rays = rays
        sub_candidates = candidates if candidates is not None else admissible_intersections(rays, options.mrf_options())
    else:
        sub_rays, new_index, _ = sample
        if candidates is None:  # the sample's own: the pairwise admissible intersections of its rays
            sub_candidates = admissible_intersections(sub_rays, options.mrf_options())
        else:
            both = (new_index[candidates.ray_a] >= 0) & (new_index[candidates.ray_b] >= 0)
            sub_candidates = Nodes(ray_a=new_index[candidates.ray_a[both]], ray_b=new_index[candidates.ray_b[both]],
                                   dist_a=candidates.dist_a[both], dist_b=candidates.dist_b[both],
                                   x=candidates.x[both], y=candidates.y[both])
    # the depths' unit first: the median of ln(range/depth) over the candidates' two rays, so that even the
    # first pass's depth gates mean the same whatever the unit. Ghost candidates bias it (with headings a few
    # degrees off, crossing rays of different objects meet nearer than either: measured ln 0.64 on the demo's
    # raw metadata, whose depths are within ln 0.92 of their assets' ranges), so it is used only where the
    # first pass's log-depth gate, √χ²₁ σd, would not let the true rays through: the first pass then finds the
    # depths' scale from its tracks
    log_ratio = np.concatenate([np.log(sub_candidates.dist_a / sub_rays.depth[sub_candidates.ray_a]),
                                np.log(sub_candidates.dist_b / sub_rays.depth[sub_candidates.ray_b])])
    log_ratio = log_ratio[np.isfinite(log_ratio)]
    unit_gate = np.sqrt(_Gates(options.gate_probability).g1) * given.depth_sd
    if len(log_ratio) >= 20 and abs(np.median(log_ratio)) > unit_gate:
        given = replace(given, depth_bias=float(np.median(log_ratio)))
    tx, ty, rt, _, _, _ = form_tracks(sub_rays, options, given, sub_candidates, progress)
    estimated = estimate_noise(sub_rays, tx, ty, rt, given)
    if estimated is None:
        return NoiseModel(given, given, None, ("too few tracks with ≥ 4 cameras to estimate the noise: the given "
                                               "noise is used",))
    # the bearing σ only raised by its estimate: one below the given σ is as likely the camera σ taking its
    # share (the two trade off at street ranges, and the estimate from a few tracks is poor)
    noise = Noise(max(estimated.bearing_sd, given.bearing_sd), given.camera_sd,
                  max(estimated.depth_sd, 0.02), estimated.depth_bias)
    line = ("noise estimated from {} track(s) with ≥ {} cameras: bearing {:.2f}°, camera {:.2f} m, "
            "depth {:.0%}, depth scale {:.3f} (given: bearing {:.2f}°, camera {:.2f} m, "
            "depth {:.0%})".format(
                int((np.bincount(rt[rt >= 0]) >= _ESTIMATE_MIN_VIEWS).sum()), _ESTIMATE_MIN_VIEWS,
                np.degrees(estimated.bearing_sd), estimated.camera_sd, estimated.depth_sd,
                np.exp(estimated.depth_bias), np.degrees(given.bearing_sd), given.camera_sd,
                given.depth_sd))
    return NoiseModel(given, noise, estimated, (line,))


@dataclass
class Assets:
    """The assets between multiview's steps: positions (local frame) and the asset of each ray
    (−1 for none), numbered in canonical order (canonical)."""

    x: np.ndarray
    y: np.ndarray
    ray_asset: np.ndarray

    def __len__(self):
        return len(self.x)

    def members(self):
        """The rays of some asset and their assets."""
        members = np.flatnonzero(self.ray_asset >= 0)
        return members, self.ray_asset[members]


def canonical(x, y, ray_asset) -> Assets:
    """Assets numbered by position (x, then y): an order that does not depend on which rays or
    assets a computation saw besides them, so that cells of one survey and the one job hand the
    joint adjustment the same problem in the same order (core.triangulation_tiles)."""
    order = np.lexsort((y, x))
    new = np.empty(len(order) + 1, np.int64)
    new[order] = np.arange(len(order))
    new[-1] = -1
    return Assets(x[order], y[order], new[np.where(ray_asset >= 0, ray_asset, len(order))])


@dataclass
class Formed:
    """What the greedy pass leaves: the assets and, for the log, the candidates and rounds."""

    assets: Assets
    candidate_a: np.ndarray
    candidate_b: np.ndarray
    rounds: int


def form_assets(rays: Rays, options: MultiviewOptions, noise: Noise, candidates, progress: Callable = None) -> Formed:
    """Tracks (form_tracks), merged into assets (merge_tracks), fitted, and each ray given to an
    asset it fits (reassign). Local: an asset depends on the rays within a few reaches of it."""
    tx, ty, ray_track, ca, cb, rounds = form_tracks(rays, options, noise, candidates, progress)
    gates = _Gates(options.gate_probability)
    asset, ray_asset = merge_tracks(rays, tx, ty, ray_track, noise, gates, options.merge_distance,
                                    options.merge_fragments, options.max_distance)
    n_assets = int(asset.max()) + 1 if len(asset) else 0
    members = np.flatnonzero(ray_asset >= 0)
    a = ray_asset[members]
    # start of each asset: the mean of its tracks
    cnt = np.maximum(np.bincount(asset, minlength=n_assets), 1)
    x0 = np.bincount(asset, weights=tx, minlength=n_assets) / cnt
    y0 = np.bincount(asset, weights=ty, minlength=n_assets) / cnt
    ux, uy = fit(rays, a, members, x0, y0, noise, n_assets)
    return Formed(reassigned(rays, ux, uy, ray_asset, noise, options), ca, cb, rounds)


@dataclass
class Adjusted:
    """The joint adjustment's answer: the assets at their adjusted positions and, per camera,
    the offset and its posterior variance per axis."""

    assets: Assets
    offset_x: np.ndarray
    offset_y: np.ndarray
    camera_var: np.ndarray


def adjust(rays: Rays, assets: Assets, noise: Noise, start: Adjusted = None, progress: Callable = None) -> Adjusted:
    """adjust_cameras over all the assets and their rays (the one global step of multiview)."""
    members, a = assets.members()
    ax, ay, ex, ey, camera_var = adjust_cameras(rays, a, members, assets.x, assets.y, noise, len(assets),
                                                None if start is None else (start.offset_x, start.offset_y),
                                                progress=progress)
    return Adjusted(Assets(ax, ay, assets.ray_asset), ex, ey, camera_var)


def regroup(rays: Rays, adjusted: Adjusted, noise: Noise, options: MultiviewOptions) -> Assets:
    """Each ray given again to the asset it fits best from the moved cameras, each camera with
    its own posterior σ (a neighbour's ray that fitted within the GPS σ no longer does), and
    assets closer than the merge distance made one. Local, as form_assets."""
    gates = _Gates(options.gate_probability)
    moved = shifted(rays, adjusted.offset_x, adjusted.offset_y)
    moved_noise = replace(noise, camera_var=adjusted.camera_var)
    a = adjusted.assets
    ux, uy, ray_asset = reassign(moved, a.x, a.y, a.ray_asset, moved_noise, gates, options.max_distance,
                                 options.min_views, 1)
    ux, uy, ray_asset = merge_close(moved, ux, uy, ray_asset, moved_noise, gates, options.merge_distance)
    return canonical(ux, uy, ray_asset)


def finish(rays: Rays, assets: Assets, noise_model: NoiseModel, formed: Formed, adjusted: Optional[Adjusted],
           ellipses: "EllipseModel", prior: MapPrior = None, cutoff=DEFAULT_CUTOFF) -> MultiviewResult:
    """The final fit of every asset (from the adjusted cameras, with the map prior's term) and
    what is reported of it: residuals, views, covariance. Per asset."""
    given, noise, estimated, log = noise_model.given, noise_model.noise, noise_model.estimated, list(noise_model.log)
    n_assets = len(assets)
    members, a = assets.members()
    ex, ey = camera_offsets(adjusted, rays.n_cameras)
    fit_rays, fit_noise = rays, noise
    if adjusted is not None:
        fit_rays, fit_noise = adjusted_fit(rays, noise, ex, ey)
        seen = np.bincount(rays.camera[members], minlength=rays.n_cameras) > 0
        log.append("cameras adjusted jointly with the assets: RMS offset {:.2f} m over {} camera(s)".format(
            float(np.sqrt(np.mean(ex[seen] ** 2 + ey[seen] ** 2))) if seen.any() else 0.0, int(seen.sum())))
    ux, uy, px, py, _ = place(fit_rays, a, members, assets.x, assets.y, fit_noise, n_assets, prior, cutoff)
    shift = None if prior is None else np.hypot(px - ux, py - uy)
    _, _, zl2, za2, has = residuals(rays, members, px[a], py[a], noise)
    residual = np.sqrt(np.bincount(a, weights=zl2 + za2, minlength=n_assets)
                       / np.maximum(np.bincount(a, weights=1.0 + has, minlength=n_assets), 1.0))
    n_rays = np.bincount(a, minlength=n_assets)
    views = np.unique(np.column_stack([a, rays.camera[members]]), axis=0) if len(a) else np.empty((0, 2), np.int64)
    n_views = np.bincount(views[:, 0], minlength=n_assets) if len(views) else np.zeros(n_assets, np.int64)
    inflation = jackknife_inflation(rays, a, members, px, py, noise, n_assets)
    # the covariance: the rays' own noise with the part of the cameras' GPS error that differs between them,
    # calibrated on replicates with known truth, and the part they share on top (EllipseModel)
    share = common_share(rays, assets.ray_asset, ex, ey, n_assets, ellipses.edges, ellipses.rho)
    common_var = given.camera_sd ** 2 * share
    model_cov = ellipses.calibration * asset_covariance(rays, a, members, px, py,
                                                        replace(noise, camera_sd=ellipses.independent_sd), n_assets)
    log.append(ellipses.log_line(given))
    return MultiviewResult(x=px, y=py, ray_asset=assets.ray_asset, n_views=n_views, n_rays=n_rays, residual=residual,
                           inflation=inflation, model_cov=model_cov, common_camera_sd=ellipses.common_sd,
                           common_var=common_var,
                           camera_offset_x=ex, camera_offset_y=ey,
                           prior_shift_m=shift, unrefined_x=ux, unrefined_y=uy, candidate_a=formed.candidate_a,
                           candidate_b=formed.candidate_b, noise_given=given, noise_used=noise,
                           noise_estimated=estimated, rounds=formed.rounds, log=log,
                           independent_camera_sd=ellipses.independent_sd, ellipse_calibration=ellipses.calibration)


def adjust_and_regroup(rays: Rays, assets: Assets, noise: Noise, options: MultiviewOptions,
                       stage: Callable = None, regroup_step: Callable = None):
    """With options.adjust_cameras, adjust and regroup in turn, 1 + reassign_rounds adjustments
    (the last not regrouped). `stage(lo, span)` makes a progress callback (None: none);
    `regroup_step(adjusted)` → Assets does the regrouping (default: regroup here; the cells of a
    tiled run do it cell by cell, core.triangulation_tiles). Returns the assets and the last
    Adjusted (None without an adjustment)."""
    regroup_step = regroup_step or (lambda adjusted: regroup(rays, adjusted, noise, options))
    adjusted = None
    if options.adjust_cameras:
        steps = 1 + options.reassign_rounds
        for step in range(steps):
            adjusted = adjust(rays, assets, noise, adjusted,
                              None if stage is None else stage(0.9 + 0.1 * step / steps, 0.1 / steps))
            assets = adjusted.assets
            if step < options.reassign_rounds:
                assets = regroup_step(adjusted)
    return assets, adjusted


@dataclass(frozen=True)
class EllipseModel:
    """What the ellipses take from the whole survey, once (the cells of one survey share it): the
    correlation ρ(d) of the cameras' GPS errors over distance bins (camera_error_correlation), the
    camera σ that differs between the cameras of an asset and the σ they share (over all the
    assets), and the replicates' factor on J⁻¹ (replicate_calibration)."""

    edges: np.ndarray
    rho: np.ndarray
    independent_sd: float
    common_sd: float
    calibration: float

    def log_line(self, given: Noise):
        return ("ellipses: of the given camera σ {:.2f} m, {:.2f} m differs between the cameras of an asset and "
                "{:.2f} m is common to them (GPS error correlated along the drive); the rays' covariance × {:.2f} "
                "(replicates with known truth)".format(given.camera_sd, self.independent_sd, self.common_sd,
                                                        self.calibration))


def ellipse_model(rays: Rays, assets: Assets, adjusted: Optional[Adjusted], noise_model: NoiseModel,
                  options: MultiviewOptions, progress: Callable = None) -> EllipseModel:
    """The EllipseModel of the assets (as the last adjustment placed them) and the adjusted cameras."""
    given, noise = noise_model.given, noise_model.noise
    n_assets = len(assets)
    ex, ey = camera_offsets(adjusted, rays.n_cameras)
    sample = _replicate_sample(rays, assets.x, assets.y, assets.ray_asset, ex, ey)
    edges, rho = camera_error_correlation(*sample, noise, options, progress=progress)
    share = common_share(rays, assets.ray_asset, ex, ey, n_assets, edges, rho)
    common_sd = float(np.sqrt(np.mean(given.camera_sd ** 2 * share))) if n_assets else 0.0
    independent_sd = given.camera_sd * float(np.sqrt(1.0 - np.mean(share))) if n_assets else given.camera_sd
    calibration = replicate_calibration(*sample, noise, independent_sd, options, progress=progress)
    return EllipseModel(edges, rho, independent_sd, common_sd, calibration)


def multiview(rays: Rays, options: MultiviewOptions = None, prior: MapPrior = None, cutoff=DEFAULT_CUTOFF,
              progress: Callable = None, noise_model: NoiseModel = None) -> MultiviewResult:
    """Assets from rays by greedy multi-view track formation (see the module's text).
    `noise_model`: the first pass's decision when the caller made it (tiles of one survey).
    The steps are form_assets, then adjust and regroup in turn (adjust_and_regroup), the
    ellipses' survey-wide model (ellipse_model), then finish: core.triangulation_tiles runs the
    local ones in cells."""
    options = options or MultiviewOptions()
    options.validate()
    candidates = admissible_intersections(rays, options.mrf_options(),
                                          None if progress is None else (lambda f: progress(0.02 * f)))

    def stage(lo, span):
        return None if progress is None else (lambda f: progress(lo + span * f))

    first_pass = noise_model is None and options.estimate_noise
    if noise_model is None:
        noise_model = noise_from_data(rays, options, candidates, stage(0.0, 0.45))
    noise = noise_model.noise
    formed = form_assets(rays, options, noise, candidates, stage(0.45, 0.45) if first_pass else stage(0.0, 0.9))
    assets, adjusted = adjust_and_regroup(rays, formed.assets, noise, options, stage)
    ellipses = ellipse_model(rays, assets, adjusted, noise_model, options, progress)
    result = finish(rays, assets, noise_model, formed, adjusted, ellipses, prior, cutoff)
    report(progress, 1.0)
    return result
