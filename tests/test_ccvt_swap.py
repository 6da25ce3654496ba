"""Algorithm 2's pure parts: capacity shares, random deal, pairwise swap, reference partition."""

from __future__ import annotations

from fractions import Fraction
from itertools import combinations

import numpy as np
import pytest

import agents.mdcpp.planning.ccvt_swap
from agents.mdcpp.planning.capacity import capacity_shares
from agents.mdcpp.planning.ccvt_swap import (
    SWAP_TOL,
    ccvt_partition,
    random_deal,
    swap_pair,
    swap_until_stable,
)
from mdcpp_sim.api.grid import Cell, Grid, Point

PAPER = Grid(20, 20, 10.0)
STRIP = Grid(4, 1, 10.0)  # centroids x = 5, 15, 25, 35
ENDS = [(0.0, 5.0), (40.0, 5.0)]


def dists(grid: Grid, cells: list[Cell], q: Point) -> np.ndarray:
    g = grid.centroids(cells)
    return np.hypot(g[:, 0] - q[0], g[:, 1] - q[1])


def improving_swaps(
    grid: Grid, ci: list[Cell], cj: list[Cell], qi: Point, qj: Point, tol: float = SWAP_TOL
) -> int:
    """Brute force: how many (g in C_i, h in C_j) pairs a one-for-one swap would improve."""
    if not ci or not cj:
        return 0
    now = dists(grid, ci, qi)[:, None] + dists(grid, cj, qj)[None, :]
    swapped = dists(grid, ci, qj)[:, None] + dists(grid, cj, qi)[None, :]
    return int(np.sum(now > swapped + tol))


# ---- capacity shares -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("alphas", "n", "expected"),
    [
        ([1, 1, 2], 10, [3, 2, 5]),  # quotas 2.5, 2.5, 5: the tie on .5 goes to the lower id
        ([1, 1, 1], 10, [4, 3, 3]),
        ([1, 1, 1], 2, [1, 1, 0]),
        ([3, 1], 5, [4, 1]),  # quotas 3.75, 1.25
        ([1, 1, 1, 1], 400, [100, 100, 100, 100]),
        ([2, 1, 1], 3, [1, 1, 1]),  # quotas 1.5, .75, .75: the two .75 remainders beat .5
        ([2, 1, 1], 2, [1, 1, 0]),  # quotas 1, .5, .5: the tie on .5 goes to the lower id
        ([0.1, 0.2, 0.3], 6, [1, 2, 3]),
        ([5], 7, [7]),
        ([1, 2], 0, [0, 0]),
    ],
)
def test_capacity_shares_hand_computed(alphas: list[float], n: int, expected: list[int]) -> None:
    assert capacity_shares(alphas, n) == expected


def test_capacity_shares_sum_and_proportional_over_random_cases() -> None:
    rng = np.random.default_rng(0)
    for _ in range(500):
        k = int(rng.integers(1, 8))
        alphas = list(rng.uniform(0.1, 5.0, size=k))
        n = int(rng.integers(0, 500))
        shares = capacity_shares(alphas, n)
        assert sum(shares) == n
        total = sum(Fraction(a) for a in alphas)
        for a, s in zip(alphas, shares, strict=True):
            assert abs(s - n * Fraction(a) / total) < 1


def test_capacity_shares_rejects_bad_alphas() -> None:
    for bad in ([1, 0], [1, -1], [float("nan")], [float("inf")]):
        with pytest.raises(ValueError):
            capacity_shares(bad, 3)


# ---- random deal -----------------------------------------------------------------------------


def test_random_deal_is_exact_and_independent_of_input_order() -> None:
    cells = list(PAPER.cells())
    a = random_deal(cells, [1, 1, 2], np.random.default_rng(3))
    b = random_deal(list(reversed(cells)), [1, 1, 2], np.random.default_rng(3))
    assert a == b
    assert [len(p) for p in a] == capacity_shares([1, 1, 2], 400)
    assert sorted(c for p in a for c in p) == sorted(cells)
    assert random_deal(cells, [1, 1, 2], np.random.default_rng(4)) != a


def test_random_deal_rejects_repeated_cells() -> None:
    with pytest.raises(ValueError):
        random_deal([(0, 0), (0, 0)], [1], np.random.default_rng(0))


