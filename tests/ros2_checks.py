"""What the ROS 2 topics of a run must say, checked against the run's own records: for the bag
(read with ``rosbags``) and for the live topics (received by an ``rclpy`` node) alike. A
message is read by its fields only, so both libraries' messages pass."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

Topics = dict[str, list[tuple[int, object]]]
"""Each topic's messages in the order they came: (timestamp ns, message)."""


def trace_of(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "trace.jsonl").read_text().splitlines()]


def last_positions(run_dir: Path) -> dict[int, tuple[float, float]]:
    """Each robot's position at the end of the run, from trace.jsonl: its last part's end, or
    where it was at the run's end if the part was still going."""
    end = json.loads((run_dir / "result.json").read_text())["end_time_s"]
    last: dict[int, dict] = {}
    for e in trace_of(run_dir):
        if e["type"] == "move":
            last[e["robot"]] = e
    out = {}
    for robot_id, e in last.items():
        span = e["until"] - e["t"]
        s = 1.0 if span <= 0 else min(1.0, (end - e["t"]) / span)
        out[robot_id] = (e["from"][0] + s * (e["to"][0] - e["from"][0]),
                         e["from"][1] + s * (e["to"][1] - e["from"][1]))
    return out


def expected_types(robots: list[int]) -> dict[str, str]:
    return {"/map": "nav_msgs/msg/OccupancyGrid",
            "/mdcpp/coverage": "nav_msgs/msg/OccupancyGrid",
            "/mdcpp/ownership": "nav_msgs/msg/OccupancyGrid",
            "/mdcpp/markers": "visualization_msgs/msg/MarkerArray",
            "/rosout": "rcl_interfaces/msg/Log", "/clock": "rosgraph_msgs/msg/Clock",
            **{f"/robot_{i}/pose": "geometry_msgs/msg/PoseStamped" for i in robots},
            **{f"/robot_{i}/plan": "nav_msgs/msg/Path" for i in robots}}


def _seconds(stamp: object) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _latest(topics: Topics, space: str) -> dict[int, object]:
    """The latest marker of each id in namespace ``space``."""
    out: dict[int, object] = {}
    for _, array in topics["/mdcpp/markers"]:
        for m in array.markers:
            if m.ns == space:
                out[m.id] = m
    return out


def check_paper_run(run_dir: Path, topics: Topics) -> None:
    """The topics of ``scenarios/paper_fig3.yaml``'s run in ``run_dir`` (20 x 20 cells of 10 m,
    none blocked, four robots at unlimited range): each topic's last word against the trace."""
    result = json.loads((run_dir / "result.json").read_text())
    robots = [r["id"] for r in result["robots"]]
    trace = trace_of(run_dir)
    # the map: 20 x 20 cells of 10 m, none blocked, at the grid's corner
    [(t0, grid)] = topics["/map"]
    assert t0 == 0 and (grid.info.width, grid.info.height, grid.info.resolution) == (20, 20, 10.0)
    assert grid.data.tolist() == [0] * 400 and grid.header.frame_id == "map"
    # the clock: every second, monotone, ending at the coverage time
    ticks = [_seconds(m.clock) for _, m in topics["/clock"]]
    assert ticks == sorted(ticks) and ticks[-1] == pytest.approx(result["coverage_time_s"],
                                                                 abs=1e-9)
    # coverage ends with every cell covered; it never uncovers one
    grids = [m.data.tolist() for _, m in topics["/mdcpp/coverage"]]
    assert grids[-1] == [100] * 400
    assert all(sum(a) <= sum(b) for a, b in zip(grids, grids[1:], strict=False))
    # ownership after the last partition: each cell's owner as the trace's partitions say
    # (robot k of the team in id order is 1 + k)
    owner: dict[tuple[int, int], int] = {}
    for e in trace:
        if e["type"] == "partition":
            shares = [(int(r), c) for r, cells in e["cells"].items() for c in cells]
            shares += [(int(r), g) for r, g in (e.get("goals") or {}).items()]
            for r, (i, j) in shares:
                owner[(i, j)] = r
    assert topics["/mdcpp/ownership"][-1][1].data.tolist() == [
        robots.index(owner[(k % 20, k // 20)]) + 1 for k in range(400)]
    # every robot's last pose is where the trace leaves it, and its marker too
    final = last_positions(run_dir)
    [spheres] = _latest(topics, "robots").values()
    assert len(spheres.points) == len(robots) and len(spheres.colors) == len(robots)
    for k, robot_id in enumerate(robots):
        p = topics[f"/robot_{robot_id}/pose"][-1][1].pose.position
        assert (p.x, p.y) == pytest.approx(final[robot_id], abs=1e-9)
        q = topics[f"/robot_{robot_id}/pose"][-1][1].pose.orientation
        assert q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0)
        s = spheres.points[k]
        assert (s.x, s.y) == pytest.approx(final[robot_id], abs=1e-9)
    # each robot's last plan is its last plan event: its start, then its cells' centres
    for robot_id in robots:
        plan = [e for e in trace if e["type"] == "plan" and e["robot"] == robot_id][-1]
        want = [*plan["start"]] + [v for i, j in plan["cells"]
                                   for v in (10.0 * i + 5.0, 10.0 * j + 5.0)]
        _, path = topics[f"/robot_{robot_id}/plan"][-1]
        got = [v for p in path.poses for v in (p.pose.position.x, p.pose.position.y)]
        assert got == pytest.approx(want) and path.header.frame_id == "map"
    # at unlimited range no links are drawn; the first partition's cells are every cell
    assert not _latest(topics, "links")
    first_cells = next(array for _, array in topics["/mdcpp/markers"]
                       if any(m.ns == "cells" for m in array.markers))
    assert sorted(m.id for m in first_cells.markers) == robots
    assert sum(len(m.points) for m in first_cells.markers) == 400
    # the log: the summary last
    lines = [m.msg for _, m in topics["/rosout"]]
    assert lines[-1].startswith("covered 400/400 cells in 2677.9 s")
