"""The fluid lower bound on the expected coverage time (docs/model.md, "The lower bound").

Ignore travel; split the detect-only cells and the target cells among the robots fractionally
so that the last robot finishes as early as possible. Robot i covers a cell of mode m in
``(c/2) / v_m,i * E[1/f]``. The bound is the optimum of the linear program

    minimise T  subject to  a_i x_i + b_i y_i <= T,  sum x_i = N_det,  sum y_i = N_int,  x, y >= 0

with ``a_i``, ``b_i`` the mean per-cell times of detecting and interacting. It bounds the
*expected* coverage time: no algorithm's mean over runs can beat it, because a cell's speed factor
is drawn only once its robot has started the cell. A single run can be shorter when its draws are
fast (one robot on few cells, say); with jitter 0 it bounds every run.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linprog

from mdcpp_sim.api.robot import RobotSpec
from mdcpp_sim.kernel.motion import mean_inverse_factor


def fluid_lower_bound(
    team: Sequence[RobotSpec], cell_size: float, detect_cells: int, target_cells: int, jitter: float
) -> float:
    """The least expected time in which ``team`` can sense the given numbers of cells."""
    if detect_cells == 0 and target_cells == 0:
        return 0.0
    n = len(team)
    stretch = (cell_size / 2) * mean_inverse_factor(jitter)
    a = np.array([stretch / r.v_det for r in team])
    b = np.array([stretch / r.v_int for r in team])
    # variables: x_1..x_n, y_1..y_n, T
    cost = np.zeros(2 * n + 1)
    cost[-1] = 1.0
    a_ub = np.hstack([np.diag(a), np.diag(b), -np.ones((n, 1))])
    a_eq = np.zeros((2, 2 * n + 1))
    a_eq[0, :n] = 1.0
    a_eq[1, n : 2 * n] = 1.0
    res = linprog(
        cost,
        A_ub=a_ub,
        b_ub=np.zeros(n),
        A_eq=a_eq,
        b_eq=[detect_cells, target_cells],
        bounds=[(0, None)] * (2 * n + 1),
        method="highs",
    )
    if not res.success:  # cannot happen for a feasible, bounded LP like this one
        raise RuntimeError(f"lower-bound LP failed: {res.message}")
    return float(res.x[-1])
