"""Runs that stop short or fail: exit status, records kept, reasons given."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import run_dict, scenario_dict

import agents.sweeping
from mdcpp_sim.cli import main


def write(tmp_path, data):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


def test_time_limit_gives_incomplete_result_and_exit_1(tmp_path, capsys):
    path = write(tmp_path, scenario_dict(limits={"max_time_s": 50.0}))
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out)]) == 1
    r = json.loads((out / "result.json").read_text())
    assert r["completed"] is False and r["coverage_time_s"] is None
    assert r["reason"] == "time limit of 50 s reached"
    assert r["end_time_s"] == 50.0
    assert 0 < r["cells_covered"] < 16
    assert "INCOMPLETE" in capsys.readouterr().out
    # busy time counts the leg in progress at the cut-off: nobody idles before the limit
    assert all(x["busy_time_s"] == 50.0 for x in r["robots"])
    assert (out / "coverage.png").exists()


def test_an_agent_that_crashes_fails_the_run_with_its_id(tmp_path, capsys, monkeypatch):
    def broken(self):
        yield self.ctx.clock.timeout(3.0)
        raise ZeroDivisionError("bug in robot logic")

    monkeypatch.setattr(agents.sweeping.SweepingAgent, "run", broken)
    out = tmp_path / "o"
    assert main(["run", str(write(tmp_path, scenario_dict())), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "robot 1's agent crashed: ZeroDivisionError: bug in robot logic" in err
    assert "Traceback" not in err
    details = (out / "error.txt").read_text()
    assert "ZeroDivisionError" in details and "Traceback" in details
    assert (out / "trace.jsonl").exists()
    assert f"the result as of the failure in {out / 'result.json'}" in err
    r = json.loads((out / "result.json").read_text())  # as of the crash, at t = 3 s
    assert (r["completed"], r["end_time_s"], r["coverage_time_s"]) == (False, 3.0, None)
    assert r["reason"].startswith("failed: robot 1's agent crashed: ZeroDivisionError: bug in "
                                  "robot logic")
    assert json.loads((out / "timing.json").read_text())["simulated_s"] == 3.0
    assert not (out / "coverage.png").exists()  # records only: no figures of a failed run


def test_robots_with_nothing_left_to_do_end_the_run(tmp_path, capsys, monkeypatch):
    def lazy(self):
        self.ctx.telemetry.owned(self.path)
        yield self.ctx.body.cover(self.path[0])  # one cell, then stop

    monkeypatch.setattr(agents.sweeping.SweepingAgent, "run", lazy)
    out = tmp_path / "o"
    assert main(["run", str(write(tmp_path, scenario_dict())), "--out", str(out)]) == 1
    r = json.loads((out / "result.json").read_text())
    assert r["reason"] == "no robot has anything left to do, 14 cells uncovered"
    assert r["cells_covered"] == 2


def test_move_to_repositions_without_covering(tmp_path, capsys, monkeypatch):
    # robot 1 (v_max 3, v_det 1): (0, 0) -> (35, 5) without sensing: sqrt(1250) / 3 s; then
    # cover (3, 0), whose centroid it stands on: the whole leg is in-cell, 5 m at 1 m/s.
    def detour(self):
        self.ctx.telemetry.owned(self.path)
        if self.ctx.body.id == 1:
            arrived = yield self.ctx.body.move_to((35.0, 5.0))
            assert arrived == pytest.approx(1250 ** 0.5 / 3)
            yield self.ctx.body.cover((3, 0))
        else:
            yield self.ctx.clock.timeout(1.0)

    monkeypatch.setattr(agents.sweeping.SweepingAgent, "run", detour)
    data = scenario_dict(targets={"cells": [[0, 0]]})
    data["robots"]["team"] = data["robots"]["team"][:1]
    trace: list[dict] = []
    r = run_dict(data, trace).result
    covered = [e for e in trace if e["type"] == "covered"]
    assert [(e["cell"], e["robot"]) for e in covered] == [([3, 0], 1)]
    assert covered[0]["t"] == pytest.approx(1250 ** 0.5 / 3 + 5.0)
    assert r["robots"][0]["distance_m"] == pytest.approx(1250 ** 0.5)
    assert r["invariants"]["double_covered_cells"] == 0
