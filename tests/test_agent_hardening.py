"""The agent side checks what it receives: nothing on an agent's down key or inbox
crashes or desyncs it.

Three levels: :func:`read_down`, the one definition of the kernel -> agent messages' shapes;
:meth:`AgentHost.step`'s refusal of steps the kernel could not have sent (in-process: forged
steps after every real one leave the run's result unchanged); and real ``mdcpp agent``
processes that a second zenoh session attacks on their down key and inbox while they run
(``result.json`` equals the undisturbed run's, and the agent counts what it ignored). See
docs/agents.md, "What an agent checks".
"""

from __future__ import annotations

import json
import math
import os
import queue
import threading
from collections.abc import Mapping
from typing import Any

import msgpack
import pytest
from conftest import scenario_dict
from test_agent_processes import FIG3, reference, start_agents, start_external, stop_all

from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.comm.envelope import pack
from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.zenoh_session import listen_endpoints, open_session
from mdcpp_sim.deploy import agent_host
from mdcpp_sim.deploy.agent_host import AgentHost, StepRefused
from mdcpp_sim.deploy.local_team import LocalTeam, local_team
from mdcpp_sim.deploy.records import Cover, Covered, Deliver, Input, Moved, PartStarted
from mdcpp_sim.deploy.stepping import AGENT_REJECT_REASONS, DownError, Report, read_down
from mdcpp_sim.errors import RunError
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import ZenohConfig, load_scenario, validate_scenario

# --- the shapes ------------------------------------------------------------------------------

PART = ["part", "transit", [0.0, 0.0], [5.0, 0.0], 2.5, 2.0, 0.0]
GOOD = [
    {"kind": "stop"},
    {"kind": "welcome", "scenario": scenario_dict(), "token": "h:1:2", "key": "k" * 64},
    {"kind": "refuse", "why": "robot 9 is not in this run's team (1, 2)", "token": "h:1:2"},
    {"kind": "step", "t": 0, "nonce": 0, "key": "k", "inputs": []},
    {"kind": "step", "t": 12.5, "nonce": 2**63 - 1, "key": "k", "inputs": [
        PART, ["covered", 1, 2, True, 12.5], ["moved", 12.5], ["deliver", [[2, 0], [3, 7]]]]},
]


@pytest.mark.parametrize("msg", GOOD, ids=lambda m: m["kind"])
def test_every_kind_the_kernel_sends_is_read(msg):
    got = read_down(msgpack.packb(msg))
    assert got.kind == msg["kind"]
    if got.kind == "step":
        assert (got.t, got.nonce, got.key) == (msg["t"], msg["nonce"], msg["key"])
        assert [i.wire() for i in got.inputs] == msg["inputs"]
    if got.kind == "welcome":
        assert (got.scenario, got.token, got.key) == (msg["scenario"], msg["token"], msg["key"])


def step(**changes: Any) -> bytes:
    return msgpack.packb({"kind": "step", "t": 1.0, "nonce": 5, "key": "k", "inputs": [],
                          **changes})


