"""ROS 2 bodies (``mdcpp run --ros2-body``, docs/ros2.md "ROS 2 robots"): a team whose robots
are ``mdcpp ros2-robot`` nodes in processes of their own, the kernel following their odometry
in real time (scaled)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import pytest
import yaml

pytest.importorskip("rclpy", reason="ROS 2 bodies need rclpy: the ros2 extra is not installed")
pytestmark = [pytest.mark.slow, pytest.mark.processes,
              pytest.mark.filterwarnings("ignore::DeprecationWarning:lark")]  # rclpy's parser

from rosbags.typesys import Stores, get_typestore  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TYPES = get_typestore(Stores.ROS2_KILTED)
CELL = 5.0
SCENARIO = {
    "name": "ros2-two", "seed": 1,
    "grid": {"nx": 4, "ny": 4, "cell": CELL},
    "targets": {"cells": [[0, 0], [3, 3]]},
    "robots": {"start": [0.0, 0.0], "jitter": 0.0, "team": [
        {"id": 1, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.10},
        {"id": 2, "alpha": 1.0, "v_max": 2.0, "v_det": 0.8, "v_int": 0.12}]},
    "algorithm": {"name": "mdcpp", "failures": "reclaim"},
}
HANG_GUARD_S = 120  # only against a hang: the tests wait for processes and files


@pytest.fixture
def ros_env() -> dict[str, str]:
    """A ROS domain of this test worker's own, on this host only."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return {**os.environ, "ROS_DOMAIN_ID": str(40 + int(worker.removeprefix("gw") or 0) % 30),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.fixture
def processes():
    """Processes a test starts, killed at its end if they are still there."""
    started: list[subprocess.Popen] = []
    yield started
    for p in started:
        if p.poll() is None:
            p.kill()
        p.wait()


