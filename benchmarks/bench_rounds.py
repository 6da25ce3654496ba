"""The cost of Algorithm 2's rounds against the size of the component, for both protocols.

Run by hand: ``python benchmarks/bench_rounds.py [--sizes 2,4,8,16,32] [--seeds N]``.

Each size ``n`` is one component: ``n`` robots (Table 1's four kinds in turn) on a square field
of about 25 cells per robot (10 m cells), 25 % of them targets, unlimited range (every robot
hears every other), the default latency, robots waiting when idle. ``pooled`` rounds span the
component (``max_hops: unlimited``; with unlimited range one hop already does); ``pairwise``
exchanges are two neighbours at a time. Per size and protocol, medians over the seeds:

- rounds per run: committed rounds (a pairwise exchange is one), and how many moved a cell;
- messages per round: every publication of the run (``messages.sent``, incl. the rounds that
  aborted or found nobody) over the committed rounds;
- wall ms per round: the run's whole wall time (kernel, bodies, every agent) over the committed
  rounds: an upper bound on what a round costs, comparable between the protocols;
- swap evaluations per round (``algorithm.robots[*].swap_pairs`` summed), and the share of them the
  robot that computed most did (pooled: the leaders; pairwise: the smaller ids).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from typing import Any

from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import validate_scenario

KINDS = [
    {"v_max": 3.0, "v_det": 1.0, "v_int": 0.10},
    {"v_max": 2.0, "v_det": 0.8, "v_int": 0.12},
    {"v_max": 5.0, "v_det": 0.6, "v_int": 0.08},
    {"v_max": 4.0, "v_det": 0.12, "v_int": 0.06},
]


def scenario(n: int, protocol: str, seed: int) -> dict[str, Any]:
    side = max(4, math.ceil(math.sqrt(25 * n)))
    return {
        "name": f"rounds-{n}", "seed": seed,
        "grid": {"nx": side, "ny": side, "cell": 10.0},
        "targets": {"random": {"count": side * side // 4, "layout": "clustered"}},
        "robots": {"start": [0.0, 0.0], "jitter": 0.5,
                   "team": [{"id": k + 1, **KINDS[k % 4]} for k in range(n)]},
        "comm": {"range": "unlimited"},
        "algorithm": {"name": "mdcpp", "protocol": protocol, "max_hops": "unlimited"},
    }


def one(n: int, protocol: str, seed: int) -> dict[str, float]:
    sc = validate_scenario(scenario(n, protocol, seed))
    t0 = time.perf_counter()
    with Simulation(sc) as sim:
        r = sim.run().result
    wall = time.perf_counter() - t0
    assert r["completed"] and r["invariants"] == {"double_covered_cells": 0,
                                                  "ownership_violations": 0}, r["reason"]
    rounds = max(1, r["algorithm"]["rounds"])
    swaps = [x["swap_pairs"] for x in r["algorithm"]["robots"]]
    return {"rounds": r["algorithm"]["rounds"], "moving": r["algorithm"]["rounds_moving_cells"],
            "msgs": r["messages"]["sent"] / rounds, "wall_ms": 1000 * wall / rounds,
            "swaps": sum(swaps) / rounds, "top": max(swaps) / max(1, sum(swaps)),
            "time": r["coverage_time_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="2,4,8,16,32")
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    print("| robots | protocol | coverage time (s) | rounds per run (moving cells) | messages "
          "per round | wall ms per round | swap evaluations per round | most by one robot |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for n in (int(s) for s in args.sizes.split(",")):
        for protocol in ("pooled", "pairwise"):
            rs = [one(n, protocol, seed) for seed in range(args.seeds)]
            med = {k: statistics.median(r[k] for r in rs) for k in rs[0]}
            print(f"| {n} | {protocol} | {med['time']:.0f} | {med['rounds']:.0f} "
                  f"({med['moving']:.0f}) | {med['msgs']:.1f} | {med['wall_ms']:.1f} | "
                  f"{med['swaps']:.1f} | {100 * med['top']:.0f} % |", flush=True)


if __name__ == "__main__":
    main()
