"""Agents in other processes, on this machine or across a LAN, stepped over zenoh.

This is the kernel side, :class:`RemoteTeam` (and :func:`spawn_agents` for ``--agents spawn``); the
agent side is :func:`mdcpp_sim.deploy.agent_process.serve_agent` (``mdcpp agent``).
They speak on the run's kernel plane (``docs/agents.md``)::

    mdcpp/<run>/kernel/host/<id>/up      agent -> kernel: join, ready, report, bye
    mdcpp/<run>/kernel/host/<id>/down    kernel -> agent: welcome, step, stop
    mdcpp/<run>/kernel/alive/<id>        the agent's liveliness token
    mdcpp/<run>/kernel/present           the kernel's liveliness token (agents leave when it goes)

An agent joins; the kernel welcomes it with the resolved scenario (so every process runs the
same one); the agent builds its :class:`~mdcpp_sim.deploy.agent_host.AgentHost` and says ready.
From then on the kernel sends ``step`` messages and waits for the reports, exactly as it calls a
local host. An agent whose liveliness token disappears (its process died, or froze for longer
than the zenoh lease) or that does not answer a step within :data:`STEP_TIMEOUT_S` is reported
lost.

Nothing that arrives on the plane can raise here: each ``step`` carries a fresh random ``nonce``,
and the kernel takes a report only on the stepped robot's own key, for the step it is waiting
for (its ``t`` and ``nonce``), once, well formed; anything else (and any liveliness token for an
id not in the team) is counted by reason (:meth:`RemoteTeam.rejected`, ``result.json``
``kernel.rejected``) and ignored. Without TLS this stops a peer that cannot read the steps (it
cannot guess the nonce) and any malformed or replayed message; a peer that reads the steps can
still copy the nonce and answer first: only zenoh's TLS and access control stop that."""

from __future__ import annotations

import queue
import secrets
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import msgpack
import zenoh

from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.zenoh_session import BLOCK
from mdcpp_sim.deploy.records import Input
from mdcpp_sim.deploy.stepping import Report, ReportError, no_rejections
from mdcpp_sim.errors import TeamError

# The longest (wall-clock seconds) an agent may take to answer one step before it is reported
# lost (docs/agents.md). A fixed limit, not a knob: a step is one simulated instant of one
# robot's logic (a re-partition's planning at most), far below it on any machine that can run
# the agent at all.
STEP_TIMEOUT_S = 60.0


