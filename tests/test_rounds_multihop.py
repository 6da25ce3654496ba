"""Multi-hop rounds (``algorithm.max_hops``, docs/protocol.md "Multi-hop rounds"): a round spans
the trigger's component of the communication graph, its messages relayed hop by hop through the
router; the partition it commits is Algorithm 1's; it is safe under loss, reordering and a relay
that goes silent mid-round; ``max_hops: 1`` is the one-hop protocol, unchanged."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import TABLE1
from test_mdcpp_protocol import assert_complete_and_safe, check_locks, check_round, run, small

from agents.mdcpp.planning.ccvt_swap import ccvt_partition
from agents.mdcpp.protocol.messages import RELAY, Malformed, read
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import Message
from mdcpp_sim.scenario import load_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = ROOT / "scenarios" / "corridor_five.yaml"
FIG3 = ROOT / "scenarios" / "paper_fig3.yaml"
LOSSY = {"loss": {"model": "bernoulli", "p": 0.3},
         "latency": {"model": "exponential", "min": 0.01, "mean": 0.3}}


def corridor(*sets: str, seed: int = 3) -> tuple[dict, list[dict]]:
    return run(load_scenario(CORRIDOR, ["algorithm.max_hops=unlimited", *sets], seed=seed))


def corridor_grid_and_alphas() -> tuple[Grid, dict[int, float]]:
    """The corridor scenario's grid and each robot's alpha."""
    team = yaml.safe_load(CORRIDOR.read_text())["robots"]["team"]
    return Grid(25, 2, 10.0), {t["id"]: t.get("alpha", 1.0) for t in team}


def rounds(trace: list[dict]) -> list[dict]:
    return [e for e in trace if e["type"] == "partition" and not e.get("initial")]


def test_the_corridor_round_spans_all_five_and_is_algorithm_1():
    r, trace = corridor()
    assert_complete_and_safe(r, trace)
    check_locks(trace)
    grid, alphas = corridor_grid_and_alphas()
    full = [e for e in rounds(trace)
            if e["members"] == [1, 2, 3, 4, 5] and any(e["cells"].values())]
    assert len(full) == 1
    e = full[0]
    # the robots are spread over the corridor: some took part over more than one hop
    assert e["hops"][str(e["leader"])] == 0 and max(e["hops"].values()) >= 2
    check_round(e, grid, alphas)  # capacity shares, pairwise stable for every pair
    ids = e["members"]
    cells = {i: sorted(tuple(c) for c in e["cells"][str(i)]) for i in ids}
    pool = [c for i in ids for c in cells[i]]
    keys = [tuple(e["positions"][str(i)]) for i in ids]
    for deal in range(5):  # Algorithm 1 offline on the same cells and heap keys, any deal
        parts = ccvt_partition(grid, pool, keys, [alphas[i] for i in ids],
                               np.random.default_rng(deal))
        assert {i: sorted(p) for i, p in zip(ids, parts, strict=True)} == cells
    # every member locked for it, with the hop count the partition records
    locks = {x["robot"]: x["hops"] for x in trace if x["type"] == "lock" and x["rid"] == e["rid"]}
    assert locks == {int(i): h for i, h in e["hops"].items()}
    # and the messages of that round really were relayed, each hop a publication
    by_kind = r["messages"]["by_kind"]
    assert by_kind[RELAY + "discover"]["sent"] > 0
    assert by_kind[RELAY + "lock"]["sent"] > 0 and by_kind[RELAY + "locked"]["sent"] > 0


def test_one_hop_corridor_rounds_stay_in_the_triggers_range():
    r, trace = run(load_scenario(CORRIDOR, ["algorithm.max_hops=1"], seed=3))
    assert_complete_and_safe(r, trace)
    assert not any(k.startswith(RELAY) for k in r["messages"]["by_kind"])
    assert all("hops" not in e for e in trace if e["type"] in ("partition", "lock"))
    # pinned from the one-hop protocol as it was before multi-hop rounds existed, with "Nothing
    # to deal" (docs/protocol.md; before it: 287.396985498 s, 588 messages, 37 rounds, 16 cells)
    assert (r["coverage_time_s"], r["messages"]["sent"], r["algorithm"]["rounds"],
            r["algorithm"]["cells_moved"]) == (322.188084992, 390, 15, 17)
    assert all(len(e["members"]) < 5 for e in rounds(trace))


def test_max_hops_1_is_the_one_hop_protocol_under_loss_and_range():
    sets = ["comm.range=80", "comm.loss={model: bernoulli, p: 0.3}"]
    one, _ = run(load_scenario(FIG3, [*sets, "algorithm.max_hops=1"], seed=1))
    # pinned from the one-hop protocol as it was before multi-hop rounds existed, with "Nothing
    # to deal" (docs/protocol.md; before it: the same time, 1,034 messages, 62 rounds)
    assert (one["coverage_time_s"], one["messages"]["sent"], one["algorithm"]["rounds"]) == (
        3186.89007004, 364, 6)


def two_groups(seed: int) -> dict[str, Any]:
    """Six robots, unlimited range, every link between {1, 2, 3} and {4, 5, 6} blacked out for
    the whole run: two components of the communication graph that never meet."""
    team = [*TABLE1, dict(TABLE1[0], id=5), dict(TABLE1[1], id=6)]
    cut = [{"link": [a, b], "from": 0, "to": 1e6} for a in (1, 2, 3) for b in (4, 5, 6)]
    data = small(seed, blackouts=cut, **LOSSY)
    data["robots"]["team"] = team
    data["algorithm"]["max_hops"] = "unlimited"
    return data


@pytest.mark.parametrize("protocol", ["pooled", "pairwise"])
@pytest.mark.parametrize("seed", range(4))
def test_two_components_that_never_meet_never_share_a_round(seed, protocol):
    """Pooled rounds, and the pairwise protocol's exchanges (docs/protocol.md)."""
    data = two_groups(seed)
    data["algorithm"]["protocol"] = protocol
    r, trace = run(data)
    assert_complete_and_safe(r, trace)
    check_locks(trace)
    online = rounds(trace)
    assert len(online) > 3
    for e in online:
        assert set(e["members"]) <= {1, 2, 3} or set(e["members"]) <= {4, 5, 6}, e
    for e in trace:  # no robot ever locked for a round of the other group's leader
        if e["type"] == "lock":
            assert (e["robot"] <= 3) == (e["leader"] <= 3), e
    assert any(e["members"][0] <= 3 for e in online) and any(e["members"][0] > 3 for e in online)


