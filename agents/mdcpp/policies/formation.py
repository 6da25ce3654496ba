"""How a round is formed and dealt: ``algorithm.protocol`` (``docs/protocol.md``, "Pairwise
exchanges"; why ``pooled`` is the default: ``docs/algorithms.md``, "The protocols compared").

:class:`Pooled`: a round is the trigger's neighbourhood (or component, with multi-hop rounds);
the smallest id pools its members' cells, deals them and swaps every pair to a fixpoint.
:class:`Pairwise`: Algorithm 2 as the paper lists it, exchanges of two neighbours, the smaller
id computing the pair's swap, repeated until every robot is settled with its neighbours.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agents.mdcpp.policies.pairwise import Pairing, pair_exchange
from agents.mdcpp.protocol.discovery import Trigger
from agents.mdcpp.protocol.leader import Deal, pooled_deal
from agents.mdcpp.protocol.rounds import Rounds

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts
    from agents.mdcpp.protocol.leader import Leader
    from agents.mdcpp.protocol.member import Member


class Pooled:
    """``protocol: pooled``: rounds over a neighbourhood, dealt at its smallest id."""

    deal: Deal = staticmethod(pooled_deal)

    def joined(self, rounds: Rounds, members: list[int] | tuple[int, ...]) -> None:
        """The robot took part in a round of ``members``: its last neighbourhood."""
        rounds.in_reach = len(members)

    def starter(self, parts: Parts, leader: Leader, member: Member) -> Trigger:
        """Who starts this robot's rounds, answers ``discover`` and takes ``call``."""
        return Trigger(parts, leader)


class Pairwise(Pooled):
    """``protocol: pairwise``: exchanges of two neighbours."""

    deal: Deal = staticmethod(pair_exchange)

    def joined(self, rounds: Rounds, members: list[int] | tuple[int, ...]) -> None:
        """An exchange's two are not the neighbourhood: nothing to learn."""

    def starter(self, parts: Parts, leader: Leader, member: Member) -> Trigger:
        return Pairing(parts, leader, member)
