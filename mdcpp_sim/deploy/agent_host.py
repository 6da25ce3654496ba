"""The agent host: one robot's logic in a SimPy world of its own, stepped by the kernel.

Every agent runs in an :class:`AgentHost`, whether in the kernel's process or in a process of its
own (``mdcpp agent``): that is what makes a separate-process run give the same ``result.json``
as an in-process one. The host owns a local ``simpy.Environment`` and the proxies the agent sees
(:mod:`mdcpp_sim.api.robot`):

- :class:`HostClock`: the local clock;
- :class:`HostBody`: the robot's position, interpolated from the leg parts the kernel reports,
  and ``cover(cell)``, a command whose event fires when the kernel reports the cell covered;
- :class:`HostRadio`: real zenoh publications on the robot's radio key, and the copies the router
  published on its inbox, handed over when the kernel says they are due;
- :class:`HostTelemetry`: ownership claims and trace events, sent to the kernel as commands.

The kernel drives the host with :meth:`AgentHost.step`: "it is time T; here is what happened to
your body and how many messages are due". The host runs every local event at T and answers
with a :class:`Report`: its commands, how many envelopes it has published, and the time of its
next local event (so an idle agent costs nothing until then). ``docs/agents.md`` has the wire
format and the argument for determinism.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections import deque
from collections.abc import Generator, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import simpy
import zenoh
from simpy.events import PENDING

from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.motion import LegPart
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import (
    CoverResult,
    Message,
    RobotContext,
    RobotSpec,
    check_cover,
    check_move_to,
)
from mdcpp_sim.comm.envelope import EnvelopeError, decode, pack
from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.zenoh_session import BLOCK
from mdcpp_sim.deploy.records import (
    Command,
    Cover,
    Covered,
    Deliver,
    Input,
    Move,
    Moved,
    Owned,
    PartStarted,
    Trace,
)
from mdcpp_sim.deploy.stepping import AGENT_REJECT_REASONS, Report, advance, task_info
from mdcpp_sim.errors import HostError
from mdcpp_sim.scenario import Scenario, algorithm_spec

# How long (wall-clock seconds) a host waits for an inbox copy the kernel says is due: the router
# publishes every copy before the kernel steps its receiver, so this only turns a lost copy into
# a clear error (a HostError, the agent's run fails); it never affects results.
WAIT_TIMEOUT_S = 10.0


# Inbox copies a host's channel holds before zenoh waits for the host to take some: more than
# any step has in flight (what arrives is taken at every step that has a copy due).
INBOX_CAPACITY = 1 << 20

# How many of the copies it handed over a host remembers, to refuse a step that names one
# again at once (a replayed step) instead of waiting WAIT_TIMEOUT_S for it.
RECENT = 4096


class StepRefused(HostError):
    """A step the kernel could not have sent to this host in its state (it is before the
    host's clock, beyond its next local event, or its inputs do not fit the body's pending leg,
    or its inbox copies never arrived): nothing of it was applied. ``reason`` is one of
    :data:`~mdcpp_sim.deploy.stepping.AGENT_REJECT_REASONS`. An ``mdcpp agent`` ignores and
    counts such a step (it came from the network); in the kernel's process it is a bug, and
    fails the run like any :class:`HostError`."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class Ignored:
    """What a robot's agent ignored, counted by reason (:data:`AGENT_REJECT_REASONS`); the
    first of each reason is one line on stderr, so a log shows that something is wrong without
    being flooded by it."""

    def __init__(self, robot_id: int) -> None:
        self.robot_id = robot_id
        self.counts = dict.fromkeys(AGENT_REJECT_REASONS, 0)

    def count(self, reason: str, what: str) -> None:
        """One more message ignored for ``reason``; ``what`` says what it was."""
        self.counts[reason] += 1
        if self.counts[reason] == 1:
            print(f"mdcpp: robot {self.robot_id} ignored a message ({reason}): {what}; "
                  f"further ones are only counted", file=sys.stderr, flush=True)

    def summary(self) -> str:
        """``robot K ignored N messages: reason n, ...``, or "" if it ignored none."""
        some = {r: n for r, n in self.counts.items() if n}
        if not some:
            return ""
        return (f"robot {self.robot_id} ignored {sum(some.values())} messages: "
                + ", ".join(f"{r} {n}" for r, n in some.items()))


# --- the proxies -----------------------------------------------------------------------------


