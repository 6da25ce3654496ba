"""``algorithm.protocol: pairwise``: Algorithm 2 as the paper lists it (``docs/protocol.md``,
"Pairwise exchanges").

Each robot re-partitions with its neighbours one at a time. An exchange is a round of exactly
two neighbours: the one with the larger id sends its heap key and cells (``locked``) to the one
with the smaller id, which computes the pair's swap (:func:`pair_exchange`) and sends the
result back (``prepare``), under the same two-phase commit as any round (:mod:`leader`,
:mod:`member`): nothing changes hands before the verdict. A robot is in at most one exchange
at a time (it is locked, as a round member is), so two smallest-id robots never deal the same
cells: the paper's race between overlapping neighbourhoods cannot happen.

A robot whose cells an exchange changed is *unsettled* (the paper's ``stable_i`` false) and
goes on to exchange with each of its other neighbours, smallest id first; a robot that one
asks re-partitions with its own neighbours in turn if its cells change. A robot is settled once
every free neighbour that answered its ``discover`` has exchanged with it without a change since
its cells last changed; across a component the exchanges stop when every robot is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from agents.mdcpp.planning.capacity import capacity_shares
from agents.mdcpp.planning.ccvt_swap import random_deal, swap_pair
from agents.mdcpp.protocol.discovery import Trigger
from agents.mdcpp.protocol.leader import Leader
from agents.mdcpp.protocol.member import Member
from agents.mdcpp.protocol.messages import RoundId
from agents.mdcpp.protocol.rounds import Lock
from mdcpp_sim.api.grid import Cell, Grid, Point

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts


def pair_exchange(grid: Grid, pools: Sequence[frozenset[Cell]], keys: Sequence[Point],
                  alphas: Sequence[float], rng: np.random.Generator
                  ) -> tuple[list[list[Cell]], int]:
    """One pairwise exchange, computed by the smaller id (``pools``, ``keys``, ``alphas``: the
    two robots', smaller id first): Algorithm 2's swap of the pair's two heaps.

    If the pair's sizes are already their capacity shares of the pair's cells, the swap runs on
    the cells as they are (so a pair already stable keeps exactly its cells: no churn, which is
    what lets the exchanges stop); else the pair's cells are first dealt at random in capacity
    shares (one ``rng.permutation`` draw), as a round's are. One pairwise swap evaluation."""
    if len(pools) != 2:
        raise ValueError(f"a pairwise exchange has two robots, got {len(pools)}")
    a, b = pools
    if [len(a), len(b)] != capacity_shares(alphas, len(a) + len(b)):
        a, b = random_deal(a | b, alphas, rng)
    s = swap_pair(grid, a, b, keys[0], keys[1])
    return [s.cells_i, s.cells_j], 1


class Pairing(Trigger):
    """Starting pairwise exchanges: when short of cells (as any round), or unsettled."""

    def __init__(self, parts: Parts, leader: Leader, member: Member) -> None:
        super().__init__(parts, leader)
        self.settled_with: set[int] = set()  # neighbours an exchange left unchanged since
        self.unsettled = False  # an exchange changed this robot's cells: tell its neighbours
        member.after_finish = self._after_finish

    def wants_round(self) -> bool:
        """Short of cells, or unsettled."""
        return self.unsettled or super().wants_round()

    def end_discovery(self, round_id: RoundId) -> None:
        """The free neighbours have answered: exchange with the smallest id not settled with
        this robot (a robot short of cells: with any, if it is settled with all)."""
        d = self.rounds.discovery
        if d is None or d.round_id != round_id or d.called is not None:
            return
        short = super().wants_round()
        todo = d.responders - self.settled_with
        if not todo and short:
            todo = set(d.responders)
        if self.leader.member.nothing_to_deal():
            todo -= d.empty  # an exchange between two robots with nothing to deal moves nothing
        if not todo:
            if d.responders:  # every free neighbour is settled with this robot
                self.unsettled = False
            if short or not d.responders:
                self._failed(round_id)  # nobody to ask (or nothing to gain): back off
            else:
                self.rounds.in_reach = 1 + len(d.responders)
                self.rounds.discovery = None
            return
        partner = min(todo)
        self.hand_over(round_id, sorted((self.id, partner)), {})
        self.rounds.in_reach = 1 + len(d.responders)  # this robot's neighbourhood (seek)

    def _after_finish(self, round_id: RoundId, lock: Lock, share: list[Cell] | None) -> None:
        """A committed exchange: changed, this robot is settled with its partner only (and
        unsettled); unchanged, settled with one more neighbour."""
        if share is None:
            return
        if lock.leader != self.id:
            partner = lock.leader
        else:
            partner = next(m for m in self.rounds.decisions[round_id].shares if m != self.id)
        if set(share) != lock.swappable:
            self.settled_with = {partner}
            self.unsettled = True
        else:
            self.settled_with.add(partner)
