"""The leader's side of a round: collect, deal, prepare, then commit or abort
(``docs/protocol.md``, "States of one robot" and "The decision").

The smallest id of a neighbourhood leads. It locks itself and sends ``lock`` to the others,
pools the swappable cells of those that answer ``locked``, deals them at random in capacity
shares and runs the pairwise heap swaps to a fixpoint. Then a two-phase commit: ``prepare``
offers each member its share; once all are ``ready`` it commits (else aborts), and repeats the
verdict until every member says ``done``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from agents.mdcpp.planning.ccvt_swap import random_deal, swap_until_stable_counted
from agents.mdcpp.planning.estimates import Estimate
from agents.mdcpp.protocol.member import Member
from agents.mdcpp.protocol.messages import (
    ABORT,
    CALL,
    COMMIT,
    DISCOVER,
    HERE,
    LOCK,
    LOCKED,
    PREPARE,
    RoundId,
    RoundMessage,
    wire,
)
from agents.mdcpp.protocol.rounds import Decision, Leading, tree_path
from agents.mdcpp.protocol.states import COLLECT_ENDS, LOCKS_RESENT, PREPARE_AGAIN, VERDICT_AGAIN
from mdcpp_sim.api.grid import Cell, Grid, Point

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts

Deal = Callable[..., tuple[list[list[Cell]], int]]
"""How a leader turns its members' swappable cells (in id order), heap keys and capacities
(``grid, pools, keys, alphas, rng``, and with ``balance: predicted`` the keyword ``shares``)
into their shares; also returns the pairwise swap evaluations it computed."""


def pooled_deal(grid: Grid, pools: Sequence[frozenset[Cell]], keys: Sequence[Point],
                alphas: Sequence[float], rng: np.random.Generator,
                shares: Sequence[int] | None = None) -> tuple[list[list[Cell]], int]:
    """``protocol: pooled``: pool every member's cells, deal them at random in capacity shares
    (``shares``, else by ``alphas``) and swap every pair to a fixpoint (Algorithm 1's, over the
    round's members)."""
    dealt = random_deal(set().union(*pools), alphas, rng, shares)
    return swap_until_stable_counted(grid, dealt, keys)


_OUT_OF_ROUND = (DISCOVER, HERE, CALL, LOCK, LOCKED)
"""Kinds a robot sends only when free (``discover``, ``here``, ``call``, ``lock``) or for the
round it is locked in (``locked``): from a robot the leader owes a verdict, about another round,
each says that robot has left the owed round (a robot is in at most one round at a time)."""


class Leader:
    """Leading rounds, from the first ``lock`` to the last member's ``done``."""

    def __init__(self, parts: Parts, member: Member, deal: Deal = pooled_deal) -> None:
        self.parts, self.member, self.deal = parts, member, deal
        self.id = parts.id
        self.rounds, self.outbox, self.timers = parts.rounds, parts.outbox, parts.timers
        self.estimates: dict[int, Estimate | None] = {}  # balance: predicted: the members'

    def lead(self, round_id: RoundId, members: list[int], tree: dict[int, int]) -> None:
        """Lead round ``round_id`` over ``members`` (this robot among them). In a multi-hop round
        ``tree`` (member -> parent, from the discovery) gives the route to every member;
        waits for answers scale with the longest route."""
        lead = self.rounds.leading = Leading(round_id, members)
        self.estimates = {}
        self.parts.formation.joined(self.rounds, members)
        for m in members:
            if m != self.id:
                path = self.parts.relay.shortcut(tree_path(tree, self.id, m)) if tree else [
                    self.id, m]
                self.outbox.route(round_id, path)
                lead.hops[m] = len(path) - 1
        self.member.take_lock(round_id, self.id, 0)
        for m in members:
            if m != self.id:
                self.outbox.send(m, LOCK, round_id, members=members)
        t = self.parts.latency.timeout() * max(lead.hops.values(), default=1)
        self.parts.after(t, LOCKS_RESENT, round_id)
        self.parts.after(2 * t, COLLECT_ENDS, round_id)

    def resend_locks(self, round_id: RoundId) -> None:
        lead = self.rounds.leading
        if lead is None or lead.round_id != round_id:
            return
        for m in lead.members:
            if m != self.id and m not in lead.replies and m not in lead.refused:
                self.outbox.send(m, LOCK, round_id, members=lead.members)

    def decide(self, round_id: RoundId) -> None:
        """Pool the locked cells, deal and swap them, and offer each member its share."""
        lead = self.rounds.leading
        if lead is None or lead.round_id != round_id:
            return
        self.rounds.leading = None
        mine = self.rounds.lock
        assert mine is not None and mine.round_id == round_id
        ctx = self.parts.ctx
        offers = {self.id: (mine.position, ctx.body.spec.alpha, mine.swappable), **lead.replies}
        ids = sorted(offers)
        reclaimed = self.parts.failures.reclaims_of_round(ids, offers, lead.claims)
        if reclaimed:  # the dead robots' cells join the pool with the leader's own
            pos, alpha, own = offers[self.id]
            offers[self.id] = (pos, alpha, own.union(*(c for _, _, c in reclaimed.values())))
        if len(ids) == 1:
            if not reclaimed:
                self.member.finish(round_id, "alone", None)
                return
            # a presumer alone: it takes the dead robots' cells itself
            self.rounds.decisions[round_id] = Decision({self.id: sorted(offers[self.id][2])},
                                                  {self.id: mine.position},
                                                  hops={self.id: 0}, reclaimed=reclaimed)
            mine.tombs = tuple((r, v, s, tuple(c)) for r, (v, s, c) in sorted(reclaimed.items()))
            self.member.hold(mine, sorted(offers[self.id][2]))
            self._conclude(round_id, COMMIT)
            return
        extra = self.parts.balance.capacities(ids, offers, self.estimates)
        dealt, pairs = self.deal(ctx.task.grid, [offers[i][2] for i in ids],
                                 [offers[i][0] for i in ids], [offers[i][1] for i in ids], ctx.rng,
                                 **extra)
        ctx.telemetry.trace("swaps", rid=list(round_id), pairs=pairs)
        shares = dict(zip(ids, dealt, strict=True))
        self.rounds.decisions[round_id] = Decision(
            shares, {i: offers[i][0] for i in ids}, hops={i: lead.hops.get(i, 0) for i in ids},
            reach=max((lead.hops[i] for i in ids if i != self.id), default=1),
            reclaimed=reclaimed)
        mine.tombs = tuple((r, v, s, tuple(c)) for r, (v, s, c) in sorted(reclaimed.items()))
        self.member.hold(mine, shares[self.id])
        self.prepare(round_id)

    def prepare(self, round_id: RoundId) -> None:
        """Offer each member not yet ready its share, every retry delay, at most
        ``prepare_tries`` times after the first; then abort."""
        dec = self.rounds.decisions.get(round_id)
        if dec is None or dec.verdict is not None:  # none: not a round it led
            return
        if dec.tries > self.parts.settings.prepare_tries:
            self._conclude(round_id, ABORT)
            return
        here = list(dec.positions[self.id])  # where a member may look for the leader later
        for m in dec.members():
            if m != self.id and m not in dec.ready:
                tombs = {"tombs": dec.tombs} if dec.reclaimed else {}
                self.outbox.send(m, PREPARE, round_id, cells=wire(dec.shares[m]), position=here,
                                 **tombs)
        dec.tries += 1
        self.parts.after(self.parts.backoff.retry_delay() * dec.reach, PREPARE_AGAIN, round_id)

    def _conclude(self, round_id: RoundId, verdict: str) -> None:
        """The round's outcome, final once taken: every member learns it, until it says done."""
        dec = self.rounds.decisions[round_id]
        dec.verdict = verdict
        dec.tries = 0
        self.rounds.outcomes[round_id] = verdict
        ids = dec.members()
        if verdict == COMMIT:
            hops = self.parts.relay.partition_fields(dec, ids)  # multi-hop rounds
            self.parts.ctx.telemetry.trace(
                "partition", rid=list(round_id), leader=self.id, members=ids,
                positions={str(i): list(dec.positions[i]) for i in ids},
                cells={str(i): wire(dec.shares[i]) for i in ids}, **hops)
            for r, (v, start, cells) in sorted(dec.reclaimed.items()):
                self.parts.ctx.telemetry.trace("reclaimed", rid=list(round_id), dead=r, version=v,
                                               start=start, cells=wire(cells))
        self.member.finish(round_id, verdict, dec.shares[self.id] if verdict == COMMIT else None)
        self.announce(round_id)

    def announce(self, round_id: RoundId) -> None:
        """Repeat the verdict to the members that have not confirmed it, every retry delay,
        for ``give_up_s``; then the verdict is owed (:meth:`seek_owed`)."""
        dec = self.rounds.decisions.get(round_id)
        if dec is None:  # not a round it led
            return
        pending = dec.pending(self.id)
        retry = self.parts.backoff.retry_delay() * dec.reach
        if not pending:
            return
        if dec.tries * retry > self.parts.settings.give_up_s:
            # members still unsure ask anyone who knows (status/outcome); this leader, which
            # certainly knows, goes looking for them when it has nothing to cover (seek_owed):
            # where it led the round, then where each waits, its own goal (nearest first)
            dec.owed = True
            home = dec.positions[self.id]
            goals = self.parts.driver.goals
            dec.route = [home, *sorted((goals[m] for m in pending if m in goals),
                                       key=lambda q: (math.dist(q, home), q))]
            self.parts.ctx.telemetry.trace("owe", rid=list(round_id), members=pending,
                                           route=[list(p) for p in dec.route])
            return
        assert dec.verdict is not None
        for m in pending:
            self.outbox.send(m, dec.verdict, round_id)
        dec.tries += 1
        self.parts.after(retry, VERDICT_AGAIN, round_id)

    def seek_owed(self) -> bool:
        """A leader owing a verdict (``owe``), with nothing to cover, goes looking for its
        members, a hop at a time: back to where it led that round, then to each silent
        member's goal, where a member that waits for the outcome stands; it waits there up to
        ``give_up_s`` (the member may still be on its way), then tours all the other robots'
        goals. Returns whether it owes a verdict (``docs/protocol.md``, "A late outcome")."""
        owed = [dec for dec in self.rounds.decisions.values() if dec.owed and dec.pending(self.id)]
        if not owed:
            return False
        d, dec, now = self.parts.driver, owed[0], self.parts.ctx.clock.now
        if not d.idle():
            return True
        while dec.route and d.arrived(dec.route[0]):
            dec.route.pop(0)
            if not dec.route:
                dec.arrived_at = now
        if dec.route:
            d.hop_towards(dec.route[0])
        elif dec.arrived_at is not None and now >= dec.arrived_at + self.parts.settings.give_up_s:
            d.tour()
        return True

    def heard_from(self, msg: RoundMessage) -> None:
        """A message that a robot sends only when in no round, or in another round than one
        whose verdict this leader owes it: it has left that round, so it is owed nothing."""
        if msg.kind not in _OUT_OF_ROUND:
            return
        for round_id, dec in self.rounds.decisions.items():
            if dec.owed and round_id != msg.round_id and msg.src in dec.shares:
                dec.confirmed.add(msg.src)

    # --- messages ------------------------------------------------------------------------

    def on_locked(self, msg: RoundMessage) -> None:
        """A member froze its cells for this round (or locked too late: abort it)."""
        lead, round_id = self.rounds.leading, msg.round_id
        if lead is not None and lead.round_id == round_id:
            lead.replies[msg.src] = (msg.position, msg.alpha, frozenset(msg.cells))
            self.estimates[msg.src] = msg.estimate
            if msg.claims or msg.views:
                lead.claims[msg.src] = (msg.claims, msg.views)
            if lead.collected(self.id):
                self.decide(round_id)
        elif (round_id in self.rounds.decisions
              and msg.src not in self.rounds.decisions[round_id].shares):
            self.outbox.send(msg.src, ABORT, round_id)  # locked too late: not in this round

    def on_busy(self, msg: RoundMessage) -> None:
        """A member is in another round: decide without it."""
        lead = self.rounds.leading
        if lead is not None and lead.round_id == msg.round_id:
            lead.refused.add(msg.src)
            if lead.collected(self.id):
                self.decide(msg.round_id)

    def on_ready(self, msg: RoundMessage) -> None:
        """A member holds its share: once all do, commit."""
        dec = self.rounds.decisions.get(msg.round_id)
        if dec is None or dec.verdict is not None:
            return
        dec.ready.add(msg.src)
        if all(m in dec.ready for m in dec.members() if m != self.id):
            self._conclude(msg.round_id, COMMIT)

    def on_refuse(self, msg: RoundMessage) -> None:
        """A member left the round: abort."""
        dec = self.rounds.decisions.get(msg.round_id)
        if dec is not None and dec.verdict is None:
            self._conclude(msg.round_id, ABORT)

    def on_done(self, msg: RoundMessage) -> None:
        """A member applied the verdict: stop repeating it to that member."""
        dec = self.rounds.decisions.get(msg.round_id)
        if dec is not None:
            dec.confirmed.add(msg.src)
