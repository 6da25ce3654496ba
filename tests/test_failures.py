"""Failures over the radio, the robots' side: beacons, presumption, reclaim, hand-back
(docs/protocol.md, "Failures")."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from PIL import Image

from agents.mdcpp.policies.failures import ALONE
from agents.mdcpp.policies.teammates import Heard, Teammates, Tombstone
from agents.mdcpp.protocol.messages import ALIVE, PING, Malformed, read
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import Message
from mdcpp_sim.cli import main
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.kernel.world import OwnershipLedger
from mdcpp_sim.output.figures import MapCanvas
from mdcpp_sim.scenario import ScenarioError, validate_scenario

GRID = Grid(6, 6, 10.0)
TEAM = frozenset({1, 2, 3})
PAPER = Path(__file__).parent.parent / "scenarios" / "paper_fig3.yaml"


def alive(src: int, version: int, sent_at: float, position: list[float], tour: list,
          dead: list | None = None, reach: float = 0.0, kind: str = ALIVE) -> Message:
    return Message(src=src, dst=None, seq=0, sent_at=sent_at, kind=kind,
                   body={"rid": [src, version], "position": position, "tour": tour,
                         "dead": dead or [], "reach": reach})


# --- the beacon on the wire --------------------------------------------------------------------


def test_an_alive_keeps_its_tour_in_the_senders_order():
    m = read(alive(2, 5, 1.0, [3.0, 4.0], [[2, 2], [0, 1], [1, 1]], [[3, 4, 0, [[1, 1]]]], 12.5),
             GRID, TEAM, 1)
    assert (m.src, m.kind, m.round_id) == (2, ALIVE, (2, 5))
    assert m.tour == ((2, 2), (0, 1), (1, 1))  # not sorted
    assert m.dead == ((3, 4, 0, ((1, 1),)),) and m.reach == 12.5 and m.position == (3.0, 4.0)
    assert m.sent_at == 1.0


@pytest.mark.parametrize("body, why", [
    ({"rid": [3, 5]}, "must start with its sender"),
    ({"tour": [[0, 0], [0, 0]]}, "names a cell twice"),
    ({"tour": [[9, 9]]}, "not a free cell"),
    ({"dead": [[7, 1, 0, []]]}, "'dead' must be"),
    ({"dead": [[3, -1, 0, []]]}, "'dead' must be"),
    ({"dead": [[3, 1, 0]]}, "'dead' must be"),
    ({"dead": [[3, 1, 0, [[9, 9]]]]}, "not a free cell"),
    ({"reach": -1.0}, "'reach' must be"),
    ({"reach": math.inf}, "'reach' must be"),
    ({"path": [2, 1]}, "never relayed"),
    ({"seen": [[7, 1]]}, "'seen' must be"),
    ({"seen": [[1, -1]]}, "'seen' must be"),
    ({"seen": [[1, True]]}, "'seen' must be"),
    ({"ask": 1}, "'ask' must be true"),
    ({"views": [[7, 1, []]]}, "'views' must be"),
    ({"views": [[3, 1, [[9, 9]]]]}, "not a free cell"),
])
def test_a_malformed_alive_is_dropped(body: dict[str, Any], why: str):
    m = alive(2, 5, 1.0, [3.0, 4.0], [[0, 0]])
    m.body.update(body)
    with pytest.raises(Malformed, match=why):
        read(m, GRID, TEAM, 1)


def test_beacons_are_never_relayed():
    m = alive(2, 5, 1.0, [3.0, 4.0], [[0, 0]], kind="relay:alive")
    m.body["path"] = [2, 1]
    with pytest.raises(Malformed, match="never relayed"):
        read(m, GRID, TEAM, 1)
    ping = Message(src=2, dst=1, seq=0, sent_at=0.0, kind=PING, body={"rid": [3, 1]})
    with pytest.raises(Malformed, match="must start with its sender"):
        read(ping, GRID, TEAM, 1)


# --- Teammates ----------------------------------------------------------------------------------


def heard(mates: Teammates, m: Message, now: float, here: tuple[float, float]) -> bool:
    return mates.on_alive(read(m, GRID, TEAM, 1), now, here)


def test_teammates_keep_the_newest_beacon_of_each_robot():
    mates = Teammates(1)
    assert mates.view(2) is None and mates.silent_for(2, 5.0) == math.inf
    heard(mates, alive(2, 5, 1.0, [3.0, 4.0], [[0, 0], [1, 0]]), 1.05, (0.0, 0.0))
    assert mates.view(2) == Heard(2, 5, 1.0, 1.05, (3.0, 4.0), ((0, 0), (1, 0)), ())
    heard(mates, alive(2, 4, 2.0, [9.0, 9.0], [[5, 5]]), 2.05, (0.0, 0.0))  # older version
    assert mates.view(2).version == 5 and mates.view(2).position == (3.0, 4.0)
    assert mates.silent_for(2, 3.05) == pytest.approx(1.0)  # it was heard, though
    heard(mates, alive(2, 5, 3.0, [6.0, 8.0], [[0, 0], [1, 0]]), 3.05, (0.0, 0.0))  # a tie
    assert mates.view(2).sent_at == 3.0 and mates.view(2).position == (6.0, 8.0)
    heard(mates, alive(2, 6, 4.0, [6.0, 8.0], [[1, 0]]), 4.05, (0.0, 0.0))
    assert mates.view(2).tour == ((1, 0),)
    assert mates.last_heard_any == 4.05


def test_reach_is_the_farthest_distance_heard_at_or_gossiped():
    mates = Teammates(1)
    heard(mates, alive(2, 1, 0.0, [3.0, 4.0], []), 0.05, (0.0, 0.0))
    assert mates.reach == 5.0
    heard(mates, alive(3, 1, 0.0, [0.0, 1.0], [], reach=2.0), 0.05, (0.0, 0.0))
    assert mates.reach == 5.0  # a nearer robot, a smaller gossip: no change
    heard(mates, alive(3, 2, 1.0, [0.0, 1.0], [], reach=40.0), 1.05, (0.0, 0.0))
    assert mates.reach == 40.0


def test_tombstones_merge_to_the_most_reclaimed_and_report_news():
    mates = Teammates(1)
    assert heard(mates, alive(2, 1, 0.0, [0.0, 0.0], [], dead=[[3, 7, 4, [[2, 2], [2, 3]]]]),
                 0.1, (0.0, 0.0))
    # an older tombstone with no cell it does not know: no news
    assert not heard(mates, alive(2, 2, 1.0, [0.0, 0.0], [], dead=[[3, 5, 0, [[2, 2]]]]),
                     1.1, (0.0, 0.0))
    assert mates.dead == {3: Tombstone(7, 4, frozenset({(2, 2), (2, 3)}))}
    assert mates.reclaimed(3, 7, 4) and mates.reclaimed(3, 6)
    assert not mates.reclaimed(3, 7, 0) and not mates.reclaimed(3, 8, 4)
    # stage 2 of the same version: its first cells too
    assert heard(mates, alive(2, 3, 2.0, [0.0, 0.0], [], dead=[[3, 7, 0, [[0, 0]]]]),
                 2.1, (0.0, 0.0))
    assert mates.reclaimed(3, 7, 0)
    assert mates.reclaimed_cells(3) == {(0, 0), (2, 2), (2, 3)}
    assert mates.reclaimed_cells(3, 7) == {(0, 0), (2, 2), (2, 3)}
    # a later version: only its cells are kept (the robot's later tour is judged by tour_of)
    assert mates.tombstone(3, 9, 0, [(0, 0), (5, 5)]) == {(0, 0), (5, 5)}
    assert mates.tombstones() == [[3, 9, 0, [[0, 0], [5, 5]]]]
    assert mates.reclaimed_cells(3, 8) == frozenset()
    assert mates.tombstone(3, 7, 0, [(1, 1)]) == frozenset()  # older than the newest: no news


def test_gossiped_views_bring_a_newer_tour_but_not_when_or_where_it_was_heard():
    mates = Teammates(1)
    heard(mates, alive(3, 4, 1.0, [5.0, 5.0], [[0, 0], [1, 0], [2, 0]]), 1.1, (0.0, 0.0))
    mates.gossip([(3, 6, ((2, 0),)), (1, 9, ()), (2, 5, ((4, 4),))])
    h = mates.view(3)
    assert (h.version, h.tour, h.gossip) == (6, ((2, 0),), True)
    assert (h.position, h.sent_at, mates.last_heard[3]) == ((5.0, 5.0), 1.0, 1.1)
    assert mates.tour_of(h) == ((2, 0),)  # filtered where it was heard
    assert mates.view(2) is None and mates.view(1) is None  # never heard; itself
    mates.gossip([(3, 5, ((0, 0),))])  # older than what it holds
    assert mates.view(3).version == 6


def test_a_later_tour_keeps_what_its_robot_got_back_and_drops_what_it_never_handed_back():
    mates = Teammates(1)
    mates.tombstone(3, 7, 0, [(2, 2), (2, 3)])
    # robot 3 learnt its tombstone (its beacon lists it), handed the cells back, and a later
    # round gave it (2, 2) again: its tour at version 12 is its own
    heard(mates, alive(3, 12, 5.0, [0.0, 0.0], [[2, 2], [4, 4]], dead=[[3, 7, 0, [[2, 2]]]]),
          5.1, (0.0, 0.0))
    assert mates.tour_of(mates.view(3)) == ((2, 2), (4, 4))
    # silent, it never learnt it: its tour still lists reclaimed cells, which are not its own
    heard(mates, alive(3, 13, 6.0, [0.0, 0.0], [[2, 3], [4, 4]]), 6.1, (0.0, 0.0))
    assert mates.tour_of(mates.view(3)) == ((4, 4),)


# --- whole runs ---------------------------------------------------------------------------------


def paper(events: list[dict], **algorithm: Any) -> dict[str, Any]:
    data = yaml.safe_load(PAPER.read_text())
    data["algorithm"].update(algorithm)
    data["events"] = events
    return data


def run(data: dict[str, Any]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    trace: list[dict[str, Any]] = []
    with Simulation(validate_scenario(data, "<test>"), trace=trace.append) as sim:
        return sim.run().result, trace


def owners_at(trace: list[dict[str, Any]], robot: int, t: float) -> set[tuple[int, int]]:
    """The cells ``robot`` owned and had not covered at ``t``, replayed from the trace's
    ``partition`` events and its ``covered`` events (as the ledger does)."""
    owned: set[tuple[int, int]] = set()
    for e in trace:
        if e["t"] > t:
            break
        if e["type"] == "partition":
            if str(robot) in e["cells"]:
                owned = {tuple(c) for c in e["cells"][str(robot)]}
        elif e["type"] == "covered":
            owned.discard(tuple(e["cell"]))
    return owned


def test_one_robot_fails_at_900_s_and_the_others_cover_its_cells_once():
    """The issue's first test: paper_fig3, robot 3 fails at 900 s, unlimited range, no loss."""
    result, trace = run(paper([{"t": 900, "robot": 3, "do": "fail"}], failures="reclaim"))
    assert result["completed"] and result["cells_covered"] == 400
    assert result["invariants"]["double_covered_cells"] == 0
    assert result["invariants"]["ownership_violations"] == 0
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered)) == 400  # every cell exactly once
    left = owners_at(trace, 3, 900.0)
    assert left  # robot 3 had cells left when it failed
    by = {tuple(e["cell"]): e["robot"] for e in trace if e["type"] == "covered"}
    assert all(by[c] != 3 for c in left)  # covered by the others
    presumed = [e for e in trace if e["type"] == "presumed"]
    assert presumed and all(e["dead"] == 3 and e["t"] > 900 + 60 for e in presumed)
    reclaimed = [e for e in trace if e["type"] == "reclaimed"]
    # in two stages: all but the cells it may still have been covering, then those too
    assert [e["start"] > 0 for e in reclaimed] == [True, False]
    assert reclaimed[1]["t"] - reclaimed[0]["t"] == pytest.approx(60.0, abs=15.0)
    assert {tuple(c) for e in reclaimed for c in e["cells"]} == left
    # the records: the same in result.json
    assert [(p["by"], p["robot"], p["t"]) for p in result["algorithm"]["presumptions"]] == [
        (e["robot"], e["dead"], e["t"]) for e in presumed]
    p = result["algorithm"]["presumptions"][0]
    assert p["evidence"]["pings"] == 3 and p["evidence"]["last_heard_t"] < 900
    assert p["evidence"]["farthest"] <= p["evidence"]["reach"]
    assert [(r["robot"], r["from"] > 0, r["round"]) for r in result["algorithm"]["reclaimed"]] == [
        (3, True, reclaimed[0]["rid"]), (3, False, reclaimed[1]["rid"])]
    assert result["algorithm"]["hand_backs"] == [] and result["invariants"]["double_covered"] == []


