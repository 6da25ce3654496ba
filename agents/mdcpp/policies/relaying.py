"""Whether robots relay a round's messages for each other: ``algorithm.max_hops``.

:class:`OneHop` (``max_hops: 1``, and every pairwise exchange): a round is the trigger's direct
neighbourhood, nobody passes anything on. :class:`MultiHop` (``docs/protocol.md``, "Multi-hop
rounds"): a ``discover`` floods the free robots of the trigger's component, each passing it on
once up to ``max_hops`` hops, its ``here`` travelling back along the chain it came by; the
trigger listens while robots still answer; the discovery tree gives the routes of the round's
messages; a late outcome's ``status`` is numbered and passed on once by robots that do not know.
With ``algorithm.relaying: pruned`` a robot that has heard at least ``dense_neighbours``
teammates' broadcasts within ``neighbour_memory_s`` passes a ``discover`` on only if one of them
is not in the copy's ``reached`` list (:class:`Neighbours`; "Relaying that prunes").
"""

from __future__ import annotations

from agents.mdcpp.protocol.messages import DISCOVER, HERE, STATUS, Outbox, RoundId, RoundMessage
from agents.mdcpp.protocol.rounds import Decision, Discovery, Lock
from mdcpp_sim.api.robot import Clock


class Neighbours:
    """The teammates a robot has heard directly (the robot that put a message on the air, not
    its origin), each with when it was last heard: those heard within ``memory_s`` count as in
    reach. Broadcasts are kept apart: what robots in one another's range all heard alike, so a
    relay decision compares like with like (a unicast tells only its receiver of its sender)."""

    def __init__(self, clock: Clock, memory_s: float, dense: int) -> None:
        self._clock, self._memory_s, self._dense = clock, memory_s, dense
        self._any: dict[int, float] = {}  # any message
        self._broadcast: dict[int, float] = {}  # broadcasts only

    def heard(self, robot: int, broadcast: bool) -> None:
        self._any[robot] = self._clock.now
        if broadcast:
            self._broadcast[robot] = self._clock.now

    def recent(self, broadcasts: bool = True) -> set[int]:
        """The teammates heard within the memory, up to now: by their broadcasts, or by any
        message (``broadcasts`` False: whom this robot can reach directly)."""
        since = self._clock.now - self._memory_s
        last = self._broadcast if broadcasts else self._any
        return {r for r, t in last.items() if t >= since}

    def dense(self, recent: set[int]) -> bool:
        """Are ``recent`` (this robot's recent neighbours) enough to prune by? Below
        ``algorithm.dense_neighbours`` a robot floods: little traffic tells it little (a
        teammate it has not heard may be next to it, or was busy at the first copy), and a
        flood among few robots costs little."""
        return len(recent) >= self._dense


class OneHop:
    """No relays: every message of a round goes straight to its destination."""

    def heard(self, robot: int, broadcast: bool) -> None:
        """``robot`` put a message on the air that this robot received (to all in range, or to
        this robot)."""

    def discover_fields(self, me: int) -> dict:
        """A trigger's ``discover``'s fields about relaying."""
        return {}

    def shortcut(self, path: list[int]) -> list[int]:
        """The route to take for ``path`` (this robot first) in the discovery tree."""
        return path

    def fresh_discover(self, me: int, msg: RoundMessage) -> bool:
        """Is this ``discover`` one to answer (not a copy already answered)?"""
        return True

    def answer_discover(self, outbox: Outbox, me: int, msg: RoundMessage, empty: dict) -> None:
        """Answer a fresh ``discover`` with ``here`` (``empty``: its optional fields)."""
        outbox.send(msg.src, HERE, msg.round_id, **empty)

    def keep_listening(self, d: Discovery) -> bool:
        """Should the trigger wait another timeout for answers?"""
        return False

    def tree(self, d: Discovery) -> dict[int, int]:
        """Each member reached and its parent (none: all are the trigger's neighbours)."""
        return {}

    def lock_fields(self, hops: int) -> dict:
        """A ``lock`` trace event's fields besides ``rid`` and ``leader``."""
        return {}

    def partition_fields(self, dec: Decision, ids: list[int]) -> dict:
        """A committed round's ``partition`` trace event's fields about hops."""
        return {}

    def ask_outcome(self, outbox: Outbox, lock: Lock, round_id: RoundId) -> None:
        """A prepared member asks everyone in reach for a late outcome."""
        outbox.broadcast(STATUS, round_id)

    def pass_on_status(self, outbox: Outbox, me: int, msg: RoundMessage, origin: int) -> None:
        """A robot that does not know the outcome another asks for: nothing to pass on."""


