"""MDCPP's state table (``agents/mdcpp/protocol/states.py``): complete, the one dispatch of the
robot's events, drawn in ``docs/protocol.md``, and every transition driven here: a robot put
into each state through the robot API (its test body, radio and clock), then each event."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import simpy
from conftest import TABLE1
from test_mdcpp_agent import GRID, Body, Radio, Telemetry, options

from agents.mdcpp.agent import MdcppAgent
from agents.mdcpp.protocol import states
from agents.mdcpp.protocol.messages import KINDS, read
from agents.mdcpp.protocol.states import (
    ASK_AGAIN,
    CALL_EXPIRES,
    COLLECT_ENDS,
    DECISIONS,
    DISCOVERY_ENDS,
    EVENTS,
    IGNORE,
    LOCK_EXPIRES,
    LOCKS_RESENT,
    OUTCOME_LATE,
    PREPARE_AGAIN,
    TABLE,
    TIMERS,
    VERDICT_AGAIN,
    WANTS_ROUND,
    State,
    state_of,
)
from mdcpp_sim.api.robot import Message, RobotContext, RobotSpec, TaskInfo
from mdcpp_sim.deploy.agent_host import HostClock

ROOT = Path(__file__).resolve().parents[1]
F, D, C, L, K, P, S = (State.FREE, State.DISCOVERING, State.CALLING, State.LEADING,
                       State.LOCKED, State.PREPARED, State.SEARCHING)


# --- the table itself -------------------------------------------------------------------


def test_every_state_and_event_has_exactly_one_transition():
    for event in EVENTS:
        rows = [t for t in TABLE if t.event == event]
        assert len([t for t in rows if t.states is None]) <= 1, event
        for state in State:
            assert len([t for t in rows if state in states.sources(t)]) == 1, (state, event)
    assert set(EVENTS) == {t.event for t in TABLE} and set(KINDS) <= set(EVENTS)


def test_every_action_is_a_handler_of_the_robot():
    robot = Robot()
    for t in TABLE:
        if t.action != IGNORE:
            side, _, method = t.action.partition(".")
            assert callable(getattr(robot.sides[side], method)), t.action


def test_the_docs_draw_the_table():
    """``docs/protocol.md`` holds the drawing and the table as the module makes them
    (``python -m agents.mdcpp.protocol.states`` prints them)."""
    text = (ROOT / "docs" / "protocol.md").read_text(encoding="utf-8")
    assert states.docs() in text
    assert "```mermaid\nstateDiagram-v2\n" in states.docs()
    for state in State:
        assert f" {state.value} -->" in states.mermaid() or f"--> {state.value}:" in \
            states.mermaid()


# --- a robot in each state ----------------------------------------------------------------


class Robot:
    """One MDCPP robot of a team of ``n`` (Table 1's first robots) on the 6 x 6 test grid,
    stepped by the test: messages and timers are handed to its state table directly."""

    def __init__(self, me: int = 1, n: int = 2, **params: Any) -> None:
        params.setdefault("max_hops", 1)
        self.env = simpy.Environment()
        self.log: list = []
        self.team = tuple(RobotSpec(id=t["id"], alpha=t["alpha"], v_max=t["v_max"],
                                    v_det=t["v_det"], v_int=t["v_int"]) for t in TABLE1[:n])
        self.me = me
        task = TaskInfo(grid=GRID, team=self.team, start=(0.0, 0.0), params=options(**params),
                        seed=3)
        ctx = RobotContext(task=task, body=Body(self.env, self.team[me - 1], self.log),
                           clock=HostClock(self.env), radio=Radio(self.env, self.log),
                           telemetry=Telemetry(self.env, self.log),
                           rng=np.random.default_rng(5))
        self.agent = MdcppAgent(ctx)
        self.env.process(self.agent.run())
        self.sides = {"trigger": self.agent.trigger, "leader": self.agent.leader,
                      "member": self.agent.member, "agent": self.agent,
                      "trigger_policy": self.agent.parts.trigger}
        self.run(0.001)

    @property
    def rounds(self) -> Any:
        return self.agent.parts.rounds

    @property
    def state(self) -> State:
        return state_of(self.rounds)

    def run(self, until: float) -> None:
        self.env.run(until=until)

    def round_id(self) -> list[int]:
        """The round this robot is in (its lock's, its discovery's), or one it never saw."""
        r = self.rounds
        for part in (r.leading, r.lock, r.discovery):
            if part is not None:
                return list(part.round_id)
        return [2, 9]

    def handle(self, kind: str, src: int = 2, **body: Any) -> State:
        """Message ``kind`` from ``src`` with ``body`` (``rid`` the robot's round unless
        given), through the state table; the state it leaves the robot in."""
        body.setdefault("rid", [src, 1] if KINDS[kind].BEACON else self.round_id())
        msg = read(Message(src=src, dst=self.me, seq=0, sent_at=self.env.now, kind=kind,
                           body=body), GRID, frozenset(s.id for s in self.team), self.me)
        self.agent.machine.handle(kind, msg)
        return self.state

    def fire(self, event: str, round_id: list[int] | None = None) -> State:
        """Round timer or decision ``event`` (of round ``round_id``, the robot's by default)."""
        if event in DECISIONS:
            self.agent.machine.handle(event)
        else:
            self.agent.machine.handle(event, tuple(round_id or self.round_id()))
        return self.state


def free(me: int = 1, **kw: Any) -> Robot:
    r = Robot(me, **kw)
    r.run(1.0)
    assert r.state is F
    return r


def discovering(me: int = 1, **kw: Any) -> Robot:
    r = Robot(me, n0=100, **kw)  # short of cells at once: discover
    assert r.state is D
    return r


def calling(**kw: Any) -> Robot:
    r = discovering(2, **kw)  # robot 2 starts round [2, 1]; robot 1, the smaller id, answers
    r.handle("here", src=1)
    assert r.fire(DISCOVERY_ENDS) is C
    return r


def leading(n: int = 2, **kw: Any) -> Robot:
    r = free(1, n=n, **kw)  # robot 1, the smallest id, is called to lead robot 2's round
    assert r.handle("call", rid=[2, 1], members=list(range(1, n + 1))) is L
    return r


def locked(**kw: Any) -> Robot:
    r = free(2, **kw)  # robot 2 locked by robot 1, the leader of round [1, 1]
    assert r.handle("lock", src=1, rid=[1, 1], members=[1, 2]) is K
    return r


SHARE = [[0, 5], [1, 5]]


def prepared(**kw: Any) -> Robot:
    r = locked(**kw)
    assert r.handle("prepare", src=1, cells=SHARE, position=[5.0, 5.0]) is P
    return r


def prepared_leader(**kw: Any) -> Robot:
    r = leading(**kw)  # robot 2 locked: the leader deals and offers the shares
    assert r.handle("locked", position=[55.0, 55.0], alpha=1.0, cells=[[5, 5], [4, 5]]) is P
    return r


def searching(**kw: Any) -> Robot:
    r = prepared(give_up_s=1.0, **kw)  # it covers its reserved cells, then looks for the verdict
    r.run(60.0)
    assert r.state is S
    return r


IN = {F: free, D: discovering, C: calling, L: leading, K: locked, P: prepared, S: searching}
"""A robot in each state."""

PLAIN: dict[str, dict[str, Any]] = {
    "discover": {}, "here": {}, "call": {"members": [1, 2]}, "lock": {"members": [1, 2]},
    "locked": {"position": [55.0, 55.0], "alpha": 1.0, "cells": [[5, 5]]}, "busy": {},
    "prepare": {"cells": SHARE, "position": [5.0, 5.0]}, "ready": {}, "refuse": {},
    "commit": {}, "abort": {}, "done": {}, "status": {}, "outcome": {"verdict": "commit"},
    "alive": {"position": [55.0, 55.0], "tour": [[5, 5]], "dead": [], "reach": 0.0},
    "ping": {},
    "eta": {"estimate": {"kept": 1.0, "finish": 2.0, "paces": [1, 1, 1], "targets": 0.5}},
}
"""A well-formed message of each kind from robot 2 (to a robot that is not robot 2: from 1)."""


CASES = [(s, t) for t in TABLE for s in states.sources(t)]


@pytest.mark.parametrize(("state", "row"), CASES,
                         ids=[f"{s.value}-{t.event}" for s, t in CASES])
def test_every_row_in_every_state_leaves_the_robot_where_the_table_says(state, row):
    r = IN[state]()
    before = r.state
    src = 1 if r.me == 2 else 2
    if row.event in KINDS:
        after = r.handle(row.event, src=src, **PLAIN[row.event])
    else:
        after = r.fire(row.event)
    assert after in row.allowed(before)


# every transition that changes the state, from the state it leaves, by what it takes
CHANGES = [
    (F, "call", L, lambda: free().handle("call", rid=[2, 1], members=[1, 2])),
    (F, "lock", K, lambda: free(2).handle("lock", src=1, rid=[1, 1], members=[1, 2])),
    (D, "lock", K, lambda: discovering(2).handle("lock", src=1, members=[1, 2])),
    (C, "lock", K, lambda: calling().handle("lock", src=1, members=[1, 2])),
    (L, "locked", P, lambda: prepared_leader().state),
    (L, "busy", F, lambda: leading().handle("busy")),
    (L, "busy", P, lambda: _busy_after_a_locked()),
    (K, "prepare", P, lambda: prepared().state),
    (P, "ready", F, lambda: prepared_leader().handle("ready")),
    (P, "refuse", F, lambda: prepared_leader().handle("refuse")),
    (P, "commit", F, lambda: prepared().handle("commit", src=1)),
    (S, "commit", F, lambda: searching().handle("commit", src=1)),
    (K, "abort", F, lambda: locked().handle("abort", src=1)),
    (P, "abort", F, lambda: prepared().handle("abort", src=1)),
    (S, "abort", F, lambda: searching().handle("abort", src=1)),
    (K, "outcome", F, lambda: locked().handle("outcome", src=1, verdict="abort")),
    (P, "outcome", F, lambda: prepared().handle("outcome", src=1, verdict="commit")),
    (S, "outcome", F, lambda: searching().handle("outcome", src=1, verdict="abort")),
    (D, DISCOVERY_ENDS, F, lambda: discovering().fire(DISCOVERY_ENDS)),  # alone
    (D, DISCOVERY_ENDS, L, lambda: _answered(1)),
    (D, DISCOVERY_ENDS, C, lambda: calling().state),
    (C, CALL_EXPIRES, F, lambda: calling().fire(CALL_EXPIRES)),
    (L, COLLECT_ENDS, F, lambda: leading().fire(COLLECT_ENDS)),  # nobody locked: alone
    (L, COLLECT_ENDS, P, lambda: _collect_one_of_two()),
    (K, LOCK_EXPIRES, F, lambda: locked().fire(LOCK_EXPIRES)),
    (P, PREPARE_AGAIN, F, lambda: prepared_leader(prepare_tries=0).fire(PREPARE_AGAIN)),
    (F, WANTS_ROUND, D, lambda: _starts_a_round()),
    (P, OUTCOME_LATE, S, lambda: searching().state),
]


def _busy_after_a_locked() -> State:
    r = leading(n=3)
    r.handle("locked", position=[55.0, 55.0], alpha=1.0, cells=[[5, 5]])
    return r.handle("busy", src=3)


def _collect_one_of_two() -> State:
    r = leading(n=3)
    r.handle("locked", position=[55.0, 55.0], alpha=1.0, cells=[[5, 5]])
    return r.fire(COLLECT_ENDS)  # robot 3 never answered: deal without it


def _answered(me: int) -> State:
    r = discovering(me)
    r.handle("here", src=2)
    return r.fire(DISCOVERY_ENDS)  # robot 1 is the smallest id of [1, 2]: it leads


def _starts_a_round() -> State:
    r = discovering()
    assert r.fire(DISCOVERY_ENDS) is F  # alone: it backs off
    r.run(r.agent.parts.backoff.next_try + 0.001)  # its back-off over: its loop wants one
    return r.state


def test_the_table_names_every_change_of_state_driven_here():
    table = {(s, t.event, n) for s, t in CASES for n in t.moves - {s}}
    assert table == {(s, e, n) for s, e, n, _ in CHANGES}


@pytest.mark.parametrize(("before", "event", "after", "drive"), CHANGES,
                         ids=[f"{b.value}-{e}-{a.value}" for b, e, a, _ in CHANGES])
def test_every_change_of_state(before, event, after, drive):
    assert drive() is after


def test_a_multi_hop_trigger_listens_on_while_robots_answer():
    r = discovering(max_hops="unlimited")
    r.handle("here")
    window = r.rounds.discovery
    assert r.fire(DISCOVERY_ENDS) is D and r.rounds.discovery is window
    assert r.fire(DISCOVERY_ENDS) is L  # nobody new: robot 1, the smallest id, leads


class Sides:
    """Every handler a no-op, but a member's ``on_lock`` that leaves its lock: a bug."""

    def __init__(self, rounds: Any) -> None:
        self.rounds = rounds

    def __getattr__(self, name: str) -> Any:
        return lambda *args: None

    def on_lock(self, msg: Any) -> None:
        self.rounds.lock = None


def test_a_transition_the_table_does_not_allow_is_an_error():
    r = locked()
    machine = states.Machine(r.rounds, dict.fromkeys(
        ("trigger", "leader", "member", "agent", "trigger_policy"), Sides(r.rounds)))
    assert machine.row(K, "lock")[0].allowed(K) == {K}
    with pytest.raises(states.ProtocolError, match="'lock' in state locked left the robot free"):
        machine.handle("lock", None)


def test_timers_and_decisions_are_events_of_the_table():
    assert set(TIMERS) | set(DECISIONS) <= {t.event for t in TABLE}
    assert {ASK_AGAIN, VERDICT_AGAIN, LOCKS_RESENT} <= set(TIMERS)


ABOUT_ONE_ROUND = ("locked", "busy", "prepare", "ready", "refuse", "commit", "abort", "done",
                   "status", "outcome")
"""The kinds that answer, or settle, one round: about a round the robot is not in, none may
move it."""


@pytest.mark.parametrize("state", list(State), ids=lambda s: s.value)
@pytest.mark.parametrize("kind", ABOUT_ONE_ROUND)
def test_a_message_about_another_round_leaves_the_robot_where_it_is(state, kind):
    r = IN[state]()
    src = 1 if r.me == 2 else 2
    assert r.handle(kind, src=src, **{**PLAIN[kind], "rid": [src, 9]}) is state


@pytest.mark.parametrize("kind", ["commit", "abort", "outcome"])
def test_a_verdict_message_about_the_round_a_robot_leads_changes_nothing(kind):
    """A leader takes its own verdict: a message that claims one for its round, while it
    collects or once it has dealt, leaves it where it was, and the round goes on."""
    body = {"verdict": "abort"} if kind == "outcome" else {}
    r = leading(n=3)
    assert r.handle(kind, **body) is L
    r.handle("locked", position=[55.0, 55.0], alpha=1.0, cells=[[5, 5]])
    assert r.fire(COLLECT_ENDS) is P  # robot 3 never answered: it deals without it
    assert r.handle(kind, **body) is P
    assert r.handle("ready") is F  # its one member is ready: it commits
    assert r.rounds.decisions[(2, 1)].verdict == "commit"
