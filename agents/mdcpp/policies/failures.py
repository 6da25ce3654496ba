"""Failures over the radio (``algorithm.failures: reclaim``; ``docs/protocol.md``, "Failures").

A robot never learns from the kernel that a teammate failed: it notices silence. This module is
one robot's side of it:

- **beacons**: an ``alive`` every ``heartbeat_s`` and at once after every change of its owned
  set (:class:`~agents.mdcpp.policies.teammates.Beacon`), remembered by its teammates
  (:class:`~agents.mdcpp.policies.teammates.Teammates`);
- **presumption**: robot ``j`` presumes teammate ``i`` dead only on evidence that it should
  have heard it: ``i`` silent for ``presume_s``, every point where ``i`` could be (its last
  position and the first cells of its last tour it could have reached since: a covering robot
  stays on its own cells) within ``reach`` of ``j``, and :data:`PINGS` direct ``ping`` messages,
  a timeout apart, unanswered; never while ``j`` itself has heard nobody for the suspend time
  (it may be the one cut off, in a team of three or more), until it is :data:`ALONE` (silent
  that long, and it has been at every teammate's last position meanwhile). Being out of range
  is therefore never failure, but for a robot alone on the evidence it has: its ``reach`` grows
  only by hearing someone, so without this a survivor that heard its teammates only near by
  (a team of two whose other robot fails early) could never judge them;
- **reclaim, in two stages**: after ``presume_s`` of silence the tour from index
  :meth:`Beacons.prefix` on (stage 1: the cells ``i`` cannot have reached before it suspended,
  below), after ``2 x presume_s`` all of it (stage 2). The presumer asks for a round; its
  presumptions go to the leader with its ``locked`` (``claims``, and every member's newest
  ``views`` of long-silent teammates); the leader deals the dead robot's cells with the pool and
  the ``prepare`` carries the tombstones (``tombs``) every member records when the round
  commits; beacons gossip them; a leader that heard a smaller id lately outside its round
  reclaims nothing (two rounds at once would deal the same cells twice);
- **hand-back**: a robot that hears a tombstone for itself drops the cells of it it still owns
  (but the cell its body is covering: a leg is never abandoned) before it starts another leg;
  a robot that has heard nobody for ``presume_s / 2`` while it should hear a teammate (the
  mirror of the presumption) starts no leg until it hears anyone (and so its tombstones), and
  moves towards its teammates' last positions meanwhile, covering nothing;
- **yield**: a robot that hears a teammate's beacon whose current leg is a cell it owns itself
  (a presumed-dead robot come back mid-leg) drops that cell, unless it is covering it too;
- **witnesses** (``unreported_cells``, default 1): beacons list the versions of their
  teammates' owned sets they hold (``seen``); a robot with that many covers no teammate holds
  starts no leg, asks (``ask``: answer me) and, unanswered, goes towards its teammates until
  one holds them, so that a robot that fails takes at most that many covered cells' news with
  it; beacons also gossip the newest tours of long-silent teammates (``views``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from agents.mdcpp.policies.teammates import Beacon, Teammates
from agents.mdcpp.protocol.messages import PING, RoundMessage, wire
from mdcpp_sim.api.grid import Cell, Point

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts

PINGS = 3
"""How many direct pings, a latency timeout apart, a silent teammate leaves unanswered before
it is presumed dead."""

SUSPEND = 0.5
"""A robot that has heard nobody for this fraction of ``presume_s`` (while it should hear a
teammate) starts no leg until it hears anyone."""

ALONE = 10
"""A robot that has heard nobody for this many ``presume_s``, and has been at the last position
of every teammate it should hear meanwhile, is alone on the evidence it has: it presumes them,
wherever they could be (a radio blackout of its own that long is taken for the failure of
everyone else)."""


@dataclass
class Presumed:
    """A teammate this robot presumed dead, and the evidence."""

    robot: int
    version: int  # the version of its owned set last heard
    stage: int  # 1: its tour from prefix() on; 2: all of it
    tour: tuple[Cell, ...]  # its uncovered cells at that version, in its order
    t: float
    evidence: dict = field(default_factory=dict)


class NoBeacons:
    """No beacons (``failures: ignore`` and ``idle`` other than ``rendezvous``): robots know
    of their teammates only what rounds tell them, and nothing of failures."""

    def start(self) -> None:
        """The robot starts its mission."""

    def changed(self) -> None:
        """The robot's owned set may have changed."""

    def before_leg(self) -> bool:
        """Before the robot starts a leg; whether it may start one now."""
        return True

    def heard(self, msg: RoundMessage) -> None:
        """Any checked message came from ``msg.src``."""

    def on_alive(self, msg: RoundMessage) -> None:
        """A teammate's beacon: not listened to."""

    def on_ping(self, msg: RoundMessage) -> None:
        """A teammate asks whether this robot is there: not answered."""

    def learn(self, tombs: list[tuple[int, int, int, tuple[Cell, ...]]]) -> None:
        """A round this robot was in committed with these tombstones."""

    def wants_reclaim(self) -> bool:
        """Does this robot hold presumptions to reclaim (it asks for a round)?"""
        return False

    def alone(self) -> bool:
        """May a presumer that hears nobody else reclaim by itself?"""
        return False

    def listen_for_silent(self) -> bool:
        """With nothing to cover: go and listen for a silent teammate? Whether it moved."""
        return False

    def locked_fields(self) -> dict:
        """What a member's ``locked`` carries of failures."""
        return {}

    def reclaims_of_round(self, ids: list[int], offers: dict, member_claims: dict
                          ) -> dict[int, tuple[int, int, list[Cell]]]:
        """What a round over ``ids`` that this robot leads takes over of robots presumed
        dead: robot -> (version, from, cells dealt)."""
        return {}


