"""Idle robots: what a robot with no cells tells the records, and (``idle: rendezvous``) where
it goes to meet a teammate with work (``docs/protocol.md``, "Idle robots").
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from agents.mdcpp.protocol.rounds import Rounds
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.robot import RobotSpec, Telemetry


class IdleLog:
    """Tells the kernel's records (``result.json`` ``robots[*].searching_s``, ``searching_m``,
    ``first_contact_s``) what the robot does while it has no work, as trace events:
    ``out_of_work`` when it runs out of cells, ``contact`` (``via``, ``src``) when it first hears
    of a teammate with work after that, ``search_start`` (``mode``) and ``search_end``
    (``why``) around its moves to find work. Each is said once per spell."""

    def __init__(self, telemetry: Telemetry) -> None:
        self._telemetry = telemetry
        self.out = False  # out of work, and no contact since
        self.searching = False

    def out_of_work(self) -> None:
        """The robot has no cells left (and no leg under way)."""
        if not self.out:
            self.out = True
            self._telemetry.trace("out_of_work")

    def contact(self, via: str, src: int | None = None) -> None:
        """The robot, out of work, heard of work: robot ``src``'s beacon showing cells it could
        take (``via`` ``alive``), or a round's share of cells (``via`` ``round``)."""
        if self.out:
            self.out = False
            self._telemetry.trace("contact", via=via, **({} if src is None else {"src": src}))

    def search(self, mode: str) -> None:
        """The robot starts (or goes on) moving to find work."""
        if not self.searching:
            self.searching = True
            self._telemetry.trace("search_start", mode=mode)

    def end_search(self, why: str) -> None:
        """The robot stops moving to find work: it has cells (``cells``), or waits
        (``waits``: nowhere better to be; ``nobody``: nobody has work it could take)."""
        if self.searching:
            self.searching = False
            self._telemetry.trace("search_end", why=why)


@dataclass(frozen=True)
class Known:
    """What a robot knows of a teammate: at time ``at`` it was at ``position`` with ``tour``
    left, its uncovered cells in the order it covers them (from its beacon, a relayed summary,
    or, before anything is heard, the offline plan every robot computes alike)."""

    robot: int
    at: float
    position: Point
    tour: tuple[Cell, ...]


def arrivals(grid: Grid, spec: RobotSpec, known: Known, targets: float = 0.0) -> list[float]:
    """When the teammate ends each leg of ``known.tour``, at its mean speeds, if a fraction
    ``targets`` of each cell's in-cell part goes at ``v_int`` and the rest at ``v_det``
    (``docs/model.md``, "Motion and its cost": a transit at ``v_max`` to half a cell from the
    centroid, then ``c/2`` sensing). ``targets`` 0 is its earliest schedule (targets only delay
    it), 1 its latest."""
    half = grid.cell / 2
    sense = half * (targets / spec.v_int + (1.0 - targets) / spec.v_det)
    t, p = known.at, known.position
    out = []
    for c in known.tour:
        q = grid.centroid(c)
        t += max(0.0, math.dist(p, q) - half) / spec.v_max + sense
        out.append(t)
        p = q
    return out


def left_at(times: list[float], t: float) -> int:
    """How many legs of a schedule (:func:`arrivals`) are still to end after time ``t``."""
    return len(times) - bisect.bisect_right(times, t)


APPROACH, BACK, FOLLOW = "approach", "back", "follow"


@dataclass
class Chase:
    """Where this idle robot is going to meet teammate ``robot`` (known as of ``at``): first to
    the earliest cell of its tour it can reach before the teammate can (``approach``), then back
    along the tour towards the teammate's known position (``back``: the teammate, never ahead of
    its earliest schedule, is met on the way), then, if missed, forward along the tour behind it
    (``follow``: covering is slower than transit, so it is caught up)."""

    robot: int
    at: float
    phase: str
    index: int


SPEED_MARGIN = 0.67
"""An idle robot plans its own travel at this fraction of its mean ``v_max`` (a slow draw of
its speed must not make it arrive behind the teammate: meeting it head-on is cheaper)."""


