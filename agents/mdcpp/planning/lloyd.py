"""Algorithm 1: initial goals by Lloyd's algorithm over the cell centroids (docs/algorithms.md).

Discrete and uniform: the "space" is the set of the grid's cell centroids, each of weight one.
Each robot ``k`` has a generator ``q_k``; a cell belongs to the generator of least power distance
``||g - q_k||^2 - rho_k^2`` with ``rho_k = rho_scale * alpha_k`` (equal alphas: plain Voronoi);
each generator then moves to the mean of its cells' centroids; repeat until every generator
moves less than :data:`EPSILON_M`. Robots are indexed by their position in ``alphas``: list them
in increasing id order, so that "lower index" means "lower robot id" in every tie-break.

On a grid with blocked cells (docs/model.md, "Maps") distances are shortest free paths and the
generators are free cells (:func:`lloyd_on_map`): a mean of centroids could fall inside an
obstacle or across a wall, so each generator moves to the geodesic centroid of its cells instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents.mdcpp.planning.cells import canonical
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.paths import paths_of

TIE_REL = 1e-9
"""Two (squared) distances within ``TIE_REL * cell`` (``TIE_REL * cell**2``) of each other tie."""

EPSILON_M = 1e-3
"""Lloyd has converged when every generator moved less than this (metres) in one iteration."""

MAX_ITER = 1000
"""Lloyd stops after this many iterations even if it has not converged."""


def kmeanspp_seeds(grid: Grid, n: int, rng: np.random.Generator) -> list[Point]:
    """``n`` distinct initial generators: centroids of cells picked by k-means++ with ``rng``.

    The first cell is uniform; each next one is drawn with probability proportional to its
    squared distance to the nearest cell already picked, so a picked cell (distance 0) is never
    picked again and the generators are distinct even when every robot starts at one point.
    Cells are considered in canonical (lower-left first) order, so the result depends only on
    the grid and ``rng``. Draws: one ``rng.integers`` and ``n - 1`` ``rng.random``.
    """
    cs = canonical(grid.cells())
    if not 0 < n <= len(cs):
        raise ValueError(f"need 1 <= n <= {len(cs)} cells, got n = {n}")
    g = grid.centroids(cs)
    picked = [int(rng.integers(len(cs)))]
    d2 = np.sum((g - g[picked[0]]) ** 2, axis=1)
    for _ in range(n - 1):
        cum = np.cumsum(d2)
        k = int(np.searchsorted(cum, rng.random() * cum[-1], side="right"))
        if k >= len(cs) or d2[k] == 0:  # float edge at the top end: take the last open cell
            k = int(np.flatnonzero(d2 > 0)[-1])
        picked.append(k)
        d2 = np.minimum(d2, np.sum((g - g[k]) ** 2, axis=1))
    return [(float(g[k, 0]), float(g[k, 1])) for k in picked]


def _first_min(d: np.ndarray, tie: float) -> np.ndarray:
    """Per row, the first column whose value is within ``tie`` of the row's minimum."""
    return np.argmax(d <= d.min(axis=1, keepdims=True) + tie, axis=1)


def _rho(alphas: Sequence[float], rho_scale: float) -> np.ndarray:
    a = np.asarray(alphas, dtype=float)
    if a.ndim != 1 or len(a) == 0 or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"alphas must be a non-empty list of finite values > 0, got {alphas}")
    if not (math.isfinite(rho_scale) and rho_scale >= 0):
        raise ValueError(f"rho_scale must be finite and >= 0, got {rho_scale}")
    return rho_scale * a


def _squared(rho: np.ndarray) -> np.ndarray:
    """``rho ** 2``; a weight whose square overflows is +inf, and its generator is then nearest
    everywhere in power distance, as its weight says (without numpy's overflow warning)."""
    with np.errstate(over="ignore"):
        return rho * rho


def _assign(g: np.ndarray, q: np.ndarray, rho: np.ndarray, tie: float) -> np.ndarray:
    """Per centroid (row of ``g``), the index of its generator of least power distance."""
    dx = g[:, 0, None] - q[None, :, 0]
    dy = g[:, 1, None] - q[None, :, 1]
    p = dx * dx  # dx**2 + dy**2 - rho**2, in that order: the floats of a sum over (dx, dy)
    p += dy * dy
    p -= _squared(rho)[None, :]
    return _first_min(p, tie)


def snap_goals(grid: Grid, generators: Sequence[Point]) -> list[Cell]:
    """One distinct goal cell per generator: the free cell whose centroid is nearest to it.

    Robots are served in index order; each takes the nearest cell not taken by a lower index,
    so on a collision the later robot gets its nearest free cell. Equidistant cells (within
    ``TIE_REL * cell``) go lower-left first: smallest x, then smallest y. A generator on a cell
    corner, e.g. (50, 50) with 10 m cells, thus snaps to the cell below-left of it, (4, 4).
    """
    cs = canonical(grid.cells())
    if len(generators) > len(cs):
        raise ValueError("more generators than cells")
    g = grid.centroids(cs)
    free = np.ones(len(cs), dtype=bool)
    tie = TIE_REL * grid.cell**2  # on squared distances
    goals: list[Cell] = []
    for q in generators:
        d2 = np.sum((g - np.asarray(q, dtype=float)) ** 2, axis=1)
        d2[~free] = np.inf
        k = int(np.argmax(d2 <= d2.min() + tie))  # first in canonical order = lower-left
        free[k] = False
        goals.append(cs[k])
    return goals


