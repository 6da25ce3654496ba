"""The MDCPP protocol's messages: every kind, as one dataclass each, and how a received
message is checked before any handler sees it (``docs/protocol.md``, "Online rounds").

The kinds live here, with the robot logic, rather than in :mod:`mdcpp_sim.api`: they are this
algorithm's protocol, not the kernel's. The bus carries any kind as an opaque string (it counts
messages by kind and nothing more), and another algorithm would have kinds of its own.

Each kind is one frozen dataclass, registered by :func:`kind` under its wire name in
:data:`KINDS`: its fields without a default are the fields its body must carry (besides the
round's ``rid``, ``[trigger id, trigger's counter]``), those with one are the optional fields it
may carry (:data:`OPTIONAL`). Which side of the protocol handles it in which state is the state
table's (:mod:`agents.mdcpp.protocol.states`). :func:`read` turns a delivered :class:`Message`
into the message of its kind or raises :class:`Malformed`: a kind that is not in the protocol, a
sender that is not a teammate, a body of the wrong type or shape, an id that is not a
teammate's, a cell outside the grid. A robot ignores (and reports) such a message; it never
reaches a handler.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

from agents.mdcpp.planning.estimates import Estimate
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.robot import Message, Radio

RoundId = tuple[int, int]  # (robot that started it, its counter)
Tomb = tuple[int, int, int, tuple[Cell, ...]]  # robot, version, from, cells reclaimed

RELAY = "relay:"
"""A robot forwarding another robot's message publishes it as ``relay:<kind>`` with the same
body (``docs/protocol.md``, "Multi-hop rounds"), so ``result.json`` ``messages.by_kind``
counts relayed publications per kind apart from the originals."""


@dataclass(frozen=True, kw_only=True)
class RoundMessage:
    """A checked message of this protocol: what every kind carries."""

    src: int  # its origin (for a relayed message, the robot that sent it first)
    kind: str
    round_id: RoundId
    sent_at: float = 0.0  # when its sender sent it (the bus stamps every message)
    path: tuple[int, ...] = ()  # relayed: origin ... this robot; discover: trigger ... sender
    forward: int | None = None  # relayed through this robot: the next hop (no handler runs)

    KIND: ClassVar[str] = ""
    REQUIRED: ClassVar[tuple[str, ...]] = ()  # the body fields it must carry besides 'rid'
    CARRIED: ClassVar[frozenset[str]] = frozenset()  # the optional body fields it keeps
    BEACON: ClassVar[bool] = False  # not part of any round: never relayed, 'rid' starts with src
    FLOODED: ClassVar[bool] = False  # a broadcast robots pass on in multi-hop rounds


KINDS: dict[str, type[RoundMessage]] = {}
"""Every kind of the protocol, by its wire name, in the order a round uses them."""

_BASE = frozenset(f.name for f in dataclasses.fields(RoundMessage))


def kind(name: str, beacon: bool = False, flooded: bool = False
         ) -> Callable[[type[RoundMessage]], type[RoundMessage]]:
    """Register a message class under its wire name ``name``; ``beacon``: sent outside rounds
    (``alive``, ``ping``, ``eta``); ``flooded``: passed on by relays in multi-hop rounds."""
    def register(cls: type[RoundMessage]) -> type[RoundMessage]:
        own = [f for f in dataclasses.fields(cls) if f.name not in _BASE]
        cls.KIND, cls.BEACON, cls.FLOODED = name, beacon, flooded
        cls.REQUIRED = tuple(f.name for f in own if f.default is dataclasses.MISSING)
        cls.CARRIED = frozenset(f.name for f in own if f.default is not dataclasses.MISSING)
        cls._DEFAULTS = {f.name: f.default for f in dataclasses.fields(cls)  # type: ignore
                         if f.default is not dataclasses.MISSING}
        KINDS[name] = cls
        return cls
    return register


# --- the kinds, in the order a round uses them --------------------------------------------

# the wire names (docs/protocol.md, "Online rounds")
DISCOVER = "discover"
HERE = "here"
CALL = "call"
LOCK = "lock"
LOCKED = "locked"
BUSY = "busy"
PREPARE = "prepare"
READY = "ready"
REFUSE = "refuse"
COMMIT = "commit"
ABORT = "abort"
DONE = "done"
STATUS = "status"
OUTCOME = "outcome"
ALIVE = "alive"
PING = "ping"
ETA = "eta"


@kind(DISCOVER, flooded=True)
@dataclass(frozen=True, kw_only=True)
class DiscoverMsg(RoundMessage):
    """Trigger -> all: who can hear me and is free?"""

    empty: bool = False  # the sender has nothing a round could deal ("Nothing to deal")
    reached: tuple[int, ...] = ()  # relaying: pruned: the robots that have had a copy


@kind(HERE)
@dataclass(frozen=True, kw_only=True)
class HereMsg(RoundMessage):
    """Free robot -> trigger: I can take part."""

    empty: bool = False


@kind(CALL)
@dataclass(frozen=True, kw_only=True)
class CallMsg(RoundMessage):
    """Trigger -> smallest id: you lead this round."""

    members: tuple[int, ...]  # the round's neighbourhood
    tree: tuple[tuple[int, int], ...] = ()  # multi-hop: (member, its parent) in the tree


@kind(LOCK)
@dataclass(frozen=True, kw_only=True)
class LockMsg(RoundMessage):
    """Leader -> member: freeze your swappable cells and tell me them."""

    members: tuple[int, ...]


@kind(LOCKED)
@dataclass(frozen=True, kw_only=True)
class LockedMsg(RoundMessage):
    """Member -> leader: my heap key, my capacity, my swappable cells."""

    position: Point
    alpha: float
    cells: tuple[Cell, ...]
    claims: tuple[Tomb, ...] = ()  # failures: reclaim: its presumptions
    views: tuple[tuple[int, int, tuple[Cell, ...]], ...] = ()  # its views of the silent
    estimate: Estimate | None = None  # balance: predicted: its predicted finish


@kind(BUSY)
@dataclass(frozen=True, kw_only=True)
class BusyMsg(RoundMessage):
    """Member -> leader: I am in another round."""


@kind(PREPARE)
@dataclass(frozen=True, kw_only=True)
class PrepareMsg(RoundMessage):
    """Leader -> member: your share if the round commits, where I led it."""

    cells: tuple[Cell, ...]
    position: Point
    tombs: tuple[Tomb, ...] = ()  # failures: reclaim: what the round reclaims


@kind(READY)
@dataclass(frozen=True, kw_only=True)
class ReadyMsg(RoundMessage):
    """Member -> leader: I hold my share and stay frozen."""


@kind(REFUSE)
@dataclass(frozen=True, kw_only=True)
class RefuseMsg(RoundMessage):
    """Member -> leader: I am not locked for this round: abort."""


@kind(COMMIT)
@dataclass(frozen=True, kw_only=True)
class CommitMsg(RoundMessage):
    """Leader -> member: the outcome: take your share."""


@kind(ABORT)
@dataclass(frozen=True, kw_only=True)
class AbortMsg(RoundMessage):
    """Leader -> member: the outcome: keep your cells."""


@kind(DONE)
@dataclass(frozen=True, kw_only=True)
class DoneMsg(RoundMessage):
    """Member -> leader: outcome applied."""


@kind(STATUS, flooded=True)
@dataclass(frozen=True, kw_only=True)
class StatusMsg(RoundMessage):
    """Member -> all: I am prepared and the outcome is late: who knows it?"""

    n: int = -1  # multi-hop: which of its origin's status messages this is


@kind(OUTCOME)
@dataclass(frozen=True, kw_only=True)
class OutcomeMsg(RoundMessage):
    """Anyone who knows -> member: the round's outcome."""

    verdict: str  # COMMIT or ABORT


