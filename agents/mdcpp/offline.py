"""Before the mission (Algorithm 1 and the first partition), as every robot computes it alike.

All robots start at one point in full communication, so instead of a first round over the radio
each computes, from the mission seed alone, the same Lloyd goals and the same capacity-constrained
partition keyed at them (``docs/protocol.md``, "Offline").
"""

from __future__ import annotations

import numpy as np

from agents.mdcpp.ccvt_swap import ccvt_partition
from agents.mdcpp.lloyd import lloyd
from mdcpp_sim.api.grid import Cell
from mdcpp_sim.api.robot import TaskInfo

_STREAM = 0x4D444350  # "MDCP": the offline plan's stream of the mission seed


def offline_plan(task: TaskInfo, rho_scale: float
                 ) -> tuple[dict[int, Cell], dict[int, list[Cell]]]:
    """Every robot's goal and first share of the other cells, by robot id; ``rho_scale`` is
    ``algorithm.rho_scale``, the weight of the alphas in Lloyd's power diagram."""
    ids = [s.id for s in task.team]
    alphas = [s.alpha for s in task.team]
    rng = np.random.default_rng(np.random.SeedSequence([task.seed, _STREAM]))
    goals = dict(zip(ids, lloyd(task.grid, alphas, rng, rho_scale), strict=True))
    taken = set(goals.values())
    pool = [c for c in task.grid.cells() if c not in taken]
    keys = [task.grid.centroid(goals[i]) for i in ids]
    parts = ccvt_partition(task.grid, pool, keys, alphas, rng)
    return goals, dict(zip(ids, parts, strict=True))
