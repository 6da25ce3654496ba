"""Beyond the paper: online estimates, predicted finish times, ``algorithm.balance:
predicted`` and ``algorithm.trigger: predicted`` (docs/algorithms.md, "Balance by predicted
finish time")."""

from __future__ import annotations

import math
from itertools import combinations, product

import numpy as np
import pytest
from test_mdcpp_protocol import assert_complete_and_safe, run, small

from agents.mdcpp.params import MdcppParams
from agents.mdcpp.planning.capacity import capacity_shares, predicted_shares
from agents.mdcpp.planning.ccvt_swap import SWAP_TOL, random_deal, swap_until_stable
from agents.mdcpp.planning.estimates import (
    COMMON_LEGS,
    SPREAD_LEGS,
    Estimate,
    Estimates,
    path_s,
    transit_m,
)
from agents.mdcpp.policies.balance import predicted_capacities
from agents.mdcpp.protocol.messages import read
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import Message, RobotSpec
from mdcpp_sim.scenario import ScenarioError, validate_scenario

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


# ---- balance: predicted -----------------------------------------------------------------

HALF = 5.0
# hand-built rounds: (kept, paces, target share, cells pooled) per member, at t = 100
CASES = [
    # Table 1's four robots, equal kept work, equal pools
    ([100, 100, 100, 100], [(1 / 3, 1, 10), (1 / 2, 1.25, 1 / .12), (1 / 5, 1 / .6, 12.5),
                            (1 / 4, 1 / .12, 1 / .06)], [.25, .25, .25, .25], [20, 20, 20, 20]),
    # one robot far behind on what it keeps: it gets nothing
    ([100, 900, 130], [(1 / 3, 1, 10)] * 3, [.1, .4, .2], [10, 40, 5]),
    # a starving robot (pooled nothing) beside a slowed one (paces x2)
    ([100, 160], [(1 / 3, 1, 10), (2 / 3, 2, 20)], [0.5, 0.3], [0, 37]),
    # kept times in the past count from now
    ([20, 100, 250], [(1 / 2, 1.25, 8), (1 / 3, 1, 10), (1 / 4, 2, 16)], [0, 1, .3], [7, 8, 9]),
]


def finishes(now: float, ests: list[Estimate], pooled: list[int], shares: list[int],
             margin: float = 0.0) -> list[float]:
    """Each member's planned finish: its expected finish, and ``margin`` standard deviations
    of its cells' times (a cell holds targets with the pool's share, or not)."""
    n = sum(pooled)
    share = sum(m * e.targets for m, e in zip(pooled, ests, strict=True)) / n
    sd = HALF * math.sqrt(share * (1 - share))
    return [max(now, e.kept) + s * e.per_cell_s(HALF, share)
            + margin * sd * abs(e.paces[2] - e.paces[1]) * math.sqrt(s)
            for e, s in zip(ests, shares, strict=True)]


def compositions(n: int, k: int) -> list[list[int]]:
    """Every way to split ``n`` cells among ``k`` robots."""
    if k == 1:
        return [[n]]
    return [[a, *rest] for a in range(n + 1) for rest in compositions(n - a, k - 1)]


def estimates_of(case) -> list[Estimate]:
    kept, paces, share, _ = case
    return [Estimate(k, k, p, s) for k, p, s in zip(kept, paces, share, strict=True)]


@pytest.mark.parametrize("margin", [0.0, 2.0])
@pytest.mark.parametrize("case", CASES)
def test_predicted_capacities_minimise_the_latest_planned_finish(case, margin):
    """The latest planned finish (expected, plus ``margin`` standard deviations) is the least
    over every split of the pool (brute force), the split is one-cell balanced
    (capacity.predicted_shares), and with no margin the spread of expected finishes is no
    larger than under ``count`` (alpha 1 each)."""
    ests, pooled = estimates_of(case), case[3]
    n, now = sum(pooled), 100.0
    shares = predicted_capacities(now, HALF, pooled, ests, ests, margin)
    assert sum(shares) == n
    f_pred = finishes(now, ests, pooled, shares, margin)
    best = min(max(finishes(now, ests, pooled, s, margin)) for s in compositions(n, len(ests)))
    assert max(f_pred) == pytest.approx(best, rel=1e-12)
    for k, j in product(range(len(ests)), repeat=2):
        if shares[k] > 0 and k != j:
            more = [*shares]
            more[j] += 1
            assert f_pred[k] <= finishes(now, ests, pooled, more, margin)[j] + 1e-9
    if margin == 0:
        f_count = finishes(now, ests, pooled, capacity_shares([1.0] * len(ests), n))
        assert max(f_pred) - min(f_pred) <= max(f_count) - min(f_count)


