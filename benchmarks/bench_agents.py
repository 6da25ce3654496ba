"""paper_fig3 with MDCPP: in-process agents against four spawned agent processes.

Run by hand: ``python benchmarks/bench_agents.py [--seeds N]``. Prints, per mode, simulated
seconds per wall second (the run alone, after the agents joined) and the kernel's sync rounds
(steps in which at least one agent host ran) per simulated second. Spawned agents talk to the
kernel over zenoh on loopback, one round trip per sync round.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

FIG3 = str(Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml")


def one(mode: str, seed: int, out: Path) -> dict:
    cmd = [sys.executable, "-m", "mdcpp_sim.cli", "run", FIG3, "--seed", str(seed),
           "--agents", mode, "--no-figures", "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    timing = json.loads((out / "timing.json").read_text())
    result = (out / "result.json").read_bytes()
    return {"rate": timing["sim_per_wall"], "steps": timing["steps"] / timing["simulated_s"],
            "setup": timing["setup_s"], "result": result}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    rows: dict[str, list[dict]] = {"inprocess": [], "spawn": []}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            for mode in rows:
                rows[mode].append(one(mode, seed, Path(tmp) / f"{mode}-{seed}"))
            same = rows["inprocess"][-1]["result"] == rows["spawn"][-1]["result"]
            print(f"seed {seed}: in-process {rows['inprocess'][-1]['rate']:9,.0f}x, "
                  f"spawned {rows['spawn'][-1]['rate']:7,.0f}x; result.json identical: {same}")
    med = statistics.median
    for mode, rs in rows.items():
        print(f"{mode:>9}: median {med(r['rate'] for r in rs):9,.0f} simulated s per wall s, "
              f"{med(r['steps'] for r in rs):.2f} sync rounds per simulated s, "
              f"setup {med(r['setup'] for r in rs):.2f} s (session, agents joining)")


if __name__ == "__main__":
    main()
