"""The message bus: robots' radios over real zenoh, made repeatable under SimPy's clock.

A robot's :class:`BusRadio` publishes each message as an envelope
(:mod:`mdcpp_sim.comm.envelope`) on ``mdcpp/<run>/radio/<src>/<dst|all>``. The kernel's zenoh
session subscribes to every radio key; the :class:`~mdcpp_sim.comm.router.Router` decides who
hears each message and when, and the bus publishes each copy on
``mdcpp/<run>/robot/<dst>/inbox``. The same session subscribes to the inboxes of local robots; a
copy is handed to its robot's radio (a SimPy event) when the clock reaches its delivery time.

Determinism (docs/bus.md has the full argument): zenoh threads only queue raw samples.
:meth:`Bus.settle`, called by the kernel before the clock advances, blocks until every
publication made so far has arrived where it was sent (it knows each local radio's pending
``(src, seq)``, each pending inbox copy, and what each remote party reported), then routes the
radio batch in canonical order. Routing, draws and deliveries are ordered by (t, src, seq, dst)
only, so nothing depends on thread timing or on zenoh's arrival order.

Remote parties (a robot whose logic runs in another OS process, with its own zenoh session) use
:class:`RemoteParty`. They are reactive for now: a remote party acts only when copies are
delivered to it, at their delivery time, and after handling each it reports ``{"t", "handled",
"sent", "bye"}`` on ``mdcpp/<run>/kernel/party/<id>/report``. ``settle`` waits until every copy
delivered to the party is reported handled and every envelope it reported sent has arrived.
Agents with timers of their own run in agent hosts instead (``host_ids``; see ``agent_host.py``
and ``docs/agents.md``), which the kernel steps in virtual time."""

from __future__ import annotations

import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import msgpack
import simpy
import zenoh

from mdcpp_sim.api.grid import Point
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.envelope import EnvelopeError, decode, pack
from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.router import Delivery, Router
from mdcpp_sim.comm.zenoh_session import BLOCK, listen_endpoints, open_session
from mdcpp_sim.errors import BusError
from mdcpp_sim.scenario import CommConfig

_RADIO, _INBOX, _REPORT = "radio", "inbox", "report"
REPORT_KEYS = frozenset({"t", "handled", "sent", "bye"})


# --- the inbox attachment --------------------------------------------------------------------


def pack_delivery_tag(t: float, index: int, count: int) -> bytes:
    """The attachment of an inbox copy: msgpack ``[t, index, count]``.

    ``t`` is the simulated delivery time; the copy is the ``index``-th (0-based) of ``count``
    copies delivered to this robot at ``t``, numbered in (src, seq) order, so a receiver can
    handle them in canonical order whatever order zenoh hands them over in.
    """
    return msgpack.packb([float(t), index, count])


def unpack_delivery_tag(data: bytes | None) -> tuple[float, int, int]:
    """Inverse of :func:`pack_delivery_tag`; raises :class:`EnvelopeError` if malformed."""
    if data is None:
        raise EnvelopeError("inbox copy without delivery tag attachment")
    try:
        obj = msgpack.unpackb(data)
    except Exception as e:
        raise EnvelopeError(f"bad delivery tag: {e}") from None
    if (
        not isinstance(obj, list)
        or len(obj) != 3
        or type(obj[0]) is not float
        or not math.isfinite(obj[0])
        or type(obj[1]) is not int
        or type(obj[2]) is not int
        or not 0 <= obj[1] < obj[2]
    ):
        raise EnvelopeError(f"bad delivery tag {obj!r}")
    return obj[0], obj[1], obj[2]


def pack_report(t: float | None, handled: int, sent: int, bye: bool = False) -> bytes:
    """A remote party's accounting report (see the module docstring)."""
    return msgpack.packb(
        {"t": None if t is None else float(t), "handled": handled, "sent": sent, "bye": bye}
    )