def lloyd_generators(
    grid: Grid, initial: Sequence[Point], alphas: Sequence[float], rho_scale: float
) -> list[Point]:
    """Lloyd's iteration over the grid's centroids from the distinct generators ``initial``.

    Each iteration assigns every cell to the generator of least power distance (ties within
    ``TIE_REL * cell**2`` to the lower index) and moves each generator to the mean centroid of
    its cells (a generator whose power cell is empty stays put). Stops when every generator
    moved less than :data:`EPSILON_M` or after :data:`MAX_ITER` iterations; returns the last
    generators. With fixed rho the power energy never rises, and with finitely many assignments
    the discrete iteration reaches an exact fixpoint.
    """
    cs = canonical(grid.cells())
    rho = _rho(alphas, rho_scale)
    n = len(rho)
    q = np.asarray(initial, dtype=float).reshape(-1, 2)
    if len(q) != n:
        raise ValueError("one initial generator per alpha is needed")
    if len({(float(x), float(y)) for x, y in q}) != n:
        raise ValueError("initial generators must be distinct")
    g = grid.centroids(cs)
    tie = TIE_REL * grid.cell**2
    for _ in range(MAX_ITER):
        owner = _assign(g, q, rho, tie)
        count = np.bincount(owner, minlength=n)
        sx = np.bincount(owner, weights=g[:, 0], minlength=n)
        sy = np.bincount(owner, weights=g[:, 1], minlength=n)
        new = q.copy()
        has = count > 0
        new[has, 0] = sx[has] / count[has]
        new[has, 1] = sy[has] / count[has]
        move = float(np.max(np.hypot(*(new - q).T)))
        q = new
        if move < EPSILON_M:
            break
    return [(float(x), float(y)) for x, y in q]


def lloyd(
    grid: Grid, alphas: Sequence[float], rng: np.random.Generator, rho_scale: float
) -> list[Cell]:
    """Algorithm 1: every robot's goal cell (all distinct), robot ``k`` at ``alphas[k]``.

    Generators start at :func:`kmeanspp_seeds` drawn from ``rng``, run
    :func:`lloyd_generators` to a fixpoint, and snap to cells (:func:`snap_goals`).
    """
    if grid.blocked:
        return lloyd_on_map(grid, alphas, rng, rho_scale)
    seeds = kmeanspp_seeds(grid, len(alphas), rng)
    return snap_goals(grid, lloyd_generators(grid, seeds, alphas, rho_scale))


CANDIDATES = 16
"""On a map, a generator may move to its current cell or to one of the this many cells of its
region nearest (in a straight line) to the region's mean centroid."""


def lloyd_on_map(
    grid: Grid, alphas: Sequence[float], rng: np.random.Generator, rho_scale: float
) -> list[Cell]:
    """Algorithm 1 on a grid with blocked cells: every robot's goal cell, all distinct and free.

    The same steps as :func:`lloyd` with path lengths ``D`` (:mod:`mdcpp_sim.api.paths`) for the
    distances, and generators that are free cells: k-means++ seeds drawn on ``D**2`` (the same
    draws from ``rng``); each iteration gives every free cell to the generator of least power
    distance ``D(g, q_k)**2 - rho_k**2`` (ties to the lower index) and moves each generator to
    its region's *geodesic centroid*: the cell, among its current one and the
    :data:`CANDIDATES` region cells nearest the region's mean centroid, of least summed
    ``D**2`` to the region's cells (the current cell unless another is lower by more than the
    tie tolerance). The power energy never rises and drops at every move, so it stops when no
    generator moves (or after :data:`MAX_ITER` iterations). Two generators on one cell: the
    later robot takes the free cell nearest to it by path length that no lower index took.
    """
    cs = canonical(grid.cells())
    m, n = len(cs), len(alphas)
    if not 0 < n <= m:
        raise ValueError(f"need 1 <= n <= {m} cells, got n = {n}")
    rho = _rho(alphas, rho_scale)
    pm = paths_of(grid)
    idx = pm.indices(cs)
    picked = [int(rng.integers(m))]
    d2 = pm.row(cs[picked[0]])[idx] ** 2
    for _ in range(n - 1):
        cum = np.cumsum(d2)
        k = int(np.searchsorted(cum, rng.random() * cum[-1], side="right"))
        if k >= m or d2[k] == 0:
            k = int(np.flatnonzero(d2 > 0)[-1])
        picked.append(k)
        d2 = np.minimum(d2, pm.row(cs[k])[idx] ** 2)
    gen = np.asarray(picked, dtype=np.intp)  # generators as ranks into cs
    g = grid.centroids(cs)
    tie = TIE_REL * grid.cell**2
    for _ in range(MAX_ITER):
        dd = pm.rows(idx[gen])[:, idx] ** 2  # (n, m)
        owner = _first_min(dd.T - _squared(rho)[None, :], tie)
        new = gen.copy()
        for k in range(n):
            mine = np.flatnonzero(owner == k)
            if len(mine) == 0:
                continue
            mean = g[mine].mean(axis=0)
            near = mine[np.argsort(np.hypot(*(g[mine] - mean).T), kind="stable")[:CANDIDATES]]
            cand = np.unique(near)
            cost = (pm.rows(idx[cand])[:, idx[mine]] ** 2).sum(axis=1)
            here = float(dd[k, mine].sum())
            best = int(np.argmin(cost))
            if float(cost[best]) < here - tie * len(mine):
                new[k] = cand[best]
        if np.array_equal(new, gen):
            break
        gen = new
    taken = np.zeros(m, dtype=bool)
    goals: list[Cell] = []
    for r in gen:
        if taken[r]:
            d = np.where(taken, np.inf, pm.row(cs[int(r)])[idx])
            r = int(np.argmax(d <= d.min() + TIE_REL * grid.cell))
        taken[r] = True
        goals.append(cs[int(r)])
    return goals
