"""Capacity shares: how many of the cells being dealt each robot gets (docs/algorithms.md).

``algorithm.balance: count`` (the paper's): a robot's share is proportional to its coverage
capability alpha, rounded by the largest remainder method so that the shares sum exactly to
the number of cells dealt. ``balance: predicted``: shares that make the robots' predicted
finish times as equal as whole cells allow (:func:`predicted_shares`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from fractions import Fraction


def capacity_shares(alphas: Sequence[float], n_cells: int) -> list[int]:
    """Integer shares of ``n_cells`` proportional to ``alphas`` (largest remainder method).

    Each robot first gets ``floor(n_cells * alpha_k / sum(alpha))``; the cells left over go one
    each to the robots with the largest fractional remainders, ties to the lower index (robots
    are listed in increasing id order, so: the lower robot id). The arithmetic is exact
    (:class:`fractions.Fraction` on the given floats), so equal remainders really tie and the
    result never depends on float rounding.
    """
    if n_cells < 0:
        raise ValueError(f"n_cells must be >= 0, got {n_cells}")
    if not alphas:
        if n_cells:
            raise ValueError("cannot deal cells to no robots")
        return []
    for a in alphas:
        if not (math.isfinite(a) and a > 0):
            raise ValueError(f"alphas must be finite and > 0, got {list(alphas)}")
    fr = [Fraction(a) for a in alphas]
    total = sum(fr)
    quotas = [n_cells * a / total for a in fr]
    shares = [math.floor(q) for q in quotas]
    left = n_cells - sum(shares)
    # Largest remainder first; on equal remainders the lower index first (sorted is stable).
    order = sorted(range(len(fr)), key=lambda k: -(quotas[k] - shares[k]))
    for k in order[:left]:
        shares[k] += 1
    return shares


def predicted_shares(kept: Sequence[float], per_cell: Sequence[float], n_cells: int,
                     spread: Sequence[float] | None = None) -> list[int]:
    """Integer shares of ``n_cells`` that minimise the latest predicted finish time.

    Robot ``k`` finishes what it keeps at ``kept[k]`` and then takes ``per_cell[k]`` seconds a
    cell, so with ``n_k`` cells it finishes at ``F_k = kept[k] + n_k per_cell[k]``, planned
    ``spread[k] sqrt(n_k)`` later (a margin of standard deviations of ``n_k`` cells' times;
    none without ``spread``). Cells are given one at a time, each to the robot that would
    finish it earliest (``F_k`` with ``n_k + 1`` cells least; ties to the lower index, i.e. the
    lower robot id). Each robot's planned finish grows with its cells, so this greedy order is
    optimal for the latest planned finish (an exchange argument: any assignment's ``m``-th
    earliest cell completion is no earlier than the greedy's), and it leaves the shares
    *one-cell balanced*: for every ``k`` with ``n_k > 0`` and every ``j``, ``F_k`` is no
    later than ``F_j`` with ``n_j + 1`` cells (moving a cell from ``k`` to ``j`` would not
    lower the later of their finishes).
    """
    if n_cells < 0:
        raise ValueError(f"n_cells must be >= 0, got {n_cells}")
    spread = [0.0] * len(per_cell) if spread is None else list(spread)
    if not len(kept) == len(per_cell) == len(spread):
        raise ValueError("one kept time and one spread per per-cell time are needed")
    if not per_cell:
        if n_cells:
            raise ValueError("cannot deal cells to no robots")
        return []
    for x in (*kept, *per_cell, *spread):
        if not math.isfinite(x):
            raise ValueError(f"times must be finite, got {list(kept)}, {list(per_cell)}, "
                             f"{spread}")
    if any(e <= 0 for e in per_cell) or any(s < 0 for s in spread):
        raise ValueError(f"per-cell times must be > 0 and spreads >= 0, got {list(per_cell)}, "
                         f"{spread}")

    def finish(i: int, n: int) -> float:
        return kept[i] + n * per_cell[i] + spread[i] * math.sqrt(n)

    shares = [0] * len(per_cell)
    heap = [(finish(i, 1), i) for i in range(len(per_cell))]
    heapq.heapify(heap)
    for _ in range(n_cells):
        _, i = heapq.heappop(heap)
        shares[i] += 1
        heapq.heappush(heap, (finish(i, shares[i] + 1), i))
    return shares
