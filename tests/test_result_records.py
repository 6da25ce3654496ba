"""The run record's derived fields, worked out by hand: distance and busy time of a leg part in
progress at the end, the rounds of Algorithm 2, and the lower bound on the expected time."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from conftest import run_dict, scenario_dict

from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

FIG3 = str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml")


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


def rounds_of(result: dict) -> tuple[int, int, int]:
    """MDCPP's rounds, rounds moving cells and cells moved, as result.json reports them."""
    section = result["algorithm"]
    return section["rounds"], section["rounds_moving_cells"], section["cells_moved"]


def replay_rounds(trace: list[dict]) -> tuple[int, int, int]:
    """``rounds``, ``rounds_moving_cells`` and ``cells_moved`` recomputed from the trace alone:
    the first partition gives each robot its share and goal; each committed round's event gives
    each member's share of the pooled cells, and a cell moved if its last owner was another."""
    owner: dict[tuple[int, int], int] = {}
    rounds = moving = moved = 0
    for e in trace:
        if e["type"] != "partition":
            continue
        if e.get("initial"):
            for i, cells in e["cells"].items():
                owner.update({(c[0], c[1]): int(i) for c in cells})
            owner.update({(g[0], g[1]): int(i) for i, g in e["goals"].items()})
            continue
        n = 0
        for i, cells in e["cells"].items():
            for c in cells:
                n += owner.get((c[0], c[1])) != int(i)
                owner[(c[0], c[1])] = int(i)
        rounds, moving, moved = rounds + 1, moving + (n > 0), moved + n
    return rounds, moving, moved


def test_rounds_count_the_cells_that_change_owner():
    # MDCPP, two robots on 4 x 4 cells, jitter 0. The first partition gives robot 2 the bottom
    # half but (1, 0), its goal; robot 1, left with fewer than n0 = 2 cells beyond its leg, starts
    # a round at 48.1 s: robot 2 pools (1,1), (2,0), (2,1), (3,0), (3,1) and robot 1 gets three
    # of them. In the one round after, each member gets back only cells it already had; rounds
    # that would pool nothing are not held ("Nothing to deal", docs/protocol.md).
    trace: list[dict] = []
    r = run_dict(scenario_dict(algorithm={"name": "mdcpp", "max_hops": 1}), trace).result
    assert r["completed"] is True
    parts = [e for e in trace if e["type"] == "partition"]
    first, second = parts[0], parts[1]
    assert sorted(map(tuple, first["cells"]["2"])) == [
        (0, 0), (0, 1), (1, 1), (2, 0), (2, 1), (3, 0), (3, 1)]
    assert second["t"] == pytest.approx(48.105, abs=1e-3)
    assert second["cells"] == {"1": [[2, 1], [3, 0], [3, 1]], "2": [[1, 1], [2, 0]]}
    assert rounds_of(r) == (2, 1, 3)
    assert replay_rounds(trace) == (2, 1, 3)
    assert sum(e["type"] == "nothing_to_deal" for e in trace) > 0
    assert "repartitions" not in r


def test_rounds_on_paper_fig3_seed_7():
    # 24 committed rounds; 16 of them give every pooled cell back to the robot that had it:
    # 8 rounds move 161 cells. Before "Nothing to deal" (docs/protocol.md) 25 more rounds were
    # held that pooled no cell at all; the other 24 and what they moved are unchanged.
    trace: list[dict] = []
    sc = load_scenario(FIG3, ["algorithm.max_hops=1"], seed=7)  # one-hop rounds, as pinned
    r = Simulation(sc, trace=trace.append).run().result
    assert rounds_of(r) == (24, 8, 161)
    assert replay_rounds(trace) == (24, 8, 161)
    online = [e for e in trace if e["type"] == "partition" and not e.get("initial")]
    assert sum(1 for e in online if not any(e["cells"].values())) == 0


