"""Robots whose bodies are ROS 2 robots (``mdcpp run --ros2-body K=NAMESPACE``,
``docs/ros2.md``, "ROS 2 robots").

Such a robot's agent is the same as any other's, in the kernel's process or its own: it asks its
body to cover a cell or move to a point, and the kernel carries it out. For a ROS 2 body the
kernel does not model the motion: it sends the leg's waypoint (the cell's centre, or the point)
as a ``geometry_msgs/PoseStamped`` goal on ``<namespace>/goal_pose`` (the nav2 convention,
frame ``map``) and follows ``<namespace>/odom`` (``nav_msgs/Odometry``) every :data:`POLL_S`
simulated seconds: where the odometry puts the robot is where its body is (the router's
position too, for the radio's range), each change a ``move`` event in the trace, and a cell is
covered once the odometry has reached its centre. The kernel's clock then runs in real time
(:class:`~mdcpp_sim.kernel.pacing.Pacer`, at ``time_scale``), and a robot whose odometry is
silent for :data:`SILENT_S` wall seconds while it drives has failed, as any robot that fails.

The robot's own speed sets how long its legs take (targets do not slow a robot the kernel does
not drive); a ROS 2 body has no jitter, pauses or slow-downs, and drives straight (open grids
only).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Generator, Mapping
from dataclasses import dataclass
from typing import Any

import simpy

from mdcpp_sim.api.grid import Cell, Point, distance
from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.api.robot import CoverResult
from mdcpp_sim.errors import InputError, SetupError
from mdcpp_sim.kernel.body import KernelBody
from mdcpp_sim.kernel.motion import DETECT, INTERACT, TRANSIT


@dataclass(frozen=True)
class RealRobots:
    """The robots whose bodies are ROS 2 robots, by id: each one's ROS namespace; and how many
    simulated seconds pass per wall second (the robots' own clock runs as fast)."""

    namespaces: Mapping[int, str]
    time_scale: float = 1.0

POLL_S = 0.1
"""Simulated seconds between two looks at a ROS 2 body's odometry."""
SILENT_S = 2.0
"""Wall seconds without odometry after which a ROS 2 robot has failed."""
ODOMETRY_WAIT_S = 30.0
"""Wall seconds a run waits for every ROS 2 robot's first odometry."""
OFF_FIELD_CELLS = 1.0
"""Odometry more than this many cells outside the field is not a robot's position: it is not
heard (a robot that sends only such is silent, and fails)."""
SPIN_MOST = 1000
"""The most messages one :meth:`Ros2Link.spin` takes."""
AT_GOAL_M = 1e-6
"""How close (metres) the odometry must come to a waypoint for the robot to be there."""


class Ros2Link:
    """The kernel's node for its ROS 2 bodies (``mdcpp_bodies``): for each robot, a goal
    publisher and its latest odometry (in the grid's frame), taken when :meth:`spin` is called."""

    def __init__(self, namespaces: Mapping[int, str], origin: tuple[float, float],
                 size: tuple[float, float], cell: float) -> None:
        try:
            import rclpy
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Odometry
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rclpy.signals import SignalHandlerOptions
        except ImportError as e:
            raise InputError(f"--ros2-body needs rclpy (not installed: {e.name or e}): install "
                             f"mdcpp-sim's ros2 extra (pip install -e '.[ros2]')") from None
        self._pose_cls = PoseStamped
        self.namespaces = dict(namespaces)
        self.origin, self.size, self.cell = origin, size, cell
        self._context = rclpy.Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("mdcpp_bodies", context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.odometry: dict[int, tuple[Point, float]] = {}  # robot -> (where, wall time heard)
        self._heard_count = 0
        self._goals = {}
        for robot_id, ns in self.namespaces.items():
            self._goals[robot_id] = self.node.create_publisher(PoseStamped, f"{ns}/goal_pose",
                                                               qos)
            self.node.create_subscription(Odometry, f"{ns}/odom", self._heard(robot_id), qos)

    def _heard(self, robot_id: int) -> Callable[[Any], None]:
        def heard(msg: Any) -> None:
            self._heard_count += 1
            p = msg.pose.pose.position
            where = (p.x - self.origin[0], p.y - self.origin[1])
            if self._on_field(where):  # a robot's word, checked: else it is not heard
                self.odometry[robot_id] = (where, time.monotonic())
        return heard

    def _on_field(self, p: Point) -> bool:
        """Whether ``p`` (grid frame) is within :data:`OFF_FIELD_CELLS` cells of the field."""
        (w, h), m = self.size, OFF_FIELD_CELLS * self.cell
        return (math.isfinite(p[0]) and math.isfinite(p[1])
                and -m <= p[0] <= w + m and -m <= p[1] <= h + m)

    def spin(self) -> None:
        """Take the messages that have arrived (without waiting): one callback a call of the
        executor, until a call takes none."""
        for _ in range(SPIN_MOST):
            before = self._heard_count
            self._executor.spin_once(timeout_sec=0)
            if self._heard_count == before:
                return

    def wait_for_odometry(self, starts: Mapping[int, Point], tolerance: float) -> None:
        """Return once every robot has sent its odometry, each where the scenario starts it;
        else a :class:`SetupError` naming the robot and what to start."""
        deadline = time.monotonic() + ODOMETRY_WAIT_S
        while set(self.odometry) != set(self.namespaces):
            if time.monotonic() > deadline:
                missing = sorted(set(self.namespaces) - set(self.odometry))
                k = missing[0]
                raise SetupError(f"--ros2-body {k}={self.namespaces[k]}: no odometry on "
                                 f"{self.namespaces[k]}/odom within {ODOMETRY_WAIT_S:g} s (is "
                                 f"mdcpp ros2-robot --namespace {self.namespaces[k]} running, in "
                                 f"this ROS domain?)")
            self._executor.spin_once(timeout_sec=0.05)
        for robot_id, start in starts.items():
            (x, y), _ = self.odometry[robot_id]
            if math.dist((x, y), start) > tolerance:
                ox, oy = self.origin
                raise SetupError(f"--ros2-body {robot_id}={self.namespaces[robot_id]}: its "
                                 f"odometry puts it at ({x + ox:g}, {y + oy:g}), but robot "
                                 f"{robot_id} starts at ({start[0] + ox:g}, {start[1] + oy:g}) "
                                 f"in frame map: start the robot there")

    def send_goal(self, robot_id: int, point: Point) -> None:
        """Send robot ``robot_id`` its next waypoint (in the grid's frame)."""
        goal = self._pose_cls()
        goal.header.frame_id = "map"
        goal.header.stamp = self.node.get_clock().now().to_msg()
        goal.pose.position.x = point[0] + self.origin[0]
        goal.pose.position.y = point[1] + self.origin[1]
        goal.pose.orientation.w = 1.0
        self._goals[robot_id].publish(goal)

    def silent_for(self, robot_id: int) -> float:
        """Wall seconds since robot ``robot_id``'s last odometry."""
        return time.monotonic() - self.odometry[robot_id][1]

    def close(self) -> None:
        if self._context.ok():
            self.node.destroy_node()
            self._context.try_shutdown()


class Ros2Body(KernelBody):
    """A robot's body that is a ROS 2 robot (module doc): legs are driven by it and followed
    through its odometry."""

    def __init__(self, *args: Any, link: Ros2Link, fail: Callable[[int, str], None],
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.link, self._fail = link, fail

    def _leg(self, cell: Cell) -> Generator[simpy.Event, Any, CoverResult | None]:
        targets = cell in self.world.targets
        yield from self._drive(self.world.grid.centroid(cell), INTERACT if targets else DETECT)
        if not self.alive:
            return None
        return self._covered(cell, targets)

    def _reposition(self, point: Point) -> Generator[simpy.Event, Any, float]:
        yield from self._drive(point, TRANSIT)
        return self.env.now

    def _drive(self, goal: Point, at_goal: str) -> Generator[simpy.Event, Any, None]:
        """Send ``goal`` and follow the odometry until the robot is there (a last part of no
        length, mode ``at_goal``, says so to the trace and the agent's host), or has failed;
        the robot is busy all the while."""
        self.link.send_goal(self.id, goal)
        started = changed = self.env.now
        try:
            while self.alive:
                yield self.env.timeout(POLL_S)
                self.link.spin()
                if not self.alive:
                    return
                if self.link.silent_for(self.id) > SILENT_S:
                    self._fail(self.id, f"its ROS 2 robot {self.link.namespaces[self.id]} sent "
                                        f"no odometry for {SILENT_S:g} s")
                    return
                where, _ = self.link.odometry[self.id]
                if where != self._pos:
                    self._moved(where, goal, self.env.now - changed)
                    changed = self.env.now
                if distance(where, goal) <= AT_GOAL_M:
                    self._tell(LegPart(at_goal, where, where, 0.0, 0.0))
                    return
        finally:
            self.busy_time += self.env.now - started

    def _moved(self, where: Point, goal: Point, since: float) -> None:
        """The odometry puts the robot at ``where`` now, ``since`` seconds after it last moved:
        its position and distance, and for the trace and the agent's host a part on from there
        as it went meanwhile (towards ``goal``, not past it), which the next change replaces."""
        step = distance(self._pos, where)
        self.distance += step
        left = distance(where, goal)
        ahead = min(step, left)
        end = where if ahead <= 0 else (where[0] + (goal[0] - where[0]) * ahead / left,
                                        where[1] + (goal[1] - where[1]) * ahead / left)
        self._pos = where
        self.waypoints.append((self.env.now, where))
        self._tell(LegPart(TRANSIT, where, end, step / since, since))

    def _tell(self, part: LegPart) -> None:
        """A part for the trace and the agent's host (the body's position is the odometry's)."""
        if self.on_part is not None:
            self.on_part(part, self.env.now)
        self._emit(part)