@kind(ALIVE, beacon=True)
@dataclass(frozen=True, kw_only=True)
class AliveMsg(RoundMessage):
    """Robot -> all (or -> a robot that pinged it): where I am, what I still cover."""

    position: Point
    tour: tuple[Cell, ...]  # its uncovered cells, in the order it covers them
    dead: tuple[Tomb, ...]  # its tombstones
    reach: float  # farthest sender-receiver distance heard at (gossiped max)
    done: tuple[Cell, ...] = ()  # reclaimed cells of its own it covered itself
    leg: tuple[Cell, ...] = ()  # the cell its body is covering now (none: empty)
    seen: tuple[tuple[int, int], ...] = ()  # (robot, version) of teammates it holds
    ask: bool = False  # its sender waits for an answer (a witness of its covers)
    mates: tuple[tuple[int, float, Point, tuple[Cell, ...]], ...] = ()  # rendezvous gossip
    views: tuple[tuple[int, int, tuple[Cell, ...]], ...] = ()  # silent ones' tours


@kind(PING, beacon=True)
@dataclass(frozen=True, kw_only=True)
class PingMsg(RoundMessage):
    """Robot -> silent teammate: are you there? (answered by a unicast alive)"""


@kind(ETA, beacon=True)
@dataclass(frozen=True, kw_only=True)
class EtaMsg(RoundMessage):
    """Robot -> all, trigger: predicted: when I predict I will be done."""

    estimate: Estimate | None  # None: a malformed estimate, dropped


