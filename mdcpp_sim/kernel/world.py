"""The world's records: which cells are covered, who owns what, and the run's trace.

The :class:`World` is the kernel's ground truth. Bodies report coverage to it; agents report the
cells they claim through telemetry; it checks the ownership rule (docs/model.md, "Ownership") on
every change and writes every event to the trace.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from mdcpp_sim.api.algorithm import PARTITION, Reporter, RunView
from mdcpp_sim.api.grid import Cell, Grid

TraceSink = Callable[[dict[str, Any]], None]


class OwnershipLedger:
    """Checks that each uncovered cell is owned by exactly one live robot.

    A cell may be owned by nobody, or by two robots, while a hand-over is in flight; it is a
    violation when that lasts longer than ``bound`` simulated seconds. Covering a cell one does
    not own is a violation at once.

    Claims change incrementally (:meth:`change`: cells added, cells released), so that a report
    costs what changed, not the robot's whole set: a robot only ever adds or releases its own
    claim, and a covered cell leaves every claim when it is covered.

    The claims of a silent robot (failed, paused, in a radio blackout: :meth:`mute`) are
    *dormant*: a cell that only dormant claims hold is owned (it is not in hand-over), and a
    dormant claim beside a live one does not make two owners. When the robot is heard again
    (:meth:`unmute`) its claims are live again and a cell it claims beside a live owner is in
    hand-over from then (docs/model.md, "Ownership").
    """

    def __init__(self, cells: Iterable[Cell], bound: float) -> None:
        self.bound = bound
        self.owners: dict[Cell, set[int]] = {c: set() for c in cells}
        self.claims: dict[int, set[Cell]] = {}
        self._since: dict[Cell, float] = {c: 0.0 for c in self.owners}  # cells not owned by one
        self.violations = 0
        self.dormant: set[int] = set()  # robots whose claims are dormant (silent robots)

    def change(self, robot: int, added: Iterable[Cell], removed: Iterable[Cell], now: float,
               covered: set[Cell]) -> None:
        """``robot`` releases ``removed`` (those of its claim; releasing a cell it does not
        claim changes nothing) and claims ``added`` (those not covered yet). A ValueError if a
        cell is not one of the grid's (nothing of the change is applied then)."""
        owners = self.owners
        added, removed = list(added), list(removed)
        for c in (*added, *removed):
            if c not in owners:
                raise ValueError(f"robot {robot} claimed or released cell {tuple(c)}, which is "
                                 f"not a cell of the grid")
        claim = self.claims.setdefault(robot, set())
        for c in removed:
            if c in claim:
                claim.discard(c)
                owners[c].discard(robot)
                self._update(c, now)
        for c in added:
            if c not in claim and c not in covered:
                claim.add(c)
                owners[c].add(robot)
                self._update(c, now)

    def declare(self, robot: int, cells: Iterable[Cell], now: float, covered: set[Cell]) -> None:
        """``robot``'s claim is now ``cells`` (less the covered ones)."""
        new = set(cells) - covered
        old = self.claims.get(robot, set())
        self.change(robot, new - old, old - new, now, covered)

    def retire(self, robot: int, now: float) -> None:
        """A robot that died owns nothing any more."""
        self.declare(robot, (), now, set())

    def mute(self, robot: int, now: float) -> None:
        """``robot`` falls silent: its claims are dormant from ``now``."""
        if robot not in self.dormant:
            self.dormant.add(robot)
            for c in self.claims.get(robot, ()):
                self._update(c, now)

    def unmute(self, robot: int, now: float) -> None:
        """``robot`` is heard again: its claims are live from ``now``."""
        if robot in self.dormant:
            self.dormant.discard(robot)
            for c in self.claims.get(robot, ()):
                self._update(c, now)

    def on_covered(self, robot: int, cell: Cell, now: float) -> None:
        owners = self.owners.get(cell, set())
        if robot not in owners:
            self.violations += 1  # covered a cell it did not own
        self._resolve(cell, now)
        for r in owners:
            self.claims[r].discard(cell)
        owners.clear()

    def finish(self, now: float, covered: set[Cell]) -> None:
        """Count the anomalies still open at the end of the run."""
        for c in list(self._since):
            if c not in covered:
                self._resolve(c, now)

    def _settled(self, cell: Cell) -> bool:
        """One live owner, or no live owner and a dormant one."""
        owners = self.owners[cell]
        if not self.dormant:
            return len(owners) == 1
        live = len(owners - self.dormant)
        return live == 1 or (live == 0 and bool(owners))

    def _update(self, cell: Cell, now: float) -> None:
        if self._settled(cell):
            self._resolve(cell, now)
        elif cell not in self._since:
            self._since[cell] = now

    def _resolve(self, cell: Cell, now: float) -> None:
        since = self._since.pop(cell, None)
        if since is not None and now - since > self.bound:
            self.violations += 1  # owned by none or several for too long


