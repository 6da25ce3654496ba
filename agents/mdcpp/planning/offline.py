"""Before the mission (Algorithm 1 and the first partition), as every robot computes it alike.

All robots start at one point in full communication, so instead of a first round over the radio
each computes, from the mission seed alone, the same Lloyd goals and the same capacity-constrained
partition keyed at them (``docs/protocol.md``, "Offline").
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from agents.mdcpp.planning.ccvt_swap import ccvt_partition
from agents.mdcpp.planning.lloyd import lloyd
from mdcpp_sim.api.grid import Cell, Grid
from mdcpp_sim.api.robot import TaskInfo

_STREAM = 0x4D444350  # "MDCP": the offline plan's stream of the mission seed


def offline_plan(task: TaskInfo, rho_scale: float
                 ) -> tuple[dict[int, Cell], dict[int, list[Cell]]]:
    """Every robot's goal and first share of the other cells, by robot id; ``rho_scale`` is
    ``algorithm.rho_scale``, the weight of the alphas in Lloyd's power diagram.

    Only the offline team takes part (a robot that joins later gets nothing here: it obtains
    cells through the protocol). A pure function of the grid, the team's ids and alphas, the
    seed and ``rho_scale``: robots run in one process (a local team) compute it once between
    them (:func:`_plan`, memoised) and each gets its own copy, the same result each would
    have computed alone.
    """
    team = tuple((s.id, s.alpha) for s in task.offline_team)
    goals, parts = _plan(task.grid, team, task.seed, rho_scale)
    return dict(goals), {i: list(p) for i, p in parts.items()}


@lru_cache(maxsize=8)
def _plan(grid: Grid, team: tuple[tuple[int, float], ...], seed: int, rho_scale: float
          ) -> tuple[dict[int, Cell], dict[int, tuple[Cell, ...]]]:
    ids = [i for i, _ in team]
    alphas = [a for _, a in team]
    rng = np.random.default_rng(np.random.SeedSequence([seed, _STREAM]))
    goals = dict(zip(ids, lloyd(grid, alphas, rng, rho_scale), strict=True))
    taken = set(goals.values())
    pool = [c for c in grid.cells() if c not in taken]
    keys = [grid.centroid(goals[i]) for i in ids]
    parts = ccvt_partition(grid, pool, keys, alphas, rng)
    return goals, {i: tuple(p) for i, p in zip(ids, parts, strict=True)}


def first_partition(task: TaskInfo, goals: dict[int, Cell], shares: dict[int, list[Cell]]
                    ) -> dict[str, Any]:
    """The fields of the first ``partition`` trace event (``initial``), which the smallest id
    writes: the members, their goals (the heap keys, as centroids: ``positions``), each one's
    share, the common start and, when the robots do not all start there, each one's."""
    grid = task.grid
    own = {str(s.id): list(s.start) for s in task.team}
    starts = {} if all(tuple(p) == task.start for p in own.values()) else {"starts": own}
    return dict(initial=True, members=sorted(goals),
                positions={str(i): list(grid.centroid(g)) for i, g in goals.items()},
                cells={str(i): [[a, b] for a, b in sorted(c)] for i, c in shares.items()},
                goals={str(i): list(g) for i, g in goals.items()}, start=list(task.start),
                **starts)
