"""Starting a round (``docs/protocol.md``, "Online rounds").

A robot left with fewer than ``n0`` cells beyond its current leg, in no round and past its
back-off, broadcasts ``discover``; free robots that hear it answer ``here``. After one timeout
the neighbourhood is the trigger and those who answered. Alone, the trigger backs off. Otherwise
the smallest id leads: the trigger itself, or the robot it hands the round to with ``call``.
"""

from __future__ import annotations

from agents.mdcpp.leader import Leader
from agents.mdcpp.messages import CALL, DISCOVER, HERE, RoundId, RoundMessage
from agents.mdcpp.robot import Robot
from agents.mdcpp.rounds import Discovery


class Trigger:
    """Starting rounds, answering other robots' ``discover`` and taking their ``call``."""

    def __init__(self, robot: Robot, leader: Leader) -> None:
        self.robot, self.leader = robot, leader
        self.id = robot.id
        self.rounds, self.outbox, self.timers = robot.rounds, robot.outbox, robot.timers

    def maybe_start(self) -> None:
        """Start a round if this robot is short of cells, free and past its back-off."""
        r = self.robot
        if (r.driver.spare() >= r.settings.n0 or not self.rounds.free()
                or not r.backoff.expired()):
            return
        self.rounds.counter += 1
        rid = (self.id, self.rounds.counter)
        self.rounds.discovery = Discovery(rid)
        self.outbox.broadcast(DISCOVER, rid)
        self.timers.after(r.latency.timeout(), lambda: self._end_discovery(rid))

    def _end_discovery(self, rid: RoundId) -> None:
        d = self.rounds.discovery
        if d is None or d.rid != rid or d.called is not None:
            return
        members = sorted(d.responders | {self.id})
        if len(members) == 1:
            self._failed(rid)
            return
        leader = members[0]
        if leader == self.id:
            self.rounds.discovery = None
            self.leader.lead(rid, members)
        else:
            d.called = leader
            self.outbox.send(leader, CALL, rid, members=members)
            self.timers.after(3 * self.robot.latency.timeout(), lambda: self._call_expired(rid))

    def _call_expired(self, rid: RoundId) -> None:
        """The called leader never locked this robot: give up the round."""
        if self.rounds.discovery is not None and self.rounds.discovery.rid == rid:
            self._failed(rid)

    def _failed(self, rid: RoundId) -> None:
        """A round that never got going: back off and try again later."""
        d = self.rounds.discovery
        if d is not None and d.rid == rid:
            self.rounds.in_reach = 1 + len(d.responders)
            self.rounds.discovery = None
        self.robot.backoff.back_off()

    # --- messages ------------------------------------------------------------------------

    def on_discover(self, msg: RoundMessage) -> None:
        """A robot short of cells asks who is free: answer if free and the round is new."""
        if self.rounds.free() and msg.rid not in self.rounds.finished:
            self.outbox.send(msg.src, HERE, msg.rid)

    def on_here(self, msg: RoundMessage) -> None:
        """A free robot answered this robot's ``discover``."""
        d = self.rounds.discovery
        if d is not None and d.rid == msg.rid:
            d.responders.add(msg.src)

    def on_call(self, msg: RoundMessage) -> None:
        """The trigger hands this robot (the smallest id) its round to lead."""
        if self.rounds.free() and msg.rid not in self.rounds.finished:
            self.leader.lead(msg.rid, sorted(msg.members))