def unpack_report(data: bytes) -> tuple[float | None, int, int, bool]:
    """Inverse of :func:`pack_report`; raises :class:`EnvelopeError` if malformed."""
    try:
        obj = msgpack.unpackb(data)
    except Exception as e:
        raise EnvelopeError(f"bad report: {e}") from None
    if not isinstance(obj, dict) or obj.keys() != REPORT_KEYS:
        raise EnvelopeError(f"bad report {obj!r}")
    t, handled, sent, bye = obj["t"], obj["handled"], obj["sent"], obj["bye"]
    if (
        (t is not None and type(t) is not float)
        or type(handled) is not int
        or type(sent) is not int
        or handled < 0
        or sent < 0
        or type(bye) is not bool
    ):
        raise EnvelopeError(f"bad report {obj!r}")
    return t, handled, sent, bye


# --- the local radio -------------------------------------------------------------------------


def check_destination(src: int, dst: int, team: frozenset[int]) -> None:
    """A unicast must go to another robot of the team (ValueError otherwise)."""
    if dst == src or dst not in team:
        raise ValueError(f"robot {src} cannot send to {dst!r}: not another robot")


class Mailbox:
    """Delivered messages a robot has not received yet, and its one pending receive event.

    While a receive event is pending, :meth:`receive` returns that same event, so an agent that
    waits on ``any_of([radio.receive(), timeout])`` and times out loses no message. An event that
    has fired holds its message.
    """

    def __init__(self, env: simpy.Environment) -> None:
        self._env = env
        self._items: deque[Message] = deque()
        self._getter: simpy.Event | None = None

    def __len__(self) -> int:
        return len(self._items)

    def receive(self) -> simpy.Event:
        getter = self._getter
        if getter is not None and not getter.triggered:
            return getter
        ev = self._env.event()
        if self._items:
            ev.succeed(self._items.popleft())
        else:
            self._getter = ev
        return ev

    def put(self, msg: Message) -> None:
        getter = self._getter
        if getter is not None and not getter.triggered:
            self._getter = None
            getter.succeed(msg)
        else:
            self._items.append(msg)


class BusRadio:
    """A local robot's :class:`~mdcpp_sim.api.robot.Radio`: real zenoh puts, SimPy receives."""

    def __init__(self, bus: Bus, robot_id: int) -> None:
        self._bus = bus
        self.id = robot_id
        self._seq = 0
        self._mailbox = Mailbox(bus.env)

    @property
    def sent(self) -> int:
        """Envelopes this radio has published (its next ``seq``)."""
        return self._seq

    @property
    def waiting(self) -> int:
        """Messages delivered to this robot that it has not received yet."""
        return len(self._mailbox)

    def send(self, dst: int, kind: str, body: Any) -> None:
        """Publish one message to robot ``dst`` (raises ValueError for an unknown or own id)."""
        check_destination(self.id, dst, self._bus._ids)
        self._publish(dst, kind, body)

    def broadcast(self, kind: str, body: Any) -> None:
        """Publish one message that every other robot in range may hear."""
        self._publish(None, kind, body)

    def receive(self) -> simpy.Event:
        """An event whose value is the next delivered :class:`Message` (see :class:`Mailbox`)."""
        return self._mailbox.receive()

    def _hand_over(self, msg: Message) -> None:
        self._mailbox.put(msg)

    def _publish(self, dst: int | None, kind: str, body: Any) -> None:
        bus = self._bus
        if bus._closed:
            raise BusError("the bus is closed")
        seq = self._seq
        payload = pack(self.id, dst, seq, bus.env.now, kind, body)
        self._seq = seq + 1
        bus._radio_pending[(self.id, seq)] = payload
        bus._put(bus._radio_publisher(self.id, dst), payload)


# --- remote party accounting (kernel side) ---------------------------------------------------


