"""A run's state over time, rebuilt event by event from its trace (``trace.jsonl``).

The trace says everything a viewer needs: where each robot is going (``move``: a leg part),
which cell was covered when and by whom (``covered``), who owns which cells (the algorithm's
``partition`` events: each member's cells after it), which robots were lost (``failed``) and
which are moving to find work (``search_start`` .. ``search_end``): the kernel's events and the
platform's standard ones (:data:`mdcpp_sim.api.algorithm.STANDARD_EVENTS`).
:class:`Replay` folds those events, in trace order, into the state at the latest one; the MCAP
file, the live view (:mod:`mdcpp_sim.output.viz`) and anything else that shows a run read it
through here, from a finished run's file (:func:`read_trace`) or from the
kernel's trace sink as the run goes.

Ownership is what the trace says: a cell's owner is the member a ``partition`` event last gave
it to (the first partition also gives each robot its goal cell, the cell of its first leg).
Algorithms that write no partition events (sweeping) leave the owner unknown.

What the algorithm's own events mean for a viewer (a log line, a partition's name) its plugin
says (:func:`labeller`, :func:`log_line`); a run of an algorithm that is not installed here is
shown without them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mdcpp_sim.api.algorithm import PARTITION, SEARCH_END, SEARCH_START, AlgorithmSpec, EventKind
from mdcpp_sim.api.grid import Cell, Point
from mdcpp_sim.errors import InputError
from mdcpp_sim.output.run_folder import LINE_BASE_BYTES, LINE_BYTES_PER_CELL, MAX_SIDE, trace_lines
from mdcpp_sim.scenario import AlgorithmUnavailable, algorithm_spec

MAX_LINE = LINE_BASE_BYTES + LINE_BYTES_PER_CELL * MAX_SIDE**2
"""The longest trace line :func:`read_trace` reads (a partition of the largest grid)."""
IDLE, FAILED = "idle", "failed"
"""Modes besides a leg part's own (``transit``, ``detect``, ``interact``, ``paused``)."""


@dataclass(frozen=True)
class Motion:
    """One robot's latest leg part (a ``move`` event): from ``start`` at ``t0`` to ``end`` at
    ``until``, in a straight line at constant speed."""

    t0: float
    until: float
    mode: str
    start: Point
    end: Point

    def position(self, t: float) -> Point:
        """Where the robot is at ``t`` (held at the ends outside the part)."""
        span = self.until - self.t0
        s = 1.0 if span <= 0 else min(1.0, max(0.0, (t - self.t0) / span))
        return (self.start[0] + s * (self.end[0] - self.start[0]),
                self.start[1] + s * (self.end[1] - self.start[1]))

    def steps(self, k: int, step: float, t: float, inclusive: bool
              ) -> tuple[list[float], int | None]:
        """The times of the part's poses from its ``k``-th on (every ``step`` after ``t0``, and
        ``until``) before ``t`` (or up to it, ``inclusive``), and the next one's index (None
        once the pose at ``until`` is among them)."""
        times: list[float] = []
        at = min(self.t0 + k * step, self.until)
        while at < t or (inclusive and at == t):
            times.append(at)
            if at == self.until:
                return times, None
            k += 1
            at = min(self.t0 + k * step, self.until)
        return times, k


@dataclass(frozen=True)
class Moved:
    """A cell that a ``partition`` event gave to a new owner (``before`` None: unknown)."""

    cell: Cell
    before: int | None
    after: int


def _cell(c: Any) -> Cell:
    return (int(c[0]), int(c[1]))


def _point(p: Any) -> Point:
    return (float(p[0]), float(p[1]))


def _number(x: Any) -> float | None:
    """``x`` as a finite float, or None when it is not one (not a number, NaN, infinite, an
    integer no float holds): a field of an edited trace, never raised on."""
    if type(x) not in (int, float):
        return None
    try:
        f = float(x)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


