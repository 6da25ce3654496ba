"""Simulated seconds per wall second for scenarios/paper_fig3.yaml with sweeping.

Run by hand: ``python benchmarks/bench_sweeping.py [--repeats N]``. Prints one line per seed and
the median; no trace or figures are written, so this measures the kernel alone.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

FIG3 = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--trace", action="store_true", help="also collect the trace in memory")
    args = ap.parse_args()
    rates = []
    for seed in range(args.repeats):
        sc = load_scenario(FIG3, ["algorithm.name=sweeping"], seed=seed)
        events: list = []
        t0 = time.perf_counter()
        with Simulation(sc, trace=events.append if args.trace else None) as simulation:
            out = simulation.run()
        wall = time.perf_counter() - t0
        sim = out.result["coverage_time_s"]
        rates.append(sim / wall)
        print(f"seed {seed:3d}: {sim:9.1f} simulated s in {wall * 1e3:7.1f} ms "
              f"= {sim / wall:12,.0f} x real time")
    print(f"median: {statistics.median(rates):,.0f} simulated s per wall s "
          f"(sweeping, paper_fig3, {args.repeats} seeds, setup and bus included)")


if __name__ == "__main__":
    main()
