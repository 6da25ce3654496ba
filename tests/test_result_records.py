"""The run record's derived fields, worked out by hand: distance and busy time of a leg part in
progress at the end, the rounds of Algorithm 2, and the lower bound on the expected time."""

from __future__ import annotations

import math

import pytest
from conftest import run_dict, scenario_dict


def test_distance_and_busy_time_both_count_the_part_in_progress():
    # Two Table 1 robots sweeping the 4 x 4 grid of 10 m cells, jitter 0, stopped at t = 18 s.
    # Robot 1 (v_max 3, v_int 0.1): transit (0,0) -> 5 m short of (5,5), sqrt(50) - 5 m in
    # (sqrt(50) - 5)/3 s, then the target cell (0,0)'s in-cell part at 0.1 m/s, still going at 18.
    t1 = (math.sqrt(50) - 5) / 3
    d1 = (math.sqrt(50) - 5) + 0.1 * (18 - t1)
    # Robot 2 (v_max 2, v_det 0.8): transit to (25,5), sqrt(650) - 5 m at 2 m/s, in-cell 5 m at
    # 0.8 m/s (6.25 s): cell (2,0) is covered at 16.4975 s; then the transit to (3,0), 5 m at
    # 2 m/s, still going at 18.
    t2 = (math.sqrt(650) - 5) / 2 + 5 / 0.8
    d2 = math.sqrt(650) + 2 * (18 - t2)
    assert 0 < 18 - t2 < 2.5  # mid-transit
    r = run_dict(scenario_dict(limits={"max_time_s": 18.0})).result
    assert r["completed"] is False and r["end_time_s"] == 18.0 and r["cells_covered"] == 1
    robots = {x["id"]: x for x in r["robots"]}
    assert robots[1]["distance_m"] == pytest.approx(d1, abs=1e-9)
    assert robots[2]["distance_m"] == pytest.approx(d2, abs=1e-9)
    assert r["total_distance_m"] == pytest.approx(d1 + d2, abs=1e-9)
    assert robots[1]["busy_time_s"] == robots[2]["busy_time_s"] == 18.0
    assert robots[1]["idle_time_s"] == robots[2]["idle_time_s"] == 0.0
