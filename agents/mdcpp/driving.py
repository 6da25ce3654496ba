"""Driving and path planning (Algorithm 3): the robot's cells, its path over them, its legs.

The robot covers its cells one leg at a time in the order of its path, a nearest-neighbour tour
(optionally improved by 2-opt) replanned from the current leg's end whenever its cells change.
A robot with nothing to cover waits, or, with ``idle: seek``, moves towards the other robots'
goals, or, with ``idle: rendezvous``, goes to meet the teammate with the most work left
(:mod:`agents.mdcpp.policies.rendezvous`; ``docs/protocol.md``, "Idle robots").
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from agents.mdcpp.planning.estimates import Estimates, path_s, transit_m
from agents.mdcpp.planning.tour import plan_path
from agents.mdcpp.policies.rendezvous import IdleLog, Known, Rendezvous
from agents.mdcpp.protocol.messages import RoundMessage
from agents.mdcpp.settings import Settings
from mdcpp_sim.api.grid import Cell, Point
from mdcpp_sim.api.paths import along, paths_of
from mdcpp_sim.api.robot import RobotContext

COVER, MOVE = "cover", "move"

ARRIVED_M = 1.0
"""A robot within this distance (metres) of a point it is moving to is there."""


class Driver:
    """The robot's owned cells, its planned path and the leg its body is driving."""

    def __init__(self, ctx: RobotContext, settings: Settings) -> None:
        self.ctx = ctx
        self.grid = ctx.task.grid
        self.two_opt = settings.two_opt
        self.seeking = settings.seek
        self.seek_hop_m = settings.seek_hop_m
        self.heartbeat_s = settings.heartbeat_s
        self.owned: set[Cell] = set()
        self.plan: deque[Cell] = deque()  # the path left, next cell first
        self.leg_cell: Cell | None = None  # the cell the current leg covers
        self.leg: Any = None  # the body's event for the current leg or move
        self.leg_kind = COVER
        self.seek_goals: list[Point] = []  # seek: other robots' goals, nearest first
        self.goals: dict[int, Point] = {}  # every robot's goal (Algorithm 1), by id
        self.home: Point | None = None  # this robot's own
        self.log = IdleLog(ctx.telemetry)  # out of work, contact, searching: for the records
        self.rendezvous = (Rendezvous(self.grid, {s.id: s for s in ctx.task.team}, ctx.body.id,
                                      settings.reserve) if settings.rendezvous else None)
        self._offline: tuple[dict[int, Cell], dict[int, list[Cell]]] | None = None
        # balance or trigger: predicted: its own paces and target share, learned as it works
        self.estimates = (Estimates.of(ctx.body.spec, self.grid) if settings.predicts
                          else None)
        self._leg_from: tuple[Point, float, float] = ((0.0, 0.0), 0.0, 0.0)  # where, when, m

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
        self.plan = deque(plan_path(self.grid, start, rest, improve=self.two_opt))

    def start_leg(self, cell: Cell) -> None:
        """Drive to ``cell`` and cover it."""
        if self.estimates is not None:  # where and when the leg starts, for the estimates
            here = self.ctx.body.position()
            self._leg_from = (here, self.ctx.clock.now, transit_m(self.grid, here, cell))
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
            if self.rendezvous is not None:
                self.rendezvous.observe(result.targets)
            if self.estimates is not None:
                self.estimates.leg(self._leg_from[2], result.targets, result.t - self._leg_from[1])
            if not self.owned:
                self.log.out_of_work()
        elif self.estimates is not None:
            self.estimates.move(self._leg_from[2], float(result) - self._leg_from[1])
        return self.leg_kind

    def finish_s(self, cells: int | None = None) -> float:
        """Predicted time (absolute, simulated s) at which this robot will have covered the
        current leg's cell and the first ``cells`` cells of its path (all of them: None), at
        its estimated paces (``docs/algorithms.md``, "Balance by predicted finish time")."""
        est, now = self.estimates, self.ctx.clock.now
        assert est is not None
        t = now
        if self.leg is not None and self.leg_kind == COVER and self.leg_cell is not None:
            start, t0, tm = self._leg_from
            t = max(now, t0 + est.cell_s(tm))
            here = self.grid.centroid(self.leg_cell)
        else:
            here = self.ctx.body.position()
        path = list(self.plan) if cells is None else list(self.plan)[:cells]
        return t + path_s(est, self.grid, here, path)

    def idle(self) -> bool:
        """Nothing to cover and no leg or move under way."""
        return not self.owned and self.leg is None

    def expect(self, goals: dict[int, Cell], shares: dict[int, list[Cell]]) -> None:
        """The offline plan (every robot's goal and first share): ``idle: rendezvous`` knows
        each teammate's first tour from it before it hears anything."""
        self._offline = (goals, shares)

    def _first_tours(self) -> None:
        """``idle: rendezvous``, once: each teammate's first tour, planned as it plans it (its
        goal first, then its path over its share from there), known as of t = 0."""
        if self._offline is None or self.rendezvous is None:
            return
        goals, shares = self._offline
        self._offline = None
        for s in self.ctx.task.team:
            g = goals.get(s.id)
            if s.id == self.ctx.body.id or g is None:
                continue
            rest = set(shares.get(s.id, ())) - {g}
            path = plan_path(self.grid, self.grid.centroid(g), rest, improve=self.two_opt)
            self.rendezvous.learn(Known(s.id, 0.0, s.start, (g, *path)))

    def heard_beacon(self, msg: RoundMessage) -> bool:
        """``idle: rendezvous``: take in a teammate's ``alive`` (its own state, and its gossip of
        others'). Returns whether this robot, out of work, has just heard of work it could take
        (then it asks for a round at once, while the teammate is in reach)."""
        rv = self.rendezvous
        if rv is None:
            return False
        rv.direct[msg.src] = self.ctx.clock.now
        rv.learn(Known(msg.src, msg.sent_at, msg.position, msg.tour))
        for j, at, position, tour in msg.mates:
            rv.learn(Known(j, at, position, tour))
        if self.idle() and rv.worth(len(msg.tour)):
            self.log.contact("alive", msg.src)
            return True
        return False

    def gossip(self) -> dict:
        """``idle: rendezvous``: the gossip a beacon carries (``mates``), of the teammates this
        robot has not heard for two heartbeats."""
        assert self.rendezvous is not None
        return self.rendezvous.gossip(self.ctx.clock.now, 2 * self.heartbeat_s)

    def seek(self, in_reach: int) -> None:
        """A robot with no cells, whose last neighbourhood (``in_reach`` robots) was not the
        whole team, moves instead of waiting where it is (with the whole team in reach there
        is nowhere better to be): ``idle: seek``, a hop towards the next other robot's goal;
        ``idle: rendezvous``, a hop towards where it expects to meet the teammate with the
        most work left (:class:`~agents.mdcpp.policies.rendezvous.Rendezvous`)."""
        if self.rendezvous is not None and self.idle():
            point = None
            if in_reach < len(self.ctx.task.team):
                self._first_tours()
                point = self.rendezvous.next_point(self.ctx.clock.now, self.ctx.body.position(),
                                                   ARRIVED_M)
            if point is None:
                self.log.end_search("nobody" if in_reach < len(self.ctx.task.team) else "waits")
                return
            self.log.search("rendezvous")
            self.hop_towards(point, self.rendezvous.hop_m(self.seek_hop_m))
            return
        if not self.seeking or not self.idle():
            return
        if in_reach < len(self.ctx.task.team) and self.tour():
            self.log.search("seek")
        else:
            self.log.end_search("waits")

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
        """A move starts: remember where and when, for the estimates."""
        if self.estimates is not None:
            self._leg_from = (here, self.ctx.clock.now, metres)
