"""Algorithm 2's pure parts: the random deal and the pairwise heap swap (docs/algorithms.md).

The distributed protocol agent runs these over the radio; :func:`ccvt_partition` runs them
centrally (deal, then pairwise swaps over every pair until no pair changes) and is the oracle
the protocol is tested against. Cells are ``(i, j)`` tuples, positions ``(x, y)`` points, and
distances are Euclidean between a cell's centroid (:meth:`Grid.centroid`) and a position, or on a
grid with blocked cells the length of a shortest free path between them (docs/model.md, "Maps").
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from agents.mdcpp.planning.capacity import capacity_shares
from agents.mdcpp.planning.cells import canonical
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.paths import paths_of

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
    cells: Iterable[Cell], alphas: Sequence[float], rng: np.random.Generator,
    shares: Sequence[int] | None = None,
) -> list[list[Cell]]:
    """Pool ``cells``, shuffle them with ``rng`` and deal them in capacity shares.

    The pool is put in canonical order (:func:`canonical`) before the shuffle, so the deal
    depends only on the set of cells, the alphas and the state of ``rng``, never on the order the
    caller listed the cells in. Robot ``k`` (``alphas[k]``, robots in increasing id order) gets
    the next ``capacity_shares(...)[k]`` cells of the shuffled pool. One ``rng.permutation``
    draw is made. Each part is returned sorted. Given ``shares`` (``balance: predicted``,
    summing to the pool's size), those are the capacities instead.
    """
    pool = canonical(cells)
    if shares is None:
        shares = capacity_shares(alphas, len(pool))
    elif sum(shares) != len(pool) or min(shares, default=0) < 0:
        raise ValueError(f"shares {list(shares)} do not deal {len(pool)} cells")
    perm = rng.permutation(len(pool)).tolist()  # plain ints: no numpy scalar per cell
    parts: list[list[Cell]] = []
    start = 0
    for share in shares:
        parts.append(sorted(pool[p] for p in perm[start : start + share]))
        start += share
    return parts


class _Pool:
    """The cells a swap run works on, as ranks in canonical order, with every robot's distances.

    ``dist[k, r]`` is the distance from the centroid of the cell of rank ``r`` to ``positions[k]``,
    computed once per run (the same ``np.hypot`` of the same differences a per-pair computation
    would make, so the keys are the same floats). Ranks order cells lower-left first, so a rank
    breaks ties exactly as the cell tuple does.
    """

    def __init__(self, grid: Grid, cells: list[Cell], positions: Sequence[Point]) -> None:
        self.cells = cells  # canonical order: rank -> cell
        self.rank = {c: r for r, c in enumerate(cells)}
        self.dist = cell_distances(grid, cells, positions)

    def ranks(self, part: Sequence[Cell]) -> np.ndarray:
        return np.fromiter((self.rank[c] for c in part), dtype=np.intp, count=len(part))

    def part(self, ranks: np.ndarray) -> list[Cell]:
        return [self.cells[int(r)] for r in np.sort(ranks)]


def cell_distances(grid: Grid, cells: list[Cell], positions: Sequence[Point]) -> np.ndarray:
    """``(len(positions), len(cells))``: from each position to each cell's centroid, straight
    on an open grid, along a shortest free path on a grid with blocked cells."""
    q = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not cells:
        return np.zeros((len(q), 0))
    if grid.blocked:
        pm = paths_of(grid)
        idx = pm.indices(cells)
        return np.stack([pm.point_row((float(x), float(y)))[idx] for x, y in q])
    g = grid.centroids(cells)
    return np.hypot(g[None, :, 0] - q[:, None, 0], g[None, :, 1] - q[:, None, 1])


def _swap_ranks(
    dist: np.ndarray, ri: np.ndarray, rj: np.ndarray, i: int, j: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """The heap swap of :func:`swap_pair` on rank arrays; the new ranks, or None if no swap.

    Equivalent to the two heaps, in O(n log n): a swapped cell never reaches the top of its new
    heap before the loop ends (its new key is at most minus the old top of the other heap, so
    any sum with it is <= 0), hence the heaps pop each side's cells in the order of one sort by
    key, largest first, lower-left first on equal keys, and the loop makes the ``t`` leading
    swaps whose key sums exceed ``SWAP_TOL`` (the sums never rise along the sorted order).
    """
    if len(ri) == 0 or len(rj) == 0:
        return None
    ki = dist[i, ri] - dist[j, ri]
    kj = dist[j, rj] - dist[i, rj]
    if float(ki.max()) + float(kj.max()) <= SWAP_TOL:
        return None
    oi = np.lexsort((ri, -ki))
    oj = np.lexsort((rj, -kj))
    m = min(len(ri), len(rj))
    gain = ki[oi[:m]] + kj[oj[:m]] > SWAP_TOL
    t = m if gain.all() else int(np.argmin(gain))
    out_i, out_j = oi[:t], oj[:t]
    new_i = np.concatenate([np.delete(ri, out_i), rj[out_j]])
    new_j = np.concatenate([np.delete(rj, out_j), ri[out_i]])
    return new_i, new_j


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
    travel back: the swaps are computed from one sort per side, see :func:`_swap_ranks`.)
    Swaps are one-for-one, so both set sizes are kept.

    Ties between equal keys pop the lower-left cell first (smallest x, then smallest y).
    """
    ci = canonical(cells_i)
    cj = canonical(cells_j)
    if not set(ci).isdisjoint(cj):
        raise ValueError("the two robots' cell sets overlap")
    pool = _Pool(grid, sorted(ci + cj), [q_i, q_j])
    r = _swap_ranks(pool.dist, pool.ranks(ci), pool.ranks(cj), 0, 1)
    if r is None:
        return PairSwap(ci, cj, False)
    return PairSwap(pool.part(r[0]), pool.part(r[1]), True)


def swap_until_stable(
    grid: Grid,
    parts: Sequence[Iterable[Cell]],
    positions: Sequence[Point],
) -> list[list[Cell]]:
    """:func:`swap_until_stable_counted` without the count."""
    return swap_until_stable_counted(grid, parts, positions)[0]


def swap_until_stable_counted(
    grid: Grid,
    parts: Sequence[Iterable[Cell]],
    positions: Sequence[Point],
) -> tuple[list[list[Cell]], int]:
    """Repeat :func:`swap_pair` over every pair ``i < j`` until none changes; the new parts.

    Pairs are visited in lexicographic order in sweeps; the loop stops after the first sweep in
    which no pair changed. It ends because every swap lowers the total distance by more than
    ``SWAP_TOL``. ``positions[k]`` is robot ``k``'s heap key for the whole run, as in one round
    of Algorithm 2. Each part comes back sorted.

    Equivalent, without visiting the pairs one by one: ``gain[i, k]`` is the most robot ``i``'s
    summed distance drops by handing one of its cells to ``k`` (the top of its heap against
    ``k``), kept for every pair and recomputed for the two parts a swap changes, and a pair
    swaps exactly when ``gain[i, j] + gain[j, i] > SWAP_TOL`` (the loop test of
    :func:`swap_pair`, on the same floats). Each sweep finds, row by row, the next pair in
    lexicographic order that would change, so it makes the same swaps in the same order as
    visiting every pair. Distances are computed once, for every cell and robot.

    Also returns the pairwise swap evaluations the sweeps stand for (``n (n - 1) / 2`` a sweep):
    the swap work ``result.json`` reports (``robots[*].swap_pairs``).
    """
    cur = [canonical(p) for p in parts]
    if len(positions) != len(cur):
        raise ValueError("one position per part is needed")
    seen: set[Cell] = set()
    for p in cur:
        if not seen.isdisjoint(p):
            raise ValueError("the parts overlap")
        seen.update(p)
    pool = _Pool(grid, sorted(seen), positions)
    n = len(cur)
    ranks = [pool.ranks(p) for p in cur]
    gain = np.stack([_gains(pool.dist, ranks[k], k) for k in range(n)]) if n else np.zeros((0, 0))
    sweeps = 0
    while True:
        changed = False
        sweeps += 1
        for i in range(n - 1):
            j = i + 1
            while j < n:
                due = np.flatnonzero(gain[i, j:] + gain[j:, i] > SWAP_TOL)
                if len(due) == 0:
                    break
                j += int(due[0])
                r = _swap_ranks(pool.dist, ranks[i], ranks[j], i, j)
                assert r is not None  # the same test on the same floats
                ranks[i], ranks[j] = r
                gain[i] = _gains(pool.dist, ranks[i], i)
                gain[j] = _gains(pool.dist, ranks[j], j)
                changed = True
                j += 1
        if not changed:
            return [pool.part(r) for r in ranks], sweeps * n * (n - 1) // 2


def _gains(dist: np.ndarray, ranks: np.ndarray, i: int) -> np.ndarray:
    """Per robot ``k``, the top key of robot ``i``'s heap against ``k``: the largest
    ``dist[i, g] - dist[k, g]`` over ``i``'s cells ``g`` (``-inf`` if it has none)."""
    if len(ranks) == 0:
        return np.full(len(dist), -np.inf)
    return (dist[i, ranks][None, :] - dist[:, ranks]).max(axis=1)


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