class _Party:
    """What the kernel knows about one remote party, or one agent host (``host=True``)."""

    def __init__(self, robot_id: int, publisher: zenoh.Publisher, host: bool = False) -> None:
        self.id = robot_id
        self.host = host  # stepped by the kernel, which reports what it sent (agent_host.py)
        self.publisher = publisher  # its inbox (remote destinations only, unless a host)
        self.hello = False
        self.matched = False
        self.bye = False
        self.handled = 0  # copies it reports handled
        self.sent = 0  # envelopes it reports published (seqs 0 .. sent-1)
        self.delivered = 0  # copies published to its inbox
        self.watermark = 0  # every seq < watermark has arrived
        self.ahead: set[int] = set()  # arrived seqs >= watermark

    @property
    def ready(self) -> bool:
        if self.host:
            return True
        if not self.matched and self.hello:
            self.matched = bool(self.publisher.matching_status.matching)
        return self.hello and self.matched

    def accept(self, seq: int) -> bool:
        """Record an arrived ``seq``; False if it is a duplicate."""
        if seq < self.watermark or seq in self.ahead:
            return False
        self.ahead.add(seq)
        while self.watermark in self.ahead:
            self.ahead.discard(self.watermark)
            self.watermark += 1
        return True

    def settled(self) -> bool:
        if self.host:
            return self.watermark >= self.sent
        return self.ready and self.handled >= self.delivered and self.watermark >= self.sent


# --- how samples get from zenoh to the kernel thread -----------------------------------------

Item = tuple[str, str, bytes, bytes | None]  # plane, key, payload, attachment
Hook = Callable[[str], None]


class _CallbackIntake:
    """Python callback subscribers; a callback only appends the raw sample under a condition."""

    def __init__(self, session: zenoh.Session, planes: Sequence[tuple[str, str]],
                 hook: Hook | None) -> None:
        self._cond = threading.Condition()
        self._items: list[Item] = []
        self._waiting = False
        self._subs = [session.declare_subscriber(key, self._callback(plane, hook))
                      for plane, key in planes]

    def _callback(self, plane: str, hook: Hook | None) -> Callable[[zenoh.Sample], None]:
        cond = self._cond

        def on_sample(sample: zenoh.Sample) -> None:
            if hook is not None:
                hook(plane)
            att = sample.attachment
            item = (plane, str(sample.key_expr), sample.payload.to_bytes(),
                    None if att is None else att.to_bytes())
            with cond:
                self._items.append(item)
                if self._waiting:
                    cond.notify()

        return on_sample

    def drain(self) -> list[Item]:
        with self._cond:
            items, self._items = self._items, []
        return items

    def wait(self, timeout: float) -> None:
        """Return when a sample may have arrived, or after ``timeout`` seconds."""
        with self._cond:
            if self._items:
                return
            self._waiting = True
            try:
                self._cond.wait(timeout)
            finally:
                self._waiting = False

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


class _ChannelIntake:
    """zenoh FIFO channels, drained by the kernel thread: no Python thread per sample.

    A session's own puts reach its channels synchronously, so local traffic never waits; only
    remote parties' samples do, and waiting polls with short sleeps. A full channel would block
    the publisher, so channels are large and the bus drains them every ``DRAIN_EVERY`` own puts.
    """

    CAPACITY = 1 << 20
    DRAIN_EVERY = 1 << 14

    def __init__(self, session: zenoh.Session, planes: Sequence[tuple[str, str]],
                 hook: Hook | None) -> None:
        self._hook = hook
        self._subs = [
            (plane, session.declare_subscriber(key, zenoh.handlers.FifoChannel(self.CAPACITY)))
            for plane, key in planes
        ]
        self._sleep = 0.0

    def drain(self) -> list[Item]:
        items: list[Item] = []
        hook = self._hook
        for plane, sub in self._subs:
            recv = sub.try_recv
            while (sample := recv()) is not None:
                if hook is not None:
                    hook(plane)
                att = sample.attachment
                items.append((plane, str(sample.key_expr), sample.payload.to_bytes(),
                              None if att is None else att.to_bytes()))
        self._sleep = 0.0 if items else self._sleep
        return items

    def wait(self, timeout: float) -> None:
        self._sleep = min(max(self._sleep * 2, 5e-5), 2e-3)
        time.sleep(min(self._sleep, timeout))

    def close(self) -> None:
        for _, sub in self._subs:
            sub.undeclare()


