"""Defaults chosen from the scenario: MDCPP's ``failures: auto`` and ``idle: auto``.

``failures: auto`` is ``reclaim`` when a robot fails (events; a pause that lasts to the end of
the run counts, one that ends does not), else ``ignore``;
``idle: auto`` is ``rendezvous`` under a limited ``comm.range``, else ``wait``
(``docs/protocol.md``, "Defaults that differ from the paper"). The chosen values are what the
agents receive and what ``result.json`` records; a value written in the scenario is kept.
"""

from __future__ import annotations

import collections
import json
from pathlib import Path
from typing import Any

import pytest
from conftest import TABLE1

import mdcpp_sim
from mdcpp_sim.errors import ScenarioError
from mdcpp_sim.runner.runs import load, note_failures
from mdcpp_sim.scenario import Scenario, validate_scenario
from mdcpp_sim.scenario.loading import read_yaml

ROOT = Path(__file__).resolve().parents[1]
FAIL = {"t": 800, "robot": 2, "do": "fail"}
PAUSE = {"t": 100, "robot": 1, "do": "pause", "until": 400}
FOR_GOOD = {"t": 100, "robot": 1, "do": "pause", "until": 1e6}  # limits.max_time_s: 1e6


def three(range_m: float | str = "unlimited", events: list[dict] = (),
          **algorithm: Any) -> dict[str, Any]:
    """6 x 6 cells of 10 m, three Table 1 robots, four target cells: runs in well under a
    second."""
    return {"name": "three", "seed": 4, "grid": {"nx": 6, "ny": 6, "cell": 10.0},
            "targets": {"cells": [[0, 5], [2, 2], [5, 0], [5, 5]]},
            "robots": {"start": [0.0, 0.0], "jitter": 0.3, "team": TABLE1[:3]},
            "comm": {"range": range_m}, "events": list(events),
            "algorithm": {"name": "mdcpp", **algorithm}}


@pytest.mark.parametrize(("range_m", "events", "failures", "idle"), [
    ("unlimited", [], "ignore", "wait"),
    (30.0, [], "ignore", "rendezvous"),
    (1e9, [], "ignore", "rendezvous"),  # any finite range is limited
    ("unlimited", [FAIL], "reclaim", "wait"),
    ("unlimited", [PAUSE], "ignore", "wait"),  # it comes back to its cells
    ("unlimited", [FOR_GOOD], "reclaim", "wait"),
    ("unlimited", [{"t": 100, "robot": 1, "do": "slow", "factor": 0.5}], "ignore", "wait"),
    (30.0, [PAUSE, FAIL], "reclaim", "rendezvous"),
])
def test_auto_is_chosen_from_the_scenario_and_written_as_chosen(range_m, events, failures, idle):
    for written in ({}, {"failures": "auto", "idle": "auto"}):  # left out or written: the same
        sc = validate_scenario(three(range_m, events, **written))
        assert (sc.algorithm.failures, sc.algorithm.idle) == (failures, idle)
        section = sc.to_dict()["algorithm"]
        assert (section["failures"], section["idle"]) == (failures, idle)
        again = validate_scenario(sc.to_dict(), "<again>")
        assert again.to_dict() == sc.to_dict()  # resolving again: no change
        assert Scenario(**three(range_m, events, **written)) == sc  # constructed, not loaded


@pytest.mark.parametrize(("change", "failures", "idle"), [
    (["comm.range=80"], "ignore", "rendezvous"),
    (["events=[{t: 800, robot: 2, do: fail}]"], "reclaim", "wait"),
])
def test_auto_is_chosen_again_for_a_validated_scenario_changed_by_overrides(change, failures,
                                                                           idle, tmp_path):
    """A Scenario object changed by overrides chooses as the same data as a mapping does, and
    result.json records what it chose; a value written in the scenario stays as written."""
    sc = validate_scenario(three())
    assert (sc.algorithm.failures, sc.algorithm.idle) == ("ignore", "wait")
    for source in (sc, three()):
        changed = load(source, overrides=change)
        assert (changed.algorithm.failures, changed.algorithm.idle) == (failures, idle)
        assert load(changed, seed=5).algorithm == changed.algorithm
    r = mdcpp_sim.run(sc, overrides=change, out=tmp_path / "run", figures=False, report=False)
    written = json.loads((tmp_path / "run" / "result.json").read_text())["config"]["algorithm"]
    assert (written["failures"], written["idle"]) == (failures, idle) == (
        r.result["config"]["algorithm"]["failures"], r.result["config"]["algorithm"]["idle"])
    kept = validate_scenario(three(failures="ignore", idle="wait"))
    assert load(kept, overrides=change).algorithm == kept.algorithm


@pytest.mark.parametrize("written", [{"failures": "ignore"}, {"idle": "wait"},
                                     {"idle": "seek"}, {"failures": "ignore", "idle": "wait"}])
def test_a_value_written_in_the_scenario_is_kept(written):
    sc = validate_scenario(three(30.0, [FAIL], **written))
    chosen = {"failures": "reclaim", "idle": "rendezvous"} | written
    assert (sc.algorithm.failures, sc.algorithm.idle) == (chosen["failures"], chosen["idle"])


def test_an_algorithm_without_scenario_dependent_defaults_is_left_as_written():
    sc = validate_scenario(three(30.0, [FAIL]) | {"algorithm": {"name": "sweeping"}})
    assert sc.to_dict()["algorithm"] == {"name": "sweeping"}


