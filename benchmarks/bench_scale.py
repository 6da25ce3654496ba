"""How `mdcpp run` scales: wall time, peak memory and simulated seconds per wall second, whole
process, from 16x16 cells with 4 robots to 128x128 with 64, 256x256 with 256 and 300x300 with 2.

CPU time (user + system, all threads) is reported beside wall time: on a machine shared with
other work the wall time is inflated, the CPU time much less.

Run by hand::

    python benchmarks/bench_scale.py [--sizes 16x16/4,32x32/8] [--algorithms sweeping,mdcpp]
                                     [--timeout 60] [--out benchmarks/scale]

Each case is one ``mdcpp run SCENARIO --algorithm A --no-figures --no-report --out TMP``
process. The 128x128/64 case is ``scenarios/scale_128_64.yaml``; the others are made from it
with the same rules: cells of 10 m, the paper's four robots' speeds (Table 1) repeated to the
team size, all starting at the lower-left corner, speeds jittered 50-150 %, 25 % of the cells
targets in 8 clusters. Peak memory is the child's maximum resident set and CPU its user and
system time (``os.wait4``). A run
still going after ``--timeout`` seconds is interrupted (SIGINT, then SIGKILL) and reported as
"not finished in N s" with the cells covered so far, counted from its trace.

Writes ``scale.csv`` and ``scale.png`` (wall time against cells and against robots, log-log,
per algorithm) in ``--out`` and prints the table as Markdown, with the messages each run sent
(publications, and the copies the router delivered: a broadcast is one copy per robot in range)
and each algorithm's fitted growth exponent (the slope of log wall time against log cells over
the runs that finished).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml
from page import write_page

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios" / "scale_128_64.yaml"
SIZES = "16x16/4,32x32/8,64x64/16,128x128/32,128x128/64,256x256/256,300x300/2"


@dataclass
class Row:
    """One case's measurements (``finished`` False: interrupted at the timeout)."""

    size: str
    cells: int
    robots: int
    algorithm: str
    finished: bool
    wall_s: float
    cpu_s: float  # the child's user + system time (all its threads): what load does not inflate
    peak_mib: float
    sim_s: float
    sim_per_wall: float
    cells_covered: int
    completed: bool
    messages: int  # publications (result.json messages.sent); 0 if the run wrote no result
    copies: int  # copies the router delivered (messages.copies)


def parse_size(text: str) -> tuple[int, int, int]:
    """``NXxNY/ROBOTS`` as (nx, ny, robots)."""
    try:
        grid, robots = text.split("/")
        nx, ny = grid.lower().split("x")
        return int(nx), int(ny), int(robots)
    except ValueError:
        raise SystemExit(f"--sizes: {text!r} is not NXxNY/ROBOTS (e.g. 64x64/16)") from None


