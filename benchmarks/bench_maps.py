"""Path lengths must not make runs slow: the warehouse map against the same grid without
obstacles, at paper scale (20 x 20 cells, the paper's team of four).

Run by hand::

    python benchmarks/bench_maps.py [--repeats 5] [--seed 7]

Each case is one in-process run (:class:`~mdcpp_sim.kernel.simulation.Simulation`, no trace,
no figures), from a cold cache of path lengths (cleared before each run), timed by wall
clock; the runs alternate (open, map, open, map, ...) so that machine load falls on both
alike. It prints the median wall time of each and their ratio (the issue's bar: within 2x).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from mdcpp_sim.api.paths import clear_paths_cache
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
WAREHOUSE = ROOT / "scenarios" / "maps_warehouse.yaml"


def one(overrides: list[str], seed: int) -> float:
    sc = load_scenario(WAREHOUSE, overrides, seed=seed)
    clear_paths_cache()
    t0 = time.perf_counter()
    with Simulation(sc) as sim:
        r = sim.run().result
    dt = time.perf_counter() - t0
    assert r["completed"], r["reason"]
    return dt


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args()
    print(f"{'algorithm':10} {'open grid (s)':>14} {'warehouse (s)':>14} {'ratio':>6}")
    for algorithm in ("mdcpp", "sweeping"):
        base = [f"algorithm.name={algorithm}"]
        # the same scenario without the map: 20 x 20 open cells, the same team and targets count
        open_grid = [*base, "grid={nx: 20, ny: 20, cell: 10.0}"]
        times: dict[str, list[float]] = {"open": [], "map": []}
        for _ in range(args.repeats):
            times["open"].append(one(open_grid, args.seed))
            times["map"].append(one(base, args.seed))
        o, m = statistics.median(times["open"]), statistics.median(times["map"])
        print(f"{algorithm:10} {o:14.3f} {m:14.3f} {m / o:6.2f}")


if __name__ == "__main__":
    main()
