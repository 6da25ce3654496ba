"""Algorithm 1: Lloyd goals (agents.mdcpp.lloyd)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.mdcpp.lloyd import kmeanspp_seeds, lloyd, power_regions, snap_goals
from mdcpp_sim.api.grid import Grid

PAPER = Grid(20, 20, 10.0)
QUADRANT_CORNERS = [(20.0, 20.0), (180.0, 20.0), (20.0, 180.0), (180.0, 180.0)]
# Generators at the quadrant centroids (50, 50), ... lie on cell corners; the snapping rule
# (nearest centroid, ties lower-left first) takes the cell below-left of each corner.
QUADRANT_GOALS = [(4, 4), (14, 4), (4, 14), (14, 14)]
QUADRANT_CENTROIDS = [(50.0, 50.0), (150.0, 50.0), (50.0, 150.0), (150.0, 150.0)]


def quadrant(k: int) -> list[tuple[int, int]]:
    i0, j0 = 10 * (k % 2), 10 * (k // 2)
    return sorted((i, j) for i in range(i0, i0 + 10) for j in range(j0, j0 + 10))


def test_symmetric_four_robots_converge_to_quadrant_centroids() -> None:
    r = lloyd(PAPER, [1, 1, 1, 1], initial=QUADRANT_CORNERS)
    assert r.converged
    assert r.generators == QUADRANT_CENTROIDS
    assert r.goals == QUADRANT_GOALS
    assert r.regions == [quadrant(k) for k in range(4)]


def test_kmeanspp_seeding_mostly_reaches_the_quadrants() -> None:
    # Lloyd has other fixpoints; from k-means++ seeds the quadrants are by far the usual one.
    hits = 0
    for seed in range(50):
        r = lloyd(PAPER, [1, 1, 1, 1], np.random.default_rng(seed))
        assert r.converged
        hits += sorted(r.goals) == sorted(QUADRANT_GOALS)
    assert hits >= 45


def test_every_result_is_a_lloyd_fixpoint() -> None:
    for seed in range(20):
        r = lloyd(PAPER, [1, 1, 1], np.random.default_rng(seed))
        for q, region in zip(r.generators, r.regions, strict=True):
            c = PAPER.centroids(region).mean(axis=0)
            assert math.hypot(c[0] - q[0], c[1] - q[1]) < 1e-3


def test_distinct_generators_and_goals_from_one_start_over_many_seeds() -> None:
    for seed in range(100):
        n = 2 + seed % 7
        seeds = kmeanspp_seeds(PAPER, n, np.random.default_rng(seed))
        assert len(set(seeds)) == n
        r = lloyd(PAPER, [1.0] * n, np.random.default_rng(seed))
        assert len(set(r.goals)) == n
        assert all(PAPER.contains(g) for g in r.goals)


def test_as_many_robots_as_cells_get_every_cell() -> None:
    g = Grid(2, 2, 10.0)
    for seed in range(20):
        r = lloyd(g, [1, 1, 1, 1], np.random.default_rng(seed))
        assert sorted(r.goals) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_same_rng_same_goals() -> None:
    a = lloyd(PAPER, [1, 2, 1], np.random.default_rng(7))
    b = lloyd(PAPER, [1, 2, 1], np.random.default_rng(7))
    assert a == b


def test_snap_collision_gives_later_robot_nearest_free_cell() -> None:
    # (50, 50) is equidistant from (4,4), (5,4), (4,5), (5,5): lower-left first (x, then y).
    assert snap_goals(PAPER, [(50, 50)] * 4) == [(4, 4), (4, 5), (5, 4), (5, 5)]
    assert snap_goals(PAPER, [(51, 49), (51, 49)]) == [(5, 4), (4, 4)]


def test_snap_within_given_cells_only() -> None:
    assert snap_goals(PAPER, [(50, 50)], cells=[(9, 9), (0, 0)]) == [(0, 0)]


def test_initial_generators_must_be_distinct() -> None:
    with pytest.raises(ValueError):
        lloyd(PAPER, [1, 1], initial=[(0.0, 0.0), (0.0, 0.0)])
    with pytest.raises(ValueError):
        lloyd(PAPER, [1, 1])  # neither initial nor rng


def test_paper_scale_unit_alphas_do_not_move_the_diagram() -> None:
    # rho_k = alpha_k: alphas of order 1 shift bisectors by centimetres at c = 10 m.
    r = lloyd(PAPER, [3, 1, 1, 1], initial=QUADRANT_CORNERS)
    assert r.goals == QUADRANT_GOALS


@pytest.mark.parametrize(("alphas", "rho_scale"), [([60, 1, 1, 1], 1.0), ([3, 1, 1, 1], 20.0)])
def test_stronger_robot_power_cell_grows_outward(alphas: list[float], rho_scale: float) -> None:
    base = lloyd(PAPER, [1, 1, 1, 1], initial=QUADRANT_CORNERS)
    r = lloyd(PAPER, alphas, initial=QUADRANT_CORNERS, rho_scale=rho_scale)
    assert r.converged
    sizes = [len(x) for x in r.regions]
    assert sum(sizes) == PAPER.n_cells
    # The strong robot's power cell is the largest and swallows its equal-alpha quadrant.
    assert sizes[0] > max(sizes[1:])
    assert set(base.regions[0]) < set(r.regions[0])
    # Its boundary pushes outward into the others, so the weak robots' generators are pushed
    # out, farther from the centre than the quadrant centroids. The strong generator itself
    # follows its grown cell's centroid, which moves towards the centre.
    for k in range(1, 4):
        assert np.linalg.norm(np.asarray(r.generators[k]) - 100.0) > 50 * math.sqrt(2)
    assert np.linalg.norm(np.asarray(r.generators[0]) - 100.0) < 50 * math.sqrt(2)
    # Symmetric in the diagonal: robots 1 and 2 mirror each other.
    assert sizes[1] == sizes[2]


def test_power_regions_two_robots_on_a_strip_hand_computed() -> None:
    # 1 x 10 strip, centroids x = 5..95; generators at 25 and 75, bisector x = 50.
    strip = Grid(10, 1, 10.0)
    left, right = power_regions(strip, [(25, 5), (75, 5)], [1, 1])
    assert left == [(i, 0) for i in range(5)] and right == [(i, 0) for i in range(5, 10)]
    # rho = (40, 10): power bisector at x = 50 + (1600 - 100) / (2 * 50) = 65.
    left, right = power_regions(strip, [(25, 5), (75, 5)], [4, 1], rho_scale=10.0)
    assert left == [(i, 0) for i in range(7)] and right == [(i, 0) for i in range(7, 10)]
    # A centroid exactly on the bisector (x = 45 for generators 35, 55) goes to the lower index.
    left, right = power_regions(strip, [(35, 5), (55, 5)], [1, 1])
    assert (4, 0) in left
