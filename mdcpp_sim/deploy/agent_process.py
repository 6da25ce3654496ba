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
import secrets
import socket
import sys
import threading
import time
from collections.abc import Sequence

import msgpack
import zenoh

from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.probe import address, speaks_tls
from mdcpp_sim.comm.security import Role
from mdcpp_sim.comm.zenoh_session import BLOCK, close_session, open_session
from mdcpp_sim.deploy.agent_host import AgentHost, Ignored, StepRefused
from mdcpp_sim.deploy.records import Input
from mdcpp_sim.deploy.stepping import Down, DownError, read_down
from mdcpp_sim.errors import InputError, RunError, SetupError, TeamError
from mdcpp_sim.scenario import ZenohConfig, validate_scenario

PROBE_EVERY_S = 1.0
"""While no kernel has answered its join, how often the agent probes its ``--connect``
endpoints for a kernel that speaks the other protocol, TLS or plain
(:mod:`mdcpp_sim.comm.probe`)."""


def agent_zenoh_config(base: ZenohConfig, connect: Sequence[str]) -> ZenohConfig:
    """The agent process's session: the scenario's zenoh settings, connecting to the kernel,
    listening nowhere (a peer that only dials out), scouting as the scenario says."""
    return base.model_copy(update={"connect": list(connect) or list(base.connect),
                                   "listen": []})


def serve_agent(robot_id: int, run_id: str, zenoh_cfg: ZenohConfig, *,
                join_timeout: float = 60.0) -> None:
    """Run robot ``robot_id``'s agent for run ``run_id`` until the kernel stops it.

    Says on stdout when it has joined (one line: the run, the kernel's endpoints, TLS or
    plain) and when the kernel stopped it (one line: when the run ended, complete or why not).
    Returns when the kernel stopped the run. Raises :class:`InputError` when the kernel refused
    this agent (the robot is not in the team, or has an agent already), :class:`SetupError` when
    the agent could not start (no kernel answered, the kernel's scenario cannot be run here),
    :class:`RunError` when the kernel was lost during the run.

    Everything that arrives on the down key is checked (:func:`read_down`, then the host's
    :meth:`~AgentHost.step`); what fails is ignored and counted, and the counts are one line on
    stderr at the end (docs/agents.md, "What an agent checks").
    """
    keys = KeySpace(run_id)
    probe = _Probe(robot_id, zenoh_cfg)
    if probe.mismatch is not None:
        raise SetupError(probe.mismatch)
    try:
        session = open_session(zenoh_cfg, Role.robot(robot_id))
    except BaseException:
        probe.close()
        raise
    host: AgentHost | None = None
    ignored = Ignored(robot_id)
    inbox: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    # what tells this agent's messages from a peer's that cannot read the kernel plane (plain
    # mode; docs/agents.md, "What plain mode protects"): its join's token, and its liveliness
    # token's tag, both unguessable
    token_value = f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(16)}"
    tag = secrets.token_hex(8)
    kernel_gone = threading.Event()

    def on_down(sample: zenoh.Sample) -> None:  # zenoh's thread: never raises
        try:
            inbox.put(sample.payload.to_bytes())
        except Exception:  # noqa: BLE001 - nothing from the network may raise here
            pass

    def on_kernel(sample: zenoh.Sample) -> None:  # zenoh's thread: never raises
        if sample.kind == zenoh.SampleKind.DELETE:
            kernel_gone.set()

    try:
        # keep references: a token or subscriber that is garbage-collected is undeclared
        token = session.liveliness().declare_token(keys.alive(robot_id, tag))  # noqa: F841
        up = session.declare_publisher(keys.host_up(robot_id), congestion_control=BLOCK)
        sub = session.declare_subscriber(keys.host_down(robot_id), on_down)  # noqa: F841
        watch = session.liveliness().declare_subscriber(  # noqa: F841
            keys.kernel_present, on_kernel, history=True)
        host, welcome = _join(up, inbox, robot_id, token_value, tag, join_timeout, session,
                              run_id, ignored, _no_answer_hint(zenoh_cfg), probe, kernel_gone)
        probe.close()
        up.put(msgpack.packb({"kind": "ready", "token": token_value}))
        print(f"robot {robot_id} joined run {run_id} ({_kernel_at(zenoh_cfg)})", flush=True)
        stop = _serve(host, welcome, up, inbox, kernel_gone, ignored)
        print(f"robot {robot_id} done: {_ended(stop, run_id, host.env.now)}", flush=True)
    finally:
        probe.close()
        if host is not None:
            host.close()
        close_session(session)  # undeclares the token, the subscriber and the publisher
        if ignored.summary():
            print(f"mdcpp agent: {ignored.summary()}", file=sys.stderr, flush=True)


