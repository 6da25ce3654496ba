"""One run: build the world from a scenario, step the clock, collect the result.

:class:`Simulation` is the kernel's top level. It owns the SimPy environment, the bodies, the
world's records and the bus, runs one agent process per robot, and steps the clock until every
cell is covered, nothing is left to happen, or the time limit is reached (see
``docs/architecture.md`` for how stepping and the bus fit together).
"""

from __future__ import annotations

import importlib
import math
import time
import uuid
from collections.abc import Generator, Iterable
from dataclasses import dataclass, field
from typing import Any

import simpy

from mdcpp_sim import __version__
from mdcpp_sim.body import KernelBody
from mdcpp_sim.bus import Bus
from mdcpp_sim.grid import Cell, Grid
from mdcpp_sim.lower_bound import fluid_lower_bound
from mdcpp_sim.random_streams import RandomStreams
from mdcpp_sim.robot_api import Agent, RobotContext, RobotSpec, TaskInfo
from mdcpp_sim.scenario import Scenario
from mdcpp_sim.targets import make_targets
from mdcpp_sim.world import TraceSink, World

AGENT_CLASSES = {
    "sweeping": "agents.sweeping:SweepingAgent",
    "mdcpp": "agents.mdcpp.agent:MdcppAgent",
}


class RunError(Exception):
    """A run that could not be carried out (an agent crashed, the bus failed)."""


def agent_class(algorithm: str) -> type:
    """The agent class that implements ``algorithm``."""
    module, _, name = AGENT_CLASSES[algorithm].partition(":")
    return getattr(importlib.import_module(module), name)


class KernelClock:
    """The :class:`robot_api.Clock` of in-process agents: SimPy's own clock."""

    def __init__(self, env: simpy.Environment) -> None:
        self._env = env

    @property
    def now(self) -> float:
        return self._env.now

    def timeout(self, delay: float) -> simpy.Event:
        return self._env.timeout(delay)

    def event(self) -> simpy.Event:
        return self._env.event()

    def any_of(self, events: Iterable[simpy.Event]) -> simpy.Event:
        return self._env.any_of(list(events))


class KernelTelemetry:
    """The :class:`robot_api.Telemetry` of in-process agents."""

    def __init__(self, env: simpy.Environment, world: World, robot: int) -> None:
        self._env, self._world, self._robot = env, world, robot

    def owned(self, cells: Iterable[Cell]) -> None:
        self._world.declare_owned(self._robot, cells, self._env.now)

    def trace(self, type: str, **fields: Any) -> None:
        self._world.emit({"t": self._env.now, "type": type, "robot": self._robot, **fields})


@dataclass
class RunOutcome:
    """What a run produced: the deterministic result, wall-clock timing, and the live objects
    (world and bodies) for figures."""

    result: dict[str, Any]
    timing: dict[str, float]
    world: World
    bodies: dict[int, KernelBody]
    extra: dict[str, Any] = field(default_factory=dict)


def team_specs(scenario: Scenario) -> tuple[RobotSpec, ...]:
    return tuple(
        RobotSpec(id=r.id, alpha=r.alpha, v_max=r.v_max, v_det=r.v_det, v_int=r.v_int)
        for r in sorted(scenario.robots.team, key=lambda r: r.id)
    )


