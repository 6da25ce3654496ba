"""Target cells: given explicitly or drawn by a seeded generator.

Semantics: docs/model.md, "Space and targets".

Generators always produce exactly ``count`` distinct cells, from the run's ``targets`` stream,
so the same seed gives the same targets whichever algorithm runs.
"""

from __future__ import annotations

import numpy as np

from mdcpp_sim.api.grid import Cell, Grid
from mdcpp_sim.scenario import RandomTargets, TargetsConfig


def make_targets(config: TargetsConfig, grid: Grid, rng: np.random.Generator) -> frozenset[Cell]:
    """The set of cells that hold targets."""
    if config.cells is not None:
        return frozenset((int(i), int(j)) for i, j in config.cells)
    assert config.random is not None
    return random_targets(config.random, grid, rng)


def random_targets(spec: RandomTargets, grid: Grid, rng: np.random.Generator) -> frozenset[Cell]:
    """``spec.count`` distinct free cells, uniform over the grid or clustered around random
    centres.

    Clustered: ``spec.clusters`` centres uniform over E0; cells are drawn one at a time from a
    randomly chosen centre with an isotropic normal offset of ``spec.spread`` cells, rounded to a
    cell, and kept if inside the grid and not yet chosen; if clusters too tight to hold ``count``
    cells stay short after many draws, the rest is drawn uniformly from the free cells.
    """
    n = grid.n_cells
    if spec.count == 0:
        return frozenset()
    if spec.layout == "uniform" or spec.count == n:
        idx = rng.choice(n, size=spec.count, replace=False)
        if grid.blocked:  # the k-th free cell in row order
            free = list(grid.cells())
            return frozenset(free[int(k)] for k in idx)
        return frozenset(grid.cell_of(int(k)) for k in idx)
    centres = rng.uniform([0.0, 0.0], [grid.nx, grid.ny], size=(spec.clusters, 2))
    chosen: set[Cell] = set()
    for _ in range(64):
        if len(chosen) == spec.count:
            break
        batch = 4 * (spec.count - len(chosen)) + 16
        which = rng.integers(0, spec.clusters, size=batch)
        pts = centres[which] + rng.normal(0.0, spec.spread, size=(batch, 2))
        for x, y in np.floor(pts).astype(int):
            cell = (int(x), int(y))
            if grid.is_free(cell) and cell not in chosen:
                chosen.add(cell)
                if len(chosen) == spec.count:
                    break
    if len(chosen) < spec.count:  # clusters too tight to hold the count: fill uniformly
        free = [c for c in grid.cells() if c not in chosen]
        for k in rng.choice(len(free), size=spec.count - len(chosen), replace=False):
            chosen.add(free[int(k)])
    return frozenset(chosen)
