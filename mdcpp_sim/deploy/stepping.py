"""The step protocol between the kernel and the robots' agent hosts.

The kernel tells each host that is due what happened to its body and which messages are due
(its *inputs*), and the host answers with a :class:`Report`. A :class:`Team` is the kernel's
handle on all hosts, wherever they run. ``docs/agents.md`` has the wire form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import msgpack

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.api.robot import RobotSpec, TaskInfo
from mdcpp_sim.scenario import Scenario


def team_specs(scenario: Scenario) -> tuple[RobotSpec, ...]:
    """The team's specs in id order."""
    return tuple(
        RobotSpec(id=r.id, alpha=r.alpha, v_max=r.v_max, v_det=r.v_det, v_int=r.v_int)
        for r in sorted(scenario.robots.team, key=lambda r: r.id)
    )


def task_info(scenario: Scenario) -> TaskInfo:
    """What every robot knows before the run starts."""
    g = scenario.grid
    return TaskInfo(
        grid=Grid(g.nx, g.ny, g.cell), team=team_specs(scenario),
        start=tuple(scenario.robots.start), algorithm=scenario.algorithm.name,
        params=scenario.algorithm.model_dump(mode="json"), seed=scenario.seed,
    )


@dataclass
class Report:
    """A host's answer to one step."""

    commands: list[list[Any]]  # ["cover", i, j], ["move", x, y], ["owned", cells], ["trace", ...]
    sent: int  # envelopes published by the robot's radio so far
    next: float  # time of the next local event (inf: none)
    error: str | None = None  # the agent crashed

    def pack(self) -> bytes:
        return msgpack.packb([self.commands, self.sent,
                              None if math.isinf(self.next) else self.next, self.error])

    @classmethod
    def unpack(cls, data: bytes) -> Report:
        commands, sent, nxt, error = msgpack.unpackb(data)
        return cls(commands, sent, math.inf if nxt is None else nxt, error)


def part_input(part: LegPart, t0: float) -> list[Any]:
    """The ``part`` input: a leg part the body started at ``t0``."""
    return ["part", part.mode, list(part.start), list(part.end), part.speed, part.duration, t0]


class Team(Protocol):
    """The kernel's handle on the robots' agents."""

    def step(self, due: Mapping[int, tuple[float, list[list[Any]]]]) -> dict[int, Report]:
        """Step each due robot's host at its time with its inputs; their reports by id."""

    def failures(self) -> list[tuple[int, str]]:
        """Robots whose agents were lost since the last call, with the reason."""

    def close(self) -> None:
        """Stop the agents and release what the team holds."""
