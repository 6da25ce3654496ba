"""Robot agents as separate processes: same result as in-process, failures noticed, runs apart.

These tests start real OS processes (``python -m mdcpp_sim.cli ...``) that talk over zenoh on
loopback, or across network namespaces the test makes itself.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIG3 = str(ROOT / "scenarios" / "paper_fig3.yaml")
LOSSY = ["--set", "comm.loss={model: bernoulli, p: 0.2}",
         "--set", "comm.latency={model: exponential, min: 0.01, mean: 0.2}"]


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "mdcpp_sim.cli", *args]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
])
def test_spawned_agents_give_the_in_process_result(seed, extra, tmp_path):
    inproc = reference(tmp_path, "in", "--seed", seed, *LOSSY, *extra)
    spawned = reference(tmp_path, "sp", "--seed", seed, *LOSSY, *extra, "--agents", "spawn")
    assert spawned == inproc
    r = json.loads(spawned)
    assert r["completed"] and r["messages"]["dropped"]["loss"] > 0
    assert sorted(p.name for p in (tmp_path / "sp").glob("agent-*.log")) == [
        f"agent-{k}.log" for k in (1, 2, 3, 4)]


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def start_external(out: Path, port: int, run_id: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        cli("run", FIG3, "--agents", "external", "--listen", f"tcp/127.0.0.1:{port}",
            "--run", run_id, "--out", str(out), "--no-figures", *extra),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def start_agents(port: int, run_id: str, ids=(1, 2, 3, 4), prefix=()) -> list[subprocess.Popen]:
    return [subprocess.Popen([*prefix, *cli("agent", "--scenario", FIG3, "--id", str(k),
                                            "--connect", f"tcp/127.0.0.1:{port}",
                                            "--run", run_id)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for k in ids]


def stop_all(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.kill()
        p.wait(timeout=10)


@pytest.mark.parametrize("how", ["kill", "freeze"])
def test_a_lost_agent_is_recorded_and_the_run_ends(how, tmp_path):
    port, run_id, out = free_port(), f"lost-{how}", tmp_path / "o"
    kernel = start_external(out, port, run_id, "--set", "comm.zenoh.lease_ms=1000")
    agents = start_agents(port, run_id)
    try:
        trace = out / "trace.jsonl.part"
        wait_for(lambda: trace.exists() and trace.stat().st_size > 60_000, 60, "the run to start")
        t0 = time.monotonic()
        agents[2].send_signal(signal.SIGKILL if how == "kill" else signal.SIGSTOP)
        _, err = kernel.communicate(timeout=60)
        noticed = time.monotonic() - t0
        assert kernel.returncode == 1, err
        r = json.loads((out / "result.json").read_text())
        assert r["completed"] is False
        assert [f["robot"] for f in r["failures"]] == [3]
        assert "liveliness token gone" in r["failures"][0]["reason"]
        assert r["reason"].startswith(f"robot 3 failed at t={r['failures'][0]['t']:g} s")
        assert 0 < r["failures"][0]["t"] < 2700
        assert noticed < 30  # within the lease (1 s) and its slack, not a hang
        for k in (0, 1, 3):  # the others are told to stop and exit cleanly
            assert agents[k].wait(timeout=15) == 0
    finally:
        stop_all([kernel, *agents])


def test_join_timeout_names_the_missing_agents(tmp_path):
    port = free_port()
    proc = subprocess.run(
        cli("run", FIG3, "--agents", "external", "--listen", f"tcp/127.0.0.1:{port}",
            "--run", "nobody", "--join-timeout", "1", "--out", str(tmp_path / "o")),
        capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "agents for robots 1, 2, 3, 4 did not join within 1 s" in proc.stderr
    assert f"--connect tcp/127.0.0.1:{port} --run nobody" in proc.stderr


def test_a_second_agent_for_one_robot_is_refused(tmp_path):
    port, run_id, out = free_port(), "dup", tmp_path / "o"
    kernel = start_external(out, port, run_id)
    agents = start_agents(port, run_id, ids=(1, 2, 2, 3, 4))
    try:
        _, err = kernel.communicate(timeout=120)
        assert kernel.returncode == 0, err
        codes = sorted(a.wait(timeout=30) for a in agents)
        assert codes == [0, 0, 0, 0, 2]
        refused = next(a for a in agents if a.returncode == 2)
        assert "the kernel refused robot 2: robot 2 already has an agent" in refused.stderr.read()
    finally:
        stop_all([kernel, *agents])


def test_two_runs_on_the_same_endpoint_do_not_disturb_each_other(tmp_path):
    ref_a = reference(tmp_path, "ref-a", "--seed", "5", *LOSSY)
    ref_b = reference(tmp_path, "ref-b", "--seed", "6")
    port = free_port()
    kernel_a = start_external(tmp_path / "a", port, "run-a", "--seed", "5", *LOSSY)
    agents_a = start_agents(port, "run-a")
    # run B's kernel joins run A's zenoh endpoint; its agents are its own subprocesses
    kernel_b = subprocess.Popen(
        cli("run", FIG3, "--seed", "6", "--agents", "spawn", "--run", "run-b", "--no-figures",
            "--out", str(tmp_path / "b"), "--set", f"comm.zenoh.connect=[tcp/127.0.0.1:{port}]"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for k in (kernel_a, kernel_b):
            _, err = k.communicate(timeout=120)
            assert k.returncode == 0, err
        assert (tmp_path / "a" / "result.json").read_bytes() == ref_a
        assert (tmp_path / "b" / "result.json").read_bytes() == ref_b
    finally:
        stop_all([kernel_a, kernel_b, *agents_a])


# --- across network namespaces ---------------------------------------------------------------

NETNS_OK = sys.platform == "linux" and os.geteuid() == 0 and shutil.which("ip") is not None


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True, timeout=30)


@pytest.mark.skipif(not NETNS_OK, reason="needs root and iproute2 (CI runs as root)")
def test_kernel_and_agents_in_separate_network_namespaces(tmp_path):
    """The kernel in one namespace, two agents in each of two others, joined by veth pairs with
    addresses from the benchmarking range 198.18.0.0/15 that exist only inside them; real TCP."""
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
                "--listen", "tcp/198.18.0.1:7447", "--listen", "tcp/198.18.0.5:7447",
                "--out", str(out), "--no-figures")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        agents = []
        for ns, addr, ids in ((na, "198.18.0.1", (1, 2)), (nb, "198.18.0.5", (3, 4))):
            for k in ids:
                agents.append(subprocess.Popen(
                    ["ip", "netns", "exec", ns, *cli(
                        "agent", "--scenario", FIG3, "--id", str(k),
                        "--connect", f"tcp/{addr}:7447", "--run", "netns")],
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        try:
            _, err = kernel.communicate(timeout=120)
            assert kernel.returncode == 0, err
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
    port, run_id = free_port(), "stranger"
    kernel = start_external(tmp_path / "o", port, run_id, "--join-timeout", "20")
    stranger = start_agents(port, run_id, ids=(9,))[0]
    try:
        _, err = stranger.communicate(timeout=30)
        assert stranger.returncode == 2
        assert "robot 9 is not in this run's team (1, 2, 3, 4)" in err
    finally:
        stop_all([kernel, stranger])
