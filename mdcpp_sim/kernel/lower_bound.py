"""The fluid lower bound on the expected coverage time (docs/model.md, "The lower bound").

Ignore travel; split the detect-only cells and the target cells among the robots fractionally
so that the last robot finishes as early as possible. Robot i covers a cell of mode m in
``(c/2) / v_m,i * E[1/f]``. The bound is the optimum of the linear program

    minimise T  subject to  a_i x_i + b_i y_i <= T,  sum x_i = N_det,  sum y_i = N_int,  x, y >= 0

with ``a_i``, ``b_i`` the mean per-cell times of detecting and interacting. It bounds the
*expected* coverage time: no algorithm's mean over runs can beat it, because a cell's speed factor
is drawn only once its robot has started the cell. A single run can be shorter when its draws are
fast (one robot on few cells, say); with jitter 0 it bounds every run.

The LP is solved exactly, in rational arithmetic on the float ``a_i``, ``b_i``, and rounded
once: at the optimum every robot works until ``T``, the robots relatively fastest at detecting
(smallest ``a_i / b_i``) detect only, the others interact only, and one robot in between splits
its time (``docs/model.md``, "The lower bound"). This is the optimum HiGHS finds (within its
rounding, about 1e-14 relative; ``tests/test_lower_bound.py``), without importing an LP solver
on every run.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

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
