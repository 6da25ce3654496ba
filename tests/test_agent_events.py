"""The kernel takes an agent's trace event only if its kind is declared and its fields are
plain, bounded JSON (a ``partition`` naming the team's robots and the grid's free cells), and
a command only if the robot's body and the grid allow it: anything else is dropped and
counted, and the run goes on as if it had not been sent."""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import msgpack
import pytest

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.deploy.local_team import LocalTeam
from mdcpp_sim.deploy.records import Command, Cover, Input, Move, Owned, Trace
from mdcpp_sim.deploy.stepping import Report
from mdcpp_sim.kernel.agent_events import MAX_DEPTH, MAX_STRING, EventCheck, Refused
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
GRID = Grid(4, 3, 10.0, frozenset({(3, 2)}))  # 12 cells, (3, 2) blocked
CHECK = EventCheck({"lock": None, "note": None}, GRID, (1, 2, 3))

PARTITION = {"members": [1, 2], "cells": {"1": [[0, 0], [1, 0]], "2": [[3, 1]]},
             "positions": {"1": [5.0, 5.0], "2": [35.0, 15.0]}, "rid": [1, 4], "leader": 1}
INITIAL = {"initial": True, "members": [1, 2, 3], "goals": {"1": [0, 0], "2": [1, 1], "3": [2, 2]},
           "cells": {"1": [], "2": [[2, 0]], "3": []}, "start": [0.0, 0.0]}

TAKEN = [
    ("lock", {"rid": [1, 2], "leader": 1, "members": [1, 2]}),
    ("note", {}),
    ("note", {"a": None, "b": True, "c": -(2**63 - 1), "d": 1.5e300, "e": "x" * MAX_STRING}),
    ("note", {"deep": [[[[[[[1]]]]]]]}),  # 7 lists below the fields: depth 8
    ("search_start", {"mode": "seek"}),
    ("search_end", {"why": "cells"}),
    ("partition", PARTITION),
    ("partition", INITIAL),
    ("plan", {"start": [5.0, 5.0], "cells": [[1, 0], [2, 0]]}),
    ("plan", {"start": [0, 0], "cells": []}),
]


@pytest.mark.parametrize(("kind", "fields"), TAKEN, ids=lambda x: str(x)[:30])
def test_declared_kinds_of_plain_bounded_fields_are_taken(kind, fields):
    CHECK.check(kind, fields)


def _with(base: dict[str, Any], **changes: Any) -> dict[str, Any]:
    out = copy.deepcopy(base)
    out.update(changes)
    return out