class Beacons(NoBeacons):
    """Beacons, tombstones and hand-backs of one robot (``idle: rendezvous`` without
    ``failures: reclaim``: what idle robots know of their teammates), presuming nobody dead;
    :class:`Reclaim` presumes, suspends and goes listening too."""

    def __init__(self, parts: Parts) -> None:
        self.parts = parts
        self.id = parts.id
        self.mates = Teammates(parts.id)
        self.beacon = Beacon(parts.outbox, parts.id)
        self.presumed: dict[int, Presumed] = {}  # not reclaimed yet
        self._pinging: dict[int, int] = {}  # teammate -> pings sent in the current series
        self._seen: tuple[int, int] = (-1, -1)  # identity and size of the owned set last seen
        self._last: frozenset[Cell] = frozenset()  # the owned set last seen
        self._covered: set[Cell] = set()  # the cells this robot covered
        self._handback = False  # a tombstone for itself not applied yet
        self._handed: set[Cell] = set()  # cells of its own tombstones it has handed back
        self._search: list[Point] = []  # suspended: teammates' last positions, to visit in turn
        # since it last heard anyone (that time), the teammates at whose last position it was
        self._visited: tuple[float, set[int]] = (-math.inf, set())
        self._unreported: list[int] = []  # the version after each cover no teammate holds yet
        self._asked: tuple[float, int] = (-math.inf, 0)  # waiting for a witness: last ask, tries
        self.specs = {s.id: s for s in parts.ctx.task.team}

    # --- this robot's beacons -------------------------------------------------------------

    def start(self) -> None:
        """Beacon now, and every ``heartbeat_s`` from a random phase (one draw), so that the
        robots' checks of their teammates' silence do not all fall at one time."""
        phase = float(self.parts.ctx.rng.uniform(0.0, 1.0))
        self.parts.timers.after(phase * self.parts.settings.heartbeat_s, self._tick)
        self.changed()

    def tour(self) -> list[Cell]:
        """This robot's uncovered owned cells in the order it will cover them."""
        d = self.parts.driver
        cells = [d.leg_cell] if d.leg_cell is not None and d.leg_cell in d.owned else []
        return cells + [c for c in d.plan if c in d.owned]

    def changed(self) -> None:
        """If the owned set changed since last seen (a new set, or a covered cell), a new
        version, beaconed at once."""
        owned = self.parts.driver.owned
        seen = (id(owned), len(owned))
        if seen == self._seen:
            return
        # the same set, smaller: covered cells left it
        covered = self._last - owned if seen[0] == self._seen[0] else frozenset()
        self._covered |= covered
        self._seen, self._last = seen, frozenset(owned)
        self.beacon.version += 1
        self._unreported += [self.beacon.version] * len(covered)
        if self.must_report():
            self._ask(changed=True)
        else:
            self._send()

    def covered_while_presumed(self) -> set[Cell]:
        """Cells of this robot's own tombstones that it covered itself (silent, it did not
        know): whoever took them over drops them (a beacon's ``done``)."""
        return self._covered & self.mates.reclaimed_cells(self.id)

    def _leg(self) -> Cell | None:
        """The cell its body is covering now, if any."""
        d = self.parts.driver
        return d.leg_cell if d.leg is not None else None

    def _fields(self) -> dict:
        """A beacon's optional fields: ``done`` (:meth:`covered_while_presumed`), ``leg``,
        and what :meth:`_more_fields` adds."""
        done, leg = self.covered_while_presumed(), self._leg()
        fields: dict = {"done": wire(done)} if done else {}
        if leg is not None:
            fields["leg"] = [[leg[0], leg[1]]]
        self._more_fields(fields)
        return fields

    def _more_fields(self, fields: dict) -> None:
        """More optional fields of a beacon (:class:`Reclaim`'s)."""

    def _send(self, **more: bool) -> None:
        self.beacon.broadcast(self.parts.ctx.body.position(), self.tour(), self.mates,
                              **self._fields(), **more)

    def _tick(self) -> None:
        self._send()
        self._check_silences()
        self.parts.timers.after(self.parts.settings.heartbeat_s, self._tick)

    # --- what it hears ----------------------------------------------------------------------

    def heard(self, msg: RoundMessage) -> None:
        """Any checked message: its sender is alive (a series of pings to it ends)."""
        now = self.parts.ctx.clock.now
        self.mates.heard_now(msg.src, now)
        self._pinging.pop(msg.src, None)
        p = self.presumed.get(msg.src)
        if p is not None:  # wrong, as it turns out: it talks; not reclaimed yet, so forget it
            del self.presumed[msg.src]
            self.parts.ctx.telemetry.trace("unpresumed", dead=msg.src, version=p.version)

    def on_alive(self, msg: RoundMessage) -> None:
        ctx = self.parts.ctx
        if self.mates.on_alive(msg, ctx.clock.now, ctx.body.position()):
            self._tombstones_changed()
        self.mates.gossip(msg.views)
        for robot, version in msg.seen:
            if robot == self.id:  # a witness: it holds this robot's owned set at version
                self._unreported = [v for v in self._unreported if v > version]
        if msg.ask:  # it waits for a witness of its covers: this robot now is one
            self.on_ping(msg)
        elif self._unreported and self.must_report():
            self._ask()  # waiting for a witness, and somebody is there: ask it
        d = self.parts.driver
        # cells it covered, or is covering, that this robot owns: it came back (mid-leg)
        drop = {c for c in (set(msg.done) | set(msg.leg)) & d.owned if c != d.leg_cell}
        if drop:
            d.set_owned(d.owned - drop)
            ctx.telemetry.trace("yielded", to=msg.src, cells=sorted([i, j] for i, j in drop))

    def on_ping(self, msg: RoundMessage) -> None:
        """A teammate wonders whether this robot is there: answer it alone."""
        self.beacon.answer(msg.src, self.parts.ctx.body.position(), self.tour(), self.mates,
                           **self._fields())

    def learn(self, tombs: list[tuple[int, int, int, tuple[Cell, ...]]]) -> None:
        """A round this robot was in committed: its tombstones."""
        if any([bool(self.mates.tombstone(r, v, s, c)) for r, v, s, c in tombs]):
            self._tombstones_changed()

    def _tombstones_changed(self) -> None:
        self._drop_settled()
        if self.mates.reclaimed_cells(self.id) - self._handed:
            self._handback = True

    # --- hand-back and suspension ---------------------------------------------------------

    def before_leg(self) -> bool:
        """Before the robot starts a leg: apply a tombstone for itself (not while in a round:
        its cells are frozen); returns whether it may start a leg now (if not, it moves
        towards a teammate to listen for, covering nothing)."""
        r = self.parts
        if self._handback and r.rounds.lock is None:
            self._handback = False
            t = self.mates.dead[self.id]
            lost = t.cells - self._handed
            self._handed |= lost
            d = r.driver
            drop = {c for c in d.owned & lost if c != d.leg_cell or d.leg is None}
            if drop:
                d.set_owned(d.owned - drop)
            r.ctx.telemetry.trace("hand_back", version=t.version, start=t.start,
                                  cells=sorted([i, j] for i, j in drop))
            self.changed()
        if self.must_report():
            self._ask()
            if self._asked[1] > PINGS:  # unanswered: nobody in reach, go and find one
                self._listen()
            return False
        self._asked = (-math.inf, 0)
        if not self.suspended():
            self._search = []
            return True
        self._listen()
        return False

    def must_report(self) -> bool:
        """Must this robot be heard before it covers more (:class:`Reclaim`)?"""
        return False

    def _ask(self, changed: bool = False) -> None:
        """Beacon with ``ask`` (answer me), a latency timeout after the last ask, then at
        twice the interval each time up to ``heartbeat_s``; at once if its owned set
        ``changed`` (a changed set is always beaconed); the robot wakes for the next ask."""
        now, (last, tries) = self.parts.ctx.clock.now, self._asked
        wait = min(self.parts.latency.timeout() * 2 ** min(max(0, tries - PINGS), 16),
                   self.parts.settings.heartbeat_s)
        if now - last < wait and not changed:
            return
        self._asked = (now, tries + 1)
        self._send(ask=True)
        self.parts.timers.after(wait, lambda: None)

    def suspended(self) -> bool:
        """Does this robot start no leg until it hears anyone (:class:`Reclaim`)?"""
        return False

    def cut_off(self) -> bool:
        """Has this robot heard nobody for ``SUSPEND x presume_s``, in a team of three or
        more? Then it may be the one cut off, and presumes nobody (in a team of two there is
        nobody else to tell its teammate's failure from its own isolation), until it is
        :data:`ALONE`: silent ``ALONE x presume_s``, and it has been at the last position of
        every teammate it should hear since it last heard anyone."""
        silent = self.parts.ctx.clock.now - self.mates.last_heard_any
        if len(self.specs) <= 2 or silent < SUSPEND * self.parts.settings.presume_s:
            return False
        return not self._alone()

    def _alone(self) -> bool:
        """Is this robot :data:`ALONE` on the evidence it has: silent ``ALONE x presume_s``, and
        at the last position of every teammate it should hear since it last heard anyone?"""
        last = self.mates.last_heard_any
        since, visited = self._visited
        return (self.parts.ctx.clock.now - last >= ALONE * self.parts.settings.presume_s
                and since == last and not self._awaited() - visited)

    def _awaited(self) -> set[int]:
        """The teammates it should hear: heard once, not presumed dead, their cells (but the
        prefix it may be covering) not reclaimed."""
        return {j for j, h in self.mates.heard.items() if j not in self.presumed
                and not self.mates.reclaimed(j, h.version, self.prefix(j))}

    def _note_visits(self) -> None:
        """Remember the teammates at whose last position it is, in the silence under way."""
        last, d = self.mates.last_heard_any, self.parts.driver
        if self._visited[0] != last:
            self._visited = (last, set())
        self._visited[1].update(j for j, h in self.mates.heard.items() if d.arrived(h.position))

    def _listen(self) -> None:
        """Suspended, with no leg under way: a hop towards the last position of a teammate,
        nearest first, in turn, until it hears anyone."""
        d = self.parts.driver
        if d.leg is not None:
            return
        self._note_visits()
        here, heard = self.parts.ctx.body.position(), self.mates.heard
        if not self._search:  # (a robot suspended hears nothing: these positions stay)
            self._search = [heard[j].position for j in sorted(
                heard, key=lambda j: (math.dist(here, heard[j].position), j))]
        if self._search:
            d.hop_in_turn(self._search)

    # --- presumption --------------------------------------------------------------------------

    def prefix(self, robot: int) -> int:
        """How many of ``robot``'s first tour cells it may have covered after its last beacon
        heard before it suspends (``heartbeat_s`` later at most, then ``SUSPEND x
        presume_s``), one more for the leg under way: stage 1 leaves them to it."""
        s = self.parts.settings
        per_cell = self.parts.ctx.task.grid.cell / (4 * self.specs[robot].v_det)
        return 2 + int((s.heartbeat_s + SUSPEND * s.presume_s) / per_cell)

    def _from(self, p: Presumed) -> int:
        return self.prefix(p.robot) if p.stage == 1 else 0

    def wants_reclaim(self) -> bool:
        """Does this robot hold presumptions not reclaimed yet (it asks for a round)? Those
        that a round it heard of has reclaimed meanwhile are dropped."""
        self._drop_settled()
        return bool(self.presumed)

    def _drop_settled(self) -> None:
        """Forget the presumptions a round has reclaimed all of meanwhile."""
        for r in [r for r, p in self.presumed.items() if self._settled(p)]:
            del self.presumed[r]

    def _settled(self, p: Presumed) -> bool:
        """Is nothing left to reclaim of presumption ``p``?"""
        start = self._from(p)
        return self.mates.reclaimed(p.robot, p.version, start) or not (
            set(p.tour[start:]) - self.mates.reclaimed_cells(p.robot, p.version))

    def alone(self) -> bool:
        """Has this robot heard none but the teammates it presumed dead for two heartbeats (a
        round of its own may reclaim then; else its teammates are busy, and it tries again)?"""
        now, hb = self.parts.ctx.clock.now, self.parts.settings.heartbeat_s
        return all(now - t > 2 * hb for r, t in self.mates.last_heard.items()
                   if r not in self.presumed)

    def claims(self) -> list[list]:
        """Its presumptions as a ``locked`` carries them: ``[[robot, version, stage, tour]]``."""
        return [[p.robot, p.version, p.stage, [[i, j] for i, j in p.tour]]
                for p in sorted(self.presumed.values(), key=lambda p: p.robot)]

    def locked_fields(self) -> dict:
        """Its presumptions (``claims``) and its views of the silent (``views``), if any."""
        return {k: v for k, v in (("claims", self.claims()), ("views", self.views())) if v}

    def views(self) -> list[list]:
        """Its newest beacons of teammates silent for ``presume_s / 2`` (maybe presumed dead
        by another member): ``[[robot, version, tour], ...]``."""
        now, s = self.parts.ctx.clock.now, self.parts.settings
        return [[j, h.version, [[a, b] for a, b in self.mates.tour_of(h)]]
                for j, h in sorted(self.mates.heard.items())
                if h.tour and self.mates.silent_for(j, now) >= SUSPEND * s.presume_s]

    def reclaims_of_round(self, ids: list[int], offers: dict, member_claims: dict
                          ) -> dict[int, tuple[int, int, list[Cell]]]:
        """What a round over ``ids`` that this robot leads takes over: the robots presumed
        dead by its members (its own presumptions, and ``member_claims``, member -> (claims,
        views) as their ``locked`` carried them; :meth:`reclaims`), less the cells a member
        pools itself (``offers``: member -> (key, alpha, cells)): robot -> (version, from,
        cells dealt)."""
        claims, views = list(self.claims()), list(self.views())
        for i in ids:
            if i != self.id and i in member_claims:
                claims += member_claims[i][0]
                views += member_claims[i][1]
        claims = [(r, v, s, tuple(map(tuple, t))) for r, v, s, t in claims]
        views = [(r, v, tuple(map(tuple, t))) for r, v, t in views]
        taken: set[Cell] = set().union(*(offers[i][2] for i in ids))
        out = {}
        for robot, (version, start, cands) in self.reclaims(ids, claims, views).items():
            cells = sorted(set(cands) - taken)
            taken.update(cells)
            out[robot] = (version, start, cells)
        return out

    def reclaims(self, members: list[int], claims: list, views: list
                 ) -> dict[int, tuple[int, int, list[Cell]]]:
        """What a round over ``members`` reclaims, from their ``claims`` (this robot's among
        them) and ``views``: for each teammate presumed dead that is not a member (it answered:
        it is alive), the newest tour anyone heard, from the stage's index on, less the cells
        of it known reclaimed: robot -> (version, from, cells). Empty while a teammate with a
        smaller id than this leader, heard within two heartbeats, is not a member: that one
        may be leading a round of its own, and two rounds reclaiming at once would deal the
        same cells twice; the round led by the smallest id in contact reclaims."""
        presumed: dict[int, int] = {}  # robot -> the highest stage claimed
        newest: dict[int, tuple[int, tuple[Cell, ...]]] = {}
        for robot, version, stage, tour in claims:
            presumed[robot] = max(presumed.get(robot, 0), stage)
            if robot not in newest or version > newest[robot][0]:
                newest[robot] = (version, tour)
        for robot, version, tour in views:
            if robot in newest and version > newest[robot][0]:
                newest[robot] = (version, tour)
        now, hb = self.parts.ctx.clock.now, self.parts.settings.heartbeat_s
        if any(j < self.id and j not in members and j not in presumed and now - t <= 2 * hb
               for j, t in self.mates.last_heard.items()):
            return {}  # a smaller id heard lately is out of this round: its round reclaims
        out = {}
        for robot, stage in sorted(presumed.items()):
            version, tour = newest[robot]
            start = self.prefix(robot) if stage == 1 else 0
            cells = set(tour[start:]) - self.mates.reclaimed_cells(robot, version)
            if robot in members or not cells or self.mates.reclaimed(robot, version, start):
                continue
            out[robot] = (version, start, sorted(cells))
        return out

    def _could_be(self, robot: int, now: float) -> list[Point]:
        """Where ``robot`` could be now: its last position and the centroids of the tour cells
        it could have reached since its last beacon (a leg's in-cell part takes at least
        ``cell / (4 v_det)``: half a cell at twice the mean detection speed) and, with
        ``unreported_cells`` set, since a robot waiting to be heard (:meth:`must_report`) goes
        towards its teammates, the points towards their last positions it could have reached
        at twice its mean transit speed (towards this robot it only comes nearer): the
        farthest point is one of these."""
        h = self.mates.view(robot)
        assert h is not None
        grid = self.parts.ctx.task.grid
        spec = self.specs[robot]
        n = 1 + int((now - h.sent_at) / (grid.cell / (4 * spec.v_det)))
        pts = [h.position, *(grid.centroid(c) for c in h.tour[:n])]
        if math.isinf(self.parts.settings.unreported_cells):
            return pts
        go = 2 * spec.v_max * (now - h.sent_at)
        for j, k in sorted(self.mates.heard.items()):
            d = math.dist(h.position, k.position)
            if j != robot and d > 0:
                f = min(1.0, go / d)
                pts.append((h.position[0] + f * (k.position[0] - h.position[0]),
                            h.position[1] + f * (k.position[1] - h.position[1])))
        return pts

    def _farthest(self, robot: int, now: float) -> float:
        """The distance from this robot to the farthest point where ``robot`` could be."""
        here = self.parts.ctx.body.position()
        return max(math.dist(here, p) for p in self._could_be(robot, now))

    def _in_reach(self, robot: int, now: float) -> float | None:
        """The farthest point where ``robot`` could be, if it is within reach; else None."""
        far = self._farthest(robot, now)
        return far if far <= self.mates.reach else None

    def _judgeable(self, robot: int, now: float) -> float | None:
        """The farthest point where ``robot`` could be, if this robot should hear it there:
        within reach, or anywhere once this robot is :data:`ALONE` (its reach grows only by
        hearing someone: a survivor that heard its teammates only near by could else never
        judge them); else None."""
        far = self._farthest(robot, now)
        return far if far <= self.mates.reach or self._alone() else None

    def _stage(self, robot: int, now: float) -> int:
        """The stage a presumption of ``robot`` would have now (0: none yet): 1 after
        ``presume_s`` of silence, 2 after twice that; only if that stage is not reclaimed."""
        s, h = self.parts.settings, self.mates.heard[robot]
        tour, silent = self.mates.tour_of(h), self.mates.silent_for(robot, now)
        for stage, wait, start in ((2, 2 * s.presume_s, 0),
                                   (1, s.presume_s, self.prefix(robot))):
            if (silent >= wait
                    and set(tour[start:]) - self.mates.reclaimed_cells(robot, h.version)
                    and not self.mates.reclaimed(robot, h.version, start)):
                return stage
        return 0

    def _check_silences(self) -> None:
        """Presume silent teammates dead (:class:`Reclaim`)."""

    def _ping(self, robot: int, stage: int) -> None:
        if robot not in self._pinging:
            return  # it answered (or said anything)
        now = self.parts.ctx.clock.now
        far = self._judgeable(robot, now)
        if far is None or self.cut_off():
            del self._pinging[robot]  # out of reach now, or cut off: no evidence
            return
        if self._pinging[robot] == PINGS:
            del self._pinging[robot]
            self._presume(robot, stage, far)
            return
        self._pinging[robot] += 1
        self.parts.outbox.send(robot, PING, (self.id, self._pinging[robot]), direct=True)
        self.parts.timers.after(self.parts.latency.timeout(), lambda: self._ping(robot, stage))

    def _presume(self, robot: int, stage: int, far: float) -> None:
        h = self.mates.view(robot)
        assert h is not None
        now = self.parts.ctx.clock.now
        here = self.parts.ctx.body.position()
        evidence = {"last_heard_t": self.mates.last_heard[robot],
                    "last_position": list(h.position), "at": list(here),
                    "distance": math.dist(here, h.position), "farthest": far,
                    "reach": self.mates.reach, "pings": PINGS}
        if far > self.mates.reach:  # it could be out of reach: on being alone (ALONE)
            evidence["alone"] = True
        p = Presumed(robot, h.version, stage, self.mates.tour_of(h), now, evidence)
        if self._settled(p):
            return  # reclaimed while it pinged (another robot's round)
        self.presumed[robot] = p
        self.parts.ctx.telemetry.trace("presumed", dead=robot, version=h.version, stage=stage,
                                       cells=len(h.tour), **evidence)
        self.parts.backoff.retry_now()  # ask for a round at once


