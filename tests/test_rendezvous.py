"""``algorithm.idle: rendezvous``: idle robots go to meet the teammate with the most work left,
predicted along its tour (``docs/protocol.md``, "Idle robots"); and the idle records every MDCPP
run has (``result.json`` ``algorithm.robots[*].searching_s``, ``searching_m``,
``first_contact_s``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import run_dict
from test_mdcpp_agent import PARAMS
from test_mdcpp_protocol import assert_complete_and_safe
from test_rounds_outcome import fig4

from agents.mdcpp.planning.offline import offline_plan
from agents.mdcpp.planning.tour import plan_path
from agents.mdcpp.policies.rendezvous import (
    APPROACH,
    BACK,
    FOLLOW,
    Known,
    Rendezvous,
    arrivals,
    left_at,
    settle_s,
)
from agents.mdcpp.protocol.messages import Malformed, read
from agents.mdcpp.protocol.rounds import Decision, Lock, Rounds
from agents.mdcpp.report import SearchTimes
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import Message, RobotSpec, TaskInfo

SHORT_SEED = 2024  # scenarios/short_range.yaml's study seed


def trial_seed(k: int) -> int:
    """Trial ``k``'s run seed in a study with SHORT_SEED (``docs/studies.md``)."""
    return int(np.random.SeedSequence([SHORT_SEED, k]).generate_state(1)[0])


# --- the records --------------------------------------------------------------------------------


def test_search_times_add_up_each_search_and_time_the_first_contact():
    s = SearchTimes()
    s.on_event("out_of_work", 10.0, 100.0)
    s.on_event("search_start", 12.0, 100.0)
    s.on_event("search_start", 13.0, 103.0)  # said again while searching: no new search
    s.on_event("contact", 30.0, 140.0)
    s.on_event("search_end", 30.0, 140.0)
    s.on_event("out_of_work", 50.0, 150.0)  # a second spell: the first contact stays
    s.on_event("search_start", 51.0, 150.0)
    s.on_event("contact", 55.0, 160.0)
    s.close(70.0, 180.0)  # the run ends while it searches
    assert (s.searching_s, s.searching_m, s.first_contact_s) == (18.0 + 19.0, 40.0 + 30.0, 20.0)
    never = SearchTimes()
    never.on_event("out_of_work", 5.0, 0.0)
    never.close(9.0, 0.0)
    assert never.first_contact_s is None and never.searching_s == 0.0


def spans(trace: list[dict], robot: int, end: float) -> float:
    """The total time of ``robot``'s search_start .. search_end spans in ``trace``."""
    total, start = 0.0, None
    for e in trace:
        if e.get("robot") != robot:
            continue
        if e["type"] == "search_start":
            assert start is None  # one search at a time
            start = e["t"]
        elif e["type"] == "search_end" and start is not None:
            total, start = total + e["t"] - start, None
    return total + (end - start if start is not None else 0.0)


@pytest.mark.parametrize("idle", ["wait", "seek", "rendezvous"])
def test_the_idle_records_are_the_trace_s(idle):
    trace: list[dict] = []
    r = run_dict(fig4(trial_seed(0), f"algorithm.idle={idle}", "comm.range=30"), trace).result
    assert r["completed"]
    end = r["end_time_s"]
    for x, k in zip(r["algorithm"]["robots"], r["robots"], strict=True):
        rid = x["id"]
        assert x["searching_s"] == pytest.approx(spans(trace, rid, end), abs=1e-6)
        mine = [e for e in trace if e.get("robot") == rid]
        out = next((e["t"] for e in mine if e["type"] == "out_of_work"), None)
        contact = next((e["t"] for e in mine if e["type"] == "contact" and out is not None
                        and e["t"] >= out), None)
        want = None if contact is None else contact - out
        assert x["first_contact_s"] == (None if want is None else pytest.approx(want, abs=1e-6))
        spec = next(s for s in r["config"]["robots"]["team"] if s["id"] == rid)
        # searching is moving, at most at 1.5 x v_max (jitter 0.5)
        assert 0.0 <= x["searching_m"] <= 1.5 * spec["v_max"] * x["searching_s"] + 1e-6
        assert x["searching_m"] <= k["distance_m"] + 1e-6
        if idle == "wait":
            assert x["searching_s"] == x["searching_m"] == 0.0
    if idle != "wait":
        assert any(x["searching_s"] > 0 for x in r["algorithm"]["robots"])


