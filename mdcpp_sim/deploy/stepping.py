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
import simpy

from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.api.robot import RobotSpec, TaskInfo
from mdcpp_sim.scenario import Scenario


def team_specs(scenario: Scenario) -> tuple[RobotSpec, ...]:
    """The team's specs in id order; a robot without a start of its own starts at
    ``robots.start``, a robot that joins later where its join says (else as the others)."""
    common = scenario.robots.start
    joins = {e.robot: e for e in scenario.events if e.do == "join"}
    specs = []
    for r in sorted(scenario.robots.team, key=lambda r: r.id):
        start = r.start if r.start is not None else common
        join = joins.get(r.id)
        if join is not None and join.start is not None:
            start = join.start
        specs.append(RobotSpec(id=r.id, alpha=r.alpha, v_max=r.v_max, v_det=r.v_det,
                               v_int=r.v_int, start=tuple(start),
                               joins_at=join.t if join is not None else 0.0))
    return tuple(specs)


def task_info(scenario: Scenario) -> TaskInfo:
    """What every robot knows before the run starts."""
    return TaskInfo(grid=scenario.grid_model(), team=team_specs(scenario),
                    start=tuple(scenario.robots.start), params=scenario.algorithm,
                    seed=scenario.seed)


def advance(env: simpy.Environment, t: float) -> None:
    """Bring ``env``'s clock forward to ``t``, which no scheduled event precedes: what
    ``env.run(until=t)`` does then, without its stop event and the exception that ends it (about
    a tenth of a small run's time went there; the kernel and every host advance at each step).
    Events scheduled afterwards keep their order: SimPy orders by (time, priority, id) and ids
    only grow."""
    if not env.peek() >= t >= env.now:
        raise ValueError(f"cannot advance the clock from t={env.now} to t={t}: an event is "
                         f"scheduled at t={env.peek()}")
    env._now = t  # SimPy has no public setter; Environment keeps its clock in _now (4.x)


@dataclass
class Report:
    """A host's answer to one step."""

    commands: list[list[Any]]  # ["cover", i, j], ["move", x, y], ["owned", added, released],
    # ["trace", type, fields]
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
        if nxt is not None and not (_is_num(nxt) and nxt >= 0):  # nan fails too
            raise ReportError("next is not a time >= 0")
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
        return len(args) == 2 and all(isinstance(a, list) and all(map(_is_cell, a)) for a in args)
    if kind == "trace":
        return len(args) == 2 and isinstance(args[0], str) and isinstance(args[1], dict) and \
            all(isinstance(k, str) for k in args[1])
    return False


# --- kernel -> agent messages ----------------------------------------------------------------

# Why an agent ignored a message (docs/agents.md, "What an agent checks"): on its down key
# (malformed, unexpected, duplicate, stale, inconsistent, undeliverable) or its inbox (inbox).
AGENT_REJECT_REASONS = ("malformed", "unexpected", "duplicate", "stale", "inconsistent",
                        "undeliverable", "inbox")

DOWN_KINDS = ("welcome", "refuse", "step", "stop")
"""The kinds the kernel sends on ``kernel/host/<id>/down``."""

_NONCE_LIMIT = 2**63  # a step's nonce is a random 63-bit integer (RemoteTeam.step)


