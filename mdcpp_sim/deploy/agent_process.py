"""One robot's agent in a process of its own: ``mdcpp agent``.

The agent joins the kernel's run on the kernel plane (:mod:`mdcpp_sim.comm.keys`), is welcomed
with the resolved scenario, builds its :class:`~mdcpp_sim.deploy.agent_host.AgentHost` and then
answers the kernel's ``step`` messages with the host's reports until the kernel says stop. The
kernel side is :class:`mdcpp_sim.deploy.remote_team.RemoteTeam`; ``docs/agents.md`` has the
messages. Nothing here loads the kernel, the router or the bus (a test enforces it).
"""

from __future__ import annotations

import os
import queue
import socket
import time
from collections.abc import Sequence
from typing import Any

import msgpack
import zenoh

from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.security import Role
from mdcpp_sim.comm.zenoh_session import BLOCK, open_session
from mdcpp_sim.deploy.agent_host import AgentHost
from mdcpp_sim.errors import InputError, RunError, SetupError, TeamError
from mdcpp_sim.scenario import ZenohConfig, validate_scenario

# An agent that has heard nothing for this long (wall-clock seconds) while its session has no
# peer and no router left decides that the kernel is gone and exits with a RunError.
IDLE_TIMEOUT_S = 10.0


def agent_zenoh_config(base: ZenohConfig, connect: Sequence[str]) -> ZenohConfig:
    """The agent process's session: the scenario's zenoh settings, connecting to the kernel,
    listening nowhere (a peer that only dials out), scouting as the scenario says."""
    return base.model_copy(update={"connect": list(connect) or list(base.connect),
                                   "listen": []})


def serve_agent(robot_id: int, run_id: str, zenoh_cfg: ZenohConfig, *,
                join_timeout: float = 60.0) -> None:
    """Run robot ``robot_id``'s agent for run ``run_id`` until the kernel stops it.

    Returns when the kernel stopped the run. Raises :class:`InputError` when the kernel refused
    this agent (the robot is not in the team, or has an agent already), :class:`SetupError` when
    the agent could not start (no kernel answered, the kernel's scenario cannot be run here),
    :class:`RunError` when the kernel was lost during the run.
    """
    keys = KeySpace(run_id)
    session = open_session(zenoh_cfg, Role.robot(robot_id))
    host: AgentHost | None = None
    inbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
    token_value = f"{socket.gethostname()}:{os.getpid()}:{time.monotonic_ns()}"
    try:
        # keep references: a token or subscriber that is garbage-collected is undeclared
        token = session.liveliness().declare_token(keys.alive(robot_id))  # noqa: F841
        up = session.declare_publisher(keys.host_up(robot_id), congestion_control=BLOCK)
        sub = session.declare_subscriber(  # noqa: F841
            keys.host_down(robot_id), lambda s: inbox.put(msgpack.unpackb(s.payload.to_bytes())))
        hint = _no_answer_hint(zenoh_cfg)
        welcome = _join(up, inbox, robot_id, token_value, join_timeout, hint)
        if welcome.get("kind") == "refuse":
            raise InputError(f"the kernel refused robot {robot_id}: {welcome.get('why')}")
        try:
            scenario = validate_scenario(welcome["scenario"], "<scenario from the kernel>")
            host = AgentHost(scenario, robot_id, session, run_id)
        except (InputError, KeyError, ValueError) as e:
            up.put(msgpack.packb({"kind": "error", "error": str(e)}))
            raise SetupError(f"cannot start robot {robot_id}: {e}") from None
        up.put(msgpack.packb({"kind": "ready"}))
        _serve(host, up, inbox, session)
    finally:
        if host is not None:
            host.close()
        session.close()  # undeclares the token, the subscriber and the publisher


def _no_answer_hint(cfg: ZenohConfig) -> str:
    """Why no kernel may have answered, for a TLS session (secure LAN mode, docs/agents.md)."""
    if cfg.tls is not None:
        return (f"; over TLS only a kernel whose certificate is of the same run CA as "
                f"{cfg.tls} and names the host dialled (mdcpp certs --hosts) can answer")
    if any(ep.startswith("tls/") for ep in cfg.connect):
        return "; a tls/ endpoint needs --tls DIR with this robot's certificate (mdcpp certs)"
    return ""


def _join(up: zenoh.Publisher, inbox: queue.SimpleQueue, robot_id: int, token: str,
          timeout: float, hint: str = "") -> dict[str, Any]:
    """Say join until the kernel answers (it may not be listening yet)."""
    deadline = time.monotonic() + timeout
    hello = msgpack.packb({"kind": "join", "pid": os.getpid(), "host": socket.gethostname(),
                           "token": token})
    while time.monotonic() < deadline:
        up.put(hello)
        try:
            msg = inbox.get(timeout=0.25)
        except queue.Empty:
            continue
        if isinstance(msg, dict) and msg.get("token") == token and msg.get("kind") in (
            "welcome", "refuse"
        ):
            return msg
    raise TeamError(f"robot {robot_id}: no kernel answered within {timeout:g} s{hint}")


def _serve(host: AgentHost, up: zenoh.Publisher, inbox: queue.SimpleQueue,
           session: zenoh.Session) -> None:
    quiet_since = time.monotonic()
    while True:
        try:
            msg = inbox.get(timeout=0.5)
        except queue.Empty:
            alone = not session.info.peers_zid() and not session.info.routers_zid()
            if alone and time.monotonic() - quiet_since > IDLE_TIMEOUT_S:
                raise RunError(f"robot {host.robot_id}: lost the kernel") from None
            continue
        quiet_since = time.monotonic()
        kind = msg.get("kind") if isinstance(msg, dict) else None
        if kind == "step":
            report = host.step(msg["t"], msg["inputs"])
            up.put(msgpack.packb({"kind": "report", "t": msg["t"], "nonce": msg.get("nonce"),
                                  "report": report.pack()}))
        elif kind == "stop":
            up.put(msgpack.packb({"kind": "bye"}))
            return

