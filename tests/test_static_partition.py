"""The third algorithm, ``static`` (``examples/static-partition``, a package of its own): MDCPP's
first partition and tours, never re-partitioned. Installed beside mdcpp-sim (the Quick start
and CI do: ``pip install ./examples/static-partition``), it is found by its entry point alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.mdcpp.planning.tour import plan_path
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.cli import main
from mdcpp_sim.scenario import installed

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.yaml"


def test_it_is_installed_as_a_plugin_of_its_own(capsys):
    assert "static" in installed(), ("the static plugin is not installed: pip install "
                                     "./examples/static-partition (the Quick start does)")
    assert main(["algorithms", "static"]) == 0
    out = capsys.readouterr().out
    assert "of mdcpp-static-partition 0.1.0" in out  # its own distribution, not mdcpp-sim's
    assert "tour = nearest_neighbour" in out and "rho_scale = 1 " in out


@pytest.mark.parametrize("seed", [7, 1, 2])
def test_each_robot_covers_its_first_share_along_its_tour_and_says_nothing(tmp_path, seed):
    out = tmp_path / "s"
    assert main(["run", str(FIG3), "--algorithm", "static", "--seed", str(seed), "--out",
                 str(out), "--no-figures", "--no-report"]) == 0
    r = json.loads((out / "result.json").read_text())
    trace = [json.loads(line) for line in (out / "trace.jsonl").open()]
    first = trace[0]
    assert first["type"] == "partition" and first["initial"]
    assert [e for e in trace if e["type"] == "partition"] == [first]  # never re-partitioned
    assert r["messages"]["sent"] == 0 and r["algorithm"] == {"name": "static"}
    assert (r["invariants"]["double_covered_cells"], r["invariants"]["ownership_violations"]) \
        == (0, 0)
    g = r["config"]["grid"]
    grid = Grid(g["nx"], g["ny"], g["cell"])
    for rid, cells in first["cells"].items():
        goal = tuple(first["goals"][rid])
        covered = [tuple(e["cell"]) for e in trace
                   if e["type"] == "covered" and e["robot"] == int(rid)]
        tour = plan_path(grid, grid.centroid(goal), {tuple(c) for c in cells})
        assert covered == [goal, *tour]  # its goal, then its share in its tour's order


def test_the_first_partition_is_mdcpps(tmp_path):
    for algorithm in ("static", "mdcpp"):
        assert main(["run", str(FIG3), "--algorithm", algorithm, "--out",
                     str(tmp_path / algorithm), "--no-figures", "--no-report"]) == 0
    first = [(tmp_path / a / "trace.jsonl").open().readline() for a in ("static", "mdcpp")]
    assert first[0] == first[1]