@pytest.mark.slow
def test_the_coverage_figure_frames_the_reclaimed_cells(tmp_path):
    data = paper([{"t": 900, "robot": 3, "do": "fail"}], failures="reclaim")
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "--quiet",
                 "--no-report"]) == 0
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    with Image.open(tmp_path / "o" / "coverage.png") as f:
        img = np.asarray(f.convert("RGB"))
    canvas = MapCanvas(Grid(20, 20, 10.0), frozenset(), [1, 2, 3, 4])
    framed = {tuple(c) for r in result["algorithm"]["reclaimed"] for c in r["cells"]}
    for i, j in sorted(framed)[:10]:
        x, y = canvas.px((i + 0.5) * 10.0, j * 10.0)  # the middle of the cell's lower side
        assert tuple(img[round(y) - 3, round(x)]) == (0, 0, 0), (i, j)
    i, j = next((i, j) for i in range(20) for j in range(20)
                if (i, j) not in framed and (i - 1, j) not in framed and (i + 1, j) not in framed
                and (i, j - 1) not in framed and (i, j + 1) not in framed)
    x, y = canvas.px((i + 0.5) * 10.0, j * 10.0)
    assert tuple(img[round(y) - 3, round(x)]) != (0, 0, 0)  # a cell not reclaimed: no frame