class DownError(ValueError):
    """A message on an agent's down key that is not one the kernel sends; ``reason`` is one of
    :data:`AGENT_REJECT_REASONS` (``malformed``: not a msgpack map, or a known kind of the wrong
    shape; ``unexpected``: a kind the kernel never sends)."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Down:
    """A checked kernel -> agent message: the fields its ``kind`` carries, the rest defaults."""

    kind: str  # one of DOWN_KINDS
    token: str = ""  # welcome, refuse: the join it answers
    scenario: dict[str, Any] | None = None  # welcome: the resolved scenario (still unvalidated)
    why: str = ""  # refuse
    t: float = 0.0  # step: the simulated time
    nonce: int = 0  # step: the kernel's fresh random number for this step
    inputs: tuple[list[Any], ...] = ()  # step: the host's inputs, each of a shape checked here


def read_down(data: bytes) -> Down:
    """The kernel -> agent message packed in ``data``; :class:`DownError` if it is not one.

    This is the one definition of those messages' shapes (``docs/agents.md``, "The wire"):
    ``welcome {scenario: map, token: str}``, ``refuse {why: str, token: str}``, ``step {t: time,
    nonce: int, inputs: [input, ...]}`` and ``stop``. Whether a well-formed step fits the host's
    state is the host's check (:meth:`~mdcpp_sim.deploy.agent_host.AgentHost.step`)."""
    try:
        msg = msgpack.unpackb(data, strict_map_key=False)
    except Exception as e:  # noqa: BLE001 - msgpack raises many kinds on garbage
        raise DownError("malformed", f"not msgpack: {type(e).__name__}") from None
    if not isinstance(msg, dict):
        raise DownError("malformed", f"a message is a map, not {type(msg).__name__}")
    kind = msg.get("kind")
    if kind not in DOWN_KINDS:
        raise DownError("unexpected", f"unknown kind {str(kind)[:40]!r}")
    if kind == "stop":
        return Down("stop")
    if kind in ("welcome", "refuse"):
        token = msg.get("token")
        if not isinstance(token, str):
            raise DownError("malformed", f"a {kind} without a token")
        if kind == "refuse":
            why = msg.get("why")
            if not isinstance(why, str):
                raise DownError("malformed", "a refuse without a reason")
            return Down("refuse", token=token, why=why)
        scenario = msg.get("scenario")
        if not (isinstance(scenario, dict) and all(isinstance(k, str) for k in scenario)):
            raise DownError("malformed", "a welcome whose scenario is not a map")
        return Down("welcome", token=token, scenario=scenario)
    t, nonce, inputs = msg.get("t"), msg.get("nonce"), msg.get("inputs")
    if not _is_time(t):
        raise DownError("malformed", f"a step whose t is not a time >= 0: {str(t)[:40]}")
    if not (_is_int(nonce) and 0 <= nonce < _NONCE_LIMIT):
        raise DownError("malformed", "a step without a 63-bit nonce")
    if not isinstance(inputs, list):
        raise DownError("malformed", "a step whose inputs are not a list")
    for item in inputs:
        if not _input_ok(item):
            raise DownError("malformed", f"a step with a malformed input {str(item)[:60]}")
    return Down("step", t=t, nonce=nonce, inputs=tuple(inputs))


def _is_time(x: object) -> bool:
    return _is_num(x) and math.isfinite(x) and x >= 0


def _is_point(p: object) -> bool:
    return isinstance(p, list) and len(p) == 2 and all(_is_num(v) and math.isfinite(v) for v in p)


def _input_ok(item: object) -> bool:
    """Whether ``item`` has the shape of a host input (:func:`part_input` and
    ``Simulation``'s ``covered``, ``moved`` and ``deliver``)."""
    if not (isinstance(item, list) and item and isinstance(item[0], str)):
        return False
    kind, args = item[0], item[1:]
    if kind == "part":
        if len(args) != 6:
            return False
        mode, start, end, speed, duration, t0 = args
        return (isinstance(mode, str) and _is_point(start) and _is_point(end)
                and _is_num(speed) and math.isfinite(speed) and speed > 0
                and _is_time(duration) and _is_time(t0))
    if kind == "covered":
        return (len(args) == 4 and _is_int(args[0]) and _is_int(args[1])
                and isinstance(args[2], bool) and _is_time(args[3]))
    if kind == "moved":
        return len(args) == 1 and _is_time(args[0])
    if kind == "deliver":
        return len(args) == 1 and isinstance(args[0], list) and all(
            isinstance(c, list) and len(c) == 2 and all(_is_int(v) and v >= 0 for v in c)
            for c in args[0])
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
