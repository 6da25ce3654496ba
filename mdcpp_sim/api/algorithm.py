"""An algorithm as a plugin: everything the platform needs to know of it, in one spec.

An algorithm is a package of its own that registers one :class:`AlgorithmSpec` under the
Python entry point group :data:`ENTRY_POINTS` (``docs/plugins.md``)::

    [project.entry-points."mdcpp_sim.algorithms"]
    static = "static_partition:SPEC"

The two algorithms that ship with mdcpp-sim, ``sweeping`` and ``mdcpp`` (the ``agents``
package), register the same way in mdcpp-sim's own ``pyproject.toml``. The kernel, the
scenario schema, the records, the studies and the command line name no algorithm: they ask the
registry (:mod:`mdcpp_sim.scenario.algorithms`) for the spec that ``algorithm.name`` names and
use only what it says here:

- ``params``: the model of the ``algorithm`` section (its options, their defaults and bounds,
  the combinations that make no sense), an :class:`~mdcpp_sim.api.params.AlgorithmParams`;
- ``agent``: the robot's class, ``"module:Class"``, constructed with a
  :class:`~mdcpp_sim.api.robot.RobotContext` (imported only where an agent runs);
- ``events``: the trace event kinds its agents write (:class:`EventKind`), with a line for a
  viewer's log where one helps;
- ``reporter``: what it adds to ``result.json`` (the ``algorithm`` section), computed from the
  run's trace events as the kernel writes them (:class:`Reporter`), and the figures of it that
  a study keeps per run (``columns``);
- ``on_failure``: what becomes of a failed robot's cells (:class:`OnFailure`);
- ``event_rates``: the periodic events its robots make (for the run budget).

Besides its own kinds, an agent may write the platform's :data:`STANDARD_EVENTS`, which the
kernel and every viewer understand.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol

from mdcpp_sim.api.grid import Cell
from mdcpp_sim.api.params import AlgorithmParams

ENTRY_POINTS = "mdcpp_sim.algorithms"
"""The entry point group under which algorithms register their :class:`AlgorithmSpec`."""

PARTITION = "partition"
"""A standard trace event: an assignment of cells decided at once, ``members`` (robot ids) and
``cells`` (robot id, as a string -> ``[[i, j], ...]``: what each member owns after it), with
optional ``initial`` (``true``: the first partition, before the robots move; its ``goals``,
robot id -> ``[i, j]``, are the first cells they drive to) and ``positions``. The report page
and ``run.mcap`` replay ownership from these events; the partition figures draw one each."""

SEARCH_START, SEARCH_END = "search_start", "search_end"
"""Standard trace events: a robot starts moving to find work (``mode``: how), and stops
(``why``). Viewers mark the robot while it searches."""

PLAN = "plan"
"""A standard trace event: the robot's path is now ``cells`` (``[[i, j], ...]``, in the order it
will cover them), from ``start`` (``[x, y]``: where the leg under way ends, or where the robot is).
Written when the path changes; the ROS 2 views publish it as the robot's ``plan``."""

STANDARD_EVENTS = (PARTITION, SEARCH_START, SEARCH_END, PLAN)
"""The trace event kinds of the platform that an agent may write."""


class OnFailure(Enum):
    """What becomes of a failed robot's uncovered cells (``docs/model.md``, "Team events")."""

    ORPHAN = "orphan"
    """Nobody owns them: if it leaves any, the run stops there, incomplete."""
    TAKE_OVER = "take_over"
    """They stay the failed robot's (its claim dormant, not a hand-over) until its teammates
    take them over; the run goes on."""


@dataclass(frozen=True)
class EventKind:
    """A trace event kind an algorithm's agents write (``robot`` and ``t`` are the kernel's)."""

    doc: str
    """What it says, and its fields."""
    log: Callable[[Mapping[str, Any]], str] | None = None
    """The event as a line of a viewer's log (``run.mcap``'s ``/log``), or None: not logged."""
    level: str = "info"
    """The log line's level: ``debug``, ``info``, ``warning`` or ``error``."""
    label: Callable[[Mapping[str, Any]], str] | None = None
    """How viewers name one such event (e.g. a partition by what made it)."""


