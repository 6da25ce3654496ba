"""``mdcpp ros2-bag`` (docs/ros2.md): the bag read back with ``rosbags`` (not the writer's
library) against the run's own records."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import TABLE1, scenario_dict
from fuzz_targets import run_cli
from ros2_checks import check_paper_run, expected_types, last_positions, trace_of
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from mdcpp_sim.errors import InputError
from mdcpp_sim.runner import run

TYPES = get_typestore(Stores.ROS2_KILTED)


def read_bag(bag: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, object]]]]:
    """Each topic's type, and its messages in the bag's order: (timestamp ns, message)."""
    out: dict[str, list[tuple[int, object]]] = {}
    with Reader(bag) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, TYPES.deserialize_cdr(raw, conn.msgtype)))
    latched = {"/map", "/mdcpp/coverage", "/mdcpp/ownership"} | {
        t for t in qos if t.endswith("/plan")}
    assert {t for t, q in qos.items() if q[0].durability.name == "TRANSIENT_LOCAL"} == latched
    return types, out


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper") / "run"
    run(str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"), out=out,
        figures=False, report=False, say=lambda text: None)
    code, err = run_cli(["ros2-bag", str(out)])
    assert code == 0, err
    return out


def test_the_paper_run_as_a_bag(paper_run):
    result = json.loads((paper_run / "result.json").read_text())
    types, topics = read_bag(paper_run / "ros2_bag")
    robots = [r["id"] for r in result["robots"]]
    assert types == expected_types(robots)
    check_paper_run(paper_run, topics)
    # the bag holds all of it: the clock from 0 every second, the grids from the start
    ticks = [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in topics["/clock"]]
    assert ticks[:3] == [0.0, 1.0, 2.0]
    assert topics["/mdcpp/coverage"][0][1].data.tolist() == [0] * 400
    partitions = sum(e["type"] == "partition" for e in trace_of(paper_run))
    ownership = topics["/mdcpp/ownership"]
    assert len(ownership) == 1 + partitions and ownership[0][1].data.tolist() == [0] * 400
    plans = sum(e["type"] == "plan" for e in trace_of(paper_run))
    assert sum(len(topics[f"/robot_{r}/plan"]) for r in robots) == plans
    # poses at least once a second while moving
    for robot_id in robots:
        stamps = [t for t, _ in topics[f"/robot_{robot_id}/pose"]]
        assert stamps == sorted(stamps)
        assert max(b - a for a, b in zip(stamps, stamps[1:], strict=False)) <= 1e9 + 1
    lines = [m.msg for _, m in topics["/rosout"]]
    assert lines[0].startswith("paper-fig3 - mdcpp - seed 7: 400 cells, 100 with targets")
    # header stamps are the bag's timestamps
    for name, msgs in topics.items():
        if name == "/mdcpp/markers":
            assert all(t == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                       for t, array in msgs for m in array.markers)
        elif name != "/clock":
            assert all(t == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                       if hasattr(m, "header") else t == m.stamp.sec * 10**9 + m.stamp.nanosec
                       for t, m in msgs)


def test_the_same_records_give_the_same_bag(paper_run):
    bag = paper_run / "ros2_bag"
    first = {p.name: p.read_bytes() for p in bag.iterdir()}
    code, err = run_cli(["ros2-bag", str(paper_run)])
    assert code == 0, err
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == first
    assert not (paper_run / "ros2_bag.part").exists()


def test_a_map_with_blocked_cells_and_an_origin(tmp_path):
    data = scenario_dict(seed=3)
    data["grid"] = {"nx": 4, "ny": 3, "cell": 2.0, "blocked": [[1, 1], [2, 1]],
                    "origin": [100.0, -50.0]}
    data["robots"] = {"start": [0.0, 0.0], "jitter": 0.0, "team": TABLE1[:2]}
    data["targets"] = {"cells": [[0, 0]]}
    out = tmp_path / "run"
    run(data, out=out, figures=False, report=False, say=lambda text: None)
    code, err = run_cli(["ros2-bag", str(out)])
    assert code == 0, err
    _, topics = read_bag(out / "ros2_bag")
    [(_, grid)] = topics["/map"]
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (4, 3, 2.0)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (100.0, -50.0)
    # row by row from the lower-left cell: (1, 1) and (2, 1) are indices 5 and 6
    assert [i for i, v in enumerate(grid.data) if v == 100] == [5, 6]
    assert [i for i, v in enumerate(topics["/mdcpp/coverage"][0][1].data) if v < 0] == [5, 6]
    final = last_positions(out)
    for robot_id, (x, y) in final.items():
        p = topics[f"/robot_{robot_id}/pose"][-1][1].pose.position
        assert (p.x, p.y) == pytest.approx((100.0 + x, -50.0 + y), abs=1e-9)


def test_not_a_run_folder_is_one_line(tmp_path):
    code, err = run_cli(["ros2-bag", str(tmp_path / "nothing")])
    assert code == 2 and err.strip() == f"mdcpp: error: {tmp_path / 'nothing'}: no such folder"
    code, err = run_cli(["ros2-bag", str(tmp_path)])
    assert code == 2 and "no trace.jsonl" in err and "Traceback" not in err


def test_force_replaces_a_bag_with_the_run_and_keeps_other_files(tmp_path):
    data = scenario_dict(seed=1)
    out = tmp_path / "run"
    run(data, out=out, figures=False, report=False, say=lambda text: None)
    assert run_cli(["ros2-bag", str(out)])[0] == 0
    run(data, out=out, force=True, figures=False, report=False, say=lambda text: None)
    assert not (out / "ros2_bag").exists()
    # a bag folder holding something else is the user's: refused, nothing removed
    assert run_cli(["ros2-bag", str(out)])[0] == 0
    (out / "ros2_bag" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="ros2_bag holds others"):
        run(data, out=out, force=True, figures=False, report=False, say=lambda text: None)
    assert (out / "result.json").exists() and (out / "ros2_bag" / "notes.txt").exists()


@pytest.mark.slow
def test_run_ros2_bag_writes_the_bag_of_the_run(tmp_path, paper_run):
    out = tmp_path / "run"
    code, err = run_cli(["run", str(Path(__file__).resolve().parents[1] / "scenarios"
                                    / "paper_fig3.yaml"), "--out", str(out), "--no-figures",
                         "--no-report", "--quiet", "--ros2-bag"])
    assert code == 0, err
    bag = {p.name: p.read_bytes() for p in (out / "ros2_bag").iterdir()}
    assert bag == {p.name: p.read_bytes() for p in (paper_run / "ros2_bag").iterdir()}


def test_without_the_extra_nothing_runs_and_the_error_names_it(tmp_path, monkeypatch, paper_run):
    monkeypatch.setitem(sys.modules, "mcap_ros2.writer", None)  # as if not installed
    code, err = run_cli(["ros2-bag", str(paper_run)])
    assert code == 2 and "install mdcpp-sim's ros2 extra" in err
    out = tmp_path / "run"
    code, err = run_cli(["run", str(Path(__file__).resolve().parents[1] / "scenarios"
                                    / "paper_fig3.yaml"), "--out", str(out), "--ros2-bag"])
    assert code == 2 and err.startswith("mdcpp: error: --ros2-bag needs mcap-ros2-support")
    assert not out.exists()


def test_a_bag_folder_that_is_not_a_bag_is_refused_and_kept(paper_run, tmp_path):
    import shutil

    run_dir = tmp_path / "copy"
    shutil.copytree(paper_run, run_dir, ignore=shutil.ignore_patterns("ros2_bag"))
    (run_dir / "ros2_bag").mkdir()
    (run_dir / "ros2_bag" / "notes.txt").write_text("mine")
    code, err = run_cli(["ros2-bag", str(run_dir)])
    assert code == 2 and "holds more than a bag (notes.txt)" in err
    assert [p.name for p in (run_dir / "ros2_bag").iterdir()] == ["notes.txt"]
    shutil.rmtree(run_dir / "ros2_bag")
    (run_dir / "ros2_bag").symlink_to(tmp_path)
    code, err = run_cli(["ros2-bag", str(run_dir)])
    assert code == 2 and "not a bag's folder (a file or a link)" in err
    assert (run_dir / "ros2_bag").is_symlink() and not (run_dir / "ros2_bag.part").exists()


@pytest.mark.slow
def test_links_are_the_pairs_in_range(tmp_path):
    """At 80 m, every second's links are the pairs of robots within 80 m of each other, from the
    spheres' own positions; the last ones from where the trace leaves the robots."""
    out = tmp_path / "run"
    run(str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"), out=out,
        overrides=["comm.range=80"], figures=False, report=False, say=lambda text: None)
    assert run_cli(["ros2-bag", str(out)])[0] == 0
    _, topics = read_bag(out / "ros2_bag")
    counts = set()
    for _, array in topics["/mdcpp/markers"]:
        by = {m.ns: m for m in array.markers}
        if "robots" not in by:
            continue
        where = [(p.x, p.y) for p in by["robots"].points]
        want = {frozenset((a, b)) for n, a in enumerate(where) for b in where[n + 1:]
                if math.dist(a, b) <= 80.0}
        pts = [(p.x, p.y) for p in by["links"].points]
        got = {frozenset((pts[k], pts[k + 1])) for k in range(0, len(pts), 2)}
        assert got == want
        counts.add(len(got))
    assert 0 in counts and max(counts) > 1  # the range mattered
    final = last_positions(out)
    last = [(p.x, p.y) for p in topics["/mdcpp/markers"][-1][1].markers[0].points]
    assert [c for r in sorted(final) for c in final[r]] == pytest.approx(
        [c for p in last for c in p], abs=1e-9)


