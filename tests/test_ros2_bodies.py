"""ROS 2 bodies (``mdcpp run --ros2-body``, docs/ros2.md "ROS 2 robots"): a team whose robots
are ``mdcpp ros2-robot`` nodes in processes of their own, the kernel following their odometry
in real time (scaled)."""

from __future__ import annotations

import json
import math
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
AT_GOAL = CELL / 20  # the default arrival tolerance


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


def robots(processes: list, env: dict[str, str], scale: float, start=(0.0, 0.0),  # noqa: ANN001
           *more: str) -> None:
    for k, speed in ((1, 2.0), (2, 1.5)):
        p = mdcpp("ros2-robot", "--namespace", f"/robot_{k}", "--speed", str(speed),
                  "--time-scale", str(scale), "--start", *map(str, start), *more, env=env)
        processes.append(p)
        assert p.stdout.readline().startswith(f"ros2 robot /robot_{k}: at")


def run(processes: list, tmp_path: Path, env: dict[str, str], scale: float, *more: str,
        agents: str = "inprocess") -> subprocess.Popen:
    """The two-robot run on robots 1 and 2's nodes (killed at the test's end if still there:
    its goals would reach the next test's robots)."""
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    r = mdcpp("run", str(path), "--out", str(tmp_path / "run"), "--no-figures", "--no-report",
              "--quiet", "--ros2-body", "1=/robot_1", "--ros2-body", "2=/robot_2",
              "--time-scale", str(scale), "--agents", agents, *more, env=env)
    processes.append(r)
    return r


