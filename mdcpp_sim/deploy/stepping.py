"""The step protocol between the kernel and the robots' agent hosts.

The kernel tells each host that is due what happened to its body and which messages are due
(its *inputs*, :mod:`~mdcpp_sim.deploy.records`), and the host answers with a :class:`Report`
of its agent's commands. A :class:`Team` is the kernel's handle on all hosts, wherever they
run. ``docs/agents.md`` has the wire form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import msgpack
import simpy

from mdcpp_sim.api.robot import RobotSpec, TaskInfo
from mdcpp_sim.deploy.records import (
    Command,
    Input,
    is_int,
    is_num,
    is_time,
    read_command,
    read_input,
)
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

    commands: list[Command]
    sent: int  # envelopes published by the robot's radio so far
    next: float  # time of the next local event (inf: none)
    error: str | None = None  # the agent crashed

    def pack(self) -> bytes:
        return msgpack.packb([[c.wire() for c in self.commands], self.sent,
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
        wired, sent, nxt, error = fields
        if not isinstance(wired, list):
            raise ReportError("commands is not a list")
        commands = []
        for c in wired:
            command = read_command(c)
            if command is None:
                raise ReportError("malformed commands")
            commands.append(command)
        if not is_int(sent) or sent < 0:
            raise ReportError("sent is not a count")
        if nxt is not None and not (is_num(nxt) and nxt >= 0):  # nan fails too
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


# --- kernel -> agent messages ----------------------------------------------------------------

# Why an agent ignored a message (docs/agents.md, "What an agent checks"): on its down key
# (malformed, unexpected, duplicate, stale, inconsistent, undeliverable) or its inbox (inbox).
AGENT_REJECT_REASONS = ("malformed", "unexpected", "duplicate", "stale", "inconsistent",
                        "undeliverable", "inbox")

DOWN_KINDS = ("welcome", "refuse", "step", "stop")
"""The kinds the kernel sends on ``kernel/host/<id>/down``."""

_NONCE_LIMIT = 2**63  # a step's nonce is a random 63-bit integer (RemoteTeam.step)
STOP_WHY_CHARS = 300  # the most of a stop's why an agent reads (it prints it on one line)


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
    key: str = ""  # welcome: what the kernel's steps to this agent carry; step: that key
    scenario: dict[str, Any] | None = None  # welcome: the resolved scenario (still unvalidated)
    why: str = ""  # refuse; stop (ended): why the run stopped short ("" every cell covered)
    t: float = 0.0  # step: the simulated time; stop (ended): when the run ended
    nonce: int = 0  # step: the kernel's fresh random number for this step
    inputs: tuple[Input, ...] = ()  # step: the host's inputs
    ended: bool = False  # stop: it says when the run ended, and why (t, why)


def read_down(data: bytes) -> Down:
    """The kernel -> agent message packed in ``data``; :class:`DownError` if it is not one.

    This is the one definition of those messages' shapes (``docs/agents.md``, "The wire"):
    ``welcome {scenario: map, token: str, key: str}``, ``refuse {why: str, token: str}``,
    ``step {t: time, nonce: int, key: str, inputs: [input, ...]}`` and ``stop`` (with
    ``{t: time, why: str}`` once the run has ended; a stop whose ``t`` or ``why`` does not read
    is a stop all the same, without them). Whether a
    well-formed step fits the host's state is the host's check
    (:meth:`~mdcpp_sim.deploy.agent_host.AgentHost.step`)."""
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
        t, why = msg.get("t"), msg.get("why")
        if is_time(t) and isinstance(why, str):
            return Down("stop", t=t, why=" ".join(why[:STOP_WHY_CHARS].split()), ended=True)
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
        return Down("welcome", token=token, scenario=scenario, key=_key(msg, kind))
    t, nonce, inputs = msg.get("t"), msg.get("nonce"), msg.get("inputs")
    key = _key(msg, kind)
    if not is_time(t):
        raise DownError("malformed", f"a step whose t is not a time >= 0: {str(t)[:40]}")
    if not (is_int(nonce) and 0 <= nonce < _NONCE_LIMIT):
        raise DownError("malformed", "a step without a 63-bit nonce")
    if not isinstance(inputs, list):
        raise DownError("malformed", "a step whose inputs are not a list")
    read = []
    for item in inputs:
        record = read_input(item)
        if record is None:
            raise DownError("malformed", f"a step with a malformed input {str(item)[:60]}")
        read.append(record)
    return Down("step", t=t, nonce=nonce, key=key, inputs=tuple(read))


def _key(msg: dict[str, Any], kind: str) -> str:
    key = msg.get("key")
    if not (isinstance(key, str) and 0 < len(key) <= 64):
        raise DownError("malformed", f"a {kind} without a key")
    return key


class Team(Protocol):
    """The kernel's handle on the robots' agents."""

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        """Step each due robot's host at its time with its inputs; their reports by id."""

    def failures(self) -> list[tuple[int, str]]:
        """Robots whose agents were lost since the last call, with the reason."""

    def rejected(self) -> dict[str, int]:
        """Messages from the network the team rejected and ignored, by reason
        (:data:`REJECT_REASONS`); all zero for a team that takes nothing from the network."""

    def close(self) -> None:
        """Stop the agents and release what the team holds."""
