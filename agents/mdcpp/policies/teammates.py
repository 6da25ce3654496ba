"""What a robot knows of its teammates from their ``alive`` beacons (``docs/protocol.md``,
"Failures").

With beacons on (:attr:`agents.mdcpp.settings.Settings.beacons`) every robot broadcasts an
``alive`` every ``algorithm.heartbeat_s`` and at once after every change of its owned set:
``rid`` = ``[sender, version]`` (the version counts the changes of its owned set), where it is,
its uncovered cells in the order it will cover them (``tour``: the current leg's cell first), the
tombstones it knows (``dead``) and ``reach``, the farthest sender-receiver distance at which it
or anyone it heard has heard a teammate (a gossiped maximum: agents do not know
``comm.range``). :class:`Teammates` is the receiver's memory of them: plain data and arithmetic,
no timers and no sending (:class:`Beacon` sends).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from agents.mdcpp.protocol.messages import ALIVE, Outbox, RoundMessage
from mdcpp_sim.api.grid import Cell, Point


@dataclass(frozen=True)
class Tombstone:
    """What the team reclaimed of one robot: its tour at ``version`` from index ``start`` on
    (``start`` > 0: the first cells, which it may still have been covering, were left to it),
    and every cell of that version reclaimed so far (by both stages)."""

    version: int
    start: int
    cells: frozenset[Cell]


@dataclass(frozen=True)
class Heard:
    """The newest beacon heard from one teammate."""

    robot: int
    version: int  # the version of its owned set the beacon describes
    sent_at: float
    heard_at: float
    position: Point  # where it was when it sent the beacon
    tour: tuple[Cell, ...]  # its uncovered owned cells, in the order it covers them
    dead: tuple[tuple[int, int, int, tuple[Cell, ...]], ...]  # the tombstones it knew
    gossip: bool = False  # a newer tour told by a teammate (``views``), already filtered
    # by :meth:`Teammates.tour_of` there; position and sent_at are of the last beacon heard


@dataclass
class Teammates:
    """A robot's memory of its teammates' beacons, its ``reach`` and its tombstones."""

    me: int
    heard: dict[int, Heard] = field(default_factory=dict)  # the newest beacon, by teammate
    reach: float = 0.0  # metres: the gossiped maximum over own observations and beacons
    last_heard_any: float = -math.inf  # when anything was last heard from anyone
    last_heard: dict[int, float] = field(default_factory=dict)  # anything, by teammate
    dead: dict[int, Tombstone] = field(default_factory=dict)  # by robot: the most reclaimed
    # (highest version, then lowest from), with the cells of that version's tombstones

    def on_alive(self, msg: RoundMessage, now: float, here: Point) -> bool:
        """Take in a checked ``alive`` heard ``now`` at ``here``: its distance (from where the
        sender was when it sent) raises ``reach``, as does the sender's own ``reach``. Keeps
        the beacon if it is the newest of its sender (highest version; ties: the later sent);
        merges its tombstones. Returns whether it learnt a tombstone (or cells of one) it did not
        know."""
        src, version = msg.round_id
        self.heard_now(src, now)
        self.reach = max(self.reach, msg.reach, math.dist(here, msg.position))
        old = self.heard.get(src)
        if old is None or (version, msg.sent_at) > (old.version, old.sent_at):
            self.heard[src] = Heard(src, version, msg.sent_at, now, msg.position, msg.tour,
                                    msg.dead)
        new = False
        for robot, v, start, cells in msg.dead:
            new |= bool(self.tombstone(robot, v, start, cells))
        return new

    def gossip(self, views: Iterable[tuple[int, int, tuple[Cell, ...]]]) -> None:
        """Take in a teammate's ``views`` (its newest tours of teammates long silent): a
        newer version than this robot's of a robot it has heard replaces that tour (not when
        it was last heard, nor where: it was seen no later)."""
        for robot, version, tour in views:
            old = self.heard.get(robot)
            if robot != self.me and old is not None and version > old.version:
                self.heard[robot] = replace(old, version=version, tour=tour, dead=(),
                                            gossip=True)

    def heard_now(self, robot: int, now: float) -> None:
        """Anything at all (a beacon, a round's message) came from ``robot`` at ``now``."""
        self.last_heard[robot] = now
        self.last_heard_any = now

    def view(self, robot: int) -> Heard | None:
        """The newest beacon heard from ``robot`` (None: none yet)."""
        return self.heard.get(robot)

    def silent_for(self, robot: int, now: float) -> float:
        """How long nothing has been heard from ``robot`` (infinity: never heard)."""
        return now - self.last_heard.get(robot, -math.inf)

    def tombstone(self, robot: int, version: int, start: int,
                  cells: Iterable[Cell]) -> frozenset[Cell]:
        """Record that ``robot``'s tour at ``version`` was reclaimed from index ``start`` on,
        ``cells``; returns the cells it did not know reclaimed (empty: no news). Only the
        newest version's cells are kept (a later tour of the robot is judged by
        :meth:`tour_of`)."""
        old = self.dead.get(robot)
        if old is not None and version < old.version:
            return frozenset()
        known = old.cells if old is not None and old.version == version else frozenset()
        new = frozenset(cells) - known
        if old is None or (version, -start) > (old.version, -old.start):
            self.dead[robot] = Tombstone(version, start, known | new)
        elif new:
            self.dead[robot] = Tombstone(old.version, old.start, known | new)
        return new

    def reclaimed(self, robot: int, version: int, start: int = 0) -> bool:
        """Was ``robot``'s tour at ``version`` reclaimed from ``start`` (or earlier) on, or a
        later version's?"""
        t = self.dead.get(robot)
        return t is not None and (t.version > version
                                  or (t.version == version and t.start <= start))

    def reclaimed_cells(self, robot: int, version: int | None = None) -> frozenset[Cell]:
        """The cells of ``robot`` its newest tombstone reclaimed (with ``version``: none
        unless that is the tombstone's version)."""
        t = self.dead.get(robot)
        return t.cells if t is not None and version in (None, t.version) else frozenset()

    def tour_of(self, h: Heard) -> tuple[Cell, ...]:
        """``h``'s tour less the cells of its robot's tombstone that it had not learnt when
        it sent ``h`` (they are reclaimed and it still lists them); a robot that had learnt it
        handed them back, and any of them in its tour a later round gave it again."""
        t = self.dead.get(h.robot)
        if h.gossip or t is None or t.version >= h.version or any(
                r == h.robot and v >= t.version for r, v, _, _ in h.dead):
            return h.tour
        return tuple(c for c in h.tour if c not in t.cells)

    def seen(self) -> list[list[int]]:
        """The version of each teammate's owned set this robot holds (``seen``: its
        witness of their covers), ``[[robot, version], ...]``."""
        return [[j, h.version] for j, h in sorted(self.heard.items())]

    def tombstones(self) -> list[list]:
        """The tombstones as a beacon carries them: ``[[robot, version, from, cells], ...]``
        (cells sorted)."""
        return [[r, t.version, t.start, [[i, j] for i, j in sorted(t.cells)]]
                for r, t in sorted(self.dead.items())]


class Beacon:
    """Sends this robot's ``alive``: its version, position, tour, tombstones and reach."""

    def __init__(self, outbox: Outbox, me: int) -> None:
        self._outbox, self.me = outbox, me
        self.version = 0
        self.sent = 0
        # more fields for every beacon (``idle: rendezvous`` adds its gossip, ``mates``)
        self.extra: Callable[[], dict] | None = None

    def body(self, position: Point, tour: list[Cell], mates: Teammates,
             **fields: Any) -> dict:
        """An ``alive``'s fields besides ``rid``: where it is, its tour, its tombstones, its
        reach, then ``fields`` (the optional ones its sender has: ``done``, ``leg``,
        ``seen``, ``ask``) and, with :attr:`extra`, those."""
        return {"position": [float(position[0]), float(position[1])],
                "tour": [[i, j] for i, j in tour], "dead": mates.tombstones(),
                "reach": float(mates.reach), **fields, **(self.extra() if self.extra else {})}

    def broadcast(self, position: Point, tour: list[Cell], mates: Teammates,
                  **fields: Any) -> None:
        """Tell everyone in reach."""
        self.sent += 1
        self._outbox.broadcast(ALIVE, (self.me, self.version),
                               **self.body(position, tour, mates, **fields))

    def answer(self, dst: int, position: Point, tour: list[Cell], mates: Teammates,
               **fields: Any) -> None:
        """Answer ``dst``'s ``ping`` (or ``ask``): the same beacon, to it alone."""
        self.sent += 1
        self._outbox.send(dst, ALIVE, (self.me, self.version), direct=True,
                          **self.body(position, tour, mates, **fields))
