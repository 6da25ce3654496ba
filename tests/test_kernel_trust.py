"""A stranger on the kernel's zenoh endpoint cannot change or crash a run.

Each test runs a kernel with external agents on loopback while a second zenoh session in the
test process (the stranger) replays one attack on the kernel plane: forged reports, replayed
reports, malformed reports, garbage bytes, a liveliness token for a robot not in the team. The
run must give the undisturbed run's ``result.json`` except for ``kernel.rejected``, which counts
what was rejected, by reason. Without TLS the kernel cannot tell a stranger that copies a step's
nonce from the agent; these tests cover what it can tell (docs/agents.md, "What the kernel
checks").
"""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgpack
import pytest
from test_agent_processes import reference, start_agents, start_external, stop_all

from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.deploy.agent_process import agent_zenoh_config
from mdcpp_sim.deploy.stepping import Report
from mdcpp_sim.scenario import ZenohConfig

pytestmark = pytest.mark.processes

SEED = ("--seed", "7")  # paper_fig3 seed 7 covers every cell at t = 2677.9 s
ZERO = {"unexpected": 0, "duplicate": 0, "malformed": 0, "unknown_robot": 0}


class Stranger:
    """A zenoh session that is not an agent, on the kernel's endpoint, watching robot 1's
    steps; ``on_step`` answers each one (from zenoh's thread)."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        self.keys = KeySpace(run_id)
        self.session = open_session(agent_zenoh_config(ZenohConfig(), [endpoint]))
        self.sent = 0
        self.steps: list[float] = []
        self.stepped = threading.Condition()
        self.on_step: Callable[[dict[str, Any]], None] = lambda msg: None
        self._subs = [
            self.session.declare_subscriber(self.keys.host_down(1), self._down),
        ]

    def put(self, payload: bytes, rid: int = 1) -> None:
        self.session.put(self.keys.host_up(rid), payload)
        self.sent += 1

    def wait_step(self, after: float, timeout: float = 60) -> None:
        """Until the kernel has stepped robot 1 at simulated time ``after`` or later."""
        with self.stepped:
            assert self.stepped.wait_for(lambda: self.steps and self.steps[-1] >= after,
                                         timeout), f"no step of robot 1 at t >= {after}"

    def _down(self, sample) -> None:  # noqa: ANN001
        msg = msgpack.unpackb(sample.payload.to_bytes())
        if msg.get("kind") == "step":
            self.on_step(msg)
            with self.stepped:
                self.steps.append(msg["t"])
                self.stepped.notify_all()

    def close(self) -> None:
        self.session.close()


def attacked(tmp_path: Path, name: str, attack: Callable[[Stranger], None],
             during: Callable[[Stranger], None] = lambda s: None) -> tuple[dict, dict]:
    """The undisturbed (in-process) result and the result of an external run under
    ``attack`` (set up before the agents join); ``during`` runs in the test thread once the
    run is under way."""
    ref = json.loads(reference(tmp_path, "ref", *SEED))
    run_id, out = f"trust-{name}", tmp_path / name
    kernel = start_external(out, run_id, *SEED)
    stranger = Stranger(kernel.endpoint, run_id)
    attack(stranger)
    agents = start_agents(kernel.endpoint, run_id)
    try:
        during(stranger)
        err = kernel.finish(timeout=180)
        assert kernel.proc.returncode == 0, err
        assert all(a.wait(timeout=15) == 0 for a in agents)
        got = json.loads((out / "result.json").read_text())
    finally:
        stranger.close()
        stop_all([kernel.proc, *agents])
    assert stranger.sent > 0
    assert ref["kernel"] == {"rejected": ZERO}
    return ref, got


def same_but_rejected(ref: dict, got: dict) -> dict[str, int]:
    """``got`` equals ``ref`` apart from ``kernel.rejected``; those counts."""
    rejected = got.pop("kernel")["rejected"]
    ref = dict(ref)
    ref.pop("kernel")
    assert got == ref
    return rejected


def test_forged_reports_with_a_wrong_nonce_are_rejected(tmp_path):
    """A stranger answers each of robot 1's steps first, with its t but not its nonce, and an
    empty report (the old kernel applied it: robot 1 would do nothing more)."""
    def attack(s: Stranger) -> None:
        forged = Report([], 0, float("inf")).pack()
        s.on_step = lambda msg: s.put(msgpack.packb({
            "kind": "report", "t": msg["t"], "nonce": (msg.get("nonce") or 0) + 1,
            "report": forged}))
    rejected = same_but_rejected(*attacked(tmp_path, "forged", attack))
    assert rejected["unexpected"] > 0
    assert rejected["malformed"] == rejected["unknown_robot"] == 0


def test_a_replayed_step_answer_is_counted_as_a_duplicate(tmp_path):
    """At each of robot 1's steps the stranger answers the step before it again (its t and
    nonce, already answered): the old kernel, which checked only t, took such a replay
    whenever robot 1 was stepped twice at one simulated time. (The agents' own reports do not
    reach a stranger that is connected only to the kernel, so it replays the step's identity
    with a report of its own.)"""
    def attack(s: Stranger) -> None:
        last: list[dict[str, Any]] = []
        forged = Report([], 0, float("inf")).pack()

        def answer(msg: dict[str, Any]) -> None:
            if last:
                s.put(msgpack.packb({"kind": "report", "t": last[0]["t"],
                                     "nonce": last[0].get("nonce"), "report": forged}))
            last[:] = [msg]
        s.on_step = answer
    rejected = same_but_rejected(*attacked(tmp_path, "dup", attack))
    assert rejected["duplicate"] > 0
    assert rejected["malformed"] == rejected["unknown_robot"] == 0


BAD_REPORTS = [12345, b"\xc1garbage", msgpack.packb([1, 2]), msgpack.packb({"a": 1}),
               msgpack.packb([[["cover", "x", 1]], 0, None, None]),
               msgpack.packb([[["owned", [[1, 2, 3]]]], 0, None, None]),
               msgpack.packb([[], -1, None, None]), msgpack.packb([[], 0, "soon", None])]


def test_malformed_reports_for_the_right_step_are_rejected(tmp_path):
    """A stranger that reads the steps copies t and nonce but sends a report that is not one
    (``"report": 12345`` crashed the old kernel in msgpack): rejected, and the agent's real
    report is still taken."""
    def attack(s: Stranger) -> None:
        def answer(msg: dict[str, Any]) -> None:
            bad = BAD_REPORTS[len(s.steps) % len(BAD_REPORTS)]
            s.put(msgpack.packb({"kind": "report", "t": msg["t"], "nonce": msg.get("nonce"),
                                 "report": bad}))
        s.on_step = answer
    rejected = same_but_rejected(*attacked(tmp_path, "malformed", attack))
    assert rejected["malformed"] > 0
    assert rejected["unknown_robot"] == 0


def test_garbage_on_the_up_keys_is_counted_and_ignored(tmp_path):
    """Bytes that are not msgpack, msgpack that is not a map, and a 4 MB payload, on robot 1's
    up key at each step, and messages on the up key of a robot not in the team."""
    junk = [b"\xc1", os.urandom(64), msgpack.packb(12345), msgpack.packb([1, 2, 3]),
            os.urandom(4 << 20)]

    def attack(s: Stranger) -> None:
        def answer(msg: dict[str, Any]) -> None:
            s.put(junk[len(s.steps) % len(junk)])
            s.put(msgpack.packb({"kind": "report", "t": msg["t"], "report": 1}), rid=9)
        s.on_step = answer
    rejected = same_but_rejected(*attacked(tmp_path, "garbage", attack))
    assert rejected["malformed"] > 0 and rejected["unknown_robot"] > 0


def test_a_liveliness_token_for_an_id_not_in_the_team_is_ignored(tmp_path):
    """A stranger declares ``kernel/alive/9`` mid-run and undeclares it (the old kernel then
    lost robot 9 and crashed with ``KeyError: 9`` in ``Simulation._lose``)."""
    def during(s: Stranger) -> None:
        s.wait_step(100.0)
        token = s.session.liveliness().declare_token(s.keys.alive(9))
        s.sent += 1
        s.wait_step(1000.0)  # many steps later: the kernel has taken the token in
        token.undeclare()
    rejected = same_but_rejected(*attacked(tmp_path, "alive", lambda s: None, during))
    assert rejected == {**ZERO, "unknown_robot": 1}


# --- a peer that reads nothing: what plain mode tells apart without identity ----------------


def test_an_error_or_ready_without_the_joined_agents_token_is_ignored(tmp_path):
    """Once robot 1 has joined (the kernel welcomed it) and before the team is assembled (the
    other agents start only then), a peer that does not know robot 1's join token says
    ``error`` (the old kernel aborted the run) and ``ready`` on robot 1's up key: both are
    counted as unexpected and change nothing."""
    ref = json.loads(reference(tmp_path, "ref", *SEED))
    run_id, out = "trust-error", tmp_path / "error"
    kernel = start_external(out, run_id, *SEED)
    stranger = Stranger(kernel.endpoint, run_id)
    welcomed = threading.Event()

    def on_down(sample) -> None:  # noqa: ANN001
        if msgpack.unpackb(sample.payload.to_bytes()).get("kind") == "welcome":
            for _ in range(5):
                stranger.put(msgpack.packb({"kind": "error", "error": "forged"}))
                stranger.put(msgpack.packb({"kind": "ready", "token": "h:1:guess"}))
            welcomed.set()

    watch = stranger.session.declare_subscriber(stranger.keys.host_down(1), on_down)
    agents = start_agents(kernel.endpoint, run_id, ids=(1,))
    try:
        assert welcomed.wait(60)
        agents += start_agents(kernel.endpoint, run_id, ids=(2, 3, 4))
        err = kernel.finish(timeout=180)
        assert kernel.proc.returncode == 0, err
        got = json.loads((out / "result.json").read_text())
    finally:
        watch.undeclare()
        stranger.close()
        stop_all([kernel.proc, *agents])
    rejected = same_but_rejected(ref, got)
    assert rejected["unexpected"] >= 10 and rejected["unknown_robot"] == 0


def test_a_liveliness_token_of_robot_1_not_its_agents_is_ignored(tmp_path):
    """A peer declares a token under robot 1's liveliness key mid-run and drops it (the old
    kernel, which had one token per robot, lost robot 1): robot 1 is lost only when the token
    its agent joined with goes."""
    def during(s: Stranger) -> None:
        s.wait_step(100.0)
        token = s.session.liveliness().declare_token(s.keys.alive(1, "0123456789abcdef"))
        s.sent += 1
        s.wait_step(1000.0)
        token.undeclare()
    rejected = same_but_rejected(*attacked(tmp_path, "alive1", lambda s: None, during))
    assert rejected == ZERO

