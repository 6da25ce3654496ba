"""An MDCPP robot: Algorithm 1 offline, Algorithm 2 as a message protocol, Algorithm 3 online.

The robot knows only its own state and what reaches it over the radio. ``docs/protocol.md`` is
the protocol's specification. :class:`MdcppAgent` composes the parts: the offline plan
(:mod:`~agents.mdcpp.planning.offline`), its :class:`~agents.mdcpp.driving.Driver`, the sides of
a round (:mod:`~agents.mdcpp.protocol.discovery`, :mod:`~agents.mdcpp.protocol.leader`,
:mod:`~agents.mdcpp.protocol.member`), the checks a message passes first
(:mod:`~agents.mdcpp.protocol.messages`) and the policies its options choose
(:mod:`agents.mdcpp.policies`). This module holds the robot's loop; every event it meets goes
through the robot's one transition table (:mod:`~agents.mdcpp.protocol.states`).
"""

from __future__ import annotations

import math

from agents.mdcpp.driving import MOVE, Driver
from agents.mdcpp.params import MdcppParams
from agents.mdcpp.parts import Parts
from agents.mdcpp.planning.offline import first_partition, offline_plan
from agents.mdcpp.policies.balance import CountShares, PredictedShares
from agents.mdcpp.policies.control import EventControl, PeriodicControl
from agents.mdcpp.policies.failures import Beacons, NoBeacons, Reclaim
from agents.mdcpp.policies.formation import Pairwise, Pooled
from agents.mdcpp.policies.idle import Meet, Seek, Wait
from agents.mdcpp.policies.paces import Measured
from agents.mdcpp.policies.relaying import MultiHop, Neighbours, OneHop
from agents.mdcpp.policies.trigger import PredictedGap, Starve
from agents.mdcpp.protocol.backoff import Backoff
from agents.mdcpp.protocol.latency import LatencyEstimate
from agents.mdcpp.protocol.leader import Leader
from agents.mdcpp.protocol.member import Member
from agents.mdcpp.protocol.messages import (
    FLOODED,
    Malformed,
    Outbox,
    RoundMessage,
    read,
)
from agents.mdcpp.protocol.rounds import Rounds
from agents.mdcpp.protocol.states import OUTCOME_LATE, WANTS_ROUND, Machine
from agents.mdcpp.protocol.timers import Timers
from agents.mdcpp.settings import Settings
from mdcpp_sim.api.robot import AgentProcess, Message, RobotContext

_WHY_MAX = 200  # characters of a malformed message's reason kept in the trace