def full_round_events(trace: list[dict]) -> tuple[list, dict]:
    """The corridor's all-five round: its rid and the times of its lock, prepared and
    partition events; and its hops."""
    e = next(e for e in rounds(trace) if e["members"] == [1, 2, 3, 4, 5])
    times = {k: [x["t"] for x in trace if x["type"] == k and x.get("rid") == e["rid"]]
             for k in ("lock", "prepared")}
    times["partition"] = [e["t"]]
    return e["rid"], {**times, "hops": e["hops"], "leader": e["leader"]}


def blackout_start(ev: dict, when: str) -> float:
    """When to black a robot out in round ``ev`` (its lock, prepared and partition times):
    while locking, just before the last member is prepared, or just after the commit."""
    return {"locking": min(ev["lock"]) + 0.01, "prepared": max(ev["prepared"]) - 0.01,
            "committed": ev["partition"][0] + 0.01}[when]


@pytest.mark.parametrize("when", ["locking", "prepared", "committed"])
def test_a_relay_blacked_out_mid_round_aborts_or_commits_the_round_never_half(when):
    _, trace = corridor()
    rid, ev = full_round_events(trace)
    hops = {int(i): h for i, h in ev["hops"].items()}
    # a relay: a member next to the leader through which farther members are reached
    relay = min(i for i, h in hops.items() if h == 1)
    t = blackout_start(ev, when)
    # members cut off from the verdict keep their hand-overs open until they hear it: once
    # robots have moved apart, only after searching for it (give_up_s, 120 s)
    r, trace = corridor(f"comm.blackouts=[{{robot: {relay}, from: {t}, to: {t + 20}}}]",
                        "limits.handover_bound_s=300")
    assert_complete_and_safe(r, trace)  # no cell covered twice, none orphaned
    check_locks(trace)
    assert r["messages"]["dropped"]["blackout"] > 0
    # the round committed for every robot that locked for it, or for none of them (they
    # aborted, left it unprepared, or the leader heard nobody and ended it alone)
    hows = {e["robot"]: e["how"] for e in trace if e["type"] == "unlock" and e["rid"] == rid}
    locked = {e["robot"] for e in trace if e["type"] == "lock" and e["rid"] == rid}
    assert set(hows) == locked and len(locked) == (2 if when == "locking" else 5)
    committed = any(e["type"] == "partition" and e.get("rid") == rid for e in trace)
    if committed:
        assert set(hows.values()) == {"commit"}, hows
    else:
        assert set(hows.values()) <= {"abort", "left", "alone"}, hows