def test_one_run_can_beat_the_lower_bound_on_the_expected_time():
    # One robot (Table 1's robot 3: v_max 5, v_det 0.6, v_int 0.08) sweeps the 4 x 4 grid: 14
    # detect cells and 2 target cells of 10 m. The bound charges each cell its mean in-cell time,
    # (c/2) / v * E[1/f] with E[1/f] = ln 3 at jitter 0.5: 5 ln 3 (14 / 0.6 + 2 / 0.08) s. With
    # seed 0 the robot's in-cell factors are fast enough on average that its whole run, travel
    # included, is shorter: the bound holds for the mean over runs, not for each run.
    bound = 5 * math.log(3) * (14 / 0.6 + 2 / 0.08)
    robot = {"id": 1, "alpha": 1.0, "v_max": 5.0, "v_det": 0.6, "v_int": 0.08}
    data = scenario_dict(seed=0)
    data["robots"].update(jitter=0.5, team=[robot])
    trace: list[dict] = []
    r = run_dict(data, trace).result
    assert r["completed"] is True
    assert r["fluid_bound_s"] == pytest.approx(bound, abs=1e-6)
    sensing = sum(e["until"] - e["t"] for e in trace
                  if e["type"] == "move" and e["mode"] in ("detect", "interact"))
    assert sensing < r["coverage_time_s"] < bound
    assert r["ratio_to_fluid_bound"] == pytest.approx(0.908, abs=1e-3)
    # The blind bound adds the transits: 15 of half a cell (5 m at 5 m/s) and the first leg's
    # sqrt(50) - 5 m from (0, 0) to the first centroid, each stretched by ln 3; one robot has no
    # one to share the targets with, so no other term.
    assert r["blind_bound_s"] == pytest.approx(bound + math.log(3) * (14 + math.sqrt(2)),
                                               abs=1e-6)
    # Without jitter every part takes its mean time: sensing alone is the fluid bound, and
    # travel comes on top, so no run can be below it; a boustrophedon moves only to side
    # neighbours, so its time is the blind bound exactly.
    data["robots"]["jitter"] = 0.0
    r0 = run_dict(data).result
    assert r0["fluid_bound_s"] == pytest.approx(5 * (14 / 0.6 + 2 / 0.08), abs=1e-6)
    assert r0["coverage_time_s"] > r0["fluid_bound_s"]
    assert r0["blind_bound_s"] == pytest.approx(5 * (14 / 0.6 + 2 / 0.08) + 14 + math.sqrt(2),
                                                abs=1e-6)
    assert r0["coverage_time_s"] == pytest.approx(r0["blind_bound_s"], abs=1e-6)


def test_trace_lines_are_what_json_dumps_writes(tmp_path):
    # TraceWriter's one C encoder gives json.dumps' compact text, event after event (its
    # circular-reference markers are clean again after each)
    import json

    from mdcpp_sim.output.records import TraceWriter

    events = [
        {"t": 0.1 + 0.2, "type": "move", "robot": 3, "from": [1.5, -2.25e-7], "to": [1e300, 0]},
        {"t": 1, "type": "trace", "robot": 1, "why": "caf\u00e9 \u2713 \"q\"\n", "n": None,
         "flags": [True, False], "nested": {"a": [[1, 2], {"b": []}], "2": 3}},
        {"t": 2.5, "type": "odd", "x": 1e-300, "e": {}},
        {"t": 3.0, "type": "move", "robot": 3, "from": [1.5, 2.0], "to": [1.5, 2.0]},
    ]
    writer = TraceWriter(tmp_path / "trace.jsonl")
    for e in events:
        writer(e)
    for x in (math.inf, -math.inf, math.nan):  # strict JSON: never Infinity or NaN
        with pytest.raises(ValueError, match="not JSON compliant"):
            writer({"t": 4.0, "type": "odd", "x": x})
    writer.close()
    lines = (tmp_path / "trace.jsonl").read_text(encoding="utf-8").splitlines()
    assert lines == [json.dumps(e, separators=(",", ":")) for e in events]
