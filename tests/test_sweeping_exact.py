"""Sweeping runs on small grids with jitter 0, against times worked out by hand from docs/model.md.

A leg of length d costs (d - c/2)/v_max of transit (when d > c/2) plus (c/2)/v of sensing, v being
v_int in a target cell and v_det elsewhere. Cells are 10 m, so c/2 = 5 m.
"""

from __future__ import annotations

import math
from itertools import accumulate

import pytest
from conftest import run_dict, scenario_dict

from agents.sweeping import boustrophedon, choose_layout, rectangles, split, sweep_paths
from mdcpp_sim.api.grid import Grid


def covered_order(trace: list[dict]) -> dict[int, list[tuple[tuple[int, int], float]]]:
    out: dict[int, list] = {}
    for e in trace:
        if e["type"] == "covered":
            out.setdefault(e["robot"], []).append((tuple(e["cell"]), e["t"]))
    return out


def test_two_robots_on_4x4():
    # 1 row x 2 columns (tie with 2 x 1 on squareness; fewer rows wins): robot 1 takes
    # columns 0-1, robot 2 columns 2-3. Targets at (0, 0) (robot 1) and (3, 3) (robot 2).
    trace: list[dict] = []
    out = run_dict(scenario_dict(), trace)
    r1_path = [(0, 0), (1, 0), (1, 1), (0, 1), (0, 2), (1, 2), (1, 3), (0, 3)]
    r2_path = [(2, 0), (3, 0), (3, 1), (2, 1), (2, 2), (3, 2), (3, 3), (2, 3)]
    # robot 1 (v_max 3, v_det 1, v_int 0.1): start (0,0) -> (5,5): d = sqrt(50), target cell.
    r1_legs = [(math.sqrt(50) - 5) / 3 + 5 / 0.1] + [5 / 3 + 5 / 1.0] * 7
    # robot 2 (v_max 2, v_det 0.8, v_int 0.12): (0,0) -> (25,5): d = sqrt(650); (3,3) is 7th.
    r2_legs = [(math.sqrt(650) - 5) / 2 + 5 / 0.8] + [5 / 2 + 5 / 0.8] * 7
    r2_legs[6] = 5 / 2 + 5 / 0.12
    order = covered_order(trace)
    for rid, path, legs in ((1, r1_path, r1_legs), (2, r2_path, r2_legs)):
        cells = [c for c, _ in order[rid]]
        times = [t for _, t in order[rid]]
        assert cells == path
        assert times == pytest.approx(list(accumulate(legs)), abs=1e-9)
    r = out.result
    assert r["completed"] is True
    assert r["coverage_time_s"] == pytest.approx(sum(r2_legs), abs=1e-9)
    assert sum(r2_legs) == pytest.approx(113.164215451, abs=1e-9)
    dist = {x["id"]: x["distance_m"] for x in r["robots"]}
    assert dist[1] == pytest.approx(math.sqrt(50) + 70, abs=1e-9)
    assert dist[2] == pytest.approx(math.sqrt(650) + 70, abs=1e-9)
    assert r["total_distance_m"] == pytest.approx(math.sqrt(50) + math.sqrt(650) + 140, abs=1e-8)
    busy = {x["id"]: (x["busy_time_s"], x["idle_time_s"]) for x in r["robots"]}
    assert busy[1][0] == pytest.approx(sum(r1_legs), abs=1e-9)
    assert busy[1][1] == pytest.approx(sum(r2_legs) - sum(r1_legs), abs=1e-9)
    assert busy[2][1] == pytest.approx(0.0, abs=1e-9)
    assert r["cells_covered"] == r["cells_total"] == 16
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}