VERDICTS = (COMMIT, ABORT)

FLOODED = tuple(k for k, cls in KINDS.items() if cls.FLOODED)
"""Broadcasts that robots pass on in multi-hop rounds, each copy at most once."""

OPTIONAL = ("path", "tree", "n", "claims", "views", "tombs", "done", "leg", "seen", "ask",
            "mates", "estimate", "empty", "reached")
"""Fields any body may carry, only in multi-hop rounds (``algorithm.max_hops`` > 1): ``path``,
the ids a message travels through, origin first (on ``relay:discover``: the trigger to the relay
that re-broadcast it); ``tree`` (``call``), each member's parent in the discovery tree; ``n``
(``status``), the asking robot's count of its ``status`` messages, so relays pass each on once.
With ``algorithm.failures: reclaim`` (``docs/protocol.md``, "Failures"): ``claims``
(``locked``), the member's presumptions: ``[[robot, version, stage, [[i, j], ...]], ...]``, a
teammate it presumed dead, the version of its owned set last heard, the stage (1: all but the
cells it may still be covering, 2: all) and that version's tour; ``views`` (``locked``, and
``alive`` as gossip), its newest beacons of teammates silent for long, ``[[robot, version,
tour], ...]``, so that the leader deals the newest tour anyone heard; ``tombs`` (``prepare``),
the ``[[robot, version, from, [[i, j], ...]], ...]`` the round reclaims (that version's tour
from index ``from`` on: those cells), recorded as tombstones by every member when it commits;
``done`` (``alive``), cells of the sender's own tombstones that it covered itself (while
silent), which whoever took them over drops; ``leg`` (``alive``), the cell its body is covering
now, if any; ``seen`` (``alive``), the version of each teammate's owned set the sender holds,
``[[robot, version], ...]``, so that a robot learns which of its covers a teammate has heard of;
``ask`` (``alive``, ``true``), answer me with your beacon (a robot waiting for a witness of its
covers). With ``algorithm.idle: rendezvous`` (``docs/protocol.md``, "Idle robots"): ``mates``
(``alive``), the sender's gossip, what it last knew of other teammates: ``[[robot, sent_at, [x,
y], [[i, j], ...]], ...]``, each a teammate's position and tour as of its beacon sent at
``sent_at``, heard directly or relayed. With ``algorithm.balance: predicted`` or ``trigger:
predicted`` (``docs/protocol.md``, "Predicted finish times"): ``estimate`` (``locked``,
``eta``), ``{"kept": t, "finish": t, "paces": [transit, detecting, interacting], "targets":
share}``: when the sender predicts it will have covered the cells it keeps out of the round (its
current leg's and ``reserve`` more) and all its cells (simulated times), its estimated paces
(s/m, each > 0) and its estimated share of cells holding targets (0 to 1). A malformed
``estimate`` is dropped (the message reads as if it had none), never an error. ``empty``
(``discover``, ``here``; ``true``): the sender has nothing a round could deal, neither a
swappable cell nor a presumption to reclaim (``docs/protocol.md``, "Nothing to deal").
``reached`` (``discover``, with ``algorithm.relaying: pruned``): distinct teammates' ids, the
trigger, the relays on its ``path`` and the teammates each of them heard within
``algorithm.neighbour_memory_s`` when it sent its copy (``docs/protocol.md``, "Relaying that
prunes")."""