class Rendezvous:
    """``idle: rendezvous``: where an idle robot goes to meet the teammate with the most work
    left (``docs/protocol.md``, "Idle robots").

    It keeps what it last knew of each teammate (:class:`Known`) and its chase; each call of
    :meth:`next_point` says where to move next, or None: nobody has work it could take."""

    def __init__(self, grid: Grid, team: dict[int, RobotSpec], me: int, reserve: int) -> None:
        self.grid, self.team, self.me, self.reserve = grid, team, me, reserve
        self.known: dict[int, Known] = {}
        self.stale: dict[int, float] = {}  # knowledge as of this time or older was missed
        self.chase: Chase | None = None
        self.cells = self.targets = 0  # cells this robot covered, and of them with targets
        self.direct: dict[int, float] = {}  # when each teammate's own beacon was last heard

    def learn(self, known: Known) -> None:
        """Take ``known`` if it is newer than what this robot knows of that teammate."""
        old = self.known.get(known.robot)
        if known.robot == self.me or (old is not None and old.at >= known.at):
            return
        self.known[known.robot] = known
        if self.chase is not None and self.chase.robot == known.robot:
            self.chase = None  # plan again with what is new

    def observe(self, targets: bool) -> None:
        """This robot covered a cell (holding targets or not): its estimate of how many of a
        cell's sensing parts are interactions, for its teammates' expected schedules."""
        self.cells += 1
        self.targets += targets

    def meeting(self, j: int, now: float, here: Point) -> tuple[int, int, int] | None:
        """Where this robot can meet teammate ``j`` (known as of some time), or None if it
        knows nothing of ``j`` it has not already found stale, or ``j`` is surely done:
        the earliest index of ``j``'s tour it can reach before ``j`` can (the last index if
        ``j`` may be past all of it), and the cells ``j`` is expected to have left then and
        has left at the latest."""
        k = self.known.get(j)
        if k is None or k.at <= self.stale.get(j, -math.inf) or not k.tour:
            return None
        v = SPEED_MARGIN * self.team[self.me].v_max
        spec, centroid = self.team[j], self.grid.centroid
        earliest = arrivals(self.grid, spec, k)
        index = next((i for i, t in enumerate(earliest)
                      if t >= now + math.dist(here, centroid(k.tour[i])) / v), len(k.tour) - 1)
        then = now + math.dist(here, centroid(k.tour[index])) / v
        latest = left_at(arrivals(self.grid, spec, k, 1.0), then)
        if latest == 0:
            return None
        rho = (self.targets + 1) / (self.cells + 2)  # Laplace's rule on its own cells
        return index, left_at(arrivals(self.grid, spec, k, rho), then), latest

    def worth(self, latest: int) -> bool:
        """Could a teammate with ``latest`` cells left give this robot any? A round leaves it
        its current leg's cell and ``reserve`` more, and splits the rest."""
        return latest - 1 - self.reserve >= 2

    def _choose(self, now: float, here: Point) -> Chase | None:
        """The teammate with the most work expected left where this robot can meet it (then:
        the most at the latest, then the nearest), among those that may have more than a
        round would keep back; None if nobody may."""
        best: tuple[tuple[int, int, float], int, int] | None = None
        for j in sorted(self.known):
            m = self.meeting(j, now, here)
            if m is None or not self.worth(m[2]):
                continue
            d = math.dist(here, self.grid.centroid(self.known[j].tour[m[0]]))
            key = (-m[1], -m[2], d)
            if best is None or key < best[0]:
                best = (key, j, m[0])
        if best is None:
            return None
        _, j, index = best
        return Chase(j, self.known[j].at, APPROACH, index)

    def gossip(self, now: float, quiet_s: float) -> dict:
        """What a beacon tells of the others (``mates``): what this robot last knew of each
        teammate it has not heard itself for ``quiet_s`` (one out of its reach, so perhaps out
        of its listeners' too; those in reach tell of themselves), from a beacon heard directly
        or relayed, never the offline plan's first tours, which every robot knows. Compact: one
        entry per teammate, none at all while everyone is in reach."""
        return {"mates": [[j, k.at, [k.position[0], k.position[1]], [[i, jj] for i, jj in k.tour]]
                          for j, k in sorted(self.known.items())
                          if k.at > 0 and now - self.direct.get(j, -math.inf) >= quiet_s]}

    def hop_m(self, seek_hop_m: float) -> float:
        """How far the next move goes: ``seek_hop_m`` on the way to the approach cell; half a
        cell along the teammate's tour, so that the robot stops (and asks) often where the
        teammate may be, even where the tour jumps."""
        if self.chase is None or self.chase.phase == APPROACH:
            return seek_hop_m
        return min(seek_hop_m, self.grid.cell / 2)

    def next_point(self, now: float, here: Point, arrived: float) -> Point | None:
        """Where to move next from ``here`` (a point within ``arrived`` metres counts as
        reached), or None if nobody is known to have work this robot could take."""
        for _ in range(4):  # a chase may end: then choose again, a bounded number of times
            c = self.chase
            if c is not None and (c.at != self.known[c.robot].at or not self.worth(left_at(
                    arrivals(self.grid, self.team[c.robot], self.known[c.robot], 1.0), now))):
                c = None  # news of it since, or it is surely done by now
            if c is None:
                c = self.chase = self._choose(now, here)
                if c is None:
                    return None
            k = self.known[c.robot]
            while True:
                if c.phase == BACK and c.index < 0:
                    point = k.position
                else:
                    point = self.grid.centroid(k.tour[c.index])
                if math.dist(here, point) >= arrived:
                    return point
                if c.phase == APPROACH:
                    c.phase, c.index = BACK, c.index - 1
                elif c.phase == BACK:
                    if c.index < 0:
                        c.phase, c.index = FOLLOW, 0
                    else:
                        c.index -= 1
                else:
                    c.index += 1
                    if c.index >= len(k.tour):  # missed it all along its tour: knowledge stale
                        self.stale[c.robot] = c.at
                        self.chase = None
                        break
        return None


SETTLE_TRIES = 10
"""How many retry delays a robot of a round waits in place for the round to settle."""


def settle_s(rounds: Rounds, me: int, now: float, retry_s: float) -> float:
    """``idle: rendezvous``: how long this robot should still stay where it is (start no new leg
    or move) so that a round it is in settles before the robots part: at a range of a cell or
    two, a robot that drives off at once takes its partner out of reach while the verdict or its
    confirmation is still in flight, and the hand-over then waits for a late outcome (``docs/
    protocol.md``, "A late outcome"). A prepared member waits for the verdict, a leader for every
    member's ``done``, each for at most :data:`SETTLE_TRIES` retry delays (``retry_s``); 0: go."""
    lock = rounds.lock
    wait = 0.0
    if lock is not None and lock.share is not None and lock.leader != me:
        wait = lock.prepared_at + SETTLE_TRIES * retry_s - now
    if rounds.decisions:  # the round it led last (earlier ones settled, or it owes them)
        dec = rounds.decisions[next(reversed(rounds.decisions))]
        if dec.verdict is not None and not dec.owed and dec.pending(me):
            wait = max(wait, (SETTLE_TRIES - dec.tries) * retry_s * dec.reach)
    return max(0.0, wait)