# ---- swap_pair -------------------------------------------------------------------------------


def test_swap_pair_hand_computed_strip() -> None:
    # i at x = 0 holds the far cells, j at x = 40 the near ones. Keys: H_i (2,0): 25-15 = 10,
    # (3,0): 35-5 = 30; H_j (0,0): 30, (1,0): 10. Swap 3<->0 (30+30 > 0), then 2<->1
    # (10+10 > 0); then max H_i + max H_j = -10 + -10 < 0.
    r = swap_pair(STRIP, [(2, 0), (3, 0)], [(0, 0), (1, 0)], *ENDS)
    assert r.cells_i == [(0, 0), (1, 0)]
    assert r.cells_j == [(2, 0), (3, 0)]
    assert r.changed
    assert improving_swaps(STRIP, r.cells_i, r.cells_j, *ENDS) == 0


def test_swap_pair_hand_computed_unequal_sizes() -> None:
    # H_i (3,0): 30; H_j (0,0): 30, (1,0): 10, (2,0): -10. One swap 3<->0; then -30 + 10 < 0.
    r = swap_pair(STRIP, [(3, 0)], [(0, 0), (1, 0), (2, 0)], *ENDS)
    assert r.cells_i == [(0, 0)]
    assert r.cells_j == [(1, 0), (2, 0), (3, 0)]
    assert r.changed
    assert improving_swaps(STRIP, r.cells_i, r.cells_j, *ENDS) == 0


def test_swap_pair_no_gain_no_change() -> None:
    r = swap_pair(STRIP, [(0, 0), (1, 0)], [(2, 0), (3, 0)], *ENDS)
    assert not r.changed and (r.cells_i, r.cells_j) == ([(0, 0), (1, 0)], [(2, 0), (3, 0)])
    # Same heap key for both: every key is 0, nothing beats the tolerance.
    r = swap_pair(STRIP, [(3, 0)], [(0, 0)], (20.0, 5.0), (20.0, 5.0))
    assert not r.changed
    # One side empty: nothing to swap.
    assert not swap_pair(STRIP, [], [(0, 0)], *ENDS).changed


def test_swap_pair_rejects_overlap() -> None:
    with pytest.raises(ValueError):
        swap_pair(STRIP, [(0, 0)], [(0, 0), (1, 0)], *ENDS)


def random_case(rng: np.random.Generator) -> tuple[Grid, list[Cell], list[Point], list[float]]:
    grid = Grid(int(rng.integers(3, 15)), int(rng.integers(1, 15)), float(rng.uniform(1, 20)))
    allc = list(grid.cells())
    keep = rng.random(len(allc)) < rng.uniform(0.3, 1.0)
    cells = [c for c, k in zip(allc, keep, strict=True) if k] or allc
    n = int(rng.integers(2, 6))
    xy = rng.uniform(0, 1, size=(n, 2)) * [grid.width, grid.height]
    pos = [(float(x), float(y)) for x, y in xy]
    alphas = [float(a) for a in rng.choice([1.0, 1.0, 2.0, 0.5, 3.7], size=n)]
    return grid, cells, pos, alphas


def test_swap_pair_preserves_sizes_union_and_is_pair_optimal() -> None:
    rng = np.random.default_rng(11)
    for _ in range(200):
        grid, cells, pos, _ = random_case(rng)
        perm = rng.permutation(len(cells))
        cut = int(rng.integers(0, len(cells) + 1))
        ci = [cells[k] for k in perm[:cut]]
        cj = [cells[k] for k in perm[cut:]]
        qi, qj = pos[0], pos[1]
        r = swap_pair(grid, ci, cj, qi, qj)
        assert len(r.cells_i) == len(ci) and len(r.cells_j) == len(cj)
        assert sorted(r.cells_i + r.cells_j) == sorted(cells)
        assert improving_swaps(grid, r.cells_i, r.cells_j, qi, qj) == 0
        # Pair optimum: i keeps the |C_i| cells with the smallest key d(g, q_i) - d(g, q_j).
        key = np.sort(dists(grid, cells, qi) - dists(grid, cells, qj))
        got = np.sum(dists(grid, r.cells_i, qi) - dists(grid, r.cells_i, qj)) if ci else 0.0
        assert got == pytest.approx(np.sum(key[: len(ci)]), abs=1e-6)
        # Running it again changes nothing.
        assert not swap_pair(grid, r.cells_i, r.cells_j, qi, qj).changed


