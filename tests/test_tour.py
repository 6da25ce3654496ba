"""Algorithm 3's path: nearest-neighbour tour and 2-opt (agents.mdcpp.planning.tour)."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import permutations

import numpy as np
import pytest

from agents.mdcpp.planning.tour import TIE_REL, nearest_neighbour_tour, plan_path, two_opt
from mdcpp_sim.api.grid import Cell, Grid, Point

G3 = Grid(3, 3, 10.0)
STRIP = Grid(4, 1, 10.0)  # centroids x = 5, 15, 25, 35


def path_length(grid: Grid, start: Point, path: Sequence[Cell]) -> float:
    """Length of the open path from ``start`` through the centroids of ``path`` in order."""
    if not path:
        return 0.0
    p = np.vstack([np.asarray(start, dtype=float)[None, :], grid.centroids(path)])
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def test_nn_hand_computed_with_a_tie() -> None:
    # From (0, 0): (0,0) at 7.07; from (5,5): (1,0) at 10; from (15,5): (0,2) at (5,25) and
    # (2,2) at (25,25) both at sqrt(500): the tie goes lower-left first (smaller x) to (0,2).
    cells = [(2, 2), (0, 0), (1, 0), (0, 2)]
    assert nearest_neighbour_tour(G3, (0.0, 0.0), cells) == [(0, 0), (1, 0), (0, 2), (2, 2)]


def test_nn_tie_on_y_goes_lower() -> None:
    # From the middle of the grid (15, 15): (1,0) and (1,2) both at 10; smaller y first.
    assert nearest_neighbour_tour(G3, (15.0, 15.0), [(1, 2), (1, 0)]) == [(1, 0), (1, 2)]


def test_nn_does_not_depend_on_input_order_and_handles_empty() -> None:
    rng = np.random.default_rng(0)
    cells = list(Grid(8, 8, 10.0).cells())
    a = nearest_neighbour_tour(Grid(8, 8, 10.0), (3.0, 70.0), cells)
    b = nearest_neighbour_tour(
        Grid(8, 8, 10.0), (3.0, 70.0), [cells[k] for k in rng.permutation(64)]
    )
    assert a == b and sorted(a) == sorted(cells)
    assert nearest_neighbour_tour(G3, (0.0, 0.0), []) == []
    with pytest.raises(ValueError):
        nearest_neighbour_tour(G3, (0.0, 0.0), [(0, 0), (0, 0)])


def test_two_opt_hand_computed_strip() -> None:
    # From x = 12: NN goes 15 (3), then 5 (10; ties with 25, lower-left first), 25 (20), 35 (10)
    # = 43. Reversing the first two gives 12 -> 5 -> 15 -> 25 -> 35 = 7 + 30 = 37.
    start = (12.0, 5.0)
    nn = nearest_neighbour_tour(STRIP, start, STRIP.cells())
    assert nn == [(1, 0), (0, 0), (2, 0), (3, 0)]
    assert path_length(STRIP, start, nn) == pytest.approx(43.0)
    opt = two_opt(STRIP, start, nn)
    assert opt == [(0, 0), (1, 0), (2, 0), (3, 0)]
    assert path_length(STRIP, start, opt) == pytest.approx(37.0)
    assert plan_path(STRIP, start, STRIP.cells(), improve=True) == opt
    assert plan_path(STRIP, start, STRIP.cells()) == nn


def test_two_opt_reverses_a_tail() -> None:
    # The open end is free: start at 0, path 5 -> 35 -> 25 -> 15 (5 + 30 + 20 = 55) becomes
    # 5 -> 15 -> 25 -> 35 (35) by reversing the tail, which replaces a single edge.
    start = (0.0, 5.0)
    bad: list[Cell] = [(0, 0), (3, 0), (2, 0), (1, 0)]
    opt = two_opt(STRIP, start, bad)
    assert opt == [(0, 0), (1, 0), (2, 0), (3, 0)]


def random_cells(rng: np.random.Generator) -> tuple[Grid, list[Cell], tuple[float, float]]:
    grid = Grid(int(rng.integers(2, 16)), int(rng.integers(1, 16)), float(rng.uniform(1, 20)))
    allc = list(grid.cells())
    k = int(rng.integers(1, min(len(allc), 60) + 1))
    cells = [allc[i] for i in rng.choice(len(allc), size=k, replace=False)]
    start = (float(rng.uniform(0, grid.width)), float(rng.uniform(0, grid.height)))
    return grid, cells, start


def test_two_opt_never_longer_than_nn_and_keeps_the_cells() -> None:
    rng = np.random.default_rng(42)
    better = 0
    for _ in range(300):
        grid, cells, start = random_cells(rng)
        nn = nearest_neighbour_tour(grid, start, cells)
        opt = two_opt(grid, start, nn)
        assert sorted(opt) == sorted(cells)
        ln, lo = path_length(grid, start, nn), path_length(grid, start, opt)
        assert lo <= ln + 1e-9
        better += lo < ln - 1e-9
    assert better > 30  # 2-opt does improve a fair share of random cases


def test_two_opt_matches_brute_force_on_tiny_cases_often() -> None:
    # 2-opt is a local search, not exact: assert the optimum bounds it (a check on path_length
    # and on the move arithmetic) and that it usually finds the optimum on up to 5 cells.
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(100):
        grid, cells, start = random_cells(rng)
        cells = cells[:5]
        opt = two_opt(grid, start, nearest_neighbour_tour(grid, start, cells))
        best = min(path_length(grid, start, list(p)) for p in permutations(cells))
        lo = path_length(grid, start, opt)
        assert lo >= best - 1e-9
        hits += lo <= best + 1e-9
    assert hits >= 80


def test_path_length() -> None:
    assert path_length(STRIP, (5.0, 5.0), []) == 0.0
    assert path_length(STRIP, (5.0, 5.0), [(0, 0), (3, 0)]) == pytest.approx(30.0)


def _brute_force_tour(grid: Grid, start: tuple[float, float], cells: list[Cell]) -> list[Cell]:
    """The nearest-neighbour tour by comparing every cell left at each step (the definition)."""
    cs = sorted(cells)
    g = grid.centroids(cs)
    left = np.ones(len(cs), dtype=bool)
    cur = np.asarray(start, dtype=float)
    tie = TIE_REL * grid.cell
    out: list[Cell] = []
    for _ in range(len(cs)):
        d = np.hypot(g[:, 0] - cur[0], g[:, 1] - cur[1])
        d[~left] = np.inf
        k = int(np.argmax(d <= d.min() + tie))
        left[k] = False
        out.append(cs[k])
        cur = g[k]
    return out


@pytest.mark.parametrize("seed", range(40))
def test_nearest_neighbour_tour_equals_brute_force(seed: int) -> None:
    # Sparse, dense and clustered cell sets on lattices full of equal distances, starts inside
    # and outside the cells' bounding box: the windowed search makes the same choices.
    rng = np.random.default_rng(seed)
    grid = Grid(int(rng.integers(1, 40)), int(rng.integers(1, 40)), float(rng.choice([1.0, 10.0,
                                                                                       0.3])))
    all_cells = list(grid.cells())
    n = int(rng.integers(1, len(all_cells) + 1)) if seed % 3 else min(len(all_cells), 5)
    cells = [all_cells[int(k)] for k in rng.choice(len(all_cells), n, replace=False)]
    start = (float(rng.uniform(0, grid.width)), float(rng.uniform(0, grid.height)))
    if seed % 4 == 0:
        start = (0.0, 0.0)
    elif seed % 4 == 1:
        start = grid.centroid(cells[0])
    assert nearest_neighbour_tour(grid, start, cells) == _brute_force_tour(grid, start, cells)
