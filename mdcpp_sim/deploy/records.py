"""The typed records of the step protocol: a host's inputs and an agent's commands.

The kernel tells a due host what happened to its body and which copies are due (its
*inputs*: :class:`PartStarted`, :class:`Covered`, :class:`Moved`, :class:`Deliver`); the host
answers with its agent's *commands* (:class:`Cover`, :class:`Move`, :class:`Owned`,
:class:`Trace`). In one process they pass as these objects; between processes each travels as
the list its :meth:`wire` makes (``docs/agents.md``, "The wire"), and :func:`read_input` and
:func:`read_command` turn a list from the network back into its record, or ``None`` if it is
not one, so nothing of the wrong shape gets further.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from mdcpp_sim.api.grid import Cell, Point, is_point
from mdcpp_sim.api.motion import LegPart

# --- inputs: kernel -> host ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class PartStarted:
    """The body started leg part ``part`` at ``t0``; the host mirrors it to interpolate the
    position."""

    KIND: ClassVar[str] = "part"

    part: LegPart
    t0: float

    @property
    def ends_at(self) -> float:
        """When the part's timeout fires (the kernel ends a leg at its last part's)."""
        return self.t0 + self.part.duration

    def wire(self) -> list[Any]:
        p = self.part
        return [self.KIND, p.mode, list(p.start), list(p.end), p.speed, p.duration, self.t0]


@dataclass(frozen=True, slots=True)
class Covered:
    """The body covered ``cell`` at ``t``, the leg the agent's pending ``cover`` asked for;
    ``targets``: whether the cell held targets."""

    KIND: ClassVar[str] = "covered"

    cell: Cell
    targets: bool
    t: float

    def wire(self) -> list[Any]:
        return [self.KIND, self.cell[0], self.cell[1], self.targets, self.t]


@dataclass(frozen=True, slots=True)
class Moved:
    """The body ended the agent's pending ``move`` at ``t``."""

    KIND: ClassVar[str] = "moved"

    t: float

    def wire(self) -> list[Any]:
        return [self.KIND, self.t]


@dataclass(frozen=True, slots=True)
class Deliver:
    """The copies due now, as ``(src, seq)`` in the router's order."""

    KIND: ClassVar[str] = "deliver"

    copies: tuple[tuple[int, int], ...]

    def wire(self) -> list[Any]:
        return [self.KIND, [list(c) for c in self.copies]]


Input = PartStarted | Covered | Moved | Deliver
"""What the kernel tells a host in a step."""


# --- commands: agent -> kernel ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Cover:
    """Drive to ``cell`` and cover it (a leg)."""

    KIND: ClassVar[str] = "cover"

    cell: Cell

    def wire(self) -> list[Any]:
        return [self.KIND, self.cell[0], self.cell[1]]


@dataclass(frozen=True, slots=True)
class Move:
    """Drive to ``point`` without sensing."""

    KIND: ClassVar[str] = "move"

    point: Point

    def wire(self) -> list[Any]:
        return [self.KIND, self.point[0], self.point[1]]


@dataclass(frozen=True, slots=True)
class Owned:
    """What changed in the agent's claim since its last: cells ``added`` and ``released``,
    each in (i, j) order."""

    KIND: ClassVar[str] = "owned"

    added: tuple[Cell, ...]
    released: tuple[Cell, ...]

    def wire(self) -> list[Any]:
        return [self.KIND, [list(c) for c in self.added], [list(c) for c in self.released]]


@dataclass(frozen=True, slots=True)
class Trace:
    """An agent's trace event of ``type`` with its ``fields``."""

    KIND: ClassVar[str] = "trace"

    type: str
    fields: dict[str, Any]

    def wire(self) -> list[Any]:
        return [self.KIND, self.type, self.fields]


Command = Cover | Move | Owned | Trace
"""What an agent asks of the kernel in a step's report."""


# --- from the wire -------------------------------------------------------------------------


def is_int(x: object) -> bool:
    """An int, not a bool."""
    return isinstance(x, int) and not isinstance(x, bool)


def is_num(x: object) -> bool:
    """An int or a float, not a bool."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def is_time(x: object) -> bool:
    """A finite number >= 0."""
    return is_num(x) and math.isfinite(x) and x >= 0  # type: ignore[arg-type, operator]


def _is_cell(c: object) -> bool:
    return isinstance(c, list) and len(c) == 2 and all(is_int(v) for v in c)


def read_input(item: object) -> Input | None:
    """The input ``item`` carries on the wire, or None if it has no input's shape."""
    if not (isinstance(item, list) and item and isinstance(item[0], str)):
        return None
    kind, args = item[0], item[1:]
    if kind == PartStarted.KIND and len(args) == 6:
        mode, start, end, speed, duration, t0 = args
        if (isinstance(mode, str) and is_point(start) and is_point(end)
                and is_num(speed) and math.isfinite(speed) and speed >= 0
                and is_time(duration) and is_time(t0)):
            return PartStarted(LegPart(mode, (start[0], start[1]), (end[0], end[1]), speed,
                                       duration), t0)
    elif kind == Covered.KIND and len(args) == 4:
        i, j, targets, t = args
        if is_int(i) and is_int(j) and isinstance(targets, bool) and is_time(t):
            return Covered((i, j), targets, t)
    elif kind == Moved.KIND and len(args) == 1 and is_time(args[0]):
        return Moved(args[0])
    elif kind == Deliver.KIND and len(args) == 1 and isinstance(args[0], list) and all(
            isinstance(c, list) and len(c) == 2 and all(is_int(v) and v >= 0 for v in c)
            for c in args[0]):
        return Deliver(tuple((c[0], c[1]) for c in args[0]))
    return None


def read_command(cmd: object) -> Command | None:
    """The command ``cmd`` carries on the wire, or None if it has no command's shape."""
    if not (isinstance(cmd, list) and cmd and isinstance(cmd[0], str)):
        return None
    kind, args = cmd[0], cmd[1:]
    if kind == Cover.KIND and len(args) == 2 and all(is_int(v) for v in args):
        return Cover((args[0], args[1]))
    if kind == Move.KIND and len(args) == 2 and all(is_num(v) and math.isfinite(v) for v in args):
        return Move((args[0], args[1]))
    if kind == Owned.KIND and len(args) == 2 and all(
            isinstance(a, list) and all(map(_is_cell, a)) for a in args):
        return Owned(tuple((c[0], c[1]) for c in args[0]), tuple((c[0], c[1]) for c in args[1]))
    if (kind == Trace.KIND and len(args) == 2 and isinstance(args[0], str)
            and isinstance(args[1], dict) and all(isinstance(k, str) for k in args[1])):
        return Trace(args[0], args[1])
    return None
