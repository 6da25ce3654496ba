"""A ROS 2 node of its own process for the tests of ``mdcpp run --ros2``: it subscribes to the
topics it is given and keeps every message as the bytes that came (``raw``), until the
publishers of ``/clock`` (or of the topic given third) have come and all gone; then it writes
them to a msgpack file, ``{topic: [cdr bytes, ...]}``, for the test to decode with ``rosbags``.

Usage: ``python ros2_listener.py TOPICS.json OUT.msgpack [UNTIL_GONE]``, TOPICS a map of topic
to ``[type, latched]``. It prints ``listening`` once its subscriptions exist, and ``heard
TOPIC`` at a topic's first message."""

from __future__ import annotations

import importlib
import json
import sys

import msgpack
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

IDLE_S = 0.5  # once the publisher has gone: what is left is local, taken within this


def _keep(topic: str, kept: list[bytes]):  # noqa: ANN202
    """A callback keeping each message of ``topic``; it prints ``heard TOPIC`` at the first."""
    def keep(message: bytes) -> None:
        if not kept:
            print(f"heard {topic}", flush=True)
        kept.append(message)
    return keep


def main(topics_file: str, out_file: str, until_gone: str = "/clock") -> int:
    topics = json.loads(open(topics_file).read())
    rclpy.init()
    node = rclpy.create_node("mdcpp_test_listener")
    got: dict[str, list[bytes]] = {t: [] for t in topics}
    for topic, (msgtype, latched) in topics.items():
        pkg, sub, name = msgtype.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{sub}"), name)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                     else DurabilityPolicy.VOLATILE))
        node.create_subscription(cls, topic, _keep(topic, got[topic]), qos, raw=True)
    print("listening", flush=True)
    seen = False
    while True:
        rclpy.spin_once(node, timeout_sec=0.05)
        publishers = node.count_publishers(until_gone)
        seen = seen or publishers > 0
        if seen and not publishers:
            break
    while True:  # drain: every message acknowledged is in this process already
        before = sum(map(len, got.values()))
        rclpy.spin_once(node, timeout_sec=IDLE_S)
        if sum(map(len, got.values())) == before:
            break
    with open(out_file, "wb") as f:
        f.write(msgpack.packb({t: [bytes(m) for m in ms] for t, ms in got.items()}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
