"""What ``mdcpp agent`` tells its user: one line on stdout when it joins and one when the run
ends, and a kernel that speaks the other protocol (TLS or plain) named as such, found by the
probe of :mod:`mdcpp_sim.comm.probe`; spawned agents' lines go to their logs.

On loopback only, scouting off. Process tests wait for the processes' exits and lines, never
for an amount of time.
"""

from __future__ import annotations

import json

import msgpack
import pytest
from test_agent_processes import FIG3, run, start_agents, start_external, stop_all
from test_secure_lan import agents, certs, start_secure  # noqa: F401 - certs: a fixture

from mdcpp_sim.cli import main
from mdcpp_sim.comm.probe import address, speaks_tls
from mdcpp_sim.comm.security import KERNEL, Role
from mdcpp_sim.comm.zenoh_session import listen_endpoints, open_session
from mdcpp_sim.deploy.stepping import STOP_WHY_CHARS, Down, read_down
from mdcpp_sim.scenario import ZenohConfig


@pytest.mark.parametrize(("endpoint", "expected"), [
    ("tcp/127.0.0.1:7447", ("tcp", "127.0.0.1", 7447)),
    ("tls/sim.lan:7447", ("tls", "sim.lan", 7447)),
    ("tcp/[::1]:7447#iface=lo", ("tcp", "::1", 7447)),
    ("udp/127.0.0.1:7447", None), ("tcp/127.0.0.1", None), ("tcp/127.0.0.1:99999", None),
    ("unixsock-stream/tmp/z.sock", None)])
def test_the_probe_reads_tcp_and_tls_endpoints_only(endpoint, expected):
    assert address(endpoint) == expected


def test_the_probe_tells_a_tls_kernel_from_a_plain_one_and_from_nothing(certs):  # noqa: F811
    """A kernel's TLS session answers the probe as TLS, a plain one as not TLS; a port nobody
    listens on (the plain session's, once it has closed) answers nothing."""
    found = {}
    for name, cfg in (("tls", ZenohConfig(listen=["tls/127.0.0.1:0"], tls=str(certs))),
                      ("plain", ZenohConfig(listen=["tcp/127.0.0.1:0"]))):
        with open_session(cfg, Role(KERNEL, None)) as session:
            _, host, port = address(listen_endpoints(session)[0])
            found[name] = speaks_tls(host, port)
    assert found == {"tls": True, "plain": False}
    assert speaks_tls(host, port) is None


def test_a_stop_says_when_the_run_ended_and_why_if_it_reads():
    stop = read_down(msgpack.packb({"kind": "stop", "t": 12.5, "why": "time limit\nreached"}))
    assert stop == Down("stop", t=12.5, why="time limit reached", ended=True)
    assert read_down(msgpack.packb({"kind": "stop", "t": 3.0, "why": ""})).ended
    long = read_down(msgpack.packb({"kind": "stop", "t": 1.0, "why": "x" * 10_000}))
    assert long.why == "x" * STOP_WHY_CHARS
    for junk in ({"t": -1, "why": ""}, {"t": 1.0}, {"t": "1", "why": ""}, {"why": 5}, {}):
        assert read_down(msgpack.packb({"kind": "stop", **junk})) == Down("stop")


def test_a_plain_agent_dialling_a_tls_endpoint_is_told_at_once(capsys):
    assert main(["agent", "--id", "3", "--run", "r", "--insecure", "--connect",
                 "tls/127.0.0.1:7447"]) == 2
    assert capsys.readouterr().err == (
        "mdcpp agent: error: --connect tls/127.0.0.1:7447: a tls/ endpoint is a kernel that "
        "speaks TLS; this agent is plain (--insecure): give --tls DIR (robot-3's certificate, "
        "from mdcpp certs)\n")


