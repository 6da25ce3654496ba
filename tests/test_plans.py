"""The standard ``plan`` event: each algorithm says its robot's path when it changes, and the
robot then covers its cells in that order."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest

import mdcpp_sim
from mdcpp_sim.api.grid import Grid

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _follow(trace: list[dict], grid: Grid) -> dict[int, int]:
    """Check every robot's covers against its plans (a plan: at most the cell of the leg under
    way, then the plan's cells in order, until its next plan); returns the plans per robot."""
    plans: dict[int, int] = defaultdict(int)
    left: dict[int, list] = {}  # robot -> its plan's cells not covered yet
    lead: dict[int, tuple | None] = {}  # robot -> the cell of the leg under way at its plan
    for e in trace:
        if e["type"] == "plan":
            r = e["robot"]
            plans[r] += 1
            left[r] = [tuple(c) for c in e["cells"]]
            lead[r] = None
            cells = left[r]
            assert len(set(cells)) == len(cells), f"robot {r} plans a cell twice"
        elif e["type"] == "covered" and e["robot"] in left:
            r, cell = e["robot"], tuple(e["cell"])
            if left[r] and left[r][0] == cell:
                left[r].pop(0)
                lead[r] = cell
            else:  # the leg under way when it planned, before the plan's first cell
                assert lead[r] is None and cell not in left[r], (
                    f"robot {r} covered {cell} at t={e['t']} out of its plan's order "
                    f"(next {left[r][:1]})")
                lead[r] = cell
    return dict(plans)


@pytest.mark.parametrize(("scenario", "algorithm"), [
    ("paper_fig3.yaml", "mdcpp"), ("paper_fig3.yaml", "sweeping"),
    ("paper_fig3.yaml", "static"), ("maps_office.yaml", "mdcpp")])
def test_a_robot_covers_its_cells_in_the_order_it_planned(scenario, algorithm):
    r = mdcpp_sim.run(SCENARIOS / scenario, seed=2, algorithm=algorithm)
    trace = r.trace
    plans = _follow(trace, r.scenario.grid_model())
    team = sorted(int(k["id"]) for k in r.result["config"]["robots"]["team"])
    assert sorted(plans) == team  # every robot said where it goes
    if algorithm == "mdcpp":
        assert sum(plans.values()) > len(team)  # re-partitions changed paths
    else:
        assert all(n == 1 for n in plans.values())  # they never re-plan
    for e in (e for e in trace if e["type"] == "plan"):
        assert all(r.scenario.grid_model().is_free(tuple(c)) for c in e["cells"])


def test_a_plan_is_said_only_when_it_changes():
    r = mdcpp_sim.run(SCENARIOS / "paper_fig3.yaml", seed=7)
    last: dict[int, list] = {}
    for e in r.trace:
        if e["type"] == "plan":
            assert e["cells"] != last.get(e["robot"]), "a plan said twice"
            last[e["robot"]] = e["cells"]