def test_the_shipped_rviz_config_shows_the_paper_team_s_topics_as_they_are_offered():
    """``mdcpp.rviz`` parses, is in the frame ``map``, and subscribes only to topics a run of
    the paper's team publishes, each with a QoS its publisher offers; every topic a display
    can show has one."""
    import yaml

    from mdcpp_sim.output.ros2_scene import RVIZ_CONFIG, topics

    config = yaml.safe_load(RVIZ_CONFIG.read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "map"
    published = topics([1, 2, 3, 4])
    shown = {}
    for display in manager["Displays"]:
        assert display["Class"].startswith("rviz_default_plugins/")
        if "Topic" in display:
            t = display["Topic"]
            shown[t["Value"]] = t
    assert set(shown) == set(published) - {"/clock", "/rosout"}
    for name, t in shown.items():
        _, qos = published[name]
        assert t["Durability Policy"] == ("Transient Local" if qos.latched else "Volatile"), name
        assert t["Reliability Policy"] == "Reliable" and t["History Policy"] == "Keep Last"


def small_run(tmp_path: Path) -> Path:
    out = tmp_path / "run"
    run(scenario_dict(seed=1), out=out, figures=False, report=False, say=lambda text: None)
    return out


def clock_of(topics: dict) -> list[float]:
    return [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in topics["/clock"]]


def test_an_event_after_the_runs_end_is_skipped_and_the_clock_ends_at_the_end(tmp_path):
    out = small_run(tmp_path)
    end = json.loads((out / "result.json").read_text())["end_time_s"]
    with (out / "trace.jsonl").open("a") as f:
        f.write(json.dumps({"t": 2**32 - 1, "type": "covered", "robot": 1, "cell": [0, 0],
                            "targets": False}) + "\n")
    code, err = run_cli(["ros2-bag", str(out)])
    assert code == 0 and f"a 'covered' event after the run's end (t={end:g} s)" in err
    ticks = clock_of(read_bag(out / "ros2_bag")[1])
    assert ticks == [*map(float, range(math.floor(end) + 1)), pytest.approx(end, abs=1e-9)]


def test_a_run_ending_past_ros2_time_is_one_line(tmp_path):
    out = small_run(tmp_path)
    result = json.loads((out / "result.json").read_text())
    result["end_time_s"] = 2.0**31
    (out / "result.json").write_text(json.dumps(result))
    code, err = run_cli(["ros2-bag", str(out)])
    assert (code, err) == (2, f"mdcpp: error: {out / 'result.json'}: end_time_s: a ROS 2 bag's "
                              f"times end before 2147483648 s (builtin_interfaces/Time's "
                              f"seconds are 32-bit)\n")
    assert not (out / "ros2_bag").exists() and not (out / "ros2_bag.part").exists()


@pytest.mark.slow
def test_a_run_longer_than_max_ticks_seconds_ticks_fewer_times(tmp_path):
    """A run that went on to 250,000 s (as one stalled until its time limit does) ticks every
    3 s: 83,334 ticks and the end's, never a message a second held in memory."""
    from mdcpp_sim.output.ros2_scene import MAX_TICKS

    out = small_run(tmp_path)
    result = json.loads((out / "result.json").read_text())
    result["end_time_s"] = 250_000.0
    (out / "result.json").write_text(json.dumps(result))
    assert run_cli(["ros2-bag", str(out)])[0] == 0
    _, topics = read_bag(out / "ros2_bag")
    ticks = clock_of(topics)
    assert MAX_TICKS == 100_000 and len(ticks) == 83_334 + 1
    assert ticks[:3] == [0.0, 3.0, 6.0] and ticks[-2:] == [249_999.0, 250_000.0]
    assert len(topics["/mdcpp/markers"]) < 83_334 + 100  # the robots' at each tick, and cells


@pytest.mark.parametrize("left", ["fifo", "link", "file", "folder"])
def test_what_a_killed_write_left_is_replaced_never_opened_or_followed(tmp_path, left):
    out = small_run(tmp_path)
    part, elsewhere = out / "ros2_bag.part", tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep").write_text("mine")
    if left == "fifo":
        os.mkfifo(part)
    elif left == "link":
        part.symlink_to(elsewhere)
    elif left == "file":
        part.write_text("half")
    else:
        part.mkdir()
        os.mkfifo(part / "ros2_bag_0.mcap")
    r = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "ros2-bag", str(out)],
                       capture_output=True, text=True, timeout=60)  # a FIFO opened: a hang
    assert r.returncode == 0, r.stderr
    assert not part.exists() and not part.is_symlink() and (out / "ros2_bag").is_dir()
    assert [p.name for p in elsewhere.iterdir()] == ["keep"]
