"""Synthetic equirectangular panoramas of a textured street, a test bed for Structure from
Motion (SIFT features matched across panoramas a few metres apart) and camera correction.

The scene is a street between two façades (vertical walls at ±half_width from a centre
polyline, one wall per segment, mitred at the bends), closed by an end wall at each end,
with a flat ground z = 0, poles (vertical cylinders, optionally a traffic-light head on
top) and a sky above the façades. Every texture is a deterministic function of the *world*
point (and of the scene's seed), so a façade point looks the same from every panorama:
multi-octave value noise (a hash of the integer lattice, smoothstep interpolation) plus
structured content (window grids with frames, posters, shop windows, drainpipes on the
façades; asphalt, lane markings, a kerb and paving tiles on the ground; a light band on the
poles). The sky depends on the direction only (it lies at infinity).

Frame and conventions: x = east, y = north, z = up, in metres. A panorama's heading is the
compass bearing (degrees clockwise from north) of its centre column; column c of a W-wide
panorama looks at bearing heading + ((c + 0.5)/W − 0.5)·360, row r of an H-high one at
pitch (0.5 − (r + 0.5)/H)·180; a direction of bearing b and pitch p is
(cos p·sin b, cos p·cos b, sin p).

Ray casting exploits the equirectangular grid: the horizontal direction of a ray depends on
its column only, so the walls (and the 2-D footprint of each pole) are intersected once per
column; each pixel then only needs its pitch (distance = horizontal distance / cos p,
height = camera height + horizontal distance · tan p). Textures are band-limited by the
pixel's footprint on the surface (octaves and edges finer than a pixel fade out), which
keeps the distant and grazing parts of the image free of aliasing and consistent between
panoramas.
"""
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

#: Kinds of surface hit by a pixel.
SKY, GROUND, WALL, POLE, HEAD = 0, 1, 2, 3, 4

#: Traffic-light head: half size (x and y) and height of the box on top of a pole.
HEAD_HALF_M = 0.18
HEAD_HEIGHT_M = 0.9

#: Pixels per chunk of rays (keeps the peak memory of a 4096×2048 render well under 1 GB).
_CHUNK_PIXELS = 1 << 18
#: At most this many threads render chunks at the same time.
_MAX_THREADS = 4


@dataclass
class StreetScene:
    """A street: centre line (N ≥ 2 vertices, metres), façades at ±half_width_m, poles."""

    centreline: np.ndarray
    half_width_m: float = 8.0
    facade_height_m: float = 12.0
    objects: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    pole_radius_m: float = 0.12
    pole_height_m: float = 4.0
    traffic_light_heads: object = True  # bool, or one bool per object
    seed: int = 0

    def __post_init__(self):
        self.centreline = np.asarray(self.centreline, float).reshape(-1, 2)
        self.objects = np.asarray(self.objects, float).reshape(-1, 2)
        if len(self.centreline) < 2:
            raise ValueError("the centre line needs at least two vertices")
        if np.any(np.hypot(*np.diff(self.centreline, axis=0).T) <= 1e-9):
            raise ValueError("the centre line has a zero-length segment")
        for name in ("half_width_m", "facade_height_m", "pole_radius_m", "pole_height_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive")
        heads = np.asarray(self.traffic_light_heads, bool)
        if heads.ndim and heads.shape != (len(self.objects),):
            raise ValueError("traffic_light_heads: a bool, or one per object")
        self.seed = int(self.seed)

    def heads(self):
        """Whether each object carries a traffic-light head, (M,) bool."""
        return np.broadcast_to(np.asarray(self.traffic_light_heads, bool), (len(self.objects),))

    @property
    def length_m(self):
        return float(np.hypot(*np.diff(self.centreline, axis=0).T).sum())


def default_scene(seed=0, bend=False, length_m=60.0):
    """A street running north (or north then north-east with ``bend``), 16 m wide, with
    poles along both kerbs every 12 m, those of the first and last pair traffic lights."""
    if bend:
        half = length_m / 2
        turn = np.radians(35.0)
        centre = np.array([[0.0, 0.0], [0.0, half],
                           [half * np.sin(turn), half + half * np.cos(turn)]])
    else:
        centre = np.array([[0.0, 0.0], [0.0, length_m]])
    scene = StreetScene(centre, seed=seed)
    side = scene.half_width_m - 2.0
    poles = []
    for s in np.arange(6.0, scene.length_m - 3.0, 12.0):
        for sign in (-1, 1):
            p, d = _point_at(scene.centreline, s + (3.0 if sign > 0 else 0.0))
            poles.append(p + sign * side * np.array([-d[1], d[0]]))
    scene.objects = np.array(poles)
    heads = np.zeros(len(poles), bool)
    heads[:2] = heads[-2:] = True
    scene.traffic_light_heads = heads
    return scene


def street_cameras(scene, spacing_m=5.0, height_m=2.5, lateral_offset_m=0.0):
    """Camera positions along the centre line, every ``spacing_m`` from spacing_m/2 after the
    start, ``lateral_offset_m`` to the right of the direction of travel (negative: left),
    at ``height_m``. Returns (positions (N, 3), headings (N,) in compass degrees along the
    street)."""
    if not spacing_m > 0:
        raise ValueError("the spacing must be positive")
    s = np.arange(spacing_m / 2, scene.length_m, spacing_m)
    pos = np.zeros((len(s), 3))
    heading = np.zeros(len(s))
    for i, si in enumerate(s):
        p, d = _point_at(scene.centreline, si)
        right = np.array([d[1], -d[0]])
        pos[i, :2] = p + lateral_offset_m * right
        heading[i] = np.degrees(np.arctan2(d[0], d[1])) % 360.0
    pos[:, 2] = height_m
    return pos, heading



