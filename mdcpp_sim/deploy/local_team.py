"""Where the robots' agents run: in this process, or in processes of their own.

The kernel steps a *team* (``docs/architecture.md``): it tells each agent host that is due what
happened and what time it is, and collects their reports. :class:`LocalTeam` keeps the hosts
in the kernel's process (the default); the remote team, for agents in other processes or on
other machines, lives in :mod:`mdcpp_sim.deploy.remote_team`. Both step the same
:class:`~mdcpp_sim.deploy.agent_host.AgentHost`, so both give the same result.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import zenoh

from mdcpp_sim.deploy.agent_host import AgentHost
from mdcpp_sim.deploy.stepping import Report
from mdcpp_sim.scenario import Scenario


class LocalTeam:
    """Agent hosts in the kernel's process, sharing the kernel's zenoh session."""

    def __init__(self, scenario: Scenario, session: zenoh.Session, run_id: str) -> None:
        self.hosts = {
            r.id: AgentHost(scenario, r.id, session, run_id)
            for r in sorted(scenario.robots.team, key=lambda r: r.id)
        }

    def step(self, due: Mapping[int, tuple[float, list[list[Any]]]]) -> dict[int, Report]:
        return {rid: self.hosts[rid].step(t, inputs) for rid, (t, inputs) in sorted(due.items())}

    def failures(self) -> list[tuple[int, str]]:
        return []

    def close(self) -> None:
        for host in self.hosts.values():
            host.close()
