"""``static``: the paper's first partition and nearest-neighbour tours, never re-partitioned.

An mdcpp-sim algorithm plugin (registered in this package's ``pyproject.toml``). Every robot
computes the same offline plan MDCPP's robots compute (Lloyd goals, the capacity-constrained
Voronoi partition keyed at them, from the mission seed alone), covers its goal first and then
its share along its tour, and talks to nobody: every robot knows the plan, so no message is
needed. The smallest id writes the first partition to the trace, as MDCPP does, so that every
viewer shows who owns what.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from agents.mdcpp.planning.offline import first_partition, offline_plan
from agents.mdcpp.planning.tour import plan_path
from mdcpp_sim.api.algorithm import PLAN, AlgorithmSpec, EventKind
from mdcpp_sim.api.params import AlgorithmParams
from mdcpp_sim.api.robot import AgentProcess, RobotContext


class StaticParams(AlgorithmParams):
    """The options of the first partition and the tours, with MDCPP's defaults."""

    name: Literal["static"]
    tour: Literal["nearest_neighbour", "two_opt"] = Field(
        "nearest_neighbour", description="the path planner over a robot's cells")
    rho_scale: float = Field(
        1.0, ge=0, allow_inf_nan=False, description="the weights of Lloyd's power diagram for "
        "the goals, rho_k = rho_scale x alpha_k")


class StaticAgent:
    """Covers its goal, then its share of the first partition along its tour."""

    def __init__(self, ctx: RobotContext) -> None:
        self.ctx = ctx

    def run(self) -> AgentProcess:
        ctx = self.ctx
        task, me = ctx.task, ctx.body.id
        goals, shares = offline_plan(task, task.params.rho_scale)
        if me == min(goals):
            ctx.telemetry.trace("partition", **first_partition(task, goals, shares))
        goal = goals.get(me)
        if goal is None:  # it joined later: the partition was made without it
            return
        rest = set(shares[me]) - {goal}
        ctx.telemetry.owned(rest | {goal})  # covered cells leave the claim as they are covered
        tour = [goal] + plan_path(task.grid, task.grid.centroid(goal), rest,
                                  improve=task.params.tour == "two_opt")
        x, y = ctx.body.position()
        ctx.telemetry.trace(PLAN, start=[float(x), float(y)], cells=[[i, j] for i, j in tour])
        for cell in tour:
            yield ctx.body.cover(cell)


SPEC = AlgorithmSpec(
    name="static",
    summary="MDCPP's first partition (Lloyd goals, the capacity-constrained swap) and tours, "
            "never re-partitioned: no rounds, no messages",
    params=StaticParams,
    agent="static_partition:StaticAgent",
    events={"partition": EventKind("the first partition (initial, goals, positions, cells)")},
    docs="examples/static-partition/README.md",
    colour="#2ca02c",
)