class Malformed(ValueError):
    """A delivered message that is not a message of this protocol (the text says why)."""


def read(msg: Message, grid: Grid, team: frozenset[int], me: int) -> RoundMessage:
    """Check ``msg`` against the protocol and return it as its kind's message; raises
    :class:`Malformed`. Every optional field a body carries is checked (:data:`OPTIONAL`),
    whatever the kind; the message keeps those its kind carries.

    A relayed message (one with a ``path``) is returned with ``src`` its origin and ``kind``
    its own kind; if this robot is not its destination, ``forward`` names the next hop."""
    kind = msg.kind
    relayed = isinstance(kind, str) and kind.startswith(RELAY)
    if relayed:
        kind = kind[len(RELAY):]
    cls = KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise Malformed("not a kind of this protocol")
    if not _int(msg.src) or msg.src not in team or msg.src == me:
        raise Malformed(f"sender {msg.src!r} is not a teammate")
    body = msg.body
    if not isinstance(body, dict):
        raise Malformed(f"body must be a map, got {type(body).__name__}")
    fields: dict[str, Any] = {"round_id": _round_id(body.get("rid"))}
    for name in cls.REQUIRED:
        if name not in body:
            raise Malformed(f"body has no {name!r}")
        fields[name] = READERS[name](body[name], grid, team)
    carried = cls.CARRIED
    for name in OPTIONAL:
        if name in body:
            value = READERS[name](body[name], grid, team)
            if name in carried or name == "path":
                fields[name] = value
    if cls.BEACON and (relayed or "path" in body):
        raise Malformed(f"{msg.kind!r} is never relayed")
    if cls.BEACON and fields["round_id"][0] != msg.src:
        raise Malformed(f"an {kind}'s 'rid' must start with its sender, "
                        f"got {list(fields['round_id'])}")
    if relayed and "path" not in body:
        raise Malformed(f"{msg.kind!r} has no 'path'")
    src, path = msg.src, fields.get("path", ())
    if cls.FLOODED:
        # passed on: its origin (a discover's: the round's trigger) ... the relay that sent it;
        # this robot may be on it (a copy back from a robot it passed it to): not malformed
        if path and (not relayed or path[-1] != src
                     or (kind == DISCOVER and path[0] != fields["round_id"][0])):
            raise Malformed(f"'path' {list(path)!r} is not a relay chain of this {kind}")
    elif path:
        if me not in path[1:] or path[path.index(me) - 1] != src or (
                relayed == (path.index(me) == 1)):
            raise Malformed(f"'path' {list(path)!r} does not lead from {src} to this robot")
        at = path.index(me)
        src = path[0]
        if at < len(path) - 1:
            fields["forward"] = path[at + 1]
    # what cls(src=..., **fields) makes, without a frozen dataclass's setattr per field (a
    # third of the cost of reading a message)
    checked = _new(cls)
    values = checked.__dict__
    values.update(cls._DEFAULTS)  # type: ignore[attr-defined]
    values.update(src=src, kind=kind, sent_at=msg.sent_at, **fields)
    return checked


_new = object.__new__


def _int(x: Any) -> bool:
    return type(x) is int


def _number(x: Any) -> bool:
    return type(x) in (int, float) and math.isfinite(x)