def test_three_robots_on_6x4_with_start_inside_first_cell():
    # 6 x 4 cells, 3 robots: 1 x 3 rectangles of 2 x 4 cells (3 x 1 would be 6 x 1.33, less square).
    # Start (5, 5) is robot 1's first centroid: d = 0 < c/2, so that leg is all sensing.
    team = [
        {"id": 1, "v_max": 2.0, "v_det": 1.0, "v_int": 0.5},
        {"id": 2, "v_max": 4.0, "v_det": 2.0, "v_int": 0.25},
        {"id": 3, "v_max": 1.0, "v_det": 0.5, "v_int": 0.1},
    ]
    data = scenario_dict(
        grid={"nx": 6, "ny": 4, "cell": 10.0},
        targets={"cells": [[5, 2]]},
        robots={"start": [5.0, 5.0], "jitter": 0.0, "team": team},
    )
    trace: list[dict] = []
    r = run_dict(data, trace).result
    r1 = [5 / 1.0] + [5 / 2 + 5 / 1.0] * 7  # 57.5 s, 70 m
    r2 = [15 / 4 + 5 / 2] + [5 / 4 + 5 / 2] * 7  # 32.5 s, 20 + 70 m
    # robot 3: (5,5) -> (45,5), then (5,0) (5,1) (4,1) (4,2) (5,2)* (5,3) (4,3)
    r3 = [35 / 1 + 5 / 0.5] + [5 / 1 + 5 / 0.5] * 7
    r3[5] = 5 / 1 + 5 / 0.1
    assert (sum(r1), sum(r2), sum(r3)) == pytest.approx((57.5, 32.5, 190.0))
    order = covered_order(trace)
    assert [c for c, _ in order[3]] == [(4, 0), (5, 0), (5, 1), (4, 1), (4, 2), (5, 2), (5, 3),
                                        (4, 3)]
    assert [t for _, t in order[3]] == pytest.approx(list(accumulate(r3)))
    assert [t for _, t in order[1]] == pytest.approx(list(accumulate(r1)))
    assert r["coverage_time_s"] == pytest.approx(190.0, abs=1e-9)
    assert {x["id"]: x["distance_m"] for x in r["robots"]} == pytest.approx(
        {1: 70.0, 2: 90.0, 3: 110.0}
    )
    assert {x["id"]: x["busy_time_s"] for x in r["robots"]} == pytest.approx(
        {1: 57.5, 2: 32.5, 3: 190.0}
    )


@pytest.mark.parametrize(
    ("n", "w", "h", "expected"),
    [(1, 200, 200, (1, 1)), (2, 200, 200, (1, 2)), (4, 200, 200, (2, 2)), (3, 60, 40, (1, 3)),
     (6, 200, 200, (2, 3)), (4, 400, 100, (1, 4)), (2, 100, 400, (2, 1)), (5, 200, 200, (1, 5))],
)
def test_layout_nearest_to_square(n, w, h, expected):
    assert choose_layout(n, w, h) == expected


def test_uneven_split_differs_by_at_most_one():
    assert [len(r) for r in split(10, 3)] == [4, 3, 3]
    assert [list(r) for r in split(5, 2)] == [[0, 1, 2], [3, 4]]
    rects = rectangles(Grid(5, 5, 1.0), 4)
    assert [(list(c), list(r)) for c, r in rects] == [
        ([0, 1, 2], [0, 1, 2]), ([3, 4], [0, 1, 2]), ([0, 1, 2], [3, 4]), ([3, 4], [3, 4])]


def test_paths_partition_the_grid():
    for nx, ny, n in [(20, 20, 4), (7, 5, 3), (9, 4, 6), (3, 3, 9), (11, 13, 4)]:
        grid = Grid(nx, ny, 10.0)
        paths = sweep_paths(grid, list(range(1, n + 1)))
        cells = [c for p in paths.values() for c in p]
        assert sorted(cells) == sorted(grid.cells())
        for p in paths.values():  # boustrophedon: consecutive cells are grid neighbours
            steps = zip(p, p[1:], strict=False)
            assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in steps)


def test_boustrophedon_order():
    assert boustrophedon(range(0, 3), range(0, 2)) == [(0, 0), (1, 0), (2, 0), (2, 1), (1, 1),
                                                       (0, 1)]
