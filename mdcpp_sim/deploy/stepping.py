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
    """The team's specs in id order; a robot without a start of its own starts at
    ``robots.start``."""
    common = scenario.robots.start
    return tuple(
        RobotSpec(id=r.id, alpha=r.alpha, v_max=r.v_max, v_det=r.v_det, v_int=r.v_int,
                  start=tuple(r.start if r.start is not None else common))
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
    def unpack(cls, data: object) -> Report:
        """The report packed in ``data``; :class:`ReportError` if ``data`` is not one (it came
        from the network: bytes that are not msgpack, or a wrong shape anywhere)."""
        if not isinstance(data, bytes):
            raise ReportError(f"a report is packed bytes, not {type(data).__name__}")
        try:
            fields = msgpack.unpackb(data)
        except Exception as e:  # noqa: BLE001 - msgpack raises many kinds on garbage
            raise ReportError(f"not msgpack: {type(e).__name__}") from None
        if not (isinstance(fields, list) and len(fields) == 4):
            raise ReportError("a report is a list [commands, sent, next, error]")
        commands, sent, nxt, error = fields
        if not (isinstance(commands, list) and all(_command_ok(c) for c in commands)):
            raise ReportError("malformed commands")
        if not _is_int(sent) or sent < 0:
            raise ReportError("sent is not a count")
        if nxt is not None and not (_is_num(nxt) and not math.isnan(nxt)):
            raise ReportError("next is not a time")
        if error is not None and not isinstance(error, str):
            raise ReportError("error is not a string")
        return cls(commands, sent, math.inf if nxt is None else float(nxt), error)


class ReportError(ValueError):
    """Bytes that are not a well-formed :class:`Report` (the kernel rejects and counts them)."""


# Why the kernel rejected a message on its plane (``result.json`` ``kernel.rejected``; see
# docs/agents.md): every reason is always present, zero in an undisturbed run.
REJECT_REASONS = ("unexpected", "duplicate", "malformed", "unknown_robot")


def no_rejections() -> dict[str, int]:
    """A count of zero for every reason in :data:`REJECT_REASONS`."""
    return dict.fromkeys(REJECT_REASONS, 0)


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_num(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_cell(c: object) -> bool:
    return isinstance(c, list) and len(c) == 2 and all(_is_int(v) for v in c)


def _command_ok(cmd: object) -> bool:
    """Whether ``cmd`` has the shape of a command the kernel applies (``Simulation._apply``)."""
    if not (isinstance(cmd, list) and cmd and isinstance(cmd[0], str)):
        return False
    kind, args = cmd[0], cmd[1:]
    if kind == "cover":
        return len(args) == 2 and all(_is_int(v) for v in args)
    if kind == "move":
        return len(args) == 2 and all(_is_num(v) and math.isfinite(v) for v in args)
    if kind == "owned":
        return len(args) == 1 and isinstance(args[0], list) and all(map(_is_cell, args[0]))
    if kind == "trace":
        return len(args) == 2 and isinstance(args[0], str) and isinstance(args[1], dict) and \
            all(isinstance(k, str) for k in args[1])
    return False


def part_input(part: LegPart, t0: float) -> list[Any]:
    """The ``part`` input: a leg part the body started at ``t0``."""
    return ["part", part.mode, list(part.start), list(part.end), part.speed, part.duration, t0]


class Team(Protocol):
    """The kernel's handle on the robots' agents."""

    def step(self, due: Mapping[int, tuple[float, list[list[Any]]]]) -> dict[int, Report]:
        """Step each due robot's host at its time with its inputs; their reports by id."""

    def failures(self) -> list[tuple[int, str]]:
        """Robots whose agents were lost since the last call, with the reason."""

    def rejected(self) -> dict[str, int]:
        """Messages from the network the team rejected and ignored, by reason
        (:data:`REJECT_REASONS`); all zero for a team that takes nothing from the network."""

    def close(self) -> None:
        """Stop the agents and release what the team holds."""