def test_without_reclaim_the_same_failure_stops_the_run_incomplete():
    result, _ = run(paper([{"t": 900, "robot": 3, "do": "fail"}]))
    assert not result["completed"] and "do not take over" in result["reason"]
    assert "alive" not in result["messages"]["by_kind"]


def reclaimed_of(trace: list[dict[str, Any]], dead: int) -> set[tuple[int, int]]:
    return {tuple(c) for e in trace if e["type"] == "reclaimed" and e["dead"] == dead
            for c in e["cells"]}


def check_comes_back(result: dict[str, Any], trace: list[dict[str, Any]], robot: int,
                     back: float) -> None:
    """The silent robot was presumed dead and its cells reclaimed; it came back, handed them
    back, and covered none of them but the one its body was in the middle of (a leg is never
    abandoned: whoever took it over yielded it back) and those a later round dealt it again;
    no cell twice, no violation."""
    assert result["completed"]
    assert result["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                    "double_covered": []}
    assert any(e["type"] == "presumed" and e["dead"] == robot for e in trace)
    assert [h["robot"] for h in result["algorithm"]["hand_backs"]] == [robot]
    lost = reclaimed_of(trace, robot)
    assert len(lost) > 10
    hand = [e for e in trace if e["type"] == "hand_back" and e["robot"] == robot]
    assert hand and hand[0]["t"] >= back and {tuple(c) for c in hand[0]["cells"]} <= lost
    after = {tuple(e["cell"]) for e in trace
             if e["type"] == "covered" and e["robot"] == robot and e["t"] >= back}
    yielded = {tuple(c) for e in trace if e["type"] == "yielded" and e["to"] == robot
               for c in e["cells"]}
    again = {tuple(c) for e in trace if e["type"] == "partition" and e["t"] >= hand[0]["t"]
             for c in e["cells"].get(str(robot), ())}
    assert after & lost <= yielded | again and len(after & yielded - again) <= 1


@pytest.mark.slow
def test_a_pause_longer_than_the_detection_timeout_hands_the_cells_back():
    result, trace = run(paper([{"t": 400, "robot": 2, "do": "pause", "until": 600}],
                              failures="reclaim"))
    check_comes_back(result, trace, 2, 600.0)


@pytest.mark.slow
def test_a_blackout_of_one_robot_is_handled_as_a_pause():
    data = paper([], failures="reclaim")
    data["comm"]["blackouts"] = [{"robot": 2, "from": 400, "to": 600}]
    result, trace = run(data)
    check_comes_back(result, trace, 2, 600.0)
    # it covered cells while silent until it suspended (it heard nobody for presume_s / 2)
    silent = [e["t"] for e in trace if e["type"] == "covered" and e["robot"] == 2
              and 400 <= e["t"] < 600]
    assert silent and max(silent) < 400 + 30 + 60  # the leg under way then may be long


@pytest.mark.slow
def test_a_short_pause_is_not_a_failure():
    result, trace = run(paper([{"t": 400, "robot": 2, "do": "pause", "until": 440}],
                              failures="reclaim"))
    assert result["completed"] and result["invariants"]["double_covered_cells"] == 0
    assert not [e for e in trace if e["type"] in ("presumed", "reclaimed", "hand_back")]


@pytest.mark.slow
def test_a_failure_under_loss_and_limited_range_completes_over_50_seeds():
    """Robot 3 fails at 900 s with 30 % loss and a 120 m range. Every run completes with no
    ownership violation, and a cell is covered twice only where robot 3 covered it last and
    failed before any teammate heard of it (``unreported_cells: 1``: each robot goes to be heard
    after every cover nobody holds; docs/protocol.md, "Failures", what is not guaranteed): at
    most one cell a run, the last cell robot 3 covered."""
    doubles = 0
    for seed in range(50):
        result, trace = run(loss_paper(seed, 120))
        assert result["completed"], seed
        assert result["invariants"]["ownership_violations"] == 0, seed
        twice = result["invariants"]["double_covered"]
        assert twice == [e["cell"] for e in trace if e["type"] == "double_covered"]
        assert len(twice) <= 1, (seed, twice)
        if twice:
            last = max((e for e in trace if e["type"] == "covered" and e["robot"] == 3),
                       key=lambda e: e["t"])
            assert twice == [last["cell"]] and last["t"] <= 900, seed
        doubles += len(twice)
    print(f"50 seeds: {doubles} cells covered twice")


def loss_paper(seed: int, rng: float | str, **algorithm: Any) -> dict[str, Any]:
    data = paper([{"t": 900, "robot": 3, "do": "fail"}], failures="reclaim", **algorithm)
    data["seed"] = seed
    data["comm"].update(range=rng, loss={"model": "bernoulli", "p": 0.3})
    return data


@pytest.mark.slow
def test_covering_on_out_of_everybodys_hearing_is_faster_and_covers_twice():
    """``unreported_cells: unlimited``: robot 3 covers on out of everybody's range and fails;
    the 14 cells it covered unheard are reclaimed from its last tour heard and covered again.
    With the default (1) robot 3 kept going back to be heard: no cell twice, a longer run."""
    fast, _ = run(loss_paper(0, 120, unreported_cells="unlimited"))
    safe, _ = run(loss_paper(0, 120))
    assert fast["completed"] and safe["completed"]
    assert fast["invariants"]["double_covered_cells"] == 14
    assert safe["invariants"]["double_covered_cells"] == 0
    assert fast["coverage_time_s"] < safe["coverage_time_s"]


@pytest.mark.parametrize("seed", [2, 19])
def test_two_rounds_never_reclaim_the_same_cells_while_their_leaders_hear_each_other(seed):
    """Unlimited range, 30 % loss: every robot presumes robot 3 at about the same time, and
    with a discover lost two rounds could run at once, each reclaiming the same cells (these
    seeds did, with 11 and 70 ownership violations). A leader that heard a smaller id lately
    that is not in its round leaves the reclaim to that one's round."""
    result, trace = run(loss_paper(seed, "unlimited"))
    assert result["completed"]
    assert result["invariants"]["ownership_violations"] == 0
    assert result["invariants"]["double_covered"] == []
    cells = [tuple(c) for e in trace if e["type"] == "reclaimed" for c in e["cells"]]
    assert len(cells) == len(set(cells))


def test_a_robot_with_unreported_cells_asks_and_a_teammate_answers_with_what_it_holds():
    """``unreported_cells``: every beacon lists the versions its sender holds (``seen``); a
    robot that covered its budget of cells nobody is known to hold asks (``ask``), and any
    teammate that hears it answers it alone, its ``seen`` holding the asker's version."""
    m = read(alive(2, 5, 1.0, [3.0, 4.0], [[0, 0]]), GRID, TEAM, 1)
    assert m.seen == () and m.ask is False
    raw = alive(2, 5, 1.0, [3.0, 4.0], [[0, 0]])
    raw.body.update(seen=[[1, 7], [3, 0]], ask=True)
    m = read(raw, GRID, TEAM, 1)
    assert m.seen == ((1, 7), (3, 0)) and m.ask is True
    mates = Teammates(1)
    heard(mates, alive(2, 5, 1.0, [3.0, 4.0], [[0, 0]]), 1.05, (0.0, 0.0))
    heard(mates, alive(3, 2, 1.0, [3.0, 4.0], []), 1.05, (0.0, 0.0))
    assert mates.seen() == [[2, 5], [3, 2]]


@pytest.mark.slow
def test_asking_for_witnesses_costs_beacons_not_cells_in_full_range():
    """With everyone in reach each cover is heard at once: the witness rule only adds the
    asks and their answers (``unlimited`` sends none), and every cell is still covered once."""
    result, _ = run(paper([{"t": 900, "robot": 3, "do": "fail"}], failures="reclaim"))
    plain, _ = run(paper([{"t": 900, "robot": 3, "do": "fail"}], failures="reclaim",
                         unreported_cells="unlimited"))
    for r in (result, plain):
        assert r["completed"] and r["invariants"]["double_covered"] == []
    assert result["messages"]["by_kind"]["alive"]["sent"] > (
        plain["messages"]["by_kind"]["alive"]["sent"] + 300)


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", [{"protocol": "pairwise"}, {"max_hops": 1}])
def test_reclaim_works_under_either_protocol_and_one_hop_rounds(algorithm):
    result, trace = run(paper([{"t": 900, "robot": 3, "do": "fail"}], failures="reclaim",
                              **algorithm))
    assert result["completed"] and result["invariants"]["double_covered"] == []
    assert result["invariants"]["ownership_violations"] == 0
    assert reclaimed_of(trace, 3) == owners_at(trace, 3, 900.0)


def test_a_team_of_two_survives_the_failure_of_one():
    data = paper([{"t": 900, "robot": 2, "do": "fail"}], failures="reclaim")
    data["robots"]["team"] = data["robots"]["team"][:2]
    result, trace = run(data)
    assert result["completed"] and result["invariants"]["double_covered"] == []
    assert reclaimed_of(trace, 2) == owners_at(trace, 2, 900.0)


def pair(seed: int, events: list[dict[str, Any]], **algorithm: Any) -> dict[str, Any]:
    """Two robots starting side by side on 4 x 4 cells of 5 m, with ``failures: reclaim``."""
    return {"name": "pair", "seed": seed, "grid": {"nx": 4, "ny": 4, "cell": 5.0},
            "targets": {"cells": [[0, 0], [3, 3]]},
            "robots": {"start": [0.0, 0.0], "jitter": 0.0, "team": [
                {"id": 1, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.10},
                {"id": 2, "alpha": 1.0, "v_max": 2.0, "v_det": 0.8, "v_int": 0.12}]},
            "algorithm": {"name": "mdcpp", "failures": "reclaim", **algorithm},
            "events": events}


def check_survivor_covers_all_once(result: dict[str, Any], trace: list[dict[str, Any]],
                                   survivor: int, dead: list[int], t: float) -> list[dict]:
    """Every cell once, the dead robots' cells left at ``t`` reclaimed and covered by the
    survivor, on the documented evidence; returns the ``presumed`` events."""
    assert result["completed"] and result["cells_covered"] == 16
    assert result["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                    "double_covered": []}
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered)) == 16
    presumed = [e for e in trace if e["type"] == "presumed"]
    assert sorted((e["robot"], e["dead"]) for e in presumed) == [(survivor, d) for d in dead]
    by = {tuple(e["cell"]): e["robot"] for e in trace if e["type"] == "covered"}
    for d in dead:
        assert reclaimed_of(trace, d) >= owners_at(trace, d, t)
        assert all(by[c] == survivor for c in reclaimed_of(trace, d))
    for e in presumed:  # within reach, or beyond it once alone: silent ALONE x presume_s
        if e.get("alone"):
            assert e["farthest"] > e["reach"] and e["t"] >= e["last_heard_t"] + ALONE * 60.0
        else:
            assert e["farthest"] <= e["reach"] and "alone" not in e
    return presumed