class Reclaim(Beacons):
    """``failures: reclaim``: beacons, and presumptions of silent teammates on evidence,
    suspension, witnesses of its covers (module doc)."""

    def _more_fields(self, fields: dict) -> None:
        """With ``unreported_cells`` set, ``seen`` (every beacon witnesses what its sender
        holds of its teammates), and the ``views`` of teammates long silent (gossip: whoever
        reclaims their cells knows the newest tour anyone heard)."""
        if not math.isinf(self.parts.settings.unreported_cells):
            fields["seen"] = self.mates.seen()
        views = self.views()
        if views:
            fields["views"] = views

    def must_report(self) -> bool:
        """Must this robot be heard before it covers more? It has covered ``unreported_cells``
        cells that no teammate is known to hold in its beacons (a teammate's ``seen``), and
        some teammate it has not presumed dead could hear of them. Else, were it to fail now,
        those cells would be reclaimed and covered again."""
        if len(self._unreported) < self.parts.settings.unreported_cells:
            return False
        now, presume = self.parts.ctx.clock.now, self.parts.settings.presume_s
        return any(j not in self.presumed and (j not in self.mates.dead or self.mates.silent_for(
            j, now) < presume) for j in self.specs if j != self.id)

    def suspended(self) -> bool:
        """Has this robot heard nobody for ``SUSPEND x presume_s`` while it should hear a
        teammate it has not presumed dead (so that teammate may be presuming it dead)?"""
        now = self.parts.ctx.clock.now
        if now - self.mates.last_heard_any < SUSPEND * self.parts.settings.presume_s:
            return False
        return any(self._in_reach(j, now) is not None for j in self._awaited())

    def listen_for_silent(self) -> bool:
        """A robot with nothing to cover goes and listens for a teammate silent for
        ``presume_s`` whose cells it cannot yet presume reclaimable (it is out of reach of
        where that teammate could be): a hop towards the middle of those points; there, if it
        has heard nobody for ``SUSPEND x presume_s``, on to that teammate's last position
        once in the silence (being :data:`ALONE` needs it). Returns whether it moved."""
        d, now = self.parts.driver, self.parts.ctx.clock.now
        if not d.idle():
            return False
        self._note_visits()
        lonely = now - self.mates.last_heard_any >= SUSPEND * self.parts.settings.presume_s
        for robot, h in sorted(self.mates.heard.items()):
            if (robot in self.presumed or not h.tour or self.mates.reclaimed(robot, h.version)
                    or self.mates.silent_for(robot, now) < self.parts.settings.presume_s
                    or self._judgeable(robot, now) is not None):
                continue
            pts = self._could_be(robot, now)
            mid = (sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts))
            if not d.arrived(mid):
                d.hop_towards(mid)
            elif lonely and robot not in self._visited[1]:
                d.hop_towards(h.position)
            else:
                continue
            return True
        return False

    def _check_silences(self) -> None:
        """Start a series of pings to every teammate silent for ``presume_s`` that this robot
        should hear and whose cells were not reclaimed (at that stage)."""
        now = self.parts.ctx.clock.now
        if self.cut_off():
            return  # it hears nobody at all: it may be the one cut off
        for robot in sorted(self.mates.heard):
            p = self.presumed.get(robot)
            stage = self._stage(robot, now)
            if (robot in self._pinging or stage == 0 or (p is not None and p.stage >= stage)
                    or self._judgeable(robot, now) is None):
                continue
            self._pinging[robot] = 0
            self._ping(robot, stage)