def _round_id(value: Any) -> RoundId:
    if not (isinstance(value, list | tuple) and len(value) == 2 and all(map(_int, value))):
        raise Malformed(f"'rid' must be [robot id, counter], got {value!r}")
    return (value[0], value[1])


def _ids(name: str) -> Callable[[Any, Grid, frozenset[int]], tuple[int, ...]]:
    """The reader of a non-empty list of distinct teammates' ids."""
    def read(value: Any, grid: Grid, team: frozenset[int]) -> tuple[int, ...]:
        # whole sets at once: a reached list may name a few hundred teammates
        if not (isinstance(value, list | tuple) and value and {type(m) for m in value} == {int}
                and team.issuperset(value) and len(set(value)) == len(value)):
            raise Malformed(f"{name!r} must be distinct teammates' ids, got {value!r}")
        return tuple(value)
    return read


def _position(value: Any, grid: Grid, team: frozenset[int]) -> Point:
    if not (isinstance(value, list | tuple) and len(value) == 2 and all(map(_number, value))):
        raise Malformed(f"'position' must be [x, y], got {value!r}")
    return (float(value[0]), float(value[1]))


def _alpha(value: Any, grid: Grid, team: frozenset[int]) -> float:
    if not (_number(value) and value > 0):
        raise Malformed(f"'alpha' must be a number > 0, got {value!r}")
    return float(value)


def _cells(value: Any, grid: Grid, team: frozenset[int]) -> tuple[Cell, ...]:
    if not isinstance(value, list | tuple):
        raise Malformed(f"'cells' must be a list of [i, j], got {type(value).__name__}")
    nx, ny, blocked = grid.nx, grid.ny, grid.blocked  # grid.is_free, inlined: beacons carry
    out = []  # whole tours, so this runs over every cell of every beacon heard
    for c in value:
        if not (type(c) in (list, tuple) and len(c) == 2 and type(c[0]) is int
                and type(c[1]) is int and 0 <= c[0] < nx and 0 <= c[1] < ny
                and (c[0], c[1]) not in blocked):
            raise Malformed(f"'cells' holds {c!r}, not a free cell of the grid")
        out.append((c[0], c[1]))
    return tuple(out)


def _verdict(value: Any, grid: Grid, team: frozenset[int]) -> str:
    if value not in VERDICTS:
        raise Malformed(f"'verdict' must be one of {list(VERDICTS)}, got {value!r}")
    return str(value)


def _path(value: Any, grid: Grid, team: frozenset[int]) -> tuple[int, ...]:
    if not (isinstance(value, list | tuple) and len(value) >= 2 and all(map(_int, value))
            and all(m in team for m in value) and len(set(value)) == len(value)):
        raise Malformed(f"'path' must be at least two distinct teammates' ids, got {value!r}")
    return tuple(value)


def _count(value: Any, grid: Grid, team: frozenset[int]) -> int:
    if not (_int(value) and value >= 0):
        raise Malformed(f"'n' must be a whole number >= 0, got {value!r}")
    return int(value)


def _tree(value: Any, grid: Grid, team: frozenset[int]) -> tuple[tuple[int, int], ...]:
    """``[[member, parent], ...]``: every member once, and every chain of parents ends at the
    root (no cycle), so that routes computed from it are finite paths."""
    if not (isinstance(value, list | tuple) and all(
            isinstance(e, list | tuple) and len(e) == 2 and all(map(_int, e))
            and all(m in team for m in e) for e in value)):
        raise Malformed(f"'tree' must be [[member, parent], ...] of teammates, got {value!r}")
    parent = {e[0]: e[1] for e in value}
    if len(parent) != len(value):
        raise Malformed("'tree' names a member twice")
    for m in parent:
        seen = {m}
        while m in parent:
            m = parent[m]
            if m in seen:
                raise Malformed("'tree' has a cycle")
            seen.add(m)
    return tuple((e[0], e[1]) for e in value)


def _tour(value: Any, grid: Grid, team: frozenset[int]) -> tuple[Cell, ...]:
    """Cells in the sender's order (not sorted), each once."""
    cells = _cells(value, grid, team)
    if len(set(cells)) != len(cells):
        raise Malformed("'tour' names a cell twice")
    return cells