class Simulation:
    """One run of one scenario."""

    def __init__(
        self, scenario: Scenario, trace: TraceSink | None = None, run_id: str | None = None
    ) -> None:
        t0 = time.perf_counter()
        self.scenario = scenario
        self.run_id = run_id or uuid.uuid4().hex[:12]
        self.env = simpy.Environment()
        self.streams = RandomStreams(scenario.seed)
        g = scenario.grid
        self.grid = Grid(g.nx, g.ny, g.cell)
        self.team = team_specs(scenario)
        self.targets = make_targets(scenario.targets, self.grid, self.streams.get("targets"))
        self.world = World(self.grid, self.targets, scenario.limits.handover_bound_s, trace)
        self.task = TaskInfo(
            grid=self.grid,
            team=self.team,
            start=tuple(scenario.robots.start),
            algorithm=scenario.algorithm.name,
            params=scenario.algorithm.model_dump(mode="json"),
            seed=scenario.seed,
        )
        jitter = scenario.robots.jitter
        self.bodies = {
            s.id: KernelBody(
                self.env,
                s,
                self.world,
                self.task.start,
                jitter,
                self.streams.get(f"jitter/{s.id}/transit"),
                self.streams.get(f"jitter/{s.id}/in_cell"),
            )
            for s in self.team
        }
        bodies = self.bodies
        self.bus = Bus(self.env, scenario.comm, self.streams, self.run_id,
                       lambda rid: bodies[rid].position(), [s.id for s in self.team])
        self._setup_s = time.perf_counter() - t0

    def _context(self, spec: RobotSpec) -> RobotContext:
        return RobotContext(
            task=self.task,
            body=self.bodies[spec.id],
            clock=KernelClock(self.env),
            radio=self.bus.radio(spec.id),
            telemetry=KernelTelemetry(self.env, self.world, spec.id),
            rng=self.streams.get(f"agent/{spec.id}"),
        )

    def run(self) -> RunOutcome:
        """Run to the end and return the outcome; the bus is closed whatever happens."""
        try:
            t0 = time.perf_counter()
            cls = agent_class(self.scenario.algorithm.name)
            for spec in self.team:
                agent: Agent = cls(self._context(spec))
                self.env.process(_guarded(spec.id, agent.run()))
            reason = self._step()
            wall = time.perf_counter() - t0
        finally:
            self.bus.close()
        result = self._result(reason)
        end = self.env.now
        timing = {
            "setup_s": self._setup_s,
            "run_s": wall,
            "simulated_s": end,
            "sim_per_wall": end / wall if wall > 0 else math.inf,
        }
        return RunOutcome(result=result, timing=timing, world=self.world, bodies=self.bodies)

    def _step(self) -> str | None:
        """Step the clock; returns why the run stopped short, or None when every cell is covered."""
        env, world, limit = self.env, self.world, self.scenario.limits.max_time_s
        while not world.all_covered:
            if env.peek() > env.now:
                self.bus.settle()
            nxt = env.peek()
            if nxt == math.inf:
                left = self.grid.n_cells - len(world.covered)
                return f"no robot has anything left to do, {left} cells uncovered"
            if nxt > limit:
                env.run(until=limit)
                return f"time limit of {limit:g} s reached"
            try:
                env.step()
            except AgentCrash as e:
                raise RunError(str(e)) from e.__cause__
        return None

    def _result(self, reason: str | None) -> dict[str, Any]:
        w, sc = self.world, self.scenario
        end = self.env.now
        completed = reason is None
        coverage_time = w.last_covered_at if completed else None
        w.ledger.finish(end, w.covered)
        n_targets = len(self.targets)
        bound = fluid_lower_bound(
            self.team, self.grid.cell, self.grid.n_cells - n_targets, n_targets, sc.robots.jitter
        )
        robots = []
        for s in self.team:
            b = self.bodies[s.id]
            busy = b.busy_time_at(end)
            robots.append(
                {
                    "id": s.id,
                    "distance_m": _r(b.distance),
                    "cells_covered": b.cells_covered,
                    "target_cells_covered": b.target_cells_covered,
                    "busy_time_s": _r(busy),
                    "idle_time_s": _r(end - busy),
                }
            )
        return {
            "mdcpp_sim": __version__,
            "scenario": sc.name,
            "algorithm": sc.algorithm.name,
            "seed": sc.seed,
            "completed": completed,
            "reason": reason,
            "coverage_time_s": _r(coverage_time),
            "end_time_s": _r(end),
            "cells_total": self.grid.n_cells,
            "cells_covered": len(w.covered),
            "target_cells": n_targets,
            "targets": [list(c) for c in sorted(self.targets, key=lambda c: (c[1], c[0]))],
            "total_distance_m": _r(sum(b.distance for b in self.bodies.values())),
            "lower_bound_s": _r(bound),
            "ratio_to_lower_bound": _r(coverage_time / bound) if coverage_time and bound else None,
            "robots": robots,
            "invariants": {
                "double_covered_cells": w.double_covered,
                "ownership_violations": w.ledger.violations,
            },
            "repartitions": w.repartitions,
            "messages": self.bus.stats(),
            "config": sc.to_dict(),
        }


def _r(x: float | None) -> float | None:
    """Round for the record: 9 decimals keeps microsecond detail and readable JSON."""
    return None if x is None else round(float(x), 9)


class AgentCrash(Exception):
    """An agent's process raised: a bug in robot logic, reported with the robot's id."""


def _guarded(robot: int, process: Generator[Any, Any, Any]) -> Generator[Any, Any, Any]:
    try:
        return (yield from process)
    except Exception as e:
        raise AgentCrash(f"robot {robot}'s agent crashed: {type(e).__name__}: {e}") from e


