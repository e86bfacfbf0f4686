"""The OpenStreetMap context prior (method step 5): objects stand beside roads, not on a road's
centre line nor on a building's wall.

Each map node μ (roads and building outlines densified to a node every few metres) carries a
Normal kernel of its own σ. The weight of a place x is

    W(x) = 1 − min(1, Σ_{μ within cutoff·σ of x} exp(−|x − μ|² / (2σ²)))

so W is 0 on a road or wall and 1 far from them, and a cluster of sites is placed at the
W-weighted mean of its sites. Nodes farther than `cutoff` σ are ignored (exp(−8) ≈ 3e-4 at 4σ),
which lets a k-d tree per σ find the few nodes that matter instead of summing over all.
"""
import re
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .clustering import single_linkage
from .progress import report

#: Default kernel cut-off, in σ.
DEFAULT_CUTOFF = 4.0
#: Grid cells splatted per vectorised batch of the heat map.
_SPLAT_BATCH = 1 << 22  # pragma: no mutate (it bounds memory only: any batch gives the same grid)


@dataclass
class MapPrior:
    """Map nodes in a metric frame, each with the σ (metres) of its kernel."""

    x: np.ndarray
    y: np.ndarray
    sigma: np.ndarray

    def __post_init__(self):
        self.x = np.asarray(self.x, float)
        self.y = np.asarray(self.y, float)
        self.sigma = np.broadcast_to(np.asarray(self.sigma, float), self.x.shape).copy()
        if np.any(~(self.sigma > 0)):
            raise ValueError("every map node needs a positive sigma")
        self._trees = {}

    def __len__(self):
        return len(self.x)

    def groups(self):
        """(σ, k-d tree of the nodes with that σ) for each distinct σ, built once."""
        if not self._trees:
            for s in np.unique(self.sigma):
                sel = self.sigma == s
                self._trees[float(s)] = cKDTree(np.column_stack([self.x[sel], self.y[sel]]))
        return self._trees.items()


def _node_pairs(points, tree, radius):
    """(point i, node j, distance v) within radius, sorted by (i, j): each point's sum then runs
    over its nodes in their order whatever the trees, so a subset of the map (a cell of a tiled
    run) gives a point the same sum to the last bit."""
    pairs = points.sparse_distance_matrix(tree, radius, output_type="ndarray")
    return pairs[np.lexsort((pairs["j"], pairs["i"]))] if len(pairs) else pairs


