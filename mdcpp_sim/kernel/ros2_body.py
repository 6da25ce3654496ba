"""Robots whose bodies are ROS 2 robots (``mdcpp run --ros2-body K=NAMESPACE``,
``docs/ros2.md``, "ROS 2 robots").

Such a robot's agent is the same as any other's, in the kernel's process or its own: it asks its
body to cover a cell or move to a point, and the kernel carries it out. For a ROS 2 body the
kernel does not model the motion: it sends the leg's waypoint (the cell's centre, or the point)
as a ``geometry_msgs/PoseStamped`` goal on ``<namespace>/goal_pose`` (the nav2 convention,
frame ``map``) and follows ``<namespace>/odom`` (``nav_msgs/Odometry``) every :data:`POLL_S`
simulated seconds: where the odometry puts the robot is where its body is (the router's
position too, for the radio's range), each change a ``move`` event in the trace, and a cell is
covered once the odometry has come within the arrival tolerance of its centre
(:attr:`RealRobots.at_goal_m`). The kernel's clock then runs in real time
(:class:`~mdcpp_sim.kernel.pacing.Pacer`, at ``time_scale``), and each look is at the simulated
time the wall clock has reached, so that a kernel that falls behind the wall records the robots'
times as they were (it looks less often).

The goal is sent again every :data:`GOAL_RESEND_S` wall seconds until the robot is within the
arrival tolerance of it (a robot restarted, or sent elsewhere by another node, gets it again).
A robot has failed, as any robot that fails, when while it drives its odometry is silent for
:data:`SILENT_S` wall seconds, it comes no nearer its waypoint for :data:`STUCK_S` simulated
seconds, or two nodes publish on its odometry topic at once (which of them is the robot is
unknown: only the one taken for it is heard meanwhile; a run does not start so). A robot node
restarted, one publisher after the other, is the robot still.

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
from mdcpp_sim.comm.ros2_node import GOAL_TOPIC, ODOM_TOPIC, robot_namespace_problem, start_node
from mdcpp_sim.errors import InputError, SetupError
from mdcpp_sim.kernel.body import KernelBody
from mdcpp_sim.kernel.motion import DETECT, INTERACT, TRANSIT


@dataclass(frozen=True)
class RealRobots:
    """The robots whose bodies are ROS 2 robots, by id: each one's ROS namespace; how many
    simulated seconds pass per wall second (the robots' own clock runs as fast); and how near
    (metres) a robot's odometry must come to a waypoint for it to be there (None:
    :data:`AT_GOAL_CELLS` of a cell)."""

    namespaces: Mapping[int, str]
    time_scale: float = 1.0
    at_goal_m: float | None = None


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
ODOMETRY_DEPTH = 10
"""How many odometry messages a robot's subscription keeps between two looks: the latest (a
deeper queue would be read late after the kernel left it alone)."""
AT_GOAL_CELLS = 0.05
"""The default arrival tolerance, in cells (0.25 m on 5 m cells: nav2's default goal
tolerance)."""
GOAL_RESEND_S = 1.0
"""Wall seconds between two sends of a goal the robot has not reached."""
STUCK_S = 60.0
"""Simulated seconds a driving robot may come no nearer its waypoint (by a tenth of the
arrival tolerance) before it has failed."""
SETTLE_S = 2.0
"""Wall seconds a run listens on once every robot's first odometry came, before it starts: a
second publisher of a robot's odometry is heard meanwhile (if discovered by then)."""
SHARED_S = 0.5
"""Two publishers of a robot's odometry heard within this many wall seconds of each other are
two nodes at once (a robot restarted is one after the other)."""
LATE_LOOK_S = 0.5
"""A look at the odometry this many wall seconds after the last (the kernel stalled) first
waits up to :data:`CATCH_UP_S` for what the middleware holds."""
CATCH_UP_S = 0.1
"""Wall seconds a late look waits for the first odometry message."""


