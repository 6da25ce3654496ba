"""How a round's cells are shared among its members: ``algorithm.balance``.

``count`` (:class:`CountShares`, the paper's): in proportion to the members' alphas (largest
remainder). ``predicted`` (:class:`PredictedShares`, ``docs/algorithms.md``, "Balance by
predicted finish time"): so that the members' predicted finish times come out as equal as whole
cells allow, from each member's online estimates, which its ``locked`` carries
(``docs/protocol.md``, "Predicted finish times"). The swaps run unchanged inside the shares.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from agents.mdcpp.planning.capacity import predicted_shares
from agents.mdcpp.planning.estimates import Estimate

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts


class CountShares:
    """``balance: count``: capacities by alpha."""

    def locked_fields(self) -> dict:
        """What a member's ``locked`` carries for the leader's deal besides its cells."""
        return {}

    def capacities(self, ids: list[int], offers: dict, estimates: dict) -> dict:
        """The deal's keyword arguments for members ``ids`` (none: by alpha)."""
        return {}


class PredictedShares(CountShares):
    """``balance: predicted``: capacities by the members' predicted finish times."""

    def __init__(self, parts: Parts, estimate: Callable[[], dict]) -> None:
        """``estimate`` gives this robot's predictions as ``locked`` carries them."""
        self.parts, self.estimate = parts, estimate

    def locked_fields(self) -> dict:
        return {"estimate": self.estimate()}

    def capacities(self, ids: list[int], offers: dict, estimates: dict) -> dict:
        """The members' capacities from their estimates (``estimates``, as their ``locked``
        carried them; the leader's own as of now): :func:`predicted_capacities`."""
        ctx, me = self.parts.ctx, self.parts.id
        estimates[me] = Estimate(**_fields(self.estimate()))
        priors = []
        for i in ids:
            spec = ctx.task.spec(i)
            priors.append(Estimate(ctx.clock.now, ctx.clock.now,
                                   (1 / spec.v_max, 1 / spec.v_det, 1 / spec.v_int), 0.5))
        return {"shares": predicted_capacities(ctx.clock.now, ctx.task.grid.cell / 2,
                                               [len(offers[i][2]) for i in ids],
                                               [estimates.get(i) for i in ids], priors,
                                               self.parts.settings.balance_margin)}


def predicted_capacities(now: float, half_cell: float, pooled: Sequence[int],
                         estimates: Sequence[Estimate | None], priors: Sequence[Estimate],
                         margin: float) -> list[int]:
    """``balance: predicted``: each member's capacity of the ``sum(pooled)`` cells dealt, so
    that the members' predicted finish times come out as equal as whole cells allow
    (``docs/algorithms.md``, "Balance by predicted finish time"). A member ``k`` that sent no
    (or a malformed) estimate counts at ``priors[k]``: its mean speeds, done with what it keeps
    now. Every pooled cell holds targets with the pool's expected share, the members'
    estimates weighted by the cells each pooled; member ``k`` then takes
    ``half_cell * (pace_T + (1 - share) pace_D + share pace_I)`` a cell (a side-neighbour leg),
    after ``max(now, kept_k)``, give or take ``half_cell |pace_I - pace_D| sqrt(share (1 -
    share))`` (whether the cell holds targets), of which it plans for ``margin`` standard
    deviations of its cells' sum."""
    est = [e if e is not None else p for e, p in zip(estimates, priors, strict=True)]
    n = sum(pooled)
    share = (sum(m * e.targets for m, e in zip(pooled, est, strict=True)) / n if n
             else sum(e.targets for e in est) / len(est))
    spread = margin * half_cell * math.sqrt(share * (1 - share))
    return predicted_shares([max(now, e.kept) for e in est],
                            [e.per_cell_s(half_cell, share) for e in est], n,
                            [spread * abs(e.paces[2] - e.paces[1]) for e in est])


def _fields(wire: dict) -> dict:
    """An ``estimate`` as :func:`agents.mdcpp.planning.estimates.Estimates.wire` writes it, as
    :class:`Estimate`'s fields."""
    return {**wire, "paces": tuple(wire["paces"])}