BAD = {
    "not msgpack": (b"\xc1", "malformed"),
    "truncated": (msgpack.packb({"kind": "step"})[:-2], "malformed"),
    "trailing bytes": (msgpack.packb({"kind": "stop"}) + b"\x00", "malformed"),
    "random": (os.urandom(64), "malformed"),
    "a list": (msgpack.packb([1, 2, 3]), "malformed"),
    "an int": (msgpack.packb(12345), "malformed"),
    "unknown kind": (msgpack.packb({"kind": "explode"}), "unexpected"),
    "no kind": (msgpack.packb({"t": 1}), "unexpected"),
    "welcome without token": (msgpack.packb({"kind": "welcome", "scenario": {}, "key": "k"}),
                              "malformed"),
    "welcome without key": (msgpack.packb({"kind": "welcome", "scenario": {}, "token": "x"}),
                            "malformed"),
    "step without key": (msgpack.packb({"kind": "step", "t": 1.0, "nonce": 5, "inputs": []}),
                         "malformed"),
    "key empty": (step(key=""), "malformed"),
    "key of 65": (step(key="k" * 65), "malformed"),
    "key a number": (step(key=7), "malformed"),
    "welcome, scenario a number": (
        msgpack.packb({"kind": "welcome", "scenario": 12, "token": "x"}), "malformed"),
    "welcome, int keys": (
        msgpack.packb({"kind": "welcome", "scenario": {1: 2}, "token": "x"}), "malformed"),
    "refuse without why": (msgpack.packb({"kind": "refuse", "token": "x"}), "malformed"),
    "t a string": (step(t="soon"), "malformed"),
    "t negative": (step(t=-1.0), "malformed"),
    "t nan": (step(t=math.nan), "malformed"),
    "t inf": (step(t=math.inf), "malformed"),
    "t a bool": (step(t=True), "malformed"),
    "no nonce": (msgpack.packb({"kind": "step", "t": 1.0, "key": "k", "inputs": []}),
                 "malformed"),
    "nonce 2^64-1": (step(nonce=2**64 - 1), "malformed"),
    "nonce negative": (step(nonce=-1), "malformed"),
    "inputs a number": (step(inputs=5), "malformed"),
    "empty input": (step(inputs=[[]]), "malformed"),
    "unknown input": (step(inputs=[["zzz"]]), "malformed"),
    "part too short": (step(inputs=[["part", "transit"]]), "malformed"),
    "part speed negative": (step(inputs=[PART[:4] + [-1.0] + PART[5:]]), "malformed"),
    "part point nan": (step(inputs=[PART[:2] + [[0.0, math.nan]] + PART[3:]]), "malformed"),
    "covered cell a string": (step(inputs=[["covered", "a", 1, True, 1.0]]), "malformed"),
    "covered targets an int": (step(inputs=[["covered", 1, 1, 1, 1.0]]), "malformed"),
    "moved no time": (step(inputs=[["moved"]]), "malformed"),
    "deliver pair of three": (step(inputs=[["deliver", [[1, 2, 3]]]]), "malformed"),
    "deliver negative seq": (step(inputs=[["deliver", [[1, -2]]]]), "malformed"),
    "deliver not a list": (step(inputs=[["deliver", 7]]), "malformed"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_what_the_kernel_never_sends_is_refused_with_a_reason(case):
    data, reason = BAD[case]
    with pytest.raises(DownError) as e:
        read_down(data)
    assert e.value.reason == reason and reason in AGENT_REJECT_REASONS
    assert str(e.value)


# --- the host refuses steps the kernel could not have sent -----------------------------------


@pytest.fixture
def host(monkeypatch):
    """Robot 1's host for the small test scenario on a session of its own (a missing inbox
    copy is given up on after 0.2 s instead of 10 s)."""
    monkeypatch.setattr(agent_host, "WAIT_TIMEOUT_S", 0.2)
    sc = validate_scenario(scenario_dict(), "<test>")
    with open_session(ZenohConfig()) as session:
        h = AgentHost(sc, 1, session, "host-test")
        yield h
        h.close()


def refused(h: AgentHost, t: float, inputs: list[Input]) -> str:
    with pytest.raises(StepRefused) as e:
        h.step(t, inputs)
    return e.value.reason


def test_the_host_refuses_steps_out_of_its_state_and_applies_nothing(host):
    first = host.step(0.0, [])
    [cell] = [c.cell for c in first.commands if isinstance(c, Cover)]  # its first leg
    other = (cell[0] + 1, cell[1])
    assert first.next == math.inf  # it waits for the kernel
    assert refused(host, 5.0, []) == "inconsistent"  # nothing due before its next event
    assert refused(host, 5.0, [Covered(other, False, 5.0)]) == "inconsistent"
    assert refused(host, 5.0, [Moved(5.0)]) == "inconsistent"  # no move pending
    assert refused(host, 5.0, [Covered(cell, False, 5.0)]) == "inconsistent"  # no part yet
    assert refused(host, 5.0, [Deliver(((2, 0),))]) == "undeliverable"
    part = PartStarted(LegPart("detect", (0.0, 0.0), (5.0, 5.0), 1.0, 7.0), 0.0)  # ends at 7
    assert refused(host, 5.0, [part, Covered(cell, False, 5.0)]) == "inconsistent"
    assert refused(host, 7.0, [part, Covered(cell, False, 6.0)]) == "inconsistent"
    assert refused(host, 7.0, [part, Covered(cell, False, 7.0),
                               Covered(cell, False, 7.0)]) == "inconsistent"
    assert host.env.now == 0.0 and host.body.position() == (0.0, 0.0)  # nothing was applied
    report = host.step(7.0, [part, Covered(cell, False, 7.0)])  # the real one still works
    assert host.env.now == 7.0 and report.error is None
    assert refused(host, 6.0, []) == "stale"
    assert refused(host, 7.0, [part, Covered(cell, False, 7.0)]) == "inconsistent"  # again


class Up:
    """What an agent puts on its up key, kept (a stand-in for the zenoh publisher)."""

    def __init__(self) -> None:
        self.sent: list[dict[str, Any]] = []

    def put(self, data: bytes) -> None:
        self.sent.append(msgpack.unpackb(data))


def test_a_forwarded_step_that_arrives_first_leaves_the_kernels_step_answered(host):
    """A peer forwards the kernel's step with a nonce of its own and it arrives first: the agent
    answers it, then answers the kernel's (same time and inputs) with the same report, instead
    of refusing it as stale (the kernel would lose the robot after 60 s)."""
    from mdcpp_sim.deploy.agent_process import _serve

    first = host.step(0.0, [])
    [(i, j)] = [c.cell for c in first.commands if isinstance(c, Cover)]
    part = ["part", "detect", [0.0, 0.0], [5.0, 5.0], 1.0, 7.0, 0.0]
    covered = ["covered", i, j, False, 7.0]
    kernels = {"kind": "step", "t": 7.0, "nonce": 41, "key": GOOD[1]["key"],
               "inputs": [part, covered]}
    inbox: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    for msg in ({**kernels, "nonce": 99}, kernels, {**kernels, "nonce": 41}, {"kind": "stop"}):
        inbox.put(msgpack.packb(msg))
    up, ignored = Up(), agent_host.Ignored(1)
    welcome = read_down(msgpack.packb(GOOD[1]))
    _serve(host, welcome, up, inbox, threading.Event(), ignored)
    reports = [m for m in up.sent if m["kind"] == "report"]
    assert [m["nonce"] for m in reports] == [99, 41]
    assert reports[0]["report"] == reports[1]["report"]
    assert Report.unpack(reports[1]["report"]).error is None
    assert up.sent[-1] == {"kind": "bye"}
    assert ignored.summary().endswith("duplicate 1")  # the kernel's step a second time


def test_a_step_without_the_welcomes_key_is_ignored_at_once(host):
    """In plain mode a peer that reads nothing can still put on an agent's down key (through a
    zenoh router): a well-formed step far ahead naming a copy never sent made an agent waiting
    on its leg wait for the copy (10 s each, so the kernel lost the robot). Without the key of
    the agent's welcome it is ignored at once, and the kernel's step is answered."""
    from mdcpp_sim.deploy.agent_process import _serve

    first = host.step(0.0, [])
    [(i, j)] = [c.cell for c in first.commands if isinstance(c, Cover)]
    assert first.next == math.inf  # waiting on its leg: any later t fits
    welcome = read_down(msgpack.packb(GOOD[1]))
    forged = [{"kind": "step", "t": 1e7 + n, "nonce": n, "key": key,
               "inputs": [["deliver", [[2, 10**6 + n]]]]}
              for n, key in enumerate(["guess", "k" * 63, "K" * 64])]
    kernels = {"kind": "step", "t": 7.0, "nonce": 41, "key": welcome.key, "inputs": [
        ["part", "detect", [0.0, 0.0], [5.0, 5.0], 1.0, 7.0, 0.0], ["covered", i, j, False, 7.0]]}
    inbox: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    for msg in (*forged, kernels, {"kind": "stop"}):
        inbox.put(msgpack.packb(msg))
    up, ignored = Up(), agent_host.Ignored(1)
    _serve(host, welcome, up, inbox, threading.Event(), ignored)
    assert [m["nonce"] for m in up.sent if m["kind"] == "report"] == [41]
    assert ignored.summary().endswith("unexpected 3")


class ForgingTeam:
    """The default in-process team; after each real step of a robot, forged steps made from it
    are given to that robot's host, and each must be refused."""

    def __init__(self, kernel) -> None:  # noqa: ANN001
        self.inner: LocalTeam = local_team(kernel)  # type: ignore[assignment]
        self.refused: dict[str, int] = dict.fromkeys(AGENT_REJECT_REASONS, 0)
        self.last: dict[int, tuple[float, list[Input]]] = {}

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        reports = self.inner.step(due)
        for robot, (t, inputs) in sorted(due.items()):
            host = self.inner.hosts[robot]
            forged = [(t, inputs), (t, []), (t + 1e6, []), (t, [Covered((-1, 0), False, t)])]
            if not self.refused["undeliverable"]:  # once: it waits WAIT_TIMEOUT_S
                forged.append((t, [Deliver(((robot, 0),))]))
            if robot in self.last and self.last[robot][0] < t:
                forged.append(self.last[robot])
            for ft, finputs in forged:
                with pytest.raises(StepRefused) as e:
                    host.step(ft, finputs)
                self.refused[e.value.reason] += 1
            self.last[robot] = (t, inputs)
        return reports

    def failures(self) -> list[tuple[int, str]]:
        return self.inner.failures()

    def rejected(self) -> dict[str, int]:
        return self.inner.rejected()

    def close(self) -> None:
        self.inner.close()


@pytest.mark.parametrize("seed", [7, 8])
def test_forged_steps_after_every_real_step_change_nothing(seed, monkeypatch):
    """paper_fig3 (mdcpp): after every real step of every robot, forged ones (a replay, the
    same time with nothing due, far ahead, a cell it does not cover, the step before, and once
    a copy that does not exist); each is refused and the result is the undisturbed run's."""
    monkeypatch.setattr(agent_host, "WAIT_TIMEOUT_S", 2.0)  # the real copies arrive in ms
    sc = load_scenario(FIG3, seed=seed)
    with Simulation(sc) as sim:
        plain = sim.run().result
    teams: list[ForgingTeam] = []
    with Simulation(sc, team=lambda k: teams.append(ForgingTeam(k)) or teams[0]) as sim:
        forged = sim.run().result
    assert forged == plain and plain["completed"]
    counts = teams[0].refused
    assert counts["stale"] > 0 and counts["inconsistent"] > 0 and counts["undeliverable"] > 0


class BackdatingTeam(ForgingTeam):
    """A team whose robot 2 once reports its next event before the step it answers (a host
    with a valid identity that lies): the kernel must fail the run cleanly, not step back."""

    backdated = False

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        reports = self.inner.step(due)
        if 2 in reports and due[2][0] > 10.0 and not self.backdated:
            self.backdated = True
            r = reports[2]
            reports[2] = Report(r.commands, r.sent, due[2][0] - 5.0, r.error)
        return reports


def test_a_report_of_a_next_event_in_the_past_fails_the_run_cleanly():
    sc = load_scenario(FIG3, seed=7)
    with Simulation(sc, team=lambda k: BackdatingTeam(k)) as sim:
        with pytest.raises(RunError, match=r"robot 2's host reported its next event at t=.* "
                                           r"before the step at t="):
            sim.run()


def test_junk_on_the_inbox_is_counted_and_never_delivered(host):
    """Bytes that are not an envelope, envelopes from a robot not in the team, from the robot
    itself, or for another robot: none is handed to the agent; a real copy still is."""
    keys = KeySpace("host-test")
    junk = [b"\xc1", os.urandom(32), pack(9, None, 0, 0.0, "x", {}), pack(1, None, 0, 0.0, "x", {}),
            pack(2, 3, 0, 0.0, "x", {})]
    host.step(0.0, [])
    with open_session(ZenohConfig(connect=listen_endpoints(host.session))) as stranger:
        for payload in junk:
            stranger.put(keys.inbox(1), payload)
        stranger.put(keys.inbox(1), pack(2, 1, 0, 0.0, "hello", {"a": 1}))
        host.radio.gather([[2, 0]], 0.0)  # waits for the real one, past the junk before it
    assert host.ignored.counts["inbox"] == len(junk)
    got = host.radio.receive()
    host.radio.deliver_due([[2, 0]])
    assert got.triggered and got.value.kind == "hello" and got.value.src == 2


# --- real agent processes under attack -------------------------------------------------------

SEED = ("--seed", "7")


class Attacker:
    """A zenoh session connected to the kernel (it reads robot 1's steps there) that also
    listens: robot 1's agent connects to it, so what it puts on robot 1's down key and inbox
    reaches the agent. Each time robot 1 reports a step, it sends the next attack from
    ``attacks`` (functions of the last step seen), from a thread of its own."""

    def __init__(self, kernel_endpoint: str, run_id: str, attacks: list) -> None:
        self.keys = KeySpace(run_id)
        self.session = open_session(ZenohConfig(connect=[kernel_endpoint]))
        self.endpoint = next(e for e in listen_endpoints(self.session)
                             if e.startswith("tcp/127.0.0.1:"))
        self.attacks = attacks
        self.sent = 0
        self.steps: list[dict[str, Any]] = []
        self.token: str | None = None
        self._mine: set[bytes] = set()
        self._work: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        self._subs = [self.session.declare_subscriber(self.keys.host_down(1), self._down),
                      self.session.declare_subscriber(self.keys.host_up(1), self._up)]

    def _down(self, sample) -> None:  # noqa: ANN001
        data = sample.payload.to_bytes()
        if data in self._mine:  # the session receives its own puts too
            return
        msg = msgpack.unpackb(data)
        if msg.get("kind") == "step":
            self.steps.append(msg)

    def _up(self, sample) -> None:  # noqa: ANN001
        msg = msgpack.unpackb(sample.payload.to_bytes())
        if msg.get("kind") == "join" and self.token is None:
            self.token = msg["token"]
            self._work.put("join")
        elif msg.get("kind") == "report":
            self._work.put("report")

    def _run(self) -> None:
        while (what := self._work.get()) is not None:
            for attack in self.attacks:
                for key, payload in attack(self, what):
                    self._mine.add(payload)
                    self.session.put(key, payload)
                    self.sent += 1
            self.attacks = self.attacks[1:] + self.attacks[:1]  # the next one leads next time

    def close(self) -> None:
        """Stop attacking and leave (again: nothing)."""
        if self._thread.is_alive():
            self._work.put(None)
            self._thread.join(timeout=30)
        if not self.session.is_closed():
            self.session.close()


def on_report(make):  # noqa: ANN001, ANN201
    """An attack sent only when robot 1 has just answered a step (``make(attacker, step)``)."""
    def attack(a: Attacker, what: str):  # noqa: ANN202
        return make(a, a.steps[-1]) if what == "report" and a.steps else []
    return attack


def down(a: Attacker, msg: Any, raw: bool = False) -> tuple[str, bytes]:
    return a.keys.host_down(1), msg if raw else msgpack.packb(msg)


STEP_ATTACKS = [
    on_report(lambda a, s: [down(a, b"\xc1", raw=True), down(a, os.urandom(48), raw=True),
                            down(a, [1, 2, 3]), down(a, {"kind": "explode"})]),
    on_report(lambda a, s: [down(a, {**s, "t": "soon"}), down(a, {**s, "t": -1.0}),
                            down(a, {**s, "nonce": None}), down(a, {**s, "inputs": 5}),
                            down(a, {**s, "inputs": [["covered", "a", 1, True, 0.0]]}),
                            down(a, {**s, "inputs": [["zzz"]]})]),
    on_report(lambda a, s: [down(a, s)]),  # the step again, as sent: a duplicate
    on_report(lambda a, s: [down(a, {**s, "nonce": s["nonce"] ^ 2, "t": s["t"] + 1e6}),
                            down(a, {**s, "nonce": s["nonce"] ^ 3,
                                     "inputs": [["covered", 0, 0, False, s["t"]]]})]),
    on_report(lambda a, s: [down(a, {**a.steps[0], "nonce": 12345})] if s["t"] > 0 else []),
    on_report(lambda a, s: [(a.keys.inbox(1), b"\xc1"),
                            (a.keys.inbox(1), pack(9, None, 0, s["t"], "x", {})),
                            (a.keys.inbox(1), pack(2, 3, 0, s["t"], "x", {}))]),
    on_report(lambda a, s: [down(a, {"kind": "welcome", "scenario": {"name": 1},
                                     "token": a.token or "", "key": s["key"]}),
                            down(a, {"kind": "refuse", "why": "go away", "token": "another"})]),
]


def join_attack(a: Attacker, what: str) -> list[tuple[str, bytes]]:
    """Answers robot 1's join at once with welcomes it cannot use (racing the kernel)."""
    if what != "join":
        return []
    return [down(a, {"kind": "welcome", "scenario": 12, "token": a.token, "key": "k"}),
            down(a, {"kind": "welcome", "scenario": {"grid": "x"}, "token": a.token, "key": "k"}),
            down(a, {"kind": "step", "t": 5.0, "nonce": 1, "key": "k", "inputs": []})]  # t > 0


@pytest.mark.processes
def test_an_attacked_agent_process_keeps_the_undisturbed_result(tmp_path):
    """A real run with four ``mdcpp agent`` processes; robot 1's agent is attacked on its down
    key and inbox at every step it answers (garbage, wrong shapes, a duplicate, forged steps
    far ahead and of a cell it does not cover, a replay of the first step, junk copies, a
    second welcome) and at its join. The result is the undisturbed in-process run's (but for
    the kernel's count of the answers to the attacker's copies it rejected), and robot 1's
    agent says what it ignored. Not attacked here: a step forged with the welcome's key at the
    time of the kernel's next one, which a peer that reads the kernel plane can send in plain
    mode and which no agent can tell from the kernel's (docs/agents.md, "What plain mode
    protects")."""
    ref = reference(tmp_path, "ref", *SEED)
    run_id, out = "agent-attack", tmp_path / "attacked"
    kernel = start_external(out, run_id, *SEED)
    attacker = Attacker(kernel.endpoint, run_id, [join_attack, *STEP_ATTACKS])
    first = start_agents(kernel.endpoint, run_id, ids=(1,),
                         extra=("--connect", attacker.endpoint))
    others = start_agents(kernel.endpoint, run_id, ids=(2, 3, 4))
    agents = first + others
    try:
        err = kernel.finish(timeout=180)
        attacker.close()  # the run is over: nothing is left to attack
        # an upper bound, not a timing check: the attacked agent may still be draining junk
        codes = [a.wait(timeout=90) for a in agents]
        agent_err = first[0].stderr.read()
        assert kernel.proc.returncode == 0, err + agent_err
        assert codes == [0, 0, 0, 0], agent_err
    finally:
        attacker.close()
        stop_all([kernel.proc, *agents])
    # the same result; only the kernel's tally of reports it rejected may differ: robot 1
    # answers the attacker's copies of its last step (docs/agents.md) and the kernel counts
    # those answers as not for its step
    got, want = json.loads((out / "result.json").read_bytes()), json.loads(ref)
    rejected = got["kernel"].pop("rejected")
    assert {k: n for k, n in rejected.items() if k != "unexpected"} == dict.fromkeys(
        ("duplicate", "malformed", "unknown_robot"), 0)
    want["kernel"].pop("rejected")
    assert got == want
    assert attacker.sent > 100
    assert "Traceback" not in agent_err
    summary = next(line for line in agent_err.splitlines() if " ignored " in line
                   and line.startswith("mdcpp agent: robot 1 ignored"))
    counts = {r: int(n) for r, n in (p.split() for p in summary.split(": ", 2)[2].split(", "))}
    for reason in ("malformed", "unexpected", "duplicate", "stale", "inconsistent", "inbox"):
        assert counts.get(reason, 0) > 0, (reason, summary)
    warnings = [line for line in agent_err.splitlines() if "ignored a message" in line]
    assert len(warnings) == len(counts)  # one line per reason, however many messages


@pytest.mark.processes
def test_an_agent_that_gets_only_unusable_welcomes_says_why(tmp_path):
    """A stranger that plays the kernel and welcomes every join with a scenario that does not
    validate: the agent keeps asking, and at its join timeout exits 1 with the reason."""
    import subprocess
    import sys

    with open_session(ZenohConfig()) as fake:
        keys = KeySpace("fake")

        def on_up(sample) -> None:  # noqa: ANN001
            msg = msgpack.unpackb(sample.payload.to_bytes())
            if msg.get("kind") == "join":
                fake.put(keys.host_down(1), msgpack.packb(
                    {"kind": "welcome", "scenario": {"grid": 5}, "token": msg["token"],
                     "key": "k"}))

        sub = fake.declare_subscriber(keys.host_up(1), on_up)  # noqa: F841
        endpoint = listen_endpoints(fake)[0]
        proc = subprocess.run(
            [sys.executable, "-m", "mdcpp_sim.cli", "agent", "--id", "1", "--run", "fake",
             "--connect", endpoint, "--join-timeout", "2", "--insecure"],
            capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "mdcpp agent: error: cannot start robot 1: <scenario from the kernel>: " in proc.stderr
    assert "ignored a message (malformed): a welcome with a scenario this agent cannot run" \
        in proc.stderr
