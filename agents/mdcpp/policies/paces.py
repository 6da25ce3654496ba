"""Whether a robot learns its own paces as it works, to predict its finish time.

With ``balance`` or ``trigger: predicted`` (``docs/algorithms.md``, "Balance by predicted finish
time") a robot estimates its paces and target share from its own legs (:class:`Measured`,
over :class:`~agents.mdcpp.planning.estimates.Estimates`); otherwise nothing is measured
(:class:`Unmeasured`).
"""

from __future__ import annotations

from collections.abc import Iterable

from agents.mdcpp.planning.estimates import Estimates, path_s, transit_m
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.robot import CoverResult, RobotSpec


class Unmeasured:
    """Paces not estimated: nothing is recorded."""

    def leg_started(self, here: Point, now: float, cell: Cell) -> None:
        """A leg to ``cell`` starts at ``here``, ``now``."""

    def move_started(self, here: Point, now: float, metres: float) -> None:
        """A move of ``metres`` starts at ``here``, ``now``."""

    def leg_ended(self, result: CoverResult) -> None:
        """The leg ended, its cell covered."""

    def move_ended(self, t: float) -> None:
        """The move ended at ``t``."""


class Measured(Unmeasured):
    """A robot's running estimates of its paces and target share, and its predicted times."""

    def __init__(self, spec: RobotSpec, grid: Grid) -> None:
        self.grid = grid
        self.estimates = Estimates.of(spec, grid)
        self._from: tuple[Point, float, float] = ((0.0, 0.0), 0.0, 0.0)  # where, when, metres

    def leg_started(self, here: Point, now: float, cell: Cell) -> None:
        self._from = (here, now, transit_m(self.grid, here, cell))

    def move_started(self, here: Point, now: float, metres: float) -> None:
        self._from = (here, now, metres)

    def leg_ended(self, result: CoverResult) -> None:
        self.estimates.leg(self._from[2], result.targets, result.t - self._from[1])

    def move_ended(self, t: float) -> None:
        self.estimates.move(self._from[2], t - self._from[1])

    def finish_s(self, now: float, leg_cell: Cell | None, here: Point,
                 path: Iterable[Cell]) -> float:
        """Predicted time (absolute, simulated s) at which the robot will have covered the
        cell of the leg under way (``leg_cell``, None: none) and then ``path``, at its
        estimated paces; ``here`` is where it is when no leg is under way."""
        t = now
        if leg_cell is not None:
            t = max(now, self._from[1] + self.estimates.cell_s(self._from[2]))
            here = self.grid.centroid(leg_cell)
        return t + path_s(self.estimates, self.grid, here, path)

    def wire(self, kept_s: float, finish_s: float) -> dict:
        """The ``estimate`` a ``locked`` or ``eta`` carries."""
        return self.estimates.wire(kept_s, finish_s)
