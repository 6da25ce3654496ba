"""MDCPP at scale: a 64 x 64 field with 16 robots plans a pairwise-stable partition and runs to
completion safely (docs/algorithms.md, "Performance")."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from conftest import TABLE1
from test_mdcpp_agent import PARAMS

from agents.mdcpp.planning.capacity import capacity_shares
from agents.mdcpp.planning.ccvt_swap import SWAP_TOL
from agents.mdcpp.planning.offline import offline_plan
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import RobotSpec, TaskInfo
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import validate_scenario

N, ROBOTS = 64, 16


def team() -> list[dict]:
    return [dict(TABLE1[k % 4], id=k + 1) for k in range(ROBOTS)]


def test_offline_partition_of_64x64_for_16_robots_is_pairwise_stable_by_brute_force() -> None:
    # Every pair, every one-for-one exchange (g of i for h of j), checked directly.
    grid = Grid(N, N, 10.0)
    specs = tuple(RobotSpec(id=s["id"], alpha=s["alpha"], v_max=s["v_max"], v_det=s["v_det"],
                            v_int=s["v_int"]) for s in team())
    goals, parts = offline_plan(TaskInfo(grid=grid, team=specs, start=(0.0, 0.0),
                                         params=PARAMS, seed=3), 1.0)
    ids = sorted(goals)
    assert [len(parts[i]) for i in ids] == capacity_shares([1.0] * ROBOTS, N * N - ROBOTS)
    owned = [c for i in ids for c in parts[i]] + list(goals.values())
    assert sorted(owned) == sorted(grid.cells())
    for i, j in combinations(ids, 2):
        qi, qj = np.asarray(grid.centroid(goals[i])), np.asarray(grid.centroid(goals[j]))
        gi, gj = grid.centroids(parts[i]), grid.centroids(parts[j])
        keep = (np.hypot(*(gi - qi).T)[:, None] + np.hypot(*(gj - qj).T)[None, :])
        trade = (np.hypot(*(gi - qj).T)[:, None] + np.hypot(*(gj - qi).T)[None, :])
        assert np.all(keep <= trade + SWAP_TOL), (i, j)


@pytest.mark.slow
def test_64x64_with_16_robots_completes_with_no_violations() -> None:
    data = {
        "name": "scale-64-16", "seed": 0,
        "grid": {"nx": N, "ny": N, "cell": 10.0},
        "targets": {"random": {"count": N * N // 4, "layout": "clustered"}},
        "robots": {"start": [0.0, 0.0], "jitter": 0.5, "team": team()},
        "comm": {"range": "unlimited", "latency": {"model": "constant", "value": 0.05}},
        "algorithm": {"name": "mdcpp", "n0": 2},
    }
    trace: list[dict] = []
    with Simulation(validate_scenario(data, "<test>"), trace=trace.append) as sim:
        r = sim.run().result
    assert r["completed"], r["reason"]
    assert r["cells_covered"] == r["cells_total"] == N * N
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered)) == N * N