@pytest.mark.parametrize(("idle", "recorded"), [(None, "rendezvous"), ("wait", "wait")])
def test_result_json_records_the_chosen_idle_mode(idle, recorded, tmp_path):
    data = three(30.0, **({} if idle is None else {"idle": idle}))
    r = mdcpp_sim.run(data, out=tmp_path / "run", figures=False, report=False)
    written = json.loads((tmp_path / "run" / "result.json").read_text())
    assert r.result["completed"] and written == r.result
    assert written["config"]["algorithm"]["idle"] == recorded
    assert written["config"]["algorithm"]["failures"] == "ignore"
    # the agents received it: robots beacon alive with rendezvous, never with wait
    assert ("alive" in written["messages"]["by_kind"]) == (recorded == "rendezvous")


@pytest.mark.slow
def test_a_failure_with_no_algorithm_settings_completes_with_every_cell_covered_once():
    """The paper's field and Table 1's team (scenarios/paper_fig3.yaml) with robot 2 failing at
    800 s and no option of MDCPP's written: its cells are taken over, and every cell is covered
    once."""
    data = read_yaml(ROOT / "scenarios" / "paper_fig3.yaml")
    data |= {"algorithm": {"name": "mdcpp"}, "events": [FAIL]}
    r = mdcpp_sim.run(data)
    res = r.result
    assert res["completed"], res.get("reason")
    assert res["config"]["algorithm"]["failures"] == "reclaim"
    assert res["failures"][0]["robot"] == 2 and res["failures"][0]["t"] == 800
    covered = collections.Counter(tuple(e["cell"]) for e in r.trace if e["type"] == "covered")
    assert len(covered) == 20 * 20 == res["cells_covered"]
    assert set(covered.values()) == {1}
    assert res["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    assert res["algorithm"]["reclaimed"]  # robot 2's cells, taken over in a round


def test_options_that_auto_leaves_idle_are_refused_saying_what_auto_chose():
    with pytest.raises(ScenarioError) as e:
        validate_scenario(three(presume_s=30.0), "s.yaml")
    assert str(e.value) == (
        "s.yaml: algorithm.presume_s: 30 is only used with algorithm.failures: reclaim "
        "(failures left to auto is ignore, as no robot fails in events); set that "
        "too, or drop presume_s")
    with pytest.raises(ScenarioError, match=r"heartbeat_s: 5 is only used with beacons: .* "
                       r"\(failures left to auto is ignore, as no robot fails in events; "
                       r"idle left to auto is wait, as comm.range is unlimited\)"):
        validate_scenario(three(heartbeat_s=5.0), "s.yaml")
    with pytest.raises(ScenarioError, match=r"unreported_cells: 'unlimited' is only used with "
                       r"algorithm.failures: reclaim; set that too"):
        validate_scenario(three(events=[FAIL], failures="ignore", unreported_cells="unlimited"))
    # where auto chooses the setting that reads them, they are taken
    assert validate_scenario(three(events=[FAIL], presume_s=30.0)).algorithm.presume_s == 30.0
    with pytest.raises(ScenarioError, match="presume_s: 30 is only used with"):
        validate_scenario(three(events=[PAUSE], presume_s=30.0))
    assert validate_scenario(three(30.0, heartbeat_s=5.0)).algorithm.heartbeat_s == 5.0


def test_an_event_at_or_after_the_end_of_the_run_is_no_failure():
    for t in (100, 5000):  # limits.max_time_s: 100
        late = {**FAIL, "t": t}
        sc = validate_scenario(three(events=[late]) | {"limits": {"max_time_s": 100}})
        assert not sc.facts().robot_fails and sc.robots_lost() == []
        assert sc.algorithm.failures == "ignore"
    sc = validate_scenario(three(events=[{**FAIL, "t": 99.5}]) | {"limits": {"max_time_s": 100}})
    assert sc.robots_lost() == [2] and sc.algorithm.failures == "reclaim"
    pause = {**PAUSE, "t": 100, "until": 400}  # would begin as the run ends
    assert not validate_scenario(three(events=[pause]) | {"limits": {"max_time_s": 100}}
                                 ).facts().robot_pauses


def test_the_note_on_failures_is_said_only_when_the_team_keeps_a_silent_robots_cells():
    said: list[str] = []
    note_failures(validate_scenario(three(events=[FAIL])), said.append)
    assert said == []
    note_failures(validate_scenario(three(events=[PAUSE])), said.append)  # it resumes
    assert said == []
    to_the_end = {**FOR_GOOD, "robot": 2, "until": 1000}
    note_failures(validate_scenario(three(events=[PAUSE, to_the_end], failures="ignore")
                                    | {"limits": {"max_time_s": 1000}}), said.append)
    assert len(said) == 1 and said.pop().startswith("note: robot 2 fails (events) and")
    note_failures(validate_scenario(three(events=[FAIL], failures="ignore")), said.append)
    assert len(said) == 1 and said[0].endswith("set algorithm.failures: reclaim")


def test_agents_as_processes_are_told_that_a_lost_one_leaves_its_cells():
    """The defaults do not change with where agents run (the same result wherever they do), so
    agents in processes the user starts get ``failures: ignore`` and a note saying so, unless
    the scenario chose ``reclaim`` (or a failure event made ``auto`` choose it)."""
    said: list[str] = []
    note_failures(validate_scenario(three()), said.append, processes=True)
    assert len(said) == 1 and said.pop().startswith("note: the agents are processes you start "
                                                    "(--agents external), and if one is lost")
    note_failures(validate_scenario(three()), said.append)
    note_failures(validate_scenario(three(failures="reclaim")), said.append, processes=True)
    note_failures(validate_scenario(three(events=[FAIL])), said.append, processes=True)
    assert said == []