def _versions(value: Any, grid: Grid, team: frozenset[int], name: str) -> tuple[Tomb, ...]:
    if not (isinstance(value, list | tuple) and all(
            isinstance(e, list | tuple) and len(e) == 4 and all(map(_int, e[:3]))
            and e[0] in team and e[1] >= 0 and e[2] >= 0 for e in value)):
        raise Malformed(f"'{name}' must be [[teammate, version >= 0, from >= 0, cells], ...], "
                        f"got {value!r}")
    return tuple((e[0], e[1], e[2], _tour(e[3], grid, team)) for e in value)


def _dead(value: Any, grid: Grid, team: frozenset[int]) -> tuple[Tomb, ...]:
    return _versions(value, grid, team, "dead")


def _tombs(value: Any, grid: Grid, team: frozenset[int]) -> tuple[Tomb, ...]:
    return _versions(value, grid, team, "tombs")


def _reach(value: Any, grid: Grid, team: frozenset[int]) -> float:
    if not (_number(value) and value >= 0):
        raise Malformed(f"'reach' must be a number of metres >= 0, got {value!r}")
    return float(value)


def _claims(value: Any, grid: Grid, team: frozenset[int]
            ) -> tuple[tuple[int, int, int, tuple[Cell, ...]], ...]:
    if not (isinstance(value, list | tuple) and all(
            isinstance(e, list | tuple) and len(e) == 4 and _int(e[0]) and e[0] in team
            and _int(e[1]) and e[1] >= 0 and e[2] in (1, 2) for e in value)):
        raise Malformed(f"'claims' must be [[teammate, version, stage, cells], ...], "
                        f"got {value!r}")
    return tuple((e[0], e[1], e[2], _tour(e[3], grid, team)) for e in value)


def _views(value: Any, grid: Grid, team: frozenset[int]
           ) -> tuple[tuple[int, int, tuple[Cell, ...]], ...]:
    if not (isinstance(value, list | tuple) and all(
            isinstance(e, list | tuple) and len(e) == 3 and _int(e[0]) and e[0] in team
            and _int(e[1]) and e[1] >= 0 for e in value)):
        raise Malformed(f"'views' must be [[teammate, version, cells], ...], got {value!r}")
    return tuple((e[0], e[1], _tour(e[2], grid, team)) for e in value)


def _seen(value: Any, grid: Grid, team: frozenset[int]) -> tuple[tuple[int, int], ...]:
    if not (isinstance(value, list | tuple) and all(
            isinstance(e, list | tuple) and len(e) == 2 and _int(e[0]) and e[0] in team
            and _int(e[1]) and e[1] >= 0 for e in value)):
        raise Malformed(f"'seen' must be [[teammate, version >= 0], ...], got {value!r}")
    return tuple((int(e[0]), int(e[1])) for e in value)


def _true(name: str) -> Callable[[Any, Grid, frozenset[int]], bool]:
    """The reader of a flag that is either absent or ``true``."""
    def read(value: Any, grid: Grid, team: frozenset[int]) -> bool:
        if value is not True:
            raise Malformed(f"{name!r} must be true, got {value!r}")
        return True
    return read


def _mates(value: Any, grid: Grid, team: frozenset[int]
           ) -> tuple[tuple[int, float, Point, tuple[Cell, ...]], ...]:
    if not (isinstance(value, list | tuple) and all(
            isinstance(e, list | tuple) and len(e) == 4 and _int(e[0]) and e[0] in team
            and _number(e[1]) and e[1] >= 0 for e in value)):
        raise Malformed(f"'mates' must be [[teammate, sent_at, [x, y], tour], ...], got "
                        f"{value!r}")
    return tuple((e[0], float(e[1]), _position(e[2], grid, team), _tour(e[3], grid, team))
                 for e in value)