def _keep_nearer(dist, kind, index, cols, d3, valid, what, j):
    """Where `valid` and nearer than the current hit, columns `cols` now see object j."""
    sub = dist[:, cols]
    upd = valid & (d3 < sub)
    if upd.any():
        sub[upd] = d3[upd]
        dist[:, cols] = sub
        ks = kind[:, cols]
        ks[upd] = what
        kind[:, cols] = ks
        ix = index[:, cols]
        ix[upd] = j
        index[:, cols] = ix


def render_panorama(scene, position_xyz, heading_deg, width=2048, height=None, aa=1):
    """An equirectangular panorama (H, W, 3) uint8 RGB seen from ``position_xyz``; H = W/2
    unless given. ``aa`` > 1 renders at aa× the size and averages aa×aa blocks."""
    width, height, aa = _size(width, height, aa)
    big_w, big_h = width * aa, height * aa
    chunks, trace_rows = _traces(scene, position_xyz, heading_deg, big_w, big_h)
    parts = _map_chunks(chunks, lambda c: _shade(scene, trace_rows(*c)))
    out = np.concatenate(parts).reshape(big_h, big_w, 3)
    if aa > 1:
        out = out.reshape(height, aa, width, aa, 3).mean(axis=(1, 3), dtype=np.float32)
        out = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    return out


def depth_panorama(scene, position_xyz, heading_deg, width=2048, height=None):
    """Distance (metres, float32 (H, W)) from the camera to the first surface hit by each
    pixel's central ray; inf for the sky."""
    width, height, _ = _size(width, height, 1)
    chunks, trace_rows = _traces(scene, position_xyz, heading_deg, width, height)
    return np.concatenate(_map_chunks(chunks, lambda c: trace_rows(*c)["dist"]))


def object_panorama(scene, position_xyz, heading_deg, width=2048, height=None, kinds=(POLE, HEAD)):
    """Which object (index into scene.objects) each pixel sees where it sees one of `kinds`
    (poles and traffic-light heads by default; (HEAD,) for the heads alone); −1 elsewhere:
    int32 (H, W). A perfect detector's masks."""
    width, height, _ = _size(width, height, 1)
    chunks, trace_rows = _traces(scene, position_xyz, heading_deg, width, height)

    def labels(c):
        t = trace_rows(*c)
        return np.where(np.isin(t["kind"], kinds), t["index"], -1).astype(np.int32)

    return np.concatenate(_map_chunks(chunks, labels)).reshape(height, width)


def project(position_xyz, heading_deg, points_xyz, width, height=None):
    """Pixel coordinates (column, row), continuous with pixel centres at integers, of world
    points in a panorama taken at ``position_xyz`` with ``heading_deg``; columns in
    [−0.5, W − 0.5)."""
    width, height, _ = _size(width, height, 1)
    v = np.atleast_2d(np.asarray(points_xyz, float)) - np.asarray(position_xyz, float)
    bearing = np.degrees(np.arctan2(v[:, 0], v[:, 1]))
    pitch = np.degrees(np.arctan2(v[:, 2], np.hypot(v[:, 0], v[:, 1])))
    rel = np.mod(bearing - heading_deg + 180.0, 360.0) - 180.0
    col = (rel / 360.0 + 0.5) * width - 0.5
    row = (0.5 - pitch / 180.0) * height - 0.5
    return col, row


# --------------------------------------------------------------------------- geometry


def _size(width, height, aa):
    width = int(width)
    height = width // 2 if height is None else int(height)
    aa = int(aa)
    if width < 2 or height < 1 or aa < 1:
        raise ValueError("the panorama needs width ≥ 2, height ≥ 1 and aa ≥ 1")
    return width, height, aa


def _point_at(centre, s):
    """Point and unit direction of the centre line at arc length s (clamped)."""
    seg = np.diff(centre, axis=0)
    lengths = np.hypot(*seg.T)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    d = seg[k] / lengths[k]
    return centre[k] + (s - cum[k]) * d, d


def _offset(centre, offset):
    """The centre polyline offset by ``offset`` to the left, mitred at the vertices."""
    seg = np.diff(centre, axis=0)
    d = seg / np.hypot(*seg.T)[:, None]
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    pts = [centre[0] + offset * n[0]]
    for i in range(1, len(centre) - 1):
        m = n[i - 1] + n[i]
        pts.append(centre[i] + offset * m / (1.0 + n[i - 1] @ n[i]))
    pts.append(centre[-1] + offset * n[-1])
    return np.array(pts)