@pytest.mark.parametrize("unreported", [1, "unlimited"])
def test_a_pair_whose_second_fails_early_completes(unreported):
    """The two start side by side; robot 2 fails before robot 1 has heard it from farther than
    a few metres, so robot 1's reach (grown only by hearing someone) can never cover where it
    could be: it presumes it once alone on the evidence it has (silent ``ALONE x presume_s``,
    at its last position), and reclaims. Failing later, robot 2 is presumed within reach.
    These runs went on to the time limit, the survivor never presuming."""
    alone = set()
    for seed in (1, 2):
        for t in (1, 5, 13, 20, 30):
            result, trace = run(pair(seed, [{"t": t, "robot": 2, "do": "fail"}],
                                     unreported_cells=unreported))
            presumed = check_survivor_covers_all_once(result, trace, 1, [2], t)
            assert reclaimed_of(trace, 2), (seed, t)
            alone |= {t for e in presumed if e.get("alone")}
            evidence = result["algorithm"]["presumptions"][0]["evidence"]
            assert evidence.get("alone", False) == bool(presumed[0].get("alone")), (seed, t)
    assert alone == {1, 5, 13}  # later, robot 1 had heard robot 2 far enough off


def test_the_last_of_three_whose_teammates_fail_early_completes():
    """The same with a third robot failing too: the survivor hears nobody, so it presumes
    nobody until alone on the evidence it has; then both, beyond its short reach."""
    data = pair(1, [{"t": 5, "robot": 2, "do": "fail"}, {"t": 5, "robot": 3, "do": "fail"}])
    data["robots"]["team"].append({"id": 3, "alpha": 1.0, "v_max": 2.5, "v_det": 0.9,
                                   "v_int": 0.11})
    result, trace = run(data)
    presumed = check_survivor_covers_all_once(result, trace, 1, [2, 3], 5.0)
    assert all(e.get("alone") for e in presumed)


