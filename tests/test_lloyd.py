"""Algorithm 1: Lloyd goals (agents.mdcpp.planning.lloyd).

The module returns what a run reads: the goals (:func:`lloyd`), and on the way the seeds and the
converged generators. The power regions the tests check are computed here, by brute force
(:func:`power_regions`), independently of the module's vectorised assignment.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from agents.mdcpp.planning.lloyd import (
    EPSILON_M,
    kmeanspp_seeds,
    lloyd,
    lloyd_generators,
    snap_goals,
)
from mdcpp_sim.api.grid import Cell, Grid, Point

PAPER = Grid(20, 20, 10.0)
QUADRANT_CORNERS = [(20.0, 20.0), (180.0, 20.0), (20.0, 180.0), (180.0, 180.0)]
# Generators at the quadrant centroids (50, 50), ... lie on cell corners; the snapping rule
# (nearest centroid, ties lower-left first) takes the cell below-left of each corner.
QUADRANT_GOALS = [(4, 4), (14, 4), (4, 14), (14, 14)]
QUADRANT_CENTROIDS = [(50.0, 50.0), (150.0, 50.0), (50.0, 150.0), (150.0, 150.0)]


def quadrant(k: int) -> list[tuple[int, int]]:
    i0, j0 = 10 * (k % 2), 10 * (k // 2)
    return sorted((i, j) for i in range(i0, i0 + 10) for j in range(j0, j0 + 10))


def power_regions(
    grid: Grid, generators: list[Point], alphas: list[float], rho_scale: float = 1.0
) -> list[list[Cell]]:
    """Brute force: each cell to the generator of least ``||g - q||^2 - (rho_scale alpha)^2``,
    exact ties (within 1e-9 cell^2) to the lower index; one sorted cell list per generator."""
    regions: list[list[Cell]] = [[] for _ in generators]
    for c in sorted(grid.cells()):
        x, y = grid.centroid(c)
        p = [(x - qx) ** 2 + (y - qy) ** 2 - (rho_scale * a) ** 2
             for (qx, qy), a in zip(generators, alphas, strict=True)]
        best = min(p)
        regions[next(k for k, v in enumerate(p) if v <= best + 1e-9 * grid.cell**2)].append(c)
    return regions


def assert_fixpoint(grid: Grid, gens: list[Point], alphas: list[float], rho_scale: float) -> None:
    """Every generator is the mean centroid of its power region (within EPSILON_M)."""
    for q, region in zip(gens, power_regions(grid, gens, alphas, rho_scale), strict=True):
        c = grid.centroids(region).mean(axis=0)
        assert math.hypot(c[0] - q[0], c[1] - q[1]) < EPSILON_M


def generators(grid: Grid, alphas: list[float], seed: int, rho_scale: float = 1.0) -> list[Point]:
    """The generators :func:`lloyd` snaps for ``seed``: its k-means++ seeds, iterated."""
    seeds = kmeanspp_seeds(grid, len(alphas), np.random.default_rng(seed))
    return lloyd_generators(grid, seeds, alphas, rho_scale)


def test_symmetric_four_robots_converge_to_quadrant_centroids() -> None:
    gens = lloyd_generators(PAPER, QUADRANT_CORNERS, [1, 1, 1, 1], 1.0)
    assert gens == QUADRANT_CENTROIDS
    assert snap_goals(PAPER, gens) == QUADRANT_GOALS
    assert power_regions(PAPER, gens, [1, 1, 1, 1]) == [quadrant(k) for k in range(4)]


def test_lloyd_snaps_the_generators_of_its_seeds() -> None:
    for seed in range(10):
        alphas = [1.0, 2.0, 1.0][: 1 + seed % 3]
        gens = generators(PAPER, alphas, seed, rho_scale=20.0)
        assert lloyd(PAPER, alphas, np.random.default_rng(seed), 20.0) == snap_goals(PAPER, gens)


def test_kmeanspp_seeding_mostly_reaches_the_quadrants() -> None:
    # Lloyd has other fixpoints; from k-means++ seeds the quadrants are by far the usual one.
    hits = 0
    for seed in range(50):
        gens = generators(PAPER, [1, 1, 1, 1], seed)
        assert_fixpoint(PAPER, gens, [1, 1, 1, 1], 1.0)
        goals = lloyd(PAPER, [1, 1, 1, 1], np.random.default_rng(seed), 1.0)
        hits += sorted(goals) == sorted(QUADRANT_GOALS)
    assert hits >= 45


def test_every_result_is_a_lloyd_fixpoint() -> None:
    for seed in range(20):
        assert_fixpoint(PAPER, generators(PAPER, [1, 1, 1], seed), [1, 1, 1], 1.0)


def test_distinct_generators_and_goals_from_one_start_over_many_seeds() -> None:
    for seed in range(100):
        n = 2 + seed % 7
        seeds = kmeanspp_seeds(PAPER, n, np.random.default_rng(seed))
        assert len(set(seeds)) == n
        goals = lloyd(PAPER, [1.0] * n, np.random.default_rng(seed), 1.0)
        assert len(set(goals)) == n
        assert all(PAPER.contains(g) for g in goals)


def test_as_many_robots_as_cells_get_every_cell() -> None:
    g = Grid(2, 2, 10.0)
    for seed in range(20):
        goals = lloyd(g, [1, 1, 1, 1], np.random.default_rng(seed), 1.0)
        assert sorted(goals) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_same_rng_same_goals() -> None:
    a = lloyd(PAPER, [1, 2, 1], np.random.default_rng(7), 1.0)
    b = lloyd(PAPER, [1, 2, 1], np.random.default_rng(7), 1.0)
    assert a == b


def test_snap_collision_gives_later_robot_nearest_free_cell() -> None:
    # (50, 50) is equidistant from (4,4), (5,4), (4,5), (5,5): lower-left first (x, then y).
    assert snap_goals(PAPER, [(50, 50)] * 4) == [(4, 4), (4, 5), (5, 4), (5, 5)]
    assert snap_goals(PAPER, [(51, 49), (51, 49)]) == [(5, 4), (4, 4)]


def test_initial_generators_must_be_distinct_and_one_per_alpha() -> None:
    with pytest.raises(ValueError, match="distinct"):
        lloyd_generators(PAPER, [(0.0, 0.0), (0.0, 0.0)], [1, 1], 1.0)
    with pytest.raises(ValueError, match="one initial generator per alpha"):
        lloyd_generators(PAPER, [(0.0, 0.0)], [1, 1], 1.0)


def test_paper_scale_unit_alphas_do_not_move_the_diagram() -> None:
    # rho_k = alpha_k: alphas of order 1 shift bisectors by centimetres at c = 10 m.
    gens = lloyd_generators(PAPER, QUADRANT_CORNERS, [3, 1, 1, 1], 1.0)
    assert snap_goals(PAPER, gens) == QUADRANT_GOALS


@pytest.mark.parametrize(("alphas", "rho_scale"), [([60, 1, 1, 1], 1.0), ([3, 1, 1, 1], 20.0)])
def test_stronger_robot_power_cell_grows_outward(alphas: list[float], rho_scale: float) -> None:
    base = lloyd_generators(PAPER, QUADRANT_CORNERS, [1, 1, 1, 1], 1.0)
    gens = lloyd_generators(PAPER, QUADRANT_CORNERS, alphas, rho_scale)
    assert_fixpoint(PAPER, gens, alphas, rho_scale)
    regions = power_regions(PAPER, gens, alphas, rho_scale)
    sizes = [len(x) for x in regions]
    assert sum(sizes) == PAPER.n_cells
    # The strong robot's power cell is the largest and swallows its equal-alpha quadrant.
    assert sizes[0] > max(sizes[1:])
    assert set(power_regions(PAPER, base, [1, 1, 1, 1])[0]) < set(regions[0])
    # Its boundary pushes outward into the others, so the weak robots' generators are pushed
    # out, farther from the centre than the quadrant centroids. The strong generator itself
    # follows its grown cell's centroid, which moves towards the centre.
    for k in range(1, 4):
        assert np.linalg.norm(np.asarray(gens[k]) - 100.0) > 50 * math.sqrt(2)
    assert np.linalg.norm(np.asarray(gens[0]) - 100.0) < 50 * math.sqrt(2)
    # Symmetric in the diagonal: robots 1 and 2 mirror each other.
    assert sizes[1] == sizes[2]


def test_power_assignment_on_a_strip_hand_computed() -> None:
    # 1 x 10 strip, centroids x = 5..95. Equal alphas from 25 and 75: bisector x = 50, cells
    # 0..4 and 5..9, whose means are 25 and 75 again: a fixpoint at once.
    strip = Grid(10, 1, 10.0)
    assert lloyd_generators(strip, [(25, 5), (75, 5)], [1, 1], 1.0) == [(25.0, 5.0), (75.0, 5.0)]
    # rho = (40, 10): the power bisector of q1 < q2 is x = (q1 + q2) / 2 + 1500 / (2 (q2 - q1)).
    # From (25, 75) it is 65, and the centroid at 65 ties: to the lower index, so the left
    # generator takes cells 0..6 (mean 35) and the right 7..9 (mean 85). Then 75, a tie again:
    # 0..7 (mean 40) and 8..9 (mean 90). Then 80: no cell changes, the fixpoint. (Ties to the
    # higher index would end at (35, 85).)
    got = lloyd_generators(strip, [(25, 5), (75, 5)], [4, 1], 10.0)
    assert got == [(40.0, 5.0), (90.0, 5.0)]
    assert power_regions(strip, got, [4, 1], 10.0) == [[(i, 0) for i in range(8)],
                                                       [(8, 0), (9, 0)]]
    # Equal alphas from 35 and 55: the centroid at 45 is on the bisector and goes to the lower
    # index (cells 0..4, mean 25; 5..9, mean 75), then the fixpoint above. Ties to the higher
    # index would end at (20, 70).
    assert lloyd_generators(strip, [(35, 5), (55, 5)], [1, 1], 1.0) == [(25.0, 5.0), (75.0, 5.0)]


def test_a_weight_whose_square_overflows_takes_every_cell_without_a_warning() -> None:
    """alpha = 1e300: rho^2 is +inf, so that generator is nearest everywhere in power distance;
    it takes the strip's 10 cells (mean x = 50) and the other, with no cell, stays put."""
    strip = Grid(10, 1, 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's overflow warning would raise here
        got = lloyd_generators(strip, [(25, 5), (75, 5)], [1, 1e300], 1.0)
    assert got == [(25.0, 5.0), (50.0, 5.0)]
