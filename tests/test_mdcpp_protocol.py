"""MDCPP as a distributed protocol: safety and completion under faults, and the quality of each
round's partition, checked from the trace of real runs over the zenoh bus."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import pytest
from bus_harness import logging_team
from conftest import TABLE1

from agents.mdcpp.planning.capacity import capacity_shares
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.deploy.agent_host import HostRadio
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario, validate_scenario

FIG3 = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"
LOSSY = ["comm.loss={model: bernoulli, p: 0.3}",
         "comm.latency={model: exponential, min: 0.01, mean: 0.3}"]


def small(seed: int, **comm: Any) -> dict[str, Any]:
    """10 x 10 cells, Table 1's team, 25 random target cells, jitter 0.5."""
    return {
        "name": "small", "seed": seed, "grid": {"nx": 10, "ny": 10, "cell": 10.0},
        "targets": {"random": {"count": 25, "layout": "clustered"}},
        "robots": {"start": [0.0, 0.0], "jitter": 0.5, "team": TABLE1},
        "comm": comm, "algorithm": {"name": "mdcpp"},
    }


def run(data_or_scenario: Any) -> tuple[dict, list[dict]]:
    sc = (validate_scenario(data_or_scenario) if isinstance(data_or_scenario, dict)
          else data_or_scenario)
    trace: list[dict] = []
    with Simulation(sc, trace=trace.append) as sim:
        return sim.run().result, trace


def assert_complete_and_safe(r: dict, trace: list[dict]) -> None:
    assert r["completed"], r["reason"]
    assert r["cells_covered"] == r["cells_total"]
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered)) == r["cells_total"]


@pytest.mark.parametrize("seed", range(100))
def test_lossy_reordering_bus_every_run_completes_safely(seed):
    # 30 % loss, exponential latency (so messages on one link overtake each other)
    r, trace = run(small(seed, loss={"model": "bernoulli", "p": 0.3},
                         latency={"model": "exponential", "min": 0.01, "mean": 0.3}))
    assert_complete_and_safe(r, trace)
    assert r["messages"]["dropped"]["loss"] > 0
    assert r["algorithm"]["rounds"] > 0


@pytest.mark.parametrize("seed", range(5))
def test_fig3_with_bursty_loss_and_blackouts(seed):
    sc = load_scenario(FIG3, [
        "comm.loss={model: gilbert_elliott, p_gb: 0.1, p_bg: 0.3}",
        "comm.latency={model: uniform, low: 0.01, high: 1.0}",
        "comm.blackouts=[{robot: 3, from: 500, to: 900}, {link: [1, 2], from: 0, to: 3000}]",
        # a robot silenced mid-round cannot hear its round's outcome before the blackout ends
        "limits.handover_bound_s=450",
    ], seed=seed)
    r, trace = run(sc)
    assert_complete_and_safe(r, trace)
    assert r["messages"]["dropped"]["blackout"] > 0


def check_round(event: dict, grid: Grid, alphas: dict[int, float]) -> None:
    """One online round: shares are exact capacity shares of the pool, and no pair of members
    has a one-for-one swap that lowers their summed distance to the heap keys."""
    ids = sorted(int(i) for i in event["cells"])
    assert ids == event["members"]
    cells = {i: [tuple(c) for c in event["cells"][str(i)]] for i in ids}
    pool = [c for i in ids for c in cells[i]]
    assert len(pool) == len(set(pool))
    want = capacity_shares([alphas[i] for i in ids], len(pool))
    assert [len(cells[i]) for i in ids] == want
    pos = {i: tuple(event["positions"][str(i)]) for i in ids}
    for a, b in itertools.combinations(ids, 2):
        for g in cells[a]:
            ga = math.dist(grid.centroid(g), pos[a])
            gb = math.dist(grid.centroid(g), pos[b])
            for h in cells[b]:
                ha = math.dist(grid.centroid(h), pos[a])
                hb = math.dist(grid.centroid(h), pos[b])
                assert ga + hb <= gb + ha + 1e-6, (event["t"], a, b, g, h)


