"""Whole `mdcpp run` processes, one checkout against another, side by side in one sitting.

Run by hand::

    python benchmarks/bench_whole_run.py --before ../old-checkout --after . [--repeats 7]

Each checkout needs its own virtual environment in ``.venv``. The runs alternate (before,
after, before, ...) so that machine load falls on both alike; it prints the median wall time of
the whole process (start-up, planning, the run, writing records) per scenario and algorithm,
and whether both gave the same ``result.json`` bytes.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

CASES = [("paper_fig3.yaml", "sweeping"), ("paper_fig3.yaml", "mdcpp"),
         ("paper_fig3.yaml", "mdcpp --agents spawn")]


def one(checkout: Path, scenario: str, algorithm: str, out: Path) -> float:
    alg, *extra = algorithm.split()
    cmd = [str(checkout / ".venv" / "bin" / "mdcpp"), "run", str(checkout / "scenarios" / scenario),
           "--algorithm", alg, *extra, "--no-figures", "--out", str(out)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, timeout=600, cwd=checkout)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", type=Path, required=True)
    p.add_argument("--after", type=Path, required=True)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args()
    print(f"{'case':36} {'before (s)':>11} {'after (s)':>10} {'after/before':>13}  same result")
    for scenario, algorithm in CASES:
        walls: dict[str, list[float]] = {"before": [], "after": []}
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.repeats):
                for side in ("before", "after"):
                    out = Path(tmp) / f"{side}-{k}"
                    walls[side].append(one(getattr(args, side).resolve(), scenario, algorithm, out))
            same = ((Path(tmp) / "before-0" / "result.json").read_bytes()
                    == (Path(tmp) / "after-0" / "result.json").read_bytes())
        b, a = statistics.median(walls["before"]), statistics.median(walls["after"])
        print(f"{scenario + ' ' + algorithm:36} {b:11.3f} {a:10.3f} {a / b:13.2f}  {same}")


if __name__ == "__main__":
    main()
