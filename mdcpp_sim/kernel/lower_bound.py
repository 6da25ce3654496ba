"""Two lower bounds on the expected coverage time (docs/model.md, "The lower bounds").

**The fluid bound** (:func:`fluid_lower_bound`). Ignore travel; split the detect-only cells and
the target cells among the robots fractionally so that the last robot finishes as early as
possible. Robot i covers a cell of mode m in
``(c/2) / v_m,i * E[1/f]``. The bound is the optimum of the linear program

    minimise T  subject to  a_i x_i + b_i y_i <= T,  sum x_i = N_det,  sum y_i = N_int,  x, y >= 0

with ``a_i``, ``b_i`` the mean per-cell times of detecting and interacting. It bounds the
*expected* coverage time: no algorithm's mean over runs can beat it, because a cell's speed factor
is drawn only once its robot has started the cell. A single run can be shorter when its draws are
fast (one robot on few cells, say); with jitter 0 it bounds every run.

The LP is solved exactly, in rational arithmetic on the float ``a_i``, ``b_i``, and rounded
once: at the optimum every robot works until ``T``, the robots relatively fastest at detecting
(smallest ``a_i / b_i``) detect only, the others interact only, and one robot in between splits
its time (``docs/model.md``, "The fluid bound"). This is the optimum HiGHS finds (within its
rounding, about 1e-14 relative; ``tests/test_lower_bound.py``), without importing an LP solver
on every run.

**The blind bound** (:func:`blind_lower_bound`). A robot cannot tell a target cell from an
empty one before it senses it, and every cell after its first costs a robot at least the
transit of half a cell. Robot i's expected time per cell is then
``e_i = tau_i + a_i + q (b_i - a_i)`` (``q`` the share of target cells, ``tau_i`` the transit),
and the team covers the ``N`` cells no sooner, in expectation, than ``N / sum_i 1/e_i``, less
three small terms the derivation names: the first leg (from the start, not a neighbouring
cell), the drift of ``q`` while cells are sensed (an urn: what is left holds more or fewer
targets than ``q``, which a policy could exploit), and a cell a failing robot leaves
half-sensed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import RobotSpec
from mdcpp_sim.kernel.motion import mean_inverse_factor


def fluid_lower_bound(
    team: Sequence[RobotSpec], cell_size: float, detect_cells: int, target_cells: int, jitter: float
) -> float:
    """The least expected time in which ``team`` can sense the given numbers of cells."""
    if detect_cells == 0 and target_cells == 0:
        return 0.0
    stretch = (cell_size / 2) * mean_inverse_factor(jitter)
    a = [Fraction(stretch / r.v_det) for r in team]
    b = [Fraction(stretch / r.v_int) for r in team]
    return float(_optimum(a, b, Fraction(detect_cells), Fraction(target_cells)))


def _optimum(a: list[Fraction], b: list[Fraction], x: Fraction, y: Fraction) -> Fraction:
    """The least ``T`` with ``a_i x_i + b_i y_i <= T``, ``sum x_i = x``, ``sum y_i = y``,
    ``x_i, y_i >= 0``, for ``a_i, b_i > 0`` and ``x + y > 0``.

    A robot that spends the share ``s_i`` of ``T`` detecting does ``s_i T / a_i`` detections and
    ``(1 - s_i) T / b_i`` interactions; the totals are reached soonest when the robots are
    taken in order of ``a_i / b_i`` and the first ones detect, the last ones interact, and the
    robot ``k`` where they meet detects for the share ``theta`` that makes the ratio of the
    totals ``x : y``."""
    if y == 0:
        return x / sum(1 / v for v in a)
    if x == 0:
        return y / sum(1 / v for v in b)
    order = sorted(range(len(a)), key=lambda i: a[i] / b[i])
    detect = Fraction(0)  # sum of 1/a_i of the robots before k (they only detect)
    interact = sum(1 / v for v in b)  # sum of 1/b_i of k and the robots after it
    for k in order:
        interact -= 1 / b[k]
        # x (interact + (1 - theta) / b_k) = y (detect + theta / a_k), solved for theta:
        theta = (x * (interact + 1 / b[k]) - y * detect) / (y / a[k] + x / b[k])
        if theta <= 1:
            return x / (detect + theta / a[k])  # theta >= 0: the robot before had theta > 1
        detect += 1 / a[k]
    raise AssertionError("unreachable: with every robot detecting, theta <= 1")


def blind_lower_bound(team: Sequence[RobotSpec], grid: Grid, target_cells: int, jitter: float,
                      failures: int = 0) -> float:
    """The least expected time in which ``team`` can cover ``grid``'s free cells, of which
    ``target_cells`` hold targets, when no robot knows which before it senses them
    (docs/model.md, "The blind bound"; exact for a uniform layout). ``failures``: the robots
    that failed during the run or were paused at its end (each may leave one cell
    half-sensed)."""
    n = grid.n_cells
    if n == 0:
        return 0.0
    mu = mean_inverse_factor(jitter)
    half = grid.cell / 2
    q = target_cells / n
    tau = [half * mu / r.v_max for r in team]
    a = [half * mu / r.v_det for r in team]
    b = [half * mu / r.v_int for r in team]
    e = [t + x + q * (y - x) for t, x, y in zip(tau, a, b, strict=True)]
    s = sum(1 / v for v in e)
    w = [1 / (v * s) for v in e]  # the weights that make every robot's share of N equal in time
    first = _first_transits(team, grid, mu)
    head_start = sum(wi * max(0.0, t - f) for wi, t, f in zip(w, tau, first, strict=True))
    gamma = [wi * (y - x) for wi, x, y in zip(w, a, b, strict=True)]
    drift = (max(gamma) - min(gamma)) / 2 * urn_drift(n, target_cells)
    cut = failures * max(wi * (t + max(x, y)) for wi, t, x, y in zip(w, tau, a, b, strict=True))
    return max(0.0, n / s - head_start - drift - cut)


def urn_drift(n: int, k: int) -> float:
    """``sum_m E|p_m - k/n|`` over the ``n`` cells sensed one after another, ``p_m`` the share of
    targets among the cells left after ``m`` of ``k`` in ``n`` were sensed at random.

    ``p_m - q = -(H_m - m q) / (n - m)`` with ``H_m`` hypergeometric (``m`` draws of ``k`` in
    ``n``), whose mean absolute deviation has a closed form, ``2 v (n - k - m + v) / n`` times
    ``P(H_m = v)``, ``v = floor(m q) + 1`` (the binomial's, de Moivre's, carried over)."""
    if n < 2 or k in (0, n):
        return 0.0
    lg = [math.lgamma(x + 1) for x in range(n + 1)]  # log x!
    total = 0.0
    for m in range(1, n):
        v = m * k // n + 1
        if v > min(k, m):
            continue
        log_p = lg[k] - lg[v] - lg[k - v] + lg[n - k] - lg[m - v] - lg[n - k - m + v] \
            - lg[n] + lg[m] + lg[n - m]
        total += 2 * v * (n - k - m + v) / n * math.exp(log_p) / (n - m)
    return total


def _first_transits(team: Sequence[RobotSpec], grid: Grid, mu: float) -> list[float]:
    """Each robot's least expected transit to its first cell: from its start to the nearest
    free centroid (a path on a map is no shorter), less the half cell of the in-cell part."""
    centroids: np.ndarray | None = None
    near: dict[tuple[float, float], float] = {}
    out = []
    for r in team:
        d = near.get(r.start)
        if d is None:
            if centroids is None:
                centroids = grid.centroids()
            d = near[r.start] = float(np.hypot(centroids[:, 0] - r.start[0],
                                               centroids[:, 1] - r.start[1]).min())
        out.append(max(0.0, d - grid.cell / 2) * mu / r.v_max)
    return out
