"""``mdcpp ros2-robot``: a small kinematic ROS 2 robot, for tests and demos of ROS 2 bodies.

The node ``<namespace>/robot`` drives straight to the latest goal it is sent on
``<namespace>/goal_pose`` (``geometry_msgs/PoseStamped``, the nav2 convention) at ``speed``
metres per simulated second, and publishes where it is on ``<namespace>/odom``
(``nav_msgs/Odometry``, frame ``map``: no drift, so odometry is the map's position) every
:data:`ODOM_PERIOD_S` wall seconds, standing still once there. ``time_scale`` simulated seconds
pass per wall second, as in the run it serves (``mdcpp run --time-scale``): the robot drives
``speed x time_scale`` metres a wall second. It knows no grid, targets or obstacles.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from mdcpp_sim.errors import InputError

ODOM_PERIOD_S = 0.02
"""Wall seconds between two odometry messages."""


def run_robot(namespace: str, speed: float, start: tuple[float, float], time_scale: float,
              say: Callable[..., None] = print) -> int:
    """Run the robot until interrupted (Ctrl-C, SIGTERM: the interrupt propagates)."""
    try:
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
    except ImportError as e:
        raise InputError(f"mdcpp ros2-robot needs rclpy (not installed: {e.name or e}): "
                         f"install mdcpp-sim's ros2 extra (pip install -e '.[ros2]')") from None
    ns = "/" + namespace.strip("/")
    if ns == "/" or not all(part.replace("_", "a").isalnum() for part in ns[1:].split("/")):
        raise InputError(f"--namespace {namespace!r}: give a ROS namespace, e.g. /robot_1 "
                         f"(letters, digits and '_', parts parted by '/')")
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("robot", namespace=ns, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    odom = node.create_publisher(Odometry, f"{ns}/odom", qos)
    x, y = start
    goal: list[tuple[float, float]] = []
    node.create_subscription(PoseStamped, f"{ns}/goal_pose",
                             lambda m: goal.append((m.pose.position.x, m.pose.position.y)), qos)
    say(f"ros2 robot {ns}: at ({x:g}, {y:g}), {speed:g} m/s x {time_scale:g}; goals on "
        f"{ns}/goal_pose, odometry on {ns}/odom", flush=True)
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
                if d <= step:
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