# --- the bus ---------------------------------------------------------------------------------


class _Pending:
    """A copy published on a local robot's inbox, not arrived yet."""

    __slots__ = ("t", "src", "seq", "tag", "msg")

    def __init__(self, t: float, src: int, seq: int, tag: bytes, msg: Message | None) -> None:
        self.t, self.src, self.seq, self.tag, self.msg = t, src, seq, tag, msg


class Bus:
    """The run's message bus (the kernel/bus contract of ``docs/architecture.md``).

    ``robot_ids`` are all robots; those in ``remote_ids`` have no local radio and are reached
    through :class:`RemoteParty` in another process. ``settle_timeout`` (wall-clock seconds) only
    bounds how long :meth:`settle` waits for a message that never comes before raising
    :class:`BusError`; it never affects results. ``intake`` chooses how samples reach the kernel
    thread: ``"channel"`` (zenoh FIFO channels, the fast default) or ``"callback"`` (Python
    callbacks that append under a condition variable). ``callback_hook(plane)`` runs for every
    sample before it is queued (in the zenoh callback thread with ``"callback"``); tests use it to
    perturb thread timing.
    """

    def __init__(
        self,
        env: simpy.Environment,
        comm: CommConfig,
        streams: RandomStreams,
        run_id: str,
        position_of: Callable[[int], Point],
        robot_ids: Sequence[int],
        *,
        remote_ids: Sequence[int] = (),
        host_ids: Sequence[int] = (),
        on_due: Callable[[int, list[tuple[int, int]]], None] | None = None,
        settle_timeout: float = 10.0,
        intake: str = "channel",
        callback_hook: Hook | None = None,
    ) -> None:
        self.env = env
        self.comm = comm
        self.keys = KeySpace(run_id)
        self.router = Router(
            env, comm, streams, position_of, robot_ids, self._deliver, self._queued
        )
        if not self.router.latency.minimum > 0:
            raise BusError("latency must be > 0: it is the bus's lookahead")
        self._ids = frozenset(self.router.robot_ids)
        unknown = set(remote_ids) - self._ids
        if unknown:
            raise ValueError(f"remote ids {sorted(unknown)} are not robot ids")
        if intake not in ("channel", "callback"):
            raise ValueError(f"intake must be 'channel' or 'callback', not {intake!r}")
        if set(host_ids) - self._ids or set(host_ids) & set(remote_ids):
            raise ValueError(f"host ids {sorted(host_ids)} must be robot ids, none of them remote")
        if host_ids and on_due is None:
            raise ValueError("agent hosts need an on_due callback")
        self._remote_ids = frozenset(remote_ids) | frozenset(host_ids)
        self._host_ids = frozenset(host_ids)
        self._on_due = on_due
        self._local_ids = tuple(r for r in self.router.robot_ids if r not in self._remote_ids)
        self.settle_timeout = float(settle_timeout)
        self._closed = False

        # kernel-thread state
        self._radio_pending: dict[tuple[int, int], bytes] = {}
        self._inbox_pending: dict[tuple[int, bytes], _Pending] = {}
        self._inbox_arrived: dict[tuple[int, int, int], Message] = {}
        self._batch: list[tuple[Message, bytes]] = []
        self._publishers: dict[tuple[int, int | None], zenoh.Publisher] = {}
        self._puts = 0
        self._radio_keys: dict[str, tuple[int, int | None]] = {}  # parsed radio keys
        self._inbox_keys = {self.keys.inbox(r): r for r in self._local_ids}

        self.session = open_session(comm.zenoh)
        try:
            self._radios = {r: BusRadio(self, r) for r in self._local_ids}
            self._inbox_pub = {
                r: self.session.declare_publisher(self.keys.inbox(r), congestion_control=BLOCK)
                for r in self._local_ids
            }
            self._parties = {
                r: _Party(
                    r,
                    self.session.declare_publisher(
                        self.keys.inbox(r),
                        congestion_control=BLOCK,
                        allowed_destination=zenoh.Locality.REMOTE,
                    ),
                )
                for r in sorted(self._remote_ids - self._host_ids)
            }
            for r in sorted(self._host_ids):  # a host in this process shares the session
                pub = self.session.declare_publisher(self.keys.inbox(r), congestion_control=BLOCK)
                self._parties[r] = _Party(r, pub, host=True)
            planes = [(_RADIO, self.keys.radio_wildcard), (_REPORT, self.keys.report_wildcard)]
            if self._local_ids:  # hosts take their inbox copies themselves
                planes.append((_INBOX, self.keys.inbox_wildcard))
            intake_cls = _ChannelIntake if intake == "channel" else _CallbackIntake
            self._intake: _ChannelIntake | _CallbackIntake = intake_cls(
                self.session, planes, callback_hook
            )
        except BaseException:
            self.session.close()
            raise

    # --- the contract ------------------------------------------------------------------------

    def radio(self, robot_id: int) -> BusRadio:
        """The radio of local robot ``robot_id``."""
        try:
            return self._radios[robot_id]
        except KeyError:
            where = "remote" if robot_id in self._remote_ids else "unknown"
            raise ValueError(f"no local radio for {where} robot {robot_id!r}") from None

    def settle(self) -> None:
        """Wait until everything published so far has arrived, then route it.

        Routes the radio messages that arrived (all sent at ``env.now``) in canonical order. The
        copies for local robots are published on their inboxes at once and ``settle`` waits for
        them too, so that when SimPy's clock reaches a copy's delivery time the copy is already
        here and is handed to the radio (an event at that time) in (src, seq) order. Copies for
        remote parties are published at their delivery time. Raises :class:`BusError` if
        something published has not arrived within ``settle_timeout`` wall-clock seconds.
        """
        if self._closed:
            raise BusError("the bus is closed")
        if not (self._radio_pending or self._inbox_pending or self._parties or self._batch):
            return  # nothing in flight (stray samples wait in the intake until the next drain)
        self._wait()
        if self._batch:
            batch, self._batch = self._batch, []
            self.router.route(batch)  # publishes local inbox copies (self._queued)
            self._wait()

    def expect_sent(self, robot_id: int, sent: int) -> None:
        """An agent host reports that its radio has published ``sent`` envelopes in all."""
        party = self._parties[robot_id]
        assert party.host
        party.sent = max(party.sent, sent)

    def stats(self) -> dict[str, Any]:
        """The ``messages`` section of ``result.json`` (fields in docs/bus.md)."""
        stats = self.router.stats()
        # published by local radios since the last settle, so not routed (yet): e.g. sent at the
        # instant the run ended
        stats["unrouted"] = len(self._radio_pending) + sum(
            1 for m, _ in self._batch if m.src not in self._parties
        )
        return stats

    @property
    def delivery_log(self) -> list[tuple[float, int, int, int]]:
        """Every delivered copy as ``(t, src, dst, seq)``, in delivery order."""
        return self.router.delivery_log

    def endpoints(self) -> list[str]:
        """Where another process's zenoh session can connect to reach this bus."""
        return listen_endpoints(self.session)

    def poll(self) -> None:
        """Account for whatever has arrived, without waiting (e.g. stray malformed samples)."""
        self._drain()

    def close(self) -> None:
        """Tell remote parties to stop, then close the zenoh session (idempotent, never hangs)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._parties:
                self._say_goodbye()
        finally:
            try:
                self._intake.close()
            finally:
                self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- publishing --------------------------------------------------------------------------

    def _radio_publisher(self, src: int, dst: int | None) -> zenoh.Publisher:
        pub = self._publishers.get((src, dst))
        if pub is None:
            pub = self._publishers[(src, dst)] = self.session.declare_publisher(
                self.keys.radio(src, dst), congestion_control=BLOCK
            )
        return pub

    def _put(self, pub: zenoh.Publisher, payload: bytes, attachment: bytes | None = None) -> None:
        pub.put(payload, attachment=attachment)
        self._puts += 1
        if self._puts >= _ChannelIntake.DRAIN_EVERY:  # keep our own channels from filling up
            self._puts = 0
            self._drain()

    def _queued(self, copies: list[Delivery]) -> None:
        """Router callback after routing: publish local robots' copies on their inboxes now."""
        groups: dict[tuple[int, float], list[Delivery]] = {}
        parties, host_ids = self._parties, self._host_ids
        for d in copies:
            if d.dst in host_ids:  # the host takes it, by (src, seq), when the kernel says
                self._put(parties[d.dst].publisher, d.payload)
            elif d.dst not in parties:
                groups.setdefault((d.dst, d.t), []).append(d)
        pending = self._inbox_pending
        for (dst, t), group in groups.items():
            pub = self._inbox_pub[dst]
            n = len(group)
            for i, d in enumerate(group):
                tag = pack_delivery_tag(t, i, n)
                pending[(dst, d.payload)] = _Pending(t, d.src, d.seq, tag, d.msg)
                self._put(pub, d.payload, tag)

    def _deliver(self, batch: list[Delivery]) -> None:
        """Router callback at delivery time: hand local copies over, publish remote ones."""
        remote: dict[int, list[Delivery]] = {}
        arrived = self._inbox_arrived
        radios = self._radios
        for d in batch:
            radio = radios.get(d.dst)
            if radio is None:
                remote.setdefault(d.dst, []).append(d)
                continue
            msg = arrived.pop((d.dst, d.src, d.seq), None)
            if msg is None:  # settle() waited for it, so this is a bug, not a timing problem
                raise BusError(f"inbox copy (dst, src, seq) {(d.dst, d.src, d.seq)} is missing")
            radio._hand_over(msg)
        for dst, group in remote.items():
            party = self._parties[dst]
            if party.host:
                assert self._on_due is not None
                self._on_due(dst, [(d.src, d.seq) for d in group])
                continue
            if not party.ready:
                raise BusError(f"remote party {dst} is not connected (no hello report)")
            party.delivered += len(group)
            n = len(group)
            for i, d in enumerate(group):
                self._put(party.publisher, d.payload, pack_delivery_tag(d.t, i, n))

    # --- the kernel thread's side of arrivals ------------------------------------------------

    def _wait(self) -> None:
        """Block until every publication made so far has arrived and been accounted for."""
        deadline: float | None = None
        while True:
            self._drain()
            if self._settled():
                return
            now = time.monotonic()
            if deadline is None:
                deadline = now + self.settle_timeout
            elif now >= deadline:
                raise BusError(self._describe_missing())
            self._intake.wait(deadline - now)

    def _drain(self) -> None:
        for plane, key, payload, att in self._intake.drain():
            if plane == _RADIO:
                self._on_radio(key, payload)
            elif plane == _INBOX:
                self._on_inbox(key, payload, att)
            else:
                self._on_report(key, payload)

    def _malformed(self) -> None:
        self.router.count_malformed()

    def _on_radio(self, key: str, payload: bytes) -> None:
        try:
            parsed = self._radio_keys.get(key)
            if parsed is None:
                parsed = self.keys.parse_radio(key)
                if len(self._radio_keys) < 100_000:
                    self._radio_keys[key] = parsed
            src, dst = parsed
            msg = decode(payload)
        except ValueError:  # EnvelopeError is a ValueError
            return self._malformed()
        if msg.src != src or msg.dst != dst:
            return self._malformed()
        party = self._parties.get(src)
        if party is not None:
            if not party.accept(msg.seq):
                return self._malformed()
        elif self._radio_pending.get((src, msg.seq)) == payload:
            del self._radio_pending[(src, msg.seq)]
        else:  # unknown sender, or not what the local radio published (forged, duplicate)
            return self._malformed()
        self._batch.append((msg, payload))

    def _on_inbox(self, key: str, payload: bytes, att: bytes | None) -> None:
        dst = self._inbox_keys.get(key)
        if dst is None:
            try:
                dst = self.keys.parse_robot(key, "inbox")
            except ValueError:
                return self._malformed()
            if dst in self._host_ids:
                return  # a host's own copy, seen because the host shares this session
        entry = self._inbox_pending.get((dst, payload))
        if entry is None or entry.tag != att:
            return self._malformed()  # not a copy the router published (forged, duplicate)
        del self._inbox_pending[(dst, payload)]
        msg = entry.msg if entry.msg is not None else decode(payload)
        self._inbox_arrived[(dst, entry.src, entry.seq)] = msg

    def _on_report(self, key: str, payload: bytes) -> None:
        try:
            rid = self.keys.parse_report(key)
            t, handled, sent, bye = unpack_report(payload)
        except ValueError:
            return self._malformed()
        party = self._parties.get(rid)
        if party is None:
            return self._malformed()
        party.hello = True
        party.handled = max(party.handled, handled)
        party.sent = max(party.sent, sent)
        party.bye = party.bye or bye
        if party.handled > party.delivered:
            raise BusError(f"remote party {rid} reports {party.handled} copies handled, "
                           f"but only {party.delivered} were delivered to it")

    def _settled(self) -> bool:
        if self._radio_pending or self._inbox_pending:
            return False
        for party in self._parties.values():
            if not party.settled():
                return False
        return True

    def _describe_missing(self) -> str:
        parts = []
        if self._radio_pending:
            keys = sorted(self._radio_pending)[:5]
            parts.append(f"{len(self._radio_pending)} radio publication(s) never reached the "
                         f"router, e.g. (src, seq) {keys}")
        if self._inbox_pending:
            keys = sorted((dst, p.src, p.seq) for (dst, _), p in self._inbox_pending.items())
            parts.append(f"{len(self._inbox_pending)} inbox copies never arrived, e.g. "
                         f"(dst, src, seq) {keys[:5]}")
        for p in self._parties.values():
            if not p.hello:
                parts.append(f"remote party {p.id} never said hello on {self.keys.report(p.id)}")
            elif not p.ready:
                parts.append(f"remote party {p.id} has no subscriber on {self.keys.inbox(p.id)}")
            else:
                if p.handled < p.delivered:
                    parts.append(f"remote party {p.id} reported {p.handled} of {p.delivered} "
                                 f"delivered copies handled")
                if p.watermark < p.sent:
                    parts.append(f"remote party {p.id} reported {p.sent} envelopes sent, only "
                                 f"seqs < {p.watermark} arrived")
        return (f"bus.settle() timed out after {self.settle_timeout:g} s at t={self.env.now}: "
                + "; ".join(parts))

    def _say_goodbye(self, timeout: float = 2.0) -> None:
        """Publish ``kernel/stop`` and wait briefly for every remote party's ``bye`` report."""
        self.session.put(self.keys.stop, b"", congestion_control=BLOCK)
        deadline = time.monotonic() + timeout
        while True:
            self._drain()
            if all(p.bye or not p.hello for p in self._parties.values()):
                return
            now = time.monotonic()
            if now > deadline:
                return
            self._intake.wait(min(0.05, deadline - now))