def _kernel_at(cfg: ZenohConfig) -> str:
    """Where the agent dialled the kernel, and how: for its joined line."""
    where = (f"kernel at {', '.join(cfg.connect)}" if cfg.connect
             else f"kernel through {cfg.config_file or 'zenoh scouting'}")
    return f"{where}, {'tls' if cfg.tls is not None else 'plain'}"


def _ended(stop: Down, run_id: str, now: float) -> str:
    """How the run ended, as the kernel's stop says (a kernel that says nothing: when)."""
    if not stop.ended:
        return f"the kernel stopped run {run_id} (this robot's last step: t = {now:.1f} s)"
    if not stop.why:
        return f"run {run_id} complete at {stop.t:.1f} s"
    return f"run {run_id} stopped at {stop.t:.1f} s: {stop.why}"


def _no_answer_hint(cfg: ZenohConfig) -> str:
    """Why no kernel may have answered, for a TLS session (secure LAN mode, docs/agents.md)."""
    if cfg.tls is not None:
        return (f"; over TLS only a kernel whose certificate is of the same run CA as "
                f"{cfg.tls} and names the host dialled (mdcpp certs --hosts) can answer")
    return ""


def plain_tls_endpoint(cfg: ZenohConfig) -> str | None:
    """A ``tls/`` endpoint among a plain agent's ``--connect`` (it can never join over it), or
    None."""
    if cfg.tls is not None:
        return None
    return next((ep for ep in cfg.connect if ep.startswith("tls/")), None)


class _Probe:
    """While the agent joins: whether the kernel at one of its ``tcp/`` or ``tls/`` endpoints
    speaks the other protocol, TLS to a plain agent or plain zenoh to a TLS one. It probes once
    when made (before the agent's session opens: zenoh's own connect would wait out its
    timeout first), then every :data:`PROBE_EVERY_S` on a thread of its own while the agent
    waits (a kernel not listening yet is probed again); :attr:`mismatch` is the one-line error
    once it has found one."""

    def __init__(self, robot_id: int, cfg: ZenohConfig) -> None:
        self.mismatch: str | None = None
        self._stop = threading.Event()
        self._robot_id, self._tls = robot_id, cfg.tls is not None
        self._targets = [(ep, a) for ep in cfg.connect if (a := address(ep)) is not None]
        if self._targets and not self._probe():
            threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self) -> None:
        while not self._stop.wait(PROBE_EVERY_S) and not self._probe():
            pass

    def _probe(self) -> bool:
        """Probe each endpoint once; True when one speaks the other protocol."""
        robot_id = self._robot_id
        for ep, (_, host, port) in self._targets:
            kernel_tls = speaks_tls(host, port)
            if kernel_tls is None or kernel_tls == self._tls:
                continue
            hostport = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
            self.mismatch = (
                f"robot {robot_id}: the kernel at {ep} speaks TLS; this agent is plain "
                f"(--insecure): give --tls DIR (robot-{robot_id}'s certificate, from mdcpp "
                f"certs) and --connect tls/{hostport}" if kernel_tls else
                f"robot {robot_id}: the kernel at {ep} speaks plain zenoh (it was run with "
                f"--insecure), not TLS; this agent uses TLS (--tls DIR): give --insecure "
                f"and --connect tcp/{hostport}")
            return True
        return False

    def close(self) -> None:
        """Stop probing (the agent joined, or gave up): the thread ends at its next wake."""
        self._stop.set()


