"""``mdcpp ros2-bag`` (docs/ros2.md): the bag read back with ``rosbags`` (not the writer's
library) against the run's own records."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from conftest import TABLE1, scenario_dict
from fuzz_targets import run_cli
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
    assert qos["/map"][0].durability.name == "TRANSIENT_LOCAL"
    return types, out


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper") / "run"
    run(str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"), out=out,
        figures=False, report=False, say=lambda text: None)
    code, err = run_cli(["ros2-bag", str(out)])
    assert code == 0, err
    return out


def last_positions(run_dir: Path) -> dict[int, tuple[float, float]]:
    """Each robot's position at the end of the run, from trace.jsonl: its last part's end, or
    where it was at the run's end if the part was still going."""
    end = json.loads((run_dir / "result.json").read_text())["end_time_s"]
    last: dict[int, dict] = {}
    for line in (run_dir / "trace.jsonl").read_text().splitlines():
        e = json.loads(line)
        if e["type"] == "move":
            last[e["robot"]] = e
    out = {}
    for robot_id, e in last.items():
        span = e["until"] - e["t"]
        s = 1.0 if span <= 0 else min(1.0, (end - e["t"]) / span)
        out[robot_id] = (e["from"][0] + s * (e["to"][0] - e["from"][0]),
                         e["from"][1] + s * (e["to"][1] - e["from"][1]))
    return out


def test_the_paper_run_as_a_bag(paper_run):
    result = json.loads((paper_run / "result.json").read_text())
    types, topics = read_bag(paper_run / "ros2_bag")
    robots = [r["id"] for r in result["robots"]]
    assert types == {"/map": "nav_msgs/msg/OccupancyGrid",
                     "/mdcpp/coverage": "nav_msgs/msg/OccupancyGrid",
                     "/mdcpp/ownership": "nav_msgs/msg/OccupancyGrid",
                     "/rosout": "rcl_interfaces/msg/Log", "/clock": "rosgraph_msgs/msg/Clock",
                     **{f"/robot_{i}/pose": "geometry_msgs/msg/PoseStamped" for i in robots}}
    # the map: 20 x 20 cells of 10 m, none blocked, at the grid's corner
    [(t0, grid)] = topics["/map"]
    assert t0 == 0 and (grid.info.width, grid.info.height, grid.info.resolution) == (20, 20, 10.0)
    assert grid.data.tolist() == [0] * 400 and grid.header.frame_id == "map"
    # the clock: every second, monotone, ending at the coverage time
    ticks = [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in topics["/clock"]]
    assert ticks == sorted(ticks) and ticks[:3] == [0.0, 1.0, 2.0]
    assert ticks[-1] == pytest.approx(result["coverage_time_s"], abs=1e-9)
    # coverage ends with every cell covered; it never uncovers one
    grids = [m.data.tolist() for _, m in topics["/mdcpp/coverage"]]
    assert grids[0] == [0] * 400 and grids[-1] == [100] * 400
    assert all(sum(a) <= sum(b) for a, b in zip(grids, grids[1:], strict=False))
    # ownership: after the last partition, each cell's owner as the trace's partitions say
    # (robot k of the team in id order is 1 + k), one grid a partition and one at the start
    owner: dict[tuple[int, int], int] = {}
    partitions = 0
    for line in (paper_run / "trace.jsonl").read_text().splitlines():
        e = json.loads(line)
        if e["type"] == "partition":
            partitions += 1
            shares = [(int(r), c) for r, cells in e["cells"].items() for c in cells]
            shares += [(int(r), g) for r, g in (e.get("goals") or {}).items()]
            for r, (i, j) in shares:
                owner[(i, j)] = r
    ownership = topics["/mdcpp/ownership"]
    assert len(ownership) == 1 + partitions and ownership[0][1].data.tolist() == [0] * 400
    assert ownership[-1][1].data.tolist() == [robots.index(owner[(k % 20, k // 20)]) + 1
                                              for k in range(400)]
    # every robot's last pose is where the trace leaves it; poses at least once a second
    final = last_positions(paper_run)
    for robot_id in robots:
        poses = topics[f"/robot_{robot_id}/pose"]
        p = poses[-1][1].pose.position
        assert (p.x, p.y) == pytest.approx(final[robot_id], abs=1e-9)
        stamps = [t for t, _ in poses]
        assert stamps == sorted(stamps)
        assert max(b - a for a, b in zip(stamps, stamps[1:], strict=False)) <= 1e9 + 1
        q = poses[-1][1].pose.orientation
        assert q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0)
    # the log: the start first, the summary last
    lines = [m.msg for _, m in topics["/rosout"]]
    assert lines[0].startswith("paper-fig3 - mdcpp - seed 7: 400 cells, 100 with targets")
    assert lines[-1].startswith("covered 400/400 cells in 2677.9 s")
    # header stamps are the bag's timestamps
    for name, msgs in topics.items():
        if name != "/clock":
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