@pytest.mark.parametrize("seed", range(12))
def test_lossy_reordering_multihop_runs_complete_safely(seed):
    # 30 % loss, exponential latency (reordering), a 35 m range on a 100 m field: rounds over
    # several hops, every hop lossy
    data = small(seed, range=35, **LOSSY)
    data["algorithm"].update(max_hops="unlimited", idle="seek")
    r, trace = run(data)
    assert_complete_and_safe(r, trace)
    check_locks(trace)
    assert r["messages"]["dropped"]["loss"] > 0
    relayed = sum(v["sent"] for k, v in r["messages"]["by_kind"].items() if k.startswith(RELAY))
    assert relayed > 0
    for e in rounds(trace):
        check_round(e, Grid(10, 10, 10.0), {t["id"]: 1.0 for t in TABLE1})


def test_max_hops_bounds_the_discovery_wave():
    r, trace = corridor("algorithm.max_hops=2")
    assert_complete_and_safe(r, trace)
    for e in trace:
        if e["type"] == "partition" and not e.get("initial"):
            # at most 2 hops from the trigger each way: at most 4 from the leader
            assert max(e["hops"].values()) <= 4
    assert any(max(e["hops"].values()) == 2 for e in rounds(trace))


@pytest.mark.parametrize("value,why", [
    (0, "got 0"), ("all", "got 'all'"), (True, "boolean"), (1.5, "got 1.5"),
])
def test_a_bad_max_hops_names_the_setting(value, why):
    data = small(0)
    data["algorithm"]["max_hops"] = value
    with pytest.raises(Exception) as err:
        validate_scenario(data)
    assert "algorithm.max_hops" in str(err.value) and why in str(err.value)


def _msg(src: int, kind: str, body: dict) -> Message:
    return Message(src=src, dst=3, seq=1, sent_at=0.0, kind=kind, body=body)


@pytest.mark.parametrize("kind,src,body,why", [
    (RELAY + "lock", 2, {"rid": [1, 1], "members": [1, 2, 3]}, "no 'path'"),
    ("lock", 2, {"rid": [1, 1], "members": [1, 3], "path": [1, 2, 3]}, "does not lead"),
    (RELAY + "lock", 1, {"rid": [1, 1], "members": [1, 3], "path": [1, 2, 3]}, "does not lead"),
    (RELAY + "lock", 2, {"rid": [1, 1], "members": [1, 3], "path": [1, 2, 1, 3]}, "distinct"),
    (RELAY + "discover", 2, {"rid": [1, 1], "path": [1, 4]}, "relay chain"),
    ("discover", 2, {"rid": [1, 1], "path": [1, 2]}, "relay chain"),
    (RELAY + "status", 2, {"rid": [1, 1], "n": 0, "path": [4, 1]}, "relay chain"),
    (RELAY + "status", 2, {"rid": [1, 1], "n": -1, "path": [4, 2]}, "'n'"),
    (RELAY + "discover", 2, {"rid": [1, 1], "path": [4, 2]}, "relay chain"),
    ("call", 1, {"rid": [1, 1], "members": [1, 3], "tree": [[1, 3], [3, 1]]}, "cycle"),
    (RELAY + "nonsense", 2, {"rid": [1, 1], "path": [1, 2, 3]}, "not a kind"),
])
def test_a_malformed_relayed_message_is_refused(kind, src, body, why):
    with pytest.raises(Malformed, match=why):
        read(_msg(src, kind, body), Grid(4, 4, 10.0), frozenset({1, 2, 3, 4}), 3)


