"""Per-robot start points (``robots.team[k].start``, falling back to ``robots.start``): checked
like every other field, placed by the kernel and the agent host alike, recorded in the trace."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from conftest import TABLE1, run_dict, scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.deploy.agent_host import AgentHost
from mdcpp_sim.deploy.stepping import task_info
from mdcpp_sim.scenario import ZenohConfig, load_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = ROOT / "scenarios" / "corridor_five.yaml"
CORRIDOR_STARTS = {1: [25.0, 10.0], 2: [75.0, 10.0], 3: [125.0, 10.0], 4: [175.0, 10.0],
                   5: [225.0, 10.0]}


def _team(*starts: list[float] | None) -> list[dict]:
    team = [dict(t) for t in TABLE1[:len(starts)]]
    for r, s in zip(team, starts, strict=True):
        if s is not None:
            r["start"] = s
    return team


def _validate(tmp_path: Path, capsys, data: dict) -> tuple[int, str]:
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    code = main(["validate", str(p)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


@pytest.mark.parametrize("start,expected", [
    ([40.5, 0.0], "robots.team[1].start: (40.5, 0.0) is outside E0 [0, 40.0] x [0, 40.0]"),
    ([-1.0, 3.0], "robots.team[1].start: (-1.0, 3.0) is outside E0"),
    ([float("nan"), 3.0], "robots.team[1].start[0]: nan is not a finite number"),
    ([1.0, float("inf")], "robots.team[1].start[1]: inf is not a finite number"),
    ([True, 3.0], "robots.team[1].start[0]: must be a number, not a boolean (got true)"),
    ([1.0], "robots.team[1].start"),
    ("here", "robots.team[1].start"),
])
def test_a_bad_start_is_exit_2_naming_the_field(tmp_path, capsys, start, expected):
    data = scenario_dict(robots={"start": [0.0, 0.0], "team": _team(None, start)})
    code, err = _validate(tmp_path, capsys, data)
    assert code == 2, err
    assert expected in err


def test_the_common_start_is_checked_for_finite_numbers_too(tmp_path, capsys):
    data = scenario_dict(robots={"start": [float("nan"), 0.0], "team": _team(None, None)})
    code, err = _validate(tmp_path, capsys, data)
    assert code == 2
    assert "robots.start[0]: nan is not a finite number" in err


def test_robots_without_a_start_of_their_own_start_at_robots_start():
    sc = validate_scenario(scenario_dict(robots={"start": [5.0, 7.0],
                                                 "team": _team(None, [30.0, 12.5])}), "<t>")
    assert [s.start for s in task_info(sc).team] == [(5.0, 7.0), (30.0, 12.5)]
    # the resolved scenario names a robot's own start, or none (robots.start)
    assert [r["start"] for r in sc.to_dict()["robots"]["team"]] == [None, [30.0, 12.5]]
    assert validate_scenario(sc.to_dict(), "<again>") == sc


def test_bodies_begin_at_their_own_starts_and_the_first_partition_records_them():
    trace: list = []
    run_dict(scenario_dict(robots={"start": [5.0, 7.0], "jitter": 0.0,
                                   "team": _team(None, [30.0, 12.5])},
                           algorithm={"name": "mdcpp"}), trace)
    first = {}
    for e in trace:
        if e["type"] == "move":
            first.setdefault(e["robot"], (e["t"], e["from"]))
    assert first == {1: (0, [5.0, 7.0]), 2: (0, [30.0, 12.5])}
    (initial,) = [e for e in trace if e["type"] == "partition" and e.get("initial")]
    assert initial["start"] == [5.0, 7.0]
    assert initial["starts"] == {"1": [5.0, 7.0], "2": [30.0, 12.5]}


def test_one_start_for_all_writes_no_starts():
    trace: list = []
    run_dict(scenario_dict(algorithm={"name": "mdcpp"}), trace)
    (initial,) = [e for e in trace if e["type"] == "partition" and e.get("initial")]
    assert "starts" not in initial and initial["start"] == [0.0, 0.0]


def test_the_agent_host_places_its_body_at_the_robots_own_start():
    sc = validate_scenario(scenario_dict(robots={"start": [5.0, 7.0],
                                                 "team": _team(None, [30.0, 12.5])}), "<t>")
    session = open_session(ZenohConfig())
    try:
        hosts = [AgentHost(sc, i, session, "startrun") for i in (1, 2)]
        assert [h.body.position() for h in hosts] == [(5.0, 7.0), (30.0, 12.5)]
        for h in hosts:
            h.close()
    finally:
        session.close()


@pytest.mark.parametrize("algorithm", ["mdcpp", "sweeping"])
def test_corridor_five_starts_each_robot_at_its_own_point(tmp_path, capsys, algorithm):
    out = tmp_path / "o"
    code = main(["run", str(CORRIDOR), "--algorithm", algorithm, "--no-figures",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    first = {}
    for line in (out / "trace.jsonl").read_text().splitlines():
        e = json.loads(line)
        if e["type"] == "move":
            first.setdefault(e["robot"], e["from"])
    assert first == CORRIDOR_STARTS
    result = json.loads((out / "result.json").read_text())
    assert result["completed"]
    assert [r["start"] for r in result["config"]["robots"]["team"]] == list(
        CORRIDOR_STARTS.values())


def test_corridor_five_at_the_start_each_robot_hears_only_its_neighbours():
    sc = load_scenario(CORRIDOR)
    starts = {s.id: s.start for s in task_info(sc).team}
    heard = {i: sorted(j for j in starts if j != i
                       and abs(starts[i][0] - starts[j][0]) <= sc.comm.range_m)
             for i in starts}
    assert heard == {1: [2], 2: [1, 3], 3: [2, 4], 4: [3, 5], 5: [4]}
