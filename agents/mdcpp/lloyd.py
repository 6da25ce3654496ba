"""Algorithm 1: initial goals by Lloyd's algorithm over the cell centroids (docs/algorithms.md).

Discrete and uniform: the "space" is the set of cell centroids, each of weight one. Each robot
``k`` has a generator ``q_k``; a cell belongs to the generator of least power distance
``||g - q_k||^2 - rho_k^2`` with ``rho_k = rho_scale * alpha_k`` (equal alphas: plain Voronoi);
each generator then moves to the mean of its cells' centroids; repeat until every generator
moves less than ``epsilon``. Robots are indexed by their position in ``alphas``: list them in
increasing id order, so that "lower index" means "lower robot id" in every tie-break.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from agents.mdcpp.ccvt_swap import canonical
from mdcpp_sim.api.grid import Cell, Grid, Point

TIE_REL = 1e-9
"""Two (squared) distances within ``TIE_REL * cell`` (``TIE_REL * cell**2``) of each other tie."""


@dataclass(frozen=True)
class LloydResult:
    """Goals and what produced them.

    ``goals[k]`` is robot ``k``'s goal cell (all distinct), ``generators[k]`` its converged
    generator, ``regions[k]`` its power cell at those generators (sorted cells, possibly empty).
    """

    goals: list[Cell]
    generators: list[Point]
    regions: list[list[Cell]]
    iterations: int
    converged: bool


def _cell_list(grid: Grid, cells: Iterable[Cell] | None) -> list[Cell]:
    cs = canonical(grid.cells() if cells is None else cells)
    for c in cs:
        if not grid.contains(c):
            raise ValueError(f"cell {c} is outside the grid")
    return cs


def kmeanspp_seeds(
    grid: Grid, n: int, rng: np.random.Generator, cells: Iterable[Cell] | None = None
) -> list[Point]:
    """``n`` distinct initial generators: centroids of cells picked by k-means++ with ``rng``.

    The first cell is uniform; each next one is drawn with probability proportional to its
    squared distance to the nearest cell already picked, so a picked cell (distance 0) is never
    picked again and the generators are distinct even when every robot starts at one point.
    Cells are considered in canonical (lower-left first) order, so the result depends only on
    the set of cells and ``rng``. Draws: one ``rng.integers`` and ``n - 1`` ``rng.random``.
    """
    cs = _cell_list(grid, cells)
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
    p = np.sum((g[:, None, :] - q[None, :, :]) ** 2, axis=2) - rho[None, :] ** 2
    return _first_min(p, tie)


def power_regions(
    grid: Grid,
    generators: Sequence[Point],
    alphas: Sequence[float],
    cells: Iterable[Cell] | None = None,
    rho_scale: float = 1.0,
) -> list[list[Cell]]:
    """The discrete power diagram: each cell to the generator of least power distance.

    Power distance ``||g - q_k||^2 - rho_k^2``, ``rho_k = rho_scale * alpha_k``; ties within
    ``TIE_REL * cell**2`` go to the lower index. Returns one sorted cell list per generator.
    """
    cs = _cell_list(grid, cells)
    rho = _rho(alphas, rho_scale)
    q = np.asarray(generators, dtype=float).reshape(-1, 2)
    if len(q) != len(rho):
        raise ValueError("one generator per alpha is needed")
    owner = _assign(grid.centroids(cs), q, rho, TIE_REL * grid.cell**2)
    regions: list[list[Cell]] = [[] for _ in range(len(q))]
    for c, k in zip(cs, owner.tolist(), strict=True):
        regions[k].append(c)
    return regions


def snap_goals(
    grid: Grid, generators: Sequence[Point], cells: Iterable[Cell] | None = None
) -> list[Cell]:
    """One distinct goal cell per generator: the free cell whose centroid is nearest to it.

    Robots are served in index order; each takes the nearest cell not taken by a lower index,
    so on a collision the later robot gets its nearest free cell. Equidistant cells (within
    ``TIE_REL * cell``) go lower-left first: smallest x, then smallest y. A generator on a cell
    corner, e.g. (50, 50) with 10 m cells, thus snaps to the cell below-left of it, (4, 4).
    """
    cs = _cell_list(grid, cells)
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


def lloyd(
    grid: Grid,
    alphas: Sequence[float],
    rng: np.random.Generator | None = None,
    *,
    cells: Iterable[Cell] | None = None,
    initial: Sequence[Point] | None = None,
    epsilon: float = 1e-3,
    max_iter: int = 1000,
    rho_scale: float = 1.0,
) -> LloydResult:
    """Algorithm 1: Lloyd's algorithm over the centroids of ``cells`` (default: the whole grid).

    Generators start at ``initial`` (must be distinct) or, if it is None, at
    :func:`kmeanspp_seeds` drawn from ``rng``. Each iteration assigns cells by power distance
    (:func:`power_regions`) and moves each generator to the mean centroid of its cells (a
    generator whose power cell is empty stays put). Stops when every generator moved less than
    ``epsilon`` metres (``converged``) or after ``max_iter`` iterations. Goals are the snapped
    generators (:func:`snap_goals`). With fixed rho the power energy never rises, and with
    finitely many assignments the discrete iteration reaches an exact fixpoint.
    """
    cs = _cell_list(grid, cells)
    rho = _rho(alphas, rho_scale)
    n = len(rho)
    if n > len(cs):
        raise ValueError(f"{n} robots but only {len(cs)} cells")
    if not epsilon > 0 or max_iter < 1:
        raise ValueError("epsilon must be > 0 and max_iter >= 1")
    if initial is None:
        if rng is None:
            raise ValueError("give either initial generators or an rng to seed them")
        q = np.asarray(kmeanspp_seeds(grid, n, rng, cs), dtype=float)
    else:
        q = np.asarray(initial, dtype=float).reshape(-1, 2)
        if len(q) != n:
            raise ValueError("one initial generator per alpha is needed")
        if len({(float(x), float(y)) for x, y in q}) != n:
            raise ValueError("initial generators must be distinct")
    g = grid.centroids(cs)
    tie = TIE_REL * grid.cell**2
    converged = False
    iterations = 0
    while iterations < max_iter:
        iterations += 1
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
        if move < epsilon:
            converged = True
            break
    gens = [(float(x), float(y)) for x, y in q]
    return LloydResult(
        goals=snap_goals(grid, gens, cs),
        generators=gens,
        regions=power_regions(grid, gens, alphas, cs, rho_scale),
        iterations=iterations,
        converged=converged,
    )