def test_a_relayed_message_names_its_origin_and_next_hop():
    team, grid = frozenset({1, 2, 3, 4}), Grid(4, 4, 10.0)
    body = {"rid": [1, 1], "members": [1, 4], "path": [1, 2, 3, 4]}
    m = read(_msg(2, RELAY + "lock", body), grid, team, 3)
    assert (m.src, m.kind, m.forward, m.path) == (1, "lock", 4, (1, 2, 3, 4))
    m = read(_msg(3, RELAY + "lock", body), grid, team, 4)
    assert (m.src, m.kind, m.forward) == (1, "lock", None)
    m = read(_msg(2, RELAY + "discover", {"rid": [1, 1], "path": [1, 2]}), grid, team, 3)
    assert (m.src, m.kind, m.path) == (2, "discover", (1, 2))


# --- one robot driven by hand: what a relay does ----------------------------------------------


def drive_robot_2(inject: list[tuple[float, int, str, dict]], until: float,
                  **params: Any) -> list:
    """Robot 2 of a four-robot team (Table 1's) on a 6 x 6 grid, with ``(t, src, kind, body)``
    messages delivered at given times (a discover or status as a broadcast); returns everything
    it did, in order."""
    import simpy
    from test_mdcpp_agent import GRID, Body, Radio, Telemetry, options

    from agents.mdcpp.agent import MdcppAgent
    from mdcpp_sim.api.robot import RobotContext, RobotSpec, TaskInfo
    from mdcpp_sim.deploy.agent_host import HostClock

    team = tuple(RobotSpec(id=t["id"], alpha=t["alpha"], v_max=t["v_max"], v_det=t["v_det"],
                           v_int=t["v_int"]) for t in TABLE1)
    env = simpy.Environment()
    log: list = []
    radio = Radio(env, log)
    task = TaskInfo(grid=GRID, team=team, start=(0.0, 0.0),
                    params=options(**{"max_hops": "unlimited", **params}), seed=3)
    ctx = RobotContext(task=task, body=Body(env, team[1], log), clock=HostClock(env),
                       radio=radio, telemetry=Telemetry(env, log), rng=np.random.default_rng(5))
    env.process(MdcppAgent(ctx).run())

    def injector() -> Any:
        for t, src, kind, body in sorted(inject, key=lambda x: x[0]):
            yield env.timeout(t - env.now)
            broadcast = kind.removeprefix(RELAY) in ("discover", "status")
            radio.deliver(Message(src=src, dst=None if broadcast else 2, seq=0,
                                  sent_at=t - 0.05, kind=kind, body=body))

    env.process(injector())
    env.run(until=until)
    return log


def test_a_relay_passes_round_messages_on_unchanged_and_takes_no_part():
    lock = {"rid": [4, 1], "members": [1, 2, 3, 4], "path": [1, 4, 2, 3]}
    verdict = {"rid": [4, 1], "path": [3, 2, 4, 1]}
    # a lock relayed to it by robot 4, and robot 3's own answer (its first hop: a plain kind)
    log = drive_robot_2([(7.0, 4, RELAY + "lock", lock), (7.2, 3, "done", verdict)],
                        until=8.0)
    sends = [e[2:] for e in log if e[0] == "send"]
    assert sends == [(3, RELAY + "lock", lock), (4, RELAY + "done", verdict)]
    traces = [e[2] for e in log if e[0] == "trace"]
    assert "lock" not in traces and "malformed" not in traces


