"""MDCPP as a plugin of mdcpp-sim: its spec, registered under the ``mdcpp_sim.algorithms``
entry points (``pyproject.toml``) as any third party's algorithm would be.

Light on purpose: the registry imports this module when a scenario names ``mdcpp``; the
robot's class (:class:`agents.mdcpp.agent.MdcppAgent`) is imported only where an agent runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.mdcpp.params import MdcppParams
from agents.mdcpp.report import MdcppReport
from mdcpp_sim.api.algorithm import AlgorithmSpec, Column, EventKind, OnFailure


def _round_id(e: Mapping[str, Any]) -> str:
    """A round as every view names it: ``round T.N`` for the trace's ``rid`` ``[T, N]``, the
    N-th round robot T triggered (docs/records.md, "Names")."""
    round_id = e.get("rid")
    return (f"round {round_id[0]}.{round_id[1]}"
            if isinstance(round_id, list) and len(round_id) == 2 else "round")


def _round_name(e: Mapping[str, Any]) -> str:
    return _round_id(e) + (f", leader {e['leader']}" if "leader" in e else "")


def _cells(e: Mapping[str, Any]) -> int:
    cells = e.get("cells")
    return len(cells) if isinstance(cells, list) else 0


def _on_failure(params: MdcppParams) -> OnFailure:
    return OnFailure.TAKE_OVER if params.failures == "reclaim" else OnFailure.ORPHAN


EVENTS = {
    "partition": EventKind(
        "the first partition (initial, goals, start) and each committed round: rid, leader, "
        "members, positions (heap keys), cells (each member's swappable cells after it); with "
        "max_hops > 1 also hops", label=_round_name),
    "lock": EventKind("the robot froze its swappable cells for round rid, led by leader "
                      "(with max_hops > 1: hops to it)"),
    "unlock": EventKind("the robot left round rid (how: commit, abort, alone, left)"),
    "prepared": EventKind("the robot holds its share of round rid until its unlock"),
    "search": EventKind("a prepared member looks for a late outcome (rid, leader, at, route)"),
    "owe": EventKind("a leader goes looking for members that have not confirmed its verdict "
                     "(rid, members, route)"),
    "swaps": EventKind("the leader of round rid evaluated pairs pairwise swaps"),
    "nothing_to_deal": EventKind("a trigger held no round: nobody it reached had anything to "
                                 "deal (rid, members)"),
    "gap": EventKind("trigger: predicted: the robot starts a round, predicting it is done ahead "
                     "seconds before a neighbour"),
    "malformed": EventKind("the robot dropped a message that is not of this protocol (src, "
                           "kind, why)"),
    "out_of_work": EventKind("the robot has no cells left"),
    "contact": EventKind("the robot, out of work, heard of work (via: alive or round; src)"),
    "search_start": EventKind("the robot starts moving to find work (mode: seek, rendezvous)"),
    "search_end": EventKind("the robot stops moving to find work (why: cells, waits, nobody)"),
    "presumed": EventKind(
        "failures: reclaim: the robot presumed teammate dead dead (version, stage, cells, and "
        "the evidence: last_heard_t, last_position, at, distance, farthest, reach, pings, and "
        "alone: true when the teammate could be beyond reach)",
        level="warning",
        log=lambda e: (f"robot {e.get('robot')} presumed robot {e.get('dead')} dead (silent "
                       f"since t={e.get('last_heard_t', 0):.1f} s, {e.get('pings')} pings "
                       f"unanswered)")),
    "unpresumed": EventKind("failures: reclaim: a teammate presumed dead was heard before its "
                            "cells were reclaimed (dead, version)"),
    "reclaimed": EventKind(
        "failures: reclaim: round rid took over robot dead's cells (version, start, cells)",
        log=lambda e: (f"{_round_id(e)} reclaimed {_cells(e)} cells of robot "
                       f"{e.get('dead')}")),
    "hand_back": EventKind(
        "failures: reclaim: the robot learnt it was presumed dead and dropped the reclaimed "
        "cells it still owned (version, start, cells)",
        log=lambda e: (f"robot {e.get('robot')} learnt it was presumed dead and handed back "
                       f"{_cells(e)} cells")),
    "yielded": EventKind("failures: reclaim: the robot dropped cells a teammate covered or is "
                         "covering (to, cells)"),
}
"""Every trace event kind an MDCPP robot writes (``docs/protocol.md``, "Trace events")."""


def _event_rates(params: MdcppParams, robots: int) -> tuple[float, float]:
    """One robot's periodic events per simulated second (the run budget): control ticks, and
    the beacons and finish broadcasts it hears from each teammate while it works; besides
    these, while it waits, a retried round about every backoff_max_s / 2 that each teammate
    hears and answers."""
    busy = params.control_hz or 0.0
    if params.failures == "reclaim" or params.idle == "rendezvous":
        busy += robots / params.heartbeat_s
    if params.trigger == "predicted":
        busy += robots / params.eta_s
    return busy, busy + 2 * robots / (params.backoff_max_s / 2)


SPEC = AlgorithmSpec(
    name="mdcpp",
    summary="the paper's MDCPP: Lloyd goals, a capacity-constrained Voronoi partition, and "
            "re-partitioning rounds over the radio when a robot runs short of cells",
    params=MdcppParams,
    agent="agents.mdcpp.agent:MdcppAgent",
    events=EVENTS,
    reporter=MdcppReport,
    columns=(
        Column("rounds", lambda s: s["rounds"]),
        Column("rounds_moving_cells", lambda s: s["rounds_moving_cells"]),
        Column("cells_moved", lambda s: s["cells_moved"]),
        Column("swap_pairs", lambda s: sum(r["swap_pairs"] for r in s["robots"])),
    ),
    on_failure=_on_failure,
    failure_hint="set algorithm.failures: reclaim",
    event_rates=_event_rates,
    docs="docs/protocol.md",
    colour="#1f77b4",
)