# --- the plan, unit by unit -----------------------------------------------------------------

LINE = Grid(nx=6, ny=1, cell=10.0)
SPEC = RobotSpec(id=2, alpha=1.0, v_max=2.0, v_det=1.0, v_int=0.5)
ME = RobotSpec(id=1, alpha=1.0, v_max=3.0, v_det=1.0, v_int=0.5)


def test_a_teammate_s_schedules_along_its_tour():
    k = Known(2, 10.0, (5.0, 5.0), ((1, 0), (2, 0), (4, 0)))
    # each leg: transit to half a cell from the centroid at v_max, then 5 m sensing
    assert arrivals(LINE, SPEC, k) == [10.0 + 2.5 + 5.0, 17.5 + 2.5 + 5.0, 25.0 + 7.5 + 5.0]
    assert arrivals(LINE, SPEC, k, 1.0) == [10.0 + 2.5 + 10.0, 22.5 + 2.5 + 10.0,
                                            35.0 + 7.5 + 10.0]
    times = arrivals(LINE, SPEC, k)
    assert [left_at(times, t) for t in (0.0, 17.5, 20.0, 37.5, 99.0)] == [3, 2, 2, 0, 0]


def test_an_idle_robot_approaches_ahead_of_the_teammate_then_sweeps_back_then_follows():
    rv = Rendezvous(LINE, {1: ME, 2: SPEC}, me=1, reserve=0)
    tour = ((1, 0), (2, 0), (3, 0), (4, 0), (5, 0))
    rv.learn(Known(2, 0.0, (5.0, 5.0), tour))
    here = (55.0, 5.0)  # at cell 5, the tour's last
    # the teammate's earliest leg ends: 7.5, 15, 22.5, 30, 37.5 s; this robot plans at
    # 0.67 x 3 = 2.01 m/s: cell 1 (40 m, 19.9 s) is too far, cell 2 (30 m, 14.93 s) is the
    # earliest it reaches first, with 4 cells (at the latest too) still to do there
    assert rv.meeting(2, 0.0, here) == (1, 4, 4)
    assert rv.next_point(0.0, here, 1.0) == (25.0, 5.0)
    assert rv.chase is not None and (rv.chase.phase, rv.chase.index) == (APPROACH, 1)
    # there (the times only need to leave the teammate work at its latest schedule): back
    # along the tour towards where the teammate was
    assert rv.next_point(1.0, (25.0, 5.0), 1.0) == (15.0, 5.0)
    assert (rv.chase.phase, rv.chase.index) == (BACK, 0)
    assert rv.next_point(2.0, (15.0, 5.0), 1.0) == (5.0, 5.0)  # its known position
    # missed it on the way back: follow the tour from its start
    assert rv.next_point(3.0, (5.0, 5.0), 1.0) == (15.0, 5.0)
    assert (rv.chase.phase, rv.chase.index) == (FOLLOW, 0)
    for t, x in ((4.0, 15.0), (5.0, 25.0), (6.0, 35.0), (7.0, 45.0)):
        assert rv.next_point(t, (x, 5.0), 1.0) == (x + 10.0, 5.0)
    # followed to the end without meeting it: what it knew is stale, and nobody is left
    assert rv.next_point(8.0, (55.0, 5.0), 1.0) is None
    assert rv.stale == {2: 0.0}
    # news of it (newer than the stale knowledge) starts a new chase
    rv.learn(Known(2, 40.0, (25.0, 5.0), ((3, 0), (4, 0), (5, 0), (0, 0))))
    assert rv.next_point(42.0, (55.0, 5.0), 1.0) is not None


