"""Where the robots' agents run: in this process, or in processes of their own.

The kernel steps a *team* (``docs/architecture.md``): it tells each agent host that is due what
happened and what time it is, and collects their reports. :class:`LocalTeam` keeps the hosts
in the kernel's process (the default); the remote team, for agents in other processes or on
other machines, lives in :mod:`mdcpp_sim.deploy.remote_team`. Both step the same
:class:`~mdcpp_sim.deploy.agent_host.AgentHost`, so both give the same result.

The kernel makes its team with a :data:`TeamFactory`, once its bus is open; :func:`local_team`
is the default, and ``mdcpp run --agents spawn|external`` gives one that builds a
:class:`~mdcpp_sim.deploy.remote_team.RemoteTeam`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Protocol

import zenoh

from mdcpp_sim.comm.bus import Bus
from mdcpp_sim.deploy.agent_host import AgentHost
from mdcpp_sim.deploy.records import Input
from mdcpp_sim.deploy.stepping import Report, Team, no_rejections
from mdcpp_sim.scenario import Scenario


class KernelView(Protocol):
    """What a team factory is given: the run being set up (the kernel's ``Simulation``)."""

    scenario: Scenario
    run_id: str
    bus: Bus


TeamFactory = Callable[[KernelView], Team]


def local_team(kernel: KernelView) -> Team:
    """The default: every agent host in the kernel's process, on the kernel's zenoh session."""
    return LocalTeam(kernel.scenario, kernel.bus.session, kernel.run_id, kernel.bus)


class LocalTeam:
    """Agent hosts in the kernel's process, sharing the kernel's bus and zenoh session."""

    def __init__(self, scenario: Scenario, session: zenoh.Session, run_id: str,
                 bus: Bus | None = None) -> None:
        # given the kernel's bus (on ``session``), each host takes the envelopes the bus decoded
        # for it as they are (Bus.hand_over) instead of decoding their bytes again
        self.hosts = {
            r.id: AgentHost(scenario, r.id, session, run_id,
                            decoded=None if bus is None else bus.hand_over(r.id))
            for r in sorted(scenario.robots.team, key=lambda r: r.id)
        }

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        return {robot_id: self.hosts[robot_id].step(t, inputs)
                for robot_id, (t, inputs) in sorted(due.items())}

    def failures(self) -> list[tuple[int, str]]:
        return []

    def rejected(self) -> dict[str, int]:
        return no_rejections()  # nothing reaches these hosts' steps from the network

    def close(self) -> None:
        for host in self.hosts.values():
            host.close()
