"""Algorithm 1: initial goals by Lloyd's algorithm over the cell centroids (docs/algorithms.md).

Discrete and uniform: the "space" is the set of the grid's cell centroids, each of weight one.
Each robot ``k`` has a generator ``q_k``; a cell belongs to the generator of least power distance
``||g - q_k||^2 - rho_k^2`` with ``rho_k = rho_scale * alpha_k`` (equal alphas: plain Voronoi);
each generator then moves to the mean of its cells' centroids; repeat until every generator
moves less than :data:`EPSILON_M`. Robots are indexed by their position in ``alphas``: list them
in increasing id order, so that "lower index" means "lower robot id" in every tie-break.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents.mdcpp.cells import canonical
from mdcpp_sim.api.grid import Cell, Grid, Point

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


def _assign(g: np.ndarray, q: np.ndarray, rho: np.ndarray, tie: float) -> np.ndarray:
    """Per centroid (row of ``g``), the index of its generator of least power distance."""
    dx = g[:, 0, None] - q[None, :, 0]
    dy = g[:, 1, None] - q[None, :, 1]
    p = dx * dx  # dx**2 + dy**2 - rho**2, in that order: the floats of a sum over (dx, dy)
    p += dy * dy
    p -= rho[None, :] ** 2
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
    seeds = kmeanspp_seeds(grid, len(alphas), rng)
    return snap_goals(grid, lloyd_generators(grid, seeds, alphas, rho_scale))
