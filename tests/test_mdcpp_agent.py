"""One MDCPP robot driven directly through the robot API (``mdcpp_sim.api.robot``), with a clock,
a body, a radio and telemetry of the test's own: what reaches it that is not a message of its
protocol changes nothing and raises nothing; its knobs do what docs/scenario.md says."""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import pytest
import simpy
from conftest import TABLE1

from agents.mdcpp.agent import MdcppAgent
from agents.mdcpp.params import MdcppParams
from agents.mdcpp.planning.offline import offline_plan
from agents.mdcpp.policies.control import EventControl, PeriodicControl
from agents.mdcpp.protocol.messages import KINDS, OPTIONAL, READERS
from agents.mdcpp.protocol.states import DECISIONS, TABLE, TIMERS, ProtocolError
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.params import ScenarioFacts
from mdcpp_sim.api.robot import CoverResult, Message, RobotContext, RobotSpec, TaskInfo
from mdcpp_sim.deploy.agent_host import HostClock
from mdcpp_sim.deploy.stepping import task_info
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import ScenarioError, validate_scenario
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget

GRID = Grid(6, 6, 10.0)
TEAM = tuple(RobotSpec(id=t["id"], alpha=t["alpha"], v_max=t["v_max"], v_det=t["v_det"],
                       v_int=t["v_int"]) for t in TABLE1[:2])
LEG_S = 5.0  # every leg of the test's body takes this long
UNLIMITED = ScenarioFacts(comm_range_m=math.inf, robot_fails=False, robot_pauses=False)
"""A scenario with unlimited range in which no robot fails or pauses."""


def options(**changes: Any) -> MdcppParams:
    """MDCPP's options as a run of an :data:`UNLIMITED` scenario gives them: the defaults with
    ``changes``, validated, each ``auto`` chosen (``failures: ignore``, ``idle: wait``)."""
    return MdcppParams(name="mdcpp", **changes).resolve(UNLIMITED)


PARAMS = options()  # the defaults, as a run gives them


class Body:
    """Covers a cell in LEG_S seconds; stands at the last covered cell's centroid."""

    def __init__(self, env: simpy.Environment, spec: RobotSpec, log: list) -> None:
        self.env, self._spec, self.log = env, spec, log
        self.at: Point = (0.0, 0.0)

    @property
    def id(self) -> int:
        return self._spec.id

    @property
    def spec(self) -> RobotSpec:
        return self._spec

    def position(self) -> Point:
        return self.at

    def cover(self, cell: Cell) -> Any:
        self.log.append(("cover", self.env.now, cell))
        self.at = GRID.centroid(cell)
        return self.env.timeout(LEG_S, CoverResult(cell, False, self.env.now + LEG_S))

    def move_to(self, point: Point) -> Any:
        self.log.append(("move", self.env.now, point))
        self.at = point
        return self.env.timeout(LEG_S, self.env.now + LEG_S)


class Radio:
    """Records what the robot sends; the test delivers messages with :meth:`deliver`."""

    def __init__(self, env: simpy.Environment, log: list) -> None:
        self.env, self.log = env, log
        self.store = simpy.Store(env)

    def send(self, dst: int, kind: str, body: Any) -> None:
        self.log.append(("send", self.env.now, dst, kind, copy.deepcopy(body)))

    def broadcast(self, kind: str, body: Any) -> None:
        self.log.append(("broadcast", self.env.now, kind, copy.deepcopy(body)))

    def receive(self) -> Any:
        return self.store.get()

    def deliver(self, msg: Message) -> None:
        self.store.put(msg)


class Telemetry:
    def __init__(self, env: simpy.Environment, log: list) -> None:
        self.env, self.log = env, log

    def owned(self, cells: Iterable[Cell]) -> None:
        self.log.append(("owned", self.env.now, sorted(cells)))

    def trace(self, type: str, **fields: Any) -> None:
        self.log.append(("trace", self.env.now, type, fields))


def run_robot(inject: list[tuple[float, Message]], until: float = 60.0, robot: int = 1,
              **params: Any) -> list:
    """Robot ``robot`` (1 or 2) of a two-robot team on a 6 x 6 grid, with messages delivered at
    given times and ``params`` in place of the defaults; returns everything it did (body,
    radio, telemetry), in order."""
    env = simpy.Environment()
    log: list = []
    radio = Radio(env, log)
    task = TaskInfo(grid=GRID, team=TEAM, start=(0.0, 0.0), params=options(**params), seed=3)
    ctx = RobotContext(task=task, body=Body(env, TEAM[robot - 1], log), clock=HostClock(env),
                       radio=radio, telemetry=Telemetry(env, log), rng=np.random.default_rng(5))
    env.process(MdcppAgent(ctx).run())

    def injector() -> Any:
        for t, msg in sorted(inject, key=lambda x: x[0]):
            yield env.timeout(t - env.now)
            radio.deliver(msg)

    env.process(injector())
    env.run(until=until)
    return log