def test_a_robot_that_does_not_know_passes_each_status_on_once_within_max_hops():
    ask = {"rid": [1, 9], "n": 1}
    again = {"rid": [1, 9], "n": 2}
    far = {"rid": [1, 9], "n": 1, "path": [4, 1, 3]}
    # robot 3's status, then the same one passed on by robot 1: passed on once
    log = drive_robot_2([(7.0, 3, "status", ask),
                         (7.1, 1, RELAY + "status", {**ask, "path": [3, 1]}),
                         (7.2, 3, "status", again), (7.3, 3, RELAY + "status", far)], until=8.0)
    passed = [(e[2], e[3]) for e in log if e[0] == "broadcast" and e[2] == RELAY + "status"]
    assert passed == [(RELAY + "status", {"rid": [1, 9], "n": 1, "path": [3, 2]}),
                      (RELAY + "status", {"rid": [1, 9], "n": 2, "path": [3, 2]}),
                      (RELAY + "status", {"rid": [1, 9], "n": 1, "path": [4, 1, 3, 2]})]
    log = drive_robot_2([(7.0, 3, RELAY + "status", far)], until=8.0, max_hops=3)
    assert not [e for e in log if e[0] == "broadcast" and e[2] == RELAY + "status"]


def test_a_robot_that_knows_answers_a_passed_on_status_back_along_its_path():
    rid = [1, 5]
    log = drive_robot_2([
        (7.0, 1, "lock", {"rid": rid, "members": [1, 2, 4]}),
        (7.2, 1, "prepare", {"rid": rid, "cells": [], "position": [5.0, 5.0]}),
        (7.4, 1, "commit", {"rid": rid}),
        (9.0, 3, RELAY + "status", {"rid": rid, "n": 4, "path": [4, 3]}),
    ], until=10.0)
    assert ("trace", "unlock") in [(e[0], e[2]) for e in log if e[0] == "trace"]
    answers = [e[2:] for e in log if e[0] == "send" and e[3] == "outcome"]
    assert answers == [(3, "outcome", {"rid": rid, "verdict": "commit", "path": [2, 3, 4]})]
    assert not [e for e in log if e[0] == "broadcast" and e[2] == RELAY + "status"]


# --- relaying that prunes (docs/protocol.md, "Relaying that prunes") --------------------------


def relayed_discovers(log: list) -> list[dict]:
    return [e[3] for e in log if e[0] == "broadcast" and e[2] == RELAY + "discover"]


@pytest.mark.parametrize("reached,dense,passed_on", [
    ([1, 3, 4], 1, []),  # everyone it heard (1 and 4) has had a copy: nothing to pass on
    ([1, 3], 1, [[1, 2, 3, 4]]),  # robot 4 has not: passed on, saying 2 and 4 have it now
    # below dense_neighbours it floods, whatever it heard
    ([1, 3, 4], 8, [[2, 4], [1, 2, 3, 4]]),
])
def test_a_robot_passes_a_discover_on_only_to_reach_a_teammate_it_heard(reached, dense,
                                                                       passed_on):
    """Robot 2 hears robot 4's discover at 6 s (passed on only if it floods: it heard nobody
    but its sender), then robot 1's at 7 s, whose ``reached`` says who had a copy."""
    log = drive_robot_2([(6.0, 4, "discover", {"rid": [4, 1]}),
                         (7.0, 1, "discover", {"rid": [1, 1], "reached": reached})],
                        until=8.0, dense_neighbours=dense)
    assert [d["reached"] for d in relayed_discovers(log)] == passed_on
    if passed_on:
        assert relayed_discovers(log)[-1] == {"rid": [1, 1], "path": [1, 2],
                                              "reached": passed_on[-1]}
    heres = [e[2:] for e in log if e[0] == "send" and e[3] == "here"]
    assert [(dst, body["rid"]) for dst, _, body in heres] == [(4, [4, 1]), (1, [1, 1])]


def test_a_teammate_heard_only_by_unicast_is_no_reason_to_pass_a_discover_on():
    """Robot 4's ``here`` reached robot 2 alone: robots in range of robot 1 may never have heard
    robot 4, so robot 2 cannot tell from it whether robot 1's copy reached it."""
    log = drive_robot_2([(6.0, 4, "here", {"rid": [2, 9]}),
                         (7.0, 1, "discover", {"rid": [1, 1], "reached": [1, 3]})],
                        until=8.0, dense_neighbours=1)
    assert relayed_discovers(log) == []