def _estimate(value: Any, grid: Grid, team: frozenset[int]) -> Estimate | None:
    """A sender's predictions; None (dropped) unless every number is as
    :data:`OPTIONAL` says."""
    if not (isinstance(value, dict) and set(value) == {"kept", "finish", "paces", "targets"}):
        return None
    kept, finish, paces, share = (value["kept"], value["finish"], value["paces"],
                                  value["targets"])
    if not (_number(kept) and kept >= 0 and _number(finish) and finish >= 0
            and isinstance(paces, list | tuple) and len(paces) == 3
            and all(_number(p) and p > 0 for p in paces)
            and _number(share) and 0 <= share <= 1):
        return None
    return Estimate(float(kept), float(finish), (float(paces[0]), float(paces[1]),
                                                 float(paces[2])), float(share))


READERS: dict[str, Callable[[Any, Grid, frozenset[int]], Any]] = {
    "members": _ids("members"),
    "position": _position,
    "alpha": _alpha,
    "cells": _cells,
    "verdict": _verdict,
    "path": _path,
    "tree": _tree,
    "n": _count,
    "tour": _tour,
    "dead": _dead,
    "reach": _reach,
    "claims": _claims,
    "views": _views,
    "done": _tour,
    "leg": _tour,
    "tombs": _tombs,
    "seen": _seen,
    "ask": _true("ask"),
    "mates": _mates,
    "estimate": _estimate,
    "empty": _true("empty"),
    "reached": _ids("reached"),
}
"""Each body field's reader: the field as sent -> its checked value, or :class:`Malformed`."""


def wire(cells: Iterable[Cell]) -> list[list[int]]:
    """Cells as a body carries them: sorted ``[i, j]`` lists."""
    return [[i, j] for i, j in sorted(cells)]


class Outbox:
    """Sends this protocol's messages: every body is the round's ``rid`` and the kind's fields.

    In a multi-hop round a message to a robot that is not a neighbour travels along a route
    (:meth:`route`): it carries its ``path`` and each robot on the way forwards it
    (:meth:`forward`), every hop a publication of its own."""

    def __init__(self, radio: Radio) -> None:
        self._radio = radio
        self._routes: dict[tuple[RoundId, int], tuple[int, ...]] = {}

    def route(self, round_id: RoundId, path: Iterable[int]) -> None:
        """Messages of round ``round_id`` to ``path[-1]`` go along ``path`` (this robot first); a
        path of one hop means a direct send."""
        p = tuple(path)
        if len(p) > 2:
            self._routes[(round_id, p[-1])] = p
        else:
            self._routes.pop((round_id, p[-1]), None)

    def hops(self, round_id: RoundId, dst: int) -> int:
        """How many hops a message of round ``round_id`` takes to ``dst``."""
        p = self._routes.get((round_id, dst))
        return 1 if p is None else len(p) - 1

    def send(self, dst: int, kind: str, round_id: RoundId, direct: bool = False,
             **body: Any) -> None:
        """Send ``kind`` about round ``round_id`` to robot ``dst``: along its route, if the round
        has one to ``dst`` and not ``direct`` (a reply to a broadcast: the sender is in reach)."""
        path = None if direct else self._routes.get((round_id, dst))
        if path is None:
            self._radio.send(dst, kind, {"rid": list(round_id), **body})
        else:
            self._radio.send(path[1], kind, {"rid": list(round_id), **body, "path": list(path)})

    def forward(self, nxt: int, kind: str, body: Any) -> None:
        """Relay another robot's message (``body`` unchanged) to the next hop of its path."""
        self._radio.send(nxt, RELAY + kind, body)

    def broadcast(self, kind: str, round_id: RoundId, **body: Any) -> None:
        """Send ``kind`` about round ``round_id`` to every robot in reach."""
        self._radio.broadcast(kind, {"rid": list(round_id), **body})

    def rebroadcast(self, kind: str, round_id: RoundId, path: list[int], **body: Any) -> None:
        """Pass a broadcast on (``path``: its origin ... this robot)."""
        self._radio.broadcast(RELAY + kind, {"rid": list(round_id), **body, "path": path})
