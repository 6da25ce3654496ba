"""MDCPP's figures in ``result.json`` (its ``algorithm`` section), from the run's trace events.

The kernel hands every event to :class:`MdcppReport` as it writes it (``docs/protocol.md``,
"Trace events"; the section's fields: ``docs/plugins.md``):

- ``rounds``, ``rounds_moving_cells``, ``cells_moved``: the committed rounds of Algorithm 2
  (``partition`` events but the first partition), those that gave at least one cell another
  owner, and the cells they gave another owner, counted against the kernel's ownership ledger
  at the moment each round commits (``docs/model.md``, "Rounds of Algorithm 2 in the record");
- per robot: ``locked_s`` and ``prepared_s``, the time from each ``lock`` to its ``unlock`` and
  the part of it from ``prepared`` on; ``swap_pairs``, the pairwise swap evaluations it computed
  (``swaps``); ``searching_s`` and ``searching_m``, the time and distance from each
  ``search_start`` to its ``search_end``; ``first_contact_s``, from its first ``out_of_work`` to
  the first ``contact`` after it (None: never ran out, or heard nobody with work afterwards);
- with ``failures: reclaim``: ``presumptions``, ``reclaimed`` and ``hand_backs``, from the
  ``presumed``, ``reclaimed`` and ``hand_back`` events.

Events come from the agents: a field of the wrong type is skipped, never raised on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from agents.mdcpp.params import MdcppParams
from mdcpp_sim.api.algorithm import RunView, round_record


@dataclass
class RoundTimes:
    """How long one robot was in rounds, from its ``lock``, ``prepared`` and ``unlock`` events:
    ``locked_s`` from each lock to its unlock, ``prepared_s`` the part of it from holding an
    offered share to the verdict; ``swap_pairs`` the pairwise swap evaluations it computed."""

    locked_s: float = 0.0
    prepared_s: float = 0.0
    swap_pairs: int = 0
    locked_at: float | None = None
    prepared_at: float | None = None

    def on_event(self, kind: str, t: float) -> None:
        if kind == "lock":
            self.locked_at, self.prepared_at = t, None
        elif kind == "prepared" and self.locked_at is not None:
            self.prepared_at = t
        elif kind == "unlock":
            self.close(t)

    def close(self, t: float) -> None:
        """The robot left its round at ``t`` (or the run ended with it still in one)."""
        if self.locked_at is not None:
            self.locked_s += t - self.locked_at
        if self.prepared_at is not None:
            self.prepared_s += t - self.prepared_at
        self.locked_at = self.prepared_at = None


@dataclass
class SearchTimes:
    """What one robot did while it had no work, from its ``out_of_work``, ``contact``,
    ``search_start`` and ``search_end`` events (module doc)."""

    searching_s: float = 0.0
    searching_m: float = 0.0
    first_contact_s: float | None = None
    out_at: float | None = None  # its first out_of_work, until the contact that follows it
    search_at: tuple[float, float] | None = None  # (time, distance) at the open search_start

    def on_event(self, kind: str, t: float, distance_m: float) -> None:
        """Robot event ``kind`` at ``t``, when the robot had driven ``distance_m`` in all."""
        if kind == "out_of_work":
            if self.out_at is None and self.first_contact_s is None:
                self.out_at = t
        elif kind == "contact":
            if self.out_at is not None:
                self.first_contact_s, self.out_at = t - self.out_at, None
        elif kind == "search_start":
            if self.search_at is None:
                self.search_at = (t, distance_m)
        elif kind == "search_end":
            self.close(t, distance_m)

    def close(self, t: float, distance_m: float) -> None:
        """The search under way ends at ``t`` (or the run ended with it going on)."""
        if self.search_at is not None:
            self.searching_s += t - self.search_at[0]
            self.searching_m += distance_m - self.search_at[1]
            self.search_at = None


ROUND_EVENTS = ("lock", "prepared", "unlock")
SEARCH_EVENTS = ("out_of_work", "contact", "search_start", "search_end")
FAILURE_EVENTS = ("presumed", "reclaimed", "hand_back")


def _int(x: Any) -> bool:
    return type(x) is int


def _number(x: Any) -> bool:
    return type(x) in (int, float) and math.isfinite(x)


class MdcppReport:
    """The ``algorithm`` section of an MDCPP run's ``result.json`` (module doc)."""

    def __init__(self, params: MdcppParams) -> None:
        self.reclaim = params.failures == "reclaim"
        self.rounds = 0
        self.rounds_moving_cells = 0
        self.cells_moved = 0
        self.round_times: dict[int, RoundTimes] = {}  # by robot, once it was in a round
        self.search_times: dict[int, SearchTimes] = {}  # by robot, once it ran out of work
        self.presumptions: list[dict[str, Any]] = []
        self.reclaimed: list[dict[str, Any]] = []
        self.hand_backs: list[dict[str, Any]] = []

    def event(self, event: Mapping[str, Any], run: RunView) -> None:
        kind, robot, t = event["type"], event.get("robot"), event.get("t")
        if kind == "partition":
            if not event.get("initial"):
                self._round(event, run)
        elif kind in ROUND_EVENTS and _int(robot) and _number(t):
            self.round_times.setdefault(robot, RoundTimes()).on_event(kind, t)
        elif kind == "swaps" and _int(robot) and _int(event.get("pairs")):
            self.round_times.setdefault(robot, RoundTimes()).swap_pairs += event["pairs"]
        elif kind in SEARCH_EVENTS and _int(robot) and robot in run.robots:
            self.search_times.setdefault(robot, SearchTimes()).on_event(
                kind, run.now, run.distance_m(robot))
        elif kind in FAILURE_EVENTS:
            self._failure_record(event)

    def _round(self, event: Mapping[str, Any], run: RunView) -> None:
        """A committed round: the cells it gives another owner than the ledger's (the kernel
        checked the shape of ``cells`` before)."""
        moved = sum(1 for member, cells in event.get("cells", {}).items() for c in cells
                    if run.owners((int(c[0]), int(c[1]))) != {int(member)})
        self.rounds += 1
        self.rounds_moving_cells += moved > 0
        self.cells_moved += moved

    def _failure_record(self, e: Mapping[str, Any]) -> None:
        """A ``presumed``, ``reclaimed`` or ``hand_back`` event as a record (the agent's fields,
        by the names ``result.json`` uses)."""
        kind, t, by = e["type"], e.get("t"), e.get("robot")
        if kind == "presumed":
            evidence = {k: e.get(k) for k in ("last_heard_t", "last_position", "at", "distance",
                                              "farthest", "reach", "pings")}
            if e.get("alone"):  # presumed beyond its reach, alone on the evidence it had
                evidence["alone"] = True
            self.presumptions.append({"t": t, "by": by, "robot": e.get("dead"),
                                      "version": e.get("version"), "stage": e.get("stage"),
                                      "evidence": evidence})
        elif kind == "reclaimed":
            self.reclaimed.append({"t": t, "leader": by, "robot": e.get("dead"),
                                   "version": e.get("version"), "from": e.get("start"),
                                   "round": e.get("rid"), "cells": e.get("cells")})
        else:
            self.hand_backs.append({"t": t, "robot": by, "version": e.get("version"),
                                    "cells": e.get("cells")})

    def result(self, run: RunView) -> dict[str, Any]:
        end = run.now
        for times in self.round_times.values():
            times.close(end)  # still in a round at the end: count it up to the end
        for robot, search in self.search_times.items():
            search.close(end, run.distance_m(robot))  # still searching at the end
        robots = []
        for robot in run.robots:
            times = self.round_times.get(robot, RoundTimes())
            search = self.search_times.get(robot, SearchTimes())
            robots.append({
                "id": robot,
                "locked_s": round_record(times.locked_s),
                "prepared_s": round_record(times.prepared_s),
                "swap_pairs": times.swap_pairs,
                "searching_s": round_record(search.searching_s),
                "searching_m": round_record(search.searching_m),
                "first_contact_s": round_record(search.first_contact_s),
            })
        return {
            "rounds": self.rounds,
            "rounds_moving_cells": self.rounds_moving_cells,
            "cells_moved": self.cells_moved,
            "robots": robots,
            **({"presumptions": self.presumptions, "reclaimed": self.reclaimed,
                "hand_backs": self.hand_backs} if self.reclaim else {}),
        }
