"""Beyond the paper (issue 17): online estimates, predicted finish times, ``algorithm.balance:
predicted`` and ``algorithm.trigger: predicted`` (docs/algorithms.md, "Balance by predicted
finish time")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.mdcpp.estimates import COMMON_LEGS, SPREAD_LEGS, Estimates, path_s, transit_m
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import RobotSpec

GRID = Grid(20, 20, 10.0)
SPEC = RobotSpec(id=1, alpha=1.0, v_max=3.0, v_det=1.0, v_int=0.10)


# ---- the estimator ----------------------------------------------------------------------


def tour_legs(n: int) -> list[tuple[float, bool]]:
    """A side-neighbour tour's legs (transit ``c/2``) after a first leg of 45 m of transit,
    every fourth cell holding targets: (transit metres, targets)."""
    return [(45.0 if k == 0 else 5.0, k % 4 == 1) for k in range(n)]


def exact_posterior(legs: list[tuple[float, bool]], true: np.ndarray) -> np.ndarray:
    """The posterior mean of the paces from the formula of docs/algorithms.md, written out:
    ``A = L0 + sum u u^T / |u|^2``, ``b = L0 1 + sum u y / |u|^2``, paces ``prior * A^-1 b``."""
    prior = np.array([1 / SPEC.v_max, 1 / SPEC.v_det, 1 / SPEC.v_int])
    p = np.full((3, 3), 1 / 3)
    l0 = COMMON_LEGS * p + SPREAD_LEGS * (np.eye(3) - p)
    a, b = l0.copy(), l0 @ np.ones(3)
    for tm, tg in legs:
        lengths = np.array([tm, 0.0 if tg else 5.0, 5.0 if tg else 0.0])
        u = lengths * prior
        y = float(lengths @ true)  # jitter 0: every part takes its length times its pace
        a += np.outer(u, u) / (u @ u)
        b += u * y / (u @ u)
    return prior * np.linalg.solve(a, b)


@pytest.mark.parametrize(("cells", "tol"), [(10, 0.06), (20, 0.035), (40, 0.021)])
def test_the_estimator_converges_on_a_robot_slowed_to_half_its_speeds(cells, tol):
    """Jitter 0, every speed halved (a ``slow`` by 0.5 the robot is not told of): after 10,
    20 and 40 cells of a side-neighbour tour each pace is within 6 %, 3.5 % and 2.1 % of the
    truth (the formula gives 5.2, 3.1 and 2.0 % at worst), and the estimator's numbers are the
    formula's."""
    true = 2 * np.array([1 / SPEC.v_max, 1 / SPEC.v_det, 1 / SPEC.v_int])
    est = Estimates.of(SPEC, GRID)
    legs = tour_legs(cells)
    for tm, tg in legs:
        lengths = (tm, 0.0 if tg else 5.0, 5.0 if tg else 0.0)
        est.leg(tm, tg, sum(ln * p for ln, p in zip(lengths, true, strict=True)))
    np.testing.assert_allclose(est.paces, exact_posterior(legs, true), rtol=1e-12)
    err = np.abs(np.array(est.paces) / true - 1)
    assert err.max() <= tol
    assert all(s > 0 for s in est.sd)
    assert est.target_share == pytest.approx((cells // 4 + (cells % 4 > 1) + 0.5) / (cells + 1))


def test_a_robot_at_its_mean_speeds_keeps_its_prior_exactly():
    """Jitter 0 and no slowdown: every leg takes its nominal time, the paces stay the prior's."""
    est = Estimates.of(SPEC, GRID)
    for tm, tg in tour_legs(30):
        est.leg(tm, tg, tm / SPEC.v_max + 5.0 / (SPEC.v_int if tg else SPEC.v_det))
    np.testing.assert_allclose(est.paces, [1 / 3, 1.0, 10.0], rtol=1e-12)


def test_a_paused_leg_counts_at_most_clip_times_its_nominal_time():
    est = Estimates.of(SPEC, GRID)
    est.leg(5.0, False, 1e9)  # a pause the robot cannot see
    assert max(np.array(est.paces) / [1 / 3, 1.0, 10.0]) < 10


def test_predicted_path_time_follows_the_model_timing():
    """docs/model.md, "Motion and its cost": transit ``d - c/2`` only when ``d > c/2``; the
    in-cell part ``(c/2) / v`` always."""
    est = Estimates.of(SPEC, GRID)
    assert transit_m(GRID, (5.0, 5.0), (0, 0)) == 0.0
    assert transit_m(GRID, (5.0, 5.0), (1, 0)) == 5.0
    assert transit_m(GRID, (0.0, 0.0), (1, 1)) == pytest.approx(math.hypot(15, 15) - 5)
    p = est.target_share  # 1/2 before any cell
    cell = 5.0 * ((1 - p) * 1.0 + p * 10.0)
    assert path_s(est, GRID, (5.0, 5.0), [(0, 0), (1, 0)]) == pytest.approx(
        cell + 5.0 / 3 + cell)
