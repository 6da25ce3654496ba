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
  capacity shares and runs the pairwise heap swaps to a fixpoint. Then a two-phase commit:
  ``prepare`` offers each member its share (``ready``), and once all are ready the leader
  ``commit``s (else ``abort``s), repeating the verdict until ``done``. A prepared member that
  hears nothing asks everyone in reach (``status``); anyone who knows answers (``outcome``).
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
from mdcpp_sim.api.grid import Cell, Point
from mdcpp_sim.api.robot import AgentProcess, Message, RobotContext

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


COMMIT, ABORT = "commit", "abort"


@dataclass
class Lock:
    """This robot's part in one round: what it froze, where it was, what it was offered."""

    rid: RoundId
    leader: int
    reserved: frozenset[Cell]
    swappable: frozenset[Cell]
    position: Point
    share: list[Cell] | None = None  # set once prepared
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


@dataclass
class Decision:
    """A round this robot leads, from the deal to the last member's ``done``."""

    shares: dict[int, list[Cell]]
    positions: dict[int, Point]
    verdict: str | None = None  # COMMIT or ABORT once concluded
    ready: set[int] = field(default_factory=set)
    done: set[int] = field(default_factory=set)
    tries: int = 0

    def members(self) -> list[int]:
        return sorted(self.shares)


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
        self.prepare_tries = int(p.get("prepare_tries", 6))
        self.patience = 8  # timeouts a locked member waits for its offer before it leaves
        self.backoff_max_s = float(p.get("backoff_max_s", 10.0))
        self.improve = p.get("tour", "nearest_neighbour") == "two_opt"
        self.seek = p.get("idle", "wait") == "seek"
        self.seek_hop = float(p.get("seek_hop_m", 20.0))
        self.waypoints: list[Point] = []  # seek: other robots' goals, nearest first
        self.in_reach = len(ctx.task.team)  # robots in this robot's last neighbourhood
        self.leg_kind = "cover"
        self.alpha = ctx.body.spec.alpha
        self.owned: set[Cell] = set()
        self.plan: list[Cell] = []
        self.leg_cell: Cell | None = None
        self.leg: Any = None
        self.lock: Lock | None = None
        self.discovery: Discovery | None = None
        self.leading: Leading | None = None
        self.decisions: dict[RoundId, Decision] = {}
        self.outcomes: dict[RoundId, str] = {}  # rounds whose verdict this robot knows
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
        mine = self.grid.centroid(self.goal)
        self.waypoints = sorted((self.grid.centroid(g) for r, g in goals.items() if r != self.id),
                                key=lambda q: (math.dist(q, mine), q))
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
                result = self.leg.value  # CoverResult, or the arrival time of a move
                self.leg = None
                if self.leg_kind == "move":
                    self.next_try = clock.now  # somewhere new: ask again at once
                else:
                    self._on_covered(result.cell)
            while recv.processed:
                self._on_message(recv.value)
                recv = radio.receive()
            if wake is not None and wake.processed:
                wake, wake_at = None, math.inf
            self._run_timers()

    # --- driving and planning --------------------------------------------------------------

    def _start_leg(self, cell: Cell) -> None:
        self.leg_cell, self.leg_kind = cell, "cover"
        self.leg = self.ctx.body.cover(cell)

    def _maybe_seek(self) -> None:
        """``idle: seek``: a robot with no cells, whose last neighbourhood was not the whole team,
        moves a hop towards the next other robot's goal instead of waiting where it is (with the
        whole team in reach there is nowhere better to be)."""
        if (not self.seek or self.owned or self.leg is not None or not self.waypoints
                or self.in_reach >= len(self.ctx.task.team)):
            return
        here = self.ctx.body.position()
        target = self.waypoints[0]
        d = math.dist(here, target)
        if d < 1.0:  # nobody here: on to the next goal
            self.waypoints.append(self.waypoints.pop(0))
            target = self.waypoints[0]
            d = math.dist(here, target)
        s = min(1.0, self.seek_hop / d) if d > 0 else 0.0
        point = (here[0] + s * (target[0] - here[0]), here[1] + s * (target[1] - here[1]))
        self.leg_cell, self.leg_kind = None, "move"
        self.leg = self.ctx.body.move_to(point)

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
        self._broadcast("discover", rid)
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
            self._send(leader, "call", rid, members=members)
            self._after(3 * self.latency.timeout(), lambda: self._call_expired(rid))

    def _call_expired(self, rid: RoundId) -> None:
        if self.discovery is not None and self.discovery.rid == rid:
            self._failed(rid)

    def _failed(self, rid: RoundId) -> None:
        """A round that never got going: back off and try again later."""
        if self.discovery is not None and self.discovery.rid == rid:
            self.in_reach = 1 + len(self.discovery.responders)
            self.discovery = None
        self._back_off()

    def _back_off(self) -> None:
        """Wait a randomised, doubling delay before starting another round."""
        self.failures += 1
        base = min(self.backoff_max_s, self.latency.timeout() * 2 ** min(self.failures, 12))
        self.next_try = self.ctx.clock.now + base * float(self.ctx.rng.uniform(0.5, 1.5))
        self._after(self.next_try - self.ctx.clock.now, lambda: None)  # wake up to retry
        self._maybe_seek()

    def _retry_delay(self) -> float:
        """How often a round's messages are repeated until answered: every timeout, without
        growing, so that a hand-over settles quickly even under heavy loss."""
        return min(self.backoff_max_s, self.latency.timeout())

    # --- leading a round: collect, prepare, commit or abort --------------------------------

    def _lead(self, rid: RoundId, members: list[int]) -> None:
        self.leading = Leading(rid, members)
        self.in_reach = len(members)
        self._take_lock(rid, self.id)
        for m in members:
            if m != self.id:
                self._send(m, "lock", rid, members=members)
        t = self.latency.timeout()
        self._after(t, lambda: self._resend_locks(rid))
        self._after(2 * t, lambda: self._decide(rid))

    def _resend_locks(self, rid: RoundId) -> None:
        lead = self.leading
        if lead is None or lead.rid != rid:
            return
        for m in lead.members:
            if m != self.id and m not in lead.replies and m not in lead.refused:
                self._send(m, "lock", rid, members=lead.members)

    def _collected(self, lead: Leading) -> bool:
        return all(m in lead.replies or m in lead.refused for m in lead.members if m != self.id)

    def _decide(self, rid: RoundId) -> None:
        """Pool the locked cells, deal and swap them, and offer each member its share."""
        lead = self.leading
        if lead is None or lead.rid != rid:
            return
        self.leading = None
        mine = self.lock
        assert mine is not None and mine.rid == rid
        parts = {self.id: (mine.position, self.alpha, mine.swappable), **lead.replies}
        ids = sorted(parts)
        if len(ids) == 1:
            self._finish(rid, "alone", None)
            return
        pool = set().union(*(parts[i][2] for i in ids))
        keys = [parts[i][0] for i in ids]
        dealt = random_deal(pool, [parts[i][1] for i in ids], self.ctx.rng)
        shares = dict(zip(ids, swap_until_stable(self.grid, dealt, keys).parts, strict=True))
        dec = Decision(shares, {i: parts[i][0] for i in ids})
        self.decisions[rid] = dec
        mine.share = shares[self.id]
        self._prepare(rid)

    def _prepare(self, rid: RoundId) -> None:
        dec = self.decisions[rid]
        if dec.verdict is not None:
            return
        if dec.tries > self.prepare_tries:
            self._conclude(rid, ABORT)
            return
        for m in dec.members():
            if m != self.id and m not in dec.ready:
                self._send(m, "prepare", rid, cells=wire(dec.shares[m]))
        dec.tries += 1
        self._after(self._retry_delay(), lambda: self._prepare(rid))

    def _conclude(self, rid: RoundId, verdict: str) -> None:
        """The round's outcome, final once taken: every member learns it, until it says done."""
        dec = self.decisions[rid]
        dec.verdict = verdict
        dec.tries = 0
        self.outcomes[rid] = verdict
        ids = dec.members()
        if verdict == COMMIT:
            self.ctx.telemetry.trace(
                "partition", rid=list(rid), leader=self.id, members=ids,
                positions={str(i): list(dec.positions[i]) for i in ids},
                cells={str(i): wire(dec.shares[i]) for i in ids})
        self._finish(rid, verdict, dec.shares[self.id] if verdict == COMMIT else None)
        self._announce(rid)

    def _announce(self, rid: RoundId) -> None:
        dec = self.decisions[rid]
        pending = [m for m in dec.members() if m != self.id and m not in dec.done]
        if not pending or dec.tries * self._retry_delay() > self.give_up_s:
            return  # members still unsure can ask anyone who knows (status/outcome)
        for m in pending:
            self._send(m, dec.verdict, rid)
        dec.tries += 1
        self._after(self._retry_delay(), lambda: self._announce(rid))

    # --- being in a round ------------------------------------------------------------------

    def _take_lock(self, rid: RoundId, leader: int) -> None:
        reserved = set()
        if self.leg_cell is not None:
            reserved.add(self.leg_cell)
        reserved.update(self.plan[: self.reserve])
        reserved &= self.owned | {self.leg_cell}
        self.lock = Lock(rid, leader, frozenset(reserved), frozenset(self.owned - reserved),
                         self.ctx.body.position())
        self.ctx.telemetry.trace("lock", rid=list(rid), leader=leader)
        if leader != self.id:
            self._after(self.patience * self.latency.timeout(), lambda: self._lock_expired(rid))

    def _lock_expired(self, rid: RoundId) -> None:
        """Locked but never offered a share: leave. Safe, since nothing was prepared; a late
        ``prepare`` is refused and the leader aborts."""
        lock = self.lock
        if lock is not None and lock.rid == rid and lock.share is None:
            self._finish(rid, "left", None)

    def _ask_outcome(self, rid: RoundId) -> None:
        """Prepared, and the outcome is late: ask everyone in reach (any member may know)."""
        lock = self.lock
        if lock is None or lock.rid != rid:
            return
        lock.queries += 1
        self._broadcast("status", rid)
        self._after(self._retry_delay(), lambda: self._ask_outcome(rid))

    def _finish(self, rid: RoundId, how: str, share: Iterable[Cell] | None) -> None:
        """Leave round ``rid``: with ``share``, the round's cells replace the frozen ones."""
        lock = self.lock
        assert lock is not None and lock.rid == rid
        self.lock = None
        self.finished.add(rid)
        self.ctx.telemetry.trace("unlock", rid=list(rid), how=how)
        if share is not None:
            self._set_owned((self.owned & lock.reserved) | set(share))
        if len(self.owned - {self.leg_cell}) >= self.n0:
            self.failures, self.next_try = 0, 0.0
        elif share is not None or rid[0] == self.id:
            self._back_off()  # the neighbourhood has little to share: do not ask again at once

    # --- messages --------------------------------------------------------------------------

    def _send(self, dst: int, kind: str, rid: RoundId, **body: Any) -> None:
        self.ctx.radio.send(dst, kind, {"rid": list(rid), **body})

    def _broadcast(self, kind: str, rid: RoundId) -> None:
        self.ctx.radio.broadcast(kind, {"rid": list(rid)})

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
            self._send(src, "here", rid)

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
            self.in_reach = len(body.get("members", ()))
            self._take_lock(rid, src)
        lock = self.lock
        if lock is not None and lock.rid == rid:
            self._send(src, "locked", rid, position=list(lock.position), alpha=self.alpha,
                       cells=wire(lock.swappable))
        else:
            self._send(src, "busy", rid)

    def _on_locked(self, src: int, rid: RoundId, body: dict) -> None:
        lead = self.leading
        if lead is not None and lead.rid == rid:
            pos = body["position"]
            lead.replies[src] = ((float(pos[0]), float(pos[1])), float(body["alpha"]),
                                 frozenset(cells_of(body["cells"])))
            if self._collected(lead):
                self._decide(rid)
        elif rid in self.decisions and src not in self.decisions[rid].shares:
            self._send(src, ABORT, rid)  # locked too late: not in this round

    def _on_busy(self, src: int, rid: RoundId, body: dict) -> None:
        lead = self.leading
        if lead is not None and lead.rid == rid:
            lead.refused.add(src)
            if self._collected(lead):
                self._decide(rid)

    def _on_prepare(self, src: int, rid: RoundId, body: dict) -> None:
        lock = self.lock
        if lock is not None and lock.rid == rid:
            if lock.share is None:
                lock.share = cells_of(body["cells"])
                self._after(2 * self._retry_delay(), lambda: self._ask_outcome(rid))
            self._send(src, "ready", rid)
        elif rid in self.outcomes:
            self._send(src, "done", rid)
        else:
            self._send(src, "refuse", rid)  # left, or never locked: the round must abort

    def _on_ready(self, src: int, rid: RoundId, body: dict) -> None:
        dec = self.decisions.get(rid)
        if dec is None or dec.verdict is not None:
            return
        dec.ready.add(src)
        if all(m in dec.ready for m in dec.members() if m != self.id):
            self._conclude(rid, COMMIT)

    def _on_refuse(self, src: int, rid: RoundId, body: dict) -> None:
        dec = self.decisions.get(rid)
        if dec is not None and dec.verdict is None:
            self._conclude(rid, ABORT)

    def _on_commit(self, src: int, rid: RoundId, body: dict) -> None:
        self._learn(rid, COMMIT)
        if rid in self.outcomes:
            self._send(src, "done", rid)

    def _on_abort(self, src: int, rid: RoundId, body: dict) -> None:
        self._learn(rid, ABORT)
        if rid in self.outcomes or rid in self.finished:
            self._send(src, "done", rid)

    def _on_outcome(self, src: int, rid: RoundId, body: dict) -> None:
        verdict = body.get("verdict")
        if verdict in (COMMIT, ABORT):
            lock = self.lock
            self._learn(rid, verdict)
            if lock is not None and lock.rid == rid and self.lock is None:
                self._send(lock.leader, "done", rid)

    def _learn(self, rid: RoundId, verdict: str) -> None:
        """Apply a round's outcome if this robot is in that round."""
        lock = self.lock
        if lock is None or lock.rid != rid:
            return
        if verdict == COMMIT and lock.share is None:
            return  # cannot happen: the leader commits only when every member is prepared
        self.outcomes[rid] = verdict
        self._finish(rid, verdict, lock.share if verdict == COMMIT else None)

    def _on_status(self, src: int, rid: RoundId, body: dict) -> None:
        if rid in self.outcomes:
            self._send(src, "outcome", rid, verdict=self.outcomes[rid])

    def _on_done(self, src: int, rid: RoundId, body: dict) -> None:
        dec = self.decisions.get(rid)
        if dec is not None:
            dec.done.add(src)
