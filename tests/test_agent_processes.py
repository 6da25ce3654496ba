"""Robot agents as separate processes: same result as in-process, failures noticed, runs apart.

These tests start real OS processes (``python -m mdcpp_sim.cli ...``) that talk over zenoh on
loopback, or across network namespaces the test makes itself. A kernel listens on a port the OS
assigns (``tcp/127.0.0.1:0``) and the test reads the endpoint back from the kernel's own
announcement; the test waits for events (a line, a zenoh sample), never for an amount of time.
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import msgpack
import pytest

from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.zenoh_session import listen_endpoints, open_session
from mdcpp_sim.deploy.agent_process import agent_zenoh_config
from mdcpp_sim.output.replay import read_trace
from mdcpp_sim.scenario import ZenohConfig

pytestmark = pytest.mark.processes

ROOT = Path(__file__).resolve().parents[1]
FIG3 = str(ROOT / "scenarios" / "paper_fig3.yaml")
LOSSY = ["--set", "comm.loss={model: bernoulli, p: 0.2}",
         "--set", "comm.latency={model: exponential, min: 0.01, mean: 0.2}"]


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "mdcpp_sim.cli", *args]


def run(args: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(cli(*args), capture_output=True, text=True, timeout=timeout)


def reference(tmp_path: Path, name: str, *args: str) -> bytes:
    out = tmp_path / name
    proc = run(["run", FIG3, "--out", str(out), "--no-figures", *args])
    assert proc.returncode == 0, proc.stderr
    return (out / "result.json").read_bytes()


@pytest.mark.parametrize(("seed", "extra"), [
    ("1", []), ("2", []),
    ("3", ["--set", "comm.range=80", "--set", "algorithm.idle=seek"]),
    # defaults chosen from the scenario (failures: reclaim, idle: rendezvous), not deployment
    ("4", ["--set", "algorithm={name: mdcpp}", "--set", "comm.range=120",
           "--set", "events=[{t: 800, robot: 2, do: fail}]"]),
    # a paused robot stands still: a part of speed 0 reaches its host like any other
    ("5", ["--set", "events=[{t: 300, robot: 2, do: pause, until: 600}]"]),
])
def test_spawned_agents_give_the_in_process_result(seed, extra, tmp_path):
    inproc = reference(tmp_path, "in", "--seed", seed, *LOSSY, *extra)
    spawned = reference(tmp_path, "sp", "--seed", seed, *LOSSY, *extra, "--agents", "spawn")
    assert spawned == inproc
    r = json.loads(spawned)
    assert r["completed"] and r["messages"]["dropped"]["loss"] > 0
    assert sorted(p.name for p in (tmp_path / "sp").glob("agent-*.log")) == [
        f"agent-{k}.log" for k in (1, 2, 3, 4)]


class Lines:
    """A stream read line by line on a thread of its own, so that a test can wait for a line."""

    def __init__(self, stream: IO[str]) -> None:
        self._lines: list[str] = []
        self._queue: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            self._lines.append(line)
            self._queue.put(line)
        self._queue.put(None)

    def wait_for(self, pattern: str, timeout: float) -> re.Match:
        """The first line from now on that matches ``pattern``; fails at the stream's end."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self._queue.get(timeout=max(deadline - time.monotonic(), 0))
            except queue.Empty:
                raise AssertionError(f"no line matching {pattern!r} in {timeout:g} s; "
                                     f"so far: {''.join(self._lines)}") from None
            if line is None:
                raise AssertionError(f"the stream ended before a line matching {pattern!r}: "
                                     f"{''.join(self._lines)}")
            if m := re.search(pattern, line):
                return m

    def text(self, timeout: float = 30) -> str:
        """Everything read, once the stream has ended."""
        self._thread.join(timeout)
        assert not self._thread.is_alive(), "the stream did not end"
        return "".join(self._lines)


