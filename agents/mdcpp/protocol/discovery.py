"""Starting a round (``docs/protocol.md``, "Online rounds" and "Multi-hop rounds").

A robot left with fewer than ``n0`` cells beyond its current leg, in no round and past its
back-off, broadcasts ``discover``; free robots that hear it answer ``here``. After one timeout
the neighbourhood is the trigger and those who answered. Alone, the trigger backs off. Otherwise
the smallest id leads: the trigger itself, or the robot it hands the round to with ``call``.
When neither the trigger nor any robot that answered has anything to deal (``empty``), there is
no round: all of them back off as after one ("Nothing to deal").

With ``algorithm.max_hops`` > 1 the ``discover`` floods the free robots of the trigger's
component: each passes it on once (``relay:discover``, up to ``max_hops`` hops from the
trigger), remembering the neighbour it first heard it from as its parent, and its ``here``
travels back along that chain. The trigger keeps listening, a timeout at a time, while new
robots answer; the round's members are every robot reached, and its discovery tree (each
member's parent) gives the routes of the round's messages.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agents.mdcpp.protocol.leader import Leader
from agents.mdcpp.protocol.messages import CALL, DISCOVER, RoundId, RoundMessage
from agents.mdcpp.protocol.rounds import Discovery, tree_path
from agents.mdcpp.protocol.states import CALL_EXPIRES, DISCOVERY_ENDS

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts


class Trigger:
    """Starting rounds, answering other robots' ``discover`` and taking their ``call``."""

    def __init__(self, parts: Parts, leader: Leader) -> None:
        self.parts, self.leader = parts, leader
        self.id = parts.id
        self.rounds, self.outbox, self.timers = parts.rounds, parts.outbox, parts.timers

    def wants_round(self) -> bool:
        """Is this robot short of cells (fewer than ``n0`` beyond its current leg), has its
        trigger policy asked for a round (``trigger: predicted``: a gap), or does it hold
        presumptions to reclaim (``docs/protocol.md``, "Failures")?"""
        r = self.parts
        return r.driver.spare() < r.settings.n0 or r.trigger.due or r.failures.wants_reclaim()

    def maybe_start(self) -> None:
        """Start a round if this robot wants one, is free and is past its back-off."""
        r = self.parts
        if not self.wants_round() or not self.rounds.free() or not r.backoff.expired():
            return
        r.trigger.round_started()
        self.rounds.counter += 1
        round_id = (self.id, self.rounds.counter)
        self.rounds.discovery = Discovery(round_id)
        self.outbox.broadcast(DISCOVER, round_id, **self._empty(),
                              **self.parts.relay.discover_fields(self.id))
        self.parts.after(r.latency.timeout(), DISCOVERY_ENDS, round_id)

    def end_discovery(self, round_id: RoundId) -> None:
        d = self.rounds.discovery
        if d is None or d.round_id != round_id or d.called is not None:
            return
        if self.parts.relay.keep_listening(d):  # robots still answering (multi-hop rounds)
            self.parts.after(self.parts.latency.timeout(), DISCOVERY_ENDS, round_id)
            return
        tree = self.parts.relay.tree(d)
        members = sorted(d.responders | set(tree) | {self.id})
        f = self.parts.failures
        if len(members) == 1 and (not f.wants_reclaim() or not f.alone()):
            self._failed(round_id)  # alone; a presumer that hears nobody else reclaims by itself
            return
        if set(members) - {self.id} <= d.empty and self.leader.member.nothing_to_deal():
            # no round could move a cell: back off as if alone; so do the empty robots that
            # answered (on_discover), as they would have after the round
            self.parts.ctx.telemetry.trace("nothing_to_deal", rid=list(round_id), members=members)
            self._failed(round_id)
            return
        self.hand_over(round_id, members, tree)

    def hand_over(self, round_id: RoundId, members: list[int], tree: dict[int, int]) -> None:
        """Round ``round_id`` over ``members`` (this robot, the trigger, among them): lead it if
        this robot has the smallest id, else ``call`` the robot that has."""
        d = self.rounds.discovery
        assert d is not None and d.round_id == round_id
        leader = members[0]
        if leader == self.id:
            self.rounds.discovery = None
            self.leader.lead(round_id, members, tree)
        else:
            d.called = leader
            if tree:
                self.outbox.route(round_id, self.parts.relay.shortcut(
                    tree_path(tree, self.id, leader)))
            extra = {"tree": sorted([m, p] for m, p in tree.items())} if tree else {}
            self.outbox.send(leader, CALL, round_id, members=members, **extra)
            wait = 3 * self.parts.latency.timeout() * self.outbox.hops(round_id, leader)
            self.parts.after(wait, CALL_EXPIRES, round_id)

    def call_expired(self, round_id: RoundId) -> None:
        """The called leader never locked this robot: give up the round."""
        if self.rounds.discovery is not None and self.rounds.discovery.round_id == round_id:
            self._failed(round_id)

    def _empty(self) -> dict:
        """``discover`` and ``here``'s optional ``empty``: this robot has nothing to deal."""
        return {"empty": True} if self.leader.member.nothing_to_deal() else {}

    def _failed(self, round_id: RoundId) -> None:
        """A round that never got going: back off and try again later."""
        d = self.rounds.discovery
        if d is not None and d.round_id == round_id:
            self.rounds.in_reach = 1 + len(d.responders)
            self.rounds.discovery = None
        self.parts.backoff.back_off()

    # --- messages ------------------------------------------------------------------------

    def on_discover(self, msg: RoundMessage) -> None:
        """A robot short of cells asks who is free: answer if free and the round is new. In a
        multi-hop round, answer only the first copy (its sender is this robot's parent),
        along the chain it came by, and pass it on if it may go further."""
        relay = self.parts.relay
        if (not self.rounds.free() or msg.round_id in self.rounds.finished
                or not relay.fresh_discover(self.id, msg)):
            return
        empty = self._empty()
        if msg.empty and empty:  # it and the trigger have nothing to deal: see end_discovery
            self.parts.backoff.back_off()
        relay.answer_discover(self.outbox, self.id, msg, empty)

    def on_here(self, msg: RoundMessage) -> None:
        """A free robot answered this robot's ``discover`` (over ``msg.path`` if relayed)."""
        d = self.rounds.discovery
        if d is not None and d.round_id == msg.round_id:
            d.responders.add(msg.src)
            if msg.empty:
                d.empty.add(msg.src)
            if msg.path:
                d.paths[msg.src] = msg.path[::-1]

    def on_call(self, msg: RoundMessage) -> None:
        """The trigger hands this robot (the smallest id) its round to lead."""
        if self.rounds.free() and msg.round_id not in self.rounds.finished:
            self.leader.lead(msg.round_id, sorted(msg.members), dict(msg.tree))
