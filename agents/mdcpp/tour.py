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

from agents.mdcpp.cells import canonical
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

    Each step looks only at the cells left in a square window of cells around the current
    point, grown until it holds the nearest one and every cell within ``TIE_REL * cell`` of it
    (a cell ``r`` cells away in ``i`` or ``j`` is at least ``(r - 1/2) cell`` away), so a step
    costs about the window's area instead of every cell left: the same choices, with the same
    floats, as comparing all of them.
    """
    cs = canonical(cells)
    if not cs:
        return []
    if grid.blocked:
        return _nearest_neighbour_on_map(grid, start, cs)
    a = np.asarray(cs, dtype=np.intp)
    i0, j0 = int(a[:, 0].min()), int(a[:, 1].min())
    left = np.zeros((int(a[:, 0].max()) - i0 + 1, int(a[:, 1].max()) - j0 + 1), dtype=bool)
    left[a[:, 0] - i0, a[:, 1] - j0] = True
    c = grid.cell
    tie = TIE_REL * c
    px, py = (float(v) for v in np.asarray(start, dtype=float))
    out: list[Cell] = []
    for _ in range(len(cs)):
        pi, pj = math.floor(px / c) - i0, math.floor(py / c) - j0
        r = 1
        while True:
            ii, jj = _window(left, pi, pj, r)
            if len(ii):
                break
            r *= 2
        d = _dists(ii, jj, i0, j0, c, px, py)
        reach = math.floor((float(d.min()) + tie) / c + 0.5) + 2  # rings that can hold a tie
        if reach > r:
            ii, jj = _window(left, pi, pj, reach)
            d = _dists(ii, jj, i0, j0, c, px, py)
        k = int(np.argmax(d <= d.min() + tie))  # nonzero order is canonical: lower-left first
        i, j = int(ii[k]), int(jj[k])
        left[i, j] = False
        out.append((i + i0, j + j0))
        px, py = (i + i0 + 0.5) * c, (j + j0 + 0.5) * c
    return out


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