def at_300(robots: list[int], do: str = "fail") -> list[dict[str, Any]]:
    return [{"t": 300, "robot": k, "do": do} | ({"until": 1e9} if do == "pause" else {})
            for k in robots]


def check_every_cell_once(result: dict[str, Any], trace: list[dict[str, Any]]) -> None:
    assert result["completed"] and result["cells_covered"] == 400
    assert result["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                    "double_covered": []}
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered)) == 400


@pytest.mark.slow
@pytest.mark.parametrize("do", ["fail", "pause"])
def test_a_lone_survivor_concludes_it_is_alone_and_covers_everything(do):
    """Robots 1-3 fall silent at 300 s for good. Robot 4 hears nobody, so it may be the one cut
    off: it suspends and visits each teammate's last position. Once it has been at all of them
    and heard nobody for ``ALONE x presume_s``, it presumes them dead and covers their cells."""
    result, trace = run(paper(at_300([1, 2, 3], do), failures="reclaim"))
    check_every_cell_once(result, trace)
    presumed = [e for e in trace if e["type"] == "presumed"]
    assert {(e["robot"], e["dead"]) for e in presumed} == {(4, 1), (4, 2), (4, 3)}
    last_heard = max(e["t"] for e in trace if e["type"] in ("covered", "partition")
                     and e["robot"] in (1, 2, 3) and e["t"] <= 300)
    assert min(e["t"] for e in presumed) >= last_heard + ALONE * 60.0  # presume_s: 60
    by = {tuple(e["cell"]): e["robot"] for e in trace if e["type"] == "covered"}
    for dead in (1, 2, 3):
        assert all(by[c] == 4 for c in owners_at(trace, dead, 300.0))


