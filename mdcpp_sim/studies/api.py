"""A study, from its file to its summary: what ``mdcpp study`` and :func:`mdcpp_sim.study` do.

:func:`study` plans the runs, skips those already recorded, runs the rest in worker processes
(``spawn``: each run opens its own zenoh session, and zenoh does not survive ``fork``) or on a
dask.distributed cluster, appends each finished run to ``runs.csv`` at once (flushed and
fsynced), and finally writes ``summary.json``, ``summary.md``, the figures and ``report.html``
(the study page). Every check of the input (the study file, the options, the scheduler
address) comes before anything is written to the out folder::

    import mdcpp_sim
    s = mdcpp_sim.study("scenarios/paper_fig4.yaml", trials=5, out="runs/fig4-5")
    [(r["arm"], r["coverage_time_s"]) for r in s.rows]
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mdcpp_sim.errors import ExecutorError, InputError, WriteError
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget
from mdcpp_sim.studies.executors import connect_dask, run_dask, run_local
from mdcpp_sim.studies.plan import make_plan, trial_seed
from mdcpp_sim.studies.spec import load_study
from mdcpp_sim.studies.store import (
    PlanCheck,
    Row,
    RunStore,
    check_out,
    clear_study,
    study_columns,
    write_record,
)


@dataclass
class StudyResult:
    """What a study produced: every planned run's ``runs.csv`` row recorded so far, in the
    plan's order (trial by trial), its ``summary.json``, its folder, how many runs this call
    ran and in how long, and the files it wrote besides."""

    rows: list[Row]
    summary: dict[str, Any]
    out: Path
    ran: int
    wall_s: float
    files: list[Path]

    @property
    def errors(self) -> int:
        """How many runs raised an error (their rows say why)."""
        return sum(1 for r in self.rows if r["error"])


def study(path: str | os.PathLike, *, out: str | os.PathLike | None = None,
          trials: int | None = None, workers: int | None = None, executor: str = "local",
          scheduler: str | None = None, progress: bool = True,
          budget: Budget | None = DEFAULT_BUDGET, overrides: Sequence[str] = (),
          seed: int | None = None, force: bool = False) -> StudyResult:
    """Run the study in ``path`` (its missing runs), then write its summary and figures.

    ``out`` defaults to ``runs/study-<name>``; ``trials`` to the file's; ``workers`` (local
    pool) to the CPU count; ``executor`` is ``local`` or ``dask`` (with ``scheduler``, its
    address); ``progress`` draws a progress bar, and says what is to run, on stderr.
    ``overrides`` (``--set``) change every run's scenario, ``seed`` replaces the study seed
    (:func:`~mdcpp_sim.studies.spec.load_study`); both are recorded in ``study.json`` and
    ``summary.json``. A folder ``out`` of the same study is resumed; ``force`` removes the
    study records in it first (:func:`~mdcpp_sim.studies.store.clear_study`) and starts
    afresh. Raises
    :class:`~mdcpp_sim.errors.InputError` for bad input, :class:`~mdcpp_sim.errors.ExecutorError`
    when the executor failed, :class:`~mdcpp_sim.errors.WriteError` when a record cannot be
    written (a full disk: ``error.txt`` if it can be), and lets ``KeyboardInterrupt`` through,
    after saying how to resume (the rows recorded stay). Every run's scenario must be within
    ``budget`` (:mod:`mdcpp_sim.scenario.budget`; None: no budget)."""
    loaded = load_study(path, budget, overrides, seed)
    trials = trials if trials is not None else loaded.spec.trials
    if trials < 1:
        raise InputError(f"--trials {trials}: must be >= 1")
    workers = workers if workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise InputError(f"--workers {workers}: must be >= 1")
    if executor not in ("local", "dask"):
        raise InputError(f"--executor {executor}: give local or dask")
    if executor == "dask" and not scheduler:
        raise InputError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if executor != "dask" and scheduler:
        raise InputError("--scheduler is only for --executor dask")
    out = Path(out) if out is not None else Path("runs") / f"study-{loaded.name}"
    plan = make_plan(loaded, trials)
    client = connect_dask(scheduler) if executor == "dask" else None
    try:
        return _study(loaded, plan, out, trials, workers, client, scheduler, progress, force)
    except WriteError as e:
        from mdcpp_sim.output.records import write_error_txt

        told = write_error_txt(out, f"{e}\n\nThe records left in {out} are whole (runs.csv "
                                    f"holds every run recorded so far): free some space (or "
                                    f"fix the folder) and run the same command again to "
                                    f"resume.\n") if out.is_dir() else "nothing written"
        raise WriteError(f"{e}; the records left are whole ({told})") from None


def _study(loaded: Any, plan: list[Any], out: Path, trials: int, workers: int, client: Any,
           scheduler: str | None, progress: bool, force: bool) -> StudyResult:
    """:func:`study` once its input is checked: the folder, the runs, the summary."""
    from tqdm import tqdm

    try:  # the whole folder is checked before anything is written to it
        check_out(out, loaded, force)
        if force:
            clear_study(out, loaded)
        store, repair = RunStore.read(out / "runs.csv",
                                      study_columns(a.algorithm for a in loaded.spec.arms),
                                      plan_check(loaded, plan))
        write_record(out, loaded, trials)
        repair()
    except BaseException:
        if client is not None:
            client.close()
        raise
    for note in store.notes:
        print(f"mdcpp study: {note}", file=sys.stderr)
    todo = [t for t in plan if t.key not in store.rows]
    where = "a local pool" if client is None else f"dask at {scheduler}"
    if progress:
        print(f"mdcpp study {loaded.name}: {len(plan)} runs ({trials} trials), "
              f"{len(plan) - len(todo)} already in {out / 'runs.csv'}, {len(todo)} to run on "
              f"{where}", file=sys.stderr)
    t0 = time.perf_counter()
    if todo:
        with tqdm(total=len(plan), initial=len(plan) - len(todo), unit="run", desc=loaded.name,
                  file=sys.stderr, smoothing=0.05, mininterval=0.5, dynamic_ncols=True,
                  disable=not progress) as bar:

            def on_row(row: Row) -> None:
                store.append(row)
                bar.update(1)

            try:
                if client is not None:
                    run_dask(todo, client, on_row)
                else:
                    run_local(todo, workers, on_row)
            except (ExecutorError, WriteError, KeyboardInterrupt):
                done = sum(1 for t in plan if t.key in store.rows)
                print(f"mdcpp study: {done} of {len(plan)} runs are recorded in "
                      f"{out / 'runs.csv'}: run the same command again to resume",
                      file=sys.stderr)
                raise
    elif client is not None:
        client.close()
    wall = time.perf_counter() - t0
    rows = [store.rows[t.key] for t in plan if t.key in store.rows]
    summary, files = _summarise(loaded, trials, out, rows)
    (out / "error.txt").unlink(missing_ok=True)  # an earlier attempt's: this one got through
    return StudyResult(rows, summary, out, len(todo), wall, files)


def plan_check(study: Any, plan: list[Any]) -> PlanCheck:
    """What a row of ``study`` may hold: the plan's (arm, sweep value) pairs and trial seeds."""
    return PlanCheck({(t.arm, t.sweep_value): t.algorithm for t in plan},
                     lambda k: trial_seed(study.spec.seed, k))


def _summarise(study: Any, trials: int, out: Path, rows: list[Row]
               ) -> tuple[dict[str, Any], list[Path]]:
    """Write ``summary.json``, ``summary.md``, the figures and the study page."""
    from mdcpp_sim.output.records import AtomicFile, write_json
    from mdcpp_sim.output.report import write_study_report
    from mdcpp_sim.studies.figures import write_study_figures
    from mdcpp_sim.studies.stats import markdown_table, summarise

    summary = summarise(rows, study.layout(), study.name, trials, seed=study.spec.seed,
                        overrides=study.overrides)
    write_json(out / "summary.json", summary)
    with AtomicFile(out / "summary.md") as tmp:
        tmp.write_text(markdown_table(summary), encoding="utf-8")
    files = write_study_figures(out, summary, rows, study.layout())
    files.append(write_study_report(out))
    return summary, files
