"""The fluid lower bound (docs/model.md, "The lower bound") against hand-solved cases."""

from __future__ import annotations

import math
import random

import pytest

from mdcpp_sim.api.robot import RobotSpec
from mdcpp_sim.kernel.lower_bound import fluid_lower_bound
from mdcpp_sim.kernel.motion import mean_inverse_factor


def spec(i: int, v_det: float, v_int: float) -> RobotSpec:
    return RobotSpec(id=i, alpha=1.0, v_max=1.0, v_det=v_det, v_int=v_int)


def test_two_identical_robots_share_the_work_equally():
    # 14 detect cells at 5 s and 2 target cells at 50 s: 170 s of work, half each.
    team = [spec(1, 1.0, 0.1), spec(2, 1.0, 0.1)]
    assert fluid_lower_bound(team, 10.0, 14, 2, jitter=0.0) == pytest.approx(85.0)
    # jitter 0.5 stretches every cell by E[1/f] = ln 3
    assert fluid_lower_bound(team, 10.0, 14, 2, jitter=0.5) == pytest.approx(85.0 * math.log(3))


def test_rates_add_when_only_one_kind_of_cell():
    # target cells only: 50 s and 25 s per cell; 3 cells at rates 1/50 + 1/25 = 0.06/s -> 50 s
    team = [spec(1, 1.0, 0.1), spec(2, 1.0, 0.2)]
    assert fluid_lower_bound(team, 10.0, 0, 3, jitter=0.0) == pytest.approx(50.0)


def test_specialists_take_their_own_kind():
    # robot 1 detects in 1 s, interacts in 100 s; robot 2 the reverse. 10 of each kind:
    # each takes its own kind, 10 s each, which no split can beat.
    team = [spec(1, 5.0, 0.05), spec(2, 0.05, 5.0)]
    assert fluid_lower_bound(team, 10.0, 10, 10, jitter=0.0) == pytest.approx(10.0)


def test_no_work_no_time():
    assert fluid_lower_bound([spec(1, 1, 1)], 10.0, 0, 0, 0.5) == 0.0


def test_mean_inverse_factor():
    assert mean_inverse_factor(0.0) == 1.0
    assert mean_inverse_factor(0.5) == pytest.approx(math.log(3))
    # E[1/f] = ln((1+j)/(1-j)) / 2j, checked against a midpoint sum
    n = 200_000
    approx = sum(1 / (0.8 + 0.4 * (k + 0.5) / n) for k in range(n)) / n
    assert mean_inverse_factor(0.2) == pytest.approx(approx, rel=1e-9)


def highs_bound(team: list[RobotSpec], cell: float, detect: int, target: int,
                jitter: float) -> float:
    """The same LP solved by HiGHS (``scipy.optimize.linprog``), as the bound once was."""
    import numpy as np
    from scipy.optimize import linprog

    n = len(team)
    stretch = (cell / 2) * mean_inverse_factor(jitter)
    a = np.array([stretch / r.v_det for r in team])
    b = np.array([stretch / r.v_int for r in team])
    cost = np.zeros(2 * n + 1)
    cost[-1] = 1.0
    a_eq = np.zeros((2, 2 * n + 1))
    a_eq[0, :n] = 1.0
    a_eq[1, n : 2 * n] = 1.0
    res = linprog(cost, A_ub=np.hstack([np.diag(a), np.diag(b), -np.ones((n, 1))]),
                  b_ub=np.zeros(n), A_eq=a_eq, b_eq=[detect, target],
                  bounds=[(0, None)] * (2 * n + 1), method="highs")
    assert res.success
    return float(res.x[-1])


@pytest.mark.parametrize("seed", range(200))
def test_the_exact_optimum_is_the_lp_solvers(seed):
    rng = random.Random(seed)
    team = [spec(i + 1, round(rng.uniform(0.05, 5.0), 2), round(rng.uniform(0.02, 2.0), 2))
            for i in range(rng.randint(1, 12))]
    cells = rng.choice([16, 400, 4096, 90000])
    target = rng.choice([0, rng.randint(0, cells), cells])
    cell, jitter = rng.choice([2.5, 10.0]), rng.choice([0.0, 0.3, 0.5])
    assert fluid_lower_bound(team, cell, cells - target, target, jitter) == pytest.approx(
        highs_bound(team, cell, cells - target, target, jitter), rel=1e-12)