class HostClock:
    """The agent's clock: the host's local SimPy clock, which the kernel keeps in step."""

    def __init__(self, env: simpy.Environment) -> None:
        self._env = env

    @property
    def now(self) -> float:
        return self._env._now  # what env.now returns, one property call less (stepping.advance)

    def timeout(self, delay: float) -> simpy.Event:
        return self._env.timeout(delay)

    def event(self) -> simpy.Event:
        return self._env.event()

    def any_of(self, events: Iterable[simpy.Event]) -> simpy.Event:
        return FirstOf(self._env, events)


class FirstOf(simpy.Event):
    """What ``simpy.AnyOf`` is for events that are not conditions themselves (an agent's leg,
    receive and timer events), at about half its cost: an agent waits on one at nearly every
    iteration of its loop.

    It triggers (succeeds, or fails as the first event that fails) in the same step of the
    environment as ``AnyOf`` would: at once if an event has been processed already, else from
    the first one's callback; when it is processed, its callbacks leave the other events and
    its value is a ``simpy.ConditionValue`` of the events processed by then, as ``AnyOf``'s is.
    """

    def __init__(self, env: simpy.Environment, events: Iterable[simpy.Event]) -> None:
        self.env = env
        self.callbacks = [self._build_value]
        self._value = PENDING
        self._events = tuple(events)
        self._check_cb = check = self._check
        for event in self._events:
            if event.env is not env:
                raise ValueError("It is not allowed to mix events from different environments")
            if event.callbacks is None:
                check(event)
            else:
                event.callbacks.append(check)
        if not self._events:
            self.succeed(simpy.events.ConditionValue())

    def _check(self, event: simpy.Event) -> None:
        if self._value is not PENDING:
            return
        if not event._ok:
            event._defused = True
            self.fail(event._value)
        else:
            self.succeed()

    def _build_value(self, _: simpy.Event) -> None:
        check = self._check_cb
        processed = []
        for event in self._events:
            callbacks = event.callbacks
            if callbacks is None:
                processed.append(event)
            elif check in callbacks:  # the same object: found by identity
                callbacks.remove(check)
        if self._ok:
            value = self._value = simpy.events.ConditionValue()
            value.events = processed


class HostBody:
    """The agent's view of its body: the kernel moves it; the host mirrors where it is."""

    def __init__(self, host: AgentHost, spec: RobotSpec, grid: Grid, start: Point) -> None:
        self._host, self._grid = host, grid
        self.id, self.spec = spec.id, spec
        self._pos: Point = start
        self._part: LegPart | None = None
        self._t0 = 0.0
        self._pending: tuple[Any, simpy.Event] | None = None  # (cell or "move", its event)
        self._target: Point | None = None  # where the pending move goes
        self._parts = 0  # leg parts the kernel reported since the pending command

    def position(self) -> Point:
        if self._part is None:
            return self._pos
        return self._part.position(self._host.env.now - self._t0)

    def cover(self, cell: Cell) -> simpy.Event:
        check_cover(self._grid, self.id, cell, self._pending is not None)
        ev = self._host.env.event()
        self._pending, self._parts = (cell, ev), 0
        self._host.commands.append(Cover((int(cell[0]), int(cell[1]))))
        return ev

    def move_to(self, point: Point) -> simpy.Event:
        check_move_to(self._grid, self.id, point, self._pending is not None)
        ev = self._host.env.event()
        self._pending, self._parts = ("move", ev), 0
        self._target = (float(point[0]), float(point[1]))
        self._host.commands.append(Move(self._target))
        return ev

    def apply_part(self, started: PartStarted) -> None:
        """The kernel started a leg part: mirror it to interpolate the position."""
        self._part, self._t0 = started.part, started.t0
        self._parts += 1

    def expects(self, item: Covered | Moved, t: float, inputs: list[Input]) -> bool:
        """Whether ``item``, a ``covered`` or ``moved`` input among ``inputs`` of a step at
        ``t``, ends the leg the body waits for: a leg of that cell (or a move) is pending, the
        input's time is ``t``, and a leg part started since the command (this step's, or
        the one the body mirrors) ended by ``t`` (the kernel ends a leg when its last part's
        timeout fires, at exactly ``t0 + duration``); only a move of length 0 has no part."""
        part, parts = self._part, self._parts
        end = None if part is None else self._t0 + part.duration
        for other in inputs:
            if other is item:
                break
            if isinstance(other, PartStarted):
                end, parts = other.ends_at, parts + 1
        ended = parts > 0 and end is not None and end <= t
        if isinstance(item, Covered):
            return (self._pending is not None and self._pending[0] == item.cell
                    and item.t == t and ended)
        return (self._pending is not None and self._pending[0] == "move" and item.t == t
                and (ended or (parts == 0 and self._pos == self._target)))

    def apply_covered(self, covered: Covered) -> None:
        """The kernel covered the pending leg's cell: fire the agent's event."""
        assert self._pending is not None and self._pending[0] == covered.cell
        self._arrive().succeed(CoverResult(cell=covered.cell, targets=covered.targets,
                                           t=covered.t))

    def apply_moved(self, moved: Moved) -> None:
        """The kernel finished the pending move: fire the agent's event."""
        assert self._pending is not None and self._pending[0] == "move"
        self._arrive().succeed(moved.t)

    def _arrive(self) -> simpy.Event:
        """The leg or move ended: the body stands at its end; returns the agent's event."""
        assert self._pending is not None
        if self._part is not None:
            self._pos = self._part.end
        self._part = None
        ev = self._pending[1]
        self._pending = None
        return ev


