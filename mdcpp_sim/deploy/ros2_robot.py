"""``mdcpp ros2-robot``: a small kinematic ROS 2 robot, for tests and demos of ROS 2 bodies.

The node ``<namespace>/robot`` drives straight to the latest goal it is sent on
``<namespace>/goal_pose`` (``geometry_msgs/PoseStamped``, the nav2 convention; one that is
not a place, :data:`MAX_COORD_M`, is not heard) at ``speed``
metres per simulated second, and publishes where it is on ``<namespace>/odom``
(``nav_msgs/Odometry``, frame ``map``: no drift, so odometry is the map's position) every
:data:`ODOM_PERIOD_S` wall seconds, standing still once there. ``time_scale`` simulated seconds
pass per wall second, as in the run it serves (``mdcpp run --time-scale``): the robot drives
``speed x time_scale`` metres a wall second; it stops once within ``tolerance`` of the goal
(nav2's ``xy_goal_tolerance``), or at it. It knows no grid, targets or obstacles.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from mdcpp_sim.comm.ros2_node import GOAL_TOPIC, ODOM_TOPIC, robot_namespace_problem, start_node
from mdcpp_sim.errors import InputError

ODOM_PERIOD_S = 0.02
"""Wall seconds between two odometry messages."""
MAX_COORD_M = 1e9
"""A goal farther than this from the frame's origin, or not a number, is not heard."""


def run_robot(namespace: str, speed: float, start: tuple[float, float], time_scale: float,
              tolerance: float = 0.0, say: Callable[..., None] = print) -> int:
    """Run the robot until interrupted (Ctrl-C, SIGTERM: the interrupt propagates); it stops
    once within ``tolerance`` metres of its goal (nav2's goal tolerance; 0: at the goal)."""
    try:
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy
    except ImportError as e:
        raise InputError(f"mdcpp ros2-robot needs rclpy (not installed: {e.name or e}): "
                         f"install mdcpp-sim's ros2 extra (pip install -e '.[ros2]')") from None
    ns = "/" + namespace.strip("/")
    why = robot_namespace_problem(ns)
    if why:
        raise InputError(f"--namespace {namespace!r}: {why}")
    context, node, executor = start_node("mdcpp ros2-robot", "robot", ns)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    odom = node.create_publisher(Odometry, f"{ns}/{ODOM_TOPIC}", qos)
    x, y = start
    goal: list[tuple[float, float]] = []

    def heard(m: PoseStamped) -> None:
        p = (m.pose.position.x, m.pose.position.y)
        if all(math.isfinite(v) and abs(v) <= MAX_COORD_M for v in p):  # else not a place
            goal.append(p)

    node.create_subscription(PoseStamped, f"{ns}/{GOAL_TOPIC}", heard, qos)
    say(f"ros2 robot {ns}: at ({x:g}, {y:g}), {speed:g} m/s x {time_scale:g}, stops within "
        f"{tolerance:g} m of a goal; goals on {ns}/goal_pose, odometry on {ns}/odom", flush=True)
    step = speed * time_scale * ODOM_PERIOD_S  # metres a tick
    try:
        last = time.monotonic()
        while True:
            executor.spin_once(timeout_sec=max(0.0, last + ODOM_PERIOD_S - time.monotonic()))
            now = time.monotonic()
            if now < last + ODOM_PERIOD_S:
                continue
            last = now
            vx = vy = 0.0
            if goal:
                gx, gy = goal[-1]
                d = math.hypot(gx - x, gy - y)
                if d <= tolerance:
                    goal.clear()
                elif d <= step:
                    x, y = gx, gy
                    goal.clear()
                else:
                    vx, vy = (gx - x) / d * speed, (gy - y) / d * speed
                    x, y = x + (gx - x) / d * step, y + (gy - y) / d * step
            msg = Odometry()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id, msg.child_frame_id = "map", f"{ns.strip('/')}/base_link"
            msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
            msg.pose.pose.orientation.w = 1.0
            msg.twist.twist.linear.x, msg.twist.twist.linear.y = vx, vy
            odom.publish(msg)
    finally:  # Ctrl-C or SIGTERM: the command line says so
        node.destroy_node()
        context.try_shutdown()
