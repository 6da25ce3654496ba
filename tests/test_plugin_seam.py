"""The plugin seam: the platform names no algorithm, and finds every algorithm through its
entry point (docs/plugins.md)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from agents.mdcpp.params import MdcppParams
from mdcpp_sim.cli import main
from mdcpp_sim.scenario import AlgorithmUnavailable, algorithm_spec, installed, validate_scenario

ROOT = Path(__file__).resolve().parents[1]

VOCABULARY = re.compile(
    r"\bMDCPP\b|\brounds?\b(?!\()|rendezvous|reclaim|presum|max_hops|\bn0\b|hand_back"
    r"|swap_pairs|\blocked_s\b|heartbeat|tombstone|pairwise|multi-?hop|[Ll]loyd|ccvt|CCVT"
    r"|Algorithm [123]|protocol\.md|algorithms\.md")
"""MDCPP's words: its name, its rounds and their options, its failure handling, its planning,
its docs. ``round(`` (Python's) and the product's own name (``mdcpp``, ``mdcpp-sim``) are not
among them."""


def platform_files() -> list[Path]:
    """The platform's code and page templates: everything of mdcpp_sim."""
    return sorted(p for p in (ROOT / "mdcpp_sim").rglob("*") if p.suffix in (".py", ".html"))


def test_the_platform_names_nothing_of_mdcpp():
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}" for p in platform_files()
             for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
             if VOCABULARY.search(line.replace("round trip", ""))]
    assert found == []


def test_the_vocabulary_finds_mdcpp_where_it_is():
    """The check above can fail: MDCPP's own package is full of its words."""
    text = (ROOT / "agents" / "mdcpp" / "params.py").read_text(encoding="utf-8")
    assert {m.group(0) for m in VOCABULARY.finditer(text)} >= {
        "n0", "max_hops", "rendezvous", "reclaim", "pairwise", "heartbeat", "Lloyd"}
    assert not VOCABULARY.search("round(x, 9); mdcpp-sim's mdcpp run; the round trip"
                                 .replace("round trip", ""))


def test_the_shipped_algorithms_register_as_plugins():
    assert {"mdcpp", "sweeping"} <= set(installed())
    mdcpp = algorithm_spec("mdcpp")
    assert mdcpp.params is MdcppParams and mdcpp.agent_class().__name__ == "MdcppAgent"
    assert algorithm_spec("sweeping").agent_class().__name__ == "SweepingAgent"
    for name in installed():  # every installed spec is whole: its model names it
        spec = algorithm_spec(name)
        assert spec.params.model_fields["name"].annotation.__args__ == (name,)


def test_an_unknown_name_lists_what_is_installed(capsys):
    with pytest.raises(AlgorithmUnavailable, match="'sweep' is not an installed algorithm "
                       r"\(did you mean 'sweeping'\?\); installed: .*mdcpp.*sweeping"):
        algorithm_spec("sweep")
    with pytest.raises(SystemExit) as exit:
        main(["run", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--algorithm", "nowhere"])
    assert exit.value.code == 2
    err = capsys.readouterr().err
    assert "argument --algorithm: 'nowhere' is not an installed algorithm; installed:" in err


def test_mdcpp_algorithms_lists_every_option_with_its_default(capsys):
    assert main(["algorithms", "mdcpp", "--markdown"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| `")]
    fields = [n for n in MdcppParams.model_fields if n != "name"]
    assert [r.split("`")[1] for r in rows] == fields
    assert "| `n0` | int >= 1 | 2 | re-partition when fewer uncovered cells remain |" in rows
    assert "| `idle` | auto \\| wait \\| seek \\| rendezvous | auto |" in out  # one cell, escaped
    assert main(["algorithms"]) == 0
    listed = capsys.readouterr().out
    for name in installed():
        assert re.search(rf"^{name}: ", listed, re.M)


def test_the_scenario_docs_hold_every_installed_algorithms_options(capsys):
    docs = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    for name in installed():
        assert main(["algorithms", name, "--markdown"]) == 0
        section = capsys.readouterr().out.rstrip("\n")
        assert section in docs, f"docs/scenario.md: paste `mdcpp algorithms {name} --markdown`"


def test_another_algorithms_options_are_named_as_such(tmp_path, capsys):
    """``algorithm.name`` set to sweeping on a file with MDCPP's options: an error that says
    the option is MDCPP's, not sweeping's; ``--algorithm sweeping`` drops them."""
    data = {"name": "t", "grid": {"nx": 3, "ny": 3, "cell": 10.0}, "targets": {"cells": []},
            "robots": {"team": [{"id": 1, "v_max": 1, "v_det": 1, "v_int": 1}]},
            "algorithm": {"name": "sweeping", "n0": 3}}
    with pytest.raises(Exception, match="algorithm.n0: unknown key: not an option of sweeping"):
        validate_scenario(data, "s.yaml")
    assert main(["validate", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--algorithm",
                 "sweeping"]) == 0


@pytest.mark.slow
def test_a_third_party_plugin_registers_through_its_entry_point(tmp_path):
    """A package the project knows nothing of, found on the path with its metadata: listed by
    ``mdcpp algorithms``, validated by its own model, run to the end."""
    (tmp_path / "third.py").write_text('''
from typing import Literal
from agents.sweeping import SweepingAgent
from mdcpp_sim.api.algorithm import AlgorithmSpec, EventKind
from mdcpp_sim.api.params import AlgorithmParams

class ThirdParams(AlgorithmParams):
    name: Literal["third"]
    laps: int = 1

class ThirdAgent(SweepingAgent):
    def run(self):
        self.ctx.telemetry.trace("hello", laps=self.ctx.task.params.laps)
        self.ctx.telemetry.trace("hello", laps=float("nan"))  # refused by the kernel
        yield from super().run()

SPEC = AlgorithmSpec(name="third", summary="sweeping, said hello", params=ThirdParams,
                     agent="third:ThirdAgent", events={"hello": EventKind("it starts")})
''')
    info = tmp_path / "third-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: third\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text('[mdcpp_sim.algorithms]\nthird = third:SPEC\n')
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}

    def mdcpp(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", *args], env=env,
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)

    listed = mdcpp("algorithms")
    assert "third: sweeping, said hello" in listed.stdout and "laps = 1 (int)" in listed.stdout
    bad = mdcpp("validate", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--algorithm", "third",
                "--set", "algorithm.laps=x")
    assert bad.returncode == 2 and "algorithm.laps:" in bad.stderr
    done = mdcpp("run", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--algorithm", "third",
                 "--set", "algorithm.laps=2", "--no-figures", "--no-report", "--out", "o")
    assert done.returncode == 0, done.stderr
    trace = (tmp_path / "o" / "trace.jsonl").read_text()
    assert trace.count('"type":"hello","robot":') == 4 and '"laps":2' in trace
    assert ("mdcpp: the kernel refused 4 command(s) or trace event(s) from the agents "
            "(kernel.rejected.malformed), e.g. robot 1: its 'hello' event at t=0: fields.laps: "
            "nan is not a finite number\n") in done.stderr
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result["kernel"]["rejected"]["malformed"] == 4