REFUSED = {
    "an undeclared kind": ("nothing", {}, "not one its algorithm declares"),
    "a kernel's kind": ("covered", {"cell": [0, 0]}, "not one its algorithm declares"),
    "a kind that is not a string": (7, {}, "not one its algorithm declares"),
    "fields that are not a map": ("note", [1, 2], "not a map"),
    "bytes": ("note", {"blob": b"\x00" * 8}, "fields.blob: a bytes is not plain JSON"),
    "nan": ("note", {"x": math.nan}, "fields.x: nan is not a finite number"),
    "inf deep down": ("note", {"x": [1, {"y": -math.inf}]}, "fields.x: -inf is not a finite"),
    "an int past 64 bits": ("note", {"x": 2**64}, "an integer beyond 64 bits"),
    "a long string": ("note", {"x": "x" * (MAX_STRING + 1)}, "a string of over"),
    "a deep nest": ("note", {"x": [[[[[[[[1]]]]]]]]}, f"nested over {MAX_DEPTH} deep"),
    "too many values": ("note", {"x": [0] * (4096 + 8 * 12)}, "too many values"),
    "a key that is not a string": ("note", {"x": {1: 2}}, "a key that is not a string"),
    "a set": ("note", {"x": {1, 2}}, "a set is not plain JSON"),
    "members a string": ("partition", _with(PARTITION, members="x"), "'members' must be"),
    "members empty": ("partition", _with(PARTITION, members=[]), "'members' must be"),
    "a member twice": ("partition", _with(PARTITION, members=[1, 1]), "'members' must be"),
    "a stranger": ("partition", _with(PARTITION, members=[1, 9]), "'members' must be"),
    "a bool member": ("partition", _with(PARTITION, members=[True, 2]), "'members' must be"),
    "cells of a non-member": ("partition", _with(PARTITION, cells={"3": [[0, 0]]}),
                              "'cells' must map its members"),
    "cells a list": ("partition", _with(PARTITION, cells=[[0, 0]]), "'cells' must map"),
    "a cell off the grid": ("partition", _with(PARTITION, cells={"1": [[4, 0]]}), "free cells"),
    "a blocked cell": ("partition", _with(PARTITION, cells={"1": [[3, 2]]}), "free cells"),
    "a cell of three": ("partition", _with(PARTITION, cells={"1": [[0, 0, 0]]}), "free cells"),
    "a float cell": ("partition", _with(PARTITION, cells={"1": [[0.0, 0]]}), "free cells"),
    "initial a string": ("partition", _with(INITIAL, initial="yes"), "'initial' must be"),
    "a goal off the grid": ("partition", _with(INITIAL, goals={"1": [9, 9]}), "'goals' must"),
    "a position of one": ("partition", _with(PARTITION, positions={"1": [5.0]}),
                          "'positions' must"),
    "a plan through a blocked cell": ("plan", {"start": [0.0, 0.0], "cells": [[3, 2]]},
                                      "a plan's 'cells' must be free cells"),
    "a plan of no cells": ("plan", {"start": [0.0, 0.0]}, "a plan's 'cells' must be"),
    "a plan from nowhere": ("plan", {"cells": [[0, 0]]}, "a plan's 'start' must be"),
    "a plan from a bool": ("plan", {"start": [True, 0.0], "cells": []}, "'start' must be"),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_anything_else_is_refused_saying_why(case):
    kind, fields, why = REFUSED[case]
    with pytest.raises(Refused, match=None) as e:
        CHECK.check(kind, fields)
    assert why in str(e.value)


# --- in a run -------------------------------------------------------------------------------

FORGED = [Trace("note", {"blob": b"\x00" * 64}), Trace("partition", {"members": "x"}),
          Trace("covered", {"cell": [0, 0]}), Trace("lock", {"t": math.inf, "rid": [1, 1]}),
          Trace("search_start", {"mode": math.nan})]
"""What a hostile agent with a valid identity could write into its report."""


class ForgingTeam(LocalTeam):
    """The in-process team; robot 1's every report also carries ``forged`` (or, in a
    ``remote`` run, the same through the wire form a report takes between processes)."""

    def __init__(self, sim: Simulation, remote: bool, forged: list[Command] = FORGED) -> None:
        super().__init__(sim.scenario, sim.bus.session, sim.run_id)
        self.remote, self.forged, self.commands = remote, 0, forged

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        reports = super().step(due)
        if 1 in reports:
            r = reports[1]
            r.commands = [*r.commands, *self.commands]
            if self.remote:
                reports[1] = Report.unpack(r.pack())
            self.forged += len(self.commands)
        return reports


def run(tamper: Callable[[Simulation], LocalTeam] | None
        ) -> tuple[dict[str, Any], list[dict], Simulation]:
    sc = load_scenario(SCENARIOS / "paper_fig3.yaml", seed=3)
    trace: list[dict] = []
    kwargs = {} if tamper is None else {"team": tamper}
    with Simulation(sc, trace=trace.append, **kwargs) as sim:
        result = sim.run().result
    return result, trace, sim


@pytest.mark.parametrize("remote", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["inprocess", "wire"])
def test_forged_trace_events_change_nothing_but_the_count(remote):
    plain, plain_trace, _ = run(None)
    teams: list[ForgingTeam] = []
    forged, trace, sim = run(lambda s: teams.append(ForgingTeam(s, remote)) or teams[0])
    assert teams[0].forged > 100
    assert forged["kernel"]["rejected"]["malformed"] == teams[0].forged == sim.refused
    forged["kernel"]["rejected"]["malformed"] = 0
    assert forged == plain and trace == plain_trace  # not one forged event in the trace
    assert len(sim.refusals) == 5 and sim.refusals[0].startswith("robot 1: its 'note' event")
    json.loads(json.dumps(forged, allow_nan=False))  # strict JSON
    msgpack.packb(forged)


IMPOSSIBLE = [Owned(((0, 20),), ()), Cover((20, 0)), Cover((2**62, 0)), Move((-1.0, 5.0)),
              Move((1e300, 0.0)), Cover((-1, 3)), Owned(((2, 2),), ((-5, 0),))]
"""Commands no body on paper_fig3's 20 x 20 grid can carry out, whatever its state: cells and
points outside the grid (the host would have refused the call; these came past it)."""


@pytest.mark.parametrize("remote", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["inprocess", "wire"])
def test_impossible_commands_are_refused_and_counted_and_change_nothing(remote):
    plain, plain_trace, _ = run(None)
    teams: list[ForgingTeam] = []
    forged, trace, sim = run(lambda s: teams.append(ForgingTeam(s, remote, IMPOSSIBLE))
                             or teams[0])
    assert teams[0].forged > 100
    assert forged["kernel"]["rejected"]["malformed"] == teams[0].forged == sim.refused
    forged["kernel"]["rejected"]["malformed"] = 0
    assert forged == plain and trace == plain_trace
    kinds = [r.split(" command at t=")[0] for r in sim.refusals]
    assert kinds == [f"robot 1: its {c.KIND}" for c in IMPOSSIBLE][:len(kinds)]
    why = r"(a leg is in progress|outside the grid|outside E0|is not a cell of the grid)$"
    assert all(re.search(why, r) for r in sim.refusals), sim.refusals
    assert sim.refusals[0] == ("robot 1: its owned command at t=0: robot 1 claimed or released "
                               "cell (0, 20), which is not a cell of the grid")
