"""The run budget: what a scenario's run would cost, estimated from the scenario alone, and the
limit above which it is refused unless the user says otherwise
(docs/scenario.md, "The run budget").

Two figures, each with its formula written once, here:

- **memory**: ``MEMORY_BASE + cells x MEMORY_PER_CELL + robots x MEMORY_PER_ROBOT
  + cells x robots x MEMORY_PER_ROBOT_CELL`` bytes, fitted to the peak resident memory of
  ``mdcpp run`` (mdcpp, in-process) from 32 x 32 cells with 64 robots to 128 x 128 with 64
  (``benchmarks/bench_scale.py``);
- **events**: the timer firings and messages of a run: ``EVENTS_PER_CELL x cells
  + EVENTS_PER_PAIR x robots^2`` for the work itself, plus the algorithm's periodic events
  (:attr:`~mdcpp_sim.api.algorithm.AlgorithmSpec.event_rates`: control ticks, periodic
  messages, retries) over the time the run may last: ``robots x busy x T_end + robots x idle
  x (T_end - T_work)``, where ``T_work`` is :data:`SPAN_SLACK` times the time the team needs
  to travel to and sense every cell at its mean speeds, and ``T_end`` also waits for the
  slowest single cell of any robot, for slowed robots (``slow`` events) and pauses (unless the
  algorithm takes a silent robot's cells over, its ``on_failure``), all capped at
  ``limits.max_time_s``; a blackout does not stop the robots' work, and adds nothing.

A :class:`Budget` of :data:`MEMORY_MAX` bytes and :data:`EVENTS_MAX` events is the default of
``mdcpp run``, ``validate`` and ``study`` and of :func:`mdcpp_sim.run`; ``--budget-factor F``
(``budget=Budget.scaled(F)``) multiplies both, ``--no-budget`` (``budget=None``) lifts them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from mdcpp_sim.api.algorithm import OnFailure
from mdcpp_sim.scenario.algorithms import algorithm_spec

MEMORY_BASE = 64 * 2**20
"""Bytes of a run before its grid and team: the interpreter, numpy, SimPy, zenoh."""
MEMORY_PER_CELL = 4 * 2**10
"""Bytes per cell: the kernel's world, the path graph, the records of the cell."""
MEMORY_PER_ROBOT = 2**20
"""Bytes per robot: its agent, its bus endpoint, its link state."""
MEMORY_PER_ROBOT_CELL = 88
"""Bytes per robot and cell: what each agent knows of every cell (owners, paths)."""
MEMORY_MAX = 2 * 2**30
"""The default memory budget: 2 GiB (a 256 x 256 grid with 256 robots is estimated at
1.94 GiB)."""

EVENTS_PER_CELL = 8
"""Events per cell: legs, sensing, the messages that tell of it."""
EVENTS_PER_PAIR = 4
"""Events per pair of robots: the messages that share the cells among them."""
EVENTS_MAX = 2_000_000
"""The default event budget: from about 10 minutes to an hour of a run on one core (0.3 to 2 ms
of the kernel's time an event, as counted here)."""
SPAN_SLACK = 3.0
"""How much longer than the fluid time of the work a run is taken to last (coverage runs end
within 1.3 to 2.5 times the lower bound)."""


@dataclass(frozen=True)
class Budget:
    """The most a run may cost before it is refused: bytes of memory and events."""

    memory_bytes: float = MEMORY_MAX
    events: float = EVENTS_MAX

    @classmethod
    def scaled(cls, factor: float) -> Budget:
        """The default budget times ``factor`` (``--budget-factor``)."""
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"a budget factor is a finite number > 0 (got {factor!r})")
        return cls(MEMORY_MAX * factor, EVENTS_MAX * factor)


DEFAULT_BUDGET = Budget()
"""The budget of ``mdcpp run``, ``validate`` and ``study`` unless told otherwise."""