@pytest.mark.parametrize("seed", range(3))
def test_every_round_is_a_capacity_constrained_voronoi_partition(seed):
    sc = load_scenario(FIG3, seed=seed)
    r, trace = run(sc)
    grid = Grid(20, 20, 10.0)
    rounds = [e for e in trace if e["type"] == "partition"]
    assert rounds[0].get("initial") and rounds[0]["t"] == 0
    online = rounds[1:]
    assert len(online) == r["algorithm"]["rounds"] > 5
    for e in online:
        check_round(e, grid, {i: 1.0 for i in range(1, 5)})
    check_round({**rounds[0], "cells": rounds[0]["cells"]}, grid, {i: 1.0 for i in range(1, 5)})


def test_unequal_alphas_get_proportional_shares():
    team = [dict(t, alpha=a) for t, a in zip(TABLE1, [1.0, 2.0, 1.0, 3.0], strict=True)]
    data = small(4)
    data["robots"]["team"] = team
    r, trace = run(data)
    assert_complete_and_safe(r, trace)
    alphas = {t["id"]: t["alpha"] for t in team}
    for e in (e for e in trace if e["type"] == "partition"):
        check_round(e, Grid(10, 10, 10.0), alphas)


def test_no_range_no_rounds_each_robot_covers_its_first_share():
    # range 1 mm, robots that wait where they run out of cells: once the robots leave the
    # start point no message reaches anyone, so each neighbourhood is the robot alone and no
    # cell ever changes hands.
    data = small(2, range=0.001)
    data["algorithm"]["idle"] = "wait"
    r, trace = run(data)
    assert_complete_and_safe(r, trace)
    first = next(e for e in trace if e["type"] == "partition")
    goals = {int(i): tuple(g) for i, g in first["goals"].items()}
    share = {int(i): {tuple(c) for c in cs} | {goals[int(i)]} for i, cs in first["cells"].items()}
    by_robot: dict[int, set] = {}
    for e in trace:
        if e["type"] == "covered":
            by_robot.setdefault(e["robot"], set()).add(tuple(e["cell"]))
    assert by_robot == share
    section = r["algorithm"]
    assert section["rounds"] == section["rounds_moving_cells"] == section["cells_moved"] == 0
    assert r["messages"]["delivered"] == 0 and r["messages"]["dropped"]["range"] > 0


def test_limited_range_rounds_only_join_robots_in_reach():
    # one-hop rounds (multi-hop ones reach members over relays: test_rounds_multihop.py)
    r, trace = run(load_scenario(FIG3, ["comm.range=80", "algorithm.max_hops=1"], seed=1))
    assert_complete_and_safe(r, trace)
    assert r["messages"]["dropped"]["range"] > 0
    for e in (e for e in trace if e["type"] == "partition" and not e.get("initial")):
        lead = e["positions"][str(e["leader"])]
        for m in e["members"]:
            # each member locked on the leader's message, which reached it within 80 m; both
            # may have moved a little while it was in flight (v_max 5 m/s, latency 0.05 s)
            assert math.dist(lead, e["positions"][str(m)]) <= 80 + 2 * 5 * 0.05 * 4


def test_mdcpp_beats_sweeping_on_the_same_seed():
    ratios = []
    for seed in range(20):
        times = {}
        for alg in ("sweeping", "mdcpp"):
            r, _ = run(load_scenario(FIG3, [f"algorithm={{name: {alg}}}"], seed=seed))
            times[alg] = r["coverage_time_s"]
        assert times["mdcpp"] < times["sweeping"], seed
        ratios.append((times["mdcpp"], times["sweeping"]))
    mean_m = sum(m for m, _ in ratios) / len(ratios)
    mean_s = sum(s for _, s in ratios) / len(ratios)
    assert mean_m <= 0.7 * mean_s


def publish_twice(monkeypatch: pytest.MonkeyPatch) -> list[tuple[int, int, int | None, str]]:
    """Make every host radio publish each message twice, as two envelopes over zenoh (seqs 2k
    and 2k + 1, the same content): the protocol must treat the copies as one. Returns the log
    of publications, ``(src, seq, dst, kind)``."""
    published: list[tuple[int, int, int | None, str]] = []
    real = HostRadio._publish

    def twice(radio: HostRadio, dst: int | None, kind: str, body: Any) -> None:
        for _ in range(2):
            published.append((radio.id, radio.sent, dst, kind))
            real(radio, dst, kind, body)

    monkeypatch.setattr(HostRadio, "_publish", twice)
    return published