class HostTelemetry:
    """Claims and trace events, sent to the kernel with the step's report.

    An ``owned`` report goes to the kernel as what changed (:class:`Owned`: added, released)
    since the last report, so a report costs the cells that changed (the kernel's ledger keeps
    the rest; ``docs/agents.md``, "The wire"). The host keeps the set it last reported, less
    the cells its body has covered since (a covered cell leaves the claim by itself, in the
    kernel as here), and checks the cells added, as the kernel does again."""

    def __init__(self, host: AgentHost, grid: Grid) -> None:
        self._host, self._grid = host, grid
        self._claimed: set[Cell] = set()  # as last reported, less the cells covered since

    def owned(self, cells: Iterable[Cell]) -> None:
        new = set(cells) if isinstance(cells, (set, frozenset)) else {(i, j) for i, j in cells}
        old = self._claimed
        added, released = _plain_cells(new - old), _plain_cells(old - new)
        for c in added:
            if not self._grid.contains(c):
                raise ValueError(f"robot {self._host.robot_id}: owned cell {c} is "
                                 f"outside the grid")
        self._claimed = new
        if added or released:
            self._host.commands.append(Owned(added, released))

    def covered(self, cell: Cell) -> None:
        """The body covered ``cell``: it is no longer part of any claim."""
        self._claimed.discard(cell)

    def trace(self, type: str, **fields: Any) -> None:
        self._host.commands.append(Trace(type, fields))


def _plain_cells(cells: Iterable[Cell]) -> tuple[Cell, ...]:
    """Cells of plain ints, in (i, j) order (so a report does not depend on a set's iteration
    order)."""
    return tuple(sorted((int(i), int(j)) for i, j in cells))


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

    def receive(self) -> simpy.Event:
        """The pending receive event, or a new one (already fired if a message is waiting)."""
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
        """A message is delivered: it fires the pending receive event, or waits its turn."""
        getter = self._getter
        if getter is not None and not getter.triggered:
            self._getter = None
            getter.succeed(msg)
        else:
            self._items.append(msg)


