"""Ownership reports are incremental: a host sends what changed in its claim, the
kernel's ledger keeps the rest, and its checks are as strict as with whole sets
(docs/model.md, "Ownership"; docs/agents.md, "The wire")."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest

from agents.sweeping import sweep_paths
from mdcpp_sim.api.grid import Cell
from mdcpp_sim.deploy.local_team import LocalTeam
from mdcpp_sim.deploy.records import Command, Owned
from mdcpp_sim.deploy.stepping import Report, task_info
from mdcpp_sim.kernel.simulation import RunOutcome, Simulation
from mdcpp_sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def agent_cells(host: Any) -> set[Cell]:
    """The cells a host's agent holds as its own, from the agent's state (MDCPP: its driver's
    owned set; sweeping: its whole path)."""
    agent = host.agent
    if hasattr(agent, "parts"):
        return set(agent.parts.driver.owned)
    return set(agent.path)


class CheckedTeam(LocalTeam):
    """The local team, checking before every step (so after every leg and every report the
    kernel applied) that the kernel's ledger holds, for every live robot, exactly the agent's
    own cells less the covered ones; ``tamper`` may change a report before the kernel sees it."""

    def __init__(self, sim: Simulation,
                 tamper: Callable[[int, float, Report], None] | None = None) -> None:
        super().__init__(sim.scenario, sim.bus.session, sim.run_id)
        self.sim, self.tamper, self.checks = sim, tamper, 0
        self.stepped: set[int] = set()  # hosts whose agents have started

    def check(self) -> None:
        world = self.sim.world
        for rid, host in self.hosts.items():
            if rid in self.stepped and self.sim.bodies[rid].alive:
                assert world.ledger.claims.get(rid, set()) == agent_cells(host) - world.covered
                self.checks += 1

    def step(self, due: Mapping[int, tuple[float, list[list[Any]]]]) -> dict[int, Report]:
        self.check()
        reports = super().step(due)
        self.stepped.update(due)
        if self.tamper is not None:
            for rid, report in reports.items():
                self.tamper(rid, due[rid][0], report)
        return reports


def run(name: str, seed: int, *sets: str,
        tamper: Callable[[int, float, Report], None] | None = None) -> tuple[RunOutcome, int]:
    """Run a shipped scenario in-process with a :class:`CheckedTeam`; the outcome and how many
    checks passed."""
    sc = load_scenario(SCENARIOS / name, list(sets), seed=seed)
    teams: list[CheckedTeam] = []

    def factory(sim: Simulation) -> CheckedTeam:
        teams.append(CheckedTeam(sim, tamper))
        return teams[0]

    with Simulation(sc, team=factory) as sim:
        outcome = sim.run()
    teams[0].check()  # and at the end
    return outcome, teams[0].checks


LOSSY = ("comm.loss={model: bernoulli, p: 0.2}",)
SWEEP = ("algorithm={name: sweeping}",)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("name", "sets"), [
    ("paper_fig3.yaml", ()), ("paper_fig3.yaml", LOSSY), ("corridor_five.yaml", ()),
    ("paper_fig3.yaml", SWEEP),
])
def test_the_kernel_holds_each_agents_whole_set_after_every_leg(name, sets, seed):
    outcome, checks = run(name, seed, *sets)
    assert outcome.result["completed"]
    assert checks > outcome.result["cells_total"]  # checked at every step, legs included


def robot2_last_cell() -> Cell:
    """The last cell of robot 2's sweep in paper_fig3 (seed 0): it covers it at the end."""
    task = task_info(load_scenario(SCENARIOS / "paper_fig3.yaml", ["algorithm={name: sweeping}"]))
    return sweep_paths(task.grid, [s.id for s in task.team])[2][-1]


def forge(command: Command, at: float = 100.0) -> Callable[[int, float, Report], None]:
    """Robot 1's first report at ``at`` s or later also carries ``command``."""
    done: list[bool] = []

    def tamper(rid: int, t: float, report: Report) -> None:
        if rid == 1 and t >= at and not done:
            report.commands.append(command)
            done.append(True)

    return tamper



def test_releasing_another_robots_cell_changes_nothing():
    ref, _ = run("paper_fig3.yaml", 0, *SWEEP)
    cell = robot2_last_cell()
    got, _ = run("paper_fig3.yaml", 0, *SWEEP, tamper=forge(Owned((), (cell,))))
    assert got.result == ref.result
    assert got.world.ledger.violations == 0


def test_claiming_another_robots_cell_is_a_violation():
    ref, _ = run("paper_fig3.yaml", 0, *SWEEP)
    assert ref.result["invariants"]["ownership_violations"] == 0
    cell = robot2_last_cell()  # robot 2 covers it at the end, long after the bound
    with pytest.raises(AssertionError):  # the kernel holds it as robot 1's too
        run("paper_fig3.yaml", 0, *SWEEP, tamper=forge(Owned((cell,), ())))
    # without the check: the claim is counted once, when robot 2 covers the cell
    sc = load_scenario(SCENARIOS / "paper_fig3.yaml", list(SWEEP), seed=0)
    with Simulation(sc, team=lambda sim: _Tampering(sim, forge(Owned((cell,), ())))) as sim:
        got = sim.run()
    assert got.result["invariants"]["ownership_violations"] == 1
    assert got.result["cells_covered"] == ref.result["cells_covered"]


def test_claiming_a_covered_cell_changes_nothing():
    ref, _ = run("paper_fig3.yaml", 0, *SWEEP)
    first = sorted(ref.world.covered_at, key=ref.world.covered_at.get)[0]
    got, _ = run("paper_fig3.yaml", 0, *SWEEP, tamper=forge(Owned((first,), ())))
    assert got.result == ref.result


def test_a_claim_outside_the_grid_is_refused_and_counted():
    ref, _ = run("paper_fig3.yaml", 0, *SWEEP)
    got, _ = run("paper_fig3.yaml", 0, *SWEEP, tamper=forge(Owned(((99, 0),), ()), at=0.0))
    assert got.result["kernel"]["rejected"]["malformed"] == 1
    got.result["kernel"]["rejected"]["malformed"] = 0
    assert got.result == ref.result


class _Tampering(LocalTeam):
    """The local team with a tampered report and no checks."""

    def __init__(self, sim: Simulation, tamper: Callable[[int, float, Report], None]) -> None:
        super().__init__(sim.scenario, sim.bus.session, sim.run_id)
        self.tamper = tamper

    def step(self, due: Mapping[int, tuple[float, list[list[Any]]]]) -> dict[int, Report]:
        reports = super().step(due)
        for rid, report in reports.items():
            self.tamper(rid, due[rid][0], report)
        return reports
