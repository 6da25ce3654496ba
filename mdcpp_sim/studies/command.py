"""``mdcpp study``: plan the runs, skip those already recorded, run the rest, summarise.

It runs the missing runs in worker processes (``spawn``: each run opens its own zenoh session,
and zenoh does not survive ``fork``) or on a dask.distributed cluster, appends each finished run
to ``runs.csv`` at once (flushed and fsynced), and finally writes ``summary.json``,
``summary.md``, the figures and ``report.html`` (the study page). Every check of the user's
input (the study file, the options, the scheduler address) comes before anything is written to
the out folder.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

from mdcpp_sim.errors import ExecutorError, InputError
from mdcpp_sim.studies.executors import connect_dask, run_dask, run_local
from mdcpp_sim.studies.plan import make_plan, trial_seed
from mdcpp_sim.studies.spec import load_study
from mdcpp_sim.studies.store import PlanCheck, Row, RunStore, prepare_out, study_columns


def run_study_command(args: Any) -> int:
    """``mdcpp study``: run what is missing, then write the summary and figures.

    Returns 0 when every planned run is recorded and none raised, 1 when some raised (their rows
    say why). Raises :class:`InputError` for bad input (exit 2), :class:`ExecutorError` when
    the executor failed (exit 1) and lets ``KeyboardInterrupt`` through (exit 130), after saying
    how to resume."""
    from tqdm import tqdm

    study = load_study(args.study)
    trials = args.trials if args.trials is not None else study.spec.trials
    if trials < 1:
        raise InputError(f"--trials {trials}: must be >= 1")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise InputError(f"--workers {workers}: must be >= 1")
    if args.executor == "dask" and not args.scheduler:
        raise InputError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if args.executor != "dask" and args.scheduler:
        raise InputError("--scheduler is only for --executor dask")
    out = args.out if args.out is not None else Path("runs") / f"study-{study.name}"
    plan = make_plan(study, trials)
    client = connect_dask(args.scheduler) if args.executor == "dask" else None
    try:
        prepare_out(out, study, trials)
        store = RunStore.open(out / "runs.csv",
                              study_columns(a.algorithm for a in study.spec.arms),
                              plan_check(study, plan))
    except BaseException:
        if client is not None:
            client.close()
        raise
    for note in store.notes:
        print(f"mdcpp study: {note}", file=sys.stderr)
    todo = [t for t in plan if t.key not in store.rows]
    where = "a local pool" if client is None else f"dask at {args.scheduler}"
    print(f"mdcpp study {study.name}: {len(plan)} runs ({trials} trials), "
          f"{len(plan) - len(todo)} already in {out / 'runs.csv'}, {len(todo)} to run on {where}",
          file=sys.stderr)
    t0 = time.perf_counter()
    if todo:
        with tqdm(total=len(plan), initial=len(plan) - len(todo), unit="run", desc=study.name,
                  file=sys.stderr, smoothing=0.05, mininterval=0.5, dynamic_ncols=True) as bar:

            def on_row(row: Row) -> None:
                store.append(row)
                bar.update(1)

            try:
                if client is not None:
                    run_dask(todo, client, on_row)
                else:
                    run_local(todo, workers, on_row)
            except (ExecutorError, KeyboardInterrupt):
                done = sum(1 for t in plan if t.key in store.rows)
                print(f"mdcpp study: {done} of {len(plan)} runs are recorded in "
                      f"{out / 'runs.csv'}: run the same command again to resume",
                      file=sys.stderr)
                raise
    elif client is not None:
        client.close()
    wall = time.perf_counter() - t0
    rows = [store.rows[t.key] for t in plan if t.key in store.rows]
    return _summarise(study, trials, out, rows, ran=len(todo), wall=wall)


def plan_check(study: Any, plan: list[Any]) -> PlanCheck:
    """What a row of ``study`` may hold: the plan's (arm, sweep value) pairs and trial seeds."""
    return PlanCheck({(t.arm, t.sweep_value): t.algorithm for t in plan},
                     lambda k: trial_seed(study.spec.seed, k))


def _summarise(study: Any, trials: int, out: Path, rows: list[Row], ran: int, wall: float) -> int:
    """Write ``summary.json``, ``summary.md`` and the figures; print the table."""
    from mdcpp_sim.output.records import write_json
    from mdcpp_sim.output.report import write_study_report
    from mdcpp_sim.studies.figures import write_study_figures
    from mdcpp_sim.studies.stats import markdown_table, summarise

    summary = summarise(rows, study.layout(), study.name, trials)
    write_json(out / "summary.json", summary)
    (out / "summary.md").write_text(markdown_table(summary), encoding="utf-8")
    figures = write_study_figures(out, summary, rows, study.layout())
    figures.append(write_study_report(out))
    errors = sum(1 for r in rows if r["error"])
    print(markdown_table(summary), end="")
    print(f"mdcpp study {study.name}: {ran} runs in {wall:.1f} s; {len(rows)} runs in "
          f"{out} (summary.json, {', '.join(p.name for p in figures)})", file=sys.stderr)
    if errors:
        print(f"mdcpp study: {errors} runs raised an error (see the 'error' column of "
              f"{out / 'runs.csv'}); remove their rows to retry them", file=sys.stderr)
        return 1
    return 0
