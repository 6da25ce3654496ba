"""A ROS 2 node of mdcpp's own (the kernel's bodies, the ``--ros2`` view, ``mdcpp ros2-robot``),
started alike: in an rclpy context of its own, in the domain ``ROS_DOMAIN_ID`` gives (checked
first: Fast DDS ends the process for one beyond :data:`MAX_DOMAIN_ID`), and the names its robots'
topics live under, checked before any node is made (``docs/ros2.md``).
"""

from __future__ import annotations

import os
import re
from typing import Any

from mdcpp_sim.errors import SetupError

GOAL_TOPIC, ODOM_TOPIC = "goal_pose", "odom"
"""A robot's topics in its namespace: the goals it is sent, the odometry it sends."""
NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")
"""A ROS 2 namespace's form: ``/``-parted names of ASCII letters, digits and ``_``, none
starting with a digit (rclpy's further limits, e.g. on length, are checked as the node
starts)."""


def namespace_problem(ns: str) -> str | None:
    """Why ``ns`` is not a ROS 2 namespace (None: it has the form)."""
    if NAMESPACE.fullmatch(ns):
        return None
    return ("give a ROS namespace: '/'-parted names of ASCII letters, digits and '_', none "
            "starting with a digit (e.g. /robot_1)")


def robot_namespace_problem(ns: str) -> str | None:
    """Why ``ns`` cannot be a ROS 2 robot's namespace (None: it can): its form, then rclpy's
    checks of the topics ``ns/goal_pose`` and ``ns/odom`` (e.g. their length), in one line."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    why = namespace_problem(ns)
    if why:
        return why
    try:
        for topic in (GOAL_TOPIC, ODOM_TOPIC):
            validate_full_topic_name(f"{ns}/{topic}")
    except InvalidTopicNameException as e:
        return str(e).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
    return None


MAX_DOMAIN_ID = 232
"""The largest ``ROS_DOMAIN_ID`` the middleware takes (Fast DDS computes its ports from it, and
ends the process beyond that)."""


def start_node(option: str, name: str, namespace: str | None = None) -> tuple[Any, Any, Any]:
    """An rclpy context of its own (the run's signal handlers stay), a node ``name`` in it and
    an executor spinning it; a :class:`SetupError` naming ``option`` if ROS 2 cannot start
    (a ``ROS_DOMAIN_ID`` that is not one, no middleware)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    domain = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if domain and not (domain.isascii() and domain.isdigit() and int(domain) <= MAX_DOMAIN_ID
                       and (domain == "0" or not domain.startswith("0"))):  # rcl: 0170 is octal
        raise SetupError(f"{option}: ROS_DOMAIN_ID={domain[:20]!r} is not a ROS domain id: "
                         f"give a number from 0 to {MAX_DOMAIN_ID} without leading zeros, or "
                         f"unset it (domain 0)")
    context = rclpy.Context()
    try:
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(name, namespace=namespace, context=context)
    except Exception as e:  # rclpy's own errors
        context.try_shutdown()
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise SetupError(f"{option}: cannot start a ROS 2 node: {why}") from None
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return context, node, executor
