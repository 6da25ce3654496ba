"""An MDCPP robot's states in the re-partitioning protocol, and its one transition table.

A robot is in exactly one :class:`State` at a time, read off what it knows of rounds
(:func:`state_of`). Everything that can happen to it, a message of each kind
(:data:`agents.mdcpp.protocol.messages.KINDS`), one of its round timers, or one of its own
decisions, is an *event*; :data:`TABLE` says, for each state and event, which handler acts and
which states the robot may be in afterwards. The robot dispatches every event through it
(:class:`Machine`) and checks the state it ends in: the table is the one source of the
handlers' dispatch. A leader's duty to deliver a verdict it owes (a round it led whose members
did not all confirm it) is not a state: it goes with the robot whatever state it is in.

``docs/protocol.md`` ("States of one robot") draws the table; ``python -m
agents.mdcpp.protocol.states`` prints the drawing and the table as the docs hold them (a test
keeps them equal).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from agents.mdcpp.protocol.messages import (
    ABORT,
    ALIVE,
    BUSY,
    CALL,
    COMMIT,
    DISCOVER,
    DONE,
    ETA,
    HERE,
    KINDS,
    LOCK,
    LOCKED,
    OUTCOME,
    PING,
    PREPARE,
    READY,
    REFUSE,
    STATUS,
)
from agents.mdcpp.protocol.rounds import Rounds


class State(Enum):
    """Where a robot is in the protocol (``docs/protocol.md``, "States of one robot")."""

    __hash__ = object.__hash__  # members are singletons: hash by identity, in C (every event)

    FREE = "free"  # in no round: answers discover, may take a lock or a call
    DISCOVERING = "discovering"  # a trigger waiting for here
    CALLING = "calling"  # a trigger that handed its round to the smallest id, waiting for its lock
    LEADING = "leading"  # a leader collecting its members' locked (locked itself)
    LOCKED = "locked"  # a member frozen for a round, not offered a share yet
    PREPARED = "prepared"  # holding its share until the verdict (a member, or the leader)
    SEARCHING = "searching"  # a prepared member whose outcome is late, moving to find it


def state_of(rounds: Rounds) -> State:
    """The state a robot with this round state is in."""
    if rounds.leading is not None:
        return State.LEADING
    lock = rounds.lock
    if lock is not None:
        if lock.share is None:
            return State.LOCKED
        return State.SEARCHING if lock.searching else State.PREPARED
    d = rounds.discovery
    if d is not None:
        return State.DISCOVERING if d.called is None else State.CALLING
    return State.FREE


# --- the events besides messages --------------------------------------------------------------

DISCOVERY_ENDS = "discovery ends"  # the trigger's discovery window closes
CALL_EXPIRES = "call expires"  # the called leader never locked the trigger
LOCKS_RESENT = "locks resent"  # the leader repeats lock to members that did not answer
COLLECT_ENDS = "collect ends"  # the leader stops waiting for locked and deals
LOCK_EXPIRES = "lock expires"  # a locked member was never offered a share
PREPARE_AGAIN = "prepare again"  # the leader repeats prepare (or, out of tries, aborts)
VERDICT_AGAIN = "verdict again"  # the leader repeats its verdict to those not done
ASK_AGAIN = "ask again"  # a prepared member asks for the late outcome again (status)
TIMERS = (DISCOVERY_ENDS, CALL_EXPIRES, LOCKS_RESENT, COLLECT_ENDS, LOCK_EXPIRES,
          PREPARE_AGAIN, VERDICT_AGAIN, ASK_AGAIN)
"""A round's timers, each an event when it falls due."""

WANTS_ROUND = "wants a round"  # short of cells (or a gap, or presumptions), past its back-off
OUTCOME_LATE = "outcome late"  # prepared, nothing to cover, give_up_s after its offer
DECISIONS = (WANTS_ROUND, OUTCOME_LATE)
"""The robot's own decisions, at every turn of its loop."""

EVENTS = (*KINDS, *TIMERS, *DECISIONS)
"""Every event, in the table's order."""

IGNORE = "ignore"
"""The action of an event that changes nothing in that state."""

F, D, C, L, K, P, S = (State.FREE, State.DISCOVERING, State.CALLING, State.LEADING,
                       State.LOCKED, State.PREPARED, State.SEARCHING)