def test_the_margin_gives_the_last_cells_to_the_sure_member():
    # two members alike on average, 30 s a cell at a target share of 1/4; member 1 always 30 s
    # (detects and interacts alike), member 2 10 s or 90 s (a target); two cells: one each
    # without a margin, both to member 1 with one (30 s + 30 s against 30 s give or take 35 s)
    sure = Estimate(100.0, 100.0, (0.0, 6.0, 6.0), 0.25)
    risky = Estimate(100.0, 100.0, (0.0, 2.0, 18.0), 0.25)
    assert sure.per_cell_s(HALF, 0.25) == risky.per_cell_s(HALF, 0.25) == pytest.approx(30.0)
    pair = [sure, risky]
    assert predicted_capacities(100.0, HALF, [1, 1], pair, pair, 0.0) == [1, 1]
    assert predicted_capacities(100.0, HALF, [1, 1], pair, pair, 2.0) == [2, 0]
    # with many cells the margin (a square root) matters less than the mean: 40 cells split
    # nearly evenly, fewer to the risky member
    shares = predicted_capacities(100.0, HALF, [20, 20], pair, pair, 2.0)
    assert shares[0] > shares[1] >= 15


def test_predicted_shares_ties_go_to_the_lower_index():
    assert predicted_shares([0.0, 0.0], [1.0, 1.0], 3) == [2, 1]
    assert predicted_shares([5.0, 0.0], [1.0, 1.0], 3) == [0, 3]
    assert predicted_shares([], [], 0) == []
    with pytest.raises(ValueError):
        predicted_shares([0.0], [0.0], 1)
    with pytest.raises(ValueError):
        predicted_shares([0.0], [1.0], 1, [-1.0])
    # a spread plans each robot's n-th cell spread * sqrt(n) later: 1 + 3 = 4 against 2
    assert predicted_shares([0.0, 0.0], [1.0, 2.0], 1, [3.0, 0.0]) == [0, 1]


def pair_stable(grid: Grid, parts: list[list], keys: list) -> bool:
    """Brute force: no one-for-one swap between any two parts lowers their summed distance."""
    def d(c, q):
        x, y = grid.centroid(c)
        return math.hypot(x - q[0], y - q[1])
    for i, j in combinations(range(len(parts)), 2):
        for g in parts[i]:
            for h in parts[j]:
                if d(g, keys[i]) + d(h, keys[j]) > d(g, keys[j]) + d(h, keys[i]) + SWAP_TOL:
                    return False
    return True


@pytest.mark.parametrize("case", CASES)
def test_a_predicted_round_is_pairwise_stable_inside_its_capacities(case):
    """The deal in predicted capacities, then Algorithm 2's swaps, unchanged: every member gets
    exactly its capacity and no pair has an improving swap (brute force)."""
    grid = Grid(12, 12, 10.0)
    ests, pooled = estimates_of(case), case[3]
    rng = np.random.default_rng(7)
    cells = [tuple(int(v) for v in c) for c in rng.permutation(
        [(i, j) for i in range(12) for j in range(12)])[:sum(pooled)]]
    shares = predicted_capacities(100.0, HALF, pooled, ests, ests, 2.0)
    keys = [(15.0 + 20 * k, 10.0 + 25 * (k % 2)) for k in range(len(ests))]
    parts = swap_until_stable(grid, random_deal(cells, [1.0] * len(ests), rng, shares), keys)
    assert [len(p) for p in parts] == shares
    assert sorted(c for p in parts for c in p) == sorted(cells)
    assert pair_stable(grid, parts, keys)


def test_a_member_without_an_estimate_counts_at_its_prior():
    ests = estimates_of(CASES[0])
    prior = Estimate(100.0, 100.0, ests[1].paces, 0.25)
    with_none = predicted_capacities(100.0, HALF, CASES[0][3], [ests[0], None, *ests[2:]],
                                     [ests[0], prior, *ests[2:]], 2.0)
    assert with_none == predicted_capacities(100.0, HALF, CASES[0][3], ests, ests, 2.0)


# ---- the estimate a locked carries --------------------------------------------------------

GOOD = {"kept": 120.0, "finish": 900.5, "paces": [0.3, 1.0, 10], "targets": 0.25}


def locked(estimate) -> Message:
    body = {"rid": [2, 1], "position": [5.0, 5.0], "alpha": 1.0, "cells": [[0, 0]],
            "estimate": estimate}
    return Message(src=2, dst=1, seq=0, sent_at=1.0, kind="locked", body=body)


