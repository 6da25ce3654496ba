"""One run: build the world from a scenario, step kernel and agents together, collect the result.

:class:`Simulation` is the kernel's top level. It owns the SimPy environment, the bodies, the
world's records and the bus, and steps a *team* of agent hosts
(:mod:`mdcpp_sim.deploy.local_team`) until every cell is covered, nothing is left to happen, or
the time limit is reached (``docs/architecture.md`` explains the stepping).

A simulation holds a zenoh session from construction on; use it as a context manager, which
closes the team and the bus on every path (``run`` closes them too)::

    with Simulation(scenario) as sim:
        outcome = sim.run()
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable
from contextlib import AbstractContextManager, ExitStack
from dataclasses import dataclass
from typing import Any

import simpy

from mdcpp_sim import RESULT_SCHEMA, __version__
from mdcpp_sim.api.algorithm import OnFailure, round_record
from mdcpp_sim.api.grid import Cell
from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.api.paths import paths_of
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import RobotSpec
from mdcpp_sim.comm.bus import Bus
from mdcpp_sim.comm.keys import new_run_id
from mdcpp_sim.deploy.local_team import TeamFactory, local_team
from mdcpp_sim.deploy.records import (
    Cover,
    Covered,
    Deliver,
    Input,
    Move,
    Moved,
    Owned,
    PartStarted,
    Trace,
)
from mdcpp_sim.deploy.stepping import Report, advance, no_rejections, task_info
from mdcpp_sim.errors import BusError, InputError, RunError, WriteError
from mdcpp_sim.kernel.agent_events import EventCheck, Refused
from mdcpp_sim.kernel.body import KernelBody
from mdcpp_sim.kernel.lower_bound import blind_lower_bound, fluid_lower_bound
from mdcpp_sim.kernel.pacing import Pacer
from mdcpp_sim.kernel.ros2_body import RealRobots, Ros2Body, Ros2Link
from mdcpp_sim.kernel.targets import make_targets
from mdcpp_sim.kernel.team_events import TeamEvents
from mdcpp_sim.kernel.world import TraceSink, World
from mdcpp_sim.scenario import Scenario, algorithm_spec

_KERNEL_FIELDS = frozenset(("t", "type", "robot"))
"""The fields of an agent's trace event that the kernel writes, whatever the agent sends."""
MAX_REFUSALS = 5
"""How many refused agent commands and events a run keeps the reason of
(:attr:`Simulation.refusals`)."""


@dataclass
class RunOutcome:
    """What a run produced: the deterministic result, wall-clock timing, and the live objects
    (world and bodies) for figures."""

    result: dict[str, Any]
    timing: dict[str, float]
    world: World
    bodies: dict[int, KernelBody]
    stopped: KeyboardInterrupt | RunError | None = None
    """With ``run(keep_partial=True)``: the Ctrl-C (or SIGTERM) or the failure that stopped the
    run, which the caller re-raises after writing the records of the result as of the time
    reached."""


