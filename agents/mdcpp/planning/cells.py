"""The canonical cell order every MDCPP algorithm uses (docs/algorithms.md, its conventions).

Lower-left first: smallest x, then smallest y, i.e. the sorted ``(i, j)`` tuples. Each pure
algorithm puts its input cells in this order first, so its result depends on the *set* of cells,
never on the order the caller listed them in. (``Grid.cells()`` iterates row by row, which is a
different order.)
"""

from __future__ import annotations

from collections.abc import Iterable

from mdcpp_sim.api.grid import Cell


def canonical(cells: Iterable[Cell]) -> list[Cell]:
    """``cells`` as a sorted list, lower-left first (smallest x, then smallest y), no repeats.

    Raises ``ValueError`` on a repeated cell: a cell dealt twice is a bug upstream.
    """
    cs = [(int(c[0]), int(c[1])) for c in cells]
    out = sorted(set(cs))
    if len(out) != len(cs):
        raise ValueError("a cell appears more than once")
    return out
