"""The task space E0 as a grid of square cells (docs/model.md, "Space and targets").

Cell ``(i, j)`` is column ``i``, row ``j``, 0-based; its centroid is ``((i + .5) c, (j + .5) c)``.
This module is pure geometry, shared by the kernel and by robot logic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

Cell = tuple[int, int]
Point = tuple[float, float]


@dataclass(frozen=True)
class Grid:
    """An ``nx`` x ``ny`` mesh of square cells of side ``cell`` metres, lower-left at (0, 0)."""

    nx: int
    ny: int
    cell: float

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny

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
        """All cells in lower-left-first order: by row ``j``, then column ``i``."""
        for j in range(self.ny):
            for i in range(self.nx):
                yield (i, j)

    def cell_of(self, index: int) -> Cell:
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