class RemoteTeam:
    """The kernel's handle on agents in other processes (see the module docstring)."""

    def __init__(self, session: zenoh.Session, run_id: str, scenario_data: dict[str, Any],
                 robot_ids: Sequence[int], *, join_timeout: float = 60.0, hint: str = "",
                 processes: Sequence[subprocess.Popen] = (),
                 ending: Callable[[], tuple[float, str | None] | None] = lambda: None) -> None:
        self.session = session
        self._ending = ending  # when the run ended and why (None: not ended), for the stop
        self.processes = list(processes)  # spawned agents, stopped with the team
        self.keys = KeySpace(run_id)
        self.ids = sorted(robot_ids)
        self._scenario = scenario_data
        self._events: queue.SimpleQueue[tuple[str, int, Any]] = queue.SimpleQueue()
        self._lost: dict[int, str] = {}
        self._reported_lost: set[int] = set()
        self._alive: dict[int, set[str]] = {}  # robot -> the tags of its tokens present
        self._joined: dict[int, dict[str, Any]] = {}
        self._keys: dict[int, str] = {}  # robot -> the key its steps carry (its welcome's)
        self._rejected = no_rejections()
        self._answered: dict[int, int] = {}  # robot -> nonce of the last step it answered
        self._down = {r: session.declare_publisher(self.keys.host_down(r), congestion_control=BLOCK)
                      for r in self.ids}
        events, keys = self._events, self.keys

        def on_up(sample: zenoh.Sample) -> None:
            robot_id = keys.parse_host_up(str(sample.key_expr))
            if robot_id is not None:
                try:
                    msg = msgpack.unpackb(sample.payload.to_bytes())
                except Exception:  # noqa: BLE001 - garbage on a kernel key: count it, below
                    msg = None
                events.put(("up", robot_id, msg if isinstance(msg, dict) else None))

        def on_alive(sample: zenoh.Sample) -> None:
            parsed = keys.parse_alive(str(sample.key_expr))
            if parsed is not None:
                events.put(("alive", parsed[0], (parsed[1], sample.kind == zenoh.SampleKind.PUT)))

        # agents leave the run when this token goes (the kernel closed, crashed or froze)
        self._present = session.liveliness().declare_token(self.keys.kernel_present)
        self._subs = [
            session.declare_subscriber(self.keys.host_up("*"), on_up),
            session.liveliness().declare_subscriber(self.keys.alive("*"), on_alive,
                                                    history=True),
        ]
        try:
            self._assemble(join_timeout, hint)
        except BaseException:
            self.close()
            raise

    # --- joining ----------------------------------------------------------------------------

    def _assemble(self, timeout: float, hint: str) -> None:
        """Wait until every robot's agent has joined and is ready."""
        ready: set[int] = set()
        deadline = time.monotonic() + timeout
        while len(ready) < len(self.ids):
            left = deadline - time.monotonic()
            if left <= 0:
                missing = [r for r in self.ids if r not in ready]
                raise TeamError(
                    f"agents for robots {', '.join(map(str, missing))} did not join within "
                    f"{timeout:g} s" + (f"; {hint}" if hint else ""))
            got = self._next_message(min(left, 0.5))
            gone = sorted(self._lost)  # a joined agent cannot join again: waiting is futile
            if gone:
                raise TeamError(f"the agent for robot {gone[0]} left before the team was "
                                f"ready: {self._lost[gone[0]]}")
            if got is None:
                continue
            robot_id, msg = got
            what = msg.get("kind")
            if what in ("ready", "error") and not self._from_joined(robot_id, msg):
                self._reject("unexpected")  # no join of that robot, or another join's token
            elif what == "ready":
                ready.add(robot_id)
            elif what == "error":
                raise TeamError(f"the agent for robot {robot_id} failed to start: "
                                f"{msg.get('error')}")
            else:
                self._reject("unexpected")

    def _next_message(self, timeout: float, *, admit: bool = True,
                      ) -> tuple[int, dict[str, Any]] | None:
        """The next message from an agent, or None; liveliness changes and joins (a latecomer is
        welcomed or refused) are handled here, whatever the caller is waiting for. With
        ``admit=False`` (closing) a join is dropped unanswered: closing never starts anything."""
        try:
            kind, robot_id, msg = self._events.get(timeout=timeout)
        except queue.Empty:
            return None
        if kind == "alive":
            self._on_alive(robot_id, *msg)
            return None
        if msg is None:  # not msgpack, or not a map
            self._reject("malformed")
            return None
        if msg.get("kind") == "join":
            if admit:
                self._welcome(robot_id, msg)
            return None
        if robot_id not in self._down:
            self._reject("unknown_robot")
            return None
        return robot_id, msg

    def _reject(self, reason: str) -> None:
        self._rejected[reason] += 1

    def _from_joined(self, robot_id: int, msg: dict[str, Any]) -> bool:
        """Whether ``msg`` carries the token of the agent that joined as ``robot_id``: in plain
        mode, what tells the joined agent from a peer that cannot read the kernel plane."""
        joined = self._joined.get(robot_id)
        return joined is not None and msg.get("token") == joined.get("token")

    def _welcome(self, robot_id: int, msg: dict[str, Any]) -> None:
        token = msg.get("token")
        if robot_id not in self._down:
            team = ", ".join(map(str, self.ids))
            self.session.put(self.keys.host_down(robot_id), msgpack.packb(
                {"kind": "refuse", "why": f"robot {robot_id} is not in this run's team ({team})",
                 "token": token}), congestion_control=BLOCK)
            return
        if robot_id in self._joined and self._joined[robot_id].get("token") != token:
            self._down[robot_id].put(msgpack.packb(
                {"kind": "refuse", "why": f"robot {robot_id} already has an agent "
                                          f"(pid {self._joined[robot_id].get('pid')})",
                 "token": token}))
            return
        self._joined[robot_id] = msg
        self._keys.setdefault(robot_id, secrets.token_hex(16))
        self._down[robot_id].put(msgpack.packb(
            {"kind": "welcome", "scenario": self._scenario, "token": token,
             "key": self._keys[robot_id]}))

    def _on_alive(self, robot_id: int, tag: str, present: bool) -> None:
        """A liveliness token came or went: robot ``robot_id`` is lost when the token of the
        agent that joined as it goes (its join names the tag); others' tokens change nothing."""
        if robot_id not in self._down:  # a refused agent's token, or a stranger's
            if present:
                self._reject("unknown_robot")
            return
        tags = self._alive.setdefault(robot_id, set())
        if present:
            tags.add(tag)
            return
        joined = self._joined.get(robot_id, {}).get("alive")
        if tag in tags and tag == joined:
            self._lost.setdefault(robot_id, "its agent process was lost (liveliness token gone)")
        tags.discard(tag)

    # --- the Team protocol ------------------------------------------------------------------

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        waiting = {robot_id for robot_id in due if robot_id not in self._lost}
        nonces: dict[int, int] = {}
        for robot_id in sorted(waiting):
            t, inputs = due[robot_id]
            nonces[robot_id] = secrets.randbits(63)  # not guessable by a peer that cannot read it
            self._down[robot_id].put(msgpack.packb({"kind": "step", "t": t,
                                                    "nonce": nonces[robot_id],
                                                    "key": self._keys[robot_id],
                                                    "inputs": [i.wire() for i in inputs]}))
        reports: dict[int, Report] = {}
        deadline = time.monotonic() + STEP_TIMEOUT_S
        while waiting:
            for robot_id in [r for r in waiting if r in self._lost]:
                waiting.discard(robot_id)
            if not waiting:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                for robot_id in waiting:
                    self._lost.setdefault(robot_id, f"its agent did not answer within "
                                               f"{STEP_TIMEOUT_S:g} s")
                break
            got = self._next_message(min(left, 0.05))
            if got is None:
                continue
            robot_id, msg = got
            report = self._accept(robot_id, msg, waiting, due, nonces)
            if report is not None:
                reports[robot_id] = report
                waiting.discard(robot_id)
                self._answered[robot_id] = nonces[robot_id]
        return reports

    def _accept(self, robot_id: int, msg: dict[str, Any], waiting: set[int],
                due: Mapping[int, tuple[float, list[Input]]],
                nonces: Mapping[int, int]) -> Report | None:
        """The report in ``msg`` if it answers the step robot ``robot_id`` is waited on for (its
        t and nonce) and is well formed; otherwise None, and the rejection is counted."""
        if msg.get("kind") != "report":
            self._reject("unexpected")
            return None
        nonce = msg.get("nonce")
        if robot_id not in waiting or msg.get("t") != due[robot_id][0] or nonce != nonces[robot_id]:
            stale = nonce is not None and nonce == self._answered.get(robot_id)
            self._reject("duplicate" if stale or (robot_id in nonces and nonce == nonces[robot_id])
                         else "unexpected")
            return None
        try:
            return Report.unpack(msg.get("report"))
        except ReportError:
            self._reject("malformed")
            return None

    def failures(self) -> list[tuple[int, str]]:
        new = [(r, why) for r, why in sorted(self._lost.items()) if r not in self._reported_lost]
        self._reported_lost.update(r for r, _ in new)
        return new

    def rejected(self) -> dict[str, int]:
        return dict(self._rejected)

    def close(self) -> None:
        """Tell every agent to stop, again every quarter second until it says goodbye (a stop
        is idempotent); wait up to 2 s. An agent that never hears it leaves when the kernel's
        presence token goes. The stop says when the run ended and why it stopped short, if
        it did (``why`` empty: every cell covered), once the run has ended."""
        ending = self._ending()
        stop = msgpack.packb({"kind": "stop"} if ending is None else
                             {"kind": "stop", "t": ending[0], "why": ending[1] or ""})
        for robot_id in self.ids:
            if robot_id not in self._lost:
                self._down[robot_id].put(stop)
        pending = {r for r in self._joined if r not in self._lost}
        deadline = time.monotonic() + 2.0
        resend = time.monotonic() + 0.25
        while pending and time.monotonic() < deadline:
            if time.monotonic() >= resend:
                for robot_id in sorted(pending):
                    self._down[robot_id].put(stop)
                resend = time.monotonic() + 0.25
            got = self._next_message(0.05, admit=False)
            if got is not None and got[1].get("kind") == "bye":
                pending.discard(got[0])
            elif got is not None:
                self._reject("duplicate" if got[1].get("nonce") is not None
                             and got[1].get("nonce") == self._answered.get(got[0])
                             else "unexpected")
            pending -= self._lost.keys()  # gone without a goodbye
        self._present.undeclare()
        for sub in self._subs:
            sub.undeclare()
        for pub in self._down.values():
            pub.undeclare()
        stop_processes(self.processes)


