"""Path lengths on a grid with obstacles (the paper's Remark 3; docs/model.md, "Maps").

On a grid with blocked cells every cost the algorithms use, and every transit a robot drives,
is the length of a shortest free path instead of a straight line. The path graph has one node
per free cell, at its centroid, and is 8-connected: a cell links to its four side neighbours
(length ``c``) and to a diagonal neighbour (length ``c * sqrt(2)``) only when both cells beside
that diagonal are free too, so a path never cuts the corner of a blocked cell. A point that is
not a centroid joins the graph through the free cells whose squares hold it (:meth:`Grid.touching`):
the straight stretch from the point to such a cell's centroid stays inside that cell.

Shortest paths come from scipy's sparse-graph Dijkstra (``scipy.sparse.csgraph``, compiled, one
multi-source call for a batch of sources). Rows of distances are cached per source cell, for
the life of the process, per grid (:func:`paths_of`), so a robot that plans its tour again after
its cells change reuses the rows it already has. A grid without blocked cells never gets here:
its costs stay the Euclidean ones, on exactly the code path they took before maps existed.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from functools import lru_cache

import numpy as np

from mdcpp_sim.api.grid import Cell, Grid, Point

SQRT2 = math.sqrt(2.0)

CACHE_FLOATS = 32_000_000
"""The distance rows a :class:`PathMap` keeps at most (floats, 256 MB); the oldest go first."""


class PathMap:
    """Shortest free paths between the cells and points of one grid (see the module doc)."""

    def __init__(self, grid: Grid) -> None:
        # scipy only where a grid has obstacles: importing it costs a run 0.2 s of start-up
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        self._dijkstra = dijkstra
        self.grid = grid
        nx, ny = grid.nx, grid.ny
        self.n = nx * ny
        free = np.ones((ny, nx), dtype=bool)  # free[j, i]
        for i, j in grid.blocked:
            free[j, i] = False
        self.free = free
        self.free_flat = free.ravel()
        c = grid.cell
        rows, cols, w = [], [], []
        idx = np.arange(self.n).reshape(ny, nx)

        def link(a: np.ndarray, b: np.ndarray, ok: np.ndarray, length: float) -> None:
            rows.append(a[ok])
            cols.append(b[ok])
            w.append(np.full(int(ok.sum()), length))

        link(idx[:, :-1], idx[:, 1:], free[:, :-1] & free[:, 1:], c)  # right
        link(idx[:-1, :], idx[1:, :], free[:-1, :] & free[1:, :], c)  # up
        corner = free[:-1, :-1] & free[1:, 1:] & free[:-1, 1:] & free[1:, :-1]
        link(idx[:-1, :-1], idx[1:, 1:], corner, c * SQRT2)  # up-right, no blocked corner cut
        link(idx[:-1, 1:], idx[1:, :-1], corner, c * SQRT2)  # up-left
        r, k, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        # both directions stored, searched as a directed graph: scipy's undirected search
        # symmetrises the matrix on every call (three times slower for one source)
        self.graph = coo_matrix((np.concatenate([v, v]), (np.concatenate([r, k]),
                                                          np.concatenate([k, r]))),
                                shape=(self.n, self.n)).tocsr()
        self._rows: OrderedDict[int, np.ndarray] = OrderedDict()
        self._pred: OrderedDict[int, np.ndarray] = OrderedDict()
        self._points: OrderedDict[Point, np.ndarray] = OrderedDict()

    def index(self, cell: Cell) -> int:
        """A cell's row-major index (``j * nx + i``), the column of its distance in a row."""
        return cell[1] * self.grid.nx + cell[0]

    def indices(self, cells: list[Cell]) -> np.ndarray:
        a = np.asarray(cells, dtype=np.intp).reshape(-1, 2)
        return a[:, 1] * self.grid.nx + a[:, 0]

    # --- distances -----------------------------------------------------------------------

    def rows(self, sources: np.ndarray) -> np.ndarray:
        """``(len(sources), nx * ny)``: path length from each source cell (by index) to every
        cell (``inf`` to blocked and unreachable ones). Missing rows come from one Dijkstra."""
        src = self.warm(sources)
        out = np.empty((len(src), self.n))
        for k, s in enumerate(src):
            row = self._rows.get(s)
            if row is None:  # trimmed while this batch was filled: compute it again
                row = self._dijkstra(self.graph, directed=True, indices=s)
            else:
                self._rows.move_to_end(s)
            out[k] = row
        return out

    def warm(self, sources: np.ndarray) -> list[int]:
        """Compute (in one Dijkstra call) and cache the rows of the ``sources`` not cached yet;
        the sources as a list."""
        src = [int(s) for s in np.asarray(sources, dtype=np.intp).ravel()]
        missing = sorted({s for s in src if s not in self._rows})
        if missing:
            d = self._dijkstra(self.graph, directed=True, indices=missing)
            for s, row in zip(missing, np.atleast_2d(d), strict=True):
                row.setflags(write=False)
                self._rows[s] = row
            self._trim(self._rows)
        return src

    def row(self, cell: Cell) -> np.ndarray:
        """Path lengths from ``cell`` to every cell (read-only; ``inf`` where blocked)."""
        s = self.index(cell)
        if s not in self._rows:
            self.warm(np.array([s]))
        self._rows.move_to_end(s)
        return self._rows[s]

    def point_row(self, point: Point) -> np.ndarray:
        """Path lengths from ``point`` to every cell's centroid: the least, over the free cells
        whose squares hold it, of the straight stretch to that cell's centroid plus the path
        from there. ``inf`` everywhere if the point is not free."""
        key = (float(point[0]), float(point[1]))
        got = self._points.get(key)
        if got is not None:
            self._points.move_to_end(key)
            return got
        entries = self.grid.touching(key)
        if not entries:
            out = np.full(self.n, np.inf)
        else:
            rows = self.rows(self.indices(entries))
            off = np.array([math.dist(key, self.grid.centroid(a)) for a in entries])
            out = (rows + off[:, None]).min(axis=0) if len(entries) > 1 else rows[0] + off[0]
        out.setflags(write=False)
        self._points[key] = out
        if len(self._points) > max(64, min(4096, CACHE_FLOATS // (8 * self.n))):
            self._points.popitem(last=False)
        return out

    def dist(self, a: Point, b: Point) -> float:
        """The length of a shortest free path from point ``a`` to point ``b``."""
        return self._route(a, b)[0]

    def _trim(self, cache: OrderedDict[int, np.ndarray]) -> None:
        if len(cache) * self.n > CACHE_FLOATS:
            while len(cache) > 1 and len(cache) * self.n > CACHE_FLOATS:
                cache.popitem(last=False)

    # --- paths ---------------------------------------------------------------------------

    def _predecessors(self, source: int) -> np.ndarray:
        got = self._pred.get(source)
        if got is None:
            row, got = self._dijkstra(self.graph, directed=True, indices=source,
                                return_predecessors=True)
            self._pred[source] = got
            self._trim(self._pred)
            if source not in self._rows:  # the same search gave the row: keep it too
                row.setflags(write=False)
                self._rows[source] = row
                self._trim(self._rows)
        else:
            self._pred.move_to_end(source)
        return got

    def _route(self, a: Point, b: Point) -> tuple[float, Cell | None, Cell | None]:
        """The length of the shortest path from ``a`` to ``b``, and its entry and exit cells
        (None, None when ``a`` and ``b`` share a free cell: the straight segment is the path)."""
        ea, eb = self.grid.touching(a), self.grid.touching(b)
        if not ea or not eb:
            return math.inf, None, None
        if not set(ea).isdisjoint(eb):
            return math.dist(a, b), None, None
        if len(ea) == 1 and len(eb) == 1 and self._linked(ea[0], eb[0]):
            # neighbours joined by an edge: that edge is a shortest path (it is as long as the
            # straight line between the centroids), no search needed
            x, y = ea[0], eb[0]
            cx, cy = self.grid.centroid(x), self.grid.centroid(y)
            return math.dist(a, cx) + math.dist(cx, cy) + math.dist(cy, b), x, y
        best = (math.inf, ea[0], eb[0])
        for x in ea:
            self._predecessors(self.index(x))  # one search: the path's tree and its row
            row = self.row(x)
            off = math.dist(a, self.grid.centroid(x))
            for y in eb:
                d = off + float(row[self.index(y)]) + math.dist(self.grid.centroid(y), b)
                if d < best[0]:
                    best = (d, x, y)
        return best

    def _linked(self, x: Cell, y: Cell) -> bool:
        """Whether free cells ``x`` and ``y`` are joined by an edge of the graph."""
        di, dj = y[0] - x[0], y[1] - x[1]
        if max(abs(di), abs(dj)) != 1:
            return False
        if di == 0 or dj == 0:
            return True
        return bool(self.free[x[1], y[0]] and self.free[y[1], x[0]])

    def path(self, a: Point, b: Point) -> list[Point]:
        """The corners of a shortest free path from ``a`` to ``b``: ``a``, the centroids where
        the path turns, ``b`` (collinear stretches merged, so each pair of corners is one
        straight segment). ``[a, b]`` when they share a free cell."""
        length, x, y = self._route(a, b)
        if not math.isfinite(length):
            raise ValueError(f"no free path from {a} to {b}")
        pts: list[Point] = [(float(a[0]), float(a[1]))]
        if x is not None and y is not None and self._linked(x, y):
            pts += [self.grid.centroid(x), self.grid.centroid(y)]
        elif x is not None and y is not None:
            pred = self._predecessors(self.index(x))
            chain = [self.index(y)]
            while chain[-1] != self.index(x):
                chain.append(int(pred[chain[-1]]))
            for k in reversed(chain):
                pts.append(self.grid.centroid(self.grid.cell_of(k)))
        pts.append((float(b[0]), float(b[1])))
        return _merge(pts)

    def line_free(self, a: Point, b: Point) -> bool:
        """Whether the straight segment ``a``-``b`` crosses no blocked cell's interior (the
        cells it passes through, walked exactly from one cell boundary to the next)."""
        return not any(c in self.grid.blocked for c in segment_cells(self.grid, a, b))


def segment_cells(grid: Grid, a: Point, b: Point) -> list[Cell]:
    """The cells whose interiors the segment ``a``-``b`` passes through, in order (a segment
    along a cell edge or through a corner touches, but does not enter, the cells beside it)."""
    c = grid.cell
    ax, ay, bx, by = a[0] / c, a[1] / c, b[0] / c, b[1] / c
    dx, dy = bx - ax, by - ay
    # the parameters at which the segment crosses a vertical or horizontal grid line
    ts = {0.0, 1.0}
    for p0, d in ((ax, dx), (ay, dy)):
        if d != 0:
            lo, hi = sorted((p0, p0 + d))
            for k in range(math.ceil(lo), math.floor(hi) + 1):
                t = (k - p0) / d
                if 0 < t < 1:
                    ts.add(t)
    order = sorted(ts)
    out: list[Cell] = []
    for t0, t1 in zip(order, order[1:], strict=False):
        if t1 - t0 <= 1e-12:
            continue
        tm = (t0 + t1) / 2
        mx, my = ax + tm * dx, ay + tm * dy
        i, j = math.floor(mx), math.floor(my)
        # a stretch that runs along a grid line is inside no cell
        if dx == 0 and mx == i or dy == 0 and my == j:
            continue
        if 0 <= i < grid.nx and 0 <= j < grid.ny and (not out or out[-1] != (i, j)):
            out.append((i, j))
    return out


def _merge(pts: list[Point]) -> list[Point]:
    """Drop repeated points and the middle of three collinear ones (same direction)."""
    out: list[Point] = []
    for p in pts:
        if out and p == out[-1]:
            continue
        if len(out) >= 2:
            (x0, y0), (x1, y1) = out[-2], out[-1]
            cross = (x1 - x0) * (p[1] - y1) - (y1 - y0) * (p[0] - x1)
            dot = (x1 - x0) * (p[0] - x1) + (y1 - y0) * (p[1] - y1)
            if abs(cross) <= 1e-9 * max(1.0, abs(dot)) and dot > 0:
                out[-1] = p
                continue
        out.append(p)
    return out


def paths_of(grid: Grid) -> PathMap:
    """The grid's :class:`PathMap`, one per grid in a process (built once, rows cached).

    Looked up by the grid object first: the kernel and each agent hold equal grids, and telling
    two equal grids apart compares their sets of blocked cells, which costs more than a leg."""
    hit = _BY_ID.get(id(grid))
    if hit is not None and hit[0] is grid:
        return hit[1]
    pm = _paths_of(grid)
    if len(_BY_ID) >= 64:
        _BY_ID.clear()
    _BY_ID[id(grid)] = (grid, pm)  # holds the grid, so its id is not reused while here
    return pm


def clear_paths_cache() -> None:
    """Forget every :class:`PathMap` (benchmarks time a cold start with it)."""
    _BY_ID.clear()
    _paths_of.cache_clear()


_BY_ID: dict[int, tuple[Grid, PathMap]] = {}


@lru_cache(maxsize=8)
def _paths_of(grid: Grid) -> PathMap:
    if not grid.blocked:
        raise ValueError("a grid without blocked cells uses straight-line distances")
    return PathMap(grid)


def along(pts: list[Point], length: float) -> Point:
    """The point ``length`` metres along the corners ``pts`` (the last corner if it is
    shorter)."""
    for a, b in zip(pts, pts[1:], strict=False):
        d = math.dist(a, b)
        if d >= length > 0:
            s = length / d
            return (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
        length -= d
    return pts[-1]