def _walls(scene):
    """Wall segments: start A (K, 2), end B (K, 2), texture side id (K,), u of A (K,)."""
    left = _offset(scene.centreline, scene.half_width_m)
    right = _offset(scene.centreline, -scene.half_width_m)
    a, b, side, u0 = [], [], [], []
    for sid, line in ((0, left), (1, right)):
        u = 0.0
        for i in range(len(line) - 1):
            a.append(line[i])
            b.append(line[i + 1])
            side.append(sid)
            u0.append(u)
            u += float(np.hypot(*(line[i + 1] - line[i])))
    for sid, (p, q) in ((2, (right[0], left[0])), (3, (left[-1], right[-1]))):
        a.append(p)
        b.append(q)
        side.append(sid)
        u0.append(0.0)
    return np.array(a), np.array(b), np.array(side), np.array(u0)


def _traces(scene, position_xyz, heading_deg, width, height):
    """The chunks of rows [(r0, r1), ...] and a function (r0, r1) → trace; a trace holds,
    per pixel of the chunk (flattened row-major), the kind of surface hit, distance, hit
    point, unit ray direction, the wall or object index and the pixel's footprint on the
    surface (metres)."""
    o = np.asarray(position_xyz, float).reshape(3)
    ox, oy, oz = o
    if not 0 < oz < scene.facade_height_m:
        raise ValueError("the camera must be above the ground and below the façades' top")
    bearing = np.radians(heading_deg + ((np.arange(width) + 0.5) / width - 0.5) * 360.0)
    pitch = np.radians((0.5 - (np.arange(height) + 0.5) / height) * 180.0)
    dx, dy = np.sin(bearing), np.cos(bearing)

    # Walls, per column: nearest horizontal distance, which wall.
    a, b, side, u0 = _walls(scene)
    t_wall = np.full(width, np.inf)
    k_wall = np.full(width, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(len(a)):
            ex, ey = b[k] - a[k]
            wx, wy = a[k, 0] - ox, a[k, 1] - oy
            den = dx * ey - dy * ex
            t = (wx * ey - wy * ex) / den
            s = (wx * dy - wy * dx) / den
            ok = (t > 1e-9) & (s >= 0) & (s <= 1) & (t < t_wall)
            t_wall[ok] = t[ok]
            k_wall[ok] = k

    # Poles and heads, per column: horizontal entry (and exit) distances.
    r, h = scene.pole_radius_m, scene.pole_height_m
    poles, heads = [], []
    has_head = scene.heads()
    for j, (cx, cy) in enumerate(scene.objects):
        fx, fy = ox - cx, oy - cy
        fd = fx * dx + fy * dy
        disc = fd * fd - (fx * fx + fy * fy - r * r)
        if fx * fx + fy * fy > r * r:
            with np.errstate(invalid="ignore"):
                t_in = -fd - np.sqrt(disc)
            cols = np.nonzero((disc > 0) & (t_in > 0))[0]
            if len(cols):
                poles.append((j, cols, t_in[cols]))
        if has_head[j]:
            with np.errstate(divide="ignore", invalid="ignore"):
                tx1, tx2 = (cx - HEAD_HALF_M - ox) / dx, (cx + HEAD_HALF_M - ox) / dx
                ty1, ty2 = (cy - HEAD_HALF_M - oy) / dy, (cy + HEAD_HALF_M - oy) / dy
            tx1, tx2 = np.where(np.isnan(tx1), -np.inf, tx1), np.where(np.isnan(tx2), np.inf, tx2)
            ty1, ty2 = np.where(np.isnan(ty1), -np.inf, ty1), np.where(np.isnan(ty2), np.inf, ty2)
            t0 = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
            t1 = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
            cols = np.nonzero((t0 > 0) & (t1 >= t0))[0]
            if len(cols):
                heads.append((j, cols, t0[cols], t1[cols]))

    rows_per_chunk = max(1, _CHUNK_PIXELS // width)
    a_pix = 2.0 * np.pi / width  # angular size of a pixel (horizontally; vertically π/H)
    a_pix = max(a_pix, np.pi / height)
    fh = scene.facade_height_m

    def trace_rows(r0, r1):
        p = pitch[r0:r1, None]
        cosp, sinp = np.cos(p), np.sin(p)
        tanp = sinp / cosp
        shape = (r1 - r0, width)
        kind = np.zeros(shape, np.int8)
        dist = np.full(shape, np.inf)
        index = np.broadcast_to(k_wall, shape).copy()

        # Walls or ground (the street is closed, so a wall ends every horizontal ray).
        # A downward ray meets the ground first iff it is below z = 0 at the wall; a ray
        # above the façades' top at the wall goes to the sky (all walls are as high).
        with np.errstate(invalid="ignore", divide="ignore"):
            z_wall = oz + t_wall[None, :] * tanp
            t_ground = np.broadcast_to(-oz / sinp, shape)
        wall = (z_wall >= 0) & (z_wall <= fh) & np.isfinite(z_wall)
        dist[wall] = np.broadcast_to(t_wall[None, :] / cosp, shape)[wall]
        kind[wall] = WALL
        ground = (np.broadcast_to(sinp, shape) < 0) & ~wall & ~(z_wall > fh)
        dist[ground] = t_ground[ground]
        kind[ground] = GROUND

        # Poles: hit if the entry point lies within [0, h] and nearer than what is there.
        for j, cols, t_in in poles:
            z = oz + t_in[None, :] * tanp
            d3 = t_in[None, :] / cosp
            _keep_nearer(dist, kind, index, cols, d3, (z >= 0) & (z <= h), POLE, j)
        # Heads: a side face at the entry, else the bottom (or top) face.
        top = h + HEAD_HEIGHT_M
        for j, cols, t0, t1 in heads:
            z0 = oz + t0[None, :] * tanp
            z1 = oz + t1[None, :] * tanp
            th = np.where((z0 >= h) & (z0 <= top), t0[None, :], np.inf)
            with np.errstate(divide="ignore", invalid="ignore"):
                th = np.where((z0 < h) & (z1 >= h), (h - oz) / tanp, th)
                th = np.where((z0 > top) & (z1 <= top), (top - oz) / tanp, th)
            d3 = th / cosp
            _keep_nearer(dist, kind, index, cols, d3, np.isfinite(d3) & (d3 > 0), HEAD, j)

        dirs = np.empty(shape + (3,))
        dirs[..., 0] = cosp * dx[None, :]
        dirs[..., 1] = cosp * dy[None, :]
        dirs[..., 2] = sinp
        kind = kind.ravel()
        dist = dist.ravel()
        dirs = dirs.reshape(-1, 3)
        hit = o + np.where(kind[:, None] == SKY, 0.0, dist[:, None]) * dirs
        # Footprint: distance × angular pixel size / cosine of incidence (capped).
        cos_inc = np.ones(len(kind))
        g = kind == GROUND
        cos_inc[g] = -dirs[g, 2]
        w = kind == WALL
        if w.any():
            kw = index.ravel()[w]
            e = b[kw] - a[kw]
            nrm = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
            cos_inc[w] = np.abs(nrm[:, 0] * dirs[w, 0] + nrm[:, 1] * dirs[w, 1])
        fp = np.where(kind == SKY, a_pix, np.where(np.isfinite(dist), dist, 0.0) * a_pix
                      / np.maximum(cos_inc, 0.08))
        return {
            "kind": kind, "dist": dist.reshape(shape).astype(np.float32), "hit": hit,
            "dir": dirs, "index": index.ravel(), "fp": fp, "walls": (a, b, side, u0),
        }

    chunks = [(r0, min(height, r0 + rows_per_chunk)) for r0 in range(0, height, rows_per_chunk)]
    return chunks, trace_rows


def _map_chunks(chunks, fn):
    """fn over the chunks, on a few threads (numpy releases the GIL); results in order."""
    try:
        workers = len(os.sched_getaffinity(0))
    except AttributeError:
        workers = os.cpu_count() or 1
    workers = max(1, min(workers, _MAX_THREADS, len(chunks)))
    if workers == 1:
        return [fn(c) for c in chunks]
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(fn, chunks))


# --------------------------------------------------------------------------- noise


_M1, _M2, _M3 = np.uint32(0x8DA6B343), np.uint32(0xD8163841), np.uint32(0xCB1AB31F)


def _hash(ix, iy, salt):
    """uint32 hash of integer lattice coordinates (int64 arrays) and an integer salt."""
    with np.errstate(over="ignore"):
        h = ix.astype(np.uint32) * _M1
        h ^= iy.astype(np.uint32) * _M2
        h ^= np.uint32((int(salt) * 0x9E3779B1) & 0xFFFFFFFF)
        h ^= h >> np.uint32(15)
        h *= np.uint32(0x2C1B3C6D)
        h ^= h >> np.uint32(12)
        h *= np.uint32(0x297A2D39)
        h ^= h >> np.uint32(15)
    return h


def _rand(ix, iy, salt):
    """Uniform [0, 1) float32 from integer lattice coordinates."""
    return (_hash(ix, iy, salt) >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))


