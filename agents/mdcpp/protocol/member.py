"""The member's side of a round (``docs/protocol.md``, "States of one robot").

A locked robot freezes its swappable cells (all but its current leg's and ``reserve`` more) and
tells the leader them; once offered a share (``prepare``) it holds it, still frozen, until it
learns the verdict, from the leader (``commit``/``abort``) or, if that is late, from anyone who
knows (``status``/``outcome``). A leader is a member of its own round too: it locks and finishes
through this side.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from itertools import islice
from typing import TYPE_CHECKING

from agents.mdcpp.protocol.messages import (
    ABORT,
    BUSY,
    COMMIT,
    DONE,
    LOCKED,
    OUTCOME,
    READY,
    REFUSE,
    RoundId,
    RoundMessage,
    wire,
)
from agents.mdcpp.protocol.rounds import Lock
from mdcpp_sim.api.grid import Cell, Point

if TYPE_CHECKING:
    from agents.mdcpp.robot import Robot

PATIENCE = 8
"""How many timeouts a locked member waits for its offer before it leaves the round."""


def _nothing(rid: RoundId, lock: Lock, share: list[Cell] | None) -> None:
    """What a pooled round's member does once it left a round: nothing more."""


class Member:
    """Taking part in a round: lock, hold the offer, apply the verdict, leave."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.id = robot.id
        self.rounds, self.driver, self.outbox = robot.rounds, robot.driver, robot.outbox
        self.timers, self.latency, self.backoff = robot.timers, robot.latency, robot.backoff
        # called once this robot has left a round (its id, lock, the share it took or None):
        # pairwise exchanges keep track of whom the robot is stable with
        self.after_finish: Callable[[RoundId, Lock, list[Cell] | None], None] = _nothing

    def take_lock(self, rid: RoundId, leader: int, hops: int) -> None:
        """Freeze the swappable cells for round ``rid``, led by ``leader`` (maybe this robot,
        0 hops away)."""
        d = self.driver
        reserved = self._reserved()
        self.rounds.lock = Lock(rid, leader, frozenset(reserved), frozenset(d.owned - reserved),
                                self.robot.ctx.body.position(), hops=max(1, hops))
        self.robot.ctx.telemetry.trace("lock", rid=list(rid), leader=leader,
                                       **self.robot.relay.lock_fields(hops))
        if leader != self.id:
            patience = PATIENCE * self.latency.timeout() * hops
            self.timers.after(patience, lambda: self._lock_expired(rid))

    def _reserved(self) -> set[Cell]:
        """The cells a lock keeps out of the round: the current leg's and ``reserve`` more."""
        d = self.driver
        reserved = set()
        if d.leg_cell is not None:
            reserved.add(d.leg_cell)
        reserved.update(islice(d.plan, self.robot.settings.reserve))
        return reserved & (d.owned | {d.leg_cell})

    def nothing_to_deal(self) -> bool:
        """Would this robot, locked now, pool nothing: no swappable cell and no presumption to
        reclaim (``docs/protocol.md``, "Nothing to deal")?"""
        return self.driver.owned <= self._reserved() and not self.robot.failures.wants_reclaim()

    def estimate(self) -> dict:
        """This robot's predictions as ``locked`` and ``eta`` carry them: when it will have
        covered the cells a round leaves it (its current leg's and ``reserve`` path cells) and
        all its cells, at its estimated paces."""
        d, lock = self.driver, self.rounds.lock
        kept = self.robot.settings.reserve
        if lock is not None:  # locked: the path's first cells that the lock reserved
            kept = next((k for k, c in enumerate(d.plan) if c not in lock.reserved), len(d.plan))
        return d.paces.wire(d.finish_s(kept), d.finish_s())

    def _inside(self, p: Point) -> Point:
        """``p`` moved into E0 if it is not in it (a leader's heap key always is: this keeps a
        stray ``prepare`` from sending the body outside)."""
        g = self.robot.ctx.task.grid
        return (min(max(p[0], 0.0), g.width), min(max(p[1], 0.0), g.height))

    def hold(self, lock: Lock, share: list[Cell]) -> None:
        """Prepared: hold ``share`` (the cells this robot takes if the round commits)."""
        lock.share, lock.prepared_at = share, self.robot.ctx.clock.now
        self.robot.ctx.telemetry.trace("prepared", rid=list(lock.rid))

    def maybe_search(self) -> None:
        """A prepared member whose outcome is late (``give_up_s`` after it was prepared, when
        its leader stops repeating verdicts) and that would stand still (nothing it may cover
        next) looks for someone who knows: a hop at a time along its route, moving without
        sensing, which covers nothing; at the route's end (its own goal) it waits. It keeps
        asking (``status``) all along (``docs/protocol.md``, "A late outcome")."""
        lock, d = self.rounds.lock, self.driver
        if (lock is None or lock.share is None or lock.leader == self.id or d.leg is not None
                or self.robot.ctx.clock.now < lock.prepared_at + self.robot.settings.give_up_s
                or not lock.route):
            return
        if not lock.searching:
            lock.searching = True
            self.robot.ctx.telemetry.trace(
                "search", rid=list(lock.rid), leader=lock.leader,
                at=list(self.robot.ctx.body.position()), route=[list(p) for p in lock.route])
        while len(lock.route) > 1 and d.arrived(lock.route[0]):
            lock.route.pop(0)
        if not d.arrived(lock.route[0]):
            d.hop_towards(lock.route[0])

    def finish(self, rid: RoundId, how: str, share: Iterable[Cell] | None) -> None:
        """Leave round ``rid``: with ``share``, the round's cells replace the frozen ones."""
        lock = self.rounds.lock
        assert lock is not None and lock.rid == rid
        self.rounds.lock = None
        self.rounds.finished.add(rid)
        self.robot.ctx.telemetry.trace("unlock", rid=list(rid), how=how)
        if share is not None:
            self.driver.set_owned((self.driver.owned & lock.reserved) | set(share))
            if lock.tombs:
                self.robot.failures.learn(list(lock.tombs))
        if self.driver.spare() >= self.robot.settings.n0:
            self.backoff.reset()
        elif share is not None or rid[0] == self.id:
            self.backoff.back_off()  # the neighbourhood has little to share: do not ask at once
        self.after_finish(rid, lock, None if share is None else list(share))

    def _lock_expired(self, rid: RoundId) -> None:
        """Locked but never offered a share: leave. Safe, since nothing was prepared; a late
        ``prepare`` is refused and the leader aborts."""
        lock = self.rounds.lock
        if lock is not None and lock.rid == rid and lock.share is None:
            self.finish(rid, "left", None)

    def _ask_outcome(self, rid: RoundId) -> None:
        """Prepared, and the outcome is late: ask everyone in reach (any member may know)."""
        lock = self.rounds.lock
        if lock is None or lock.rid != rid:
            return
        self.robot.relay.ask_outcome(self.outbox, lock, rid)
        self.timers.after(self.backoff.retry_delay(), lambda: self._ask_outcome(rid))

    def _learn(self, rid: RoundId, verdict: str) -> None:
        """Apply a round's outcome if this robot is in that round."""
        lock = self.rounds.lock
        if lock is None or lock.rid != rid:
            return
        if verdict == COMMIT and lock.share is None:
            return  # cannot happen: the leader commits only when every member is prepared
        self.rounds.outcomes[rid] = verdict
        self.finish(rid, verdict, lock.share if verdict == COMMIT else None)

    # --- messages ------------------------------------------------------------------------

    def on_lock(self, msg: RoundMessage) -> None:
        """A leader asks this robot to freeze its cells: lock (if free) and say which, else busy."""
        rounds, rid, src = self.rounds, msg.rid, msg.src
        if rid in rounds.finished:
            return
        if rounds.lock is None and rounds.leading is None and (
            rounds.discovery is None or rounds.discovery.rid == rid
        ):
            rounds.discovery = None
            self.robot.formation.joined(rounds, msg.members)
            self.take_lock(rid, src, len(msg.path) - 1 if msg.path else 1)
        lock = rounds.lock
        if lock is not None and lock.rid == rid:
            # what the leader's deal needs besides the cells: presumptions and views of the
            # silent (failures: reclaim), estimates (balance: predicted)
            more = {**self.robot.failures.locked_fields(), **self.robot.balance.locked_fields()}
            self.outbox.send(src, LOCKED, rid, position=list(lock.position),
                             alpha=self.robot.ctx.body.spec.alpha, cells=wire(lock.swappable),
                             **more)
        else:
            self.outbox.send(src, BUSY, rid)

    def on_prepare(self, msg: RoundMessage) -> None:
        """The leader offers a share: hold it and say ready (or refuse, if not locked for it)."""
        lock, rid = self.rounds.lock, msg.rid
        if lock is not None and lock.rid == rid:
            if lock.share is None:
                lock.tombs = msg.tombs
                self.hold(lock, list(msg.cells))
                # where to look if the outcome is late: where the leader led the round, then
                # this robot's own goal, where it waits (idle seekers and owing leaders pass)
                lock.route = [self._inside(msg.position),
                              *([] if self.driver.home is None else [self.driver.home])]
                self.timers.after(2 * self.backoff.retry_delay() * lock.hops,
                                  lambda: self._ask_outcome(rid))
                # a bare wake-up: the agent acts after every timer (_act calls maybe_search)
                self.timers.after(self.robot.settings.give_up_s, lambda: None)
            self.outbox.send(msg.src, READY, rid)
        elif rid in self.rounds.outcomes:
            self.outbox.send(msg.src, DONE, rid)
        else:
            self.outbox.send(msg.src, REFUSE, rid)  # left, or never locked: the round must abort

    def on_commit(self, msg: RoundMessage) -> None:
        """The round committed: take the share, and confirm."""
        self._learn(msg.rid, COMMIT)
        if msg.rid in self.rounds.outcomes:
            self.outbox.send(msg.src, DONE, msg.rid)

    def on_abort(self, msg: RoundMessage) -> None:
        """The round aborted: keep the cells, and confirm."""
        self._learn(msg.rid, ABORT)
        if msg.rid in self.rounds.outcomes or msg.rid in self.rounds.finished:
            self.outbox.send(msg.src, DONE, msg.rid)

    def on_outcome(self, msg: RoundMessage) -> None:
        """Someone who knows tells the verdict this prepared robot asked for."""
        lock = self.rounds.lock
        self._learn(msg.rid, msg.verdict)
        if lock is not None and lock.rid == msg.rid and self.rounds.lock is None:
            self.outbox.send(lock.leader, DONE, msg.rid)

    def on_status(self, msg: RoundMessage) -> None:
        """Anyone who knows a round's verdict (its leader, or a member that applied it) tells:
        directly (a ``status`` is a broadcast, so its sender is in reach), or back along the
        chain a passed-on one came by. In a multi-hop round a robot that does not know passes
        the question on, once, up to ``max_hops`` hops from the robot asking."""
        rid, origin = msg.rid, (msg.path[0] if msg.path else msg.src)
        if self.id in msg.path:
            return  # a question it asked or passed on already, back from a robot it reached
        if rid in self.rounds.outcomes:
            verdict = self.rounds.outcomes[rid]
            if msg.path:
                self.outbox.route(rid, [self.id, *msg.path[::-1]])
                self.outbox.send(origin, OUTCOME, rid, verdict=verdict)
            else:
                self.outbox.send(origin, OUTCOME, rid, direct=True, verdict=verdict)
            return
        self.robot.relay.pass_on_status(self.outbox, self.id, msg, origin)