def test_a_locked_carries_its_senders_estimate():
    m = read(locked(GOOD), GRID, frozenset({1, 2}), 1)
    assert m.estimate == Estimate(120.0, 900.5, (0.3, 1.0, 10.0), 0.25)
    plain = Message(2, 1, 0, 1.0, "locked", {"rid": [2, 1], "position": [5.0, 5.0],
                                             "alpha": 1.0, "cells": []})
    assert read(plain, GRID, frozenset({1, 2}), 1).estimate is None


@pytest.mark.parametrize("bad", [
    None, 3, "soon", [], {}, {**GOOD, "extra": 1}, {k: v for k, v in GOOD.items() if k != "kept"},
    {**GOOD, "kept": -1.0}, {**GOOD, "finish": float("nan")}, {**GOOD, "finish": "late"},
    {**GOOD, "paces": [0.3, 1.0]}, {**GOOD, "paces": [0.3, 0.0, 10]},
    {**GOOD, "paces": [0.3, True, 10]}, {**GOOD, "paces": "fast"}, {**GOOD, "targets": 1.5},
    {**GOOD, "targets": -0.1}, {**GOOD, "kept": float("inf")},
])
def test_a_malformed_estimate_is_dropped_never_raises(bad):
    """The message still reads (a member's locked must reach its leader); the estimate is
    None, so the leader counts that member at its prior."""
    m = read(locked(bad), GRID, frozenset({1, 2}), 1)
    assert m.estimate is None and m.cells == ((0, 0),)


# ---- whole runs ---------------------------------------------------------------------------

PREDICTED = {"balance": "predicted", "trigger": "predicted"}


def predicted(seed: int, **comm) -> dict:
    data = small(seed, **comm)
    data["algorithm"].update(PREDICTED)
    return data


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100))
def test_lossy_reordering_bus_every_predicted_run_completes_safely(seed):
    """test_mdcpp_protocol's 30 %-loss property test with ``balance`` and ``trigger:
    predicted``: every run completes safely."""
    r, trace = run(predicted(seed, loss={"model": "bernoulli", "p": 0.3},
                             latency={"model": "exponential", "min": 0.01, "mean": 0.3}))
    assert_complete_and_safe(r, trace)
    assert r["messages"]["dropped"]["loss"] > 0
    assert r["algorithm"]["rounds"] > 0
    assert r["messages"]["by_kind"]["eta"]["sent"] > 0


def test_a_predicted_run_balances_by_its_estimates_and_records_its_gaps():
    """One small run: it completes safely, robots broadcast etas, some round starts on a gap,
    and the resolved scenario names the settings."""
    r, trace = run(predicted(3))
    assert_complete_and_safe(r, trace)
    assert r["messages"]["by_kind"]["eta"]["sent"] > 0
    assert any(e["type"] == "gap" for e in trace)
    assert "balance" in r["config"]["algorithm"]


def test_the_resolved_scenario_names_every_option_with_its_value():
    dumped = validate_scenario(small(0)).to_dict()["algorithm"]
    assert list(dumped) == list(MdcppParams.model_fields)
    assert (dumped["balance"], dumped["trigger"], dumped["eta_s"]) == ("count", "starve", 30.0)


@pytest.mark.parametrize(("algorithm", "error"), [
    ({"balance": "time"}, "algorithm.balance: must be one of 'count' or 'predicted'"),
    ({"trigger": "gap"}, "algorithm.trigger: must be one of 'starve' or 'predicted'"),
    ({"trigger_gap_s": 0}, "algorithm.trigger_gap_s: must be > 0"),
    ({"trigger": "predicted", "trigger_rearm_s": 120},
     "algorithm.trigger_rearm_s: 120 s must be below"),
    ({"trigger_rearm_s": 50}, "algorithm.trigger_rearm_s: 50 is only used with "
                              "algorithm.trigger: predicted"),
    ({"trigger_interval_s": -1}, "algorithm.trigger_interval_s: must be > 0"),
    ({"eta_s": "often"}, "algorithm.eta_s:"),
    ({"balance": "predicted", "protocol": "pairwise"}, "algorithm.balance: 'predicted' needs"),
    ({"trigger": "predicted", "protocol": "pairwise"}, "algorithm.trigger: 'predicted' needs"),
])
def test_the_predicted_knobs_are_validated(algorithm, error):
    data = small(0)
    data["algorithm"].update(algorithm)
    with pytest.raises(ScenarioError, match=error):
        validate_scenario(data, "x.yaml")
