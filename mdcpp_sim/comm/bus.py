"""The message bus: the robots' radio traffic over real zenoh, made repeatable under SimPy's clock.

Every robot's agent runs in an agent host (:mod:`mdcpp_sim.deploy.agent_host`), in the kernel's
process or in another one. A host publishes each message as an envelope
(:mod:`mdcpp_sim.comm.envelope`) on ``mdcpp/<run>/radio/<src>/<dst|all>`` and tells the kernel,
with each step's report, how many it has published in all (:meth:`Bus.expect_sent`). The
kernel's zenoh session subscribes to every radio key; the :class:`~mdcpp_sim.comm.router.Router`
decides who hears each message and when; the bus publishes each copy on the receiver's
``mdcpp/<run>/robot/<dst>/inbox`` at once, and when SimPy's clock reaches the copy's delivery
time it tells the kernel (``on_due``) which copies, by ``(src, seq)``, the host must hand over.

Determinism (docs/bus.md has the full argument): zenoh threads only queue raw samples.
:meth:`Bus.settle`, called by the kernel after each step of the hosts, blocks until every
envelope the hosts reported sent has arrived, then routes them in canonical order. Routing,
draws and deliveries are ordered by (t, src, seq, dst) only, so nothing depends on thread
timing or on zenoh's arrival order."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, ExitStack
from typing import Any

import simpy
import zenoh

from mdcpp_sim.api.grid import Point
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.envelope import decode
from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.router import Delivery, Router
from mdcpp_sim.comm.security import Role
from mdcpp_sim.comm.zenoh_session import BLOCK, close_session, listen_endpoints, open_session
from mdcpp_sim.errors import BusError
from mdcpp_sim.scenario import CommConfig

# How long (wall-clock seconds) settle() waits for an envelope a host reported sent before the
# run fails with a BusError. A host publishes its envelopes before it reports, so they are on
# the wire when the kernel waits; the limit only turns a lost one into a clear error, it never
# affects results. Read at each wait, so a test may shorten it.
SETTLE_TIMEOUT_S = 10.0


class _Sender:
    """What the kernel knows about one robot's radio traffic: what it sent, what has arrived."""

    def __init__(self, robot_id: int, inbox: zenoh.Publisher) -> None:
        self.id = robot_id
        self.inbox = inbox  # where the router's copies for this robot are published
        self.sent = 0  # envelopes its host reports published (seqs 0 .. sent-1)
        self.watermark = 0  # every seq < watermark has arrived
        self.ahead: set[int] = set()  # arrived seqs >= watermark

    def accept(self, seq: int) -> bool:
        """Record an arrived ``seq``; False if it arrived before (a duplicate)."""
        if seq < self.watermark or seq in self.ahead:
            return False
        self.ahead.add(seq)
        while self.watermark in self.ahead:
            self.ahead.discard(self.watermark)
            self.watermark += 1
        return True

    def settled(self) -> bool:
        return self.watermark >= self.sent

    def missing(self) -> int:
        """Envelopes reported sent that have not arrived."""
        return max(0, self.sent - self.watermark - sum(1 for s in self.ahead if s < self.sent))


class _ChannelIntake:
    """The radio subscriber: a zenoh FIFO channel, drained by the kernel thread.

    No Python code runs in zenoh's threads. A session's own puts (hosts in the kernel's
    process) reach the channel synchronously, so local traffic never waits; other processes'
    samples may, and waiting polls with short sleeps. The channel is large enough for any step.
    """

    CAPACITY = 1 << 20

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(self.CAPACITY))
        self._sleep = 0.0

    def drain(self) -> list[tuple[str, bytes]]:
        """Every sample queued so far, as ``(key, payload)``, in arrival order."""
        items: list[tuple[str, bytes]] = []
        recv = self._sub.try_recv
        while (sample := recv()) is not None:
            items.append((str(sample.key_expr), sample.payload.to_bytes()))
        self._sleep = 0.0 if items else self._sleep
        return items

    def wait(self, timeout: float) -> None:
        """Sleep a little (doubling up to 2 ms while nothing comes), at most ``timeout``."""
        self._sleep = min(max(self._sleep * 2, 5e-5), 2e-3)
        time.sleep(min(self._sleep, timeout))

    def close(self) -> None:
        self._sub.undeclare()