@dataclass(frozen=True)
class Transition:
    """In any of ``states`` (None: any state without a transition of its own for ``event``),
    ``event`` runs ``action`` (``side.method`` of the robot, or :data:`IGNORE`), after which
    the robot is where it was or in one of ``moves``."""

    states: tuple[State, ...] | None
    event: str
    action: str
    moves: frozenset[State] = frozenset()
    why: str = ""

    def allowed(self, before: State) -> frozenset[State]:
        """The states the robot may be in afterwards, having been in ``before``."""
        return self.moves | {before}


def _row(states: State | tuple[State, ...] | None, event: str, action: str,
         moves: tuple[State, ...] = (), why: str = "") -> Transition:
    if isinstance(states, State):
        states = (states,)
    return Transition(states, event, action, frozenset(moves), why)


def sources(t: Transition) -> tuple[State, ...]:
    """The states in which ``t`` is the transition of its event."""
    if t.states is not None:
        return t.states
    own = {s for u in TABLE if u.event == t.event and u.states for s in u.states}
    return tuple(s for s in State if s not in own)


_MEMBER = (K, P, S)

TABLE: tuple[Transition, ...] = (
    # messages
    _row(F, DISCOVER, "trigger.on_discover", why="answer here"),
    _row(None, DISCOVER, IGNORE, why="not free"),
    _row((D, C), HERE, "trigger.on_here", why="a responder"),
    _row(None, HERE, IGNORE),
    _row(F, CALL, "trigger.on_call", (L,), "lead the round"),
    _row(None, CALL, IGNORE, why="not free"),
    _row((F, D, C), LOCK, "member.on_lock", (K,), "lock (a trigger: for its own round, "
         "else busy)"),
    _row(None, LOCK, "member.on_lock", why="locked again, or busy"),
    _row(L, LOCKED, "leader.on_locked", (P,), "all collected: deal"),
    _row(None, LOCKED, "leader.on_locked", why="too late: abort it"),
    _row(L, BUSY, "leader.on_busy", (P, F), "all collected: deal, or alone"),
    _row(None, BUSY, IGNORE),
    _row(K, PREPARE, "member.on_prepare", (P,), "hold the share: ready"),
    _row(None, PREPARE, "member.on_prepare", why="ready again, or done, or refuse"),
    _row(P, READY, "leader.on_ready", (F,), "all ready: commit"),
    _row(None, READY, "leader.on_ready"),
    _row(P, REFUSE, "leader.on_refuse", (F,), "abort"),
    _row(None, REFUSE, "leader.on_refuse"),
    _row((P, S), COMMIT, "member.on_commit", (F,), "take the share"),
    _row(None, COMMIT, "member.on_commit", why="done, if it knows"),
    _row(_MEMBER, ABORT, "member.on_abort", (F,), "keep its cells"),
    _row(None, ABORT, "member.on_abort", why="done, if it knows"),
    _row(None, DONE, "leader.on_done", why="stop repeating the verdict to it"),
    _row(None, STATUS, "member.on_status", why="tell the outcome, or pass it on"),
    _row(_MEMBER, OUTCOME, "member.on_outcome", (F,), "apply the outcome"),
    _row(None, OUTCOME, "member.on_outcome"),
    _row(None, ALIVE, "agent.on_alive", why="a teammate's beacon"),
    _row(None, PING, "agent.on_ping", why="answer a teammate's ping"),
    _row(None, ETA, "trigger_policy.on_eta", why="a neighbour's predicted finish"),
    # timers
    _row(D, DISCOVERY_ENDS, "trigger.end_discovery", (C, L, F),
         "listen on, call the smallest id, lead, or back off"),
    _row(None, DISCOVERY_ENDS, IGNORE),
    _row(C, CALL_EXPIRES, "trigger.call_expired", (F,), "back off"),
    _row(None, CALL_EXPIRES, IGNORE),
    _row(L, LOCKS_RESENT, "leader.resend_locks"),
    _row(None, LOCKS_RESENT, IGNORE),
    _row(L, COLLECT_ENDS, "leader.decide", (P, F), "deal, or alone"),
    _row(None, COLLECT_ENDS, IGNORE),
    _row(K, LOCK_EXPIRES, "member.lock_expired", (F,), "never offered a share: leave"),
    _row(None, LOCK_EXPIRES, IGNORE),
    _row(P, PREPARE_AGAIN, "leader.prepare", (F,), "out of tries: abort"),
    _row(None, PREPARE_AGAIN, "leader.prepare"),
    _row(None, VERDICT_AGAIN, "leader.announce", why="until done, or owed"),
    _row(None, ASK_AGAIN, "member.ask_outcome", why="status"),
    # its own decisions
    _row(F, WANTS_ROUND, "trigger.maybe_start", (D,), "discover"),
    _row(None, WANTS_ROUND, "trigger.maybe_start", why="in a round already: none"),
    _row(P, OUTCOME_LATE, "member.maybe_search", (S,), "search"),
    _row(S, OUTCOME_LATE, "member.maybe_search", why="the next hop"),
    _row(None, OUTCOME_LATE, IGNORE),
)
"""(states, event) -> action and the states it may lead to: the protocol of one robot."""