def _vnoise(x, y, salt):
    """Value noise in [0, 1): hashed lattice values, smoothstep-interpolated."""
    fx, fy = np.floor(x), np.floor(y)
    ix, iy = fx.astype(np.int64), fy.astype(np.int64)
    sx = (x - fx).astype(np.float32)
    sy = (y - fy).astype(np.float32)
    sx = sx * sx * (3 - 2 * sx)
    sy = sy * sy * (3 - 2 * sy)
    v00 = _rand(ix, iy, salt)
    v10 = _rand(ix + 1, iy, salt)
    v01 = _rand(ix, iy + 1, salt)
    v11 = _rand(ix + 1, iy + 1, salt)
    top = v00 + sx * (v10 - v00)
    bot = v01 + sx * (v11 - v01)
    return top + sy * (bot - top)


def _fade(freq, fp):
    """Weight of detail of frequency ``freq`` (cycles per metre) at footprint ``fp``."""
    return np.clip(2.0 - 4.0 * freq * fp, 0.0, 1.0).astype(np.float32)


def _fbm(x, y, fp, salt, base_freq=0.25, octaves=7, gain=0.72):
    """Multi-octave value noise, zero-mean, roughly in [−1, 1]; octaves finer than the
    footprint fade to zero."""
    out = np.zeros(np.shape(x), np.float32)
    amp, freq, norm = 1.0, base_freq, 0.0
    for k in range(octaves):
        wgt = _fade(freq, fp)
        if wgt.any():
            # rotate each octave a little so the lattices do not line up
            c, s = np.cos(0.5 * k), np.sin(0.5 * k)
            n = _vnoise(freq * (c * x - s * y) + 17.3 * k, freq * (s * x + c * y) - 5.1 * k,
                        salt * 31 + k)
            out += (amp * wgt) * (n - 0.5)
        norm += amp
        amp *= gain
        freq *= 2.0
    return out * np.float32(2.0 / norm * 1.8)


