"""What one robot knows about rounds (Algorithm 2): the state the protocol's sides share.

Plain data; the behaviour is in :mod:`agents.mdcpp.protocol.discovery` (starting a round),
:mod:`agents.mdcpp.protocol.leader` (leading one) and :mod:`agents.mdcpp.protocol.member`
(taking part).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from agents.mdcpp.protocol.messages import RoundId
from mdcpp_sim.api.grid import Cell, Point


@dataclass
class Discovery:
    """A round this robot started: who answered its ``discover``, whom it called to lead."""

    round_id: RoundId
    responders: set[int] = field(default_factory=set)
    called: int | None = None  # the leader this robot handed the round to
    paths: dict[int, tuple[int, ...]] = field(default_factory=dict)  # multi-hop: me ... member
    heard: int = 0  # multi-hop: responders when the discovery window was last extended
    empty: set[int] = field(default_factory=set)  # responders with nothing a round could deal

    def tree(self) -> dict[int, int]:
        """Each robot reached (not the trigger) and its parent: the neighbour it first heard
        the ``discover`` from. Includes relays whose own ``here`` was lost (they relayed, so
        they were free)."""
        parent: dict[int, int] = {}
        for p in self.paths.values():
            for a, b in zip(p, p[1:], strict=False):
                parent.setdefault(b, a)
        for m in self.responders:
            parent.setdefault(m, self.round_id[0])
        return parent


def tree_path(parent: dict[int, int], a: int, b: int) -> list[int]:
    """The path from ``a`` to ``b`` in the tree given by ``parent`` (child -> parent): up from
    ``a`` to the lowest common ancestor, then down to ``b``; ``[a, b]`` if they are not in
    one tree."""
    up_a = [a]
    while up_a[-1] in parent:
        up_a.append(parent[up_a[-1]])
    up_b = [b]
    while up_b[-1] in parent:
        up_b.append(parent[up_b[-1]])
    on_b = {x: k for k, x in enumerate(up_b)}
    k = next((k for k, x in enumerate(up_a) if x in on_b), None)
    if k is None:  # not one tree (a stray call's): try the direct link
        return [a, b]
    return up_a[: k + 1] + up_b[: on_b[up_a[k]]][::-1]


@dataclass
class Lock:
    """This robot's part in one round: what it froze, where it was, what it was offered."""

    round_id: RoundId
    leader: int
    reserved: frozenset[Cell]
    swappable: frozenset[Cell]
    position: Point
    share: list[Cell] | None = None  # set once prepared
    hops: int = 1  # how many hops this robot's messages take to the leader
    asked: int = 0  # prepared, multi-hop: status messages sent so far
    prepared_at: float = 0.0  # when the share was offered (once prepared)
    route: list[Point] = field(default_factory=list)  # prepared: where to look for the outcome
    searching: bool = False  # the outcome is late: the robot is looking for someone who knows
    tombs: tuple[tuple[int, int, int, tuple[Cell, ...]], ...] = ()  # prepared: it reclaims


@dataclass
class Leading:
    """A round this robot leads, while it collects its members' ``locked`` answers."""

    round_id: RoundId
    members: list[int]
    replies: dict[int, tuple[Point, float, frozenset[Cell]]] = field(default_factory=dict)
    refused: set[int] = field(default_factory=set)
    hops: dict[int, int] = field(default_factory=dict)  # hops from the leader, per member
    claims: dict[int, tuple] = field(default_factory=dict)  # member -> (claims, views)

    def collected(self, me: int) -> bool:
        """Has every other member answered (``locked`` or ``busy``)?"""
        return all(m in self.replies or m in self.refused for m in self.members if m != me)


@dataclass
class Decision:
    """A round this robot leads, from the deal to the last member's ``done``."""

    shares: dict[int, list[Cell]]
    positions: dict[int, Point]
    hops: dict[int, int] = field(default_factory=dict)  # from the leader (0: the leader)
    verdict: str | None = None  # COMMIT or ABORT once concluded
    ready: set[int] = field(default_factory=set)
    confirmed: set[int] = field(default_factory=set)  # members that said done (or left)
    tries: int = 0
    owed: bool = False  # repeated for give_up_s, not all confirmed: the leader goes looking
    route: list[Point] = field(default_factory=list)  # owed: where it looks, in order
    arrived_at: float | None = None  # owed: when it reached its route's end
    reach: int = 1  # the most hops from the leader to a member: retries wait this many delays
    reclaimed: dict[int, tuple[int, int, list[Cell]]] = field(default_factory=dict)
    # failures: reclaim: robot presumed dead -> (its version, from, the cells this round deals)

    @property
    def tombs(self) -> list[list]:
        """The round's tombstones as a ``prepare`` carries them."""
        return [[r, v, s, [[i, j] for i, j in c]]
                for r, (v, s, c) in sorted(self.reclaimed.items())]

    def members(self) -> list[int]:
        return sorted(self.shares)

    def pending(self, me: int) -> list[int]:
        """The members (not ``me``, the leader) that have not confirmed the verdict."""
        return [m for m in self.members() if m != me and m not in self.confirmed]


@dataclass
class Rounds:
    """The robot's round state: at most one of discovering, leading and locked-as-a-member
    at a time (a leader is also locked, in its own round), and the rounds it has seen end."""

    in_reach: int  # robots in this robot's last neighbourhood
    discovery: Discovery | None = None
    leading: Leading | None = None
    lock: Lock | None = None
    decisions: dict[RoundId, Decision] = field(default_factory=dict)  # rounds it led
    outcomes: dict[RoundId, str] = field(default_factory=dict)  # verdicts it knows
    finished: set[RoundId] = field(default_factory=set)  # rounds it has left
    counter: int = 0  # rounds it has started

    def free(self) -> bool:
        """In no round at all: may answer ``discover`` and take a ``call``."""
        return self.lock is None and self.discovery is None and self.leading is None