class Simulation(AbstractContextManager):
    """One run of one scenario.

    ``team`` says where the agents run (default
    :func:`~mdcpp_sim.deploy.local_team.local_team`); it is called once the bus
    is open, with this simulation. ``real``: the robots whose bodies are ROS 2 robots
    (:mod:`mdcpp_sim.kernel.ros2_body`); the clock then runs in real time. If construction
    fails, whatever it opened is closed before the error propagates; after construction,
    :meth:`close` (or leaving a ``with`` block, or :meth:`run`) closes the team and the bus.
    """

    def __init__(self, scenario: Scenario, trace: TraceSink | None = None,
                 run_id: str | None = None, team: TeamFactory = local_team,
                 real: RealRobots | None = None) -> None:
        t0 = time.perf_counter()
        self.scenario = scenario
        self.run_id = run_id or new_run_id()
        self.env = simpy.Environment()
        self.streams = RandomStreams(scenario.seed)
        self.task = task_info(scenario)
        self.grid = self.task.grid
        self.targets = make_targets(scenario.targets, self.grid, self.streams.get("targets"))
        self.algorithm = algorithm_spec(scenario.algorithm.name)
        self.reporter = (self.algorithm.reporter(scenario.algorithm)
                         if self.algorithm.reporter is not None else None)
        self.view = KernelView(self)
        self.world = World(self.grid, self.targets, scenario.limits.handover_bound_s, trace,
                           self.reporter, self.view)
        jitter = scenario.robots.jitter
        self.real = real
        self.pacer = None if real is None else Pacer(real.time_scale)
        """Real robots' clock: the wall's, at the time scale."""
        self.link = None if real is None else self._real_robots(real, self.pacer)
        self.bodies = {
            s.id: self._body(s, jitter) for s in self.task.team
        }
        self.failures: list[dict[str, Any]] = []
        self.ending: tuple[float, str | None] | None = None
        """When the run ended and why it stopped short (None: every cell covered), once it has;
        a team in other processes tells its agents so (``stop``, docs/agents.md)."""
        self._inputs: dict[int, list[Input]] = {robot_id: [] for robot_id in self.bodies}
        self._due: set[int] = set()
        self._steps = 0
        self._messages_traced = (0, 0, 0, 0)  # the router's totals in the last messages event
        self._rejected = no_rejections()  # the kernel's own; the team's are added in the result
        self.refused = 0  # agent commands and events the kernel refused (docs/agents.md)
        self.refusals: list[str] = []  # the first few of them, and why
        self.event_check = EventCheck(self.algorithm.events, self.grid,
                                      (s.id for s in self.task.team))
        for robot_id, body in self.bodies.items():
            body.on_part = self._part_listener(robot_id)
        bodies, ids = self.bodies, sorted(self.bodies)
        with ExitStack() as opening:  # if the team cannot be made, the bus is closed
            if self.link is not None:
                opening.callback(self.link.close)
                self.link.wait_for_odometry({r: self.bodies[r].position()
                                             for r in self.link.namespaces}, self.grid.cell / 2)
            self.bus = Bus(self.env, scenario.comm, self.streams, self.run_id,
                           lambda robot_id: bodies[robot_id].position(), ids, self._on_due,
                           walls=(paths_of(self.grid).line_free  # docs/bus.md, "The router"
                                  if scenario.comm.walls == "block" and self.grid.blocked
                                  else None))
            opening.callback(self.bus.close)
            self.team = team(self)
            opening.callback(self.team.close)
            self._resources = opening.pop_all()  # closed by close(), team first
        self._next_at = {robot_id: 0.0 for robot_id in self.bodies}  # each host's next local event
        self._stop: str | None = None  # why the run must stop (set by a failure)
        # what becomes of a failed robot's cells: the algorithm's choice (docs/model.md)
        self.takes_over = self.algorithm.on_failure(scenario.algorithm) is OnFailure.TAKE_OVER
        self.events = TeamEvents(self, scenario.events)
        self._setup_s = time.perf_counter() - t0

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the team, then the bus and its zenoh session (idempotent)."""
        self._resources.close()

    def _body(self, s: RobotSpec, jitter: float) -> KernelBody:
        """Robot ``s``'s body: the kernel's, or a ROS 2 robot's."""
        streams = (self.streams.get(f"jitter/{s.id}/transit"),
                   self.streams.get(f"jitter/{s.id}/in_cell"),
                   self.streams.get(f"jitter/{s.id}/reposition"))
        if self.link is not None and s.id in self.link.namespaces:
            return Ros2Body(self.env, s, self.world, s.start, 0.0, *streams, link=self.link,
                            fail=self.fail)
        return KernelBody(self.env, s, self.world, s.start, jitter, *streams)

    def _real_robots(self, real: RealRobots, pacer: Pacer) -> Ros2Link:
        """The scenario checked for ROS 2 bodies, and the kernel's node for them."""
        team = {s.id for s in self.task.team}
        if not set(real.namespaces) <= team:
            stranger = min(set(real.namespaces) - team)
            raise InputError(f"--ros2-body {stranger}=...: the team has no robot {stranger}")
        if self.grid.blocked:
            raise InputError("--ros2-body: a ROS 2 robot drives straight, so its grid must "
                             "have no blocked cells")
        for e in self.scenario.events:
            if e.robot in real.namespaces and e.do in ("pause", "slow", "join"):
                raise InputError(f"--ros2-body {e.robot}=...: the kernel cannot {e.do} a ROS 2 "
                                 f"robot (events: {e.do} at t={e.t:g} s)")
        if not real.time_scale > 0 or math.isinf(real.time_scale):
            raise InputError(f"--time-scale {real.time_scale}: give a positive number")
        half = self.grid.cell / 2
        if real.at_goal_m is not None and not 0 < real.at_goal_m <= half:
            raise InputError(f"--ros2-tolerance {real.at_goal_m:g}: give a positive number of "
                             f"metres, at most half a cell ({half:g} m: a robot within it of "
                             f"a cell's centre is in the cell)")
        origin = tuple(self.scenario.grid.origin or (0.0, 0.0))
        g = self.grid
        return Ros2Link(real, origin, (g.nx * g.cell, g.ny * g.cell), g.cell, pacer.reached)

    # --- what the hosts are told ------------------------------------------------------------

    def _part_listener(self, robot_id: int) -> Callable[[LegPart, float], None]:
        inputs = self._inputs[robot_id]
        return lambda part, t0: inputs.append(PartStarted(part, t0))

    def _on_due(self, robot_id: int, copies: list[tuple[int, int]]) -> None:
        if self.bodies[robot_id].alive:
            self._inputs[robot_id].append(Deliver(tuple(copies)))
            self._due.add(robot_id)

    def _on_leg_done(self, robot_id: int, proc: simpy.Process) -> None:
        res = proc.value if proc.ok else None  # failed (Ctrl-C, SIGTERM): SimPy re-raises it
        if res is not None and self.bodies[robot_id].alive:
            self._inputs[robot_id].append(Covered(res.cell, res.targets, res.t))
            self._due.add(robot_id)

    def _on_moved(self, robot_id: int, proc: simpy.Process) -> None:
        if proc.ok and self.bodies[robot_id].alive:
            self._inputs[robot_id].append(Moved(proc.value))
            self._due.add(robot_id)

    # --- what the hosts ask for -------------------------------------------------------------

    def _apply(self, robot_id: int, report: Report) -> None:
        now = self.env.now
        for cmd in report.commands:
            match cmd:
                case Cover() | Move() | Owned():
                    # the host checked these where the agent made the call; a command that
                    # fails the kernel's check again came past the host (another process)
                    try:
                        self._carry_out(robot_id, cmd, now)
                    except (ValueError, RuntimeError) as e:
                        self._refuse(robot_id, f"its {cmd.KIND} command at t={now:g}: {e}")
                case Trace(type_, fields):
                    try:
                        self.event_check.check(type_, fields)
                    except Refused as e:
                        self._refuse(robot_id, f"its {str(type_)[:40]!r} event at t={now:g}: {e}")
                        continue
                    if not _KERNEL_FIELDS.isdisjoint(fields):  # the kernel's are not the agent's
                        fields = {k: v for k, v in fields.items() if k not in _KERNEL_FIELDS}
                    self.world.emit({"t": now, "type": type_, "robot": robot_id, **fields})
                case _:
                    raise RunError(f"robot {robot_id}'s host sent an unknown command {cmd!r}")
        self.bus.expect_sent(robot_id, report.sent)

    def _carry_out(self, robot_id: int, cmd: Cover | Move | Owned, now: float) -> None:
        """Start a leg, or change a claim, as ``cmd`` asks; a ValueError or RuntimeError (and
        nothing done) if the robot's body or the grid do not allow it."""
        match cmd:
            case Cover(cell):
                proc = self.bodies[robot_id].cover(cell)
                proc.callbacks.append(lambda p, r=robot_id: self._on_leg_done(r, p))
            case Move(point):
                proc = self.bodies[robot_id].move_to(point)
                proc.callbacks.append(lambda p, r=robot_id: self._on_moved(r, p))
            case Owned(added, released):
                self.world.change_owned(robot_id, added, released, now)

    def _refuse(self, robot_id: int, why: str) -> None:
        """An agent's command the kernel does not take: dropped, and counted."""
        self._rejected["malformed"] += 1
        self.refused += 1
        if len(self.refusals) < MAX_REFUSALS:
            self.refusals.append(f"robot {robot_id}: {why}")

    # --- the run ----------------------------------------------------------------------------

    def run(self, keep_partial: bool = False) -> RunOutcome:
        """Run to the end; the team and the bus are closed whatever happens.

        A ``KeyboardInterrupt`` (Ctrl-C, or the CLI's SIGTERM) or a :class:`RunError` (an
        agent crashed, the bus broke its contract) propagates, unless ``keep_partial`` (and it
        is not a :class:`WriteError`: the records cannot be written then): then
        the run stops where it is and the outcome is the result as of the simulated time
        reached, ``completed`` false and ``reason`` ``"interrupted"`` or ``"failed: "`` and
        why, with the exception in :attr:`RunOutcome.stopped` for the caller to re-raise once
        it has written the records."""
        stopped: KeyboardInterrupt | RunError | None = None
        try:
            t0 = time.perf_counter()
            try:
                try:
                    reason = self._step()
                except (BusError, ValueError, RuntimeError) as e:
                    raise RunError(f"{type(e).__name__}: {e}", traceback.format_exc()) from e
            except (KeyboardInterrupt, RunError) as e:
                if not keep_partial or isinstance(e, WriteError):  # no records to keep then
                    raise
                stopped = e
                reason = "interrupted" if isinstance(e, KeyboardInterrupt) else f"failed: {e}"
            self.ending = (self.env.now, reason)
            wall = time.perf_counter() - t0
        finally:
            self.close()
        try:
            result = self._result(reason)
        except Exception:
            if isinstance(stopped, RunError):  # the world is not whole enough for a result
                raise stopped from None
            raise
        end = self.env.now
        timing = {
            "setup_s": self._setup_s,
            "run_s": wall,
            "simulated_s": end,
            "sim_per_wall": end / wall if wall > 0 else math.inf,
            "steps": self._steps,
            "zenoh": self.scenario.comm.zenoh.model_dump(mode="json"),
        }
        if self.pacer is not None:  # real robots: how far the kernel fell behind their clock
            timing["behind_wall_s"] = max(0.0, self.pacer.behind_s)
        return RunOutcome(result=result, timing=timing, world=self.world, bodies=self.bodies,
                          stopped=stopped)

    def _step(self) -> str | None:
        """Step kernel and hosts together; returns why the run stopped short, or None when every
        cell is covered.

        Each step is one simulated time ``t``: the earliest of the kernel's next event and the
        hosts' next local events. The kernel runs its events at ``t`` (leg parts, deliveries);
        then every host due at ``t`` (it has inputs, or a local event at ``t``) runs its events
        at ``t`` and reports its commands, which the kernel applies at ``t``, in id order; then
        the bus routes what the hosts sent.
        """
        env, world, limit = self.env, self.world, self.scenario.limits.max_time_s
        pending = self._due
        peek, step_env, inputs, events = env.peek, env.step, self._inputs, self.events
        next_at = self._next_at
        covered, n_cells = world.covered, self.grid.n_cells  # all covered: len(covered) == n
        team_step, team_failures, apply = self.team.step, self.team.failures, self._apply
        settle, inf = self.bus.settle, math.inf
        pacer = self.pacer
        while len(covered) != n_cells:
            t = env.now if pending else min(peek(), min(next_at.values(), default=inf),
                                            events.next_t)
            if t == inf:
                left = n_cells - len(covered)
                return f"no robot has anything left to do, {left} cells uncovered"
            if t > limit:
                env.run(until=limit)
                return f"time limit of {limit:g} s reached"
            if t > env.now:
                if pacer is not None:  # real robots: the clock is the wall's
                    for _ in pacer.ticks(t):
                        pass
                advance(env, t)  # t is at most the kernel's next event
            while peek() <= t:
                step_env()
            events.apply_due(t)
            if self._stop is not None:
                return self._stop
            if len(covered) == n_cells:
                break
            due = sorted(pending.union([robot_id for robot_id, at in next_at.items() if at <= t]))
            if not due:
                continue
            self._steps += 1
            pending.clear()
            work = {}
            for robot_id in due:  # each host's inputs, taken (the kernel appends to the same lists)
                mine = inputs[robot_id]
                work[robot_id] = (t, mine[:])
                mine.clear()
            reports = team_step(work)
            for robot_id in sorted(reports):
                report = reports[robot_id]
                if report.error:
                    message, _, details = report.error.partition("\n")
                    raise RunError(message, details)
                if report.next < t:  # only a host that breaks the step protocol says so
                    raise RunError(f"robot {robot_id}'s host reported its next event at "
                                   f"t={report.next:g} s, before the step at t={t:g} s")
                apply(robot_id, report)
                next_at[robot_id] = report.next
            for robot_id, why in team_failures():
                self._lose(robot_id, why)
            if self._stop is not None:
                return self._stop
            settle()
            self._trace_messages(t)
        return None

    def _trace_messages(self, t: float) -> None:
        """A ``messages`` trace event (the router's running totals) after a step that routed
        something new, so that a reader of the trace sees messages sent and lost over time."""
        if not self.world.tracing:  # only the trace reads it
            return
        r = self.bus.router
        totals = (r.sent, r.dropped["range"], r.dropped["loss"], r.dropped["blackout"],
                  *([r.dropped["walls"]] if "walls" in r.dropped else []))
        if totals != self._messages_traced:
            self._messages_traced = totals
            self.world.emit({"t": t, "type": "messages", "sent": totals[0], "dropped": {
                "range": totals[1], "loss": totals[2], "blackout": totals[3],
                **({"walls": totals[4]} if len(totals) > 4 else {})}})

    def _lose(self, robot_id: int, why: str) -> None:
        """Robot ``robot_id``'s agent is gone: the robot fails. An id that is not a live robot of
        the team (a team must not report one, but it came from the network) is counted and
        ignored."""
        if robot_id not in self.bodies or not self.bodies[robot_id].alive:
            self._rejected["unknown_robot"] += 1
            return
        self.fail(robot_id, why)

    def fail(self, robot_id: int, why: str) -> None:
        """Robot ``robot_id`` fails now (a ``fail`` event, or its agent was lost): its body stops
        where it is and its radio falls silent. Unless the algorithm's teammates take a failed
        robot's cells over (:class:`~mdcpp_sim.api.algorithm.OnFailure`), it owns nothing, and
        if that leaves cells that nobody will cover the run stops (:attr:`_stop`); if they do,
        its claims stay, dormant, until the robots take them over, and the run goes on."""
        now = self.env.now
        self.failures.append({"robot": robot_id, "t": round_record(now), "reason": why})
        self.world.emit({"t": now, "type": "failed", "robot": robot_id, "reason": why})
        self.bodies[robot_id].fail()
        self.bus.router.blackouts.silence(robot_id, now, math.inf)
        self._next_at.pop(robot_id, None)
        self._due.discard(robot_id)
        if not self._next_at:
            self.world.ledger.retire(robot_id, now)
            self._stop = f"every robot failed (the last, robot {robot_id}, at t={now:g} s: {why})"
            return
        if self.takes_over:
            self.world.ledger.mute(robot_id, now)
            return
        self.world.ledger.retire(robot_id, now)
        orphans = sum(1 for c, owners in self.world.ledger.owners.items()
                      if not owners and c not in self.world.covered)
        if orphans:
            self._stop = (f"robot {robot_id} failed at t={now:g} s ({why}), leaving {orphans} "
                          f"uncovered cells with no owner; robots do not take over a failed "
                          f"robot's cells")

    def _result(self, reason: str | None) -> dict[str, Any]:
        w, sc = self.world, self.scenario
        end = self.env.now
        completed = reason is None
        coverage_time = w.last_covered_at if completed else None
        w.ledger.finish(end, w.covered)
        n_targets = len(self.targets)
        fluid = fluid_lower_bound(self.task.team, self.grid.cell, self.grid.n_cells - n_targets,
                                  n_targets, sc.robots.jitter)
        # robots whose part under way may have been left unfinished: failed (an event, or an
        # agent lost), or paused when the run ended
        lost = {f["robot"] for f in self.failures} | {
            e.robot for e in sc.events if e.do == "pause" and e.t < end <= e.until}
        blind = blind_lower_bound(self.task.team, self.grid, n_targets, sc.robots.jitter,
                                  failures=len(lost))
        robots = []
        for s in self.task.team:
            b = self.bodies[s.id]
            busy = b.busy_time_at(end)
            robots.append({
                "id": s.id,
                "distance_m": round_record(b.distance_at(end)),
                "cells_covered": b.cells_covered,
                "target_cells_covered": b.target_cells_covered,
                "busy_time_s": round_record(busy),
                "idle_time_s": round_record(end - busy),
            })
        figures = self.reporter.result(self.view) if self.reporter is not None else {}
        return {
            "schema_version": RESULT_SCHEMA,
            "mdcpp_sim": __version__,
            "scenario": sc.name,
            "algorithm": {"name": sc.algorithm.name, **figures},
            "seed": sc.seed,
            "completed": completed,
            "reason": reason,
            "coverage_time_s": round_record(coverage_time),
            "end_time_s": round_record(end),
            "cells_total": self.grid.n_cells,
            "cells_blocked": self.grid.n_blocked,
            "cells_covered": len(w.covered),
            "target_cells": n_targets,
            "targets": [list(c) for c in sorted(self.targets, key=lambda c: (c[1], c[0]))],
            "total_distance_m": round_record(sum(b.distance_at(end)
                                                 for b in self.bodies.values())),
            "fluid_bound_s": round_record(fluid),
            "ratio_to_fluid_bound": (round_record(coverage_time / fluid)
                                     if coverage_time and fluid else None),
            "blind_bound_s": round_record(blind),
            "ratio_to_blind_bound": (round_record(coverage_time / blind)
                                     if coverage_time and blind else None),
            "robots": robots,
            "invariants": {
                "double_covered_cells": w.double_covered,
                "ownership_violations": w.ledger.violations,
                "double_covered": [list(c) for c in w.double_cells],  # once per extra cover
            },
            "failures": self.failures,
            "messages": self.bus.stats(),
            "kernel": {"rejected": {k: n + self._rejected[k]
                                    for k, n in self.team.rejected().items()}},
            "config": sc.meaning(),
        }


class KernelView:
    """What an algorithm's reporter reads of the run (:class:`~mdcpp_sim.api.algorithm.RunView`):
    the simulated time, the ledger's owners of a cell, the team, the bodies' distances."""

    def __init__(self, sim: Simulation) -> None:
        self._sim = sim
        self.robots = tuple(s.id for s in sim.task.team)

    @property
    def now(self) -> float:
        return self._sim.env.now

    def owners(self, cell: Cell) -> frozenset[int]:
        return frozenset(self._sim.world.ledger.owners.get(cell, ()))

    def distance_m(self, robot: int) -> float:
        return self._sim.bodies[robot].distance_at(self._sim.env.now)
