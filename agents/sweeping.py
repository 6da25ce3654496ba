"""The paper's baseline: fixed rectangles swept in boustrophedon order.

Semantics: docs/model.md, "The sweeping baseline".

E0 is split into ``rows`` x ``cols`` = n rectangles, the factorisation whose rectangles are
nearest to square (on a tie, fewer rows). Where cells do not divide evenly, the first (leftmost,
bottom) columns and rows of rectangles get one cell more. Robot k (ids increasing) takes the
k-th rectangle counting row by row from the bottom, left to right, and sweeps it row by row:
bottom row left to right, the next right to left, and so on. No messages, no re-partitioning.
On a grid with blocked cells the rectangles are the same and their blocked cells are skipped;
the body drives each transit along a shortest free path (docs/model.md, "Maps").
"""

from __future__ import annotations

import math
from typing import Literal

from mdcpp_sim.api.algorithm import PLAN, AlgorithmSpec
from mdcpp_sim.api.grid import Cell, Grid
from mdcpp_sim.api.params import AlgorithmParams
from mdcpp_sim.api.robot import AgentProcess, RobotContext


def choose_layout(n: int, width: float, height: float) -> tuple[int, int]:
    """``(rows, cols)`` with ``rows * cols == n`` whose rectangles are nearest to square."""
    best: tuple[float, int, int] | None = None
    for rows in range(1, n + 1):
        if n % rows:
            continue
        cols = n // rows
        skew = abs(math.log((width / cols) / (height / rows)))
        if best is None or skew < best[0] - 1e-12:  # strictly better; ties keep fewer rows
            best = (skew, rows, cols)
    assert best is not None
    return best[1], best[2]


def split(count: int, parts: int) -> list[range]:
    """``count`` consecutive indices in ``parts`` runs whose sizes differ by at most one."""
    base, extra = divmod(count, parts)
    out, lo = [], 0
    for k in range(parts):
        size = base + (1 if k < extra else 0)
        out.append(range(lo, lo + size))
        lo += size
    return out


def rectangles(grid: Grid, n: int) -> list[tuple[range, range]]:
    """The rectangles as (columns, rows) ranges in robot order: bottom row first, left to right."""
    rows, cols = choose_layout(n, grid.width, grid.height)
    col_runs, row_runs = split(grid.nx, cols), split(grid.ny, rows)
    return [(cr, rr) for rr in row_runs for cr in col_runs]


def boustrophedon(columns: range, rows: range) -> list[Cell]:
    """A rectangle's cells: bottom row left to right, the next right to left, and so on."""
    path: list[Cell] = []
    for k, j in enumerate(rows):
        order = columns if k % 2 == 0 else reversed(columns)
        path.extend((i, j) for i in order)
    return path


def sweep_paths(grid: Grid, robot_ids: list[int]) -> dict[int, list[Cell]]:
    """Each robot's full path, keyed by id."""
    ids = sorted(robot_ids)
    rects = rectangles(grid, len(ids))
    paths = {robot_id: boustrophedon(*rect) for robot_id, rect in zip(ids, rects, strict=True)}
    if grid.blocked:
        return {robot_id: [c for c in p if c not in grid.blocked] for robot_id, p in paths.items()}
    return paths


class SweepingAgent:
    """Claims its rectangle and covers it cell by cell."""

    def __init__(self, ctx: RobotContext) -> None:
        self.ctx = ctx
        # a robot that joins later has no rectangle: sweeping never re-partitions
        paths = sweep_paths(ctx.task.grid, [s.id for s in ctx.task.offline_team])
        self.path = paths.get(ctx.body.id, [])

    def run(self) -> AgentProcess:
        self.ctx.telemetry.owned(self.path)  # covered cells leave the claim as they are covered
        if self.path:
            x, y = self.ctx.body.position()
            self.ctx.telemetry.trace(PLAN, start=[float(x), float(y)],
                                     cells=[[i, j] for i, j in self.path])
        for cell in self.path:
            yield self.ctx.body.cover(cell)


class SweepingParams(AlgorithmParams):
    """Sweeping has no options."""

    name: Literal["sweeping"]


SPEC = AlgorithmSpec(
    name="sweeping",
    summary="the paper's baseline: fixed rectangles swept in boustrophedon order, no messages",
    params=SweepingParams,
    agent="agents.sweeping:SweepingAgent",
    docs="docs/model.md",
    colour="#7f7f7f",
)
"""Sweeping as a plugin of mdcpp-sim (registered in ``pyproject.toml``)."""
