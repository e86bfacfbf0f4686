"""Work split into tiles that can run independently, on one machine or a Dask cluster (issue 16).

Two kinds of tile:
- **along the trajectories** (camera correction): the cameras are linked to their near
  neighbours, tile seeds are picked by farthest-point sampling in the distance *along* those
  links (a street network, not the crow's flight), each camera's home tile is its nearest seed
  and a tile also takes the cameras within `overlap` metres of its home region, so neighbouring
  SfM jobs share cameras and their disagreement can be measured;
- **of space** (triangulation): square cells; a cell's job sees every ray whose camera lies
  within `margin` (the rays' reach) of the cell and keeps only the assets standing in the cell,
  so each asset has exactly one owner.
All lengths are metres in a local metric frame (core.geodesy.LocalFrame); no degrees here.
"""
from dataclasses import dataclass, fields, replace
from typing import List

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

#: Neighbours each camera is linked to when distances along the trajectories are measured.
_LINK_NEIGHBOURS = 6


@dataclass
class TrajectoryTiles:
    members: List[np.ndarray]  # camera indices of each tile, its overlap included, ascending
    home: np.ndarray           # per camera: the tile where it lies most central (its nearest seed)
    seeds: np.ndarray          # per tile: the camera it grew from

    def __len__(self):
        return len(self.members)


def _trajectory_graph(x, y, max_gap):
    """Cameras linked to their nearest neighbours within max_gap, weighted by distance."""
    pts = np.column_stack([x, y])
    n = len(pts)
    k = min(_LINK_NEIGHBOURS + 1, n)
    dist, idx = cKDTree(pts).query(pts, k=k, distance_upper_bound=max_gap)
    rows = np.repeat(np.arange(n), k)
    cols, w = idx.ravel(), dist.ravel()
    ok = (cols < n) & (cols != rows)
    # a zero weight means "no edge" to csgraph: coincident cameras get a tiny positive length
    w = np.maximum(w[ok], 1e-6)
    graph = coo_matrix((w, (rows[ok], cols[ok])), shape=(n, n)).tocsr()
    return graph.maximum(graph.T)


def trajectory_tiles(x, y, length, overlap, max_gap=None):
    """Tiles of about `length` metres along the trajectories, sharing `overlap` metres.

    `length` <= 0 gives one tile of every camera (one job). `max_gap`: the longest link between
    consecutive cameras (default length / 2); cameras farther from all others start tiles of
    their own."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n == 0:
        raise ValueError("No cameras to split into tiles.")
    if length <= 0 or n == 1:
        return TrajectoryTiles([np.arange(n)], np.zeros(n, np.int64), np.array([0]))
    if overlap < 0:
        raise ValueError(f"The tile overlap must not be negative (got {overlap} m).")
    graph = _trajectory_graph(x, y, max_gap if max_gap is not None else length / 2.0)
    radius = length / 2.0
    # first seed: the camera farthest along the links from camera 0, an end of its trajectory
    d0 = dijkstra(graph, indices=0)
    first = int(np.argmax(np.where(np.isfinite(d0), d0, -1.0)))
    seeds = [first]
    nearest = dijkstra(graph, indices=first)
    while True:
        far = int(np.argmax(nearest))  # inf (another component) first, then the farthest camera
        if nearest[far] <= radius:
            break
        seeds.append(far)
        nearest = np.minimum(nearest, dijkstra(graph, indices=far))
    dist = np.atleast_2d(dijkstra(graph, indices=seeds))  # seeds × cameras
    home = np.argmin(dist, axis=0)
    d_home = dist[home, np.arange(n)]
    # strictly closer than home + overlap, so that overlap 0 is a partition (ties stay home)
    members = [np.flatnonzero((home == t) | (dist[t] < d_home + overlap)) for t in range(len(seeds))]
    return TrajectoryTiles(members, home.astype(np.int64), np.asarray(seeds, np.int64))


@dataclass
class SpaceCell:
    key: tuple        # (column, row) of the cell in the grid of `size` metres
    x0: float
    y0: float
    x1: float
    y1: float
    members: np.ndarray  # indices of the points within `margin` of the cell

    def near(self, px, py, grow):
        """The points within `grow` of the cell (per axis), its own included."""
        px, py = np.asarray(px, float), np.asarray(py, float)
        return (px >= self.x0 - grow) & (px < self.x1 + grow) & (py >= self.y0 - grow) & (py < self.y1 + grow)

    def owns(self, px, py):
        """Half-open bounds: a point on a shared edge belongs to exactly one cell."""
        px, py = np.asarray(px, float), np.asarray(py, float)
        return (px >= self.x0) & (px < self.x1) & (py >= self.y0) & (py < self.y1)


def space_cells(x, y, size, margin):
    """Square cells of `size` metres (a grid from the frame's origin) holding at least one point,
    each with the points within `margin` of it. `size` <= 0: one cell of everything."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) == 0:
        return []
    if size <= 0:
        return [SpaceCell((0, 0), -np.inf, -np.inf, np.inf, np.inf, np.arange(len(x)))]
    if margin < 0:
        raise ValueError(f"The cell margin must not be negative (got {margin} m).")
    col, row = np.floor(x / size).astype(np.int64), np.floor(y / size).astype(np.int64)
    # a cell with no point of its own may still own assets seen from its neighbours' points
    reach = int(np.ceil(margin / size))
    keys = set()
    for dc in range(-reach, reach + 1):
        for dr in range(-reach, reach + 1):
            keys.update(zip((col + dc).tolist(), (row + dr).tolist()))
    tree = cKDTree(np.column_stack([x, y]))
    cells = []
    half = size / 2.0
    for c, r in sorted(keys):
        x0, y0 = c * size, r * size
        # points within the square grown by margin: a ball query over the circumscribed circle,
        # then the exact box test
        near = np.asarray(tree.query_ball_point([x0 + half, y0 + half], (half + margin) * np.sqrt(2)), np.int64)
        inside = near[(x[near] >= x0 - margin) & (x[near] <= x0 + size + margin)
                      & (y[near] >= y0 - margin) & (y[near] <= y0 + size + margin)]
        if len(inside):
            cells.append(SpaceCell((c, r), x0, y0, x0 + size, y0 + size, np.sort(inside)))
    return cells


def take_items(value, keep, n, skip=()):
    """A copy of a dataclass with every array field of length n (one entry per item) restricted
    to `keep`; fields in `skip`, None and the rest as they are."""
    changes = {}
    for f in fields(value):
        v = getattr(value, f.name)
        if f.name not in skip and isinstance(v, np.ndarray) and v.ndim and v.shape[0] == n:
            changes[f.name] = v[keep]
    return replace(value, **changes)