class Replay:
    """Coverage, ownership and motion as of the last event applied.

    ``t`` is the simulated time of the latest event the kernel wrote (``move``, ``covered``,
    ``failed``): the clock to pace or stamp by, never moved back by an agent's own event."""

    KERNEL_EVENTS = ("move", "covered", "double_covered", "failed")

    def __init__(self) -> None:
        self.t = 0.0
        self.owner: dict[Cell, int] = {}
        self.covered_by: dict[Cell, int] = {}
        self.covered_at: dict[Cell, float] = {}
        self.motion: dict[int, Motion] = {}
        self.failed: dict[int, float] = {}
        self.searching: set[int] = set()  # robots moving to find work

    def time_of(self, event: dict[str, Any]) -> float:
        """The event's simulated time: its ``t`` if that is a number no earlier than the
        clock, else the clock (an agent's event cannot carry the view back or ahead of it)."""
        t = _number(event.get("t"))
        return self.t if t is None or t < self.t else t

    def apply(self, event: dict[str, Any]) -> list[Moved]:
        """Fold one trace event into the state; returns the cells a ``partition`` event gave to
        a new owner (empty for every other event)."""
        kind = event.get("type")
        if kind in self.KERNEL_EVENTS:
            self.t = self.time_of(event)
        if kind == "move":
            self.motion[int(event["robot"])] = Motion(
                self.t, float(event["until"]), str(event["mode"]), _point(event["from"]),
                _point(event["to"]))
        elif kind == "covered":
            cell = _cell(event["cell"])
            if cell not in self.covered_by:
                self.covered_by[cell] = int(event["robot"])
                self.covered_at[cell] = self.t
        elif kind == "failed":
            self.failed[int(event["robot"])] = self.t
        elif kind == SEARCH_START:
            self.searching.add(int(event["robot"]))
        elif kind == SEARCH_END:
            self.searching.discard(int(event["robot"]))
        elif kind == PARTITION:
            return self._partition(event)
        return []

    def _partition(self, event: dict[str, Any]) -> list[Moved]:
        shares = [(int(robot_id), _cell(c)) for robot_id, cells in event.get("cells", {}).items()
                  for c in cells]
        if event.get("initial"):
            shares += [(int(robot_id), _cell(g)) for robot_id, g in event.get("goals", {}).items()]
        moved = []
        for robot_id, cell in shares:
            before = self.owner.get(cell)
            if before != robot_id:
                self.owner[cell] = robot_id
                moved.append(Moved(cell, before, robot_id))
        return moved

    def position(self, robot: int, t: float, start: Point) -> Point:
        """Where ``robot`` is at ``t`` (``start`` before its first leg part)."""
        m = self.motion.get(robot)
        return start if m is None else m.position(t)

    def mode(self, robot: int, t: float) -> str:
        """``failed``, the current leg part's mode, or ``idle`` (no part under way at ``t``)."""
        if robot in self.failed:
            return FAILED
        m = self.motion.get(robot)
        return m.mode if m is not None and m.t0 <= t < m.until else IDLE


def read_trace(path: Path) -> Iterator[dict[str, Any]]:
    """The events of a ``trace.jsonl``, in order (blank lines skipped), as written: the run API
    reads its own trace so; an :class:`~mdcpp_sim.errors.InputError` names a line that is not
    JSON, or a file that cannot be read. The tools read a run folder, checked, through
    :func:`mdcpp_sim.output.run_folder.read_run_folder`."""
    for n, line in trace_lines(path, MAX_LINE):
        if isinstance(line, str):
            raise InputError(f"{path}:{n}: {line}")
        if not line.strip():
            continue
        try:
            yield json.loads(line.decode("utf-8"))
        except (ValueError, RecursionError) as e:
            why = e.msg if isinstance(e, json.JSONDecodeError) else type(e).__name__
            raise InputError(f"{path}:{n}: not a JSON trace event ({why})") from None