def mdcpp(*args: str, env: dict[str, str], **kw) -> subprocess.Popen:  # noqa: ANN003
    return subprocess.Popen([sys.executable, "-m", "mdcpp_sim.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def robots(processes: list, env: dict[str, str], scale: float, start=(0.0, 0.0)) -> None:  # noqa: ANN001
    for k, speed in ((1, 2.0), (2, 1.5)):
        p = mdcpp("ros2-robot", "--namespace", f"/robot_{k}", "--speed", str(speed),
                  "--time-scale", str(scale), "--start", *map(str, start), env=env)
        processes.append(p)
        assert p.stdout.readline().startswith(f"ros2 robot /robot_{k}: at")


def run(tmp_path: Path, env: dict[str, str], scale: float, agents: str = "inprocess"
        ) -> subprocess.Popen:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    return mdcpp("run", str(path), "--out", str(tmp_path / "run"), "--no-figures",
                 "--no-report", "--quiet", "--ros2-body", "1=/robot_1", "--ros2-body",
                 "2=/robot_2", "--time-scale", str(scale), "--agents", agents, env=env)


def trace(tmp_path: Path) -> list[dict]:
    return [json.loads(line) for line in (tmp_path / "run" / "trace.jsonl").open()]


def centre(cell: list[int]) -> tuple[float, float]:
    return ((cell[0] + 0.5) * CELL, (cell[1] + 0.5) * CELL)


@pytest.mark.parametrize("agents", ["inprocess", "spawn"])
def test_a_team_of_ros2_robots_covers_every_cell_once_where_their_odometry_went(
        tmp_path, ros_env, processes, agents):
    """The same agents, in the kernel's process or in their own, drive ROS 2 robots."""
    spec = tmp_path / "topics.json"
    spec.write_text(json.dumps({f"/robot_{k}/odom": ["nav_msgs/msg/Odometry", False]
                                for k in (1, 2)}))
    listener = subprocess.Popen([sys.executable, str(ROOT / "tests" / "ros2_listener.py"),
                                 str(spec), str(tmp_path / "odom.msgpack"), "/robot_2/odom"],
                                env=ros_env, stdout=subprocess.PIPE, text=True)
    processes.append(listener)
    assert listener.stdout.readline().strip() == "listening"
    robots(processes, ros_env, scale=20.0)
    # the run starts once the listener hears both robots (they publish as they stand)
    assert sorted(listener.stdout.readline().strip() for _ in range(2)) == [
        "heard /robot_1/odom", "heard /robot_2/odom"]
    r = run(tmp_path, ros_env, scale=20.0, agents=agents)
    assert r.wait(timeout=HANG_GUARD_S) == 0, r.stderr.read()
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["completed"] and result["invariants"]["double_covered_cells"] == 0
    events = trace(tmp_path)
    covered = [e for e in events if e["type"] == "covered"]
    assert sorted(tuple(e["cell"]) for e in covered) == [(i, j) for i in range(4)
                                                          for j in range(4)]
    # a cell is reported once the robot's odometry has reached its centre: the robot's last
    # move before it ends there
    last: dict[int, dict] = {}
    for e in events:
        if e["type"] == "move":
            last[e["robot"]] = e
        elif e["type"] == "covered":
            assert tuple(last[e["robot"]]["to"]) == pytest.approx(centre(e["cell"]))
    # and the robots' own odometry, as another node heard it, passed through each of them
    for p in processes[1:]:
        p.terminate()
    assert listener.wait(timeout=HANG_GUARD_S) == 0
    heard = msgpack.unpackb((tmp_path / "odom.msgpack").read_bytes())
    for k in (1, 2):
        went = {(round(m.pose.pose.position.x, 6), round(m.pose.pose.position.y, 6))
                for m in (TYPES.deserialize_cdr(raw, "nav_msgs/msg/Odometry")
                          for raw in heard[f"/robot_{k}/odom"])}
        mine = [tuple(round(v, 6) for v in centre(e["cell"])) for e in covered
                if e["robot"] == k]
        assert mine and set(mine) <= went


def test_a_robot_whose_node_dies_fails_and_the_team_takes_its_cells_over(
        tmp_path, ros_env, processes):
    robots(processes, ros_env, scale=5.0)
    r = run(tmp_path, ros_env, scale=5.0)
    part = tmp_path / "run" / "trace.jsonl.part"
    deadline = time.monotonic() + HANG_GUARD_S
    while not (part.exists() and b'"type":"covered","robot":2' in part.read_bytes()):
        assert r.poll() is None and time.monotonic() < deadline, r.stderr.read()
        time.sleep(0.02)
    processes[1].kill()  # robot 2's node, while robot 2 has cells left
    assert r.wait(timeout=HANG_GUARD_S) == 0, r.stderr.read()
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    [failure] = result["failures"]
    assert failure["robot"] == 2 and "sent no odometry" in failure["reason"]
    assert result["completed"] and result["invariants"]["double_covered_cells"] == 0
    assert sorted(tuple(e["cell"]) for e in trace(tmp_path) if e["type"] == "covered") == [
        (i, j) for i in range(4) for j in range(4)]


def test_a_robot_that_is_not_where_the_scenario_starts_it_is_a_setup_error(
        tmp_path, ros_env, processes):
    robots(processes, ros_env, scale=1.0, start=(7.0, 3.0))
    r = run(tmp_path, ros_env, scale=1.0)
    assert r.wait(timeout=HANG_GUARD_S) == 1
    err = r.stderr.read()
    assert "--ros2-body 1=/robot_1: its odometry puts it at (7, 3), but robot 1 starts at " \
           "(0, 0) in frame map: start the robot there" in err
    assert "Traceback" not in err


def test_odometry_far_off_the_field_or_not_a_number_is_not_heard(tmp_path, ros_env, processes):
    """A third node floods robot 2's odometry topic with positions that are no robot's: the run
    goes on from the robot's own, and its records stay finite."""
    robots(processes, ros_env, scale=20.0)
    forger = subprocess.Popen([sys.executable, str(ROOT / "tests" / "ros2_forger.py"),
                               "/robot_2/odom"], env=ros_env, stdout=subprocess.PIPE, text=True)
    processes.append(forger)
    assert forger.stdout.readline().strip() == "forging"
    r = run(tmp_path, ros_env, scale=20.0)
    assert r.wait(timeout=HANG_GUARD_S) == 0, r.stderr.read()
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["completed"] and result["failures"] == []
    assert all(0 < rb["distance_m"] < 1e4 for rb in result["robots"])
    for e in trace(tmp_path):
        if e["type"] == "move":
            assert all(-CELL <= v <= 5 * CELL for v in e["from"] + e["to"]), e
