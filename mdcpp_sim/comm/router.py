"""The distance-aware router: who hears a message, and when (docs/bus.md, "The router").

The router is pure SimPy and knows nothing of zenoh: the bus (:mod:`mdcpp_sim.comm.bus`) hands it
batches of decoded envelopes that were *sent at the current simulated time*, and gives it two
callbacks: ``queued`` (the copies a batch produced, as soon as they are decided) and ``deliver``
(the copies due now, when SimPy's clock reaches their time). For every message, in the
canonical order (sent_at, src, seq), and for every receiver (the one ``dst``, or every other robot
in increasing id order for a broadcast) it decides, in this order:

1. **range**: the distance between sender and receiver at ``sent_at`` is <= ``comm.range``
   (exactly at range is delivered; ``unlimited`` skips the test); with ``comm.walls: block`` on
   a map, the straight line between them must also cross no blocked cell (else ``walls``);
2. **blackout**: a robot or link blackout whose closed window holds ``sent_at`` drops the copy;
3. **loss**: the loss model (one or two draws on the link's streams);
4. **latency**: one draw on the link's stream; the copy is queued for ``sent_at + latency``.

Copies dropped at one stage take no draws at the later ones. Queued copies are delivered when
SimPy's clock reaches their time, in (time, src, seq, dst) order, whatever order they were queued
in; the copies due at one time are passed to ``deliver`` together.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import simpy

from mdcpp_sim.api.grid import Point
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.link_models import Blackouts, NoLossModel, make_latency, make_loss
from mdcpp_sim.scenario import CommConfig

DROP_CAUSES = ("range", "loss", "blackout", "malformed")


@dataclass(slots=True)
class Delivery:
    """One copy of a message, due at its receiver at simulated time ``t``."""

    t: float
    src: int
    dst: int
    seq: int
    kind: str
    payload: bytes  # the sender's envelope bytes, forwarded unchanged


class _KindStats:
    __slots__ = ("sent", "copies", "delivered", "range", "loss", "blackout", "walls")

    def __init__(self) -> None:
        self.sent = self.copies = self.delivered = 0
        self.range = self.loss = self.blackout = self.walls = 0

    def as_dict(self, walls: bool) -> dict[str, Any]:
        dropped = {"range": self.range, "loss": self.loss, "blackout": self.blackout}
        if walls:  # only when walls block: the records of other runs are as they were
            dropped["walls"] = self.walls
        return {
            "sent": self.sent,
            "copies": self.copies,
            "delivered": self.delivered,
            "in_flight": self.copies - self.delivered - sum(dropped.values()),
            "dropped": dropped,
        }


def _canonical(item: tuple[Message, bytes]) -> tuple[float, int, int]:
    """The routing order of a message: (sent_at, src, seq)."""
    msg = item[0]
    return (msg.sent_at, msg.src, msg.seq)


class Router:
    """Decides range, blackout, loss and latency per copy, and delivers on SimPy's clock.

    ``position_of(robot_id)`` must give the robot's position at ``env.now``; the router only ever
    asks for it while routing messages sent at ``env.now``, so this is the position at
    ``sent_at``. ``queued`` is called at the end of :meth:`route` with the copies it queued, in
    canonical order. ``deliver`` is called on the kernel thread, from inside ``env.step()``, once
    per delivery time with all the copies due then, in (src, seq, dst) order. ``walls(a, b)``,
    when given, says whether the line of sight from ``a`` to ``b`` is free (``comm.walls:
    block``); a copy without it is dropped and counted as ``walls``.
    """

    def __init__(
        self,
        env: simpy.Environment,
        comm: CommConfig,
        streams: RandomStreams,
        position_of: Callable[[int], Point],
        robot_ids: Sequence[int],
        deliver: Callable[[list[Delivery]], None],
        queued: Callable[[list[Delivery]], None],
        walls: Callable[[Point, Point], bool] | None = None,
    ) -> None:
        self.env = env
        self.walls = walls
        self.range_m = comm.range_m
        self.latency = make_latency(comm.latency, streams)
        self.loss = make_loss(comm.loss, streams)
        self.blackouts = Blackouts(comm.blackouts)
        self.position_of = position_of
        self.robot_ids = tuple(sorted(set(robot_ids)))
        if len(self.robot_ids) != len(robot_ids):
            raise ValueError(f"duplicate robot ids in {list(robot_ids)}")
        self._ids = frozenset(self.robot_ids)
        self._others = {r: tuple(o for o in self.robot_ids if o != r) for r in self.robot_ids}
        self.deliver = deliver
        self.queued = queued
        self._queue: list[tuple[float, int, int, int, Delivery]] = []
        self._timers: set[float] = set()
        self._by_kind: dict[str, _KindStats] = {}
        self.sent = 0
        self.broadcasts = 0
        self.copies = 0
        self.delivered = 0
        self.dropped = dict.fromkeys(DROP_CAUSES + (("walls",) if walls else ()), 0)

    # --- routing -----------------------------------------------------------------------------

    def count_malformed(self, n: int = 1) -> None:
        """Record ``n`` publications that were dropped before routing (see docs/bus.md)."""
        self.dropped["malformed"] += n

    def route(self, batch: Iterable[tuple[Message, bytes]]) -> None:
        """Route messages sent at ``env.now``, each given with its envelope bytes.

        The batch is sorted canonically first, so the caller may pass it in arrival order. A
        message that names an unknown robot, addresses its own sender, or was not sent at
        ``env.now`` (the router cannot know where robots were at another time) is counted as
        malformed and dropped.
        """
        now = self.env.now
        items = list(batch)
        if not items:
            return
        if len(items) > 1:
            items.sort(key=_canonical)
        ids = self._ids
        positions: dict[int, Point] = {}
        unlimited = math.isinf(self.range_m)
        walls = self.walls
        blackouts = self.blackouts if self.blackouts else None
        latency = self.latency
        lost = None if isinstance(self.loss, NoLossModel) else self.loss.lost
        queue = self._queue
        new: list[Delivery] = []
        for msg, payload in items:
            src, dst = msg.src, msg.dst
            if msg.sent_at != now or src not in ids or (
                dst is not None and (dst not in ids or dst == src)
            ):
                self.dropped["malformed"] += 1
                continue
            ks = self._by_kind.get(msg.kind)
            if ks is None:
                ks = self._by_kind[msg.kind] = _KindStats()
            self.sent += 1
            ks.sent += 1
            if dst is None:
                self.broadcasts += 1
                targets: Sequence[int] = self._others[src]
            else:
                targets = (dst,)
            self.copies += len(targets)
            ks.copies += len(targets)
            for d in targets:
                if not unlimited or walls is not None:
                    ps = positions.get(src)
                    if ps is None:
                        ps = positions[src] = self.position_of(src)
                    pd = positions.get(d)
                    if pd is None:
                        pd = positions[d] = self.position_of(d)
                    if not unlimited and math.hypot(ps[0] - pd[0], ps[1] - pd[1]) > self.range_m:
                        self.dropped["range"] += 1
                        ks.range += 1
                        continue
                    if walls is not None and not walls(ps, pd):
                        self.dropped["walls"] += 1
                        ks.walls += 1
                        continue
                if blackouts is not None and blackouts.covers(src, d, now):
                    self.dropped["blackout"] += 1
                    ks.blackout += 1
                    continue
                if lost is not None and lost(src, d):
                    self.dropped["loss"] += 1
                    ks.loss += 1
                    continue
                delay = latency.draw(src, d)
                t = now + delay  # exactly the time SimPy computes for timeout(delay)
                if not t > now:  # latency below the clock's resolution at this time
                    t = math.nextafter(now, math.inf)
                    delay = t - now
                copy = Delivery(t, src, d, msg.seq, msg.kind, payload)
                new.append(copy)
                heapq.heappush(queue, (t, src, msg.seq, d, copy))
                if t not in self._timers:
                    self._timers.add(t)
                    ev = self.env.timeout(delay, value=t)
                    ev.callbacks.append(self._fire)
        if new:
            self.queued(new)

    def _fire(self, ev: simpy.Event) -> None:
        t = ev.value
        self._timers.discard(t)
        queue = self._queue
        batch: list[Delivery] = []
        by_kind = self._by_kind
        while queue and queue[0][0] <= t:
            copy = heapq.heappop(queue)[4]
            by_kind[copy.kind].delivered += 1
            batch.append(copy)
        self.delivered += len(batch)
        if batch:
            self.deliver(batch)

    # --- accounting --------------------------------------------------------------------------

    @property
    def in_flight(self) -> int:
        """Copies queued for delivery and not delivered yet."""
        return len(self._queue)

    def stats(self) -> dict[str, Any]:
        """Counts for ``result.json`` ``messages`` (see docs/bus.md for the fields)."""
        return {
            "sent": self.sent,
            "broadcast": self.broadcasts,
            "copies": self.copies,
            "delivered": self.delivered,
            "in_flight": self.in_flight,
            "dropped": dict(self.dropped),
            "by_kind": {k: self._by_kind[k].as_dict(self.walls is not None)
                        for k in sorted(self._by_kind)},
        }