def _guarded(say: Callable[[dict[str, Any]], str | None], e: dict[str, Any]) -> str | None:
    """What a plugin's ``label`` or ``log`` makes of event ``e``: its text, or None when it
    fails on the event (its fields come from an agent, checked as plain JSON only, or from an
    edited trace): the event is shown without it."""
    try:
        text = say(e)
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, ArithmeticError):
        return None
    return text if isinstance(text, str) else None


def _installed(name: str) -> AlgorithmSpec | None:
    try:
        return algorithm_spec(name)
    except AlgorithmUnavailable:
        return None


def labeller(algorithm: str) -> Callable[[dict[str, Any]], str | None]:
    """What algorithm ``algorithm`` calls one of its events (None: it has no name for it, or
    the algorithm is not installed here)."""
    spec = _installed(algorithm)
    if spec is None:
        return lambda e: None
    return lambda e: _guarded(spec.label, e)


def start_line(title: str, cells: int, targets: int, robots: Iterable[int]) -> str:
    """The first log line of a run's views: what it is and what it has to cover."""
    return (f"{title}: {cells} cells, {targets} with targets, robots "
            f"{', '.join(map(str, robots))}")


def team_event_line(event: dict[str, Any], t: float) -> str | None:
    """A kernel's team event (``failed``, ``paused``, ``slowed``, ``joined``: docs/model.md,
    "Team events") as a viewer's log line, the same in ``/log`` and on the run page; None for
    any other event. Fields it cannot show (an edited trace) are left out, never raised on."""
    kind, robot = event.get("type"), event.get("robot")
    if kind == "failed":
        return f"robot {robot} failed at t={t:.1f} s: {event.get('reason', '')}"
    if kind == "paused":
        until = _number(event.get("until"))
        return f"robot {robot} paused at t={t:.1f} s" + (
            f" until t={until:.1f} s" if until is not None else "")
    if kind == "slowed":
        factor = _number(event.get("factor"))
        return f"robot {robot} slowed at t={t:.1f} s" + (
            f" (speeds x{factor:g})" if factor is not None else "")
    if kind == "joined":
        at = event.get("at")
        where = (f" at ({at[0]:.1f}, {at[1]:.1f})" if isinstance(at, list) and len(at) == 2
                 and all(_number(v) is not None for v in at) else "")
        return f"robot {robot} joined at t={t:.1f} s{where}"
    return None


TEAM_EVENTS = ("failed", "paused", "slowed", "joined")
"""The kernel's team events, in the order viewers list their kinds."""


class PartitionNamer:
    """What every view calls each ``partition`` event, given them in trace order: the first
    partition is ``first partition``; a later one is named as its algorithm's ``label`` names
    it, else ``re-partition K`` (K counting re-partitions from 1). The
    ``/log`` lines, the partition figures and the run page share it, so one event has one
    name everywhere."""

    def __init__(self, algorithm: str) -> None:
        self._label = labeller(algorithm)
        self.count = 0  # re-partitions named so far

    def __call__(self, event: dict[str, Any]) -> str:
        """The name of ``event``, the next ``partition`` event in trace order."""
        if event.get("initial"):
            return "first partition"
        self.count += 1
        return self._label(event) or f"re-partition {self.count}"


def cells_to_cover(moved: list[Moved]) -> dict[int, int]:
    """Each robot's share of a first partition (its cells and its goal cell: what it has to
    cover), from what :meth:`Replay.apply` returned for it, in robot order."""
    out: dict[int, int] = {}
    for mv in moved:
        out[mv.after] = out.get(mv.after, 0) + 1
    return dict(sorted(out.items()))


def log_line(algorithm: str) -> Callable[[dict[str, Any]], tuple[EventKind, str] | None]:
    """An algorithm's own event as a viewer's log line (its kind, and the text), or None: the
    algorithm logs no such event (or is not installed here)."""
    spec = _installed(algorithm)
    events = {} if spec is None else spec.events

    def line(e: dict[str, Any]) -> tuple[EventKind, str] | None:
        kind = events.get(str(e.get("type")))
        if kind is None or kind.log is None:
            return None
        text = _guarded(kind.log, e)
        return None if text is None else (kind, text)

    return line