def test_nobody_to_meet_when_no_teammate_may_have_work_a_round_would_give_away():
    rv = Rendezvous(LINE, {1: ME, 2: SPEC}, me=1, reserve=1)
    rv.learn(Known(2, 0.0, (5.0, 5.0), ((1, 0), (2, 0), (3, 0))))
    # 3 cells: the leg's and one in reserve stay with it, one is not worth a round
    assert rv.next_point(0.0, (55.0, 5.0), 1.0) is None
    rv.learn(Known(2, 1.0, (5.0, 5.0), ((1, 0), (2, 0), (3, 0), (4, 0), (5, 0))))
    assert rv.next_point(1.0, (55.0, 5.0), 1.0) is not None
    # at the latest (every cell with targets: 2.5 + 10 s a leg) it is done by 63.5 s
    assert rv.next_point(70.0, (55.0, 5.0), 1.0) is None


def test_older_news_of_a_teammate_is_ignored():
    rv = Rendezvous(LINE, {1: ME, 2: SPEC}, me=1, reserve=0)
    new = Known(2, 5.0, (5.0, 5.0), ((1, 0),))
    rv.learn(new)
    rv.learn(Known(2, 4.0, (5.0, 5.0), ((1, 0), (2, 0))))
    rv.learn(Known(1, 9.0, (5.0, 5.0), ((1, 0), (2, 0))))  # about itself: not a teammate
    assert rv.known == {2: new}


# --- two robots that never hear each other unless they move -----------------------------------

CORRIDOR = Grid(nx=40, ny=1, cell=10.0)
PAIR = [{"id": 1, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.5},
        {"id": 2, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.1}]


def first_share(seed: int) -> tuple[dict[int, tuple], dict[int, set]]:
    """Each robot's first tour in the corridor (its goal, then its path from there) and cells,
    from the offline plan at ``seed`` (which does not depend on where the robots start)."""
    team = tuple(RobotSpec(id=s["id"], alpha=s["alpha"], v_max=s["v_max"], v_det=s["v_det"],
                           v_int=s["v_int"]) for s in PAIR)
    goals, shares = offline_plan(TaskInfo(grid=CORRIDOR, team=team, start=(5.0, 5.0),
                                          params=PARAMS, seed=seed), 1.0)
    tours = {i: (goals[i], *plan_path(CORRIDOR, CORRIDOR.centroid(goals[i]),
                                      set(shares[i]) - {goals[i]})) for i in goals}
    return tours, {i: set(t) for i, t in tours.items()}


def pair(idle: str, loss: float = 0.0, seed: int = 1) -> dict:
    """A 400 m x 10 m corridor, range 10 m (one cell), each robot starting at its own goal,
    half the corridor apart; every cell of robot 2's share holds targets (50 s a cell), none of
    robot 1's: robot 1 runs out of work long before robot 2."""
    tours, cells = first_share(seed)
    team = [dict(s, start=list(CORRIDOR.centroid(tours[s["id"]][0]))) for s in PAIR]
    return {"name": "pair", "seed": seed, "grid": {"nx": 40, "ny": 1, "cell": 10.0},
            "targets": {"cells": sorted([list(c) for c in cells[2]])},
            "robots": {"start": [5.0, 5.0], "jitter": 0.0, "team": team},
            "comm": {"range": 10.0, "loss": {"model": "bernoulli", "p": loss}},
            "algorithm": {"name": "mdcpp", "idle": idle}}


def test_waiting_the_two_never_meet():
    trace: list[dict] = []
    r = run_dict(pair("wait"), trace).result
    _, cells = first_share(1)
    assert r["completed"] and r["algorithm"]["rounds"] == 0
    assert [x["cells_covered"] for x in r["robots"]] == [len(cells[1]), len(cells[2])]
    assert r["algorithm"]["robots"][0]["first_contact_s"] is None


