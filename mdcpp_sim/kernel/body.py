"""A robot's body in the simulated world: it runs legs and reports coverage.

The body is the ground truth of where a robot is and what it has done. Agents never see it: they
hold the host's proxy (:class:`mdcpp_sim.deploy.agent_host.HostBody`), whose ``cover`` and
``move_to`` become commands that the kernel carries out here, checking them again.

The body draws one jitter factor per leg part from the robot's own streams,
``jitter/<id>/transit`` (parts of positive length only) and ``jitter/<id>/in_cell`` (every leg).
Two streams keep common random numbers across algorithms:
the k-th cell a robot covers always gets the same in-cell factor, whatever its path. Moves that
cover nothing (``move_to``) draw from ``jitter/<id>/reposition``, so they shift neither.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any

import numpy as np
import simpy

from mdcpp_sim.api.grid import Cell, Point, distance
from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.api.paths import paths_of
from mdcpp_sim.api.robot import CoverResult, RobotSpec, check_cover, check_move_to
from mdcpp_sim.kernel.motion import (
    PAUSED,
    in_cell_part,
    split_leg,
    split_path,
    transit_part,
)
from mdcpp_sim.kernel.world import World

_FACTORS_AT_ONCE = 64
"""Jitter factors a body takes from one of its streams at a time."""


class KernelBody:
    """One robot's position, motion and bookkeeping (distance, busy time).

    ``distance`` and ``busy_time`` sum the finished leg parts; :meth:`distance_at` and
    :meth:`busy_time_at` add the part in progress, as the run's result reports them."""

    def __init__(
        self,
        env: simpy.Environment,
        spec: RobotSpec,
        world: World,
        start: Point,
        jitter: float,
        transit_rng: np.random.Generator,
        in_cell_rng: np.random.Generator,
        reposition_rng: np.random.Generator,
    ) -> None:
        self.env = env
        self.id, self.spec = spec.id, spec
        self.world = world
        self.jitter = jitter
        self._transit_rng = transit_rng
        self._in_cell_rng = in_cell_rng
        self._reposition_rng = reposition_rng
        self._factors: dict[int, list[float]] = {}  # drawn ahead, by id of the stream (_factor)
        self._pos: Point = start
        self._part: LegPart | None = None
        self._part_started = 0.0
        self.distance = 0.0
        self.busy_time = 0.0
        self.cells_covered = 0
        self.target_cells_covered = 0
        self.waypoints: list[tuple[float, Point]] = [(env.now, start)]
        self.alive = True
        self.paused_until = 0.0  # a pause holds the body where it is until then
        self.speed_factor = 1.0  # a slow event's factor on the mean speeds, from the next part
        self._proc: simpy.Process | None = None  # the leg or move under way
        self._rest: LegPart | None = None  # what a cut left of the part it cut
        self.on_part: Callable[[LegPart, float], None] | None = None  # told of each part started

    def busy_time_at(self, now: float) -> float:
        """Time spent moving up to ``now``, counting a part still in progress."""
        if self._part is None or self._part.mode == PAUSED:
            return self.busy_time
        return self.busy_time + min(self._part.duration, now - self._part_started)

    def distance_at(self, now: float) -> float:
        """Distance travelled up to ``now``, counting a part still in progress as far as the
        robot has got along it (so that it agrees with :meth:`busy_time_at`)."""
        part = self._part
        if part is None:
            return self.distance
        if part.duration <= 0 or now - self._part_started >= part.duration:
            return self.distance + part.travelled
        return self.distance + part.travelled * max(0.0, now - self._part_started) / part.duration

    def position(self) -> Point:
        if self._part is None:
            return self._pos
        return self._part.position(self.env.now - self._part_started)

    def cover(self, cell: Cell) -> simpy.Process:
        """Run a leg to ``cell`` and sense it, as the robot's host asked (checked again here)."""
        check_cover(self.world.grid, self.id, cell, self._busy())
        self._proc = self.env.process(self._leg(cell))
        return self._proc

    def move_to(self, point: Point) -> simpy.Process:
        """Drive straight to ``point`` without sensing, as the host asked (checked again here)."""
        check_move_to(self.world.grid, self.id, point, self._busy())
        self._proc = self.env.process(self._reposition((float(point[0]), float(point[1]))))
        return self._proc

    def _busy(self) -> bool:
        return self._proc is not None and self._proc.is_alive

    # --- team events (docs/model.md, "Team events") ---------------------------------------

    def fail(self) -> None:
        """The robot fails now: it stops where it is, for good, and covers nothing more (the
        cell it was in the middle of stays uncovered)."""
        self.alive = False
        self._halt("fail")

    def pause(self, until: float) -> None:
        """The robot stops where it is until ``until``; a leg under way then goes on where it
        stopped, a leg asked for meanwhile starts then."""
        self.paused_until = until
        self._halt("pause")

    def slow(self, factor: float) -> None:
        """Mean speeds times ``factor`` from the next leg part on."""
        self.speed_factor *= factor

    def _halt(self, why: str) -> None:
        """Cut the part under way here and now, and wake its process to end it or hold."""
        if self._busy() and self._part is not None:
            self._rest = self._cut()
            self._proc.interrupt(why)

    def _hold(self) -> Generator[simpy.Event, Any, None]:
        """While paused, stand still (a ``paused`` part, so that the trace and the host see the
        robot stop); a failure ends the hold at once."""
        while self.alive and self.paused_until > self.env.now:
            here = self.position()
            part = LegPart(PAUSED, here, here, 0.0, self.paused_until - self.env.now)
            if not (yield from self._part_interrupted(part)):
                self._finish(part)

    def _reposition(self, point: Point) -> Generator[simpy.Event, Any, float]:
        yield from self._hold()
        if not self.alive:
            return self.env.now
        if self.world.grid.blocked:  # a shortest free path, one part per straight stretch
            corners = paths_of(self.world.grid).path(self._pos, point)
            if len(corners) > 1:
                factor = self._factor(self._reposition_rng)
                for a, b in zip(corners, corners[1:], strict=False):
                    yield from self._run(transit_part(a, b, distance(a, b),
                                                      self._v(self.spec.v_max), factor))
                    if not self.alive:
                        break
            return self.env.now
        length = distance(self._pos, point)
        if length > 0 and self.alive:
            factor = self._factor(self._reposition_rng)
            yield from self._run(transit_part(self._pos, point, length, self._v(self.spec.v_max),
                                              factor))
        return self.env.now

    def _v(self, mean: float) -> float:
        return mean * self.speed_factor  # exactly ``mean`` while no slow event happened

    def _factor(self, rng: np.random.Generator) -> float:
        """The next jitter factor of ``rng``'s stream: U(1 - jitter, 1 + jitter), taken from
        the stream 64 at a time (numpy gives exactly the values as many one-at-a-time draws
        would; each stream is this body's alone, so drawing ahead shifts nothing else)."""
        buf = self._factors.get(id(rng))
        if not buf:
            buf = rng.uniform(1.0 - self.jitter, 1.0 + self.jitter, _FACTORS_AT_ONCE).tolist()
            buf.reverse()
            self._factors[id(rng)] = buf
        return buf.pop()

    def _leg(self, cell: Cell) -> Generator[simpy.Event, Any, CoverResult | None]:
        grid = self.world.grid
        goal = grid.centroid(cell)
        spec = self.spec
        targets = cell in self.world.targets  # sensed only once inside: it sets the in-cell speed
        self._part = None
        if self.paused_until > self.env.now:  # else _hold has nothing to do
            yield from self._hold()
        if not self.alive:
            return None
        if grid.blocked:  # docs/model.md, "Maps": along a shortest free path
            stretches, _ = split_path(paths_of(grid).path(self._pos, goal), grid.cell)
            if stretches:
                factor = self._factor(self._transit_rng)
                for a, b in stretches:
                    yield from self._run(transit_part(a, b, distance(a, b), self._v(spec.v_max),
                                                      factor))
                    if not self.alive:
                        return None
        else:
            boundary, transit_len = split_leg(self._pos, goal, grid.cell)
            if boundary is not None:
                part = transit_part(
                    self._pos, boundary, transit_len, self._v(spec.v_max),
                    self._factor(self._transit_rng)
                )
                yield from self._run(part)
                if not self.alive:
                    return None
        part = in_cell_part(
            self._pos,
            goal,
            grid.cell,
            targets,
            self._v(spec.v_det),
            self._v(spec.v_int),
            self._factor(self._in_cell_rng),
        )
        yield from self._run(part)
        if not self.alive:  # it failed: the body stops where it is, covering nothing
            return None
        return self._covered(cell, targets)

    def _covered(self, cell: Cell, targets: bool) -> CoverResult:
        """The leg's in-cell part has ended now: the cell is covered, and counted."""
        now = self.env.now
        self.world.cover(self.id, cell, now)
        self.cells_covered += 1
        self.target_cells_covered += int(targets)
        return CoverResult(cell=cell, targets=targets, t=now)

    def _run(self, part: LegPart) -> Generator[simpy.Event, Any, None]:
        """Run one leg part to its end; a pause splits it where the robot stopped (the rest is
        run after the pause), a failure ends it there. (What ``while (yield from
        self._part_interrupted(part))`` does, without a generator per part.)"""
        while True:
            self._start(part)
            try:
                yield self.env.timeout(part.duration)
            except simpy.Interrupt:
                pass
            else:
                break
            rest = self._rest  # what the cut left of the part
            yield from self._hold()
            if not self.alive or rest is None:
                return
            part = rest
        self._finish(part)

    def _part_interrupted(self, part: LegPart) -> Generator[simpy.Event, Any, bool]:
        """Start ``part`` and wait for its end; True if a team event interrupted it first."""
        self._start(part)
        try:
            yield self.env.timeout(part.duration)
        except simpy.Interrupt:
            return True
        return False

    def _cut(self) -> LegPart | None:
        """End the part under way where the robot is now; the rest of it, if any is left."""
        part, elapsed = self._part, self.env.now - self._part_started
        assert part is not None
        here = part.position(elapsed)
        done = LegPart(part.mode, part.start, here, part.speed, elapsed)
        self._finish(done)
        stop = LegPart(part.mode, here, here, 0.0, 0.0)
        self._emit(stop)  # readers of the trace see the robot stop here (docs/model.md)
        if elapsed >= part.duration:
            return None
        return LegPart(part.mode, here, part.end, part.speed, part.duration - elapsed)

    def _start(self, part: LegPart) -> None:
        self._part, self._part_started = part, self.env.now
        if self.on_part is not None:
            self.on_part(part, self.env.now)
        self._emit(part)

    def _emit(self, part: LegPart) -> None:
        if not self.world.tracing:  # only the trace reads it
            return
        self.world.emit(
            {
                "t": self.env.now,
                "type": "move",
                "robot": self.id,
                "mode": part.mode,
                "from": list(part.start),
                "to": list(part.end),
                "speed": part.speed,
                "until": self.env.now + part.duration,
            }
        )

    def _finish(self, part: LegPart) -> None:
        self._part = None
        self._pos = part.end
        self.distance += part.travelled
        if part.mode != PAUSED:
            self.busy_time += part.duration
        self.waypoints.append((self.env.now, part.end))