@pytest.mark.parametrize("memory,passed_on", [(10.0, []), (60.0, [[1, 2, 4]])])
def test_neighbours_heard_longer_ago_than_the_memory_do_not_count(memory, passed_on):
    """Robot 4 was heard at 6 s; at 30 s robot 1's copy says only robot 1 has it: with a 60 s
    memory robot 2 passes it on for robot 4, with a 10 s memory it knows of nobody to reach."""
    log = drive_robot_2([(6.0, 4, "discover", {"rid": [4, 1]}),
                         (30.0, 1, "discover", {"rid": [1, 1], "reached": [1]})],
                        until=31.0, dense_neighbours=1, neighbour_memory_s=memory)
    assert [d["reached"] for d in relayed_discovers(log)] == passed_on


def test_relaying_flood_passes_every_discover_on_without_reached():
    log = drive_robot_2([(6.0, 4, "discover", {"rid": [4, 1]}),
                         (7.0, 1, "discover", {"rid": [1, 1], "reached": [1, 3, 4]})],
                        until=8.0, relaying="flood")
    assert relayed_discovers(log) == [{"rid": [4, 1], "path": [4, 2]},
                                      {"rid": [1, 1], "path": [1, 2]}]


def full_mesh(n: int, **algorithm: Any) -> tuple[dict, list[dict]]:
    """``n`` robots (Table 1's kinds in turn) on 10 x 10 cells, all in one another's range."""
    data = small(2)
    data["robots"]["team"] = [dict(TABLE1[k % 4], id=k + 1) for k in range(n)]
    data["algorithm"].update(algorithm)
    return run(data)


@pytest.mark.slow
def test_robots_that_all_hear_each_other_relay_little_and_route_directly():
    """Twelve robots in one another's range: with relaying flood every free robot passes each
    discover on and most round messages go the tree's way (leader, trigger, member); pruned,
    a robot that has heard at least dense_neighbours teammates passes one on only for a
    teammate the copy has not reached, and a leader sends straight to members it has heard."""
    flood, flood_trace = full_mesh(12, relaying="flood")
    pruned, trace = full_mesh(12)
    for r, t in ((flood, flood_trace), (pruned, trace)):
        assert_complete_and_safe(r, t)
    f, p = flood["messages"]["by_kind"], pruned["messages"]["by_kind"]
    assert f[RELAY + "discover"]["sent"] > 5 * f["discover"]["sent"]
    assert p[RELAY + "discover"]["sent"] < p["discover"]["sent"]
    assert p.get(RELAY + "lock", {"sent": 0})["sent"] < p["lock"]["sent"] / 4
    assert pruned["messages"]["copies"] < flood["messages"]["copies"] / 2
    # the same partitions' quality: every round still pools its members' cells
    assert pruned["algorithm"]["rounds"] > 0


@pytest.mark.parametrize("sets,why", [
    ({"max_hops": 1, "relaying": "flood"}, "algorithm.relaying: 'flood' is only used with "
     "algorithm.max_hops > 1"),
    ({"relaying": "flood", "neighbour_memory_s": 5.0}, "algorithm.neighbour_memory_s: 5 is "
     "only used with algorithm.relaying: pruned"),
    ({"protocol": "pairwise", "dense_neighbours": 3}, "algorithm.dense_neighbours: 3 is only "
     "used with algorithm.relaying: pruned"),
    ({"dense_neighbours": 0}, "algorithm.dense_neighbours"),
])
def test_relaying_options_where_nothing_reads_them_name_the_setting(sets, why):
    data = small(0)
    data["algorithm"].update(sets)
    with pytest.raises(Exception) as err:
        validate_scenario(data)
    assert why in str(err.value)


def test_a_malformed_reached_is_refused():
    with pytest.raises(Malformed, match="'reached' must be distinct teammates' ids"):
        read(_msg(1, "discover", {"rid": [1, 1], "reached": [1, 1]}), Grid(4, 4, 10.0),
             frozenset({1, 2, 3, 4}), 3)
