"""One run of a study, in a worker process: the scenario in, a ``runs.csv`` row out."""

from __future__ import annotations

import gc
import hashlib
import json
import time
import traceback
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from mdcpp_sim.scenario import algorithm_spec, validate_scenario
from mdcpp_sim.studies.plan import RunTask
from mdcpp_sim.studies.store import RUNS_SCHEMA, Row, make_row


def targets_digest(cells: Iterable[Sequence[int]]) -> str:
    """A short hash of a set of target cells (equal across the arms of one trial: CRN)."""
    blob = json.dumps(sorted([int(i), int(j)] for i, j in cells), separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def prepare_worker() -> None:
    """A pool worker's start (``initializer``): import what every run needs, every agent class
    included, then freeze those objects out of the cyclic garbage collector's reach.

    They live as long as the worker, and without the freeze each of the worker's full
    collections walks them all again (``mdcpp_sim.cli.freeze_imports`` does the same for one
    run)."""
    from mdcpp_sim.runner.runs import run  # noqa: F401 (imported to be frozen)
    from mdcpp_sim.scenario import AlgorithmUnavailable, algorithm_spec, installed

    for name in installed():
        try:
            algorithm_spec(name).agent_class()
        except (AlgorithmUnavailable, ImportError, AttributeError):
            pass  # a broken plugin fails only the runs that name it, with its error
    gc.freeze()


def result_row(r: dict[str, Any]) -> dict[str, Any]:
    """The figures of a ``runs.csv`` row from a run's ``result.json``: the kernel's, and those
    its algorithm's spec names (``columns``)."""
    msgs = r.get("messages") or {}
    section = r["algorithm"]
    return {
        "completed": r["completed"], "reason": r["reason"],
        "coverage_time_s": r["coverage_time_s"], "end_time_s": r["end_time_s"],
        "total_distance_m": r["total_distance_m"],
        **{k: r[k] for k in ("fluid_bound_s", "ratio_to_fluid_bound", "blind_bound_s",
                             "ratio_to_blind_bound")},
        "messages_sent": msgs.get("sent", 0), "messages_delivered": msgs.get("delivered", 0),
        "messages_dropped": sum((msgs.get("dropped") or {}).values()),
        "ownership_violations": r["invariants"]["ownership_violations"],
        "double_covered_cells": r["invariants"]["double_covered_cells"],
        "cells_covered": r["cells_covered"], "cells_total": r["cells_total"],
        "targets_sha": targets_digest(r["targets"]),
        **{c.name: c.value(section) for c in algorithm_spec(section["name"]).columns},
    }


def execute_run(task: RunTask) -> Row:
    """Run one task in this process (the run API, no folder: no trace, no figures) and return
    its ``runs.csv`` row.

    An exception from the run becomes a row with ``completed`` false and the error, so that one
    failing run does not stop the study."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"schema_version": RUNS_SCHEMA, "arm": task.arm,
                           "sweep_value": task.sweep_value, "trial": task.trial,
                           "seed": task.seed, "algorithm": task.algorithm}
    try:
        from mdcpp_sim.runner.runs import run

        sc = validate_scenario(task.scenario, f"<{task.arm} trial {task.trial}>",
                               budget=None)  # checked against the budget when planned
        row.update(result_row(run(sc, keep_trace=False, say=lambda text: None).result))
    except Exception as e:  # recorded, not raised: the study goes on
        tb = traceback.extract_tb(e.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        row.update(completed=False, reason="error", error=f"{type(e).__name__}: {e}{where}")
    row["wall_s"] = round(time.perf_counter() - t0, 4)
    return make_row(row)