def check_locks(trace: list[dict]) -> None:
    """No robot is ever in two rounds at once, and every lock ends in a known way."""
    open_lock: dict[int, list] = {}
    for e in trace:
        if e["type"] == "lock":
            assert e["robot"] not in open_lock, e
            open_lock[e["robot"]] = e["rid"]
        elif e["type"] == "unlock":
            assert open_lock.pop(e["robot"]) == e["rid"]
            assert e["how"] in ("commit", "abort", "alone", "left")


@pytest.mark.parametrize("seed", range(20))
def test_duplicated_lossy_messages_change_nothing_unsafe(seed, monkeypatch):
    published = publish_twice(monkeypatch)
    sc = validate_scenario(small(seed, loss={"model": "bernoulli", "p": 0.3},
                                 latency={"model": "exponential", "min": 0.01, "mean": 0.3}))
    trace: list[dict] = []
    log: list[tuple[float, int, int, int]] = []
    with Simulation(sc, trace=trace.append, team=logging_team(log)) as sim:
        r = sim.run().result
    assert_complete_and_safe(r, trace)
    check_locks(trace)
    # every envelope published was routed, and each message went out as a pair
    assert r["messages"]["sent"] == len(published) > 0 and r["messages"]["unrouted"] == 0
    assert all(a[1] % 2 == 0 and b[1] == a[1] + 1 and a[0] == b[0] and a[2:] == b[2:]
               for a, b in zip(published[::2], published[1::2], strict=True))
    # and receivers really got both envelopes of many pairs
    delivered = {(src, dst, seq) for _, src, dst, seq in log}
    doubles = [c for c in delivered if c[2] % 2 == 0 and (c[0], c[1], c[2] + 1) in delivered]
    assert len(doubles) >= 5


@pytest.mark.parametrize("seed", range(10))
def test_locks_never_overlap(seed):
    r, trace = run(small(seed, loss={"model": "bernoulli", "p": 0.3},
                         latency={"model": "exponential", "min": 0.01, "mean": 0.3}))
    check_locks(trace)
    locks = [e for e in trace if e["type"] == "lock"]
    unlocks = [e for e in trace if e["type"] == "unlock"]
    # rounds happened; at the end each robot may still hold one lock
    assert len(locks) > 10 and 0 <= len(locks) - len(unlocks) <= len(TABLE1)
    commits = {tuple(e["rid"]) for e in unlocks if e["how"] == "commit"}
    rounds = {tuple(e["rid"]) for e in trace if e["type"] == "partition" and "rid" in e}
    assert commits == rounds and len(rounds) > 0  # some committed, each with its partition


def test_seeking_idle_robots_find_work_out_of_range():
    # Lloyd's goals are the quadrant centres, 100 m apart; at 80 m robots that wait where they
    # run out of cells never hear each other in this trial (no re-partition at all), while
    # robots that seek move towards the others' goals and re-balance.
    base = str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig4_base.yaml")
    waited, _ = run(load_scenario(base, ["comm.range=80"], seed=977108092))
    sought, trace = run(load_scenario(base, ["comm.range=80", "algorithm.idle=seek"],
                                      seed=977108092))
    assert waited["algorithm"]["rounds"] == waited["algorithm"]["cells_moved"] == 0
    assert [x["cells_covered"] for x in waited["robots"]] == [100, 100, 100, 100]
    assert_complete_and_safe(sought, trace)
    check_locks(trace)
    assert sought["algorithm"]["rounds_moving_cells"] > 10
    assert sought["coverage_time_s"] < 0.5 * waited["coverage_time_s"]
    # a seeking hop is a transit part that ends nowhere near a covered cell's centroid
    hops = [e for e in trace if e["type"] == "move" and e["mode"] == "transit"]
    ends = {tuple(e["to"]) for e in hops}
    centroids = {((c[0] + 0.5) * 10, (c[1] + 0.5) * 10) for c in
                 (e["cell"] for e in trace if e["type"] == "covered")}
    assert ends - {pt for pt in ends if any(math.dist(pt, q) <= 5.0 for q in centroids)}