class HostRadio:
    """The robot's radio: zenoh puts on its radio keys; router copies from its inbox key.

    ``env`` is the host's clock (the ``sent_at`` of what it sends, the events it receives on);
    ``team`` the ids a unicast may go to (the robot's own excepted).
    """

    def __init__(self, env: simpy.Environment, session: zenoh.Session, keys: KeySpace,
                 robot_id: int, team: Iterable[int], ignored: Ignored | None = None,
                 decoded: dict[bytes, Message] | None = None) -> None:
        self._env = env
        # envelopes the kernel's bus in this process has decoded already, by their bytes, for
        # this robot alone (Bus.hand_over): a copy found there is not decoded again
        self._decoded = decoded if decoded is not None else {}
        self._ignored = ignored if ignored is not None else Ignored(robot_id)
        self.id = robot_id
        self._team = frozenset(team)
        self._session, self._keys = session, keys
        self._seq = 0
        # broadcasts through one declared publisher; unicasts through session.put on the
        # destination's key: a declared publisher per destination costs every robot one per
        # teammate, and zenoh declares each in time growing with those already declared (at
        # 256 robots, 65,000 publishers took minutes to declare and a minute to undeclare)
        self._broadcaster = session.declare_publisher(keys.radio(robot_id, None),
                                                      congestion_control=BLOCK)
        self._unicast_keys: dict[int, str] = {}
        self._mailbox = Mailbox(env)
        self._copies: dict[tuple[int, int], Message] = {}  # arrived, not due yet: by (src, seq)
        self._delivered: set[tuple[int, int]] = set()  # the last RECENT copies handed over
        self._delivered_order: deque[tuple[int, int]] = deque()
        # A FIFO channel, drained by the host's own thread when a step needs a copy: no Python
        # callback thread per robot (a callback costs a thread hand-off and the GIL per copy,
        # about 0.1 ms; a session's own puts reach the channel at once).
        self._subscriber = session.declare_subscriber(
            keys.inbox(robot_id), zenoh.handlers.FifoChannel(INBOX_CAPACITY))

    @property
    def sent(self) -> int:
        return self._seq

    def send(self, dst: int, kind: str, body: Any) -> None:
        if dst == self.id or dst not in self._team:
            raise ValueError(f"robot {self.id} cannot send to {dst!r}: not another robot")
        self._publish(dst, kind, body)

    def broadcast(self, kind: str, body: Any) -> None:
        self._publish(None, kind, body)

    def receive(self) -> simpy.Event:
        return self._mailbox.receive()

    def _publish(self, dst: int | None, kind: str, body: Any) -> None:
        payload = pack(self.id, dst, self._seq, self._env.now, kind, body)
        self._seq += 1
        if dst is None:
            self._broadcaster.put(payload)
            return
        key = self._unicast_keys.get(dst)
        if key is None:
            key = self._unicast_keys[dst] = self._keys.radio(self.id, dst)
        self._session.put(key, payload, congestion_control=BLOCK)

    def gather(self, due: Sequence[tuple[int, int]], t: float) -> None:
        """Wait until the copies due at ``t`` (``(src, seq)`` pairs) have arrived; raises
        :class:`StepRefused` if one does not within :data:`WAIT_TIMEOUT_S`. What arrives that
        is not an envelope from a teammate to this robot is ignored and counted (``inbox``)."""
        copies = self._copies
        deadline: float | None = None
        sleep = 0.0
        for src, seq in due:
            if (src, seq) in self._delivered:
                raise StepRefused("inconsistent", f"robot {self.id}: inbox copy (src, seq) "
                                  f"{(src, seq)} is due again at t={t}")
            while (src, seq) not in copies:
                payload = self._next_arrived()
                if payload is None:  # not here yet (from another process): poll, at most 2 ms
                    now = time.monotonic()
                    deadline = now + WAIT_TIMEOUT_S if deadline is None else deadline
                    if now >= deadline:
                        raise StepRefused("undeliverable", f"robot {self.id}: inbox copy "
                                          f"(src, seq) {(src, seq)} due at t={t} never arrived")
                    sleep = min(max(sleep * 2, 5e-5), 2e-3, deadline - now)
                    time.sleep(sleep)
                    continue
                msg = self._decoded.pop(payload, None)
                if msg is None:
                    try:
                        msg = decode(payload)
                    except EnvelopeError as e:
                        self._ignored.count("inbox", f"not an envelope ({e})")
                        continue
                if msg.src == self.id or msg.src not in self._team or \
                        msg.dst not in (None, self.id):
                    self._ignored.count("inbox", f"an envelope from {msg.src} to {msg.dst}")
                    continue
                copies.setdefault((msg.src, msg.seq), msg)  # a repeat never replaces the first

    def _next_arrived(self) -> bytes | None:
        """The next copy in the inbox channel, in arrival order, or None if there is none yet."""
        sample = self._subscriber.try_recv()
        return None if sample is None else sample.payload.to_bytes()

    def deliver_due(self, due: Sequence[tuple[int, int]]) -> None:
        """Hand over the copies due now, given as ``(src, seq)`` in the router's order (waiting
        for them as :meth:`gather` does, if they have not been gathered)."""
        self.gather(due, self._env.now)
        delivered, order = self._delivered, self._delivered_order
        for src, seq in due:
            self._mailbox.put(self._copies.pop((src, seq)))
            delivered.add((src, seq))
            order.append((src, seq))
            if len(order) > RECENT:
                delivered.discard(order.popleft())

    def close(self) -> None:
        self._subscriber.undeclare()
        self._broadcaster.undeclare()


# --- the host --------------------------------------------------------------------------------


