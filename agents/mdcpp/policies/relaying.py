"""Whether robots relay a round's messages for each other: ``algorithm.max_hops``.

:class:`OneHop` (``max_hops: 1``, and every pairwise exchange): a round is the trigger's direct
neighbourhood, nobody passes anything on. :class:`MultiHop` (``docs/protocol.md``, "Multi-hop
rounds"): a ``discover`` floods the free robots of the trigger's component, each passing it on
once up to ``max_hops`` hops, its ``here`` travelling back along the chain it came by; the
trigger listens while robots still answer; the discovery tree gives the routes of the round's
messages; a late outcome's ``status`` is numbered and passed on once by robots that do not know.
"""

from __future__ import annotations

from agents.mdcpp.protocol.messages import DISCOVER, HERE, STATUS, Outbox, RoundId, RoundMessage
from agents.mdcpp.protocol.rounds import Decision, Discovery, Lock


class OneHop:
    """No relays: every message of a round goes straight to its destination."""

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
    """Relays up to ``max_hops`` hops from the robot that sent a message first."""

    def __init__(self, max_hops: float) -> None:
        self.max_hops = max_hops
        self._seen: set[RoundId] = set()  # the discovers this robot has answered
        self._passed: set[tuple[RoundId, int, int]] = set()  # statuses passed on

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
        if len(chain) - 1 < self.max_hops:
            outbox.rebroadcast(DISCOVER, round_id, chain, **({"empty": True} if msg.empty else {}))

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
