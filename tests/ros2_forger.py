"""A ROS 2 node of its own process for the tests of ROS 2 bodies: it publishes forged odometry on
a topic, as fast as it can, until killed: far off the field and not a number, in turn.

Usage: ``python ros2_forger.py TOPIC``. It prints ``forging`` once its publisher exists."""

from __future__ import annotations

import math
import sys

import rclpy
from nav_msgs.msg import Odometry

FORGED = [(1e308, 1e308), (math.nan, 0.0), (-5e3, 2.0), (math.inf, -math.inf)]


def main(topic: str) -> int:
    rclpy.init()
    node = rclpy.create_node("mdcpp_test_forger")
    pub = node.create_publisher(Odometry, topic, 10)
    print("forging", flush=True)
    k = 0
    while True:
        m = Odometry()
        m.header.frame_id = "map"
        m.pose.pose.position.x, m.pose.pose.position.y = FORGED[k % len(FORGED)]
        pub.publish(m)
        k += 1
        rclpy.spin_once(node, timeout_sec=0.001)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