def kernel_sum(prior: MapPrior, x, y, cutoff=DEFAULT_CUTOFF):
    """Σ exp(−d²/2σ²) over the map nodes within cutoff·σ of each point."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    total = np.zeros(x.shape)
    if len(prior) == 0 or x.size == 0:
        return total
    points = cKDTree(np.column_stack([x.ravel(), y.ravel()]))
    flat = total.ravel()
    for sigma, tree in prior.groups():
        pairs = _node_pairs(points, tree, cutoff * sigma)
        if len(pairs):
            w = np.exp(-(pairs["v"] ** 2) / (2 * sigma * sigma))
            flat += np.bincount(pairs["i"], weights=w, minlength=flat.size)
    return flat.reshape(x.shape)


def kernel_sum_and_gradient(prior: MapPrior, x, y, cutoff=DEFAULT_CUTOFF):
    """K = Σ exp(−d²/2σ²) over the map nodes within cutoff·σ of each point, and its gradient
    (∂K/∂x, ∂K/∂y) = Σ −(x − μ)/σ² · exp(−d²/2σ²): the density of roads and walls, cheap in
    value and slope, for a prior inside a least-squares objective."""
    x = np.atleast_1d(np.asarray(x, float))
    y = np.atleast_1d(np.asarray(y, float))
    k, kx, ky = np.zeros(len(x)), np.zeros(len(x)), np.zeros(len(x))
    if len(prior) == 0 or len(x) == 0:
        return k, kx, ky
    points = cKDTree(np.column_stack([x, y]))
    for sigma, tree in prior.groups():
        pairs = _node_pairs(points, tree, cutoff * sigma)
        if len(pairs):
            i, j = pairs["i"], pairs["j"]
            w = np.exp(-(pairs["v"] ** 2) / (2 * sigma * sigma))
            nodes = tree.data
            k += np.bincount(i, weights=w, minlength=len(x))
            kx -= np.bincount(i, weights=w * (x[i] - nodes[j, 0]) / sigma ** 2, minlength=len(x))
            ky -= np.bincount(i, weights=w * (y[i] - nodes[j, 1]) / sigma ** 2, minlength=len(x))
    return k, kx, ky


def weight(prior: MapPrior, x, y, cutoff=DEFAULT_CUTOFF):
    """W(x) in [0, 1]: 0 on a road or wall, 1 away from every map node."""
    return 1.0 - np.minimum(1.0, kernel_sum(prior, x, y, cutoff))


@dataclass
class Refinement:
    """Objects placed at the W-weighted mean of their sites."""

    x: np.ndarray
    y: np.ndarray
    unweighted_x: np.ndarray
    unweighted_y: np.ndarray
    weight_sum: np.ndarray
    zero_weight: np.ndarray  # every site had W = 0: the object keeps the unweighted mean
    shift_m: np.ndarray
    site_weight: np.ndarray


def refine_objects(prior: MapPrior, site_x, site_y, site_object, n_objects, cutoff=DEFAULT_CUTOFF):
    """Weighted positions of objects from their sites (site_object −1: not part of an object).

    An object whose sites all have weight 0 is neither lost nor moved: it keeps the plain
    mean of its sites and is flagged.
    """
    site_x = np.asarray(site_x, float)
    site_y = np.asarray(site_y, float)
    site_object = np.asarray(site_object, np.int64)
    if np.any(site_object >= n_objects):
        raise ValueError("a site names an object beyond n_objects")
    keep = site_object >= 0
    obj = site_object[keep]
    sx, sy = site_x[keep], site_y[keep]
    w = weight(prior, sx, sy, cutoff)
    count = np.bincount(obj, minlength=n_objects).astype(float)
    if np.any(count == 0):
        raise ValueError("every object needs at least one site")
    ux = np.bincount(obj, weights=sx, minlength=n_objects) / count
    uy = np.bincount(obj, weights=sy, minlength=n_objects) / count
    wsum = np.bincount(obj, weights=w, minlength=n_objects)
    zero = wsum <= 0
    safe = np.where(zero, 1.0, wsum)
    rx = np.where(zero, ux, np.bincount(obj, weights=w * sx, minlength=n_objects) / safe)
    ry = np.where(zero, uy, np.bincount(obj, weights=w * sy, minlength=n_objects) / safe)
    site_weight = np.full(len(site_x), np.nan)
    site_weight[keep] = w
    return Refinement(x=rx, y=ry, unweighted_x=ux, unweighted_y=uy, weight_sum=wsum,
                      zero_weight=zero, shift_m=np.hypot(rx - ux, ry - uy), site_weight=site_weight)


@dataclass(frozen=True)
class Grid:
    """A north-up raster: (x0, y1) is the top-left corner, `cell` metres square cells."""

    x0: float
    y1: float
    cell: float
    width: int
    height: int

    @classmethod
    def covering(cls, xmin, ymin, xmax, ymax, cell):
        if not cell > 0:
            raise ValueError("the cell size must be positive")
        if not (xmax > xmin and ymax > ymin):
            raise ValueError("the heat-map extent is empty")
        width = int(np.ceil((xmax - xmin) / cell))
        height = int(np.ceil((ymax - ymin) / cell))
        return cls(float(xmin), float(ymin + height * cell), float(cell), width, height)

    @property
    def geotransform(self):
        return (self.x0, self.cell, 0.0, self.y1, 0.0, -self.cell)


def heat_grid(prior: MapPrior, grid: Grid, cutoff=DEFAULT_CUTOFF, progress=None):
    """W on every cell centre of `grid` (float32, row 0 at the top).

    Each node splats its kernel onto the cells within cutoff·σ (a disc), in vectorised
    batches: the work is the number of nodes × kernel cells, not the number of cells × nodes.
    """
    total = np.zeros(grid.width * grid.height, np.float64)
    n_done, n_all = 0, max(len(prior), 1)
    for sigma in np.unique(prior.sigma) if len(prior) else []:
        sel = prior.sigma == sigma
        px, py = prior.x[sel], prior.y[sel]
        r = int(np.ceil(cutoff * sigma / grid.cell))
        off = np.arange(-r, r + 1)
        # the cell that holds each node, then offsets to every cell of its window
        col0 = np.floor((px - grid.x0) / grid.cell).astype(np.int64)
        row0 = np.floor((grid.y1 - py) / grid.cell).astype(np.int64)
        dc, dr = np.meshgrid(off, off)
        dc, dr = dc.ravel(), dr.ravel()
        per_batch = max(1, _SPLAT_BATCH // dc.size)
        for start in range(0, len(px), per_batch):
            stop = min(start + per_batch, len(px))
            cols = col0[start:stop, None] + dc[None, :]
            rows = row0[start:stop, None] + dr[None, :]
            cx = grid.x0 + (cols + 0.5) * grid.cell
            cy = grid.y1 - (rows + 0.5) * grid.cell
            d2 = (cx - px[start:stop, None]) ** 2 + (cy - py[start:stop, None]) ** 2
            inside = ((d2 <= (cutoff * sigma) ** 2) & (cols >= 0) & (cols < grid.width)
                      & (rows >= 0) & (rows < grid.height))
            flat = rows[inside] * grid.width + cols[inside]
            total += np.bincount(flat, weights=np.exp(-d2[inside] / (2 * sigma * sigma)),
                                 minlength=total.size)
            n_done += stop - start
            report(progress, n_done / n_all)
    w = 1.0 - np.minimum(1.0, total)
    return w.astype(np.float32).reshape(grid.height, grid.width)


def dedupe_nodes(x, y, tolerance=0.01):
    """Indices (ascending) of the nodes left when nodes within `tolerance` m of each other
    (a polygon's closing vertex, two ways meeting at a junction) are kept once: the first of
    each group linked by such distances."""
    group = single_linkage(np.asarray(x, float), np.asarray(y, float), tolerance)
    _, first = np.unique(group, return_index=True)
    return np.sort(first)


def class_priors(prior, table, classes):
    """{class: (lon, lat, sigma) of the prior nodes acting on it} from a CLASS_PRIOR table,
    a flat [class, kinds, class, kinds, …] list as Processing gives a matrix (kinds: node
    kinds separated by spaces or '+', e.g. 'road building'); classes not named get every node.
    classes None: one unnamed class ''. None for every class without a prior."""
    classes = [""] if classes is None else list(classes)
    table = list(table or [])
    if all(str(v or "").strip() == "" for v in table):  # an optional matrix left out comes as ['']
        table = []
    if len(table) % 2:
        raise ValueError("CLASS_PRIOR needs pairs of class and node kinds (e.g. pole, building).")
    kinds = {}
    for cls, names in zip(table[0::2], table[1::2]):
        cls, names = str(cls).strip(), [k for k in re.split(r"[\s+|]+", str(names or "")) if k]
        if not cls or not names:
            raise ValueError(f"CLASS_PRIOR row '{cls}', '{' '.join(names)}': give a class and at "
                                         "least one node kind (road, building).")
        kinds[cls] = set(names)
    if prior is None:
        return {c: None for c in classes}
    lon, lat, sigma, kind = prior
    known = {k for k in kind.tolist() if k is not None}
    unknown = sorted(set().union(*kinds.values()) - known) if kinds else []
    if unknown:
        raise ValueError(
            f"CLASS_PRIOR names node kind(s) {', '.join(unknown)} that the prior layer does not have "
            f"(it has: {', '.join(sorted(known)) or 'no kind field'}).")
    out = {}
    for c in classes:
        if c in kinds:
            use = np.isin(kind, list(kinds[c]))
            out[c] = (lon[use], lat[use], sigma[use]) if use.any() else None
        else:
            out[c] = (lon, lat, sigma)
    return out
