"""Scheduled team events: robots that fail, pause, slow down or join mid-run.

Exact times from hand calculations on a one-robot sweep, invariants on every trace event of
MDCPP runs (bodies never jump, never move while paused or after failing, a joiner never moves
before it joins), and every bad event is an exit-2 error naming the entry. Semantics:
docs/model.md, "Team events".
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import TABLE1, run_dict, scenario_dict

from mdcpp_sim.errors import InputError
from mdcpp_sim.scenario import load_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.yaml"

# One robot sweeping 3 x 1 cells of 10 m from (0, 0), no targets, no jitter: leg 1 is 2.0711 m
# of transit at 5 m/s (0.41421 s) and 5 m in-cell at 1 m/s (5 s); legs 2 and 3 are 5 m of
# transit (1 s) and 5 m in-cell (5 s). Coverage time 0.41421 + 5 + 6 + 6 = 17.41421 s.
LINE = scenario_dict(
    grid={"nx": 3, "ny": 1, "cell": 10.0}, targets={"cells": []},
    robots={"start": [0.0, 0.0], "jitter": 0.0,
            "team": [{"id": 1, "v_max": 5.0, "v_det": 1.0, "v_int": 0.5}]})
LEG1 = math.sqrt(50) - 5


def line(*events: dict, team: list | None = None) -> dict:
    data = json.loads(json.dumps(LINE))
    data["events"] = list(events)
    if team is not None:
        data["robots"]["team"] = team
    return data


def test_a_one_robot_sweep_without_events_takes_the_hand_computed_time():
    assert run_dict(line()).result["coverage_time_s"] == pytest.approx(LEG1 / 5 + 17, abs=1e-9)


def test_a_pause_mid_part_adds_exactly_its_length_and_the_robot_stands_still():
    trace: list[dict] = []
    r = run_dict(line({"t": 3, "robot": 1, "do": "pause", "until": 10}), trace).result
    assert r["completed"]
    assert r["coverage_time_s"] == pytest.approx(LEG1 / 5 + 17 + 7, abs=1e-9)
    assert r["robots"][0]["busy_time_s"] == pytest.approx(LEG1 / 5 + 17, abs=1e-9)
    assert r["robots"][0]["distance_m"] == pytest.approx(LEG1 + 5 + 10 + 10, abs=1e-9)
    paused = [e for e in trace if e["type"] == "move" and e["mode"] == "paused"]
    assert len(paused) == 1 and paused[0]["t"] == 3 and paused[0]["until"] == 10
    assert paused[0]["from"] == paused[0]["to"]
    assert [e for e in trace if e["type"] == "paused"] == [
        {"t": 3, "type": "paused", "robot": 1, "until": 10.0}]


def test_a_slow_event_slows_the_parts_that_start_after_it():
    r = run_dict(line({"t": 3, "robot": 1, "do": "slow", "factor": 0.5})).result
    # leg 1's in-cell part was under way: it keeps its speed; legs 2 and 3 take 2 s + 10 s
    assert r["coverage_time_s"] == pytest.approx(LEG1 / 5 + 5 + 12 + 12, abs=1e-9)


def test_a_joiner_under_sweeping_covers_nothing_and_changes_nothing():
    team = [{"id": 1, "v_max": 5.0, "v_det": 1.0, "v_int": 0.5},
            {"id": 2, "v_max": 5.0, "v_det": 1.0, "v_int": 0.5}]
    trace: list[dict] = []
    r = run_dict(line({"t": 2, "robot": 2, "do": "join", "start": [30.0, 10.0]}, team=team),
                 trace).result
    assert r["coverage_time_s"] == pytest.approx(LEG1 / 5 + 17, abs=1e-9)
    assert [x["cells_covered"] for x in r["robots"]] == [3, 0]
    assert [e for e in trace if e["type"] == "joined"] == [
        {"t": 2, "type": "joined", "robot": 2, "at": [30.0, 10.0]}]
    assert r["config"]["events"] == [{"t": 2.0, "robot": 2, "do": "join", "start": [30.0, 10.0]}]


def test_no_events_resolve_to_an_empty_list():
    assert validate_scenario(line(), "x").to_dict()["events"] == []


# --- MDCPP: invariants on every event ------------------------------------------------------


def fig3(*events: dict, **changes) -> dict:
    data = load_scenario(str(FIG3)).to_dict()
    data["events"] = list(events)
    data.update(changes)
    return data


def check_bodies(trace: list[dict], stops: dict[int, float] = (), paused=(), joins=()) -> None:
    """Every robot's moves chain (each starts where the last one left it, at or after its
    end); nothing moves after its robot failed (``stops``), during its pause, before it joined."""
    stops, joins = dict(stops), dict(joins)
    last: dict[int, tuple[float, list[float], list[float], float]] = {}
    for e in trace:
        if e["type"] != "move":
            continue
        rid, t = e["robot"], e["t"]
        assert t <= stops.get(rid, math.inf), e
        assert t >= joins.get(rid, 0.0), e
        for r, a, b in paused:
            if r == rid and a < t < b:
                pytest.fail(f"robot {rid} moved during its pause: {e}")
        if rid in last:
            t0, start, end, until = last[rid]
            if t < until:  # a cut: the robot stops on the segment of the part it cut
                s = (t - t0) / (until - t0)
                here = [start[k] + s * (end[k] - start[k]) for k in (0, 1)]
                assert e["from"] == pytest.approx(here, abs=1e-6), e
            else:
                assert e["from"] == pytest.approx(end, abs=1e-9), e
        last[rid] = (t, e["from"], e["to"], e["until"])


def test_a_failure_stops_the_robot_where_it_is_and_the_run_with_its_orphans():
    trace: list[dict] = []
    r = run_dict(fig3({"t": 900, "robot": 3, "do": "fail"}), trace).result
    assert not r["completed"] and r["end_time_s"] == 900
    assert r["reason"].startswith("robot 3 failed at t=900 s (do: fail at t=900 s (scenario "
                                  "event)), leaving ")
    assert r["failures"] == [{"robot": 3, "t": 900.0,
                              "reason": "do: fail at t=900 s (scenario event)"}]
    check_bodies(trace, stops={3: 900})
    three = [e for e in trace if e["type"] == "move" and e["robot"] == 3]
    assert three[-1]["t"] == 900 and three[-1]["from"] == three[-1]["to"]  # the stop


@pytest.mark.parametrize("protocol", ["pooled", "pairwise"])
@pytest.mark.parametrize("seed", range(6))
def test_mdcpp_with_pauses_slowdowns_and_a_joiner_completes_with_every_cell_once(seed, protocol):
    events = [{"t": 400, "robot": 1, "do": "pause", "until": 700},
              {"t": 1200, "robot": 2, "do": "slow", "factor": 0.4},
              {"t": 300, "robot": 4, "do": "join", "start": [100.0, 100.0]}]
    trace: list[dict] = []
    data = fig3(*events, seed=seed)
    data["algorithm"]["protocol"] = protocol
    r = run_dict(data, trace).result
    assert r["completed"], r["reason"]
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    assert r["robots"][3]["cells_covered"] > 0  # the joiner obtained cells by the protocol
    check_bodies(trace, paused=[(1, 400, 700)], joins={4: 300})
    initial = next(e for e in trace if e["type"] == "partition" and e.get("initial"))
    assert initial["members"] == [1, 2, 3]
    assert not [e for e in trace if e["type"] == "covered" and e["robot"] == 1
                and 400 < e["t"] < 700]


@pytest.mark.parametrize("seed", range(3))
def test_team_events_on_a_map_keep_every_robot_on_free_cells(seed):
    """On the warehouse map: pauses cut transits along free paths, slowed robots and a joiner
    still cover each free cell once, and no move crosses a shelf."""
    from test_maps import check_run, run

    events = ["events=[{t: 300, robot: 1, do: pause, until: 650},"
              " {t: 800, robot: 2, do: slow, factor: 0.5}, {t: 400, robot: 4, do: join}]"]
    sc = load_scenario(ROOT / "scenarios" / "maps_warehouse.yaml", [f"seed={seed}", *events])
    r, trace = run(sc)
    check_run(sc, r, trace)
    check_bodies(trace, paused=[(1, 300, 650)], joins={4: 400})
    assert r["robots"][3]["cells_covered"] > 0


@pytest.mark.slow
def test_a_joiner_shortens_the_mean_coverage_time():
    """The property, over 20 seeds: a fifth robot joining at 1500 s helps on average."""
    team = [*TABLE1, {"id": 5, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.10}]

    def mean(events: list[dict], robots: list[dict]) -> float:
        times = []
        for seed in range(20):
            data = fig3(*events, seed=seed)
            data["robots"]["team"] = robots
            r = run_dict(data).result
            assert r["completed"], r["reason"]
            times.append(r["coverage_time_s"])
        return sum(times) / len(times)

    without = mean([], TABLE1)
    joined = mean([{"t": 1500, "robot": 5, "do": "join", "start": [0.0, 0.0]}], team)
    assert joined < without


# --- bad events ------------------------------------------------------------------------------

BAD = [
    ([{"t": 1, "robot": 9, "do": "fail"}], "events[0].robot: no robot with id 9 in the team"),
    ([{"t": -1, "robot": 1, "do": "fail"}], "events[0]: t = -1.0: the time must be"),
    ([{"t": 1, "robot": 1, "do": "slow", "factor": 0}], "events[0]: factor = 0.0: it must be"),
    ([{"t": 1, "robot": 1, "do": "slow"}], "events[0]: do: slow needs 'factor'"),
    ([{"t": 1, "robot": 1, "do": "fail", "until": 3}], "'until' is not used by do: fail"),
    ([{"t": 5, "robot": 1, "do": "pause", "until": 5}], "until = 5.0: it must be a finite time"),
    ([{"t": 0, "robot": 2, "do": "join"}], "a join at t = 0 is a robot of the offline team"),
    ([{"t": 2, "robot": 2, "do": "slow", "factor": 2}, {"t": 5, "robot": 2, "do": "join"}],
     "events[1]: robot 2 joins at t = 5, but an earlier event says it is already in the team"),
    ([{"t": 1, "robot": 1, "do": "pause", "until": 9},
      {"t": 4, "robot": 1, "do": "pause", "until": 6}],
     "events[1]: robot 1 is paused until t = 9 (pauses may not overlap"),
    ([{"t": 1, "robot": 1, "do": "fail"}, {"t": 4, "robot": 1, "do": "slow", "factor": 2}],
     "events[1]: robot 1 has already failed"),
    ([{"t": 1, "robot": 1, "do": "fail"}, {"t": 1, "robot": 1, "do": "slow", "factor": 2}],
     "robot 1 has two events at t = 1"),
    ([{"t": 1, "robot": 1, "do": "fail"}, {"t": 2, "robot": 2, "do": "fail"}],
     "events: every robot fails: nobody would be left"),
    ([{"t": 1, "robot": 1, "do": "join"}, {"t": 2, "robot": 2, "do": "join"}],
     "events: every robot joins later"),
    ([{"t": 1, "robot": 2, "do": "join", "start": [99.0, 0.0]}],
     "events[0].start: (99.0, 0.0) is outside E0"),
    ([{"t": 1, "robot": 1, "do": "explode"}], "events[0].do: must be one of 'fail', 'slow'"),
]


@pytest.mark.parametrize(("events", "message"), BAD, ids=[m for _, m in BAD])
def test_every_bad_event_is_an_error_naming_the_entry(events, message):
    with pytest.raises(InputError) as e:
        validate_scenario(scenario_dict(events=events), "bad.yaml")
    assert message in str(e.value)


def test_a_joiner_may_not_start_inside_an_obstacle():
    data = scenario_dict(events=[{"t": 1, "robot": 2, "do": "join", "start": [15.0, 15.0]}])
    data["grid"]["blocked"] = [[1, 1]]
    with pytest.raises(InputError, match=r"events\[0\]\.start: \(15.0, 15.0\) is inside a "
                                         r"blocked cell"):
        validate_scenario(data, "bad.yaml")


def test_a_bad_event_on_the_command_line_is_exit_2_without_a_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mdcpp_sim.cli", "run", str(FIG3), "--out", str(tmp_path / "o"),
         "--set", "events=[{t: 900, robot: 7, do: fail}]"],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "events[0].robot: no robot with id 7 in the team" in proc.stderr
    assert "Traceback" not in proc.stderr