@dataclass
class AgentHost:
    """One robot's agent in its own local SimPy world."""

    scenario: Scenario
    robot_id: int
    session: zenoh.Session
    run_id: str
    ignored: Ignored | None = None  # what the host ignored (its inbox); a fresh count if None
    decoded: dict[bytes, Message] | None = None  # see HostRadio: a kernel bus in this process
    env: simpy.Environment = field(init=False)
    commands: list[Command] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        task = task_info(self.scenario)
        self.env = simpy.Environment()
        if self.ignored is None:
            self.ignored = Ignored(self.robot_id)
        spec = task.spec(self.robot_id)
        self.body = HostBody(self, spec, task.grid, spec.start)
        self.radio = HostRadio(self.env, self.session, KeySpace(self.run_id), self.robot_id,
                               [s.id for s in task.team], self.ignored, self.decoded)
        self.telemetry = HostTelemetry(self, task.grid)
        ctx = RobotContext(
            task=task, body=self.body, clock=HostClock(self.env), radio=self.radio,
            telemetry=self.telemetry,
            rng=RandomStreams(self.scenario.seed).get(f"agent/{self.robot_id}"),
        )
        self.agent = algorithm_spec(task.algorithm).agent_class()(ctx)
        self.process = self.env.process(self._run(spec.joins_at))
        self.error: str | None = None
        self.next: float = self.env.peek()  # the next local event, as last reported

    def _run(self, joins_at: float) -> Generator[simpy.Event, Any, Any]:
        """The agent's process; a robot that joins later starts at its join time."""
        if joins_at > 0:
            yield self.env.timeout(joins_at)
        return (yield from self.agent.run())

    def step(self, t: float, inputs: Iterable[Input]) -> Report:
        """Bring the local clock to ``t``, take the inputs, run every local event at ``t``.

        A step that does not fit the host's state raises :class:`StepRefused` before anything
        of it is applied (see :meth:`_check`)."""
        inputs = list(inputs)
        self._check(t, inputs)
        env = self.env
        if t > env.now:
            advance(env, t)  # nothing is scheduled before t: the kernel steps at every event
        self.commands = []
        for item in inputs:
            match item:
                case PartStarted():
                    self.body.apply_part(item)
                case Covered():
                    self.telemetry.covered(item.cell)
                    self.body.apply_covered(item)
                case Moved():
                    self.body.apply_moved(item)
                case Deliver():
                    self.radio.deliver_due(item.copies)
        if self.error is None:
            try:
                while env.peek() <= t:
                    env.step()
            except Exception as e:  # a bug in robot logic: the kernel fails the run
                self.error = (f"robot {self.robot_id}'s agent crashed: {type(e).__name__}: {e}"
                              f"\n{traceback.format_exc()}")
        self.next = math.inf if self.error else env.peek()
        return Report(self.commands, self.radio.sent, self.next, self.error)

    def _check(self, t: float, inputs: list[Input]) -> None:
        """Raise :class:`StepRefused` unless the kernel could have sent this step now.

        The kernel steps a host at the earliest time anything happens (``Simulation._step``):
        never before the host's clock, never beyond the next local event the host reported,
        and before that event only for an input that makes the host due (a ``covered``, a
        ``moved`` or a ``deliver``); a ``covered`` or ``moved`` ends the leg the body is
        waiting for, at most one per step; the copies a ``deliver`` names have been published
        on the inbox before the step. An undisturbed run meets every one of these."""
        me = f"robot {self.robot_id}"
        if t < self.env.now:
            raise StepRefused("stale", f"{me}: a step at t={t} before the host's clock "
                                       f"t={self.env.now}")
        if t > self.next:
            raise StepRefused("inconsistent", f"{me}: a step at t={t} beyond the next "
                                              f"local event at t={self.next}")
        ends: list[Covered | Moved] = []
        delivers: list[Deliver] = []
        for item in inputs:
            if isinstance(item, Deliver):
                delivers.append(item)
            elif isinstance(item, (Covered, Moved)):
                ends.append(item)
        if t < self.next and not ends and not delivers:
            raise StepRefused("inconsistent", f"{me}: a step at t={t} with nothing due "
                                              f"before the next local event at t={self.next}")
        if len(ends) > 1 or (ends and not self.body.expects(ends[0], t, inputs)):
            raise StepRefused("inconsistent", f"{me}: a step at t={t} whose "
                                              f"{ends[-1].KIND} the body does not wait "
                                              f"for")
        for item in delivers:
            self.radio.gather(item.copies, t)

    def close(self) -> None:
        self.radio.close()