def _join(up: zenoh.Publisher, inbox: queue.SimpleQueue[bytes], robot_id: int, token: str,
          tag: str, timeout: float, session: zenoh.Session, run_id: str, ignored: Ignored,
          hint: str, probe: _Probe, kernel_gone: threading.Event) -> tuple[AgentHost, Down]:
    """Say join until the kernel answers (it may not be listening yet) with a welcome whose
    scenario this process can run; the host built from it, and the welcome. A refuse for this
    join is an :class:`InputError`; a kernel that speaks the other protocol (``probe``) a
    :class:`SetupError`; a kernel whose presence token came and went before its welcome
    arrived (it closed, crashed or froze while this agent joined) a :class:`RunError`; anything
    else is ignored and counted."""
    deadline = time.monotonic() + timeout
    hello = msgpack.packb({"kind": "join", "pid": os.getpid(), "host": socket.gethostname(),
                           "token": token, "alive": tag})
    unusable = ""  # why the last welcome for this join could not be used
    while time.monotonic() < deadline:
        if probe.mismatch is not None:
            raise SetupError(probe.mismatch)
        if kernel_gone.is_set():
            raise RunError(f"robot {robot_id}: lost the kernel while joining run {run_id}")
        up.put(hello)
        msg = _next_down(inbox, ignored)
        if msg is None:
            continue
        if msg.kind not in ("welcome", "refuse") or msg.token != token:
            ignored.count("unexpected", f"a {msg.kind} while joining"
                          + (" (for another join)" if msg.kind in ("welcome", "refuse") else ""))
            continue
        if msg.kind == "refuse":
            raise InputError(f"the kernel refused robot {robot_id}: {msg.why}")
        try:
            scenario = validate_scenario(msg.scenario, "<scenario from the kernel>",
                                         budget=None)  # the kernel has run its checks
            return AgentHost(scenario, robot_id, session, run_id, ignored), msg
        except Exception as e:  # noqa: BLE001 - the scenario came from the network
            unusable = str(e) if isinstance(e, InputError) else f"{type(e).__name__}: {e}"
            ignored.count("malformed", f"a welcome with a scenario this agent cannot run: "
                                       f"{unusable.splitlines()[0] if unusable else ''}")
    if unusable:
        up.put(msgpack.packb({"kind": "error", "error": unusable, "token": token}))
        raise SetupError(f"cannot start robot {robot_id}: {unusable}")
    raise TeamError(f"robot {robot_id}: no kernel answered within {timeout:g} s{hint}")


def _next_down(inbox: queue.SimpleQueue[bytes], ignored: Ignored,
               wait: float = 0.25) -> Down | None:
    """The next message on the down key that reads as one the kernel sends, or None if none
    came within ``wait`` seconds; what does not read is counted and skipped."""
    deadline = time.monotonic() + wait
    while True:
        try:
            data = inbox.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            return None
        try:
            return read_down(data)
        except DownError as e:
            ignored.count(e.reason, str(e))


def _serve(host: AgentHost, welcome: Down, up: zenoh.Publisher,
           inbox: queue.SimpleQueue[bytes], kernel_gone: threading.Event,
           ignored: Ignored) -> Down:
    """Answer the kernel's steps until it says stop (returned), or until the kernel's presence
    token goes (it closed without our hearing the stop, crashed, or froze for longer than
    zenoh's lease): then what is queued is still answered and the agent leaves with a
    :class:`RunError`. A repeat of ``welcome`` (the kernel answers every join the agent sent
    before the first welcome arrived) is dropped silently.

    A step with the time and inputs of the step last answered but another nonce is answered
    again with the same report: without TLS a peer that reads the steps can forward one with a
    nonce of its own, and if its copy arrives first the kernel's own must still get its answer
    (the host's state does not change: the report is the one already computed)."""
    answered: set[int] = set()  # nonces of the steps answered at the host's current time
    answered_at = host.env.now
    last: tuple[float, tuple[Input, ...], bytes] | None = None  # last answered: t, inputs, report
    while True:
        msg = _next_down(inbox, ignored)
        if msg is None:
            if kernel_gone.is_set():
                raise RunError(f"robot {host.robot_id}: lost the kernel")
            continue
        if msg.kind == "stop":
            up.put(msgpack.packb({"kind": "bye"}))
            return msg
        if msg == welcome:
            continue
        if msg.kind != "step":
            ignored.count("unexpected", f"a {msg.kind} after joining")
            continue
        if msg.key != welcome.key:  # not the kernel's (plain mode: a peer that reads nothing)
            ignored.count("unexpected", f"a step at t={msg.t} without the key of the welcome")
            continue
        if msg.nonce in answered:
            ignored.count("duplicate", f"a step at t={msg.t} already answered")
            continue
        if last is not None and (msg.t, msg.inputs) == last[:2]:
            packed = last[2]
        else:
            try:
                packed = host.step(msg.t, msg.inputs).pack()
            except StepRefused as e:
                ignored.count(e.reason, str(e))
                continue
            last = (msg.t, msg.inputs, packed)
        if host.env.now != answered_at:
            answered.clear()
            answered_at = host.env.now
        answered.add(msg.nonce)
        up.put(msgpack.packb({"kind": "report", "t": msg.t, "nonce": msg.nonce,
                              "report": packed}))
