"""Algorithm 2's pure parts: the random deal and the pairwise heap swap (docs/algorithms.md).

The distributed protocol agent runs these over the radio; :func:`ccvt_partition` runs them
centrally (deal, then pairwise swaps over every pair until no pair changes) and is the oracle
the protocol is tested against. Cells are ``(i, j)`` tuples, positions ``(x, y)`` points, and
distances are Euclidean between a cell's centroid (:meth:`Grid.centroid`) and a position.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from agents.mdcpp.capacity import capacity_shares
from agents.mdcpp.cells import canonical
from mdcpp_sim.api.grid import Cell, Grid, Point

SWAP_TOL = 1e-9
"""A swap is made only if it lowers the summed distance by more than this (metres)."""


@dataclass(frozen=True)
class PairSwap:
    """The outcome of :func:`swap_pair`: the pair's new cell sets (sorted), and whether any
    cell changed hands."""

    cells_i: list[Cell]
    cells_j: list[Cell]
    changed: bool


def random_deal(
    cells: Iterable[Cell], alphas: Sequence[float], rng: np.random.Generator
) -> list[list[Cell]]:
    """Pool ``cells``, shuffle them with ``rng`` and deal them in capacity shares.

    The pool is put in canonical order (:func:`canonical`) before the shuffle, so the deal
    depends only on the set of cells, the alphas and the state of ``rng``, never on the order the
    caller listed the cells in. Robot ``k`` (``alphas[k]``, robots in increasing id order) gets
    the next ``capacity_shares(...)[k]`` cells of the shuffled pool. One ``rng.permutation``
    draw is made. Each part is returned sorted.
    """
    pool = canonical(cells)
    shares = capacity_shares(alphas, len(pool))
    perm = rng.permutation(len(pool))
    parts: list[list[Cell]] = []
    start = 0
    for share in shares:
        parts.append(sorted(pool[int(p)] for p in perm[start : start + share]))
        start += share
    return parts


def _dist(grid: Grid, cells: Sequence[Cell], q: Point) -> np.ndarray:
    """Distances from the centroids of ``cells`` to the point ``q``."""
    g = grid.centroids(cells)
    if len(g) == 0:
        return np.zeros(0)
    return np.hypot(g[:, 0] - q[0], g[:, 1] - q[1])


def swap_pair(
    grid: Grid,
    cells_i: Iterable[Cell],
    cells_j: Iterable[Cell],
    q_i: Point,
    q_j: Point,
) -> PairSwap:
    """The swap step of Algorithm 2 for one pair of robots (i, j) with heap keys ``q_i``, ``q_j``.

    ``H_i`` holds the cells ``g`` of ``i`` keyed by ``||g - q_i|| - ||g - q_j||`` (what ``i``'s
    summed distance drops by if ``g`` goes to ``j``), ``H_j`` the cells of ``j`` keyed by
    ``||g - q_j|| - ||g - q_i||``. While ``max(H_i) + max(H_j) > SWAP_TOL`` the two maxima are
    swapped and each is pushed onto its new owner's heap with its new key (the negated old one),
    so the heaps always hold exactly the current sets and the exit test is the pair's optimality
    condition: when the loop ends no one-for-one swap between the pair lowers the summed
    distance by more than ``SWAP_TOL``. Each swap lowers it by more than that, so the loop ends.
    (A swapped cell never rises to the top of its new heap before the loop ends, so cells never
    travel back.) Swaps are one-for-one, so both set sizes are kept.

    Ties between equal keys pop the lower-left cell first (smallest x, then smallest y).
    """
    ci = canonical(cells_i)
    cj = canonical(cells_j)
    if set(ci) & set(cj):
        raise ValueError("the two robots' cell sets overlap")
    if not ci or not cj:
        return PairSwap(ci, cj, False)
    ki = (_dist(grid, ci, q_i) - _dist(grid, ci, q_j)).tolist()
    kj = (_dist(grid, cj, q_j) - _dist(grid, cj, q_i)).tolist()
    # heapq is a min-heap: store negated keys; the cell tuple breaks ties lower-left first.
    hi = [(-k, c) for k, c in zip(ki, ci, strict=True)]
    hj = [(-k, c) for k, c in zip(kj, cj, strict=True)]
    heapq.heapify(hi)
    heapq.heapify(hj)
    changed = False
    while -hi[0][0] - hj[0][0] > SWAP_TOL:
        nki, g = heapq.heappop(hi)
        nkj, h = heapq.heappop(hj)
        # g moves to j: its key there is ||g - q_j|| - ||g - q_i|| = -key_i(g), stored negated.
        heapq.heappush(hj, (-nki, g))
        heapq.heappush(hi, (-nkj, h))
        changed = True
    if not changed:
        return PairSwap(ci, cj, False)
    return PairSwap(sorted(c for _, c in hi), sorted(c for _, c in hj), True)


def swap_until_stable(
    grid: Grid,
    parts: Sequence[Iterable[Cell]],
    positions: Sequence[Point],
) -> list[list[Cell]]:
    """Repeat :func:`swap_pair` over every pair ``i < j`` until none changes; the new parts.

    Pairs are visited in lexicographic order in sweeps; the loop stops after the first sweep in
    which no pair changed. It ends because every swap lowers the total distance by more than
    ``SWAP_TOL``. ``positions[k]`` is robot ``k``'s heap key for the whole run, as in one round
    of Algorithm 2. Each part comes back sorted.
    """
    cur = [canonical(p) for p in parts]
    if len(positions) != len(cur):
        raise ValueError("one position per part is needed")
    seen: set[Cell] = set()
    for p in cur:
        if not seen.isdisjoint(p):
            raise ValueError("the parts overlap")
        seen.update(p)
    pairs = list(combinations(range(len(cur)), 2))
    while True:
        changed = False
        for i, j in pairs:
            r = swap_pair(grid, cur[i], cur[j], positions[i], positions[j])
            if r.changed:
                cur[i], cur[j] = r.cells_i, r.cells_j
                changed = True
        if not changed:
            return cur


def ccvt_partition(
    grid: Grid,
    cells: Iterable[Cell],
    positions: Sequence[Point],
    alphas: Sequence[float],
    rng: np.random.Generator,
) -> list[list[Cell]]:
    """Centralised Algorithm 2, full connectivity: :func:`random_deal`, then swaps to a fixpoint.

    The result is a capacity-constrained Voronoi partition of ``cells`` for the generators
    ``positions``: robot ``k`` owns exactly ``capacity_shares(alphas, n)[k]`` cells and no pair
    has a one-for-one swap that lowers their summed distance by more than ``SWAP_TOL``.
    """
    if len(positions) != len(alphas):
        raise ValueError("one position per alpha is needed")
    parts = random_deal(cells, alphas, rng)
    return swap_until_stable(grid, parts, positions)