def _box(x, lo, hi, fp):
    """Anti-aliased indicator of lo ≤ x ≤ hi (edges smoothed over the footprint)."""
    inv = np.float32(1.0) / np.maximum(fp, np.float32(1e-3))
    a = (x - lo) * inv
    a += np.float32(0.5)
    np.clip(a, 0, 1, out=a)
    b = (hi - x) * inv
    b += np.float32(0.5)
    np.clip(b, 0, 1, out=b)
    a *= b
    return a.astype(np.float32, copy=False)


def _dots(x, y, freq, density, fp, salt):
    """Sparse disks on a lattice of 1/freq metres: one per cell with probability
    ``density``, random centre and radius; returns (coverage in [0, 1], shade in [0, 1))."""
    gx, gy = x * freq, y * freq
    fx, fy = np.floor(gx), np.floor(gy)
    ix, iy = fx.astype(np.int64), fy.astype(np.int64)
    r1, r2 = _rand(ix, iy, salt), _rand(ix, iy, salt + 1)
    r3, r4 = _rand(ix, iy, salt + 2), _rand(ix, iy, salt + 3)
    rad = 0.15 + 0.2 * r3  # in cells
    cx, cy = 0.35 + 0.3 * r1, 0.35 + 0.3 * r2
    dist = np.hypot(gx - fx - cx, gy - fy - cy)
    cover = _box(dist, -1.0, rad, fp * freq) * (r4 < density) * _fade(freq, fp)
    return cover, r1


def _mix(base, colour, alpha):
    """base (n, 3) blended towards colour ((n, 3) or (3,)) by alpha (n,)."""
    a = alpha[:, None]
    return base * (1 - a) + np.asarray(colour, np.float32) * a


def _palette(r, kind="facade"):
    """Colours (n, 3) from uniform [0, 1) triples r (n, 3)."""
    if kind == "facade":  # muted plaster and brick colours
        base = np.array([[200, 170, 140], [160, 90, 70], [215, 205, 180], [150, 160, 170],
                         [190, 140, 90], [120, 130, 110], [225, 190, 160], [100, 90, 95]],
                        np.float32)
    else:  # saturated poster colours
        base = np.array([[220, 40, 40], [40, 90, 210], [240, 200, 30], [30, 160, 80],
                         [240, 120, 20], [150, 40, 160], [240, 240, 235], [20, 20, 25],
                         [40, 190, 200], [230, 90, 150]], np.float32)
    i = np.minimum((r[:, 0] * len(base)).astype(np.int64), len(base) - 1)
    return base[i] * (0.8 + 0.4 * r[:, 1:2])


# --------------------------------------------------------------------------- shading


def _shade(scene, trace):
    kind, fp = trace["kind"], trace["fp"].astype(np.float32)
    hit = trace["hit"].astype(np.float32)
    rgb = np.empty((len(kind), 3), np.float32)
    seed = scene.seed * 7919
    for k, fn in ((SKY, _sky), (GROUND, _ground), (WALL, _facade), (POLE, _pole),
                  (HEAD, _head)):
        m = np.nonzero(kind == k)[0]
        if len(m):
            rgb[m] = fn(scene, trace, m, hit[m], fp[m], seed)
    return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)


def _sky(scene, trace, m, hit, fp, seed):
    d = trace["dir"][m]
    up = np.clip(d[:, 2], 0, 1).astype(np.float32)
    horizon = np.array([205, 218, 232], np.float32)
    zenith = np.array([80, 130, 205], np.float32)
    t = np.sqrt(up)[:, None]
    rgb = horizon * (1 - t) + zenith * t
    # faint clouds on a plane above the camera (direction only, so the same in every view)
    k = 1.0 / (up + 0.15)
    cx, cy = d[:, 0] * k, d[:, 1] * k
    c = _vnoise(1.5 * cx, 1.5 * cy, seed + 901) * 0.65 + _vnoise(4 * cx, 4 * cy, seed + 902) * 0.35
    cloud = np.clip((c - 0.45) * 2.0, 0, 1) * 0.35 * np.clip(up * 6, 0, 1)
    return _mix(rgb, [240, 240, 245], cloud)


def _street_coords(centre, x, y):
    """Arc length s along the centre line and signed offset d (left positive)."""
    seg = np.diff(centre, axis=0)
    lengths = np.hypot(*seg.T)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    best = np.full(len(x), np.inf)
    s_out = np.zeros(len(x))
    d_out = np.zeros(len(x))
    for k in range(len(seg)):
        e = seg[k] / lengths[k]
        px, py = x - centre[k, 0], y - centre[k, 1]
        along = px * e[0] + py * e[1]
        lat = -px * e[1] + py * e[0]
        clamped = np.clip(along, 0, lengths[k])
        dist2 = (along - clamped) ** 2 + lat ** 2
        better = dist2 < best
        best[better] = dist2[better]
        s_out[better] = cum[k] + along[better]
        d_out[better] = lat[better]
    return s_out, d_out


