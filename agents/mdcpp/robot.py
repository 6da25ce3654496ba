"""The parts of one MDCPP robot that every side of the protocol works with."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from agents.mdcpp.driving import Driver
from agents.mdcpp.protocol.backoff import Backoff
from agents.mdcpp.protocol.latency import LatencyEstimate
from agents.mdcpp.protocol.messages import Outbox
from agents.mdcpp.protocol.rounds import Rounds
from agents.mdcpp.protocol.timers import Timers
from agents.mdcpp.settings import Settings
from mdcpp_sim.api.robot import RobotContext

if TYPE_CHECKING:
    from agents.mdcpp.policies.failures import Failures


@dataclass
class Robot:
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
    failures: Failures | None = None  # beacons, presumptions, hand-backs (failures: reclaim)

    @property
    def id(self) -> int:
        return self.ctx.body.id