def scenario(nx: int, ny: int, robots: int) -> dict:
    """The shipped 128x128/64 scenario resized to ``nx`` x ``ny`` cells and ``robots`` robots."""
    doc = yaml.safe_load(SHIPPED.read_text())
    team = doc["robots"]["team"]
    doc["name"] = f"scale-{nx}x{ny}-{robots}"
    doc["grid"].update(nx=nx, ny=ny)
    doc["targets"]["random"].update(count=nx * ny // 4, spread=max(2.0, nx / 10))
    doc["robots"]["team"] = [dict(team[k % 4], id=k + 1) for k in range(robots)]
    return doc


def covered_so_far(trace: Path) -> tuple[int, float]:
    """Cells covered and the last simulated time in a (possibly cut-off) trace."""
    cells, t = 0, 0.0
    if not trace.exists():
        return cells, t
    with trace.open(encoding="utf-8", errors="replace") as f:
        for line in f:
            try:
                event = json.loads(line)
            except ValueError:  # the last line of an interrupted run may be cut
                continue
            t = max(t, float(event.get("t", t)))
            cells += event.get("type") == "covered"
    return cells, t


def run_case(path: Path, algorithm: str, out: Path, timeout: float
             ) -> tuple[bool, float, float, float]:
    """Run one case; (finished, wall seconds, CPU seconds, peak MiB)."""
    cmd = [sys.executable, "-m", "mdcpp_sim.cli", "run", str(path), "--algorithm", algorithm,
           "--no-figures", "--no-report", "--quiet", "--out", str(out)]
    t0 = time.perf_counter()
    child = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    finished, stop_sent = True, None
    while True:
        pid, status, usage = os.wait4(child.pid, os.WNOHANG)
        if pid:
            break
        now = time.perf_counter()
        if stop_sent is None and now - t0 > timeout:
            finished, stop_sent = False, now
            child.send_signal(signal.SIGINT)  # the run writes its partial trace and result
        elif stop_sent is not None and now - stop_sent > 15:
            child.kill()
        time.sleep(0.02)
    wall = time.perf_counter() - t0 if finished else timeout
    child.returncode = os.waitstatus_to_exitcode(status)
    cpu = usage.ru_utime + usage.ru_stime
    return finished, wall, cpu, usage.ru_maxrss / 1024  # ru_maxrss is in KiB on Linux


def measure(size: str, algorithm: str, timeout: float, tmp: Path) -> Row:
    nx, ny, robots = parse_size(size)
    if (nx, ny, robots) == (128, 128, 64):
        path = SHIPPED
    else:
        path = tmp / f"scale_{nx}x{ny}_{robots}.yaml"
        path.write_text(yaml.safe_dump(scenario(nx, ny, robots), sort_keys=False))
    out = tmp / f"run-{nx}x{ny}-{robots}-{algorithm}"
    finished, wall, cpu, peak = run_case(path, algorithm, out, timeout)
    covered, t = covered_so_far(out / "trace.jsonl")
    completed, messages, copies = False, 0, 0
    if (out / "result.json").exists():  # an interrupted run writes its result too
        r = json.loads((out / "result.json").read_text())
        completed = bool(r["completed"])
        t = float(r["coverage_time_s"] if completed else r["end_time_s"])
        covered = int(r["cells_covered"])
        messages, copies = int(r["messages"]["sent"]), int(r["messages"]["copies"])
    return Row(size, nx * ny, robots, algorithm, finished, round(wall, 2), round(cpu, 2),
               round(peak, 1),
               round(t, 1), round(t / wall, 1), covered, completed, messages, copies)


def growth_exponent(rows: list[Row]) -> float | None:
    """Slope of log(wall) against log(cells) over the finished runs (None: fewer than two)."""
    done = [r for r in rows if r.finished]
    if len({r.cells for r in done}) < 2:
        return None
    x = np.log([r.cells for r in done])
    y = np.log([r.wall_s for r in done])
    return float(np.polyfit(x, y, 1)[0])


def markdown(rows: list[Row], timeout: float) -> str:
    lines = ["| cells | robots | algorithm | wall (s) | CPU (s) | peak memory (MiB) "
             "| simulated/wall | cells covered | messages | copies |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = f"{r.wall_s:.1f}" if r.finished else f"not finished in {timeout:.0f} s"
        cover = f"{r.cells_covered} / {r.cells}" + ("" if r.completed or not r.finished
                                                     else " (incomplete)")
        lines.append(f"| {r.size.split('/')[0]} | {r.robots} | {r.algorithm} | {wall} "
                     f"| {r.cpu_s:.1f} | {r.peak_mib:.0f} | {r.sim_per_wall:.0f} | {cover} "
                     f"| {r.messages:,} | {r.copies:,} |")
    for alg in dict.fromkeys(r.algorithm for r in rows):
        k = growth_exponent([r for r in rows if r.algorithm == alg])
        fitted = "n/a (fewer than two finished sizes)" if k is None else f"cells^{k:.2f}"
        lines.append(f"\n{alg}: wall time grows as {fitted} over the finished runs")
    return "\n".join(lines)


def plot(rows: list[Row], path: Path, timeout: float) -> None:
    """Wall time against cells and against robots, log-log; an unfinished run is an open
    marker at the timeout."""
    from mdcpp_sim.output.figures import plt, robot_colour, save_png

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), dpi=100, sharey=True)
    for ax, x, other in ((axes[0], "cells", "robots"), (axes[1], "robots", "cells")):
        for k, alg in enumerate(dict.fromkeys(r.algorithm for r in rows)):
            mine = [r for r in rows if r.algorithm == alg]
            colour = robot_colour(k)
            done = [r for r in mine if r.finished]
            ax.plot([getattr(r, x) for r in done], [r.wall_s for r in done], "o-",
                    color=colour, label=alg)
            cut = [r for r in mine if not r.finished]
            if cut:
                ax.plot([getattr(r, x) for r in cut], [r.wall_s for r in cut], "^",
                        mfc="none", color=colour, ms=9,
                        label=f"{alg}: not finished in {timeout:.0f} s")
            for r in mine:
                ax.annotate(f"{getattr(r, other)}", (getattr(r, x), r.wall_s),
                            textcoords="offset points", xytext=(4, -10), fontsize=7,
                            color=colour)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.margins(x=0.12)  # room for the labels of the largest case
        ax.set_xlabel(x)
        ax.set_title(f"against {x} (numbers: {other})", fontsize=10)
        ax.grid(True, which="both", lw=0.3, color="#cccccc")
    axes[0].set_ylabel("wall time, whole process (s)")
    axes[0].legend(fontsize=8, frameon=False)
    fig.suptitle("mdcpp run at scale", fontsize=11)
    fig.tight_layout()
    save_png(fig, path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default=SIZES, help=f"comma-separated NXxNY/ROBOTS (default {SIZES})")
    p.add_argument("--algorithms", default="sweeping,mdcpp", help="comma-separated")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per run (default 60)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "scale",
                   help="folder for scale.csv and scale.png")
    p.add_argument("--write", type=Path, metavar="PATH",
                   help="also write the table and the plot as a stamped Markdown page "
                        "(docs/benchmarks/scale.md is made so)")
    args = p.parse_args()
    if not args.timeout > 0 or math.isinf(args.timeout):
        raise SystemExit("--timeout: give a positive number of seconds")
    sizes = [s.strip() for s in args.sizes.split(",") if s.strip()]
    for s in sizes:
        parse_size(s)
    args.out.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        for size in sizes:
            for alg in args.algorithms.split(","):
                rows.append(measure(size, alg.strip(), args.timeout, Path(tmp)))
                print(f"{size} {alg}: {rows[-1]}", file=sys.stderr, flush=True)
    with (args.out / "scale.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
        w.writeheader()
        w.writerows(asdict(r) for r in rows)
    plot(rows, args.out / "scale.png", args.timeout)
    print(markdown(rows, args.timeout))
    if args.write:
        figure = args.write.with_suffix(".png")
        figure.parent.mkdir(parents=True, exist_ok=True)
        plot(rows, figure, args.timeout)
        write_page(args.write, "How mdcpp run scales",
                   "One whole process per case (`mdcpp run --no-figures --no-report`); what "
                   "each column means: [the benchmark's docstring](../../benchmarks/"
                   "bench_scale.py) and [algorithms](../algorithms.md), \"Performance\".",
                   [*markdown(rows, args.timeout).splitlines(), "",
                    f"![wall time against cells and robots]({figure.name})"],
                   time.perf_counter() - t0)


if __name__ == "__main__":
    main()