def test_a_team_of_two_presumes_a_robot_paused_for_ever():
    data = paper([{"t": 300, "robot": 2, "do": "pause", "until": 1e9}], failures="reclaim")
    data["robots"]["team"] = data["robots"]["team"][:2]
    result, trace = run(data)
    assert result["completed"] and result["invariants"]["double_covered"] == []
    assert {(e["robot"], e["dead"]) for e in trace if e["type"] == "presumed"} == {(1, 2)}
    assert reclaimed_of(trace, 2) == owners_at(trace, 2, 300.0)


@pytest.mark.slow
@pytest.mark.parametrize("failed", [[3], [2, 3], [1, 2, 3]])
def test_simultaneous_failures_complete_over_20_seeds(failed):
    """One, two or three robots fail at 300 s: over 20 seeds every run completes, every cell
    once, and no robot covers a cell another owns."""
    for seed in range(20):
        data = paper(at_300(failed), failures="reclaim")
        data["seed"] = seed
        result, trace = run(data)
        check_every_cell_once(result, trace)
        assert {e["dead"] for e in trace if e["type"] == "presumed"} == set(failed), seed


def test_validation_notes_failures_ignore_with_failing_robots(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(
        paper([{"t": 900, "robot": 3, "do": "fail"}])))
    assert main(["validate", str(tmp_path / "s.yaml")]) == 0
    assert ("note: robot 3 fails (events) and the team will not take over their cells "
            "with these mdcpp options") in capsys.readouterr().err
    assert main(["validate", str(tmp_path / "s.yaml"), "--set",
                 "algorithm.failures=reclaim"]) == 0
    assert "note" not in capsys.readouterr().err
    assert main(["validate", str(tmp_path / "s.yaml"), "--set", "algorithm.failures=reclaim",
                 "--set", "algorithm.presume_s=15"]) == 2
    assert "algorithm.presume_s: 15 s is shorter than two heartbeats" in capsys.readouterr().err
    for bad in ("0", "-1", "1.5", "some"):
        assert main(["validate", str(tmp_path / "s.yaml"), "--set", "algorithm.failures=reclaim",
                     "--set", f"algorithm.unreported_cells={bad}"]) == 2
        assert ("algorithm.unreported_cells: must be a whole number of cells >= 1 or "
                "'unlimited'") in capsys.readouterr().err