class Bus(AbstractContextManager):
    """The run's message bus (the kernel/bus contract of ``docs/architecture.md``).

    ``robot_ids`` are all robots, each run by an agent host. ``on_due(robot, [(src, seq), ...])``
    is called at each delivery time with the copies due at that robot, in canonical order.
    """

    def __init__(
        self,
        env: simpy.Environment,
        comm: CommConfig,
        streams: RandomStreams,
        run_id: str,
        position_of: Callable[[int], Point],
        robot_ids: Sequence[int],
        on_due: Callable[[int, list[tuple[int, int]]], None],
        walls: Callable[[Point, Point], bool] | None = None,
    ) -> None:
        self.env = env
        self.keys = KeySpace(run_id)
        self.router = Router(
            env, comm, streams, position_of, robot_ids, self._deliver, self._queued, walls=walls
        )
        if not self.router.latency.minimum > 0:
            raise BusError("latency must be > 0: it is the bus's lookahead")
        self._on_due = on_due
        self._closed = False
        self._batch: list[tuple[Message, bytes]] = []  # arrived, not routed yet
        self._radio_keys: dict[str, tuple[int, int | None]] = {}  # parsed radio keys
        self._unsettled: set[int] = set()  # senders some of whose envelopes have not arrived
        self._decoded: dict[int, dict[bytes, Message]] = {}  # see hand_over
        self._routing: dict[bytes, Message] = {}  # the batch being routed, by its bytes

        self.session = open_session(comm.zenoh, Role.kernel(run_id, self.router.robot_ids))
        with ExitStack() as opening:  # if the rest fails, what was opened is closed
            opening.callback(close_session, self.session)
            self._senders = {
                r: _Sender(r, self.session.declare_publisher(self.keys.inbox(r),
                                                             congestion_control=BLOCK))
                for r in self.router.robot_ids
            }
            self._intake = _ChannelIntake(self.session, self.keys.radio_wildcard)
            opening.callback(self._intake.close)
            self._resources = opening.pop_all()  # closed by close(), last opened first

    # --- the contract ------------------------------------------------------------------------

    def expect_sent(self, robot_id: int, sent: int) -> None:
        """Robot ``robot_id``'s host reports that its radio has published ``sent`` envelopes."""
        sender = self._senders[robot_id]
        if sent > sender.sent:
            sender.sent = sent
            if not sender.settled():
                self._unsettled.add(robot_id)

    def settle(self) -> None:
        """Wait until every envelope reported sent has arrived, then route what arrived.

        What arrived was sent at ``env.now`` (anything else is malformed); it is routed in
        canonical order, and each copy is published on its receiver's inbox at once. Raises
        :class:`BusError` if something reported sent has not arrived within
        :data:`SETTLE_TIMEOUT_S` wall-clock seconds.
        """
        if self._closed:
            raise BusError("the bus is closed")
        self._wait()
        if self._batch:
            batch, self._batch = self._batch, []
            self._routing = {payload: msg for msg, payload in batch}
            self.router.route(batch)  # publishes the copies (self._queued)
            self._routing = {}

    def hand_over(self, robot_id: int) -> dict[bytes, Message]:
        """Where this bus leaves, by their bytes, the envelopes it has decoded for robot
        ``robot_id``'s host in this process, which takes each instead of decoding that copy again
        (``HostRadio``): a decoded envelope goes with its message's first copy to that receiver
        alone, so no two robots share a body object. Only receivers asked for here get any (a
        host in another process decodes what it receives)."""
        return self._decoded.setdefault(robot_id, {})

    def stats(self) -> dict[str, Any]:
        """The ``messages`` section of ``result.json`` (fields in docs/bus.md)."""
        stats = self.router.stats()
        # reported sent but not routed: e.g. a run that stopped between a step and its settle
        stats["unrouted"] = sum(s.missing() for s in self._senders.values()) + len(self._batch)
        return stats

    def endpoints(self) -> list[str]:
        """Where another process's zenoh session can connect to reach this bus."""
        return listen_endpoints(self.session)

    def close(self) -> None:
        """Close the zenoh session (idempotent, never hangs)."""
        self._closed = True
        self._resources.close()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- router callbacks --------------------------------------------------------------------

    def _queued(self, copies: list[Delivery]) -> None:
        """After routing: publish every copy on its receiver's inbox (the host keys it by
        ``(src, seq)`` and hands it over when the kernel says it is due)."""
        senders, routing, decoded = self._senders, self._routing, self._decoded
        for d in copies:
            mine = decoded.get(d.dst)
            if mine is not None:  # the message's first copy to a host here: it takes the object
                msg = routing.pop(d.payload, None)
                if msg is not None:
                    mine[d.payload] = msg
            senders[d.dst].inbox.put(d.payload)

    def _deliver(self, batch: list[Delivery]) -> None:
        """At a delivery time: tell the kernel which copies are due, per receiver."""
        due: dict[int, list[tuple[int, int]]] = {}
        for d in batch:
            due.setdefault(d.dst, []).append((d.src, d.seq))
        for dst, copies in due.items():
            self._on_due(dst, copies)

    # --- the kernel thread's side of arrivals ------------------------------------------------

    def _wait(self) -> None:
        """Block until every envelope reported sent has arrived and been accounted for."""
        deadline: float | None = None
        limit = SETTLE_TIMEOUT_S
        while True:
            for key, payload in self._intake.drain():
                self._on_radio(key, payload)
            unsettled, senders = self._unsettled, self._senders
            for robot_id in [r for r in unsettled if senders[r].settled()]:
                unsettled.discard(robot_id)
            if not unsettled:
                return
            now = time.monotonic()
            if deadline is None:
                deadline = now + limit
            elif now >= deadline:
                raise BusError(self._describe_missing(limit))
            self._intake.wait(deadline - now)

    def _on_radio(self, key: str, payload: bytes) -> None:
        """Take one radio sample: a new envelope from a robot joins the batch; anything else
        (a bad key or envelope, a key that disagrees with it, an unknown or repeated
        ``(src, seq)``) is counted as malformed."""
        try:
            parsed = self._radio_keys.get(key)
            if parsed is None:
                parsed = self.keys.parse_radio(key)
                if len(self._radio_keys) < 100_000:
                    self._radio_keys[key] = parsed
            src, dst = parsed
            msg = decode(payload)
        except ValueError:  # EnvelopeError is a ValueError
            return self.router.count_malformed()
        if msg.src != src or msg.dst != dst:
            return self.router.count_malformed()
        sender = self._senders.get(src)
        if sender is None or not sender.accept(msg.seq):
            return self.router.count_malformed()
        self._batch.append((msg, payload))

    def _describe_missing(self, limit: float) -> str:
        parts = [f"robot {s.id} reported {s.sent} envelopes sent, only seqs < {s.watermark} "
                 f"arrived" for s in self._senders.values() if not s.settled()]
        return (f"bus.settle() timed out after {limit:g} s at t={self.env.now}: "
                + "; ".join(parts))
