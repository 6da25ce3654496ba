"""``algorithm.protocol: pairwise`` (docs/protocol.md, "Pairwise exchanges"): Algorithm 2's
literal exchanges, two neighbours at a time, the smaller id computing each pair's swap, each an
atomic hand-over under the rounds' two-phase commit."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import TABLE1
from test_mdcpp_protocol import assert_complete_and_safe, check_locks, check_round, run, small
from test_rounds_multihop import LOSSY, blackout_start, corridor_grid_and_alphas, rounds
from test_rounds_outcome import SHORT, fig4

from agents.mdcpp.planning.capacity import capacity_shares
from agents.mdcpp.planning.ccvt_swap import random_deal
from agents.mdcpp.policies.pairwise import pair_exchange
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.scenario import load_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = ROOT / "scenarios" / "corridor_five.yaml"
PAIRWISE = "algorithm.protocol=pairwise"


def corridor(*sets: str, seed: int = 3) -> tuple[dict, list[dict]]:
    return run(load_scenario(CORRIDOR, [PAIRWISE, *sets], seed=seed))


def pair_stable(grid: Grid, a: list, b: list, qa: tuple, qb: tuple) -> bool:
    """No one-for-one swap between ``a`` and ``b`` lowers their summed distance (brute force)."""
    return all(math.dist(grid.centroid(g), qa) + math.dist(grid.centroid(h), qb)
               <= math.dist(grid.centroid(g), qb) + math.dist(grid.centroid(h), qa) + 1e-6
               for g in a for h in b)


def test_corridor_exchanges_are_between_neighbours_led_by_the_smaller_id():
    r, trace = corridor()
    assert_complete_and_safe(r, trace)
    check_locks(trace)
    grid, alphas = corridor_grid_and_alphas()
    online = rounds(trace)
    assert len(online) > 10
    for e in online:
        assert len(e["members"]) == 2 and e["leader"] == min(e["members"]), e
        check_round(e, grid, alphas)  # capacity shares of the pair's cells, pair stable
        a, b = e["members"]
        # neighbours: in range of each other (heap keys are positions at their locks, a
        # message's latency apart: a few metres of driving)
        assert math.dist(e["positions"][str(a)], e["positions"][str(b)]) < 60 + 5
    # the swap work falls on the smaller id of each pair: every exchange's swap is computed
    # once, by its leader; the largest id computes none
    swaps = [e for e in trace if e["type"] == "swaps"]
    assert all(e["pairs"] == 1 for e in swaps)
    by_robot = {x["id"]: x["swap_pairs"] for x in r["algorithm"]["robots"]}
    assert by_robot == {i: sum(1 for e in swaps if e["robot"] == i) for i in by_robot}
    assert by_robot[5] == 0 and by_robot[1] > 0
    for e in online:  # each committed exchange's swap was computed by its smaller id
        assert any(s["rid"] == e["rid"] and s["robot"] == e["leader"] for s in swaps)
    # one-hop: no relayed message
    assert not any(k.startswith("relay:") for k in r["messages"]["by_kind"])


def test_pooled_rounds_report_every_pairs_evaluations_at_the_leader():
    r, trace = run(load_scenario(CORRIDOR, ["algorithm.max_hops=unlimited"], seed=3))
    swaps = {tuple(e["rid"]): e for e in trace if e["type"] == "swaps"}
    for e in rounds(trace):
        n = len(e["members"])
        s = swaps[tuple(e["rid"])]
        assert s["robot"] == e["leader"]
        assert s["pairs"] >= n * (n - 1) // 2 and s["pairs"] % (n * (n - 1) // 2) == 0
    by_robot = {x["id"]: x["swap_pairs"] for x in r["algorithm"]["robots"]}
    assert by_robot == {i: sum(s["pairs"] for s in swaps.values() if s["robot"] == i)
                        for i in by_robot}


def test_exchanges_repeated_over_a_chain_settle_every_neighbouring_pair():
    """The corridor's five robots standing still, each a neighbour of the next only: robots
    exchange with their neighbours, as :class:`Pairing` orders them (an unsettled robot with its
    smallest-id neighbour it is not settled with), until every robot is settled. The result:
    capacity shares over each pair of neighbours, every pair stable (brute force), and the
    exchanges stop."""
    grid = Grid(25, 2, 10.0)
    keys = {i: (25.0 + 50.0 * (i - 1), 10.0) for i in range(1, 6)}
    alphas = {i: 1.0 + 0.25 * i for i in range(1, 6)}
    nbrs = {i: {j for j in keys if abs(i - j) == 1} for i in keys}
    for seed in range(10):
        rng = np.random.default_rng(seed)
        dealt = random_deal(grid.cells(), [1.0] * 5, rng)  # sizes not capacity shares yet
        cells = {i: frozenset(dealt[i - 1]) for i in keys}
        settled: dict[int, set[int]] = {i: set() for i in keys}
        unsettled, exchanges = set(keys), 0
        while unsettled:
            i = min(unsettled)
            todo = nbrs[i] - settled[i]
            if not todo:
                unsettled.discard(i)
                continue
            j = min(todo)
            a, b = sorted((i, j))
            (ca, cb), pairs = pair_exchange(grid, [cells[a], cells[b]], [keys[a], keys[b]],
                                            [alphas[a], alphas[b]], rng)
            assert pairs == 1
            exchanges += 1
            assert exchanges < 1000, "the exchanges do not stop"
            for k, new, other in ((a, ca, b), (b, cb, a)):
                if frozenset(new) != cells[k]:
                    cells[k], settled[k] = frozenset(new), {other}
                    unsettled.add(k)
                else:
                    settled[k].add(other)
        assert sorted(c for p in cells.values() for c in p) == sorted(grid.cells())
        for a, b in itertools.combinations(sorted(keys), 2):
            # every pair ends stable, the chain test: guaranteed for neighbours only
            # (docs/protocol.md), and in a corridor the others' cells are too far apart to gain
            assert pair_stable(grid, sorted(cells[a]), sorted(cells[b]), keys[a], keys[b])
            if b - a == 1:
                assert [len(cells[a]), len(cells[b])] == capacity_shares(
                    [alphas[a], alphas[b]], len(cells[a]) + len(cells[b]))


def test_a_stable_pair_keeps_exactly_its_cells():
    """Two robots on one spot: every split is stable, and an exchange changes nothing (a fresh
    random deal each time would never let the exchanges stop)."""
    grid = Grid(4, 4, 10.0)
    cells = sorted(grid.cells())
    a, b = frozenset(cells[:8]), frozenset(cells[8:])
    out, _ = pair_exchange(grid, [a, b], [(5.0, 5.0), (5.0, 5.0)], [1.0, 1.0],
                           np.random.default_rng(0))
    assert (set(out[0]), set(out[1])) == (a, b)


def one_exchange(trace: list[dict]) -> tuple[list, dict]:
    """A committed exchange of the corridor run that moved cells: its rid, members, leader
    and the times of its locks, preparations and commit."""
    e = next(e for e in rounds(trace) if all(e["cells"].values()) and e["t"] > 20)
    times = {k: [x["t"] for x in trace if x["type"] == k and x.get("rid") == e["rid"]]
             for k in ("lock", "prepared")}
    return e["rid"], {**times, "partition": [e["t"]], "members": e["members"],
                      "leader": e["leader"]}


@pytest.mark.parametrize("who", ["leader", "partner"])
@pytest.mark.parametrize("when", ["locking", "prepared", "committed"])
def test_a_partner_blacked_out_mid_exchange_aborts_or_commits_it_never_half(when, who):
    _, trace = corridor()
    rid, ev = one_exchange(trace)
    cut = ev["leader"] if who == "leader" else max(ev["members"])
    t = blackout_start(ev, when)
    r, trace = corridor(f"comm.blackouts=[{{robot: {cut}, from: {t}, to: {t + 20}}}]",
                        "limits.handover_bound_s=300")
    assert_complete_and_safe(r, trace)  # no cell covered twice, none orphaned
    check_locks(trace)
    hows = {e["robot"]: e["how"] for e in trace if e["type"] == "unlock" and e["rid"] == rid}
    locked = {e["robot"] for e in trace if e["type"] == "lock" and e["rid"] == rid}
    assert set(hows) == locked and locked <= set(ev["members"])
    committed = any(e["type"] == "partition" and e.get("rid") == rid for e in trace)
    if committed:
        assert set(hows.values()) == {"commit"} and locked == set(ev["members"]), hows
    else:
        assert set(hows.values()) <= {"abort", "left", "alone"}, hows


def test_a_partner_silent_for_ever_mid_exchange_leaves_no_cell_held_twice():
    """The partner goes silent for good while prepared (to the others, a crash): it can never
    learn the verdict, so it keeps its frozen cells (two-phase commit blocks, safely); the
    leader applies the verdict alone, and no cell is ever covered twice or held by two."""
    _, trace = corridor()
    rid, ev = one_exchange(trace)
    t = max(ev["prepared"]) - 0.01
    partner = max(ev["members"])
    r, trace = corridor(f"comm.blackouts=[{{robot: {partner}, from: {t}, to: 1.0e6}}]",
                        "limits.max_time_s=2000")
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered))
    check_locks(trace)
    hows = {e["robot"]: e["how"] for e in trace if e["type"] == "unlock" and e["rid"] == rid}
    assert partner not in hows and set(hows) == {ev["leader"]}
    assert set(hows.values()) <= {"commit", "abort"}
    # nobody exchanges with the silent robot afterwards
    assert not [e for e in rounds(trace) if e["t"] > t + 1 and partner in e["members"]]


def test_a_bad_protocol_names_the_setting():
    data = small(0)
    data["algorithm"]["protocol"] = "gossip"
    with pytest.raises(Exception) as err:
        validate_scenario(data)
    assert "algorithm.protocol" in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["pooled", "pairwise"])
@pytest.mark.parametrize("seed", range(100))
def test_lossy_reordering_runs_complete_safely_with_either_protocol(seed, protocol):
    # 30 % loss, exponential latency (reordering), a 60 m range on a 100 m field, multi-hop
    # pooled rounds: every run completes, no cell covered twice, none held by two owners
    data = small(seed, range=60, **LOSSY)
    data["algorithm"].update(protocol=protocol, max_hops="unlimited", idle="seek")
    r, trace = run(data)
    assert_complete_and_safe(r, trace)
    check_locks(trace)
    assert r["messages"]["dropped"]["loss"] > 0 and r["algorithm"]["rounds"] > 0
    for e in rounds(trace):
        check_round(e, Grid(10, 10, 10.0), {t["id"]: 1.0 for t in TABLE1})
        if protocol == "pairwise":
            assert len(e["members"]) == 2


@pytest.mark.slow
@pytest.mark.parametrize(("range_m", "trial"), [
    (r, k) for r in SHORT["sweep"]["values"] for k in range(8)])
def test_short_ranges_with_seeking_robots_complete_pairwise(range_m, trial):
    """Trials of ``scenarios/short_ranges.yaml`` with pairwise exchanges (the study runs 50
    trials of each protocol; ``docs/studies.md`` gives trial k's seed)."""
    seed = int(np.random.SeedSequence([SHORT["seed"], trial]).generate_state(1)[0])
    from test_rounds_outcome import run as run_fig4
    result, _ = run_fig4(fig4(seed, *SHORT["set"], f"comm.range={range_m}", PAIRWISE))
    assert result["completed"], result["reason"]
    assert result["invariants"]["double_covered_cells"] == 0
