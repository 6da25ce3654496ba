"""A ROS 2 node of its own process for the tests of ROS 2 bodies: it publishes forged messages
on a topic, as fast as it can.

- ``python ros2_forger.py odom TOPIC [later]``: odometry far off the field and not a number, in
  turn, until killed (``later``: from when a line comes on stdin, its publisher discovered
  meanwhile);
- ``python ros2_forger.py goal TOPIC X Y SECONDS``: the goal (X, Y) (``nan`` allowed), for
  SECONDS once a subscriber has matched, then it exits.

It prints ``forging`` once its publisher exists."""

from __future__ import annotations

import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

FORGED = [(1e308, 1e308), (math.nan, 0.0), (-5e3, 2.0), (math.inf, -math.inf)]


def odometry(node, topic: str, later: bool) -> None:  # noqa: ANN001
    pub = node.create_publisher(Odometry, topic, 10)
    print("forging", flush=True)
    if later:
        sys.stdin.readline()
    k = 0
    while True:
        m = Odometry()
        m.header.frame_id = "map"
        m.pose.pose.position.x, m.pose.pose.position.y = FORGED[k % len(FORGED)]
        pub.publish(m)
        k += 1
        rclpy.spin_once(node, timeout_sec=0.001)


def goal(node, topic: str, x: float, y: float, seconds: float) -> None:  # noqa: ANN001
    pub = node.create_publisher(PoseStamped, topic, 10)
    print("forging", flush=True)
    while not pub.get_subscription_count():
        rclpy.spin_once(node, timeout_sec=0.01)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = PoseStamped()
        m.header.frame_id = "map"
        m.pose.position.x, m.pose.position.y = x, y
        pub.publish(m)
        rclpy.spin_once(node, timeout_sec=0.005)


def main(kind: str, topic: str, *args: str) -> int:
    rclpy.init()
    node = rclpy.create_node("mdcpp_test_forger")
    if kind == "odom":
        odometry(node, topic, args == ("later",))
    else:
        goal(node, topic, *map(float, args))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