def msg(kind: str, body: Any, t: float, src: int = 2) -> tuple[float, Message]:
    return (t, Message(src=src, dst=1, seq=0, sent_at=t - 0.05, kind=kind, body=body))


# a robot 2 that asks robot 1 to take part in its round: robot 1 answers "here"
DISCOVER = msg("discover", {"rid": [2, 1]}, 12.0)

STRANGERS = [
    msg("covered", {"rid": [2, 1]}, 7.0),  # a kind that is not the protocol's (an internal name)
    msg("run", {"rid": [2, 1]}, 7.0),
    msg("call", {"rid": [2, 1], "members": ["x"]}, 7.5),  # wrong type: raised ValueError before
    msg("call", {"rid": [2, 1], "members": [1, 9]}, 7.5),  # 9 is not a teammate
    msg("call", {"rid": [2, 1]}, 7.5),  # no members
    msg("lock", {"rid": [2, 1], "members": 3}, 8.0),
    msg("locked", {"rid": [2, 1], "position": "here", "alpha": 1.0, "cells": []}, 8.0),
    msg("locked", {"rid": [2, 1], "position": [1.0, 2.0], "alpha": -1, "cells": []}, 8.0),
    msg("prepare", {"rid": [2, 1], "cells": [[99, 0]]}, 8.5),  # outside the grid
    msg("prepare", {"rid": [2, 1], "cells": [[0]]}, 8.5),
    msg("outcome", {"rid": [2, 1], "verdict": "maybe"}, 8.5),
    msg("discover", {"rid": "2-1"}, 9.0),
    msg("discover", {"rid": [2, 1, 0]}, 9.0),
    msg("discover", [2, 1], 9.0),  # a body that is not a map
    msg("discover", {"rid": [2, 1]}, 9.5, src=1),  # not from a teammate: itself
    msg("discover", {"rid": [2, 1]}, 9.5, src=7),  # nor from a stranger
]


def without_malformed(log: list) -> list:
    return [e for e in log if not (e[0] == "trace" and e[2] == "malformed")]


def test_messages_of_no_protocol_kind_or_malformed_bodies_change_nothing():
    plain = run_robot([DISCOVER])
    assert ("send", 12.0, 2, "here", {"rid": [2, 1]}) in plain  # it does answer robot 2
    log = run_robot([DISCOVER, *STRANGERS])  # raises nothing
    assert without_malformed(log) == plain  # changes nothing: same acts at the same times
    reported = [(e[1], e[3]["src"], e[3]["kind"]) for e in log
                if e[0] == "trace" and e[2] == "malformed"]
    assert reported == [(t, m.src, m.kind) for t, m in STRANGERS]


def test_every_protocol_kind_is_an_event_of_the_state_table_and_nothing_else_is():
    env = simpy.Environment()
    task = TaskInfo(grid=GRID, team=TEAM, start=(0.0, 0.0), params=PARAMS, seed=3)
    log: list = []
    ctx = RobotContext(task=task, body=Body(env, TEAM[0], log), clock=HostClock(env),
                       radio=Radio(env, log), telemetry=Telemetry(env, log),
                       rng=np.random.default_rng(5))
    machine = MdcppAgent(ctx).machine
    assert {t.event for t in TABLE} == {*KINDS, *TIMERS, *DECISIONS}
    assert len(KINDS) == 17 and "covered" not in KINDS
    with pytest.raises(ProtocolError, match="no transition for 'covered'"):
        machine.handle("covered")


def test_every_field_a_kind_carries_is_read():
    """A kind's required fields each have a reader, and its optional ones are among those
    every message is checked for (a field left out would never be read)."""
    for name, cls in KINDS.items():
        assert set(cls.REQUIRED) <= set(READERS), name
        assert cls.CARRIED <= set(OPTIONAL), name


# --- the knobs -----------------------------------------------------------------------------


def small(seed: int, **algorithm: Any) -> dict[str, Any]:
    """10 x 10 cells, Table 1's team, 25 random target cells, jitter 0.5, some loss."""
    return {
        "name": "small", "seed": seed, "grid": {"nx": 10, "ny": 10, "cell": 10.0},
        "targets": {"random": {"count": 25, "layout": "clustered"}},
        "robots": {"start": [0.0, 0.0], "jitter": 0.5, "team": TABLE1},
        "comm": {"loss": {"model": "bernoulli", "p": 0.3},
                 "latency": {"model": "exponential", "min": 0.01, "mean": 0.3}},
        "algorithm": {"name": "mdcpp", **algorithm},
    }


