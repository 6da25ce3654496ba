"""The Python API: ``mdcpp_sim.run`` and ``mdcpp_sim.study`` give what the command line gives
for the same inputs, because the command line is their caller."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict
from test_study_runs import make_study

import mdcpp_sim
from mdcpp_sim.cli import main
from mdcpp_sim.errors import InputError
from mdcpp_sim.output.replay import read_trace
from mdcpp_sim.runner import RunResult

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.yaml"


def test_run_gives_the_command_lines_result_and_trace(tmp_path):
    assert main(["run", str(FIG3), "--seed", "3", "--set", "comm.range=80", "--algorithm",
                 "mdcpp", "--out", str(tmp_path / "cli"), "--no-figures", "--no-report"]) == 0
    r = mdcpp_sim.run(FIG3, seed=3, overrides=["comm.range=80"], algorithm="mdcpp")
    assert isinstance(r, RunResult) and r.out is None and r.completed
    assert r.result == json.loads((tmp_path / "cli" / "result.json").read_text())
    assert r.trace == list(read_trace(tmp_path / "cli" / "trace.jsonl"))
    assert r.result["algorithm"]["rounds"] > 0 and r.timing["steps"] > 0


def test_run_takes_plain_data_and_writes_the_same_records(tmp_path):
    data = yaml.safe_load(FIG3.read_text())
    r = mdcpp_sim.run(data, seed=0, out=tmp_path / "api", figures=False)
    assert main(["run", str(FIG3), "--seed", "0", "--out", str(tmp_path / "cli"),
                 "--no-figures"]) == 0
    for name in ("result.json", "trace.jsonl"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    assert r.out == tmp_path / "api" and (r.out / "report.html").is_file()
    assert r.events is None and r.trace[0]["type"] == "partition"  # read from the folder


def test_bad_input_is_an_input_error_naming_the_field(tmp_path):
    with pytest.raises(InputError, match=r"^--set comm.range=-1: comm.range: must be a positive"):
        mdcpp_sim.run(FIG3, overrides=["comm.range=-1"])
    with pytest.raises(InputError, match=r"^--set grid.nx=6.5: grid.nx: must be a whole number"):
        mdcpp_sim.run(yaml.safe_load(FIG3.read_text()), overrides=["grid.nx=6.5"])  # data too
    with pytest.raises(InputError, match="'nope' is not an installed algorithm"):
        mdcpp_sim.run(FIG3, algorithm="nope")
    with pytest.raises(InputError, match="run.mcap needs an out folder"):
        mdcpp_sim.run(FIG3, mcap=True)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("x")
    with pytest.raises(InputError, match="folder is not empty"):
        mdcpp_sim.run(FIG3, out=tmp_path / "full")
    assert sorted(p.name for p in (tmp_path / "full").iterdir()) == ["mine.txt"]


def test_importing_the_package_loads_no_kernel():
    code = ("import sys, mdcpp_sim; print(sorted(m for m in ('simpy', 'zenoh', "
            "'mdcpp_sim.kernel', 'mdcpp_sim.runner') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.processes
def test_study_gives_the_command_lines_rows(tmp_path, capsys):
    path = make_study(tmp_path, trials=2)
    s = mdcpp_sim.study(path, out=tmp_path / "api", workers=2, progress=False)
    assert main(["study", str(path), "--out", str(tmp_path / "cli"), "--workers", "2"]) == 0
    with (tmp_path / "cli" / "runs.csv").open(newline="") as f:
        cli = sorted(csv.DictReader(f), key=lambda r: (r["arm"], r["trial"]))
    api = sorted(s.rows, key=lambda r: (r["arm"], r["trial"]))
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in api] == [
        {k: v for k, v in r.items() if k != "wall_s"} for r in cli]
    assert len(s.rows) == 4 and s.errors == 0 and s.ran == 4
    assert s.summary == json.loads((tmp_path / "cli" / "summary.json").read_text())
    again = mdcpp_sim.study(path, out=tmp_path / "api", workers=2, progress=False)
    assert again.ran == 0 and again.rows == s.rows  # resumed: nothing left to run


def test_a_fresh_run_folder_is_named_by_the_seed_and_the_overrides(tmp_path):
    """Under runs_root (mdcpp run without --out): the scenario, algorithm and seed, then each
    override made safe for a file name, then the time."""
    data = scenario_dict()
    r = mdcpp_sim.run(data, seed=3, overrides=["robots.team[1].v_det=2",
                                               "comm.loss={model: bernoulli, p: 0.1}"],
                      runs_root=tmp_path, figures=False, report=False)
    assert re.fullmatch(r"test-sweeping-s3-robots\.team_1_\.v_det=2-"
                        r"comm\.loss=_model_bernoulli,p_0\.1_-\d{8}-\d{6}", r.out.name), r.out
    assert mdcpp_sim.run(data, runs_root=tmp_path, figures=False, report=False
                         ).out.name.startswith("test-sweeping-s1-2")


def test_long_overrides_are_cut_with_a_hash_that_tells_them_apart(tmp_path):
    long = [f"robots.team[0].v_det={v}" for v in (1, 1, 1, 1)]
    names = [mdcpp_sim.run(scenario_dict(), overrides=[*long, last], runs_root=tmp_path,
                           figures=False, report=False).out.name for last in ("grid.nx=5",
                                                                              "grid.nx=6")]
    heads = [n[:-len("-20260101-000000")] for n in names]
    assert all(len(h) == len("test-sweeping-s1-") + 60 for h in heads), heads
    assert heads[0][:-9] == heads[1][:-9] and heads[0] != heads[1]
    assert re.fullmatch(r".*~[0-9a-f]{8}", heads[0])