class ProtocolError(AssertionError):
    """An event left the robot in a state its transition table does not allow (a bug)."""


class Machine:
    """Dispatches a robot's events through :data:`TABLE` to its sides' handlers, and checks
    the state each leaves it in. ``sides`` maps the name before the dot of an action
    (``trigger``, ``leader``, ``member``, ``agent``, ``trigger_policy``) to its object."""

    def __init__(self, rounds: Rounds, sides: dict[str, object]) -> None:
        self.rounds = rounds
        # (state, event) -> its transition, its handler (None: ignore), the states allowed after
        self._rows: dict[tuple[State, str],
                         tuple[Transition, Callable | None, frozenset[State]]] = {}
        for t in TABLE:
            fn = None
            if t.action != IGNORE:
                side, _, method = t.action.partition(".")
                fn = getattr(sides[side], method)
            for state in sources(t):
                self._rows[(state, t.event)] = (t, fn, t.allowed(state))

    def row(self, state: State, event: str) -> tuple[Transition, Callable | None]:
        """The transition of ``event`` in ``state``, and its handler (None: ignored)."""
        found = self._rows.get((state, event))
        if found is None:
            raise ProtocolError(f"no transition for {event!r} in state {state.value}")
        return found[0], found[1]

    def handle(self, event: str, *args: object) -> None:
        """``event`` happened (a message, a timer with its round id, a decision): run its
        action in the robot's state and check the state after it."""
        before = state_of(self.rounds)
        found = self._rows.get((before, event))
        if found is None:
            raise ProtocolError(f"no transition for {event!r} in state {before.value}")
        _, fn, allowed = found
        if fn is None:
            return
        fn(*args)
        after = state_of(self.rounds)
        if after not in allowed:
            raise ProtocolError(f"{event!r} in state {before.value} left the robot "
                                f"{after.value}, not {sorted(s.value for s in allowed)}")


# --- the drawing --------------------------------------------------------------------------


def mermaid() -> str:
    """The state diagram (Mermaid): every transition that changes the state, its events."""
    edges: dict[tuple[State, State], list[str]] = {}
    for t in TABLE:
        for src in sources(t):
            for dst in sorted(t.moves - {src}, key=list(State).index):
                edges.setdefault((src, dst), []).append(t.event)
    lines = ["stateDiagram-v2", "    [*] --> free"]
    for (src, dst), events in edges.items():
        lines.append(f"    {src.value} --> {dst.value}: {', '.join(events)}")
    return "\n".join(lines) + "\n"


def markdown() -> str:
    """The table as Markdown, one row per transition."""
    rows = ["| in | event | action | may lead to | |", "| --- | --- | --- | --- | --- |"]
    specific = {t.event for t in TABLE if t.states}
    for t in TABLE:
        where = (", ".join(s.value for s in t.states) if t.states
                 else "any other" if t.event in specific else "any")
        moves = ", ".join(s.value for s in sorted(t.moves, key=list(State).index)) or "-"
        rows.append(f"| {where} | {t.event} | {t.action} | {moves} | {t.why} |")
    return "\n".join(rows) + "\n"


def docs() -> str:
    """The section of ``docs/protocol.md`` this module writes."""
    return f"```mermaid\n{mermaid()}```\n\n{markdown()}"


if __name__ == "__main__":
    sys.stdout.write(docs())
