"""MDCPP on scenarios/paper_fig3.yaml: simulated seconds per wall second, messages, and where the
wall time goes (planning in the agents versus the bus).

Run by hand: ``python benchmarks/bench_mdcpp.py [--repeats N] [--set KEY=VALUE]...``.
Planning time is measured by wrapping the agents' planning functions (Lloyd, the swap step,
path planning); bus time is the time spent in ``Bus.settle`` (waiting for zenoh and routing).
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from collections import defaultdict
from pathlib import Path

import agents.mdcpp.driving
import agents.mdcpp.planning.offline
import agents.mdcpp.policies.pairwise
import agents.mdcpp.protocol.leader
from mdcpp_sim.comm.bus import Bus
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario

FIG3 = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"
SPENT: dict[str, float] = defaultdict(float)


def timed(label: str, fn):  # noqa: ANN001, ANN201 - a benchmark's wrapper
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            SPENT[label] += time.perf_counter() - t0

    return wrapper


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    offline, leader = agents.mdcpp.planning.offline, agents.mdcpp.protocol.leader
    pairwise = agents.mdcpp.policies.pairwise
    for module, name in ((offline, "lloyd"), (offline, "ccvt_partition"),
                         (leader, "swap_until_stable_counted"), (leader, "random_deal"),
                         (pairwise, "swap_pair"), (pairwise, "random_deal"),
                         (agents.mdcpp.driving, "plan_path")):
        setattr(module, name, timed("planning", getattr(module, name)))
    Bus.settle = timed("bus", Bus.settle)
    rates, walls, msgs, plan, bus = [], [], [], [], []
    for seed in range(args.repeats):
        SPENT.clear()
        sc = load_scenario(FIG3, ["algorithm.name=mdcpp", *args.overrides], seed=seed)
        t0 = time.perf_counter()
        with Simulation(sc) as simulation:
            out = simulation.run()
        wall = time.perf_counter() - t0
        r = out.result
        rates.append(r["end_time_s"] / wall)
        walls.append(wall)
        msgs.append(r["messages"]["sent"])
        plan.append(SPENT["planning"])
        bus.append(SPENT["bus"])
        print(f"seed {seed:3d}: {r['end_time_s']:8.1f} simulated s in {wall * 1e3:7.1f} ms "
              f"= {rates[-1]:9,.0f}x; {r['messages']['sent']:5d} messages, "
              f"{r['rounds']:3d} rounds; planning {SPENT['planning'] * 1e3:6.1f} ms, "
              f"bus {SPENT['bus'] * 1e3:6.1f} ms")
    med = statistics.median
    print(f"median: {med(rates):,.0f} simulated s per wall s; {med(msgs):.0f} messages; "
          f"of {med(walls) * 1e3:.0f} ms wall: planning {med(plan) * 1e3:.0f} ms, "
          f"bus {med(bus) * 1e3:.0f} ms, the rest (kernel and agents' logic) "
          f"{(med(walls) - med(plan) - med(bus)) * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
