"""Properties of sweeping runs over many seeds, with invariants checked on every trace event."""

from __future__ import annotations

from pathlib import Path

import pytest

from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

FIG3 = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"


def check_trace(trace: list[dict], n_cells: int) -> None:
    """Every event: time never goes back; each robot's parts chain end to start in space and
    time; a cell is covered exactly when the in-cell part that ends in its centroid ends."""
    last_t = 0.0
    last_part: dict[int, dict] = {}
    covered: set[tuple[int, int]] = set()
    for e in trace:
        assert e["t"] >= last_t
        last_t = e["t"]
        if e["type"] == "move":
            prev = last_part.get(e["robot"])
            if prev is not None:
                assert e["from"] == prev["to"]
                assert e["t"] == pytest.approx(prev["until"], abs=1e-9)
            last_part[e["robot"]] = e
        elif e["type"] == "covered":
            part = last_part[e["robot"]]
            assert part["mode"] == ("interact" if e["targets"] else "detect")
            assert e["t"] == pytest.approx(part["until"], abs=1e-9)
            assert part["to"] == [(e["cell"][0] + 0.5) * 10.0, (e["cell"][1] + 0.5) * 10.0]
            assert tuple(e["cell"]) not in covered
            covered.add(tuple(e["cell"]))
    assert len(covered) == n_cells


@pytest.mark.parametrize("seed", range(50))
def test_fig3_sweeping_covers_every_cell_once(seed):
    sc = load_scenario(FIG3, ["algorithm={name: sweeping}"], seed=seed)
    trace: list[dict] = []
    with Simulation(sc, trace=trace.append) as sim:
        r = sim.run().result
    check_trace(trace, 400)
    assert r["completed"] and r["cells_covered"] == 400
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}
    last = max(e["t"] for e in trace if e["type"] == "covered")
    assert r["coverage_time_s"] == round(last, 9)
    assert sum(x["cells_covered"] for x in r["robots"]) == 400
    assert r["coverage_time_s"] >= r["fluid_bound_s"]
    for x in r["robots"]:
        assert x["busy_time_s"] + x["idle_time_s"] == pytest.approx(r["coverage_time_s"])
