"""``mdcpp run --live``: watch a run in Foxglove while it happens.

:class:`LiveView` is a trace sink, like ``trace.jsonl``'s writer and ``run.mcap``'s recorder:
the kernel calls it with each event as the run goes (the one place where anything watches a run,
``Simulation(trace=...)``). Before it lets an event of the kernel's clock through (a leg part
starting, a cell covered, a robot lost) it waits until the wall clock has caught up with that
simulated time at ``speed`` times real time (:class:`~mdcpp_sim.kernel.pacing.Pacer`), then
publishes the event's messages, the same channels as ``run.mcap``
(:class:`~mdcpp_sim.output.viz.RunPublisher`), on Foxglove's WebSocket server
(``foxglove-sdk``). While it waits it moves the robots along their leg parts about ten times a
wall second and broadcasts the simulated time.

Pacing only delays: the kernel steps the same events in the same order, so ``result.json`` is
the same as without ``--live`` (agents, local or across a LAN, are stepped in simulated time
and never see the wall clock).

A viewer misses nothing of ``/log`` and ``/coverage`` (a log and a time series: their history
matters): what nobody was subscribed to is kept and sent when a client subscribes
(:class:`_Backlog`); the scene (cells, robots, grid) is sent whole to a client that joins.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from mdcpp_sim.errors import SetupError
from mdcpp_sim.kernel.pacing import Pacer
from mdcpp_sim.output.replay import Replay
from mdcpp_sim.output.viz import RunPublisher, RunSetup, ns, require_sdk

LINGER_S = 2.0
"""Wall seconds the server stays up after the run's last message while a client is still
subscribed: the SDK sends on its own thread and has no flush, so stopping at once could cut off
the final grid and log line a viewer is waiting for."""


class _Listener:
    """The server's callbacks (on its own thread): a client subscribed to a channel."""

    def __init__(self) -> None:
        self.subscribed = threading.Event()
        self.resend = threading.Event()
        self.unsubscribed = threading.Event()  # every subscription has gone again
        self._lock = threading.Lock()
        self._subscriptions = 0

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._subscriptions += 1
            self.unsubscribed.clear()
        self.subscribed.set()
        self.resend.set()  # the main thread sends a late joiner the whole scene

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._subscriptions = max(0, self._subscriptions - 1)
            if not self._subscriptions:
                self.unsubscribed.set()


class _Backlog:
    """A channel of the live view whose every message a client gets, however late it
    subscribes: each message is kept, and those no subscriber there is now has had are sent
    when one is there (checked at each message and each tick of the view). While nobody is
    subscribed nothing is sent, so a client that subscribes then gets the whole history; a
    second client that subscribes while another is watching gets the messages from then on
    (the server cannot send to one client alone)."""

    def __init__(self, channel: Any) -> None:
        self.channel = channel
        self._kept: list[tuple[Any, int | None]] = []
        self._sent = 0  # _kept[:_sent] reached the subscribers there are now

    def log(self, message: Any, *, log_time: int | None = None) -> None:
        """Keep ``message`` (a channel's ``log``, as the publisher calls it) and send it if
        someone is subscribed."""
        self._kept.append((message, log_time))
        self.sync()

    def sync(self) -> None:
        """Send the subscribers what they have not had (nothing while there are none)."""
        if not self.channel.has_sinks():
            self._sent = 0
            return
        for message, log_time in self._kept[self._sent:]:
            self.channel.log(message, log_time=log_time)
        self._sent = len(self._kept)


class LiveView:
    """A run served live over the Foxglove WebSocket protocol at ``host:port`` (port 0: any
    free port; :attr:`url` says which), paced to ``speed`` times real time. With ``wait``
    (seconds), simulated time starts once a client has subscribed to a channel, or after
    ``wait`` seconds without one (``say`` is told so)."""

    def __init__(self, setup: RunSetup, speed: float, host: str = "127.0.0.1", port: int = 8765,
                 wait: float | None = None, say: Callable[[str], None] = print) -> None:
        require_sdk("--live")
        import foxglove
        from foxglove.websocket import Capability

        self.publisher = RunPublisher(setup)
        self._backlogs = (_Backlog(self.publisher.log_channel),
                          _Backlog(self.publisher.coverage_channel))
        self.publisher.log_channel, self.publisher.coverage_channel = self._backlogs
        self.speed = speed
        self.wait = wait
        self._say = say
        self._listener = _Listener()
        try:
            self.server = foxglove.start_server(
                name=f"mdcpp {setup.title}", host=host, port=port,
                capabilities=[Capability.Time], server_listener=self._listener,
                context=self.publisher.context)
        except RuntimeError as e:
            raise SetupError(f"--live-port {port}: cannot serve the live view on {host}: "
                             f"{e}") from None
        self.url = f"ws://{host}:{self.server.port}"
        self._pacer = Pacer(speed)

    def __call__(self, event: dict[str, Any]) -> None:
        if self._pacer.wall0 is None:
            self._start()
        if event.get("type") in Replay.KERNEL_EVENTS:
            self.pace(self.publisher.replay.time_of(event))
        self.publisher(event)

    def _start(self) -> None:
        """Start the clock of the view, once a client has subscribed if :attr:`wait` says so
        (before the run's first message, so that it is sent the run from t = 0)."""
        if self.wait is not None:
            deadline = time.monotonic() + self.wait
            while not self._listener.subscribed.wait(min(0.2, max(0.0, deadline -
                                                                 time.monotonic()))):
                if time.monotonic() >= deadline:
                    self._say(f"warning: no Foxglove client subscribed within {self.wait:g} s "
                              f"(--live-wait): the run starts; a client that connects later "
                              f"is sent the scene as it is then, and every /log line")
                    break
        self._pacer.start()

    def pace(self, t: float) -> None:
        """Return once the wall clock has reached simulated time ``t`` (at :attr:`speed`),
        moving the robots and the clock of the view meanwhile."""
        if self._pacer.wall0 is None:
            self._start()
        self._sync()
        for shown in self._pacer.ticks(t):
            self.publisher.poses_until(shown)
            self.publisher.publish_robots(shown)
            self.server.broadcast_time(ns(shown))
            self._sync()
        self.server.broadcast_time(ns(self._pacer.shown))

    def _sync(self) -> None:
        """Send a client that joined the whole scene, and every client the backlogs."""
        if self._listener.resend.is_set():
            self._listener.resend.clear()
            self.publisher.publish_state(self._pacer.shown)
        for backlog in self._backlogs:
            backlog.sync()

    def finish(self, end: float, summary: str, paced: bool = True) -> None:
        """The run ended at ``end``: wait for it (if ``paced``: not after a Ctrl-C), then the
        last grid and log line."""
        if paced:
            self.pace(end)
        self.publisher.finish(end, summary)

    def close(self, keep: bool = True) -> None:
        """Stop the server (idempotent). After a run that ended (``keep``), once every client
        has left, or :data:`LINGER_S` after the last message if one stays subscribed; after a
        failure or an interrupt (``keep`` False), at once."""
        if keep and self._listener.subscribed.is_set():
            for backlog in self._backlogs:
                backlog.sync()
            self._listener.unsubscribed.wait(LINGER_S)
        self.server.stop()
