"""Driving and path planning (Algorithm 3): the robot's cells, its path over them, its legs.

The robot covers its cells one leg at a time in the order of its path, a nearest-neighbour tour
(optionally improved by 2-opt) replanned from the current leg's end whenever its cells change.
What it does with nothing to cover is its idle policy's (:mod:`agents.mdcpp.policies.idle`);
whether it learns its paces, its paces policy's (:mod:`agents.mdcpp.policies.paces`).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from agents.mdcpp.planning.tour import plan_path
from agents.mdcpp.policies.idle import Wait
from agents.mdcpp.policies.paces import Measured, Unmeasured
from agents.mdcpp.policies.rendezvous import IdleLog
from agents.mdcpp.settings import Settings
from mdcpp_sim.api.algorithm import PLAN
from mdcpp_sim.api.grid import Cell, Point
from mdcpp_sim.api.paths import along, paths_of
from mdcpp_sim.api.robot import RobotContext

COVER, MOVE = "cover", "move"

ARRIVED_M = 1.0
"""A robot within this distance (metres) of a point it is moving to is there."""


class Driver:
    """The robot's owned cells, its planned path and the leg its body is driving."""

    ARRIVED_M = ARRIVED_M

    def __init__(self, ctx: RobotContext, settings: Settings) -> None:
        self.ctx = ctx
        self.grid = ctx.task.grid
        self.two_opt = settings.two_opt
        self.seek_hop_m = settings.seek_hop_m
        self.owned: set[Cell] = set()
        self.plan: deque[Cell] = deque()  # the path left, next cell first
        self.leg_cell: Cell | None = None  # the cell the current leg covers
        self.leg: Any = None  # the body's event for the current leg or move
        self.leg_kind = COVER
        self.seek_goals: list[Point] = []  # seek: other robots' goals, nearest first
        self.goals: dict[int, Point] = {}  # every robot's goal (Algorithm 1), by id
        self.home: Point | None = None  # this robot's own
        self.log = IdleLog(ctx.telemetry)  # out of work, contact, searching: for the records
        self.idle_policy: Wait = Wait()  # what it does with nothing to cover (the agent's)
        self.paces: Unmeasured = Unmeasured()  # whether it learns its paces (the agent's)

    def spare(self) -> int:
        """Cells owned beyond the one on the current leg."""
        return len(self.owned) - (self.leg_cell in self.owned)

    def claim(self, cells: set[Cell]) -> None:
        """Own ``cells`` (and say so to telemetry), without replanning."""
        self.owned = cells
        self.ctx.telemetry.owned(self.owned)
        if not cells and self.leg is None:
            self.log.out_of_work()
        elif cells - {self.leg_cell}:
            self.log.contact("round")
            self.log.end_search("cells")

    def set_owned(self, cells: set[Cell]) -> None:
        """Own ``cells`` and replan the path over them."""
        self.claim(cells)
        self.replan()

    def replan(self) -> None:
        """Plan the path over the owned cells from where the current leg ends."""
        if self.leg_cell is not None:
            start = self.grid.centroid(self.leg_cell)
        else:
            start = self.ctx.body.position()
        rest = self.owned - {self.leg_cell}
        plan = plan_path(self.grid, start, rest, improve=self.two_opt)
        if plan != list(self.plan):  # a viewer draws the path: say when it changes
            self.ctx.telemetry.trace(PLAN, start=[float(start[0]), float(start[1])],
                                     cells=[[int(i), int(j)] for i, j in plan])
        self.plan = deque(plan)

    def start_leg(self, cell: Cell) -> None:
        """Drive to ``cell`` and cover it."""
        self.paces.leg_started(self.ctx.body.position(), self.ctx.clock.now, cell)
        self.leg_cell, self.leg_kind = cell, COVER
        self.leg = self.ctx.body.cover(cell)

    def next_leg(self, allowed: frozenset[Cell] | None) -> None:
        """If idle, start the path's next leg, unless its cell is not in ``allowed`` (a locked
        robot covers only its reserved cells; None allows every cell)."""
        if self.leg is None and self.plan:
            nxt = self.plan[0]
            if allowed is None or nxt in allowed:
                self.plan.popleft()
                self.start_leg(nxt)

    def end_leg(self) -> str:
        """The body's leg or move has ended: take its result; returns its kind."""
        result = self.leg.value  # CoverResult, or the arrival time of a move
        self.leg = None
        if self.leg_kind == COVER:
            self.owned.discard(result.cell)  # a covered cell leaves the claim by itself:
            self.leg_cell = None  # no report (docs/model.md, "Ownership")
            self.idle_policy.covered(result.targets)
            self.paces.leg_ended(result)
            if not self.owned:
                self.log.out_of_work()
        else:
            self.paces.move_ended(float(result))
        return self.leg_kind

    def finish_s(self, cells: int | None = None) -> float:
        """Predicted time (absolute, simulated s) at which this robot will have covered the
        current leg's cell and the first ``cells`` cells of its path (all of them: None), at
        its estimated paces (``docs/algorithms.md``, "Balance by predicted finish time")."""
        paces = self.paces
        assert isinstance(paces, Measured)
        covering = self.leg is not None and self.leg_kind == COVER and self.leg_cell is not None
        path = list(self.plan) if cells is None else list(self.plan)[:cells]
        return paces.finish_s(self.ctx.clock.now, self.leg_cell if covering else None,
                              self.ctx.body.position(), path)

    def idle(self) -> bool:
        """Nothing to cover and no leg or move under way."""
        return not self.owned and self.leg is None

    def seek(self, in_reach: int) -> None:
        """A robot with no cells, backing off, whose last neighbourhood held ``in_reach``
        robots: what its idle policy does meanwhile."""
        self.idle_policy.seek(self, in_reach)

    def tour(self) -> bool:
        """If idle, move a hop on the tour of the other robots' goals (in turn, nearest first):
        what ``idle: seek`` does, and what a leader owing a verdict does whatever ``idle``
        says (``docs/protocol.md``, "States of one robot"). Returns whether it moves."""
        if not self.idle() or not self.seek_goals:
            return False
        return self.hop_in_turn(self.seek_goals)

    def hop_in_turn(self, points: list[Point]) -> bool:
        """A hop towards ``points[0]``; if the robot is there already (nobody here), on to the
        next, rotating ``points`` in place. Returns whether it moves: not when it is at the
        only point left to try (a team of two), so that it waits there, with no empty moves."""
        if self.arrived(points[0]):
            points.append(points.pop(0))
            if self.arrived(points[0]):
                return False
        self.hop_towards(points[0])
        return True

    def arrived(self, point: Point) -> bool:
        """Is the robot (within :data:`ARRIVED_M`) at ``point``?"""
        return math.dist(self.ctx.body.position(), point) < ARRIVED_M

    def hop_towards(self, target: Point, hop_m: float | None = None) -> None:
        """Move ``hop_m`` (default ``seek_hop_m``; or less, to ``target``) towards ``target``,
        without sensing: a transit at ``v_max`` that covers nothing (``Body.move_to``). On a
        map, the hop goes that far along a shortest free path to ``target`` (docs/model.md,
        "Maps")."""
        here = self.ctx.body.position()
        hop = self.seek_hop_m if hop_m is None else hop_m
        if self.grid.blocked:
            point = along(paths_of(self.grid).path(here, target), hop)
            self._moving(here, paths_of(self.grid).dist(here, point))
            self.leg_cell, self.leg_kind = None, MOVE
            self.leg = self.ctx.body.move_to(point)
            return
        d = math.dist(here, target)
        s = min(1.0, hop / d) if d > 0 else 0.0
        point = (here[0] + s * (target[0] - here[0]), here[1] + s * (target[1] - here[1]))
        self._moving(here, math.dist(here, point))
        self.leg_cell, self.leg_kind = None, MOVE
        self.leg = self.ctx.body.move_to(point)

    def _moving(self, here: Point, metres: float) -> None:
        """A move starts: where and when, for the paces."""
        self.paces.move_started(here, self.ctx.clock.now, metres)