# ---- the reference partition -----------------------------------------------------------------


def test_ccvt_partition_leaves_no_improving_swap_brute_force() -> None:
    rng = np.random.default_rng(2024)
    for seed in range(150):
        grid, cells, pos, alphas = random_case(rng)
        if len(set(pos)) < len(pos):
            continue
        parts = ccvt_partition(grid, cells, pos, alphas, np.random.default_rng(seed))
        assert [len(p) for p in parts] == capacity_shares(alphas, len(cells))
        assert sorted(c for p in parts for c in p) == sorted(cells)
        for i, j in combinations(range(len(parts)), 2):
            assert improving_swaps(grid, parts[i], parts[j], pos[i], pos[j]) == 0, (seed, i, j)


def test_ccvt_partition_equal_capacities_at_quadrant_centroids_is_the_quadrants() -> None:
    pos = [(50.0, 50.0), (150.0, 50.0), (50.0, 150.0), (150.0, 150.0)]
    for seed in range(5):
        parts = ccvt_partition(PAPER, PAPER.cells(), pos, [1, 1, 1, 1], np.random.default_rng(seed))
        for k, p in enumerate(parts):
            i0, j0 = 10 * (k % 2), 10 * (k // 2)
            assert p == sorted((i, j) for i in range(i0, i0 + 10) for j in range(j0, j0 + 10))


def test_ccvt_partition_capacity_overrides_voronoi() -> None:
    # Two robots at the lower-left corner and at the right edge; alphas 3:1 give 300 and 100 cells
    # though robot 1's Voronoi cell is far smaller. The boundary follows the key's level set.
    pos = [(0.0, 0.0), (200.0, 100.0)]
    parts = ccvt_partition(PAPER, PAPER.cells(), pos, [3, 1], np.random.default_rng(0))
    assert [len(p) for p in parts] == [300, 100]
    assert improving_swaps(PAPER, parts[0], parts[1], *pos) == 0


def test_pairwise_stable_is_not_optimal_and_every_pair_untangles_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Robots at x = 5, 15, 25 hold the cells at 25, 15, 5: a 3-cycle. Pairs (0, 1) and (1, 2)
    # gain nothing by a one-for-one swap (20 + 0 = 10 + 10), so a neighbourhood graph that
    # leaves out (0, 2) would keep it; over every pair (0, 2) swaps and the result is optimal.
    grid = Grid(3, 1, 10.0)
    parts = [[(2, 0)], [(1, 0)], [(0, 0)]]
    pos = [(5.0, 5.0), (15.0, 5.0), (25.0, 5.0)]
    for i, j in [(0, 1), (1, 2)]:
        assert not swap_pair(grid, parts[i], parts[j], pos[i], pos[j]).changed
        assert improving_swaps(grid, parts[i], parts[j], pos[i], pos[j]) == 0
    assert improving_swaps(grid, parts[0], parts[2], pos[0], pos[2]) == 1
    calls: list[tuple[int, int]] = []
    real = agents.mdcpp.planning.ccvt_swap._swap_ranks

    def counted(dist: np.ndarray, ri: np.ndarray, rj: np.ndarray, i: int, j: int
                ) -> tuple[np.ndarray, np.ndarray] | None:
        calls.append((i, j))
        return real(dist, ri, rj, i, j)

    monkeypatch.setattr(agents.mdcpp.planning.ccvt_swap, "_swap_ranks", counted)
    assert swap_until_stable(grid, parts, pos) == [[(0, 0)], [(1, 0)], [(2, 0)]]
    # One sweep over the three pairs in lexicographic order swaps (0, 2) only; the second
    # finds no pair to change, and the loop stops after it.
    assert calls == [(0, 2)]


def test_ccvt_partition_is_deterministic() -> None:
    pos = [(0.0, 0.0), (3.0, 4.0), (190.0, 10.0), (100.0, 100.0)]
    cells = list(PAPER.cells())
    a = ccvt_partition(PAPER, cells, pos, [1, 1, 1, 1], np.random.default_rng(5))
    assert a == ccvt_partition(PAPER, cells[::-1], pos, [1, 1, 1, 1], np.random.default_rng(5))
