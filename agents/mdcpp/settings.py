"""MDCPP's knobs as the robot uses them, read once from its validated options.

The options, their defaults and bounds live in one place, :class:`agents.mdcpp.params.MdcppParams`;
this is what a robot derives from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from agents.mdcpp.params import MdcppParams


@dataclass(frozen=True)
class Settings:
    """What ``algorithm.*`` sets for an MDCPP robot."""

    n0: int  # start a round when fewer cells remain beyond the current leg's
    reserve: int  # path cells kept out of a round besides the current leg's
    give_up_s: float  # how long a leader repeats a verdict not yet confirmed
    prepare_tries: int  # how often a leader repeats ``prepare`` before it aborts
    backoff_max_s: float  # longest wait before retrying a round
    two_opt: bool  # ``tour: two_opt``: improve each path with 2-opt
    seek: bool  # ``idle: seek``: a robot with no cells moves towards other goals
    seek_hop_m: float  # how far one seeking move goes
    rendezvous: bool  # ``idle: rendezvous``: a robot with no cells goes to meet one with work
    rho_scale: float  # Lloyd's power weights: rho_k = rho_scale * alpha_k
    control: str  # ``event`` or ``periodic``
    control_hz: float | None  # the rate of ``periodic`` control
    max_hops: float  # how far a round's discover travels (1: no relaying; inf: unlimited)
    neighbour_memory_s: float | None  # relaying: pruned: how long one heard counts (None: flood)
    dense_neighbours: int  # relaying: pruned: recent neighbours below which a robot floods
    protocol: str  # ``pooled`` rounds over a component, or ``pairwise`` exchanges
    failures: str  # ``ignore`` (the paper's) or ``reclaim`` a presumed-dead robot's cells
    heartbeat_s: float  # how often a robot beacons (``alive``) when beacons are on
    presume_s: float  # silence before a teammate in reach may be presumed dead
    unreported_cells: float  # covers no teammate holds before a robot must be heard (reclaim)
    balance: str  # a round's capacities: by alpha (count) or by predicted finish
    balance_margin: float  # balance: predicted: standard deviations of a finish planned for
    trigger: str  # start rounds when short of cells (starve), or also on a gap
    trigger_gap_s: float  # trigger: predicted: a neighbour's finish this far off
    trigger_rearm_s: float  # ... fires again only once every gap fell below this
    trigger_interval_s: float  # ... and this long after its last such round
    eta_s: float  # trigger: predicted: how often a robot broadcasts its finish (eta)

    @property
    def predicts(self) -> bool:
        """Does the robot estimate its paces and predict its finish time (``balance`` or
        ``trigger``: ``predicted``)? See ``docs/algorithms.md``,
        "Balance by predicted finish time"."""
        return self.balance == "predicted" or self.trigger == "predicted"

    @property
    def pairwise(self) -> bool:
        """Are rounds Algorithm 2's literal two-robot exchanges (``protocol: pairwise``)?"""
        return self.protocol == "pairwise"

    @property
    def reclaim(self) -> bool:
        """Do robots take over the cells of a teammate they presume dead
        (``failures: reclaim``; ``docs/protocol.md``, "Failures")?"""
        return self.failures == "reclaim"

    @property
    def beacons(self) -> bool:
        """Do robots send ``alive`` beacons (:mod:`agents.mdcpp.policies.teammates`)? Off,
        nothing of the protocol changes. ``idle: rendezvous`` sends them too (what idle robots
        know of their teammates), without presuming anyone dead unless ``failures: reclaim``."""
        return self.reclaim or self.rendezvous

    @property
    def multihop(self) -> bool:
        """Do robots relay round messages for each other (``max_hops`` > 1, pooled rounds;
        a pairwise exchange is between neighbours, so it never needs a relay)?"""
        return self.max_hops > 1 and not self.pairwise

    @classmethod
    def from_params(cls, p: MdcppParams) -> Settings:
        """The settings of a robot with options ``p``."""
        return cls(
            n0=int(p.n0),
            reserve=int(p.reserve),
            give_up_s=float(p.give_up_s),
            prepare_tries=int(p.prepare_tries),
            backoff_max_s=float(p.backoff_max_s),
            two_opt=p.tour == "two_opt",
            seek=p.idle == "seek",
            seek_hop_m=float(p.seek_hop_m),
            rendezvous=p.idle == "rendezvous",
            rho_scale=float(p.rho_scale),
            control=str(p.control),
            control_hz=p.control_hz,
            max_hops=math.inf if p.max_hops == "unlimited" else int(p.max_hops),
            neighbour_memory_s=(float(p.neighbour_memory_s) if p.relaying == "pruned"
                                else None),
            dense_neighbours=int(p.dense_neighbours),
            protocol=str(p.protocol),
            failures=str(p.failures),
            heartbeat_s=float(p.heartbeat_s),
            presume_s=float(p.presume_s),
            unreported_cells=(math.inf if p.unreported_cells == "unlimited"
                              else int(p.unreported_cells)),
            balance=str(p.balance),
            balance_margin=float(p.balance_margin),
            trigger=str(p.trigger),
            trigger_gap_s=float(p.trigger_gap_s),
            trigger_rearm_s=float(p.trigger_rearm_s),
            trigger_interval_s=float(p.trigger_interval_s),
            eta_s=float(p.eta_s),
        )