# --- spawning local agent processes ----------------------------------------------------------


def spawn_agents(scenario_path: str, robot_ids: Sequence[int], connect: Sequence[str],
                 run_id: str, log_dir: Path, zenoh_config: str | None,
                 tls: str | None = None) -> list[subprocess.Popen]:
    """Start one ``mdcpp agent`` process per robot (``--agents spawn``), logs in ``log_dir``;
    each reads the JSON5 file ``zenoh_config`` too, if one is given (``--zenoh-config``), and
    shows its robot's certificate from the folder ``tls`` (``--tls``), or runs in plain
    (``--insecure``) without one."""
    procs = []
    for robot_id in robot_ids:
        log = (log_dir / f"agent-{robot_id}.log").open("w", encoding="utf-8")
        cmd = [sys.executable, "-m", "mdcpp_sim.cli", "agent", "--scenario", scenario_path,
               "--id", str(robot_id), "--run", run_id]
        for ep in connect:
            cmd += ["--connect", ep]
        if zenoh_config:
            cmd += ["--zenoh-config", zenoh_config]
        cmd += ["--tls", tls] if tls else ["--insecure"]
        procs.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL))
        log.close()
    return procs


def stop_processes(procs: Sequence[subprocess.Popen], timeout: float = 5.0) -> None:
    """Wait for spawned agents to exit; kill any that do not."""
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
