"""Whole `mdcpp` processes, one checkout against another, side by side in one sitting.

Run by hand::

    python benchmarks/bench_whole_run.py --before ../old-checkout --after . [--repeats 7]
                                         [--cases paper,paper-figures,study] [--bytecode]

Each checkout needs its own virtual environment in ``.venv``. The runs alternate (before,
after, before, ...) so that machine load falls on both alike; it prints the median wall time
and the median CPU time (user + system of the process and its children, from ``os.wait4``:
what other work on a shared machine inflates much less than wall time) of the whole process
(start-up, planning, the run, writing records, exit) per case, the load average before and
after, and whether both gave the same ``result.json`` (or ``runs.csv``) bytes.

Cases (``--cases``, comma-separated): ``paper`` (``mdcpp run scenarios/paper_fig3.yaml
--no-figures``), ``paper-figures`` (the same with its figures), ``sweeping`` and ``spawn`` (the
paper's run with ``--algorithm sweeping`` or ``--agents spawn``, without figures) and ``study``
(``mdcpp study scenarios/paper_fig4.yaml --workers 2``: 700 runs, about a minute each);
``scale:NXxNY/R`` is ``benchmarks/bench_scale.py``'s scenario of that size (MDCPP, without
figures or report; ``scale:128x128/64`` is ``scenarios/scale_128_64.yaml``) and
``loss:NXxNY/R`` the same with ``comm.loss`` Bernoulli 0.1.

Python writes no bytecode when ``PYTHONDONTWRITEBYTECODE`` is set (the shells of this project's
sessions set it), and every run then compiles every module again; the runs here unset it unless
``--no-bytecode``, so that they measure what a user's installation does.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

CASES: dict[str, tuple[list[str], str]] = {
    "paper": (["run", "scenarios/paper_fig3.yaml", "--no-figures"], "result.json"),
    "paper-figures": (["run", "scenarios/paper_fig3.yaml"], "result.json"),
    "sweeping": (["run", "scenarios/paper_fig3.yaml", "--algorithm", "sweeping",
                  "--no-figures"], "result.json"),
    "spawn": (["run", "scenarios/paper_fig3.yaml", "--agents", "spawn", "--no-figures"],
              "result.json"),
    "study": (["study", "scenarios/paper_fig4.yaml", "--workers", "2"], "runs.csv"),
}
"""Each case: the ``mdcpp`` arguments (paths relative to the checkout) and the file compared."""


def scale_case(case: str, tmp: Path) -> tuple[list[str], str]:
    """The arguments of a ``scale:`` or ``loss:`` case, its scenario written into ``tmp``."""
    import yaml
    from bench_scale import SHIPPED, parse_size, scenario

    kind, _, size = case.partition(":")
    nx, ny, robots = parse_size(size)
    doc = (yaml.safe_load(SHIPPED.read_text()) if (nx, ny, robots) == (128, 128, 64)
           else scenario(nx, ny, robots))
    if kind == "loss":
        doc.setdefault("comm", {})["loss"] = {"model": "bernoulli", "p": 0.1}
    path = tmp / f"{kind}_{nx}x{ny}_{robots}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return ["run", str(path), "--algorithm", "mdcpp", "--no-figures", "--no-report"], \
        "result.json"


def one(checkout: Path, args: list[str], out: Path, env: dict[str, str]) -> tuple[float, float]:
    """Run ``mdcpp ARGS --out OUT`` in ``checkout``: (wall seconds, CPU seconds)."""
    cmd = [str(checkout / ".venv" / "bin" / "mdcpp"), *args, "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=checkout, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {proc.returncode}")
    return wall, usage.ru_utime + usage.ru_stime


def _content(path: Path) -> object:
    """What must be equal: the bytes of ``result.json``; the rows of ``runs.csv`` without
    their ``wall_s`` (a run's wall time)."""
    if path.suffix != ".csv":
        return path.read_bytes()
    with path.open(newline="", encoding="utf-8") as f:
        return sorted(tuple(sorted((k, v) for k, v in row.items() if k != "wall_s"))
                      for row in csv.DictReader(f))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", type=Path, required=True)
    p.add_argument("--after", type=Path, required=True)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--cases", default="paper,sweeping,spawn",
                   help=f"comma-separated, of {', '.join(CASES)}")
    p.add_argument("--no-bytecode", action="store_true",
                   help="keep PYTHONDONTWRITEBYTECODE as it is in the environment")
    args = p.parse_args()
    env = dict(os.environ)
    if not args.no_bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'case':22} {'before wall':>12} {'after wall':>11} {'before CPU':>11} "
          f"{'after CPU':>10} {'after/before':>13}  same result")
    for case in args.cases.split(","):
        walls: dict[str, list[float]] = {"before": [], "after": []}
        cpus: dict[str, list[float]] = {"before": [], "after": []}
        with tempfile.TemporaryDirectory() as tmp:
            cmd, compared = CASES[case] if case in CASES else scale_case(case, Path(tmp))
            for side in ("before", "after"):  # a first run each writes bytecode, not timed
                one(getattr(args, side).resolve(), cmd, Path(tmp) / f"{side}-warm", env)
            for k in range(args.repeats):
                for side in ("before", "after"):
                    out = Path(tmp) / f"{side}-{k}"
                    wall, cpu = one(getattr(args, side).resolve(), cmd, out, env)
                    walls[side].append(wall)
                    cpus[side].append(cpu)
            same = (_content(Path(tmp) / "before-0" / compared)
                    == _content(Path(tmp) / "after-0" / compared))
        b, a = statistics.median(walls["before"]), statistics.median(walls["after"])
        bc, ac = statistics.median(cpus["before"]), statistics.median(cpus["after"])
        print(f"{case:22} {b:12.3f} {a:11.3f} {bc:11.3f} {ac:10.3f} {a / b:13.2f}  {same}")
        print(f"{'':22} walls before {' '.join(f'{x:.3f}' for x in walls['before'])}; "
              f"after {' '.join(f'{x:.3f}' for x in walls['after'])}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