def _ground(scene, trace, m, hit, fp, seed):
    x, y = hit[:, 0], hit[:, 1]
    s, d = (c.astype(np.float32) for c in _street_coords(scene.centreline, x, y))
    ad = np.abs(d)
    hw = scene.half_width_m
    kerb_in, kerb_out = hw - 2.75, hw - 2.5  # kerb stone band; pavement beyond
    # asphalt: grey with strong multi-scale noise and darker patches
    nz = _fbm(x, y, fp, seed + 11, base_freq=0.3, octaves=8)
    patch = _vnoise(0.4 * x + 3.1, 0.4 * y - 7.7, seed + 12)
    grey = 95 + 45 * nz - 35 * np.clip((patch - 0.6) * 4, 0, 1)
    grain = _fbm(x, y, fp, seed + 15, base_freq=3.0, octaves=4, gain=0.8)
    grey = grey + 22 * grain
    for i, (freq, dens, amp) in enumerate(((8.0, 0.4, 50.0), (3.0, 0.15, 35.0))):
        cover, shade = _dots(x, y, freq, dens, fp, seed + 16 + 4 * i)
        grey = grey + cover * np.where(shade > 0.5, amp, -amp) * (0.5 + shade)
    rgb = np.repeat(grey[:, None], 3, axis=1) * np.array([1.0, 1.0, 1.04], np.float32)
    # lane markings: dashed centre line, solid edge lines, stop bars near the ends
    dash = _box(np.mod(s, 6.0), 0.0, 3.0, fp) * _box(d, -0.08, 0.08, fp)
    edge = _box(ad, kerb_in - 0.55, kerb_in - 0.4, fp)
    length = scene.length_m
    bars = (_box(s, 4.0, 4.4, fp) + _box(s, length - 4.4, length - 4.0, fp)) * _box(
        ad, 0, kerb_in - 0.6, fp)
    zebra = (_box(s, 6.0, 9.0, fp) + _box(s, length - 9.0, length - 6.0, fp)) * _box(
        np.mod(d, 1.0), 0.0, 0.5, fp) * _box(ad, 0, kerb_in - 0.6, fp)
    paint = np.clip(dash + edge + bars + zebra, 0, 1) * (0.85 + 0.15 * np.clip(nz, -1, 1))
    rgb = _mix(rgb, [235, 235, 225], paint)
    # manhole covers on a 10 m lattice (some cells)
    cx, cy = np.floor(s / 10.0), np.floor((d + 50) / 4.0)
    r3 = _rand(cx.astype(np.int64), cy.astype(np.int64), seed + 13)
    mh_s, mh_d = cx * 10 + 2 + 6 * r3, cy * 4 - 50 + 2
    rr = np.hypot(s - mh_s, d - mh_d)
    cover = _box(rr, -1, 0.35, fp) * (r3 < 0.5) * (ad < kerb_in - 0.6)
    ring = _box(rr, 0.22, 0.27, fp) * cover
    rgb = _mix(rgb, np.full(3, 60, np.float32), cover)
    rgb = _mix(rgb, np.full(3, 150, np.float32), ring)
    # kerb and pavement tiles (0.6 m, hashed shade per tile, dark grout)
    kerb = _box(ad, kerb_in, kerb_out, fp)
    pave = _box(ad, kerb_out, 1e9, fp)
    tu, tv = s / 0.6, (ad - kerb_out) / 0.6 + 1000 * (d < 0)
    ti, tj = np.floor(tu), np.floor(tv)
    tile = _rand(ti.astype(np.int64), tj.astype(np.int64), seed + 14)
    grout = 1 - _box(tu - ti, 0.04, 0.96, fp / 0.6) * _box(tv - tj, 0.04, 0.96, fp / 0.6)
    tcol = np.repeat((140 + 70 * tile + 30 * nz)[:, None], 3, axis=1) * np.array(
        [1.0, 0.96, 0.9], np.float32)
    tcol = _mix(tcol, np.full(3, 70, np.float32), grout)
    rgb = _mix(rgb, tcol, pave)
    rgb = _mix(rgb, np.full(3, 200, np.float32) + 25 * nz[:, None], kerb)
    return rgb