def test_rendezvous_meets_the_busy_robot_within_the_bound_and_takes_cells_from_it():
    """The bound (``docs/protocol.md``, "Idle robots"): a teammate that keeps to
    the tour the idle robot knows, never ahead of its earliest schedule, is met before the idle
    robot has driven to the approach cell and back along the tour to the teammate's known
    position: at most ``d(a, p) + 2 L`` (``a`` where it ran out, ``p`` the teammate's known
    position, ``L`` the length of its known tour), at ``v_max`` (jitter 0), plus a discovery
    window (at most 1.52 s here) after each hop (of ``seek_hop_m`` on the way, of half a cell
    along the tour), plus one back-off (at most 1.5 x 10 s)."""
    trace: list[dict] = []
    r = run_dict(pair("rendezvous"), trace).result
    assert_complete_and_safe(r, trace)
    tours, cells = first_share(1)
    mine = [e for e in trace if e.get("robot") == 1]
    out = next(e for e in mine if e["type"] == "out_of_work")
    contact = next(e for e in mine if e["type"] == "contact")
    a = CORRIDOR.centroid(tuple(next(e for e in reversed(trace) if e["type"] == "covered"
                                     and e["robot"] == 1 and e["t"] <= out["t"])["cell"]))
    p = CORRIDOR.centroid(tours[2][0])  # where it starts
    points = [p, *(CORRIDOR.centroid(c) for c in tours[2])]
    length = sum(math.dist(u, v) for u, v in zip(points, points[1:], strict=False))
    # hops of 20 m to the approach cell, then of half a cell (at most) along the tour
    hops = math.ceil((math.dist(a, p) + length) / 20.0) + math.ceil(length / 5.0) + len(
        tours[2]) + 1
    bound = (math.dist(a, p) + 2 * length) / PAIR[0]["v_max"] + hops * 1.52 + 15.0
    assert 0 < contact["t"] - out["t"] <= bound
    assert r["algorithm"]["robots"][0]["first_contact_s"] == pytest.approx(contact["t"] - out["t"])
    # the idle robot took cells of the busy robot's first share and covered them
    covered_by_1 = {tuple(e["cell"]) for e in trace if e["type"] == "covered"
                    and e["robot"] == 1}
    assert covered_by_1 & cells[2]
    assert r["algorithm"]["rounds_moving_cells"] >= 1
    # and the work went faster than with robots that wait
    assert r["coverage_time_s"] < 0.6 * run_dict(pair("wait")).result["coverage_time_s"]


@pytest.mark.parametrize("seed", range(10))
def test_the_pair_under_loss_is_safe_and_meets(seed):
    trace: list[dict] = []
    r = run_dict(pair("rendezvous", loss=0.3, seed=seed), trace).result
    assert_complete_and_safe(r, trace)
    assert r["algorithm"]["robots"][0]["first_contact_s"] is not None
    _, cells = first_share(seed)
    assert {tuple(e["cell"]) for e in trace if e["type"] == "covered"
            and e["robot"] == 1} & cells[2]


# --- short ranges: every run completes, safely ------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("range_m", [10, 20, 30])
def test_rendezvous_completes_every_run_at_short_range_over_50_seeds(range_m):
    """Trials 0-49 of ``scenarios/short_range.yaml``'s rendezvous arm at ``range_m``."""
    for k in range(50):
        trace: list[dict] = []
        r = run_dict(fig4(trial_seed(k), "algorithm.idle=rendezvous", f"comm.range={range_m}"),
                     trace).result
        assert_complete_and_safe(r, trace)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("range_m", [10, 30])
def test_rendezvous_is_safe_under_30_percent_loss(range_m, seed):
    trace: list[dict] = []
    r = run_dict(fig4(trial_seed(seed), "algorithm.idle=rendezvous", f"comm.range={range_m}",
                      "comm.loss={model: bernoulli, p: 0.3}"), trace).result
    assert_complete_and_safe(r, trace)
    assert r["messages"]["dropped"]["loss"] > 0


# --- the replay page --------------------------------------------------------------------------