# --- the remote side -------------------------------------------------------------------------


class RemoteParty:
    """The far end of the bus for one robot whose logic runs in this (other) process.

    Usage, with a session connected to the kernel's :meth:`Bus.endpoints`::

        party = RemoteParty(session, run_id, robot_id)
        party.connect()
        for msg in party.deliveries():       # canonical order; ends when the kernel stops
            party.send(msg.src, "echo", msg.body)   # sent_at = the delivery time
        party.close()

    A copy is reported handled (with the count of envelopes sent so far) when the caller asks
    for the next one, so everything sent in response to a copy is accounted for before the
    kernel's clock moves on.
    """

    def __init__(self, session: zenoh.Session, run_id: str, robot_id: int) -> None:
        self.session = session
        self.keys = KeySpace(run_id)
        self.id = robot_id
        self.now = 0.0
        self._seq = 0
        self._handled = 0
        self._unreported = False
        self._queue: queue.Queue[tuple[str, bytes, bytes | None]] = queue.Queue()
        self._partial: dict[float, dict[int, Message]] = {}  # copies of a time, by index
        self._ready: deque[tuple[float, Message]] = deque()
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscribers: list[zenoh.Subscriber] = []
        self._stopped = False

    def _publisher(self, key: str) -> zenoh.Publisher:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.session.declare_publisher(
                key, congestion_control=BLOCK
            )
        return pub

    def connect(self, timeout: float = 10.0) -> None:
        """Wait until the kernel's subscribers are known, subscribe, and say hello."""
        report = self._publisher(self.keys.report(self.id))
        radio = self._publisher(self.keys.radio(self.id, None))
        deadline = time.monotonic() + timeout
        while not (report.matching_status.matching and radio.matching_status.matching):
            if time.monotonic() > deadline:
                raise BusError(f"no kernel bus found for run {self.keys.run_id}")
            time.sleep(0.002)
        q = self._queue
        self._subscribers.append(self.session.declare_subscriber(
            self.keys.inbox(self.id),
            lambda s: q.put(("inbox", s.payload.to_bytes(),
                             None if s.attachment is None else s.attachment.to_bytes())),
        ))
        self._subscribers.append(self.session.declare_subscriber(
            self.keys.stop, lambda s: q.put(("stop", b"", None))
        ))
        report.put(pack_report(None, 0, 0))

    def send(self, dst: int, kind: str, body: Any) -> None:
        """Publish one message to ``dst``, sent at the current delivery time."""
        if dst == self.id:
            raise ValueError(f"robot {self.id} cannot send to itself")
        self._publish(dst, kind, body)

    def broadcast(self, kind: str, body: Any) -> None:
        """Publish one broadcast, sent at the current delivery time."""
        self._publish(None, kind, body)

    @property
    def sent(self) -> int:
        """Envelopes published so far (the next ``seq``)."""
        return self._seq

    def _publish(self, dst: int | None, kind: str, body: Any) -> None:
        payload = pack(self.id, dst, self._seq, self.now, kind, body)
        self._seq += 1
        self._publisher(self.keys.radio(self.id, dst)).put(payload)

    def done(self) -> None:
        """Report every copy taken so far as handled (idempotent)."""
        if self._unreported:
            self._unreported = False
            self._publisher(self.keys.report(self.id)).put(
                pack_report(self.now, self._handled, self._seq)
            )

    def deliveries(self, idle_timeout: float = 0.2) -> Iterator[Message]:
        """Delivered copies in (time, src, seq) order, until the kernel says stop or leaves."""
        while True:
            self.done()
            msg = self._next(idle_timeout)
            if msg is None:
                return
            self._handled += 1
            self._unreported = True
            yield msg

    def _next(self, idle_timeout: float) -> Message | None:
        while not self._ready:
            if self._stopped:
                return None
            try:
                kind, payload, att = self._queue.get(timeout=idle_timeout)
            except queue.Empty:
                if not self.session.info.peers_zid() and not self.session.info.routers_zid():
                    return None  # the kernel's session is gone
                continue
            if kind == "stop":
                self._stopped = True
                continue
            try:
                msg = decode(payload)
                t, index, count = unpack_delivery_tag(att)
            except ValueError:
                continue  # not from the router; the kernel counts such things, we ignore them
            batch = self._partial.setdefault(t, {})
            batch[index] = msg
            if len(batch) == count:  # all copies due at t are here: hand them out in order
                del self._partial[t]
                self._ready.extend((t, batch[i]) for i in range(count))
        t, msg = self._ready.popleft()
        self.now = t
        return msg

    def close(self) -> None:
        """Say bye to the kernel and undeclare; the caller closes its session."""
        try:
            self._publisher(self.keys.report(self.id)).put(
                pack_report(self.now, self._handled, self._seq, bye=True)
            )
        finally:
            for sub in self._subscribers:
                sub.undeclare()
            for pub in self._publishers.values():
                pub.undeclare()