def run(data: dict[str, Any], budget: Budget | None = DEFAULT_BUDGET) -> tuple[dict, list[dict]]:
    trace: list[dict] = []
    sc = validate_scenario(data, budget=budget)
    return Simulation(sc, trace=trace.append).run().result, trace


def decisions(trace: list[dict]) -> list[float]:
    """When robots decided: rounds' events and the start of every leg (its transit part)."""
    return [e["t"] for e in trace if e["type"] in ("lock", "unlock", "partition")
            or (e["type"] == "move" and e["mode"] == "transit")]


def on_tick(t: float, hz: float) -> bool:
    return abs(t * hz - round(t * hz)) < 1e-6


def test_control_rate_waits_for_the_next_tick():
    assert EventControl().wait(3.3) == 0.0  # event: act at once
    ten = PeriodicControl(10.0)
    assert ten.wait(0.0) == 0.0 and ten.wait(0.3) == 0.0  # on a tick
    assert ten.wait(0.1 + 0.2) == 0.0  # 0.30000000000000004: on the tick, despite float sums
    assert math.isclose(ten.wait(0.31), 0.09)
    assert math.isclose(PeriodicControl(1.0).wait(12.0001), 0.9999)
    with pytest.raises(ValueError):
        PeriodicControl(0.0)


def test_periodic_control_decides_only_at_ticks():
    event, event_trace = run(small(3))
    periodic, trace = run(small(3, control="periodic", control_hz=1.0))
    assert periodic["config"]["algorithm"]["control_hz"] == 1.0
    assert event["completed"] and periodic["completed"]
    assert periodic["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    times = decisions(trace)
    assert len(times) > 100 and all(on_tick(t, 1.0) for t in times)
    assert sum(not on_tick(t, 1.0) for t in decisions(event_trace)) > 100  # event: any time
    assert periodic["coverage_time_s"] != event["coverage_time_s"]


def test_periodic_control_at_a_high_rate_approaches_event_control():
    event, _ = run(small(3))
    # 1000 ticks a second per robot: over the run budget's events, on purpose
    fast, trace = run(small(3, control="periodic", control_hz=1000.0), budget=None)
    assert all(on_tick(t, 1000.0) for t in decisions(trace))
    assert fast["completed"]
    assert math.isclose(fast["coverage_time_s"], event["coverage_time_s"], rel_tol=0.1)


@pytest.mark.parametrize(("algorithm", "error"), [
    ({"control_hz": 10}, "algorithm.control_hz: only used with algorithm.control: periodic"),
    ({"control": "periodic", "control_hz": 0}, "algorithm.control_hz: must be > 0"),
    ({"control": "sometimes"}, "algorithm.control: must be one of"),
    ({"prepare_tries": -1}, "algorithm.prepare_tries: must be >= 0"),
    ({"rho_scale": -1.0}, "algorithm.rho_scale: must be >= 0"),
])
def test_algorithm_knobs_are_validated(algorithm: dict[str, Any], error: str):
    with pytest.raises(ScenarioError, match=error):
        validate_scenario(small(0, **algorithm), "x.yaml")


def test_periodic_control_defaults_to_10_hz():
    assert validate_scenario(small(0, control="periodic")).algorithm.control_hz == 10.0
    assert validate_scenario(small(0)).algorithm.control_hz is None


def test_prepare_tries_bounds_how_often_a_leader_offers_shares():
    # under 30 % loss a leader that never repeats its prepare aborts rounds it would commit
    _, patient = run(small(1))
    _, hasty = run(small(1, prepare_tries=0))

    def aborts(trace: list[dict]) -> int:
        return sum(e["type"] == "unlock" and e["how"] == "abort" for e in trace)

    assert aborts(hasty) > aborts(patient)


def test_rho_scale_moves_the_offline_goals():
    data = small(0)
    data["robots"]["team"] = [dict(t, alpha=a) for t, a in zip(TABLE1, [3.0, 1.0, 1.0, 1.0],
                                                                 strict=True)]
    plain = validate_scenario(data)
    data["algorithm"]["rho_scale"] = 20.0
    scaled = validate_scenario(data)
    goals = offline_plan(task_info(scaled), 20.0)[0]
    assert goals != offline_plan(task_info(plain), 1.0)[0]
    r, trace = run(data)
    first = next(e for e in trace if e["type"] == "partition")
    assert {int(i): tuple(g) for i, g in first["goals"].items()} == goals
    assert r["completed"]