def forger(processes: list, env: dict[str, str], *args: str) -> subprocess.Popen:
    """A third node forging messages (tests/ros2_forger.py), once its publisher exists."""
    p = subprocess.Popen([sys.executable, str(ROOT / "tests" / "ros2_forger.py"), *args],
                         env=env, stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
    processes.append(p)
    assert p.stdout.readline().strip() == "forging"
    return p


def wait_in_trace(tmp_path: Path, r: subprocess.Popen, text: bytes) -> None:
    """Return once the run's trace, as it is written, holds ``text``."""
    part = tmp_path / "run" / "trace.jsonl.part"
    deadline = time.monotonic() + HANG_GUARD_S
    while not (part.exists() and text in part.read_bytes()):
        assert r.poll() is None and time.monotonic() < deadline, r.stderr.read()
        time.sleep(0.02)


def completed(tmp_path: Path, r: subprocess.Popen) -> dict:
    """The run's result, once it exited 0 having covered every cell once."""
    assert r.wait(timeout=HANG_GUARD_S) == 0, r.stderr.read()
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["completed"] and result["invariants"]["double_covered_cells"] == 0
    assert sorted(tuple(e["cell"]) for e in trace(tmp_path) if e["type"] == "covered") == [
        (i, j) for i in range(4) for j in range(4)]
    return result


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
    r = run(processes, tmp_path, ros_env, 20.0, agents=agents)
    completed(tmp_path, r)
    events = trace(tmp_path)
    covered = [e for e in events if e["type"] == "covered"]
    # a cell is reported once the robot's odometry has come within the tolerance of its
    # centre: the robot's last move before it ends there
    last: dict[int, dict] = {}
    for e in events:
        if e["type"] == "move":
            last[e["robot"]] = e
        elif e["type"] == "covered":
            assert math.dist(last[e["robot"]]["to"], centre(e["cell"])) <= AT_GOAL
    # and the robots' own odometry, as another node heard it, came that near each of them
    for p in processes[1:]:
        p.terminate()
    assert listener.wait(timeout=HANG_GUARD_S) == 0
    heard = msgpack.unpackb((tmp_path / "odom.msgpack").read_bytes())
    for k in (1, 2):
        went = [(m.pose.pose.position.x, m.pose.pose.position.y)
                for m in (TYPES.deserialize_cdr(raw, "nav_msgs/msg/Odometry")
                          for raw in heard[f"/robot_{k}/odom"])]
        mine = [centre(e["cell"]) for e in covered if e["robot"] == k]
        assert mine and all(min(math.dist(c, p) for p in went) <= AT_GOAL for c in mine)


def test_a_robot_whose_node_dies_fails_and_the_team_takes_its_cells_over(
        tmp_path, ros_env, processes):
    robots(processes, ros_env, scale=5.0)
    r = run(processes, tmp_path, ros_env, 5.0)
    wait_in_trace(tmp_path, r, b'"type":"covered","robot":2')
    processes[1].kill()  # robot 2's node, while robot 2 has cells left
    [failure] = completed(tmp_path, r)["failures"]
    assert failure["robot"] == 2 and "sent no odometry" in failure["reason"]


def test_a_robot_that_is_not_where_the_scenario_starts_it_is_a_setup_error(
        tmp_path, ros_env, processes):
    robots(processes, ros_env, scale=1.0, start=(7.0, 3.0))
    r = run(processes, tmp_path, ros_env, scale=1.0)
    assert r.wait(timeout=HANG_GUARD_S) == 1
    err = r.stderr.read()
    assert "--ros2-body 1=/robot_1: its odometry puts it at (7.000, 3.000), but robot 1 starts " \
           "at (0.000, 0.000) in frame map: start the robot there" in err
    assert "Traceback" not in err


def test_a_robot_whose_odometry_another_node_publishes_too_fails(tmp_path, ros_env, processes):
    """Mid-run, a third node floods robot 2's odometry topic with positions that are no
    robot's: which node is the robot is unknown, so it fails, its cells are taken over and
    the records stay finite (what the flood sent meanwhile was not heard)."""
    robots(processes, ros_env, scale=20.0)
    flood = forger(processes, ros_env, "odom", "/robot_2/odom", "later")
    r = run(processes, tmp_path, ros_env, 20.0)
    wait_in_trace(tmp_path, r, b'"type":"covered","robot":2')
    flood.stdin.write("go\n")  # robot 2 has cells left: it fails on its next look
    flood.stdin.flush()
    result = completed(tmp_path, r)
    [failure] = result["failures"]
    assert failure["robot"] == 2
    assert failure["reason"] == "two nodes publish /robot_2/odom: which is the robot is unknown"
    assert all(0 < rb["distance_m"] < 1e4 for rb in result["robots"])
    for e in trace(tmp_path):
        if e["type"] == "move":
            assert all(-CELL <= v <= 5 * CELL for v in e["from"] + e["to"]), e


def test_a_run_does_not_start_while_another_node_publishes_a_robots_odometry(
        tmp_path, ros_env, processes):
    robots(processes, ros_env, scale=1.0)
    forger(processes, ros_env, "odom", "/robot_2/odom")
    r = run(processes, tmp_path, ros_env, 1.0)
    assert r.wait(timeout=HANG_GUARD_S) == 1
    err = r.stderr.read()
    assert err.strip().splitlines() == [
        "mdcpp: error: --ros2-body 2=/robot_2: two nodes publish /robot_2/odom: stop all but "
        "the robot's"]


def test_a_robot_sent_elsewhere_by_another_node_is_sent_its_goal_again(
        tmp_path, ros_env, processes):
    """For a wall second a third node sends robot 2 to a point where no cell's centre is: it
    goes there, and the kernel's goal, sent again, brings it back to its work."""
    robots(processes, ros_env, scale=5.0)
    r = run(processes, tmp_path, ros_env, 5.0)
    wait_in_trace(tmp_path, r, b'"type":"covered","robot":2')
    thief = forger(processes, ros_env, "goal", "/robot_2/goal_pose", "10", "10", "1")
    assert thief.wait(timeout=HANG_GUARD_S) == 0
    result = completed(tmp_path, r)
    assert result["failures"] == []
    # it went there: a move of robot 2 ends within a cell of (10, 10), off every cell's centre
    assert any(math.dist(e["to"], (10, 10)) < 1.0 for e in trace(tmp_path)
               if e["type"] == "move" and e["robot"] == 2)


def test_goals_that_are_not_places_are_not_heard_by_a_robot(tmp_path, ros_env, processes):
    robots(processes, ros_env, scale=20.0)
    for k in (1, 2):
        nan = forger(processes, ros_env, "goal", f"/robot_{k}/goal_pose", "nan", "3", "0.3")
        assert nan.wait(timeout=HANG_GUARD_S) == 0
    completed(tmp_path, run(processes, tmp_path, ros_env, 20.0))


def test_robots_that_stop_within_a_tolerance_arrive_within_the_kernels(
        tmp_path, ros_env, processes):
    """Robots that stop 0.2 m short of a goal (as nav2 does) arrive within the kernel's
    tolerance, 0.25 m on 5 m cells."""
    robots(processes, ros_env, 20.0, (0.0, 0.0), "--goal-tolerance", "0.2")
    completed(tmp_path, run(processes, tmp_path, ros_env, 20.0))


def test_a_robot_that_comes_no_nearer_its_waypoint_for_a_minute_fails(
        tmp_path, ros_env, processes):
    """Robots that stop 0.2 m short of a goal never come within 0.1 m of it: each comes no
    nearer its waypoint for 60 s, and has failed."""
    robots(processes, ros_env, 20.0, (0.0, 0.0), "--goal-tolerance", "0.2")
    r = run(processes, tmp_path, ros_env, 20.0, "--ros2-tolerance", "0.1")
    assert r.wait(timeout=HANG_GUARD_S) == 1, r.stderr.read()
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert not result["completed"] and len(result["failures"]) == 2
    for f in result["failures"]:
        assert f"its ROS 2 robot /robot_{f['robot']} came no nearer its waypoint (" in f["reason"]
        assert f["reason"].endswith(") for 60 s")


@pytest.mark.parametrize("args, said", [
    (["run", "-", "--ros2-body", "1=/robé"], "argument --ros2-body: '1=/robé': give K=NAMESPACE"),
    (["run", "-", "--ros2-body", "²=/robot_1"], "argument --ros2-body: '²=/robot_1': give K="),
    (["run", "-", "--ros2-body", "1=/1robot"], "none starting with a digit)"),
    (["run", "-", "--ros2-body", "1=/" + "a" * 300], "topic length should not exceed"),
    (["ros2-robot", "--namespace", "/1robot"], "--namespace '/1robot': give a ROS namespace"),
    (["ros2-robot", "--namespace", "/" + "a" * 300], "topic length should not exceed"),
])
def test_a_namespace_ros_refuses_is_one_line(tmp_path, ros_env, args, said):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    r = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli",
                        *(str(path) if a == "-" else a for a in args)],
                       env=ros_env, capture_output=True, text=True, timeout=HANG_GUARD_S,
                       cwd=tmp_path)
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode in (1, 2) and last.startswith("mdcpp: error: ") and said in last, r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "runs").exists()


@pytest.mark.parametrize("domain", ["abc", "999", "-1", "0170"])
@pytest.mark.parametrize("command", ["run", "ros2-robot"])
def test_a_domain_id_that_is_not_one_is_one_line_and_leaves_nothing(
        tmp_path, ros_env, domain, command):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    args = (["run", str(path), "--out", str(tmp_path / "run"), "--ros2-body", "1=/robot_1"]
            if command == "run" else ["ros2-robot", "--namespace", "/robot_1"])
    r = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", *args],
                       env={**ros_env, "ROS_DOMAIN_ID": domain}, capture_output=True, text=True,
                       timeout=HANG_GUARD_S)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"mdcpp: error: {'--ros2-body' if command == 'run' else 'mdcpp ros2-robot'}: "
        f"ROS_DOMAIN_ID={domain!r} is not a ROS domain id: give a number from 0 to 232 without "
        f"leading zeros, or unset it (domain 0)"]
    assert not (tmp_path / "run").exists()
