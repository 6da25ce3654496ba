"""``mdcpp run --ros2`` (docs/ros2.md): the run's topics received by an ``rclpy`` node in another
process, checked against the run's own records as the bag is (``ros2_checks``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import msgpack
import pytest

pytest.importorskip("rclpy", reason="--ros2 needs rclpy: the ros2 extra is not installed")
pytestmark = [pytest.mark.slow, pytest.mark.processes,
              pytest.mark.filterwarnings("ignore::DeprecationWarning:lark")]  # rclpy's parser

from fuzz_targets import run_cli  # noqa: E402
from ros2_checks import check_paper_run, expected_types  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from mdcpp_sim.output.ros2_scene import topics  # noqa: E402
from mdcpp_sim.runner import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper_fig3.yaml"
TYPES = get_typestore(Stores.ROS2_KILTED)


@pytest.fixture
def ros_env(monkeypatch) -> dict[str, str]:
    """A ROS domain of this test worker's own, on this host only."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    env = {"ROS_DOMAIN_ID": str(70 + int(worker.removeprefix("gw") or 0) % 30),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    return {**os.environ, **env}


@pytest.fixture
def listen(tmp_path, ros_env):
    """Start a listener process subscribed to every topic of a team of ``robots`` (killed at
    the end of the test if it is still there)."""
    started: list[subprocess.Popen] = []

    def start(robots: list[int]) -> tuple[subprocess.Popen, Path]:
        p, out = _listener(tmp_path, robots, ros_env)
        started.append(p)
        return p, out

    yield start
    for p in started:
        if p.poll() is None:
            p.kill()
            p.wait()


def _listener(tmp_path: Path, robots: list[int], env: dict[str, str]
              ) -> tuple[subprocess.Popen, Path]:
    spec = tmp_path / "topics.json"
    spec.write_text(json.dumps({t: [msgtype, qos.latched]
                                for t, (msgtype, qos) in topics(robots).items()}))
    out = tmp_path / "got.msgpack"
    p = subprocess.Popen([sys.executable, str(ROOT / "tests" / "ros2_listener.py"), str(spec),
                          str(out)], env=env, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "listening"
    return p, out


def received(p: subprocess.Popen, out: Path) -> dict[str, list[tuple[int, object]]]:
    assert p.wait(timeout=120) == 0
    got = msgpack.unpackb(out.read_bytes())
    types = expected_types(sorted({int(t.split("_")[1].split("/")[0]) for t in got
                                   if t.startswith("/robot_")}))
    return {t: [(n, TYPES.deserialize_cdr(raw, types[t])) for n, raw in enumerate(ms)]
            for t, ms in got.items()}


def test_the_paper_run_s_topics_reach_a_subscriber_and_the_result_is_the_same(tmp_path,
                                                                              ros_env, listen):
    p, got = listen([1, 2, 3, 4])
    out = tmp_path / "run"
    code = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "run", str(PAPER), "--out",
                           str(out), "--no-figures", "--no-report", "--quiet", "--ros2",
                           "--speed", "max", "--ros2-wait", "60"],
                          env=ros_env, capture_output=True, text=True)
    assert code.returncode == 0, code.stderr
    assert "ROS 2 topics from node /mdcpp in domain" in code.stderr
    topics_ = received(p, got)
    assert all(topics_[t] for t in topics([1, 2, 3, 4])), "a topic carried nothing"
    check_paper_run(out, topics_)
    plain = run(str(PAPER), figures=False, report=False, say=lambda text: None)
    assert json.loads((out / "result.json").read_text()) == plain.result


def test_paced_the_clock_follows_the_wall(tmp_path, listen):
    """At 2000 x real time the paper run (2678 simulated s) takes over a wall second, and its
    clock reaches a subscriber tick by tick."""
    p, got = listen([1, 2, 3, 4])
    out = tmp_path / "run"
    code, err = run_cli(["run", str(PAPER), "--out", str(out), "--no-figures", "--no-report",
                         "--quiet", "--ros2", "--speed", "2000", "--ros2-wait", "60"])
    assert code == 0, err
    ticks = [m.clock.sec for _, m in received(p, got)["/clock"]]
    assert ticks == sorted(ticks) and ticks[-1] == 2677
    assert len(ticks) > 2000  # paced, a subscriber keeps up with every second