class MultiHop(OneHop):
    """Relays up to ``max_hops`` hops from the robot that sent a message first; with
    ``neighbours`` (``relaying: pruned``) only a ``discover`` that may reach a robot it has not
    reached yet."""

    def __init__(self, max_hops: float, neighbours: Neighbours | None = None) -> None:
        self.max_hops = max_hops
        self.neighbours = neighbours
        self._seen: set[RoundId] = set()  # the discovers this robot has answered
        self._passed: set[tuple[RoundId, int, int]] = set()  # statuses passed on

    def heard(self, robot: int, broadcast: bool) -> None:
        if self.neighbours is not None:
            self.neighbours.heard(robot, broadcast)

    def discover_fields(self, me: int) -> dict:
        """Pruned: ``reached``, the trigger and the teammates it heard recently."""
        if self.neighbours is None:
            return {}
        return {"reached": sorted(self.neighbours.recent() | {me})}

    def shortcut(self, path: list[int]) -> list[int]:
        """Pruned: from the last robot of ``path`` this robot heard recently on (its tree
        route to a teammate it hears itself is the direct link)."""
        if self.neighbours is None or len(path) <= 2:
            return path
        if not self.neighbours.dense(self.neighbours.recent()):
            return path
        recent = self.neighbours.recent(broadcasts=False)
        k = next((k for k in range(len(path) - 1, 1, -1) if path[k] in recent), 1)
        return [path[0], *path[k:]]

    def fresh_discover(self, me: int, msg: RoundMessage) -> bool:
        """Only the first copy of a ``discover`` is answered (its sender is this robot's
        parent), and never one of its own or one it passed on already."""
        return not (msg.round_id in self._seen or msg.round_id[0] == me or me in msg.path)

    def answer_discover(self, outbox: Outbox, me: int, msg: RoundMessage, empty: dict) -> None:
        """Answer along the chain the ``discover`` came by, and pass it on if it may go
        further."""
        round_id = msg.round_id
        self._seen.add(round_id)
        chain = [*(msg.path or (msg.src,)), me]  # the trigger ... this robot
        outbox.route(round_id, chain[::-1])
        outbox.send(round_id[0], HERE, round_id, **empty)
        if len(chain) - 1 >= self.max_hops:
            return
        extra = {"empty": True} if msg.empty else {}
        if self.neighbours is not None:
            reached = set(msg.reached) | set(chain)
            mine = self.neighbours.recent()
            if self.neighbours.dense(mine) and mine <= reached:
                return  # everyone this robot hears has had a copy: passing it on adds nobody
            extra["reached"] = sorted(reached | mine)
        outbox.rebroadcast(DISCOVER, round_id, chain, **extra)

    def keep_listening(self, d: Discovery) -> bool:
        """Robots still answering: the wave may not have reached the far end yet."""
        if len(d.responders) > d.heard:
            d.heard = len(d.responders)
            return True
        return False

    def tree(self, d: Discovery) -> dict[int, int]:
        return d.tree()

    def lock_fields(self, hops: int) -> dict:
        return {"hops": hops}

    def partition_fields(self, dec: Decision, ids: list[int]) -> dict:
        """How many hops from the leader each member took part over."""
        return {"hops": {str(i): dec.hops[i] for i in ids}}

    def ask_outcome(self, outbox: Outbox, lock: Lock, round_id: RoundId) -> None:
        """Numbered, so that relays pass each on once."""
        lock.asked += 1
        outbox.broadcast(STATUS, round_id, n=lock.asked)

    def pass_on_status(self, outbox: Outbox, me: int, msg: RoundMessage, origin: int) -> None:
        """Pass the question on, once, up to ``max_hops`` hops from the robot asking."""
        key = (msg.round_id, origin, msg.n)
        if msg.n < 0 or key in self._passed:
            return
        self._passed.add(key)
        chain = [*(msg.path or (msg.src,)), me]
        if len(chain) - 1 < self.max_hops:
            outbox.rebroadcast(STATUS, msg.round_id, chain, n=msg.n)
