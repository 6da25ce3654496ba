"""The fluid lower bound (docs/model.md, "The fluid bound") against hand-solved cases."""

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


def _series_reference(jitter: float) -> float:
    """E[1/f] = sum_k j^2k / (2k + 1), summed exactly in rationals (40 terms)."""
    from fractions import Fraction

    j2 = Fraction(jitter) ** 2
    return float(sum(j2**k / (2 * k + 1) for k in range(40)))


@pytest.mark.parametrize("jitter", [5e-324, 1e-300, 1e-17, 1e-16, 1e-12, 1e-8, 1e-5, 1e-4,
                                    9.99e-4])
def test_the_stretch_is_exact_for_tiny_jitter(jitter):
    """ln((1 + j) / (1 - j)) / 2j loses every digit of j as j -> 0 (0 at 1e-17, 0.555 at
    1e-16): below 1e-3 the stretch is its series, equal to the exact sum."""
    assert mean_inverse_factor(jitter) == _series_reference(jitter)


def test_the_stretch_is_continuous_where_the_series_takes_over():
    below, above = mean_inverse_factor(0.001 * (1 - 1e-15)), mean_inverse_factor(0.001)
    assert below == pytest.approx(above, rel=1e-13)
    assert below == pytest.approx(1 + 1e-6 / 3, rel=1e-12)


@pytest.mark.parametrize("jitter", [1e-17, 1e-16, 1e-12])
def test_the_bound_with_tiny_jitter_is_the_bound_without(jitter):
    """The hand-solved case above (85 s): a jitter too small to move a double gives 85 s too,
    not a ZeroDivisionError (1e-17) or 47.2 s (1e-16)."""
    team = [spec(1, 1.0, 0.1), spec(2, 1.0, 0.1)]
    assert fluid_lower_bound(team, 10.0, 14, 2, jitter=jitter) == 85.0
    assert fluid_lower_bound(team, 10.0, 14, 2, jitter=0.0) == 85.0
    # 1e-4: 85 (1 + j^2/3 + j^4/5), by hand
    assert fluid_lower_bound(team, 10.0, 14, 2, jitter=1e-4) == pytest.approx(
        85.0 * (1 + 1e-8 / 3 + 1e-16 / 5), rel=1e-15)


def test_a_run_with_tiny_jitter_keeps_its_result():
    """A whole run at jitter 1e-17 ends with a result whose bound is the jitter-0 one (it ran
    to the end and then raised ZeroDivisionError, losing the run)."""
    from conftest import TABLE1, run_dict, scenario_dict

    def bound(jitter: float) -> float:
        data = scenario_dict()
        data["robots"] = {"start": [0.0, 0.0], "jitter": jitter, "team": TABLE1[:2]}
        return run_dict(data).result["fluid_bound_s"]

    assert bound(1e-17) == bound(0.0)
