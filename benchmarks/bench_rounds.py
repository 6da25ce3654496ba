"""The cost of Algorithm 2's rounds against the size of the component, for both protocols.

Run by hand: ``python benchmarks/bench_rounds.py [--sizes 2,4,8,16,32,64] [--seeds N]
[--protocols pooled,flood,pairwise] [--write docs/benchmarks/rounds.md]``.

Each size ``n`` is one component: ``n`` robots (Table 1's four kinds in turn) on a square field
of about 25 cells per robot (10 m cells), 25 % of them targets, unlimited range (every robot
hears every other), the default latency, robots waiting when idle. ``pooled`` rounds span the
component (``max_hops: unlimited``, ``relaying: pruned``: the defaults); ``flood`` is pooled
rounds with ``relaying: flood`` (every free robot passes each discover on); ``pairwise``
exchanges are two neighbours at a time. Per size and protocol, medians over the seeds:

- rounds per run: committed rounds (a pairwise exchange is one), and how many moved a cell;
- messages per round: every publication of the run (``messages.sent``, incl. the rounds that
  aborted or found nobody) over the committed rounds, and the copies the router delivered
  (``messages.copies``: a broadcast is one copy per robot in range) over the same rounds;
- relayed discovers per round (``relay:discover`` publications);
- wall ms per round: the run's whole wall time (kernel, bodies, every agent) over the committed
  rounds: an upper bound on what a round costs, comparable between the protocols;
- swap evaluations per round (``algorithm.robots[*].swap_pairs`` summed), and the share of them the
  robot that computed most did (pooled: the leaders; pairwise: the smaller ids).

``--write PATH`` also writes the table as a page stamped with the command, commit, date and
machine (``docs/benchmarks/rounds.md`` is made so).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path
from typing import Any

from page import write_page

from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import validate_scenario

KINDS = [
    {"v_max": 3.0, "v_det": 1.0, "v_int": 0.10},
    {"v_max": 2.0, "v_det": 0.8, "v_int": 0.12},
    {"v_max": 5.0, "v_det": 0.6, "v_int": 0.08},
    {"v_max": 4.0, "v_det": 0.12, "v_int": 0.06},
]


PROTOCOLS = {"pooled": {"protocol": "pooled"},
             "flood": {"protocol": "pooled", "relaying": "flood"},
             "pairwise": {"protocol": "pairwise"}}


def scenario(n: int, protocol: str, seed: int) -> dict[str, Any]:
    side = max(4, math.ceil(math.sqrt(25 * n)))
    options = PROTOCOLS[protocol]
    return {
        "name": f"rounds-{n}", "seed": seed,
        "grid": {"nx": side, "ny": side, "cell": 10.0},
        "targets": {"random": {"count": side * side // 4, "layout": "clustered"}},
        "robots": {"start": [0.0, 0.0], "jitter": 0.5,
                   "team": [{"id": k + 1, **KINDS[k % 4]} for k in range(n)]},
        "comm": {"range": "unlimited"},
        "algorithm": {"name": "mdcpp", **options,
                      **({"max_hops": "unlimited"} if protocol != "pairwise" else {})},
    }


def one(n: int, protocol: str, seed: int) -> dict[str, float]:
    sc = validate_scenario(scenario(n, protocol, seed))
    t0 = time.perf_counter()
    with Simulation(sc) as sim:
        r = sim.run().result
    wall = time.perf_counter() - t0
    inv = r["invariants"]
    assert r["completed"] and inv["double_covered_cells"] == inv["ownership_violations"] == 0, (
        r["reason"], inv)
    rounds = max(1, r["algorithm"]["rounds"])
    swaps = [x["swap_pairs"] for x in r["algorithm"]["robots"]]
    return {"rounds": r["algorithm"]["rounds"], "moving": r["algorithm"]["rounds_moving_cells"],
            "msgs": r["messages"]["sent"] / rounds, "copies": r["messages"]["copies"] / rounds,
            "relays": r["messages"]["by_kind"].get("relay:discover", {"sent": 0})["sent"]
            / rounds, "wall_ms": 1000 * wall / rounds,
            "swaps": sum(swaps) / rounds, "top": max(swaps) / max(1, sum(swaps)),
            "time": r["coverage_time_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="2,4,8,16,32,64")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--protocols", default="pooled,flood,pairwise")
    ap.add_argument("--write", type=Path, metavar="PATH",
                    help="also write the table as a stamped Markdown page")
    args = ap.parse_args()
    protocols = args.protocols.split(",")
    if unknown := [p for p in protocols if p not in PROTOCOLS]:
        ap.error(f"--protocols: unknown {', '.join(unknown)} (known: {', '.join(PROTOCOLS)})")
    t0 = time.perf_counter()
    lines = ["| robots | protocol | coverage time (s) | rounds per run (moving cells) | messages "
             "per round | copies per round | relayed discovers per round | wall ms per round "
             "| swap evaluations per round | most by one robot |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    print(*lines, sep="\n")
    for n in (int(s) for s in args.sizes.split(",")):
        for protocol in protocols:
            rs = [one(n, protocol, seed) for seed in range(args.seeds)]
            med = {k: statistics.median(r[k] for r in rs) for k in rs[0]}
            lines.append(
                f"| {n} | {protocol} | {med['time']:.0f} | {med['rounds']:.0f} "
                f"({med['moving']:.0f}) | {med['msgs']:.1f} | {med['copies']:.1f} | "
                f"{med['relays']:.1f} | {med['wall_ms']:.1f} | {med['swaps']:.1f} | "
                f"{100 * med['top']:.0f} % |")
            print(lines[-1], flush=True)
    if args.write:
        write_page(args.write, "Round cost against the size of the component",
                   "Medians over the seeds; what each column means: [the benchmark's "
                   "docstring](../../benchmarks/bench_rounds.py) and "
                   "[algorithms](../algorithms.md), \"Round cost against the size of the "
                   "component\".", lines, time.perf_counter() - t0)


if __name__ == "__main__":
    main()