class RunView(Protocol):
    """What a :class:`Reporter` may read of the run, as of the event it is given."""

    @property
    def now(self) -> float:
        """The simulated time."""

    def owners(self, cell: Cell) -> frozenset[int]:
        """The robots whose claim holds ``cell`` now (before the event given, if it changes
        ownership)."""

    @property
    def robots(self) -> tuple[int, ...]:
        """The team's robot ids, in order (joiners included)."""

    def distance_m(self, robot: int) -> float:
        """How far ``robot`` has driven by now."""


class Reporter(Protocol):
    """An algorithm's figures for ``result.json``, from the run's trace events.

    The kernel hands it every event it writes, in order (also when no trace file is kept), and
    asks for the figures once at the end. Events come from the agents, and so from the
    network: a reporter must take a malformed one without raising."""

    def event(self, event: Mapping[str, Any], run: RunView) -> None:
        """One trace event, at ``run.now``."""

    def result(self, run: RunView) -> dict[str, Any]:
        """The figures of the whole run (``run.now`` is its end): the ``algorithm`` section of
        ``result.json`` besides its ``name``. Plain JSON data, deterministic."""


@dataclass(frozen=True)
class Column:
    """One figure of the ``algorithm`` section that a study records per run (``runs.csv``)."""

    name: str
    value: Callable[[Mapping[str, Any]], int | float | None]
    """The figure, from the ``algorithm`` section of a run's result."""
    kind: type = int
    """``int`` or ``float``: what ``runs.csv`` holds in the column."""


def round_record(x: float | None) -> float | None:
    """Round a figure for the records (``result.json``, ``summary.json``): 9 decimals keeps
    microsecond detail and readable JSON. Reporters use it for their figures too."""
    return None if x is None else round(float(x), 9)


def _orphan(params: AlgorithmParams) -> OnFailure:
    return OnFailure.ORPHAN


def _no_periodic_events(params: AlgorithmParams, robots: int) -> tuple[float, float]:
    return 0.0, 0.0


@dataclass(frozen=True)
class AlgorithmSpec:
    """One algorithm, as it registers itself (module doc)."""

    name: str
    """What ``algorithm.name`` calls it: its entry point's name."""
    summary: str
    """One line: what it does (``mdcpp algorithms`` shows it)."""
    params: type[AlgorithmParams]
    agent: str
    """The robot's class, ``"module:Class"``."""
    events: Mapping[str, EventKind] = field(default_factory=dict)
    reporter: Callable[[AlgorithmParams], Reporter] | None = None
    columns: tuple[Column, ...] = ()
    on_failure: Callable[[AlgorithmParams], OnFailure] = _orphan
    failure_hint: str = ""
    """What a user can set so that a failed robot's cells are taken over (with
    :attr:`OnFailure.ORPHAN` options), said when a scenario's robots fail for good."""
    docs: str = ""
    """Where the algorithm is described (a path or a link)."""
    colour: str = ""
    """Its arms' colour in a study's figures and page, ``#rrggbb`` (further arms of it get
    shades of it); empty: a colour of a palette, chosen by its name."""
    event_rates: Callable[[AlgorithmParams, int], tuple[float, float]] = _no_periodic_events
    """The events (timer firings, messages received) one robot of a team of the given size
    makes per simulated second with these options, beyond those of its cells: while it works,
    and while it has nothing to do and waits (retries). The run budget multiplies them by the
    time a run may last (:mod:`mdcpp_sim.scenario.budget`); the default is none."""

    def agent_class(self) -> type:
        """The robot's class (imported now)."""
        module, _, name = self.agent.partition(":")
        return getattr(importlib.import_module(module), name)

    def label(self, event: Mapping[str, Any]) -> str | None:
        """What viewers call ``event``, if this algorithm names such events."""
        kind = self.events.get(str(event.get("type")))
        return None if kind is None or kind.label is None else kind.label(event)
