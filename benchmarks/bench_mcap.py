"""What ``--mcap`` costs: ``timing.json``'s ``run_s`` (which includes recording ``run.mcap``)
with and without it, and the sizes of ``run.mcap`` and ``trace.jsonl``.

Run by hand (needs the viz extra)::

    python benchmarks/bench_mcap.py [--repeats 5] [SCENARIO --set KEY=VALUE ...]

The runs alternate (plain, --mcap, plain, ...) so that machine load falls on both alike; it
prints the median ``run_s`` of each, their ratio and the file sizes (``docs/foxglove.md``
quotes them).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one(args: list[str], out: Path, mcap: bool) -> float:
    cmd = [sys.executable, "-m", "mdcpp_sim.cli", "run", *args, "--no-figures", "--out",
           str(out), *(["--mcap"] if mcap else [])]
    subprocess.run(cmd, check=True, capture_output=True, timeout=1200)
    return json.loads((out / "timing.json").read_text())["run_s"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("run", nargs="*", default=[str(ROOT / "scenarios" / "paper_fig3.yaml")],
                   help="mdcpp run's scenario and options (default: paper_fig3)")
    args = p.parse_args()
    runs: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            for mcap in (False, True):
                runs[mcap].append(one(args.run, Path(tmp) / f"{mcap}-{k}", mcap))
        sizes = {name: (Path(tmp) / "True-0" / name).stat().st_size
                 for name in ("trace.jsonl", "run.mcap")}
    plain, mcap = statistics.median(runs[False]), statistics.median(runs[True])
    print(f"run_s: {plain:.3f} s plain, {mcap:.3f} s with --mcap ({mcap / plain:.2f} x); "
          f"trace.jsonl {sizes['trace.jsonl'] / 1e3:.0f} kB, run.mcap "
          f"{sizes['run.mcap'] / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
