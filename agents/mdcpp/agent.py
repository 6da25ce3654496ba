"""An MDCPP robot: Algorithm 1 offline, Algorithm 2 as a message protocol, Algorithm 3 online.

The robot knows only its own state and what reaches it over the radio. ``docs/protocol.md`` is
the protocol's specification; in brief:

- **Offline (Algorithm 1).** Every robot computes the same Lloyd goals and the same first
  capacity-constrained partition, keyed at the goals, from the mission seed. It claims its share
  and drives to its goal (its first covered cell).
- **Rounds (Algorithm 2).** A robot left with fewer than ``n0`` cells beyond its current leg
  broadcasts ``discover``; free robots that hear it answer ``here``. The smallest id of that
  neighbourhood leads the round (``call`` hands it over): it sends ``lock`` to each member, which
  freezes its swappable cells (all but the current leg's cell and ``reserve`` more) and answers
  ``locked`` with them and its position. The leader pools the cells, deals them at random in
  capacity shares, runs the pairwise heap swaps to a fixpoint and sends each member its share in
  ``assign``, retransmitted until ``ack``. Members that did not lock in time are left out
  (``release``). A locked member that hears nothing asks the leader (``status``).
- **Paths (Algorithm 3).** After every change of its cells a robot replans a nearest-neighbour
  (optionally 2-opt) path from where its current leg ends.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.mdcpp.ccvt_swap import ccvt_partition, random_deal, swap_until_stable
from agents.mdcpp.lloyd import lloyd
from agents.mdcpp.tour import plan_path
from mdcpp_sim.grid import Cell, Point
from mdcpp_sim.robot_api import AgentProcess, CoverResult, Message, RobotContext

RoundId = tuple[int, int]  # (robot that started it, its counter)


def offline_plan(ctx: RobotContext) -> tuple[dict[int, Cell], dict[int, list[Cell]]]:
    """Algorithm 1 and the first partition, as every robot computes them: goals and shares."""
    task = ctx.task
    ids = [s.id for s in task.team]
    alphas = [s.alpha for s in task.team]
    rng = np.random.default_rng(np.random.SeedSequence([task.seed, 0x4D444350]))  # "MDCP"
    result = lloyd(task.grid, alphas, rng)
    goals = dict(zip(ids, result.goals, strict=True))
    taken = set(goals.values())
    pool = [c for c in task.grid.cells() if c not in taken]
    keys = [task.grid.centroid(goals[i]) for i in ids]
    parts = ccvt_partition(task.grid, pool, keys, alphas, rng)
    return goals, dict(zip(ids, parts, strict=True))


def cells_of(body: Any) -> list[Cell]:
    return [(int(c[0]), int(c[1])) for c in body]


def wire(cells: Iterable[Cell]) -> list[list[int]]:
    return [[i, j] for i, j in sorted(cells)]


@dataclass
class Lock:
    """This robot's part in one round: what it froze and where it was."""

    rid: RoundId
    leader: int
    reserved: frozenset[Cell]
    swappable: frozenset[Cell]
    position: Point
    since: float
    queries: int = 0


@dataclass
class Discovery:
    rid: RoundId
    responders: set[int] = field(default_factory=set)
    called: int | None = None  # the leader this robot handed the round to


@dataclass
class Leading:
    rid: RoundId
    members: list[int]
    replies: dict[int, tuple[Point, float, frozenset[Cell]]] = field(default_factory=dict)
    refused: set[int] = field(default_factory=set)
    started: float = 0.0


@dataclass
class Decision:
    shares: dict[int, list[Cell]]
    unacked: set[int]
    tries: int = 0


class LatencyEstimate:
    """Smoothed one-way latency and its deviation (as TCP estimates RTT), for timeouts."""

    def __init__(self, initial: float = 0.25) -> None:
        self.mean, self.dev = initial, initial / 2

    def observe(self, sample: float) -> None:
        err = sample - self.mean
        self.mean += err / 8
        self.dev += (abs(err) - self.dev) / 4

    def timeout(self) -> float:
        """Long enough for a request and its answer, with margin."""
        return min(30.0, max(0.05, 2 * (self.mean + 4 * self.dev)) + 0.02)


