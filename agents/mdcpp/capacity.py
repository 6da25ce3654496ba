"""Capacity shares: how many of the cells being dealt each robot gets (docs/algorithms.md).

A robot's share is proportional to its coverage capability alpha, rounded by the largest
remainder method so that the shares sum exactly to the number of cells dealt.
"""

from __future__ import annotations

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
