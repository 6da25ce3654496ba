"""Rounds with nothing to deal are not held (``docs/protocol.md``, "Nothing to deal"):
``discover`` and ``here`` say when their sender has no swappable cell and no presumption, the
trigger of a neighbourhood that is empty throughout backs off instead of locking it, and so do
the empty robots that answered it."""

from __future__ import annotations

from typing import Any

import pytest
from test_mdcpp_agent import GRID, TEAM, msg, run_robot
from test_result_records import FIG3

from agents.mdcpp.protocol.messages import DISCOVER, HERE, Malformed, read
from mdcpp_sim.api.robot import Message
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

IDS = frozenset(s.id for s in TEAM)


def discovers(log: list) -> list[tuple[float, dict]]:
    """Robot 1's own ``discover`` broadcasts: (time, body)."""
    return [(e[1], e[3]) for e in log if e[0] == "broadcast" and e[2] == DISCOVER]


def sent(log: list, kind: str) -> list[tuple[float, int, dict]]:
    return [(e[1], e[2], e[4]) for e in log if e[0] == "send" and e[3] == kind]


def traced(log: list, type: str) -> list[tuple[float, dict]]:
    return [(e[1], e[3]) for e in log if e[0] == "trace" and e[2] == type]


# --- on the wire ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", [DISCOVER, HERE])
def test_empty_is_true_or_absent(kind: str):
    def body(**extra: Any) -> Message:
        return Message(src=2, dst=1, seq=0, sent_at=0.0, kind=kind, body={"rid": [2, 1], **extra})

    assert read(body(), GRID, IDS, 1).empty is False
    assert read(body(empty=True), GRID, IDS, 1).empty is True
    for bad in (False, 1, "yes", None):
        with pytest.raises(Malformed, match="'empty' must be true"):
            read(body(empty=bad), GRID, IDS, 1)


def test_a_discover_is_empty_exactly_when_the_trigger_has_nothing_to_deal():
    # Robot 1 covers its goal cell and 17 more, one 5 s leg after another, and keeps the leg's
    # cell and reserve = 1 more out of any round: when it asks, it has 18 - legs started - 1
    # swappable cells. With n0 = 2 it first asks at 80 s, with nothing to deal; with n0 = 5 at
    # 65 s, with 3 swappable cells, and again with 2 and 1 before it has none.
    for n0, first, flags in ((2, 80.0, [True, True]), (5, 65.0, [False, False, False, True])):
        log = run_robot([], until=100.0, n0=n0)
        owned = 1 + len(next(e[3]["cells"]["1"] for e in log
                             if e[0] == "trace" and e[2] == "partition"))
        asks = discovers(log)
        assert asks[0][0] == first
        assert ["empty" in b for _, b in asks[:len(flags)]] == flags
        for t, body in asks:
            legs = sum(1 for e in log if e[0] == "cover" and e[1] <= t)
            assert body.get("empty", False) is (owned - legs - 1 <= 0), (t, body)


@pytest.mark.parametrize("empty", [True, False])
def test_an_empty_neighbourhood_holds_no_round(empty: bool):
    # robot 1 asks at 80 s (nothing to deal); robot 2 answers within the discovery window
    here = msg(HERE, {"rid": [1, 1], **({"empty": True} if empty else {})}, 80.01)
    log = run_robot([here], until=100.0)
    if empty:  # after its discovery window (a timeout at a time while robots answer)
        assert [(t > 80.0, b) for t, b in traced(log, "nothing_to_deal")] == [
            (True, {"rid": [1, 1], "members": [1, 2]})]
        assert sent(log, "lock") == []
    else:  # robot 2 may have cells: robot 1, the smallest id, leads the round
        assert traced(log, "nothing_to_deal") == []
        assert [(d, b["rid"]) for _, d, b in sent(log, "lock")][:1] == [(2, [1, 1])]


@pytest.mark.parametrize("empty", [True, False])
def test_an_empty_robot_backs_off_when_an_empty_trigger_asks(empty: bool):
    # Alone, robot 1 asks again and again after it runs out of cells. Robot 2 asks it half a
    # second before its sixth ask: an empty robot 2 makes robot 1 back off (its sixth ask moves
    # at least half a back-off later); a robot 2 that may have cells does not.
    alone = discovers(run_robot([], until=200.0))
    sixth = alone[5][0]
    ask = msg(DISCOVER, {"rid": [2, 1], **({"empty": True} if empty else {})}, sixth - 0.5)
    log = run_robot([ask], until=200.0)
    assert sent(log, HERE) == [(sixth - 0.5, 2, {"rid": [2, 1], "empty": True})]
    times = [t for t, _ in discovers(log)]
    assert times[:5] == [t for t, _ in alone[:5]]
    if empty:
        assert sixth not in times and times[5] > sixth
    else:
        assert times[5] == sixth


@pytest.mark.parametrize("comm", [[], ["comm.range=80"], ["comm.range=100"],
                                  ["comm.range=80", "comm.loss={model: bernoulli, p: 0.3}"],
                                  ["comm.range=100", "algorithm.protocol=pairwise"]])
@pytest.mark.slow
def test_rounds_that_deal_nothing_are_rare(comm: list[str]):
    # Before the rule, 164 of 428, 1,412 of 1,643, 211 of 454 and 1,154 of 1,325 committed
    # rounds over each arm's 10 runs pooled no cell at all, and 365 of 1,195 pairwise exchanges.
    # Now a round pools nothing only when the members with something to deal covered it, or
    # dropped out of the round (under loss, mostly), between their answer and the leader's
    # decision: 0, 1, 0, 11 and 0. (An empty pairwise trigger picks no empty partner: it traces
    # no nothing_to_deal.)
    rounds = empty = asks = 0
    for seed in range(10):
        trace: list[dict] = []
        r = Simulation(load_scenario(FIG3, comm, seed=seed), trace=trace.append).run().result
        assert r["completed"] and r["invariants"]["double_covered_cells"] == 0
        online = [e for e in trace if e["type"] == "partition" and not e.get("initial")]
        rounds += len(online)
        empty += sum(1 for e in online if not any(e["cells"].values()))
        held = [e for e in trace if e["type"] == "nothing_to_deal"]
        assert all(e["robot"] in e["members"] and len(e["members"]) > 1 for e in held)
        asks += len(held)
    assert empty <= 0.1 * rounds, (empty, rounds)
    assert asks > 0 or "algorithm.protocol=pairwise" in comm
