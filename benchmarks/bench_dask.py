"""A study on a dask.distributed cluster against the local pool: the same rows, and what the
cluster costs per run.

Run by hand (needs the ``dask`` extra)::

    python benchmarks/bench_dask.py [--study scenarios/paper_fig4.yaml] [--workers 2]
                                    [--repeats 3]

Each repeat runs, one after the other, ``mdcpp study STUDY --workers N`` (the local pool) and
``mdcpp study STUDY --executor dask --scheduler ADDRESS`` against a ``LocalCluster`` of ``N``
worker processes (one thread each, started by this script before the repeats and kept for
all of them, as a user's cluster is), each a whole process timed from start to exit. It checks
that both ``runs.csv`` hold the same rows (every column but ``wall_s``, the run's own wall time),
and prints per repeat and as medians: both wall times, the runs' summed ``wall_s`` (the
simulations themselves), and the dask run's overhead per run, (dask wall - local wall) / runs.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rows(path: Path) -> tuple[list[dict], float]:
    """The rows of ``runs.csv`` without ``wall_s``, sorted, and the summed ``wall_s``."""
    with path.open(newline="", encoding="utf-8") as f:
        got = list(csv.DictReader(f))
    walls = sum(float(r.pop("wall_s")) for r in got)
    return sorted(got, key=lambda r: (r["arm"], r["sweep_value"], int(r["trial"]))), walls


def study(args: list[str], out: Path) -> float:
    """Run ``mdcpp study ... --out OUT --quiet``; its wall time, whole process."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "study", *args, "--out",
                           str(out), "--quiet"], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"mdcpp study {' '.join(args)} failed:\n{done.stderr}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(ROOT / "scenarios" / "paper_fig4.yaml"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    try:
        from dask.distributed import LocalCluster
    except ImportError:
        raise SystemExit("needs dask.distributed: pip install 'mdcpp-sim[dask]'") from None
    print("| repeat | runs | local pool (s) | dask (s) | runs' own wall (s) | dask overhead "
          "per run (ms) |\n| --- | --- | --- | --- | --- | --- |", flush=True)
    local_walls, dask_walls, overheads = [], [], []
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, \
            tempfile.TemporaryDirectory(prefix="bench-dask-") as tmp:
        for k in range(args.repeats):
            local_out, dask_out = Path(tmp) / f"local-{k}", Path(tmp) / f"dask-{k}"
            local = study([args.study, "--workers", str(args.workers)], local_out)
            on_dask = study([args.study, "--executor", "dask", "--scheduler",
                             cluster.scheduler_address], dask_out)
            (a, own), (b, _) = rows(local_out / "runs.csv"), rows(dask_out / "runs.csv")
            if a != b:
                raise SystemExit(f"repeat {k}: the dask rows differ from the local pool's")
            per_run = 1000 * (on_dask - local) / len(a)
            local_walls.append(local)
            dask_walls.append(on_dask)
            overheads.append(per_run)
            print(f"| {k + 1} | {len(a)} | {local:.1f} | {on_dask:.1f} | {own:.1f} | "
                  f"{per_run:+.1f} |", flush=True)
    print(f"| median | | {statistics.median(local_walls):.1f} | "
          f"{statistics.median(dask_walls):.1f} | | {statistics.median(overheads):+.1f} |")
    print("\nEvery repeat's runs.csv was the same on both, but for wall_s.")


if __name__ == "__main__":
    main()