class MdcppAgent:
    """One MDCPP robot."""

    def __init__(self, ctx: RobotContext) -> None:
        self.ctx = ctx
        self.id = ctx.body.id
        self.team = frozenset(s.id for s in ctx.task.team)
        settings = Settings.from_params(ctx.task.params)
        timers = Timers(ctx.clock)
        latency = LatencyEstimate()
        driver = Driver(ctx, settings)
        rounds = Rounds(in_reach=len(ctx.task.team))
        backoff = Backoff(ctx.clock, ctx.rng, latency, timers, settings.backoff_max_s,
                          while_waiting=self._while_waiting)
        self.parts = Parts(ctx, settings, driver, rounds, timers, latency, backoff,
                           Outbox(ctx.radio))
        self.member = Member(self.parts)
        choose_policies(self.parts, ctx.task.params, self.member)
        self.leader = Leader(self.parts, self.member, self.parts.formation.deal)
        self.trigger = self.parts.formation.starter(self.parts, self.leader, self.member)
        # every event (each message kind, each round timer, its own decisions) is dispatched
        # through the state table, to one of these sides (agents.mdcpp.protocol.states)
        self.machine = self.parts.machine = Machine(rounds, {
            "trigger": self.trigger, "leader": self.leader, "member": self.member,
            "agent": self, "trigger_policy": self.parts.trigger})

    def run(self) -> AgentProcess:
        """Plan offline, then act on every leg end, message and timer, at the control rate."""
        ctx, r = self.ctx, self.parts
        clock, radio, grid, driver = ctx.clock, ctx.radio, ctx.task.grid, r.driver
        goals, shares = offline_plan(ctx.task, r.settings.rho_scale)
        goal = goals.get(self.id)  # None: a robot that joined later, with no offline share
        mine = grid.centroid(goal) if goal is not None else ctx.body.position()
        driver.goals = {i: grid.centroid(g) for i, g in goals.items()}
        driver.home = mine
        driver.idle_policy.expect(goals, shares)
        driver.seek_goals = sorted((grid.centroid(g) for i, g in goals.items() if i != self.id),
                                   key=lambda q: (math.dist(q, mine), q))
        driver.claim(set(shares.get(self.id, ())) | ({goal} if goal is not None else set()))
        if self.id == min(goals):
            ctx.telemetry.trace("partition", **first_partition(ctx.task, goals, shares))
        if goal is not None:
            driver.start_leg(goal)
        driver.replan()
        r.failures.start()
        r.trigger.start()  # trigger: predicted: its first eta
        recv = radio.receive()
        wake, wake_at = None, math.inf
        while True:
            self._act()
            if r.timers.next_due() < wake_at:
                wake_at = r.timers.next_due()
                wake = clock.timeout(max(0.0, wake_at - clock.now))
            events = [recv] + [e for e in (driver.leg, wake) if e is not None]
            yield clock.any_of(events)
            delay = r.control.wait(clock.now)
            if delay > 0:  # periodic control: what happened waits for the next tick
                yield clock.timeout(delay)
            if driver.leg is not None and driver.leg.processed:
                if driver.end_leg() == MOVE:
                    r.backoff.retry_now()  # somewhere new: ask again at once
            while recv.processed:
                self._on_message(recv.value)
                recv = radio.receive()
            if wake is not None and wake.processed:
                wake, wake_at = None, math.inf
            r.timers.run_due()

    def _act(self) -> None:
        """Start the next leg if idle (a locked robot only covers its reserved cells; with
        ``failures: reclaim`` a changed owned set is beaconed first, a tombstone of its own is
        handed back, and a suspended robot starts none), else look for a late outcome if
        prepared, and start a round if short of cells (or holding presumptions)."""
        r = self.parts
        lock, failures = r.rounds.lock, r.failures
        allowed = None if lock is None else lock.reserved
        failures.changed()  # with beacons: a covered cell, a round's cells: beacon at once
        if not failures.before_leg():  # hand-back first; suspended: no leg
            allowed = frozenset()
        hold = r.driver.idle_policy.hold_s(r.rounds, self.id, self.ctx.clock.now,
                                           r.backoff.retry_delay)
        if hold > 0:  # a round to settle before it leaves (idle: rendezvous)
            if r.timers.next_due() > self.ctx.clock.now + hold:
                r.timers.after(hold, lambda: None)  # wake up to go on
        else:
            r.driver.next_leg(allowed)
        self.machine.handle(OUTCOME_LATE)
        self.machine.handle(WANTS_ROUND)

    def _while_waiting(self) -> None:
        """Backing off: a leader owing a verdict goes looking for its members; else, with
        ``failures: reclaim``, a robot with nothing to cover goes and listens for a silent
        teammate; else ``idle: seek`` moves a hop."""
        if self.leader.seek_owed():
            return
        if not self.parts.failures.listen_for_silent():  # failures: reclaim
            self.parts.driver.seek(self.parts.rounds.in_reach)

    def _on_message(self, msg: Message) -> None:
        """Check ``msg`` and hand it to its kind's handler. A message that is not of this
        protocol changes nothing: it is reported as a ``malformed`` trace event and dropped."""
        try:
            checked = read(msg, self.ctx.task.grid, self.team, self.id)
        except Malformed as e:
            self.ctx.telemetry.trace("malformed", src=msg.src, kind=str(msg.kind),
                                     why=str(e)[:_WHY_MAX])
            return
        self.parts.latency.observe(self.ctx.clock.now - msg.sent_at)
        self.parts.relay.heard(msg.src, msg.dst is None)  # who put it on the air (a relay's)
        if checked.forward is not None:
            # a multi-hop round's message for another robot: pass it on, whatever this robot's
            # own state (a relay never blocks and changes nothing of its own)
            self.parts.outbox.forward(checked.forward, checked.kind, msg.body)
            return
        if checked.path and checked.kind not in FLOODED:
            # relayed to this robot: its answers go back the way it came
            self.parts.outbox.route(checked.round_id, checked.path[::-1])
        self.leader.heard_from(checked)
        self.parts.failures.heard(checked)
        self.machine.handle(checked.kind, checked)
        self.parts.failures.changed()

    def on_alive(self, msg: RoundMessage) -> None:
        """A teammate's beacon (ignored when beacons are off)."""
        r = self.parts
        r.failures.on_alive(msg)
        if r.driver.idle_policy.on_beacon(r.driver, msg):  # idle: rendezvous, work in reach
            r.backoff.retry_now()

    def on_ping(self, msg: RoundMessage) -> None:
        """A teammate asks whether this robot is there (ignored when beacons are off)."""
        self.parts.failures.on_ping(msg)


def choose_policies(parts: Parts, p: MdcppParams, member: Member) -> None:
    """The policies ``p`` chooses for the robot of ``parts`` (``agents.mdcpp.policies``),
    once: how rounds form, whether robots relay, how cells are shared, when rounds start, what
    an idle robot does, whether it learns its paces, and what it does about silent teammates."""
    d, s = parts.driver, parts.settings
    parts.control = (PeriodicControl(p.control_hz) if p.control == "periodic"
                     else EventControl())
    parts.formation = Pairwise() if p.protocol == "pairwise" else Pooled()
    if not s.multihop:
        parts.relay = OneHop()
    elif s.neighbour_memory_s is None:  # relaying: flood
        parts.relay = MultiHop(s.max_hops)
    else:
        parts.relay = MultiHop(s.max_hops, Neighbours(parts.ctx.clock, s.neighbour_memory_s,
                                                      s.dense_neighbours))
    parts.balance = (PredictedShares(parts, member.estimate) if p.balance == "predicted"
                     else CountShares())
    parts.trigger = PredictedGap(parts, member.estimate) if p.trigger == "predicted" else Starve()
    d.idle_policy = {"wait": Wait, "seek": Seek}[p.idle]() if p.idle != "rendezvous" else Meet(
        d, p.reserve, p.heartbeat_s)
    if s.predicts:
        d.paces = Measured(parts.ctx.body.spec, d.grid)
    if p.failures == "reclaim":
        parts.failures = Reclaim(parts)
    elif p.idle == "rendezvous":  # beacons carry what idle robots know of their teammates
        parts.failures = Beacons(parts)
    else:
        parts.failures = NoBeacons()
    if isinstance(parts.failures, Beacons):
        parts.failures.beacon.extra = d.idle_policy.gossip  # rendezvous's gossip, or nothing
