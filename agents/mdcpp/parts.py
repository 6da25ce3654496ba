"""The parts of one MDCPP robot that every side of the protocol works with."""

from __future__ import annotations

from dataclasses import dataclass, field

from agents.mdcpp.driving import Driver
from agents.mdcpp.policies.balance import CountShares
from agents.mdcpp.policies.control import EventControl
from agents.mdcpp.policies.failures import NoBeacons
from agents.mdcpp.policies.formation import Pooled
from agents.mdcpp.policies.relaying import OneHop
from agents.mdcpp.policies.trigger import Starve
from agents.mdcpp.protocol.backoff import Backoff
from agents.mdcpp.protocol.latency import LatencyEstimate
from agents.mdcpp.protocol.messages import Outbox, RoundId
from agents.mdcpp.protocol.rounds import Rounds
from agents.mdcpp.protocol.states import Machine
from agents.mdcpp.protocol.timers import Timers
from agents.mdcpp.settings import Settings
from mdcpp_sim.api.robot import RobotContext


@dataclass
class Parts:
    """One robot's context, knobs, state and services, shared by its protocol's sides
    (:class:`~agents.mdcpp.protocol.discovery.Trigger`,
    :class:`~agents.mdcpp.protocol.leader.Leader`, :class:`~agents.mdcpp.protocol.member.Member`);
    built by :class:`~agents.mdcpp.agent.MdcppAgent`."""

    ctx: RobotContext
    settings: Settings
    driver: Driver  # its cells, path and legs
    rounds: Rounds  # the rounds it is in and knows of
    timers: Timers
    latency: LatencyEstimate  # its timeouts
    backoff: Backoff  # when it may start its next round, how often it repeats messages
    outbox: Outbox  # sends the protocol's messages
    # the policies its options choose (agents.mdcpp.policies; MdcppAgent chooses them)
    control: EventControl = field(default_factory=EventControl)  # control
    formation: Pooled = field(default_factory=Pooled)  # protocol
    relay: OneHop = field(default_factory=OneHop)  # max_hops
    balance: CountShares = field(default_factory=CountShares)  # balance
    trigger: Starve = field(default_factory=Starve)  # trigger
    failures: NoBeacons = field(default_factory=NoBeacons)  # failures (and beacons)
    machine: Machine | None = None  # its transition table's dispatcher (MdcppAgent's)

    @property
    def id(self) -> int:
        return self.ctx.body.id

    def after(self, delay: float, event: str, round_id: RoundId) -> None:
        """Let round timer ``event`` (:data:`agents.mdcpp.protocol.states.TIMERS`) of round
        ``round_id`` happen ``delay`` seconds from now, through the state table."""
        machine = self.machine
        assert machine is not None
        self.timers.after(delay, lambda: machine.handle(event, round_id))