def _facade(scene, trace, m, hit, fp, seed):
    a, b, side, u0 = trace["walls"]
    kw = trace["index"][m]
    e = b[kw] - a[kw]
    length = np.hypot(e[:, 0], e[:, 1])
    u = u0[kw] + ((hit[:, 0] - a[kw, 0]) * e[:, 0] + (hit[:, 1] - a[kw, 1]) * e[:, 1]) / length
    u = u.astype(np.float32)
    z = hit[:, 2]
    sd = side[kw]
    salt = seed + 100
    fh = scene.facade_height_m

    # buildings of 9 m along the wall, each with its colour and window layout
    bw = 9.0
    bi = np.floor(u / bw).astype(np.int64)
    key = bi * 4 + sd
    h1 = _rand(key, np.zeros_like(key), salt + 1)
    h2 = _rand(key, np.ones_like(key), salt + 1)
    h3 = _rand(key, np.full_like(key, 2), salt + 1)
    base = _palette(np.stack([h1, h2, h3], axis=1))
    nz = _fbm(u + 1000.0 * sd, z, fp, salt + 2, base_freq=0.3, octaves=8)
    nz2 = _fbm(u + 100 * sd, z, fp, salt + 3, base_freq=1.0, octaves=4)
    rgb = base * (0.82 + 0.38 * nz[:, None] + 0.1 * nz2[:, None])
    # masonry on some buildings: courses of blocks (staggered), hashed shade, dark joints
    bh = np.where(h3 < 0.5, 0.3, 0.45)  # block height
    bl = 2.0 * bh  # block length
    row = np.floor(z / bh)
    col = np.floor(u / bl + 0.5 * np.mod(row, 2))
    shade = _rand(col.astype(np.int64), row.astype(np.int64) * 4 + sd, salt + 7)
    fu, fz = u / bl + 0.5 * np.mod(row, 2) - col, z / bh - row
    joint = 1 - _box(fu, 0.03, 0.97, fp / bl) * _box(fz, 0.05, 0.95, fp / bh)
    masonry = (h2 < 0.6).astype(np.float32) * _fade(1.0 / bh, fp)
    rgb = rgb * (1 + masonry * 0.35 * (shade - 0.5))[:, None]
    rgb = _mix(rgb, rgb * 0.55, joint * masonry)

    # weathering stains and spots
    cover, shade = _dots(u + 1000.0 * sd, z, 2.0, 0.15, fp, salt + 8)
    rgb = rgb * (1 + cover * np.where(shade > 0.5, 0.2, -0.35))[:, None]
    cover, shade = _dots(u + 1000.0 * sd, z, 5.0, 0.2, fp, salt + 9)
    rgb = rgb * (1 + cover * np.where(shade > 0.5, 0.2, -0.3))[:, None]

    lu = u - bi * bw
    # storeys above a 3.5 m ground floor, 2.9 m each, under a cornice
    storey = 2.9
    gf = 3.5
    ncol = 3 + (h2 * 3).astype(np.int64)  # 3..5 window columns per building
    cw = (bw - 1.0) / ncol
    cu = lu - 0.5
    j = np.floor(cu / cw)
    xu = cu - j * cw - cw / 2  # horizontal coordinate from the window's centre
    k = np.floor((z - gf) / storey)
    xz = (z - gf) - k * storey  # height within the storey
    upper = (j >= 0) & (j < ncol) & (k >= 0) & (z < fh - 1.0)
    half = cw * (0.22 + 0.12 * h3)
    win_lo, win_hi = 0.8, 2.3
    frame_w = 0.12
    frame = _box(xu, -half - frame_w, half + frame_w, fp) * _box(
        xz, win_lo - frame_w, win_hi + frame_w, fp) * upper
    glass = _box(xu, -half, half, fp) * _box(xz, win_lo, win_hi, fp) * upper
    sill = _box(xu, -half - 0.2, half + 0.2, fp) * _box(xz, win_lo - 0.25, win_lo - frame_w,
                                                          fp) * upper
    frame_col = np.where((h1 > 0.5)[:, None], np.array([235, 235, 230], np.float32),
                         np.array([90, 60, 40], np.float32))
    rgb = _mix(rgb, np.full(3, 225, np.float32) + 20 * nz[:, None], sill)
    rgb = _mix(rgb, frame_col, frame)
    # glass: per-window shade and tint, reflections, a blind pulled down to a random level,
    # a mullion cross
    wk = (bi * 8 + j.astype(np.int64)) * 64 + k.astype(np.int64) * 4 + sd
    w1 = _rand(wk, np.full_like(wk, 5), salt + 4)
    w2 = _rand(wk, np.full_like(wk, 6), salt + 4)
    w3 = _rand(wk, np.full_like(wk, 7), salt + 4)
    gcol = np.stack([30 + 50 * w1, 40 + 50 * w2, 55 + 60 * w3], axis=1)
    gcol = gcol * (1.0 + 0.5 * nz2[:, None])
    blind = _box(xz, win_hi - (win_hi - win_lo) * w2 * 0.9, win_hi, fp) * (w1 > 0.35)
    blind_col = np.stack([170 + 70 * w3, 160 + 60 * w1, 130 + 80 * w2], axis=1)
    gcol = _mix(gcol, blind_col, blind)
    mull = np.clip(_box(xu, -0.04, 0.04, fp) + _box(xz, 1.55, 1.63, fp) * (w3 > 0.4), 0, 1)
    gcol = _mix(gcol, frame_col, mull)
    rgb = _mix(rgb, gcol, glass)

    # ground floor: shop windows, doors and posters in 1.5 m cells
    low = z < gf
    pc = np.floor(u / 1.5).astype(np.int64)
    pkey = pc * 4 + sd
    p1 = _rand(pkey, np.full_like(pkey, 1), salt + 5)
    p2 = _rand(pkey, np.full_like(pkey, 2), salt + 5)
    p3 = _rand(pkey, np.full_like(pkey, 3), salt + 5)
    p4 = _rand(pkey, np.full_like(pkey, 4), salt + 5)
    pu = u - pc * 1.5
    # shop window (dark glass with lit display) where p1 < 0.35
    shop = _box(pu, 0.1, 1.4, fp) * _box(z, 0.5, 2.9, fp) * (p1 < 0.35) * low
    shop_col = np.stack([40 + 80 * p2, 40 + 60 * p3, 45 + 70 * p4], axis=1) * (
        1.0 + 0.6 * nz2[:, None])
    rgb = _mix(rgb, shop_col, shop)
    # poster (coloured rectangle with a second colour band and "text" marks) otherwise
    px0, px1 = 0.15 + 0.3 * p2, 0.75 + 0.6 * p3
    pz0, pz1 = 0.7 + 0.5 * p4, 1.6 + 0.9 * p2
    poster = _box(pu, px0, px1, fp) * _box(z, pz0, pz1, fp) * (p1 >= 0.5) * low
    pcol = _palette(np.stack([p2, p3, p4], axis=1), "poster")
    pcol2 = _palette(np.stack([p4, p2, p3], axis=1), "poster")
    band = _box(z, pz0 + (pz1 - pz0) * 0.55, pz0 + (pz1 - pz0) * 0.8, fp)
    pcol = _mix(pcol, pcol2, band)
    tx, tz = np.floor(u * 9), np.floor(z * 7)
    text = (_rand(tx.astype(np.int64), tz.astype(np.int64), salt + 6) > 0.55) * _box(
        z, pz0 + 0.1, pz0 + (pz1 - pz0) * 0.45, fp) * _box(pu, px0 + 0.08, px1 - 0.08, fp)
    text = text * (_fade(9.0, fp) > 0.5)
    pcol = _mix(pcol, pcol2 * 0.3, text)
    rgb = _mix(rgb, pcol, poster)
    # door where 0.35 ≤ p1 < 0.5
    door = _box(pu, 0.35, 1.15, fp) * _box(z, -1, 2.3, fp) * (p1 >= 0.35) * (p1 < 0.5) * low
    rgb = _mix(rgb, np.stack([80 + 60 * p2, 50 + 40 * p3, 30 + 30 * p4], axis=1), door)
    # string course above the ground floor, cornice, drainpipe between buildings
    course = _box(z, gf - 0.25, gf - 0.05, fp)
    cornice = _box(z, fh - 0.8, fh - 0.45, fp) + 0.6 * _box(z, fh - 0.3, fh, fp)
    rgb = _mix(rgb, np.full(3, 230, np.float32) + 15 * nz[:, None], np.clip(course + cornice,
                                                                              0, 1))
    pipe = _box(lu, 0.05, 0.17, fp) * (sd < 2)
    rgb = _mix(rgb, np.array([70, 75, 80], np.float32), pipe)
    return rgb