class MdcppAgent:
    """One MDCPP robot."""

    def __init__(self, ctx: RobotContext) -> None:
        self.ctx = ctx
        self.id = ctx.body.id
        self.grid = ctx.task.grid
        p = ctx.task.params
        self.n0 = int(p.get("n0", 2))
        self.reserve = int(p.get("reserve", 1))
        self.give_up_s = float(p.get("give_up_s", 120.0))
        self.backoff_max_s = float(p.get("backoff_max_s", 10.0))
        self.improve = p.get("tour", "nearest_neighbour") == "two_opt"
        self.alpha = ctx.body.spec.alpha
        self.owned: set[Cell] = set()
        self.plan: list[Cell] = []
        self.leg_cell: Cell | None = None
        self.leg: Any = None
        self.lock: Lock | None = None
        self.discovery: Discovery | None = None
        self.leading: Leading | None = None
        self.decisions: dict[RoundId, Decision] = {}
        self.finished: set[RoundId] = set()
        self.counter = 0
        self.failures = 0
        self.next_try = 0.0
        self.latency = LatencyEstimate()
        self._timers: list[tuple[float, int, Callable[[], None]]] = []
        self._timer_seq = 0

    # --- the process ---------------------------------------------------------------------

    def run(self) -> AgentProcess:
        clock, radio = self.ctx.clock, self.ctx.radio
        goals, shares = offline_plan(self.ctx)
        self.goal = goals[self.id]
        self.owned = set(shares[self.id]) | {self.goal}
        self.ctx.telemetry.owned(self.owned)
        if self.id == min(goals):
            start = self.ctx.task.start
            self.ctx.telemetry.trace(
                "partition", initial=True, members=sorted(goals),
                positions={str(i): list(self.grid.centroid(g)) for i, g in goals.items()},
                cells={str(i): wire(s) for i, s in shares.items()},
                goals={str(i): list(g) for i, g in goals.items()}, start=list(start))
        self._start_leg(self.goal)
        self._replan()
        recv = radio.receive()
        wake, wake_at = None, math.inf
        while True:
            self._drive()
            if self._timers and self._timers[0][0] < wake_at:
                wake_at = self._timers[0][0]
                wake = clock.timeout(max(0.0, wake_at - clock.now))
            events = [recv] + [e for e in (self.leg, wake) if e is not None]
            yield clock.any_of(events)
            if self.leg is not None and self.leg.processed:
                result: CoverResult = self.leg.value
                self.leg = None
                self._on_covered(result.cell)
            while recv.processed:
                self._on_message(recv.value)
                recv = radio.receive()
            if wake is not None and wake.processed:
                wake, wake_at = None, math.inf
            self._run_timers()

    # --- driving and planning --------------------------------------------------------------

    def _start_leg(self, cell: Cell) -> None:
        self.leg_cell = cell
        self.leg = self.ctx.body.cover(cell)

    def _drive(self) -> None:
        """Start the next leg if idle; a locked robot only covers its reserved cells."""
        if self.leg is None and self.plan:
            nxt = self.plan[0]
            if self.lock is None or nxt in self.lock.reserved:
                self.plan.pop(0)
                self._start_leg(nxt)
        self._maybe_repartition()

    def _on_covered(self, cell: Cell) -> None:
        self.owned.discard(cell)
        self.leg_cell = None
        self.ctx.telemetry.owned(self.owned)

    def _replan(self) -> None:
        if self.leg_cell is not None:
            start = self.grid.centroid(self.leg_cell)
        else:
            start = self.ctx.body.position()
        rest = self.owned - {self.leg_cell}
        self.plan = plan_path(self.grid, start, rest, improve=self.improve)
        if self.lock is not None:  # reserved cells first: they are all it may cover while locked
            self.plan.sort(key=lambda c: c not in self.lock.reserved)

    def _set_owned(self, cells: set[Cell]) -> None:
        self.owned = cells
        self.ctx.telemetry.owned(self.owned)
        self._replan()

    # --- timers ----------------------------------------------------------------------------

    def _after(self, delay: float, fn: Callable[[], None]) -> None:
        self._timer_seq += 1
        heapq.heappush(self._timers, (self.ctx.clock.now + delay, self._timer_seq, fn))

    def _run_timers(self) -> None:
        now = self.ctx.clock.now
        while self._timers and self._timers[0][0] <= now:
            _, _, fn = heapq.heappop(self._timers)
            fn()

    # --- starting a round ------------------------------------------------------------------

    def _free(self) -> bool:
        return self.lock is None and self.discovery is None and self.leading is None

    def _maybe_repartition(self) -> None:
        spare = len(self.owned - {self.leg_cell})
        if spare >= self.n0 or not self._free() or self.ctx.clock.now < self.next_try:
            return
        self.counter += 1
        rid = (self.id, self.counter)
        self.discovery = Discovery(rid)
        self.ctx.radio.broadcast("discover", {"rid": list(rid)})
        self._after(self.latency.timeout(), lambda: self._end_discovery(rid))

    def _end_discovery(self, rid: RoundId) -> None:
        d = self.discovery
        if d is None or d.rid != rid or d.called is not None:
            return
        members = sorted(d.responders | {self.id})
        if len(members) == 1:
            self._failed(rid)
            return
        leader = members[0]
        if leader == self.id:
            self.discovery = None
            self._lead(rid, members)
        else:
            d.called = leader
            self.ctx.radio.send(leader, "call", {"rid": list(rid), "members": members})
            self._after(3 * self.latency.timeout(), lambda: self._call_expired(rid))

    def _call_expired(self, rid: RoundId) -> None:
        if self.discovery is not None and self.discovery.rid == rid:
            self._failed(rid)

    def _failed(self, rid: RoundId) -> None:
        """A round that never got going: back off and try again later."""
        if self.discovery is not None and self.discovery.rid == rid:
            self.discovery = None
        self._back_off()

    def _back_off(self) -> None:
        """Wait a randomised, doubling delay before starting another round."""
        self.failures += 1
        base = min(self.backoff_max_s, self.latency.timeout() * 2 ** min(self.failures, 12))
        self.next_try = self.ctx.clock.now + base * float(self.ctx.rng.uniform(0.5, 1.5))
        self._after(self.next_try - self.ctx.clock.now, lambda: None)  # wake up to retry

    # --- leading a round -------------------------------------------------------------------

    def _lead(self, rid: RoundId, members: list[int]) -> None:
        self.leading = Leading(rid, members, started=self.ctx.clock.now)
        self._take_lock(rid, self.id)
        for m in members:
            if m != self.id:
                self.ctx.radio.send(m, "lock", {"rid": list(rid), "members": members})
        t = self.latency.timeout()
        self._after(t, lambda: self._resend_locks(rid))
        self._after(2 * t, lambda: self._decide(rid))

    def _resend_locks(self, rid: RoundId) -> None:
        lead = self.leading
        if lead is None or lead.rid != rid:
            return
        for m in lead.members:
            if m != self.id and m not in lead.replies and m not in lead.refused:
                self.ctx.radio.send(m, "lock", {"rid": list(rid), "members": lead.members})

    def _decide(self, rid: RoundId) -> None:
        lead = self.leading
        if lead is None or lead.rid != rid:
            return
        self.leading = None
        assert self.lock is not None and self.lock.rid == rid
        mine = self.lock
        parts = {self.id: (mine.position, self.alpha, mine.swappable), **lead.replies}
        ids = sorted(parts)
        if len(ids) == 1:
            self._unlock(rid, "alone")
            if rid[0] == self.id:
                self._failed(rid)
            return
        pool = set().union(*(parts[i][2] for i in ids))
        keys = [parts[i][0] for i in ids]
        dealt = random_deal(pool, [parts[i][1] for i in ids], self.ctx.rng)
        result = swap_until_stable(self.grid, dealt, keys)
        shares = dict(zip(ids, result.parts, strict=True))
        self.decisions[rid] = Decision(shares, set(ids) - {self.id})
        self.ctx.telemetry.trace(
            "partition", rid=list(rid), leader=self.id, members=ids,
            positions={str(i): list(parts[i][0]) for i in ids},
            cells={str(i): wire(shares[i]) for i in ids})
        for i in ids:
            if i != self.id:
                self._send_assign(rid, i)
        self._apply_share(rid, shares[self.id])
        self._after(self.latency.timeout(), lambda: self._resend_assigns(rid))

    def _send_assign(self, rid: RoundId, member: int) -> None:
        shares = self.decisions[rid].shares
        self.ctx.radio.send(member, "assign", {"rid": list(rid), "cells": wire(shares[member])})

    def _resend_assigns(self, rid: RoundId) -> None:
        dec = self.decisions.get(rid)
        if dec is None or not dec.unacked:
            return
        dec.tries += 1
        for m in sorted(dec.unacked):
            self._send_assign(rid, m)
        delay = min(self.backoff_max_s, self.latency.timeout() * 2 ** min(dec.tries, 6))
        self._after(delay, lambda: self._resend_assigns(rid))

    # --- being a member --------------------------------------------------------------------

    def _take_lock(self, rid: RoundId, leader: int) -> None:
        reserved = set()
        if self.leg_cell is not None:
            reserved.add(self.leg_cell)
        reserved.update(self.plan[: self.reserve])
        reserved &= self.owned | {self.leg_cell}
        self.lock = Lock(rid, leader, frozenset(reserved), frozenset(self.owned - reserved),
                         self.ctx.body.position(), self.ctx.clock.now)
        self.ctx.telemetry.trace("lock", rid=list(rid), leader=leader)
        if leader != self.id:
            self._after(2 * self.latency.timeout(), lambda: self._lock_check(rid))

    def _lock_check(self, rid: RoundId) -> None:
        """Still locked with no word from the leader: ask it, less often each time."""
        lock = self.lock
        if lock is None or lock.rid != rid:
            return
        if self.ctx.clock.now - lock.since > self.give_up_s:
            self._unlock(rid, "gave_up")  # the leader is gone: keep what we had (see docs)
            return
        lock.queries += 1
        self.ctx.radio.send(lock.leader, "status", {"rid": list(rid)})
        delay = min(self.backoff_max_s, 2 * self.latency.timeout() * 2 ** min(lock.queries, 6))
        self._after(delay, lambda: self._lock_check(rid))

    def _apply_share(self, rid: RoundId, share: Iterable[Cell]) -> None:
        lock = self.lock
        assert lock is not None and lock.rid == rid
        kept = self.owned & lock.reserved
        self._unlock(rid, "assigned")
        self._set_owned(kept | set(share))
        if len(self.owned - {self.leg_cell}) >= self.n0:
            self.failures, self.next_try = 0, 0.0
        else:  # the neighbourhood has little left to share: do not ask again at once
            self._back_off()

    def _unlock(self, rid: RoundId, how: str) -> None:
        self.lock = None
        self.finished.add(rid)
        self.ctx.telemetry.trace("unlock", rid=list(rid), how=how)

    # --- messages --------------------------------------------------------------------------

    def _on_message(self, msg: Message) -> None:
        self.latency.observe(self.ctx.clock.now - msg.sent_at)
        body = msg.body if isinstance(msg.body, dict) else {}
        try:
            rid: RoundId = (int(body["rid"][0]), int(body["rid"][1]))
        except (KeyError, TypeError, ValueError, IndexError):
            return  # not a message of this protocol
        handler = getattr(self, f"_on_{msg.kind}", None)
        if handler is not None:
            handler(msg.src, rid, body)

    def _on_discover(self, src: int, rid: RoundId, body: dict) -> None:
        if self._free() and rid not in self.finished:
            self.ctx.radio.send(src, "here", {"rid": list(rid)})

    def _on_here(self, src: int, rid: RoundId, body: dict) -> None:
        if self.discovery is not None and self.discovery.rid == rid:
            self.discovery.responders.add(src)

    def _on_call(self, src: int, rid: RoundId, body: dict) -> None:
        if self._free() and rid not in self.finished:
            self._lead(rid, sorted(int(m) for m in body.get("members", [])))

    def _on_lock(self, src: int, rid: RoundId, body: dict) -> None:
        if rid in self.finished:
            return
        if self.lock is None and self.leading is None and (
            self.discovery is None or self.discovery.rid == rid
        ):
            self.discovery = None
            self._take_lock(rid, src)
        lock = self.lock
        if lock is not None and lock.rid == rid:
            self.ctx.radio.send(src, "locked", {
                "rid": list(rid), "position": list(lock.position), "alpha": self.alpha,
                "cells": wire(lock.swappable)})
        else:
            self.ctx.radio.send(src, "busy", {"rid": list(rid)})

    def _on_locked(self, src: int, rid: RoundId, body: dict) -> None:
        lead = self.leading
        if lead is not None and lead.rid == rid:
            pos = body["position"]
            lead.replies[src] = ((float(pos[0]), float(pos[1])), float(body["alpha"]),
                                 frozenset(cells_of(body["cells"])))
            if all(m in lead.replies or m in lead.refused for m in lead.members if m != self.id):
                self._decide(rid)
            return
        self._answer_late(src, rid)

    def _on_busy(self, src: int, rid: RoundId, body: dict) -> None:
        lead = self.leading
        if lead is not None and lead.rid == rid:
            lead.refused.add(src)
            if all(m in lead.replies or m in lead.refused for m in lead.members if m != self.id):
                self._decide(rid)

    def _on_status(self, src: int, rid: RoundId, body: dict) -> None:
        if self.leading is not None and self.leading.rid == rid:
            return  # still collecting: the answer comes with the decision
        self._answer_late(src, rid)

    def _answer_late(self, src: int, rid: RoundId) -> None:
        """A member asks about (or locked late for) a round this robot led and has decided."""
        dec = self.decisions.get(rid)
        if dec is not None and src in dec.shares:
            self._send_assign(rid, src)
        else:
            self.ctx.radio.send(src, "release", {"rid": list(rid)})

    def _on_assign(self, src: int, rid: RoundId, body: dict) -> None:
        lock = self.lock
        if lock is not None and lock.rid == rid:
            self._apply_share(rid, cells_of(body["cells"]))
        if rid in self.finished:
            self.ctx.radio.send(src, "ack", {"rid": list(rid)})

    def _on_ack(self, src: int, rid: RoundId, body: dict) -> None:
        dec = self.decisions.get(rid)
        if dec is not None:
            dec.unacked.discard(src)

    def _on_release(self, src: int, rid: RoundId, body: dict) -> None:
        if self.lock is not None and self.lock.rid == rid:
            self._unlock(rid, "released")