def test_the_report_page_and_the_replay_know_when_a_robot_searches():
    from mdcpp_sim.output.replay import Replay
    from mdcpp_sim.output.report import run_report_data

    trace: list[dict] = []
    r = run_dict(pair("rendezvous"), trace).result
    data = run_report_data(r, iter(trace))
    spans = {x["id"]: x["search"] for x in data["robots"]}
    starts = [e["t"] for e in trace if e["type"] == "search_start" and e["robot"] == 1]
    ends = [e["t"] for e in trace if e["type"] == "search_end" and e["robot"] == 1]
    assert spans[1] == [[round(a, 3), round(b, 3)] for a, b in zip(starts, ends, strict=True)]
    assert spans[2] == []
    searching_s = r["algorithm"]["robots"][0]["searching_s"]
    assert sum(b - a for a, b in spans[1]) == pytest.approx(searching_s, abs=0.01)
    replay, seen = Replay(), set()
    for e in trace:
        replay.apply(e)
        if e["type"] == "search_start":
            seen.add(frozenset(replay.searching))
        elif e["type"] == "search_end":
            assert e["robot"] not in replay.searching
    assert seen == {frozenset({1})}


# --- gossip and settling ----------------------------------------------------------------------


def beacon(body_extra: dict) -> Message:
    body = {"rid": [2, 3], "position": [15.0, 5.0], "tour": [[1, 0], [2, 0]], "dead": [],
            "reach": 0.0, **body_extra}
    return Message(src=2, dst=None, seq=1, sent_at=7.5, kind="alive", body=body)


def test_a_beacon_s_gossip_is_read_and_checked():
    team = frozenset({1, 2, 3})
    ok = read(beacon({"mates": [[3, 4.0, [25.0, 5.0], [[2, 0], [3, 0]]]]}), LINE, team, 1)
    assert ok.mates == ((3, 4.0, (25.0, 5.0), ((2, 0), (3, 0))),)
    for bad in ([[9, 4.0, [25.0, 5.0], []]],  # not a teammate
                [[3, -1.0, [25.0, 5.0], []]],  # a time before the run
                [[3, 4.0, [25.0, 5.0], [[7, 0]]]],  # a cell outside the grid
                [[3, 4.0, [25.0], []]],  # not a position
                "everyone"):
        with pytest.raises(Malformed):
            read(beacon({"mates": bad}), LINE, team, 1)


def test_gossip_relays_only_teammates_out_of_earshot_and_never_the_first_tours():
    rv = Rendezvous(LINE, {1: ME, 2: SPEC, 3: SPEC}, me=1, reserve=0)
    rv.learn(Known(2, 0.0, (5.0, 5.0), ((1, 0),)))  # a first tour: everyone knows it
    assert rv.gossip(100.0, 20.0) == {"mates": []}
    rv.learn(Known(2, 50.0, (15.0, 5.0), ((1, 0), (2, 0))))
    rv.learn(Known(3, 60.0, (35.0, 5.0), ((3, 0),)))
    rv.direct[3] = 90.0  # robot 3 was heard itself 10 s ago: its listeners hear it too
    assert rv.gossip(100.0, 20.0) == {"mates": [[2, 50.0, [15.0, 5.0], [[1, 0], [2, 0]]]]}
    rv.direct[2] = 95.0
    assert rv.gossip(100.0, 20.0) == {"mates": []}


def test_a_robot_of_a_round_stays_put_until_it_settles():
    rounds = Rounds(in_reach=2)
    assert settle_s(rounds, 1, 10.0, 0.5) == 0.0
    # a prepared member (leader 2) waits for the verdict, up to 10 retry delays
    rounds.lock = Lock((2, 1), 2, frozenset(), frozenset(), (5.0, 5.0), share=[(1, 0)],
                       prepared_at=8.0)
    assert settle_s(rounds, 1, 10.0, 0.5) == pytest.approx(3.0)
    assert settle_s(rounds, 1, 14.0, 0.5) == 0.0
    rounds.lock = None
    # a leader that committed waits for its members' done, 10 repeats at most
    dec = Decision(shares={1: [], 3: [(2, 0)]}, positions={}, verdict="commit", tries=4)
    rounds.decisions[(1, 5)] = dec
    assert settle_s(rounds, 1, 10.0, 0.5) == pytest.approx(3.0)
    dec.confirmed.add(3)
    assert settle_s(rounds, 1, 10.0, 0.5) == 0.0