def _pole_side(scene, trace, m, hit):
    cen = scene.objects[trace["index"][m]]
    return np.arctan2(hit[:, 1] - cen[:, 1], hit[:, 0] - cen[:, 0]), cen


def _pole(scene, trace, m, hit, fp, seed):
    ang, _ = _pole_side(scene, trace, m, hit)
    z = hit[:, 2]
    arc = ang * scene.pole_radius_m
    nz = _fbm(arc * 3 + trace["index"][m] * 10.0, z, fp, seed + 200, base_freq=1.0, octaves=5)
    grey = 45 + 18 * nz
    rgb = np.repeat(grey[:, None], 3, axis=1) * np.array([1.0, 1.02, 1.08], np.float32)
    band = _box(z, 2.0, 2.35, fp) + 0.8 * _box(z, 0.0, 0.3, fp)
    rgb = _mix(rgb, np.full(3, 225, np.float32), np.clip(band, 0, 1))
    # a small sticker facing a hashed direction on some poles
    j = trace["index"][m].astype(np.int64)
    r1 = _rand(j, np.zeros_like(j), seed + 201)
    face = np.cos(ang - r1 * 2 * np.pi) > 0.5
    sticker = _box(z, 1.2, 1.6, fp) * face * (r1 > 0.3)
    col = _palette(np.stack([r1, 1 - r1, r1 * 0.5], axis=1), "poster")
    return _mix(rgb, col, sticker)


def _head(scene, trace, m, hit, fp, seed):
    cen = scene.objects[trace["index"][m]]
    qx, qy = hit[:, 0] - cen[:, 0], hit[:, 1] - cen[:, 1]
    z = hit[:, 2] - scene.pole_height_m
    on_x = np.abs(np.abs(qx) - HEAD_HALF_M) < np.abs(np.abs(qy) - HEAD_HALF_M)
    across = np.where(on_x, qy, qx)
    side_face = (z > 1e-6) & (z < HEAD_HEIGHT_M - 1e-6)
    rgb = np.repeat((30 + 8 * _fbm(across * 4, z, fp, seed + 300, 1.0, 4))[:, None], 3, axis=1)
    lamps = np.array([[230, 40, 30], [240, 170, 20], [30, 210, 90]], np.float32)
    for i, zc in enumerate((0.75, 0.45, 0.15)):
        r = np.hypot(across, z - zc)
        lit = _box(r, -1.0, 0.1, fp) * side_face
        rgb = _mix(rgb, lamps[i] * (1.0 if i != 1 else 0.5), lit)
        visor = _box(r, 0.1, 0.13, fp) * side_face * (z > zc)
        rgb = _mix(rgb, np.full(3, 15, np.float32), visor)
    edge = 1 - _box(across, -HEAD_HALF_M + 0.02, HEAD_HALF_M - 0.02, fp) * _box(
        z, 0.02, HEAD_HEIGHT_M - 0.02, fp)
    return _mix(rgb, np.full(3, 200, np.float32), edge * side_face * 0.6)