@dataclass
class Kernel:
    """An ``mdcpp run --agents external`` process and the endpoint it announced."""

    proc: subprocess.Popen
    stderr: Lines
    endpoint: str

    def finish(self, timeout: float = 120) -> str:
        """Wait for the kernel to exit; its stderr."""
        self.proc.wait(timeout=timeout)
        return self.stderr.text()


def start_external(out: Path, run_id: str, *extra: str) -> Kernel:
    """A kernel listening on a port the OS assigns; its endpoint as the kernel announces it."""
    proc = subprocess.Popen(
        cli("run", FIG3, "--agents", "external", "--insecure", "--listen", "tcp/127.0.0.1:0",
            "--run", run_id, "--out", str(out), "--no-figures", *extra),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stderr = Lines(proc.stderr)
    return Kernel(proc, stderr, announced(stderr, run_id)[0])


def announced(stderr: Lines, run_id: str) -> list[str]:
    """The endpoints a kernel says it waits on (``mdcpp: run R waiting for agents ... on E``)."""
    m = stderr.wait_for(rf"run {run_id} waiting for agents [\d, ]+ on (\S+(?:, \S+)*); ", 60)
    return m.group(1).split(", ")


def start_agents(endpoint: str, run_id: str, ids=(1, 2, 3, 4),
                 extra: tuple[str, ...] = ()) -> list[subprocess.Popen]:
    return [subprocess.Popen(cli("agent", "--scenario", FIG3, "--id", str(k),
                                 "--connect", endpoint, "--run", run_id, "--insecure", *extra),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for k in ids]


class StepWatch:
    """A zenoh subscriber on the kernel's step messages to one robot's agent.

    ``reached`` is set when the kernel sends that agent a step at simulated time ``after`` or
    later: the run is under way, that agent is in it, and the run has not ended.
    """

    def __init__(self, endpoint: str, run_id: str, robot_id: int, after: float) -> None:
        self.reached = threading.Event()
        self.t: float | None = None
        self._after = after
        self.session = open_session(agent_zenoh_config(ZenohConfig(), [endpoint]))
        self._sub = self.session.declare_subscriber(KeySpace(run_id).host_down(robot_id),
                                                    self._on_sample)

    def _on_sample(self, sample) -> None:  # noqa: ANN001
        msg = msgpack.unpackb(sample.payload.to_bytes())
        if msg.get("kind") == "step" and msg["t"] >= self._after and not self.reached.is_set():
            self.t = msg["t"]
            self.reached.set()

    def close(self) -> None:
        self.session.close()


def stop_all(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.kill()
        p.wait(timeout=10)


# paper_fig3 seed 7 covers every cell at t = 2677.9 s; robot 3 is lost well before that.
LOST_AFTER = 100.0


@pytest.mark.parametrize("how", ["kill", "freeze"])
def test_a_lost_agent_is_recorded_and_the_run_ends(how, tmp_path):
    run_id, out = f"lost-{how}", tmp_path / "o"
    lease = tmp_path / "lease.json5"  # the agents' link lease: a frozen agent is lost in ~1 s
    lease.write_text("{ transport: { link: { tx: { lease: 1000 } } } }\n")
    kernel = start_external(out, run_id, "--set", "comm.zenoh.lease_ms=1000")
    watch = StepWatch(kernel.endpoint, run_id, 3, after=LOST_AFTER)
    agents = start_agents(kernel.endpoint, run_id, extra=("--zenoh-config", str(lease)))
    try:
        # the run is under way (t >= 100 s of its 2677.9 s): the signal lands mid-run, which
        # the failure's time below confirms
        assert watch.reached.wait(timeout=60), "the kernel never stepped robot 3 that far"
        t0 = time.monotonic()
        agents[2].send_signal(signal.SIGKILL if how == "kill" else signal.SIGSTOP)
        err = kernel.finish(timeout=60)
        noticed = time.monotonic() - t0
        assert kernel.proc.returncode == 1, err
        r = json.loads((out / "result.json").read_text())
        assert r["completed"] is False
        assert [f["robot"] for f in r["failures"]] == [3]
        assert "liveliness token gone" in r["failures"][0]["reason"]
        assert r["reason"].startswith(f"robot 3 failed at t={r['failures'][0]['t']:g} s")
        assert watch.t <= r["failures"][0]["t"] < 2677.9
        assert noticed < 30  # within the lease (1 s) and its slack, not a hang
        for k in (0, 1, 3):  # the others are told to stop and exit cleanly
            assert agents[k].wait(timeout=15) == 0
    finally:
        watch.close()
        stop_all([kernel.proc, *agents])
    assert_same_as_a_fail_event(r, out, tmp_path, (), returncode=1)


@pytest.mark.slow
def test_with_reclaim_a_killed_agent_is_a_failure_the_team_recovers_from(tmp_path):
    """``algorithm.failures: reclaim``: SIGKILL one spawned agent mid-run; the others presume it
    dead and take over its cells, the run completes, and its result equals the in-process run
    with a ``fail`` event at the simulated time the kernel noticed the loss."""
    run_id, out = "lost-reclaim", tmp_path / "o"
    reclaim = ("--set", "algorithm.failures=reclaim")
    kernel = start_external(out, run_id, "--set", "comm.zenoh.lease_ms=1000", *reclaim)
    watch = StepWatch(kernel.endpoint, run_id, 3, after=LOST_AFTER)
    agents = start_agents(kernel.endpoint, run_id)
    try:
        assert watch.reached.wait(timeout=60), "the kernel never stepped robot 3 that far"
        agents[2].send_signal(signal.SIGKILL)
        err = kernel.finish(timeout=120)
        assert kernel.proc.returncode == 0, err
        r = json.loads((out / "result.json").read_text())
        assert r["completed"] is True and r["cells_covered"] == 400
        assert [f["robot"] for f in r["failures"]] == [3]
        assert watch.t <= r["failures"][0]["t"] + 1e-6 < r["coverage_time_s"]  # 9 decimals
        section = r["algorithm"]
        assert {p["robot"] for p in section["presumptions"]} == {3} and section["reclaimed"]
        for k in (0, 1, 3):
            assert agents[k].wait(timeout=15) == 0
    finally:
        watch.close()
        stop_all([kernel.proc, *agents])
    assert_same_as_a_fail_event(r, out, tmp_path, reclaim, returncode=0)


def assert_same_as_a_fail_event(r: dict, out: Path, tmp_path: Path, args: tuple[str, ...],
                                returncode: int) -> None:
    """The loss in run ``out`` (result ``r``) is robot 3's failure at the simulated time the
    kernel noticed it (exactly, from the trace): the same run in-process with a fail event then
    gives the same result, but for the failure's reason (and the scenario's events)."""
    at = next(e["t"] for e in read_trace(out / "trace.jsonl") if e["type"] == "failed")
    same = tmp_path / "event"
    proc = run(["run", FIG3, "--out", str(same), "--no-figures", *args,
                "--set", f"events=[{{t: {at!r}, robot: 3, do: fail}}]"])
    assert proc.returncode == returncode, proc.stderr
    e = json.loads((same / "result.json").read_text())
    for x in (r, e):
        if returncode:  # an incomplete run's reason names how the robot was lost
            x.pop("reason")
        x["failures"][0].pop("reason"), x["config"].pop("events", None)
    assert e == r


@pytest.mark.parametrize("how", ["kill", "freeze"])
def test_agents_leave_when_the_kernel_is_lost_even_with_another_peer(how, tmp_path):
    """The kernel dies or freezes mid-run while robot 1's agent is also connected to a bystander
    peer (so its session is never alone): every agent notices the kernel's presence token go,
    says it lost the kernel and exits 1."""
    run_id = f"kernel-{how}"
    lease = tmp_path / "lease.json5"  # the links' lease: a frozen kernel is dropped in ~1 s
    lease.write_text("{ transport: { link: { tx: { lease: 1000 } } } }\n")
    kernel = start_external(tmp_path / "o", run_id, "--set", "comm.zenoh.lease_ms=1000")
    watch = StepWatch(kernel.endpoint, run_id, 1, after=LOST_AFTER)
    with open_session(ZenohConfig(listen=["tcp/127.0.0.1:0"])) as bystander:
        agents = start_agents(kernel.endpoint, run_id, ids=(1,), extra=(
            "--zenoh-config", str(lease), "--connect", listen_endpoints(bystander)[0]))
        agents += start_agents(kernel.endpoint, run_id, ids=(2, 3, 4),
                               extra=("--zenoh-config", str(lease)))
        try:
            assert watch.reached.wait(timeout=60), "the kernel never stepped robot 1 that far"
            assert bystander.info.peers_zid(), "robot 1's agent is not connected to the bystander"
            kernel.proc.send_signal(signal.SIGKILL if how == "kill" else signal.SIGSTOP)
            # an upper bound, not a timing check: without the token an agent waited for ever
            codes = [a.wait(timeout=60) for a in agents]
            errs = [a.stderr.read() for a in agents]
            assert codes == [1, 1, 1, 1], errs
            for k, err in enumerate(errs, start=1):
                assert f"robot {k}: lost the kernel" in err, err
                assert "Traceback" not in err, err
        finally:
            watch.close()
            stop_all([kernel.proc, *agents])


def test_join_timeout_names_the_missing_agents(tmp_path):
    kernel = start_external(tmp_path / "o", "nobody", "--join-timeout", "1")
    try:
        err = kernel.finish(timeout=60)
        assert kernel.proc.returncode == 1
        assert "agents for robots 1, 2, 3, 4 did not join within 1 s" in err
        assert f"--connect {kernel.endpoint} --run nobody" in err
    finally:
        stop_all([kernel.proc])


@pytest.mark.parametrize("how", ["kill", "freeze"])
def test_an_agent_that_leaves_while_the_team_joins_ends_the_wait_at_once(how, tmp_path):
    """Robot 1's agent joins, then leaves before robots 2-4 come (it is killed, or the kernel
    freezes and the agent gives it up): the kernel fails with why, not after its join timeout;
    a joined robot cannot join again, so waiting on could only end in that timeout."""
    run_id = f"left-{how}"
    lease = tmp_path / "lease.json5"  # the links' lease: a frozen kernel is dropped in ~1 s
    lease.write_text("{ transport: { link: { tx: { lease: 1000 } } } }\n")
    kernel = start_external(tmp_path / "o", run_id, "--join-timeout", "600",
                            "--set", "comm.zenoh.lease_ms=1000")
    welcomed = threading.Event()
    with open_session(agent_zenoh_config(ZenohConfig(), [kernel.endpoint])) as watch:
        watch.declare_subscriber(KeySpace(run_id).host_down(1), lambda sample: (
            msgpack.unpackb(sample.payload.to_bytes()).get("kind") == "welcome"
            and welcomed.set()))
        agents = start_agents(kernel.endpoint, run_id, ids=(1,),
                              extra=("--zenoh-config", str(lease)))
        try:
            assert welcomed.wait(timeout=60), "robot 1's agent was never welcomed"
            if how == "kill":
                agents[0].kill()
            else:
                kernel.proc.send_signal(signal.SIGSTOP)
                assert agents[0].wait(timeout=60) == 1  # it gave the frozen kernel up
                kernel.proc.send_signal(signal.SIGCONT)
            # an upper bound, not a timing check: the join timeout is 600 s
            err = kernel.finish(timeout=60)
            assert kernel.proc.returncode == 1, err
            assert ("mdcpp: error: the agent for robot 1 left before the team was ready: its agent "
                    "process was lost (liveliness token gone)") in err
            assert "Traceback" not in err
        finally:
            stop_all([kernel.proc, *agents])


def test_an_agent_whose_kernel_leaves_before_welcoming_it_gives_up_at_once(tmp_path):
    """A stand-in kernel declares the presence token and hears the agent's joins but never
    welcomes it, then closes (as a kernel frozen or killed between its welcome and the agent's
    receipt): the agent exits 1 with the kernel lost, not after its 600 s join timeout."""
    run_id = "gone-while-joining"
    keys = KeySpace(run_id)
    joined = threading.Event()
    stand_in = open_session(ZenohConfig(listen=["tcp/127.0.0.1:0"]))
    try:
        token = stand_in.liveliness().declare_token(keys.kernel_present)  # noqa: F841
        stand_in.declare_subscriber(keys.host_up(1), lambda sample: (
            msgpack.unpackb(sample.payload.to_bytes()).get("kind") == "join" and joined.set()))
        [agent] = start_agents(listen_endpoints(stand_in)[0], run_id, ids=(1,),
                               extra=("--join-timeout", "600"))
        try:
            assert joined.wait(timeout=60), "the agent never said join"
            stand_in.close()
            # an upper bound, not a timing check: the join timeout is 600 s
            assert agent.wait(timeout=60) == 1
            err = agent.stderr.read()
            assert f"robot 1: lost the kernel while joining run {run_id}" in err, err
            assert "Traceback" not in err, err
        finally:
            stop_all([agent])
    finally:
        stand_in.close()


def test_a_second_agent_for_one_robot_is_refused(tmp_path):
    run_id, out = "dup", tmp_path / "o"
    kernel = start_external(out, run_id)
    agents = start_agents(kernel.endpoint, run_id, ids=(1, 2, 2, 3, 4))
    try:
        err = kernel.finish(timeout=120)
        assert kernel.proc.returncode == 0, err
        codes = sorted(a.wait(timeout=30) for a in agents)
        assert codes == [0, 0, 0, 0, 2]
        refused = next(a for a in agents if a.returncode == 2)
        assert "the kernel refused robot 2: robot 2 already has an agent" in refused.stderr.read()
    finally:
        stop_all([kernel.proc, *agents])


def test_two_runs_on_the_same_endpoint_do_not_disturb_each_other(tmp_path):
    ref_a = reference(tmp_path, "ref-a", "--seed", "5", *LOSSY)
    ref_b = reference(tmp_path, "ref-b", "--seed", "6")
    kernel_a = start_external(tmp_path / "a", "run-a", "--seed", "5", *LOSSY)
    agents_a = start_agents(kernel_a.endpoint, "run-a")
    # run B's kernel joins run A's zenoh endpoint; its agents are its own subprocesses
    kernel_b = subprocess.Popen(
        cli("run", FIG3, "--seed", "6", "--agents", "spawn", "--insecure", "--run", "run-b",
            "--no-figures",
            "--out", str(tmp_path / "b"), "--set", f"comm.zenoh.connect=[{kernel_a.endpoint}]"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        err = kernel_a.finish(timeout=120)
        assert kernel_a.proc.returncode == 0, err
        _, err = kernel_b.communicate(timeout=120)
        assert kernel_b.returncode == 0, err
        assert (tmp_path / "a" / "result.json").read_bytes() == ref_a
        assert (tmp_path / "b" / "result.json").read_bytes() == ref_b
    finally:
        stop_all([kernel_a.proc, kernel_b, *agents_a])


# --- across network namespaces ---------------------------------------------------------------

NETNS_OK = sys.platform == "linux" and os.geteuid() == 0 and shutil.which("ip") is not None


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True, timeout=30)


@pytest.mark.skipif(not NETNS_OK, reason="needs root and iproute2 (CI runs as root)")
@pytest.mark.parametrize("link", ["tcp", "tls"])
def test_kernel_and_agents_in_separate_network_namespaces(link, tmp_path):
    """The kernel in one namespace, two agents in each of two others, joined by veth pairs with
    addresses from the benchmarking range 198.18.0.0/15 that exist only inside them; real TCP,
    plain or in secure LAN mode (mutual TLS, certificates naming the kernel's two addresses)."""
    secure: list[str] = ["--insecure"]
    if link == "tls":
        certs = tmp_path / "certs"
        made_certs = run(["certs", str(certs), "--robots", "1,2,3,4",
                          "--hosts", "198.18.0.1,198.18.0.5"])
        assert made_certs.returncode == 0, made_certs.stderr
        secure = ["--tls", str(certs)]
    tag = uuid.uuid4().hex[:6]
    nk, na, nb = f"mdk{tag}", f"mda{tag}", f"mdb{tag}"
    ref = reference(tmp_path, "ref", "--seed", "4", *LOSSY)
    made: list[str] = []
    try:
        for ns in (nk, na, nb):
            sh("ip", "netns", "add", ns)
            made.append(ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
        for n, (ns, k_addr, a_addr) in enumerate(((na, "198.18.0.1", "198.18.0.2"),
                                                  (nb, "198.18.0.5", "198.18.0.6"))):
            k_if, a_if = f"k{n}{tag}", f"a{n}{tag}"
            sh("ip", "link", "add", k_if, "netns", nk, "type", "veth", "peer", "name", a_if,
               "netns", ns)
            sh("ip", "-n", nk, "addr", "add", f"{k_addr}/30", "dev", k_if)
            sh("ip", "-n", ns, "addr", "add", f"{a_addr}/30", "dev", a_if)
            sh("ip", "-n", nk, "link", "set", k_if, "up")
            sh("ip", "-n", ns, "link", "set", a_if, "up")
        out = tmp_path / "ns"
        kernel = subprocess.Popen(
            ["ip", "netns", "exec", nk, *cli(
                "run", FIG3, "--seed", "4", *LOSSY, "--agents", "external", "--run", "netns",
                "--listen", f"{link}/198.18.0.1:0", "--listen", f"{link}/198.18.0.5:0",
                "--out", str(out), "--no-figures", *secure)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        stderr = Lines(kernel.stderr)
        endpoints = announced(stderr, "netns")
        agents = []
        for ns, addr, ids in ((na, "198.18.0.1", (1, 2)), (nb, "198.18.0.5", (3, 4))):
            endpoint = next(e for e in endpoints if e.startswith(f"{link}/{addr}:"))
            for k in ids:
                agents.append(subprocess.Popen(
                    ["ip", "netns", "exec", ns, *cli(
                        "agent", "--scenario", FIG3, "--id", str(k),
                        "--connect", endpoint, "--run", "netns", *secure)],
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        try:
            kernel.wait(timeout=120)
            assert kernel.returncode == 0, stderr.text()
            assert (out / "result.json").read_bytes() == ref
            assert all(a.wait(timeout=15) == 0 for a in agents)
        finally:
            stop_all([kernel, *agents])
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def test_a_zenoh_config_file_is_passed_through(tmp_path):
    conf = tmp_path / "zenoh.json5"
    conf.write_text('{ mode: "peer", transport: { link: { tx: { lease: 3000 } } } }\n')
    plain = reference(tmp_path, "plain", "--seed", "8")
    configured = reference(tmp_path, "conf", "--seed", "8", "--agents", "spawn",
                           "--zenoh-config", str(conf))
    assert configured == plain
    timing = json.loads((tmp_path / "conf" / "timing.json").read_text())
    assert timing["zenoh"]["config_file"] == str(conf)
    bad = run(["run", FIG3, "--zenoh-config", str(tmp_path / "missing.json5")])
    assert bad.returncode == 2 and "missing.json5: no such file" in bad.stderr


def test_an_agent_for_a_robot_not_in_the_team_is_refused(tmp_path):
    run_id = "stranger"
    kernel = start_external(tmp_path / "o", run_id, "--join-timeout", "20")
    stranger = start_agents(kernel.endpoint, run_id, ids=(9,))[0]
    try:
        _, err = stranger.communicate(timeout=30)
        assert stranger.returncode == 2
        assert "robot 9 is not in this run's team (1, 2, 3, 4)" in err
    finally:
        stop_all([kernel.proc, stranger])
