"""The small interfaces through which robot logic reaches the world.

An agent (see the ``agents`` package) is constructed with a :class:`RobotContext` and exposes
``run()``, a generator that the kernel runs as a SimPy process. It yields only events obtained
from these interfaces:

- :class:`Clock`: simulated time, timeouts, and combinations of events;
- :class:`Body`: the robot's own position and its two physical acts, covering a cell and
  moving to a point;
- :class:`Radio`: messages to and from other robots, over the bus (never direct calls);
- :class:`Telemetry`: what the robot reports about itself for the kernel's records (the cells
  it claims to own, trace events). Telemetry is not communication: other robots never see it.

Agents import nothing from ``mdcpp_sim`` outside :mod:`mdcpp_sim.api` (this module, geometry,
leg parts, random streams), so that the same agent runs in the kernel's process or in a process
of its own: either way these interfaces are the agent host's proxies
(:mod:`mdcpp_sim.deploy.agent_host`), and the kernel's bodies carry out what they ask.
"""

from __future__ import annotations

from collections.abc import Generator, Iterable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.params import AlgorithmParams

# A SimPy event (or a proxy with the same behaviour); typed loosely so agents need not import simpy.
Event = Any
AgentProcess = Generator[Event, Any, Any]


@dataclass(frozen=True)
class RobotSpec:
    """A robot's capability and mean speeds (docs/model.md, "Motion and its cost"), where it
    starts (``robots.team[k].start``, else ``robots.start``; a joiner: its join's ``start``),
    and when it joins the team (0: it is in the offline team; docs/model.md, "Team events")."""

    id: int
    alpha: float
    v_max: float
    v_det: float
    v_int: float
    start: Point = (0.0, 0.0)
    joins_at: float = 0.0


@dataclass(frozen=True)
class TaskInfo:
    """What every robot knows before the run starts."""

    grid: Grid
    team: tuple[RobotSpec, ...]
    start: Point  # robots.start: where the robots without a start of their own begin
    params: AlgorithmParams  # the scenario's algorithm section, as its plugin's model
    seed: int = 0  # the mission's seed, shared by every robot (to plan alike before they move)

    @property
    def algorithm(self) -> str:
        """The algorithm's name."""
        return self.params.name

    @property
    def offline_team(self) -> tuple[RobotSpec, ...]:
        """The robots in the team from t = 0, among whom the offline partition is made; a robot
        that joins later (``joins_at`` > 0) obtains cells through the protocol."""
        return tuple(s for s in self.team if s.joins_at == 0)

    def spec(self, robot_id: int) -> RobotSpec:
        for s in self.team:
            if s.id == robot_id:
                return s
        raise KeyError(robot_id)


@dataclass(frozen=True)
class CoverResult:
    """What a robot learns when the in-cell part of a leg ends."""

    cell: Cell
    targets: bool  # the cell held targets (the robot interacted with them)
    t: float  # simulated time at which the cell became covered


@dataclass(frozen=True)
class Message:
    """A message as delivered to a robot."""

    src: int
    dst: int | None  # None for a broadcast
    seq: int
    sent_at: float
    kind: str
    body: Any


class Clock(Protocol):
    """Simulated time, in seconds."""

    @property
    def now(self) -> float: ...

    def timeout(self, delay: float) -> Event:
        """An event that fires ``delay`` seconds from now."""

    def event(self) -> Event:
        """A fresh event the agent may succeed itself."""

    def any_of(self, events: Iterable[Event]) -> Event:
        """An event that fires when the first of ``events`` does."""


class Body(Protocol):
    """The robot's own body."""

    @property
    def id(self) -> int: ...

    @property
    def spec(self) -> RobotSpec: ...

    def position(self) -> Point:
        """Where the robot is now (interpolated while it moves)."""

    def cover(self, cell: Cell) -> Event:
        """Drive a leg to ``cell``'s centroid and sense it (docs/model.md, "Motion and its cost").

        The event's value is a :class:`CoverResult`. A body runs one leg at a time; a leg once
        started is never abandoned.
        """

    def move_to(self, point: Point) -> Event:
        """Drive straight (on a map: along a shortest free path) to ``point`` at ``v_max``
        without sensing (repositioning; nothing is covered). Like a leg, it runs alone and is
        never abandoned; the event's value is the arrival time."""


def check_cover(grid: Grid, robot: int, cell: Cell, busy: bool) -> None:
    """The rules of :meth:`Body.cover`: one leg at a time, a cell of the grid.

    Checked by the agent's host, so that the agent gets the error where it made the call, and
    again by the kernel's body, because the commands of a host in another process are not
    trusted."""
    _check_idle(robot, f"cover({cell})", busy)
    if not grid.contains(cell):
        raise ValueError(f"robot {robot}: cell {cell} is outside the grid")
    if grid.blocked and cell in grid.blocked:
        raise ValueError(f"robot {robot}: cell {cell} is blocked (an obstacle)")


def check_move_to(grid: Grid, robot: int, point: Point, busy: bool) -> None:
    """The rules of :meth:`Body.move_to`: one leg at a time, a point of E0 (checked on both sides,
    as :func:`check_cover` is)."""
    _check_idle(robot, f"move_to({point})", busy)
    if not grid.contains_point(point):
        raise ValueError(f"robot {robot}: point {point} is outside E0")
    if grid.blocked and not grid.free_point(point):
        raise ValueError(f"robot {robot}: point {point} is inside a blocked cell")


def _check_idle(robot: int, call: str, busy: bool) -> None:
    if busy:
        raise RuntimeError(f"robot {robot}: {call} while a leg is in progress")


class Radio(Protocol):
    """The robot's radio. Delivery is decided by the router (range, latency, loss)."""

    def send(self, dst: int, kind: str, body: Any) -> None:
        """Send one message to robot ``dst``."""

    def broadcast(self, kind: str, body: Any) -> None:
        """Send one message to every robot that can hear it."""

    def receive(self) -> Event:
        """An event whose value is the next delivered :class:`Message`."""


class Telemetry(Protocol):
    """Reports for the kernel's records; never seen by other robots."""

    def owned(self, cells: Iterable[Cell]) -> None:
        """The robot's set of owned uncovered cells is now ``cells`` (checked for safety).

        A cell the robot covers leaves its claim by itself: there is no need to report it."""

    def trace(self, type: str, **fields: Any) -> None:
        """Append an event to the run's trace (``t`` and ``robot`` are added)."""


@dataclass
class RobotContext:
    """Everything an agent is given: its view of the task and its interfaces to the world."""

    task: TaskInfo
    body: Body
    clock: Clock
    radio: Radio
    telemetry: Telemetry
    rng: np.random.Generator  # the agent's own random stream (e.g. random deals)

