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
from agents.mdcpp.protocol.states import ASK_AGAIN, LOCK_EXPIRES
from mdcpp_sim.api.grid import Cell, Point

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts

PATIENCE = 8
"""How many timeouts a locked member waits for its offer before it leaves the round."""


def _nothing(round_id: RoundId, lock: Lock, share: list[Cell] | None) -> None:
    """What a pooled round's member does once it left a round: nothing more."""


class Member:
    """Taking part in a round: lock, hold the offer, apply the verdict, leave."""

    def __init__(self, parts: Parts) -> None:
        self.parts = parts
        self.id = parts.id
        self.rounds, self.driver, self.outbox = parts.rounds, parts.driver, parts.outbox
        self.timers, self.latency, self.backoff = parts.timers, parts.latency, parts.backoff
        # called once this robot has left a round (its id, lock, the share it took or None):
        # pairwise exchanges keep track of whom the robot is stable with
        self.after_finish: Callable[[RoundId, Lock, list[Cell] | None], None] = _nothing

    def take_lock(self, round_id: RoundId, leader: int, hops: int) -> None:
        """Freeze the swappable cells for round ``round_id``, led by ``leader`` (maybe this robot,
        0 hops away)."""
        d = self.driver
        reserved = self._reserved()
        self.rounds.lock = Lock(round_id, leader, frozenset(reserved),
                                frozenset(d.owned - reserved), self.parts.ctx.body.position(),
                                hops=max(1, hops))
        self.parts.ctx.telemetry.trace("lock", rid=list(round_id), leader=leader,
                                       **self.parts.relay.lock_fields(hops))
        if leader != self.id:
            patience = PATIENCE * self.latency.timeout() * hops
            self.parts.after(patience, LOCK_EXPIRES, round_id)

    def _reserved(self) -> set[Cell]:
        """The cells a lock keeps out of the round: the current leg's and ``reserve`` more."""
        d = self.driver
        reserved = set()
        if d.leg_cell is not None:
            reserved.add(d.leg_cell)
        reserved.update(islice(d.plan, self.parts.settings.reserve))
        return reserved & (d.owned | {d.leg_cell})

    def nothing_to_deal(self) -> bool:
        """Would this robot, locked now, pool nothing: no swappable cell and no presumption to
        reclaim (``docs/protocol.md``, "Nothing to deal")?"""
        return self.driver.owned <= self._reserved() and not self.parts.failures.wants_reclaim()

    def estimate(self) -> dict:
        """This robot's predictions as ``locked`` and ``eta`` carry them: when it will have
        covered the cells a round leaves it (its current leg's and ``reserve`` path cells) and
        all its cells, at its estimated paces."""
        d, lock = self.driver, self.rounds.lock
        kept = self.parts.settings.reserve
        if lock is not None:  # locked: the path's first cells that the lock reserved
            kept = next((k for k, c in enumerate(d.plan) if c not in lock.reserved), len(d.plan))
        return d.paces.wire(d.finish_s(kept), d.finish_s())

    def _inside(self, p: Point) -> Point:
        """``p`` moved into E0 if it is not in it (a leader's heap key always is: this keeps a
        stray ``prepare`` from sending the body outside)."""
        g = self.parts.ctx.task.grid
        return (min(max(p[0], 0.0), g.width), min(max(p[1], 0.0), g.height))

    def hold(self, lock: Lock, share: list[Cell]) -> None:
        """Prepared: hold ``share`` (the cells this robot takes if the round commits)."""
        lock.share, lock.prepared_at = share, self.parts.ctx.clock.now
        self.parts.ctx.telemetry.trace("prepared", rid=list(lock.round_id))

    def maybe_search(self) -> None:
        """A prepared member whose outcome is late (``give_up_s`` after it was prepared, when
        its leader stops repeating verdicts) and that would stand still (nothing it may cover
        next) looks for someone who knows: a hop at a time along its route, moving without
        sensing, which covers nothing; at the route's end (its own goal) it waits. It keeps
        asking (``status``) all along (``docs/protocol.md``, "A late outcome")."""
        lock, d = self.rounds.lock, self.driver
        if (lock is None or lock.share is None or lock.leader == self.id or d.leg is not None
                or self.parts.ctx.clock.now < lock.prepared_at + self.parts.settings.give_up_s
                or not lock.route):
            return
        if not lock.searching:
            lock.searching = True
            self.parts.ctx.telemetry.trace(
                "search", rid=list(lock.round_id), leader=lock.leader,
                at=list(self.parts.ctx.body.position()), route=[list(p) for p in lock.route])
        while len(lock.route) > 1 and d.arrived(lock.route[0]):
            lock.route.pop(0)
        if not d.arrived(lock.route[0]):
            d.hop_towards(lock.route[0])

    def finish(self, round_id: RoundId, how: str, share: Iterable[Cell] | None) -> None:
        """Leave round ``round_id``: with ``share``, the round's cells replace the frozen ones."""
        lock = self.rounds.lock
        assert lock is not None and lock.round_id == round_id
        self.rounds.lock = None
        self.rounds.finished.add(round_id)
        self.parts.ctx.telemetry.trace("unlock", rid=list(round_id), how=how)
        if share is not None:
            self.driver.set_owned((self.driver.owned & lock.reserved) | set(share))
            if lock.tombs:
                self.parts.failures.learn(list(lock.tombs))
        if self.driver.spare() >= self.parts.settings.n0:
            self.backoff.reset()
        elif share is not None or round_id[0] == self.id:
            self.backoff.back_off()  # the neighbourhood has little to share: do not ask at once
        self.after_finish(round_id, lock, None if share is None else list(share))

    def lock_expired(self, round_id: RoundId) -> None:
        """Locked but never offered a share: leave. Safe, since nothing was prepared; a late
        ``prepare`` is refused and the leader aborts."""
        lock = self.rounds.lock
        if lock is not None and lock.round_id == round_id and lock.share is None:
            self.finish(round_id, "left", None)

    def ask_outcome(self, round_id: RoundId) -> None:
        """Prepared, and the outcome is late: ask everyone in reach (any member may know)."""
        lock = self.rounds.lock
        if lock is None or lock.round_id != round_id:
            return
        self.parts.relay.ask_outcome(self.outbox, lock, round_id)
        self.parts.after(self.backoff.retry_delay(), ASK_AGAIN, round_id)

    def _learn(self, round_id: RoundId, verdict: str) -> None:
        """Apply a round's outcome if this robot is a member of that round (its leader takes
        its own verdict, never one a message brings)."""
        lock = self.rounds.lock
        if lock is None or lock.round_id != round_id or lock.leader == self.id:
            return
        if verdict == COMMIT and lock.share is None:
            return  # cannot happen: the leader commits only when every member is prepared
        self.rounds.outcomes[round_id] = verdict
        self.finish(round_id, verdict, lock.share if verdict == COMMIT else None)

    # --- messages ------------------------------------------------------------------------

    def on_lock(self, msg: RoundMessage) -> None:
        """A leader asks this robot to freeze its cells: lock (if free) and say which, else busy."""
        rounds, round_id, src = self.rounds, msg.round_id, msg.src
        if round_id in rounds.finished:
            return
        if rounds.lock is None and rounds.leading is None and (
            rounds.discovery is None or rounds.discovery.round_id == round_id
        ):
            rounds.discovery = None
            self.parts.formation.joined(rounds, msg.members)
            self.take_lock(round_id, src, len(msg.path) - 1 if msg.path else 1)
        lock = rounds.lock
        if lock is not None and lock.round_id == round_id:
            # what the leader's deal needs besides the cells: presumptions and views of the
            # silent (failures: reclaim), estimates (balance: predicted)
            more = {**self.parts.failures.locked_fields(), **self.parts.balance.locked_fields()}
            self.outbox.send(src, LOCKED, round_id, position=list(lock.position),
                             alpha=self.parts.ctx.body.spec.alpha, cells=wire(lock.swappable),
                             **more)
        else:
            self.outbox.send(src, BUSY, round_id)

    def on_prepare(self, msg: RoundMessage) -> None:
        """The leader offers a share: hold it and say ready (or refuse, if not locked for it)."""
        lock, round_id = self.rounds.lock, msg.round_id
        if lock is not None and lock.round_id == round_id:
            if lock.share is None:
                lock.tombs = msg.tombs
                self.hold(lock, list(msg.cells))
                # where to look if the outcome is late: where the leader led the round, then
                # this robot's own goal, where it waits (idle seekers and owing leaders pass)
                lock.route = [self._inside(msg.position),
                              *([] if self.driver.home is None else [self.driver.home])]
                self.parts.after(2 * self.backoff.retry_delay() * lock.hops, ASK_AGAIN, round_id)
                # a bare wake-up: the agent acts after every timer (_act calls maybe_search)
                self.timers.after(self.parts.settings.give_up_s, lambda: None)
            self.outbox.send(msg.src, READY, round_id)
        elif round_id in self.rounds.outcomes:
            self.outbox.send(msg.src, DONE, round_id)
        else:
            # left, or never locked: the round must abort
            self.outbox.send(msg.src, REFUSE, round_id)

    def on_commit(self, msg: RoundMessage) -> None:
        """The round committed: take the share, and confirm."""
        self._learn(msg.round_id, COMMIT)
        if msg.round_id in self.rounds.outcomes:
            self.outbox.send(msg.src, DONE, msg.round_id)

    def on_abort(self, msg: RoundMessage) -> None:
        """The round aborted: keep the cells, and confirm."""
        self._learn(msg.round_id, ABORT)
        if msg.round_id in self.rounds.outcomes or msg.round_id in self.rounds.finished:
            self.outbox.send(msg.src, DONE, msg.round_id)

    def on_outcome(self, msg: RoundMessage) -> None:
        """Someone who knows tells the verdict this prepared robot asked for."""
        lock = self.rounds.lock
        self._learn(msg.round_id, msg.verdict)
        if lock is not None and lock.round_id == msg.round_id and self.rounds.lock is None:
            self.outbox.send(lock.leader, DONE, msg.round_id)

    def on_status(self, msg: RoundMessage) -> None:
        """Anyone who knows a round's verdict (its leader, or a member that applied it) tells:
        directly (a ``status`` is a broadcast, so its sender is in reach), or back along the
        chain a passed-on one came by. In a multi-hop round a robot that does not know passes
        the question on, once, up to ``max_hops`` hops from the robot asking."""
        round_id, origin = msg.round_id, (msg.path[0] if msg.path else msg.src)
        if self.id in msg.path:
            return  # a question it asked or passed on already, back from a robot it reached
        if round_id in self.rounds.outcomes:
            verdict = self.rounds.outcomes[round_id]
            if msg.path:
                self.outbox.route(round_id, [self.id, *msg.path[::-1]])
                self.outbox.send(origin, OUTCOME, round_id, verdict=verdict)
            else:
                self.outbox.send(origin, OUTCOME, round_id, direct=True, verdict=verdict)
            return
        self.parts.relay.pass_on_status(self.outbox, self.id, msg, origin)