@dataclass(frozen=True)
class PartitionSnapshot:
    """A ``partition`` trace event (:data:`~mdcpp_sim.api.algorithm.PARTITION`) with who owned
    what when it was recorded (for figures).

    The event is recorded before any member declares its new cells (an agent writes it where
    the partition is decided, before the cells change hands), so ``owners`` is the ownership
    before it and ``cells_moved`` counts the cells of the event whose owner it changes."""

    event: dict[str, Any]
    owners: dict[int, list[Cell]]
    covered: frozenset[Cell]
    cells_moved: int
    dormant: frozenset[int] = frozenset()  # the robots silent then (their claims dormant)


def _shares(event: dict[str, Any]) -> list[tuple[int, Cell]]:
    """The (member, cell) pairs of a ``partition`` event's ``cells`` (of the shape the kernel
    checked: :mod:`mdcpp_sim.kernel.agent_events`)."""
    return [(int(robot_id), (c[0], c[1]))
            for robot_id, cells in event.get("cells", {}).items() for c in cells]


class World:
    """Coverage map, ownership ledger and trace of one run.

    Every event goes to the trace sink (if any) and to the algorithm's reporter (if any), which
    reads the run through ``view`` (:class:`~mdcpp_sim.api.algorithm.RunView`)."""

    def __init__(
        self, grid: Grid, targets: frozenset[Cell], handover_bound: float, trace: TraceSink | None,
        reporter: Reporter | None = None, view: RunView | None = None,
    ) -> None:
        self.grid = grid
        self.targets = targets
        self.covered: set[Cell] = set()
        self.covered_by: dict[Cell, int] = {}
        self.covered_at: dict[Cell, float] = {}
        self.double_covered = 0
        self.last_covered_at: float | None = None
        self.ledger = OwnershipLedger(grid.cells(), handover_bound)
        self._trace = trace
        self.tracing = trace is not None
        """Whether events go to a trace: without one, events that only the trace reads (a
        body's ``move``, ``covered``, ``messages``) need not be made at all."""
        self.partitions: list[PartitionSnapshot] = []
        self.double_cells: list[Cell] = []  # each cell covered again, once per extra cover
        self._reporter, self._view = reporter, view

    @property
    def all_covered(self) -> bool:
        return len(self.covered) == self.grid.n_cells

    def emit(self, event: dict[str, Any]) -> None:
        """Append an event (which starts with ``t`` and ``type``) to the trace."""
        if event["type"] == PARTITION:
            owners = {r: sorted(c) for r, c in self.ledger.claims.items()}
            moved = sum(1 for robot_id, cell in _shares(event)
                        if self.ledger.owners.get(cell) != {robot_id})
            self.partitions.append(PartitionSnapshot(event, owners, frozenset(self.covered),
                                                     moved, frozenset(self.ledger.dormant)))
        if self._reporter is not None:
            self._reporter.event(event, self._view)
        if self._trace is not None:
            self._trace(event)

    def cover(self, robot: int, cell: Cell, now: float) -> bool:
        """Record that ``robot`` finished sensing ``cell``; returns whether it held targets."""
        targets = cell in self.targets
        if self.tracing:  # only the trace reads it
            self.emit({"t": now, "type": "covered", "robot": robot, "cell": list(cell),
                       "targets": targets})
        if cell in self.covered:
            self.double_covered += 1
            self.double_cells.append(cell)
            self.emit(
                {
                    "t": now,
                    "type": "double_covered",
                    "robot": robot,
                    "cell": list(cell),
                    "first": self.covered_by[cell],
                }
            )
            return targets
        self.ledger.on_covered(robot, cell, now)
        self.covered.add(cell)
        self.covered_by[cell] = robot
        self.covered_at[cell] = now
        self.last_covered_at = now
        return targets

    def change_owned(self, robot: int, added: Iterable[Cell], removed: Iterable[Cell],
                     now: float) -> None:
        """Robot ``robot`` reported cells added to and released from its claim (a ValueError
        for a cell outside the grid: the run fails, as for a ``cover`` of one)."""
        self.ledger.change(robot, added, removed, now, self.covered)
