"""The views of a run as it goes, beside its trace: ``run.mcap`` and the live Foxglove view
(``docs/foxglove.md``; the ``viz`` extra), and the run's ROS 2 topics (``docs/ros2.md``; the
``ros2`` extra)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mdcpp_sim.errors import InputError
from mdcpp_sim.runner.deployment import Say
from mdcpp_sim.scenario import Scenario


@dataclass(frozen=True)
class Live:
    """``--live``: serve the run over the Foxglove WebSocket protocol, paced to ``speed``
    simulated seconds per wall second; with ``wait`` (seconds), the clock starts once a client
    has subscribed, or after ``wait`` seconds without one (with a warning)."""

    speed: float = 10.0
    host: str = "127.0.0.1"
    port: int = 8765
    wait: float | None = None

    def __post_init__(self) -> None:
        if self.speed == float("inf"):
            raise InputError("--speed max: the live view needs a pace (max is for --ros2 "
                             "alone)")
        if not self.speed > 0:
            raise InputError(f"--speed {self.speed}: give a positive number")
        if self.wait is not None and not (0 < self.wait < float("inf")):
            raise InputError(f"--live-wait {self.wait}: give a positive number of seconds")


@dataclass(frozen=True)
class Ros2:
    """``--ros2``: publish the run's ROS 2 topics from a node of its own as it goes, paced to
    ``speed`` simulated seconds per wall second (infinite: as fast as it can, subscribers
    following ``/clock``); with ``wait`` (seconds), the run starts once every topic has a
    subscriber, or after ``wait`` seconds (with a warning)."""

    speed: float = 10.0
    wait: float | None = None

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise InputError(f"--speed {self.speed}: give a positive number")
        if self.wait is not None and not (0 < self.wait < float("inf")):
            raise InputError(f"--ros2-wait {self.wait}: give a positive number of seconds")


@dataclass(frozen=True)
class Views:
    """The views a run was asked for: ``run.mcap``, the live Foxglove view, the ROS 2 topics."""

    mcap: bool = False
    live: Live | None = None
    ros2: Ros2 | None = None

    def require(self) -> None:
        """Each view's extra is installed: else an input error naming it, before anything is
        written."""
        if self.mcap or self.live is not None:
            from mdcpp_sim.output.viz import require_sdk

            require_sdk("--mcap" if self.mcap else "--live")
        if self.ros2 is not None:
            from mdcpp_sim.output.ros2_live import require_rclpy

            require_rclpy("--ros2")


def open_views(sc: Scenario, targets: frozenset, out: Path | None, asked: Views,
               say: Say) -> list:
    """The run's views that were asked for, opened: ``run.mcap`` in ``out``, the live view and
    the ROS 2 node. If one cannot open, those already open are closed before the error
    propagates."""
    views: list = []
    try:
        if asked.ros2 is not None:
            views.append(_ros2_view(sc, targets, asked.ros2, say))
        if asked.mcap or asked.live is not None:
            _foxglove_views(sc, targets, out, asked, say, views)
    except BaseException:
        for view in views:
            view.close(keep=False)
        raise
    return views


def _ros2_view(sc: Scenario, targets: frozenset, ros2: Ros2, say: Say) -> object:
    import os

    from mdcpp_sim.output.ros2_live import Ros2View
    from mdcpp_sim.output.ros2_scene import RVIZ_CONFIG, SceneSetup
    from mdcpp_sim.output.viz import robot_starts

    config = sc.meaning()
    setup = SceneSetup.from_config(config, sc.grid_model(), robot_starts(config), len(targets))
    paced = ros2.speed != float("inf")
    view = Ros2View(setup, ros2.speed if paced else None, ros2.wait, say)
    pace = f"at {ros2.speed:g} x real time" if paced else "as fast as it runs (follow /clock)"
    wait = (f"; the run starts when every topic has a subscriber (or in {ros2.wait:g} s)"
            if ros2.wait is not None else "")
    say(f"ROS 2 topics from node /{view.node.get_name()} in domain "
        f"{os.environ.get('ROS_DOMAIN_ID', '0')} {pace} (docs/ros2.md; in RViz 2: rviz2 -d "
        f"{RVIZ_CONFIG}){wait}")
    return view


def _foxglove_views(sc: Scenario, targets: frozenset, out: Path | None, asked: Views, say: Say,
                    views: list) -> None:
    from mdcpp_sim.output.viz import LAYOUT, McapRecorder, RunSetup

    setup = RunSetup.from_config(sc.meaning(), targets)
    live = asked.live
    if asked.mcap:
        assert out is not None  # checked before anything was written (runs.run)
        views.append(McapRecorder(out / "run.mcap", setup))
    if live is not None:
        from mdcpp_sim.output.live import LiveView

        view = LiveView(setup, live.speed, live.host, live.port, live.wait, say)
        views.append(view)
        wait = (f"; the clock starts when a client subscribes (or in {live.wait:g} s)"
                if live.wait is not None else "")
        if live.host in ("0.0.0.0", "::"):
            wait += f"; from another machine, use this machine's address for {live.host}"
        say(f"live view on {view.url} at {live.speed:g} x real time (in Foxglove: Open "
            f"connection, Foxglove WebSocket, {view.url}; layout: {LAYOUT}){wait}")
