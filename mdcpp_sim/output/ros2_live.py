"""``mdcpp run --ros2``: the run's ROS 2 topics, published by an ``rclpy`` node as it goes.

:class:`Ros2View` is a trace sink, like ``run.mcap``'s recorder and the live Foxglove view: the
kernel calls it with each event as the run goes. It turns them into the topics of
:mod:`mdcpp_sim.output.ros2_scene` (the same messages, byte for byte, as the run's ROS 2
bag: :func:`~mdcpp_sim.output.ros2_msgs.encoder`) and publishes each on a publisher of the node
``mdcpp``, in the ROS domain and discovery range the
environment gives (``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``: ``docs/ros2.md``).
Paced (``speed``: simulated seconds per wall second) it waits before each kernel event until
the wall clock has caught up, publishing the clock and the robots meanwhile; unpaced it
publishes as fast as the run goes, and subscribers follow ``/clock`` (``use_sim_time``).

Pacing only delays, and nothing comes back from ROS: ``result.json`` is the same as without
``--ros2``. At the end the node waits (at most :data:`FLUSH_S`) until every subscriber has
acknowledged what it was sent, so a subscriber gets each topic's last message.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from typing import Any

from mdcpp_sim.comm.ros2_node import start_node
from mdcpp_sim.errors import InputError
from mdcpp_sim.kernel.pacing import Pacer
from mdcpp_sim.output import ros2_msgs as msgs
from mdcpp_sim.output.replay import Replay
from mdcpp_sim.output.ros2_scene import NODE, Qos, Ros2Scene, SceneSetup, topics

FLUSH_S = 10.0
"""Wall seconds the node waits at the end for its subscribers' acknowledgements."""
WAIT_POLL_S = 0.05
"""How often the node looks for its subscribers while it waits for them."""


def require_rclpy(option: str) -> None:
    """Raise an :class:`InputError` naming ``option`` and the ``ros2`` extra if ``rclpy``, the
    message packages or the CDR encoder cannot be imported."""
    try:
        import mcap_ros2.writer  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rclpy  # noqa: F401
        import rosgraph_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as e:
        raise InputError(f"{option} needs rclpy, the ROS 2 message packages and "
                         f"mcap-ros2-support, which are not "
                         f"installed ({e.name or e}): install mdcpp-sim's ros2 extra (pip "
                         f"install -e '.[ros2]')") from None


def _message_class(msgtype: str) -> type:
    """The ``rclpy`` class of ``pkg/msg/Name`` (a publisher's type)."""
    pkg, sub, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


class Ros2View:
    """The run's topics from a node of its own (module doc). ``speed`` None: unpaced. With
    ``wait`` (seconds), the run's first message waits until every topic has a subscriber, or
    ``wait`` seconds (``say`` is told which topics had none)."""

    def __init__(self, setup: SceneSetup, speed: float | None, wait: float | None = None,
                 say: Callable[[str], None] = print) -> None:
        require_rclpy("--ros2")
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        # the run's own signal handlers stay: Ctrl-C interrupts the run as without --ros2
        self._context, self.node, _ = start_node("--ros2", NODE)
        self._publishers = {  # declared now: subscribers match before the first message
            topic: self.node.create_publisher(_message_class(msgtype), topic, QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.latched
                            else DurabilityPolicy.VOLATILE)))
            for topic, (msgtype, qos) in topics(setup.start).items()}
        self.scene = Ros2Scene(setup, self._put)
        self._pacer = None if speed is None else Pacer(speed)
        self._wait, self._say = wait, say
        self._started = False

    def _put(self, topic: str, msgtype: str, t: float, message: dict, qos: Qos) -> None:
        """One message (a :data:`~mdcpp_sim.output.ros2_scene.Sink`), published as the CDR
        bytes a bag stores."""
        self._publishers[topic].publish(msgs.encoder(msgtype)(message))

    def __call__(self, event: dict[str, Any]) -> None:
        if not self._started:
            self._start()
        if self._pacer is not None and event.get("type") in Replay.KERNEL_EVENTS:
            self.pace(self.scene.replay.time_of(event))
        self.scene(event)

    def _start(self) -> None:
        """Wait for the subscribers if asked, then the scene at t = 0."""
        self._started = True
        if self._wait is not None:
            deadline = time.monotonic() + self._wait
            while (missing := [t for t, p in self._publishers.items()
                               if not p.get_subscription_count()]):
                if time.monotonic() >= deadline:
                    self._say(f"warning: no ROS 2 subscriber of {', '.join(missing[:3])}"
                              f"{', ...' if len(missing) > 3 else ''} within {self._wait:g} s "
                              f"(--ros2-wait): the run starts")
                    break
                time.sleep(WAIT_POLL_S)
        if self._pacer is not None:
            self._pacer.start()
        self.scene.begin()

    def pace(self, t: float) -> None:
        """Return once the wall clock has reached simulated time ``t``, publishing the clock,
        the poses and the robots' markers due meanwhile."""
        assert self._pacer is not None
        for shown in self._pacer.ticks(t):
            self.scene.until(shown)

    def finish(self, end: float, summary: str, paced: bool = True) -> None:
        """The run ended at ``end``: wait for it (if ``paced``: not after a Ctrl-C), then the
        last messages."""
        if not self._started:
            self._start()
        if self._pacer is not None and paced:
            self.pace(end)
        self.scene.end(end, summary)

    def close(self, keep: bool = True) -> None:
        """Destroy the node (idempotent): after a run that ended (``keep``), once every
        subscriber has acknowledged what it was sent (at most :data:`FLUSH_S`); at once after
        a failure or an interrupt."""
        if self._context.ok():
            if keep:
                from rclpy.duration import Duration

                deadline = time.monotonic() + FLUSH_S
                for pub in self._publishers.values():
                    left = max(0.0, deadline - time.monotonic())
                    pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            self.node.destroy_node()
            self._context.try_shutdown()
