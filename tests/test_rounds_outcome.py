"""No robot blocks for ever (``docs/protocol.md``, "A late outcome"): a prepared member that
cannot hear the outcome looks for someone who knows, a leader owing a verdict goes looking for
its members, and the time each robot spends locked and prepared is in ``result.json``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import TABLE1, run_dict
from test_mdcpp_agent import GRID, LEG_S, PARAMS, TEAM, msg, run_robot

from agents.mdcpp.planning.offline import offline_plan
from mdcpp_sim.api.robot import TaskInfo
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import apply_overrides, read_yaml, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "paper_fig4_base.yaml"
GIVE_UP_S = PARAMS.give_up_s
HOP_M = PARAMS.seek_hop_m


def fig4(seed: int, *overrides: str) -> dict[str, Any]:
    """paper_fig4_base at ``seed`` with ``--set``-style overrides, as plain data."""
    data = read_yaml(BASE) | {"seed": seed}
    apply_overrides(data, list(overrides))
    return data


def run(data: dict[str, Any]) -> tuple[dict, list[dict]]:
    trace: list[dict] = []
    return run_dict(data, trace).result, trace


# --- a late outcome, as first seen ----------------------------------------------------


def test_the_run_that_blocked_for_ever_completes():
    """Robot 2 was prepared in round (1, 52) when it and its leader moved out of range; it
    never heard the abort, kept its frozen cell and stood still from 2,953 s to the 20,000 s
    limit with 399 of 400 cells covered. Now it goes looking once the leader has stopped
    repeating the verdict, finds it, and the run completes."""
    result, trace = run(fig4(3328269970, "comm.range=20", "algorithm.idle=seek",
                             "limits.max_time_s=20000", "algorithm.max_hops=1"))  # the issue's
    assert result["completed"] and result["cells_covered"] == 400
    assert result["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    ev = [e for e in trace if e.get("rid") == [1, 52] and e["robot"] == 2]
    assert [e["type"] for e in ev] == ["lock", "prepared", "search", "unlock"]
    lock, prepared, search, unlock = ev
    assert search["t"] - prepared["t"] >= GIVE_UP_S
    assert search["leader"] == 1 and search["at"] == [5.0, 55.0]
    assert search["route"] == [[45.0, 65.0], [45.0, 145.0]]  # the leader's key, its own goal
    assert unlock["how"] == "abort"
    robot2 = next(r for r in result["algorithm"]["robots"] if r["id"] == 2)
    assert robot2["prepared_s"] >= unlock["t"] - prepared["t"]
    assert robot2["locked_s"] >= unlock["t"] - lock["t"]


# --- one robot driven by hand ----------------------------------------------------------------


def drive_robot_2(inject: list, until: float) -> list:
    """Robot 2 of the two-robot team of ``test_mdcpp_agent``, with messages delivered at given
    times; returns everything it did, in order."""
    return run_robot(inject, until, robot=2)


def to_2(kind: str, body: Any, t: float) -> tuple[float, Any]:
    t_, m = msg(kind, body, t, src=1)
    return t_, type(m)(src=1, dst=2, seq=m.seq, sent_at=m.sent_at, kind=kind, body=body)


LEADER_AT = (55.0, 55.0)  # where robot 1 led the round: robot 2's one clue where to find it


def test_a_prepared_robot_with_nobody_in_reach_moves_towards_the_leader():
    rid = [1, 7]
    lock = to_2("lock", {"rid": rid, "members": [1, 2]}, 7.0)
    prepare = to_2("prepare", {"rid": rid, "cells": [], "position": list(LEADER_AT)}, 7.5)
    log = drive_robot_2([lock, prepare], until=400.0)
    sends = [(e[3], e[4]) for e in log if e[0] == "send"]
    assert ("locked", rid) in [(k, b["rid"]) for k, b in sends]
    assert ("ready", {"rid": rid}) in sends
    covers = [e for e in log if e[0] == "cover"]
    # its goal, then the leg under way at the lock and one reserved cell; then it stands still
    assert [e[1] for e in covers] == [0.0, LEG_S, 2 * LEG_S]
    moves = [e for e in log if e[0] == "move"]
    assert moves, "it never moved"
    assert 7.5 + GIVE_UP_S <= moves[0][1] < 7.5 + GIVE_UP_S + 1.0  # after give_up_s, not before
    # hop by hop (seek_hop_m) in a straight line to where the leader led the round
    here = GRID.centroid(covers[-1][2])
    points = [m[2] for m in moves]
    for p in points:
        if math.dist(here, LEADER_AT) < 1.0:
            break
        d = math.dist(here, LEADER_AT)
        s = min(1.0, HOP_M / d)
        assert p == pytest.approx((here[0] + s * (LEADER_AT[0] - here[0]),
                                   here[1] + s * (LEADER_AT[1] - here[1])), abs=1e-9)
        here = p
    assert LEADER_AT in points
    # then on to its own goal, where it waits (no more moves)
    goals, _ = offline_plan(TaskInfo(grid=GRID, team=TEAM, start=(0.0, 0.0), params=PARAMS,
                                     seed=3), PARAMS.rho_scale)
    home = GRID.centroid(goals[2])
    assert points[-1] == pytest.approx(home, abs=1e-9)
    assert moves[-1][1] < 390.0
    # it covered nothing on the way, and it asked for the outcome all along
    assert len([e for e in log if e[0] == "cover"]) == 3
    asks = [e[1] for e in log if e[0] == "broadcast" and e[2] == "status"]
    assert asks[-1] > 390.0 and len(asks) > 100
    (search,) = [e for e in log if e[0] == "trace" and e[2] == "search"]
    assert search[3]["rid"] == rid and search[3]["leader"] == 1
    assert search[3]["route"] == [list(LEADER_AT), list(home)]


def test_the_outcome_ends_the_search_and_the_robot_takes_up_its_cells_again():
    rid = [1, 7]
    lock = to_2("lock", {"rid": rid, "members": [1, 2]}, 7.0)
    prepare = to_2("prepare", {"rid": rid, "cells": [], "position": list(LEADER_AT)}, 7.5)
    outcome = to_2("outcome", {"rid": rid, "verdict": "abort"}, 150.0)
    log = drive_robot_2([lock, prepare, outcome], until=400.0)
    (unlock,) = [e for e in log if e[0] == "trace" and e[2] == "unlock"]
    assert unlock[1] == 150.0 and unlock[3]["how"] == "abort"
    assert ("send", 150.0, 1, "done", {"rid": rid}) in log
    moves = [e[1] for e in log if e[0] == "move"]
    assert moves and max(moves) < 150.0 + LEG_S  # the hop under way ends, and no more
    assert [e for e in log if e[0] == "cover" and e[1] >= 150.0]  # covering its cells again


def test_a_prepared_robot_that_hears_the_outcome_in_time_never_searches():
    rid = [1, 7]
    lock = to_2("lock", {"rid": rid, "members": [1, 2]}, 7.0)
    prepare = to_2("prepare", {"rid": rid, "cells": [], "position": list(LEADER_AT)}, 7.5)
    outcome = to_2("outcome", {"rid": rid, "verdict": "abort"}, 7.5 + GIVE_UP_S - 1.0)
    log = drive_robot_2([lock, prepare, outcome], until=400.0)
    assert not [e for e in log if e[0] == "move"]
    assert not [e for e in log if e[0] == "trace" and e[2] == "search"]


# --- both sides of a lost hand-over in a whole run ---------------------------------------------


def blacked_out_after_ready(data: dict[str, Any], duration: float) -> tuple[dict, list, list]:
    """Run ``data``; then run it again with the member of its first committed round blacked
    out from just after it said ``ready`` (so it holds its share but misses the verdict, which
    the leader sends when the ``ready`` arrives) for ``duration`` seconds. Both runs are
    identical up to then."""
    _, trace = run(data)
    commit = next(e for e in trace if e["type"] == "partition" and not e.get("initial"))
    member = max(commit["members"])
    prepared = next(e for e in trace if e["type"] == "prepared" and e["robot"] == member
                    and e["rid"] == commit["rid"])
    t0 = prepared["t"] + 0.01  # its ready is on its way (latency 0.05 s)
    data = dict(data, comm=dict(data["comm"], blackouts=[
        {"robot": member, "from": t0, "to": t0 + duration}]))
    result, trace = run(data)
    return result, trace, [commit, member]


def test_a_leader_owing_a_verdict_goes_back_and_both_sides_learn_it():
    data = fig4(5, "limits.handover_bound_s=2000")
    data["robots"]["team"] = [dict(TABLE1[0]), dict(TABLE1[1])]
    result, trace, (commit, member) = blacked_out_after_ready(data, duration=600.0)
    leader, rid = commit["leader"], commit["rid"]
    assert result["completed"]
    assert result["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    mine = [e for e in trace if e.get("rid") == rid]
    (owe,) = [e for e in mine if e["type"] == "owe"]
    assert owe["robot"] == leader and owe["members"] == [member]
    assert owe["t"] - commit["t"] >= GIVE_UP_S
    (search,) = [e for e in mine if e["type"] == "search"]
    assert search["robot"] == member and search["leader"] == leader
    prepared = next(e for e in mine if e["type"] == "prepared" and e["robot"] == member)
    assert search["t"] - prepared["t"] >= GIVE_UP_S
    (unlock,) = [e for e in mine if e["type"] == "unlock" and e["robot"] == member]
    assert unlock["how"] == "commit"
    assert unlock["t"] >= commit["t"] + 600.0  # it could hear nothing before
    robot = next(r for r in result["algorithm"]["robots"] if r["id"] == member)
    assert robot["prepared_s"] >= unlock["t"] - prepared["t"]


# --- locked and prepared time in result.json ---------------------------------------------------


def test_locked_and_prepared_time_add_up_from_the_trace():
    result, trace = run(fig4(11, "comm.range=100"))
    for r in result["algorithm"]["robots"]:
        spans = {"lock": 0.0, "prepared": 0.0}
        since: dict[str, float] = {}
        for e in trace:
            if e.get("robot") != r["id"]:
                continue
            if e["type"] in spans:
                since[e["type"]] = e["t"]
            elif e["type"] == "unlock":
                for k, t in since.items():
                    spans[k] += e["t"] - t
                since = {}
        for k, t in since.items():
            spans[k] += result["end_time_s"] - t
        assert r["locked_s"] == pytest.approx(spans["lock"], abs=1e-6)
        assert r["prepared_s"] == pytest.approx(spans["prepared"], abs=1e-6)
        assert 0 < r["prepared_s"] < r["locked_s"]


def test_sweeping_reports_no_rounds():
    data = fig4(0)
    data["algorithm"] = {"name": "sweeping"}
    with Simulation(validate_scenario(data)) as sim:
        result = sim.run().result
    assert result["algorithm"] == {"name": "sweeping"}
    assert set(result["robots"][0]) == {"id", "distance_m", "cells_covered",
                                        "target_cells_covered", "busy_time_s", "idle_time_s"}


# --- short ranges ----------------------------------------------------------------------------

SHORT = read_yaml(ROOT / "scenarios" / "short_ranges.yaml")


@pytest.mark.slow
@pytest.mark.parametrize(("range_m", "trial"), [
    *((r, k) for r in SHORT["sweep"]["values"] for k in range(8)),
    (10, 78),  # blocked before: a member lost in a round, 371/400 cells at the 20,000 s limit
])
def test_short_ranges_with_seeking_robots_complete(range_m, trial):
    """Trials of ``scenarios/short_ranges.yaml`` (the study runs 50; ``docs/studies.md`` gives
    trial k's seed)."""
    seed = int(np.random.SeedSequence([SHORT["seed"], trial]).generate_state(1)[0])
    result, _ = run(fig4(seed, *SHORT["set"], f"comm.range={range_m}"))
    assert result["completed"], result["reason"]
    assert result["invariants"]["double_covered_cells"] == 0


def drive_robot_1(inject: list, until: float) -> list:
    """Robot 1 (``idle: wait``, the default) of the same team, with messages from robot 2."""
    return run_robot(inject, until)


def test_a_leader_owing_a_verdict_goes_back_where_it_led_then_to_the_members_goal():
    """Robot 2 calls robot 1 to lead, locks, says ready, and is never heard again: robot 1
    commits, repeats the verdict for give_up_s, then (with nothing left to cover, and although
    ``idle: wait``) goes back to where it led the round and on to robot 2's goal, where a
    member that never learnt the outcome waits (no further moves). A ``done``, or a
    ``discover`` from robot 2 (free again, so out of that round), ends it."""
    rid = [2, 1]
    script = [msg("call", {"rid": rid, "members": [1, 2]}, 1.0),
              msg("locked", {"rid": rid, "position": [5.0, 5.0], "alpha": 1.0, "cells": []},
                  1.1),
              msg("ready", {"rid": rid}, 1.2)]
    plain = drive_robot_1(script, until=700.0)
    done = drive_robot_1([*script, msg("done", {"rid": rid}, 1.3)], until=700.0)
    freed = drive_robot_1([*script, msg("discover", {"rid": [2, 9]}, 125.0)], until=700.0)
    trace = [e for e in plain if e[0] == "trace"]
    (lock,) = [e for e in trace if e[2] == "lock"]
    (unlock,) = [e for e in trace if e[2] == "unlock"]
    assert unlock[3]["how"] == "commit"
    goals, _ = offline_plan(TaskInfo(grid=GRID, team=TEAM, start=(0.0, 0.0), params=PARAMS,
                                     seed=3), PARAMS.rho_scale)
    # where it led the round: where its body was at the lock (its heap key); at t = 1 it was on
    # its first leg, to its goal
    led_at = GRID.centroid(goals[1])
    (owe,) = [e for e in trace if e[2] == "owe"]
    assert owe[3] == {"rid": rid, "members": [2],
                      "route": [list(led_at), list(GRID.centroid(goals[2]))]}
    assert owe[1] - unlock[1] >= GIVE_UP_S
    covers = [e[1] for e in plain if e[0] == "cover"]
    moves = [(e[1], e[2]) for e in plain if e[0] == "move"]
    assert moves and moves[0][0] >= max(owe[1], covers[-1] + LEG_S)  # after owe, when idle
    points = [p for _, p in moves]
    assert led_at in points
    assert points[-1] == GRID.centroid(goals[2])  # then robot 2's goal, where it waits
    assert points.index(led_at) < len(points) - 1
    # a member that confirmed (done), or that is heard free again (discover), is owed nothing
    assert not [e for e in done if e[0] == "move"]
    assert not [e for e in done if e[0] == "trace" and e[2] == "owe"]
    assert [e[1] for e in freed if e[0] == "move"] == [moves[0][0]]  # the hop under way


def test_a_prepare_naming_a_point_outside_the_field_cannot_send_the_body_outside():
    rid = [1, 7]
    lock = to_2("lock", {"rid": rid, "members": [1, 2]}, 7.0)
    prepare = to_2("prepare", {"rid": rid, "cells": [], "position": [1.0e6, -5.0]}, 7.5)
    log = drive_robot_2([lock, prepare], until=400.0)  # raises nothing
    (search,) = [e for e in log if e[0] == "trace" and e[2] == "search"]
    assert search[3]["route"][0] == [60.0, 0.0]
    assert all(GRID.contains_point(e[2]) for e in log if e[0] == "move")
