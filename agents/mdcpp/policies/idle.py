"""What a robot with no cells and nobody in reach does: ``algorithm.idle`` (``docs/protocol.md``,
"Idle robots").

:class:`Wait` (the paper's): it stays where it is. :class:`Seek`: it moves, a hop at a time,
towards the other robots' goals in turn. :class:`Meet` (``rendezvous``): it goes to meet the
teammate with the most work left, where it expects it on its tour
(:class:`~agents.mdcpp.policies.rendezvous.Rendezvous`), from their ``alive`` beacons and their
gossip; and a robot of a round it is in stays put until the round settles.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from agents.mdcpp.planning.tour import plan_path
from agents.mdcpp.policies.rendezvous import Known, Rendezvous, settle_s
from agents.mdcpp.protocol.messages import RoundMessage
from agents.mdcpp.protocol.rounds import Rounds
from mdcpp_sim.api.grid import Cell

if TYPE_CHECKING:
    from agents.mdcpp.driving import Driver


class Wait:
    """``idle: wait``: a robot with no cells waits where it is."""

    def seek(self, driver: Driver, in_reach: int) -> None:
        """Backing off with nothing to cover (``in_reach``: robots in its last neighbourhood):
        where to go meanwhile."""

    def on_beacon(self, driver: Driver, msg: RoundMessage) -> bool:
        """A teammate's ``alive``; whether it tells this robot, out of work, of work it could
        take (then it asks for a round at once, while the teammate is in reach)."""
        return False

    def gossip(self) -> dict:
        """What this robot's beacons tell of the others."""
        return {}

    def hold_s(self, rounds: Rounds, me: int, now: float,
               retry_s: Callable[[], float]) -> float:
        """How long the robot should stay where it is, starting no leg (0: go on);
        ``retry_s`` gives the retry delay (asked only by a policy that holds)."""
        return 0.0

    def covered(self, targets: bool) -> None:
        """The robot covered a cell (holding targets or not)."""

    def expect(self, goals: dict[int, Cell], shares: dict[int, list[Cell]]) -> None:
        """The offline plan: every robot's goal and first share."""


class Seek(Wait):
    """``idle: seek``: a hop towards the next other robot's goal, in turn."""

    def seek(self, driver: Driver, in_reach: int) -> None:
        """Move instead of waiting, unless its last neighbourhood (``in_reach`` robots) was the
        whole team: then there is nowhere better to be."""
        if not driver.idle():
            return
        if in_reach < len(driver.ctx.task.team) and driver.tour():
            driver.log.search("seek")
        else:
            driver.log.end_search("waits")


class Meet(Wait):
    """``idle: rendezvous``: go to meet the teammate with the most work left."""

    def __init__(self, driver: Driver, reserve: int, heartbeat_s: float) -> None:
        ctx = driver.ctx
        self.planner = Rendezvous(ctx.task.grid, {s.id: s for s in ctx.task.team}, ctx.body.id,
                                  reserve)
        self.heartbeat_s, self.clock = heartbeat_s, ctx.clock
        self._offline: tuple[dict[int, Cell], dict[int, list[Cell]]] | None = None

    def expect(self, goals: dict[int, Cell], shares: dict[int, list[Cell]]) -> None:
        """Each teammate's first tour is known from the offline plan before anything is
        heard (planned once needed: :meth:`_first_tours`)."""
        self._offline = (goals, shares)

    def _first_tours(self, driver: Driver) -> None:
        """Once: each teammate's first tour, planned as it plans it (its goal first, then its
        path over its share from there), known as of t = 0."""
        if self._offline is None:
            return
        goals, shares = self._offline
        self._offline = None
        grid = driver.grid
        for s in driver.ctx.task.team:
            g = goals.get(s.id)
            if s.id == driver.ctx.body.id or g is None:
                continue
            rest = set(shares.get(s.id, ())) - {g}
            path = plan_path(grid, grid.centroid(g), rest, improve=driver.two_opt)
            self.planner.learn(Known(s.id, 0.0, s.start, (g, *path)))

    def seek(self, driver: Driver, in_reach: int) -> None:
        """A hop towards where it expects to meet the teammate with the most work left; with
        the whole team in reach, or nobody known to have work, it waits."""
        if not driver.idle():
            return
        team, now = len(driver.ctx.task.team), driver.ctx.clock.now
        point = None
        if in_reach < team:
            self._first_tours(driver)
            point = self.planner.next_point(now, driver.ctx.body.position(), driver.ARRIVED_M)
        if point is None:
            driver.log.end_search("nobody" if in_reach < team else "waits")
            return
        driver.log.search("rendezvous")
        driver.hop_towards(point, self.planner.hop_m(driver.seek_hop_m))

    def on_beacon(self, driver: Driver, msg: RoundMessage) -> bool:
        """Take in a teammate's ``alive``: its own state, and its gossip of others'."""
        rv = self.planner
        rv.direct[msg.src] = driver.ctx.clock.now
        rv.learn(Known(msg.src, msg.sent_at, msg.position, msg.tour))
        for j, at, position, tour in msg.mates:
            rv.learn(Known(j, at, position, tour))
        if driver.idle() and rv.worth(len(msg.tour)):
            driver.log.contact("alive", msg.src)
            return True
        return False

    def gossip(self) -> dict:
        """The gossip a beacon carries (``mates``), of the teammates this robot has not heard
        for two heartbeats."""
        return self.planner.gossip(self.clock.now, 2 * self.heartbeat_s)

    def hold_s(self, rounds: Rounds, me: int, now: float,
               retry_s: Callable[[], float]) -> float:
        return settle_s(rounds, me, now, retry_s())

    def covered(self, targets: bool) -> None:
        self.planner.observe(targets)
