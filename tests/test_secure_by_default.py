"""Agents in processes of their own are secure unless the user says otherwise: spawned agents
talk to the kernel over mutual TLS with certificates made for the run (and gone after it);
external agents need ``--tls DIR`` or an explicit ``--insecure``, which warns."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import scenario_dict
from test_cli_errors import write

import mdcpp_sim
from mdcpp_sim.cli import main
from mdcpp_sim.errors import InputError
from mdcpp_sim.runner import Deployment

ROOT = Path(__file__).resolve().parents[1]
FIG3 = str(ROOT / "scenarios" / "paper_fig3.yaml")


@pytest.mark.processes
def test_spawned_agents_run_over_tls_with_certificates_made_for_the_run(tmp_path):
    said: list[str] = []
    spawned = mdcpp_sim.run(FIG3, seed=2, agents="spawn", out=tmp_path / "o", figures=False,
                            report=False, say=said.append)
    zenoh = json.loads((tmp_path / "o" / "timing.json").read_text())["zenoh"]
    certs = Path(zenoh["tls"])
    assert certs.name.startswith("mdcpp-certs-") and not certs.exists()  # removed after the run
    assert zenoh["mode"] == "peer" and said == []  # nothing to warn of
    logs = "".join(p.read_text() for p in (tmp_path / "o").glob("agent-*.log"))
    assert "Traceback" not in logs
    assert spawned.result == mdcpp_sim.run(FIG3, seed=2).result


def cli_error(args: list[str], capsys: pytest.CaptureFixture) -> str:
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    return err


def test_external_agents_need_tls_or_insecure(tmp_path, capsys):
    out = tmp_path / "o"
    err = cli_error(["run", FIG3, "--agents", "external", "--out", str(out)], capsys)
    assert err == ("mdcpp: error: --agents external needs --tls DIR (a folder made by mdcpp "
                   "certs: mutual TLS and access control per robot), or --insecure to run the "
                   "agents' links in plain, where anyone who reaches the kernel can join or "
                   "forge robots (docs/agents.md)\n")
    assert not out.exists()


@pytest.mark.parametrize(("args", "expected"), [
    (["--agents", "spawn", "--insecure", "--tls", "certs"], "--insecure and --tls: give one"),
    (["--insecure"], "--insecure is for agents in processes of their own"),
    (["--agents", "spawn", "--listen", "tcp/127.0.0.1:0"],
     "spawned agents talk to the kernel over TLS with certificates made for loopback: with "
     "--listen (or comm.zenoh.listen or connect), give --tls DIR"),
    (["--agents", "spawn", "--set", "comm.zenoh.connect=[tcp/127.0.0.1:7447]"],
     "with --listen (or comm.zenoh.listen or connect)"),
])
def test_contradictions_are_exit_2_before_anything_is_written(args, expected, tmp_path, capsys):
    out = tmp_path / "o"
    assert expected in cli_error(["run", str(write(tmp_path, scenario_dict())), *args, "--out",
                                  str(out)], capsys)
    assert not out.exists()


def test_the_python_api_checks_a_deployment_as_the_command_line_does():
    with pytest.raises(InputError, match="--agents external needs --tls DIR"):
        Deployment(agents="external")
    assert Deployment(agents="spawn").throwaway_tls
    assert not Deployment(agents="spawn", insecure=True).throwaway_tls
    assert not Deployment(agents="spawn", tls="certs").throwaway_tls


@pytest.mark.parametrize(("args", "expected"), [
    ([], "give --tls DIR (this robot's certificate, from mdcpp certs) or --insecure (plain "
         "zenoh, for a kernel run with --insecure)"),
    (["--tls", "certs", "--insecure"], "--insecure and --tls: give one"),
])
def test_an_agent_needs_tls_or_insecure(args, expected, capsys):
    err = cli_error(["agent", "--id", "1", "--run", "r", *args], capsys)
    assert err == f"mdcpp agent: error: {expected}\n"


def test_insecure_external_agents_are_warned_of(tmp_path, capsys):
    """``--insecure`` warns, before the run opens anything (here: a join that times out)."""
    out = tmp_path / "o"
    code = main(["run", str(write(tmp_path, scenario_dict())), "--agents", "external",
                 "--insecure", "--join-timeout", "0.2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("mdcpp: warning: --insecure: the agents' links are plain zenoh: a peer "
                          "that reaches the kernel can join as a robot, or read and forge its "
                          "messages")
    assert re.search(r"start each with: mdcpp agent --scenario \S+ --id K --connect \S+ --run "
                     r"\S+ --insecure\n", err), err
