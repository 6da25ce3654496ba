"""Algorithm 3's path: the order in which a robot covers its cells (docs/algorithms.md).

A path is an open route: it starts at the robot's position, visits each cell's centroid once
and ends at the last cell (it never returns). Its length is the sum of the straight legs (on a
grid with blocked cells, of the shortest free paths between them: docs/model.md, "Maps"). The
paper's default is the nearest-neighbour heuristic; :func:`two_opt` is an optional improvement
that never lengthens the path it is given.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from agents.mdcpp.planning.cells import canonical
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.paths import paths_of

TIE_REL = 1e-9
"""Distances within ``TIE_REL * cell`` tie; a move must gain more than that to be taken."""


def nearest_neighbour_tour(grid: Grid, start: Point, cells: Iterable[Cell]) -> list[Cell]:
    """The paper's path: from ``start``, repeatedly go to the nearest cell not yet visited.

    "Nearest" compares the distance from the current point (``start``, then the centroid of the
    last cell chosen) to each centroid; distances within ``TIE_REL * cell`` tie and go to the
    lower-left cell (smallest x, then smallest y of the centroid, i.e. smallest ``i`` then
    ``j``). The result depends only on the set of cells, not on the order they were given in.

    Each step looks only at the cells left in the rings of cells around the current point's
    cell, ring by ring, until no further ring can hold a cell within ``TIE_REL * cell`` of the
    nearest one found (a cell ``r`` rings away is at least ``(r - 1/2) cell`` away, ``r cell``
    from the centroid of the last cell chosen), so a step costs about the area those rings cover
    instead of every cell left: the same choices as comparing all of them. The rings are looked
    at in plain Python (from a centroid most steps look at the 9 cells of rings 0-1: numpy's
    per-call cost would dominate); a step that finds nothing within :data:`_RINGS` rings (the
    sparse end of a large tour) searches a window of a boolean box of the cells left with numpy
    instead, doubling it until it holds one.
    """
    cs = canonical(cells)
    if not cs:
        return []
    if grid.blocked:
        return _nearest_neighbour_on_map(grid, start, cs)
    left = set(cs)
    i0, i1 = cs[0][0], cs[-1][0]
    j0 = min(j for _, j in cs)
    j1 = max(j for _, j in cs)
    c = grid.cell
    tie = TIE_REL * c
    px, py = float(start[0]), float(start[1])
    pi, pj = math.floor(px / c), math.floor(py / c)
    centred = False  # (px, py) is the centroid of cell (pi, pj): after the first step
    box: np.ndarray | None = None  # the cells left, for the numpy search (made when needed)
    hypot, floor = math.hypot, math.floor
    out: list[Cell] = []
    for _ in range(len(cs)):
        # the first ring that can hold a cell: the box's Chebyshev distance from (pi, pj)
        k = max(i0 - pi, pi - i1, j0 - pj, pj - j1, 0)
        best: list[tuple[float, int, int]] = []
        dmin = math.inf
        while True:
            if k > _RINGS and not best:
                break
            ia, ib = max(pi - k, i0), min(pi + k, i1)
            ja, jb = max(pj - k, j0), min(pj + k, j1)
            lo, hi = pj - k, pj + k  # the ring's two columns
            for i in range(ia, ib + 1):
                gx = (float(i) + 0.5) * c - px
                if i == pi - k or i == pi + k:  # a full row of the ring
                    for j in range(ja, jb + 1):
                        if (i, j) in left:
                            d = hypot(gx, (float(j) + 0.5) * c - py)
                            best.append((d, i, j))
                            if d < dmin:
                                dmin = d
                    continue
                if lo >= ja and (i, lo) in left:  # its two ends
                    d = hypot(gx, (float(lo) + 0.5) * c - py)
                    best.append((d, i, lo))
                    if d < dmin:
                        dmin = d
                if hi <= jb and (i, hi) in left:
                    d = hypot(gx, (float(hi) + 0.5) * c - py)
                    best.append((d, i, hi))
                    if d < dmin:
                        dmin = d
            if best:
                # done when no further ring can hold a cell within tie of dmin: from a
                # centroid, a cell m rings away is at least m cells away; from anywhere in
                # the cell, (m - 1/2) cells (with a margin for rounding either way)
                if centred:
                    if (k + 1) * c * _SLACK > dmin + tie:
                        break
                elif k >= floor((dmin + tie) / c + 0.5) + 1:
                    break
            k += 1
        if best:
            cut = dmin + tie
            cell = min((i, j) for d, i, j in best if d <= cut)  # lower-left first among ties
        else:
            if box is None:
                box = np.zeros((i1 - i0 + 1, j1 - j0 + 1), dtype=bool)
                a = np.asarray(sorted(left), dtype=np.intp)
                box[a[:, 0] - i0, a[:, 1] - j0] = True
            cell = _nearest_in_box(box, i0, j0, c, tie, px, py)
        left.discard(cell)
        if box is not None:
            box[cell[0] - i0, cell[1] - j0] = False
        out.append(cell)
        pi, pj = cell
        px, py = (pi + 0.5) * c, (pj + 0.5) * c
        centred = True
    return out


_SLACK = 1.0 - 1e-9
"""How far below ``m`` cells a centroid ``m`` rings away may be taken to be (rounding)."""

_RINGS = 6
"""How many rings around the current point a step of :func:`nearest_neighbour_tour` searches
in Python before it turns to numpy."""


def _nearest_in_box(box: np.ndarray, i0: int, j0: int, c: float, tie: float, px: float,
                    py: float) -> Cell:
    """The nearest cell left in ``box`` (cells ``(i0 + a, j0 + b)``) to ``(px, py)``, ties
    within ``tie`` to the lower-left: a square window around the point, doubled until it holds
    a cell, then grown to every ring that can hold a tie."""
    pi, pj = math.floor(px / c) - i0, math.floor(py / c) - j0
    r = 1
    while True:
        ii, jj = _window(box, pi, pj, r)
        if len(ii):
            break
        r *= 2
    d = _dists(ii, jj, i0, j0, c, px, py)
    reach = math.floor((float(d.min()) + tie) / c + 0.5) + 2  # rings that can hold a tie
    if reach > r:
        ii, jj = _window(box, pi, pj, reach)
        d = _dists(ii, jj, i0, j0, c, px, py)
    k = int(np.argmax(d <= d.min() + tie))  # nonzero order is canonical: lower-left first
    return (int(ii[k]) + i0, int(jj[k]) + j0)


def _nearest_neighbour_on_map(grid: Grid, start: Point, cs: list[Cell]) -> list[Cell]:
    """:func:`nearest_neighbour_tour` with path lengths: the same rule and tie-break, each step
    comparing one row of shortest-path lengths (from ``start``, then from the last cell)."""
    pm = paths_of(grid)
    idx = pm.indices(cs)
    if len(cs) * pm.n <= ROWS_AT_ONCE:
        pm.warm(idx)  # one Dijkstra call from every cell of the tour, cached for the steps
    tie = TIE_REL * grid.cell
    left = np.ones(len(cs), dtype=bool)
    row = pm.point_row((float(start[0]), float(start[1])))
    out: list[Cell] = []
    for _ in range(len(cs)):
        d = np.where(left, row[idx], np.inf)
        k = int(np.argmax(d <= d.min() + tie))  # canonical order: lower-left first
        left[k] = False
        out.append(cs[k])
        row = pm.row(cs[k])
    return out


ROWS_AT_ONCE = 4_000_000
"""A tour on a map computes all its rows in one Dijkstra call when they hold at most this many
floats (32 MB), else one row per step."""


def _window(left: np.ndarray, pi: int, pj: int, r: int) -> tuple[np.ndarray, np.ndarray]:
    """The cells left within ``r`` cells of ``(pi, pj)`` in ``i`` and in ``j`` (box indices),
    in canonical order."""
    ia, ja = max(pi - r, 0), max(pj - r, 0)
    ii, jj = np.nonzero(left[ia : max(pi + r + 1, 0), ja : max(pj + r + 1, 0)])
    return ii + ia, jj + ja


def _dists(ii: np.ndarray, jj: np.ndarray, i0: int, j0: int, c: float, px: float, py: float
           ) -> np.ndarray:
    """Distances from ``(px, py)`` to the centroids of box cells ``(ii, jj)``, computed as
    :meth:`Grid.centroids` and a full comparison would (``(i + 0.5) * c``, then ``np.hypot``)."""
    gx = ((ii + i0).astype(float) + 0.5) * c
    gy = ((jj + j0).astype(float) + 0.5) * c
    return np.hypot(gx - px, gy - py)


def two_opt(grid: Grid, start: Point, path: Sequence[Cell]) -> list[Cell]:
    """Improve an open path by 2-opt moves, the start fixed and the end free.

    A move reverses ``path[a..b]``; because the path is open, reversing a tail (``b`` = last)
    replaces one edge only. Handled by a virtual end node at distance 0 from every point.
    For each ``a`` in order the best ``b`` is taken if it shortens the path by more than
    ``TIE_REL * cell``; passes repeat until one makes no move. Each move strictly shortens the
    path, so it ends, and the result is never longer than ``path``.
    """
    cells = list(path)
    n = len(cells)
    if n < 2:
        return cells
    if len(set(cells)) != n:
        raise ValueError("a cell appears more than once in the path")
    d = np.zeros((n + 2, n + 2))  # node n + 1 is the virtual end, at distance 0 from all
    if grid.blocked:  # path lengths (docs/model.md, "Maps"), symmetric on the cells
        pm = paths_of(grid)
        idx = pm.indices(cells)
        d[0, 1 : n + 1] = d[1 : n + 1, 0] = pm.point_row((float(start[0]), float(start[1])))[idx]
        d[1 : n + 1, 1 : n + 1] = pm.rows(idx)[:, idx]
    else:
        pts = np.vstack([np.asarray(start, dtype=float)[None, :], grid.centroids(cells)])
        d[: n + 1, : n + 1] = np.hypot(
            pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1]
        )
    route = np.arange(n + 2)  # route[0] = start, route[n + 1] = virtual end; both fixed
    tie = TIE_REL * grid.cell
    improved = True
    while improved:
        improved = False
        for a in range(1, n):
            bs = np.arange(a + 1, n + 1)
            ra0, ra = route[a - 1], route[a]
            rb, rb1 = route[bs], route[bs + 1]
            delta = d[ra0, rb] + d[ra, rb1] - d[ra0, ra] - d[rb, rb1]
            k = int(np.argmin(delta))
            if delta[k] < -tie:
                b = int(bs[k])
                route[a : b + 1] = route[a : b + 1][::-1]
                improved = True
    return [cells[int(r) - 1] for r in route[1 : n + 1]]


def plan_path(grid: Grid, start: Point, cells: Iterable[Cell], improve: bool = False) -> list[Cell]:
    """A robot's path over ``cells`` from ``start``: nearest neighbour, 2-opt if ``improve``."""
    path = nearest_neighbour_tour(grid, start, cells)
    return two_opt(grid, start, path) if improve else path