@dataclass(frozen=True)
class Estimate:
    """What a run is estimated to cost."""

    memory_bytes: float
    events: float
    end_s: float  # T_end: how long (simulated) the run may last
    idle_s: float  # T_end - T_work: how long robots may wait for the last cells


def memory(cells: int, robots: int) -> float:
    """The memory estimate of a run on ``cells`` cells with ``robots`` robots, in bytes."""
    return (MEMORY_BASE + cells * MEMORY_PER_CELL + robots * MEMORY_PER_ROBOT
            + cells * robots * MEMORY_PER_ROBOT_CELL)


def target_count(sc: Any) -> int:
    """How many target cells the scenario ``sc`` asks for (listed or drawn)."""
    given = sc.targets.cells
    return len(given) if given is not None else sc.targets.random.count


def estimate(sc: Any) -> Estimate:
    """The estimate of a run of ``sc`` (a :class:`~mdcpp_sim.scenario.schema.Scenario` whose
    fields are validated, the cross-field checks perhaps not yet): its grid's cells (blocked
    ones too), its target cells and its algorithm's periodic events (module doc)."""
    cells = sc.grid.nx * sc.grid.ny
    targets = target_count(sc)
    team = sc.robots.team
    n = len(team)
    cell = sc.grid.cell
    j = sc.robots.jitter
    stretch = (cell / 2) * (1.0 if j < 1e-3 else math.log((1 + j) / (1 - j)) / (2 * j))
    detect = max(cells - targets, 0)
    work = (detect * stretch / sum(r.v_det for r in team)
            + targets * stretch / sum(r.v_int for r in team)
            + cells * cell / sum(r.v_max for r in team))
    limit = sc.limits.max_time_s
    t_work = min(limit, SPAN_SLACK * work)

    def one_cell(r: Any) -> float:  # the longest a robot's cell takes (at half its speeds)
        return 2 * (math.hypot(cell, cell) / r.v_max + stretch * 2 * (1 / r.v_det + 1 / r.v_int))

    t_end = max([t_work, *(one_cell(r) for r in team)])
    by_id = {r.id: r for r in team}
    spec = algorithm_spec(sc.algorithm.name)
    waits = spec.on_failure(sc.algorithm) is OnFailure.ORPHAN  # else a silent robot's cells
    for e in sc.events:                                        # are taken over: no waiting
        if e.do == "slow" and e.factor is not None and e.robot in by_id:
            t_end = max(t_end, e.t + one_cell(by_id[e.robot]) / e.factor)
        elif e.do == "pause" and e.until is not None and waits:
            t_end = max(t_end, t_work + (e.until - e.t))
        else:
            t_end = max(t_end, e.t)
    t_end = min(limit, t_end)
    idle = max(0.0, t_end - t_work)
    busy_rate, idle_rate = spec.event_rates(sc.algorithm, n)
    events = (EVENTS_PER_CELL * cells + EVENTS_PER_PAIR * n * n + n * busy_rate * t_end
              + (n * idle_rate * idle if idle > 0 else 0.0))  # not inf x 0
    return Estimate(memory(cells, n), events, t_end, idle)


def refusal(est: Estimate, budget: Budget) -> str | None:
    """Why a run of estimate ``est`` is over ``budget`` (one line), or None."""
    how = ('(docs/scenario.md, "The run budget"); give --budget-factor F '
           "(budget=Budget.scaled(F)) or --no-budget (budget=None) to run it anyway")
    if not est.memory_bytes <= budget.memory_bytes:  # NaN too
        return (f"the run would need about {est.memory_bytes / 2**30:.3g} GiB of memory, over "
                f"the budget of {budget.memory_bytes / 2**30:.3g} GiB {how}")
    if not est.events <= budget.events:
        return (f"the run would take about {est.events:.3g} events (over {est.end_s:.3g} "
                f"simulated s), over the budget of {budget.events:.3g} {how}")
    return None