class Ros2Link:
    """The kernel's node for its ROS 2 bodies (``mdcpp_bodies``): for each robot, a goal
    publisher and its latest odometry (in the grid's frame), taken when :meth:`spin` is called;
    ``reached`` gives the simulated time the wall clock has reached (the kernel's pacer)."""

    def __init__(self, real: RealRobots, origin: tuple[float, float],
                 size: tuple[float, float], cell: float, reached: Callable[[], float]) -> None:
        try:
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Odometry
            from rclpy.qos import QoSProfile, ReliabilityPolicy
        except ImportError as e:
            raise InputError(f"--ros2-body needs rclpy (not installed: {e.name or e}): install "
                             f"mdcpp-sim's ros2 extra (pip install -e '.[ros2]')") from None
        self.namespaces = dict(real.namespaces)
        for robot_id, ns in self.namespaces.items():
            why = robot_namespace_problem(ns)
            if why:
                raise InputError(f"--ros2-body {robot_id}={ns}: {why}")
        self._pose_cls = PoseStamped
        self.origin, self.size, self.cell = origin, size, cell
        self.at_goal_m = AT_GOAL_CELLS * cell if real.at_goal_m is None else real.at_goal_m
        self.reached = reached
        self._context, self.node, self._executor = start_node("--ros2-body", "mdcpp_bodies")
        self.odometry: dict[int, tuple[Point, float]] = {}  # robot -> (where, wall time heard)
        self._heard_count = 0
        self._publishers = {}
        self._goals: dict[int, tuple[Point, float]] = {}  # robot -> its goal, wall time sent
        # robot -> the publisher taken for it, and when each publisher was last heard
        self._source: dict[int, bytes] = {}
        self._last_from: dict[int, dict[bytes, float]] = {r: {} for r in self.namespaces}
        self.shared: set[int] = set()  # robots whose odometry two nodes published at once
        self._looked = time.monotonic()
        qos = QoSProfile(depth=ODOMETRY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        for robot_id, ns in self.namespaces.items():
            self._publishers[robot_id] = self.node.create_publisher(
                PoseStamped, f"{ns}/{GOAL_TOPIC}", qos)
            self.node.create_subscription(Odometry, f"{ns}/{ODOM_TOPIC}",
                                          self._heard(robot_id), qos)

    def _heard(self, robot_id: int) -> Callable[[Any, Any], None]:
        last_from = self._last_from[robot_id]

        def heard(msg: Any, info: Any) -> None:
            self._heard_count += 1
            now = time.monotonic()
            gid = bytes((info.get("publisher_gid") or {}).get("data", b""))
            last_from[gid] = now
            source = self._source.get(robot_id)
            if source != gid:
                if source is not None and now - last_from[source] < SHARED_S:
                    self.shared.add(robot_id)  # two at once: which is the robot is unknown
                    return
                self._source[robot_id] = gid  # the first, or one after the last (restarted)
            p = msg.pose.pose.position
            where = (p.x - self.origin[0], p.y - self.origin[1])
            if self._on_field(where):  # a robot's word, checked: else it is not heard
                self.odometry[robot_id] = (where, now)
        return heard

    def _on_field(self, p: Point) -> bool:
        """Whether ``p`` (grid frame) is within :data:`OFF_FIELD_CELLS` cells of the field."""
        (w, h), m = self.size, OFF_FIELD_CELLS * self.cell
        return (math.isfinite(p[0]) and math.isfinite(p[1])
                and -m <= p[0] <= w + m and -m <= p[1] <= h + m)

    def spin(self) -> None:
        """Take the messages that have arrived: one callback a call of the executor, until a
        call takes none (waiting up to :data:`CATCH_UP_S` for the first after a late look);
        then send again each goal not sent for :data:`GOAL_RESEND_S`."""
        wait = CATCH_UP_S if time.monotonic() - self._looked > LATE_LOOK_S else 0.0
        for _ in range(SPIN_MOST):
            before = self._heard_count
            self._executor.spin_once(timeout_sec=wait)
            if self._heard_count == before:
                break
            wait = 0.0
        now = self._looked = time.monotonic()
        for robot_id, (goal, sent) in list(self._goals.items()):
            if now - sent >= GOAL_RESEND_S:
                self._send(robot_id, goal)

    def wait_for_odometry(self, starts: Mapping[int, Point], tolerance: float) -> None:
        """Return once every robot has sent its odometry (and :data:`SETTLE_S` later), from one
        node, each where the scenario starts it; else a :class:`SetupError` naming the robot
        and what to start or stop."""
        deadline = time.monotonic() + ODOMETRY_WAIT_S
        settled = math.inf
        while time.monotonic() < settled:
            if self.shared:
                robot_id = min(self.shared)
                ns = self.namespaces[robot_id]
                raise SetupError(f"--ros2-body {robot_id}={ns}: two nodes publish {ns}/odom: "
                                 f"stop all but the robot's")
            if settled == math.inf and set(self.odometry) == set(self.namespaces):
                settled = time.monotonic() + SETTLE_S
            elif settled == math.inf and time.monotonic() > deadline:
                missing = sorted(set(self.namespaces) - set(self.odometry))
                k = missing[0]
                raise SetupError(f"--ros2-body {k}={self.namespaces[k]}: no odometry on "
                                 f"{self.namespaces[k]}/odom within {ODOMETRY_WAIT_S:g} s (is "
                                 f"mdcpp ros2-robot --namespace {self.namespaces[k]} running, in "
                                 f"this ROS domain?)")
            self._executor.spin_once(timeout_sec=0.05)
        for robot_id, start in starts.items():
            ns = self.namespaces[robot_id]
            where, _ = self.odometry[robot_id]
            if math.dist(where, start) > tolerance:
                raise SetupError(f"--ros2-body {robot_id}={ns}: its odometry puts it at "
                                 f"{self.in_map(where)}, but robot {robot_id} starts at "
                                 f"{self.in_map(start)} in frame map: start the robot there")

    def in_map(self, p: Point) -> str:
        """Point ``p`` (grid frame) in frame ``map``, to a millimetre, for a message."""
        return f"({p[0] + self.origin[0]:.3f}, {p[1] + self.origin[1]:.3f})"

    def drive(self, robot_id: int, point: Point | None) -> None:
        """Robot ``robot_id``'s waypoint (grid frame) is ``point`` from now, sent now and again
        every :data:`GOAL_RESEND_S` (None: none, it has arrived or failed)."""
        if point is None:
            self._goals.pop(robot_id, None)
        else:
            self._send(robot_id, point)

    def _send(self, robot_id: int, point: Point) -> None:
        goal = self._pose_cls()
        goal.header.frame_id = "map"
        goal.header.stamp = self.node.get_clock().now().to_msg()
        goal.pose.position.x = point[0] + self.origin[0]
        goal.pose.position.y = point[1] + self.origin[1]
        goal.pose.orientation.w = 1.0
        self._publishers[robot_id].publish(goal)
        self._goals[robot_id] = (point, time.monotonic())

    def trouble(self, robot_id: int) -> str | None:
        """Why robot ``robot_id`` cannot be followed any longer (None: it can): its odometry
        published by another node too, or silent for :data:`SILENT_S`."""
        if robot_id in self.shared:
            return (f"two nodes publish {self.namespaces[robot_id]}/odom: which is the robot "
                    f"is unknown")
        if time.monotonic() - self.odometry[robot_id][1] > SILENT_S:
            return (f"its ROS 2 robot {self.namespaces[robot_id]} sent no odometry for "
                    f"{SILENT_S:g} s")
        return None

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
        the robot is busy all the while. Each look is :data:`POLL_S` after the last, or at the
        simulated time the wall clock has reached if that is later."""
        link = self.link
        link.drive(self.id, goal)
        started = changed = nearer_at = self.env.now
        nearest = distance(self._pos, goal)
        try:
            while self.alive:
                yield self.env.timeout(POLL_S)
                while link.reached() - self.env.now > POLL_S:  # late (the kernel stalled):
                    yield self.env.timeout(link.reached() - self.env.now)  # look at the wall's
                link.spin()
                if not self.alive:
                    return
                why = link.trouble(self.id)
                if why is not None:
                    self._fail(self.id, why)
                    return
                where, _ = link.odometry[self.id]
                if where != self._pos:
                    self._moved(where, goal, self.env.now - changed)
                    changed = self.env.now
                left = distance(where, goal)
                if left <= link.at_goal_m:
                    self._tell(LegPart(at_goal, where, where, 0.0, 0.0))
                    return
                if left < nearest - link.at_goal_m / 10:
                    nearest, nearer_at = left, self.env.now
                elif self.env.now - nearer_at > STUCK_S:
                    self._fail(self.id, f"its ROS 2 robot {link.namespaces[self.id]} came no "
                                        f"nearer its waypoint {link.in_map(goal)} for "
                                        f"{STUCK_S:g} s")
                    return
        finally:
            link.drive(self.id, None)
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
