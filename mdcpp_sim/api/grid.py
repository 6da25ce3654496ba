"""The task space E0 as a grid of square cells (docs/model.md, "Space and targets").

Cell ``(i, j)`` is column ``i``, row ``j``, 0-based; its centroid is ``((i + .5) c, (j + .5) c)``.
A grid may have *blocked* cells (obstacles, ``grid.blocked`` in a scenario, docs/model.md,
"Maps"): they are not part of the task, so :meth:`Grid.cells` and :attr:`Grid.n_cells` count the
free cells only, and path lengths between free cells are in :mod:`mdcpp_sim.api.paths`.
This module is pure geometry, shared by the kernel and by robot logic.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

Cell = tuple[int, int]
Point = tuple[float, float]


def is_point(p: object, bound: float = sys.float_info.max) -> bool:
    """Whether ``p``, read from outside (a file, an override, the wire), is a point: two
    numbers (not booleans) within ``[-bound, bound]``, so finite (the comparisons are exact:
    false for NaN and for an integer no float holds, never raising)."""
    return (isinstance(p, list | tuple) and len(p) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool)
                    and -bound <= v <= bound for v in p))


@dataclass(frozen=True)
class Grid:
    """An ``nx`` x ``ny`` mesh of square cells of side ``cell`` metres, lower-left at (0, 0),
    of which the cells in ``blocked`` are obstacles (empty: the paper's open rectangle, and
    every method takes exactly the code path it took before grids had obstacles)."""

    nx: int
    ny: int
    cell: float
    blocked: frozenset[Cell] = frozenset()

    @property
    def n_cells(self) -> int:
        """The free cells: the cells of the task."""
        return self.nx * self.ny - len(self.blocked)

    @property
    def n_blocked(self) -> int:
        return len(self.blocked)

    def is_free(self, cell: Cell) -> bool:
        """A cell of the grid that is not blocked."""
        return self.contains(cell) and cell not in self.blocked

    def free_point(self, point: Point) -> bool:
        """Whether ``point`` is in E0 and not strictly inside a blocked cell (a point on the
        edge of a free cell is free)."""
        if not self.contains_point(point):
            return False
        if not self.blocked:
            return True
        return bool(self.touching(point))

    def touching(self, point: Point) -> list[Cell]:
        """The free cells whose closed squares contain ``point`` (up to four, on a corner), in
        canonical order; empty when it is strictly inside a blocked cell or outside E0."""
        c = self.cell
        out: list[Cell] = []
        for i in _spans(point[0] / c, self.nx):
            for j in _spans(point[1] / c, self.ny):
                if (i, j) not in self.blocked:
                    out.append((i, j))
        return out

    @property
    def width(self) -> float:
        return self.nx * self.cell

    @property
    def height(self) -> float:
        return self.ny * self.cell

    def contains(self, cell: Cell) -> bool:
        i, j = cell
        return 0 <= i < self.nx and 0 <= j < self.ny

    def contains_point(self, point: Point) -> bool:
        """Whether ``point`` lies in E0, its boundary included."""
        return 0 <= point[0] <= self.width and 0 <= point[1] <= self.height

    def centroid(self, cell: Cell) -> Point:
        i, j = cell
        return ((i + 0.5) * self.cell, (j + 0.5) * self.cell)

    def cells(self) -> Iterator[Cell]:
        """All free cells in lower-left-first order: by row ``j``, then column ``i``."""
        blocked = self.blocked
        for j in range(self.ny):
            for i in range(self.nx):
                if not blocked or (i, j) not in blocked:
                    yield (i, j)

    def cell_of(self, index: int) -> Cell:
        """The cell of a row-major index over *all* cells (blocked ones included)."""
        return (index % self.nx, index // self.nx)

    def centroids(self, cells: Iterable[Cell] | None = None) -> np.ndarray:
        """Centroids as an ``(n, 2)`` array, of ``cells`` or of all cells in ``cells()`` order."""
        cs = list(self.cells()) if cells is None else list(cells)
        if not cs:
            return np.zeros((0, 2))
        a = np.asarray(cs, dtype=float)
        return (a + 0.5) * self.cell


def distance(a: Point, b: Point) -> float:
    """Euclidean distance between two points."""
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _spans(v: float, n: int) -> list[int]:
    """The cell indices along one axis whose closed interval [k, k + 1] holds ``v`` (in cell
    units), within ``0 .. n - 1``."""
    k = math.floor(v)
    ks = [k - 1, k] if v == k else [k]
    return [x for x in ks if 0 <= x < n]