@pytest.mark.processes
@pytest.mark.slow
def test_external_agents_say_when_they_join_and_how_the_run_ended(tmp_path):
    run_id, out = "lines-ext", tmp_path / "ext"
    kernel = start_external(out, run_id, "--seed", "7")
    team = start_agents(kernel.endpoint, run_id)
    try:
        kernel.finish()
        outs = [a.communicate(timeout=60) for a in team]
    finally:
        stop_all([kernel.proc, *team])
    assert kernel.proc.returncode == 0
    end = json.loads((out / "result.json").read_text())["coverage_time_s"]
    for k, (stdout, stderr) in enumerate(outs, start=1):
        assert stdout == (f"robot {k} joined run {run_id} (kernel at {kernel.endpoint}, "
                          f"plain)\nrobot {k} done: run {run_id} complete at {end:.1f} s\n")
        assert stderr == ""


@pytest.mark.processes
@pytest.mark.slow
def test_a_run_that_stops_short_tells_its_agents_why(tmp_path):
    run_id, out = "lines-short", tmp_path / "short"
    kernel = start_external(out, run_id, "--seed", "7", "--set", "limits.max_time_s=100")
    team = start_agents(kernel.endpoint, run_id, (1, 2, 3, 4))
    try:
        kernel.finish()
        outs = [a.communicate(timeout=60)[0] for a in team]
    finally:
        stop_all([kernel.proc, *team])
    assert kernel.proc.returncode == 1
    assert all(line.endswith(f"done: run {run_id} stopped at 100.0 s: time limit of 100 s "
                             f"reached\n") for line in outs), outs


@pytest.mark.processes
@pytest.mark.slow
def test_spawned_agents_lines_go_to_their_logs(tmp_path):
    """A spawned run prints what it always did (its summary and the report's path); each
    agent's lines are in its log."""
    out = tmp_path / "sp"
    proc = run(["run", FIG3, "--seed", "7", "--agents", "spawn", "--insecure", "--out", str(out),
                "--no-figures"])
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 2 and " covered 400/400 cells in " in lines[0]
    assert lines[1] == f"report: {out / 'report.html'}"
    end = json.loads((out / "result.json").read_text())["coverage_time_s"]
    for k in (1, 2, 3, 4):
        log = (out / f"agent-{k}.log").read_text()
        assert f"robot {k} joined run " in log and ", plain)\n" in log
        assert log.endswith(f"complete at {end:.1f} s\n")


@pytest.mark.processes
@pytest.mark.slow
@pytest.mark.parametrize(("kernel_tls", "said"), [
    (True, "the kernel at tcp/127.0.0.1:{port} speaks TLS; this agent is plain (--insecure): "
           "give --tls DIR (robot-1's certificate, from mdcpp certs) and --connect "
           "tls/127.0.0.1:{port}"),
    (False, "the kernel at tls/127.0.0.1:{port} speaks plain zenoh (it was run with "
            "--insecure), not TLS; this agent uses TLS (--tls DIR): give --insecure and "
            "--connect tcp/127.0.0.1:{port}"),
], ids=["plain agent, TLS kernel", "TLS agent, plain kernel"])
def test_an_agent_is_told_the_kernel_speaks_the_other_protocol(kernel_tls, said, certs,  # noqa: F811
                                                               tmp_path):
    """Robot 1 dials the kernel's port with the other protocol: it says so and exits 1 long
    before its join timeout, naming the endpoint to dial."""
    run_id = "lines-tls" if kernel_tls else "lines-plain"
    kernel = start_secure(tmp_path / "k", run_id, certs if kernel_tls else None,
                          "--join-timeout", "60")
    port = kernel.endpoint.rsplit(":", 1)[1]
    team = agents(f"{'tcp' if kernel_tls else 'tls'}/127.0.0.1:{port}", run_id,
                  None if kernel_tls else certs, (1,), "--join-timeout", "60")
    try:
        _, err = team[0].communicate(timeout=50)
    finally:
        stop_all([kernel.proc, *team])
    assert team[0].returncode == 1
    assert err == f"mdcpp agent: error: robot 1: {said.format(port=port)}\n"