@pytest.mark.parametrize(("knob", "needs"), [
    ("heartbeat_s", "beacons: algorithm.failures: reclaim or idle: rendezvous"),
    ("presume_s", "algorithm.failures: reclaim"),
])
def test_a_beacon_knob_without_beacons_is_an_error_naming_what_it_needs(knob, needs):
    data = paper([])
    data["algorithm"][knob] = 25
    with pytest.raises(ScenarioError, match=f"algorithm.{knob}: 25 is only used with {needs}"):
        validate_scenario(data, "<test>")
    data["algorithm"]["failures"] = "reclaim"
    assert getattr(validate_scenario(data, "<test>").algorithm, knob) == 25


# --- the kernel's ledger: dormant claims ----------------------------------------------------


@pytest.mark.parametrize("released_at, violations", [(35.0, 0), (45.0, 1)])
def test_a_silent_robots_claims_are_dormant_until_it_is_heard_again(released_at, violations):
    ledger = OwnershipLedger([(0, 0), (1, 0)], bound=30.0)
    ledger.change(1, [(0, 0), (1, 0)], [], 0.0, set())
    ledger.mute(1, 1.0)  # robot 1 falls silent: its claims still own the cells
    ledger.finish(100.0, set())
    assert ledger.violations == 0
    ledger.change(2, [(0, 0)], [], 2.0, set())  # taken over: a dormant claim beside a live one
    ledger.finish(100.0, set())
    assert ledger.violations == 0
    ledger.unmute(1, 5.0)  # heard again: two live owners of (0, 0) from t = 5
    ledger.change(1, [], [(0, 0)], released_at, set())  # handed back
    assert ledger.violations == violations
    ledger.finish(200.0, set())
    assert ledger.violations == violations


@pytest.mark.slow
def test_a_joiner_with_beacons_on_is_heard_and_covers_cells():
    data = paper([{"t": 1500, "robot": 5, "do": "join", "start": [0.0, 0.0]}],
                 failures="reclaim")
    data["robots"]["team"].append({"id": 5, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0,
                                   "v_int": 0.10})
    result, _ = run(data)
    assert result["completed"] and result["algorithm"]["presumptions"] == []
    assert result["invariants"]["double_covered"] == []
    assert result["robots"][4]["cells_covered"] > 0
