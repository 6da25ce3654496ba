"""Studies: many seeded trials of a base scenario across arms, run in parallel, resumable.

A study file (``docs/studies.md``) names a base scenario, arms (a label, an algorithm and
``--set``-style overrides), a trial count, a study seed and optionally a sweep (one override key
over a list of values, crossed with the arms that do not opt out). :func:`run_study_command` is
``mdcpp study``: it plans every run, skips those already in the out folder's ``runs.csv``, runs
the rest in worker processes (``spawn``: each run opens its own zenoh session, and zenoh does not
survive ``fork``) or on a dask.distributed cluster, appends each finished run to ``runs.csv`` at
once (flushed and fsynced), and finally writes ``summary.json``, ``summary.md`` and the figures.

Common random numbers: trial k's run seed depends on the study seed and k only, never on the arm,
so every arm of trial k draws the same target cells and the same jitter factors (the kernel
derives both from named streams of the run seed).
"""

from __future__ import annotations

import copy
import csv
import difflib
import hashlib
import io
import json
import multiprocessing
import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mdcpp_sim import __version__
from mdcpp_sim.scenario import (
    ScenarioError,
    apply_override,
    parse_override,
    read_yaml,
    validate_scenario,
)
from mdcpp_sim.studies.stats import Layout, sweep_label

# --- the study file ---------------------------------------------------------------------------

_NAME = re.compile(r"^[A-Za-z0-9_.\-]{1,80}$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class ArmSpec(_Strict):
    """One arm: a label, the robots' algorithm and overrides of the base scenario."""

    label: Annotated[str, Field(min_length=1, max_length=80)]
    algorithm: Literal["sweeping", "mdcpp"]
    overrides: list[str] = Field(default_factory=list, alias="set")
    sweep: bool = True  # false: run once per trial, outside the sweep (e.g. a baseline floor)


class SweepSpec(_Strict):
    """One override key over a list of values, crossed with the swept arms."""

    key: Annotated[str, Field(min_length=1)]
    values: Annotated[list[Any], Field(min_length=1)]
    label: str | None = None  # axis label of the sweep figure (default: the key)

    @model_validator(mode="after")
    def _distinct(self) -> SweepSpec:
        labels = [sweep_label(v) for v in self.values]
        for k, lab in enumerate(labels):
            if lab in labels[:k]:
                raise _FieldError(f"sweep.values[{k}]", f"{lab} is listed twice")
        return self


class StudySpec(_Strict):
    """A study file, validated."""

    name: Annotated[str, Field(min_length=1)]
    base: Annotated[str, Field(min_length=1)]  # the base scenario, relative to the study file
    seed: Annotated[int, Field(ge=0)] = 0
    trials: Annotated[int, Field(ge=1, le=1_000_000)]
    baseline: str | None = None  # the arm the others are compared with
    overrides: list[str] = Field(default_factory=list, alias="set")  # applied to every arm first
    arms: Annotated[list[ArmSpec], Field(min_length=1)]
    sweep: SweepSpec | None = None

    @model_validator(mode="after")
    def _cross_checks(self) -> StudySpec:
        if not _NAME.match(self.name):
            raise _FieldError("name", "use letters, digits, '.', '_' and '-' only (it names the "
                                      "out folder)")
        labels = [a.label for a in self.arms]
        for k, lab in enumerate(labels):
            if lab in labels[:k]:
                raise _FieldError(f"arms[{k}].label", f"{lab!r} is used by another arm")
        if self.baseline is not None and self.baseline not in labels:
            hint = difflib.get_close_matches(self.baseline, labels, n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else f"; arms are {labels}"
            raise _FieldError("baseline", f"no arm labelled {self.baseline!r}{more}")
        if self.sweep is not None and not any(a.sweep for a in self.arms):
            raise _FieldError("arms", "every arm opts out of the sweep (sweep: false)")
        return self

    def definition(self) -> dict[str, Any]:
        """The definition as plain data, without ``trials`` (which may change on a resume)."""
        d = self.model_dump(mode="json", by_alias=True)
        d.pop("trials")
        return d


class _FieldError(ValueError):
    def __init__(self, path: str, msg: str) -> None:
        super().__init__(msg)
        self.path, self.msg = path, msg


_FIELDS: dict[str, type[BaseModel]] = {"": StudySpec, "arms": ArmSpec, "sweep": SweepSpec}


def _path_text(loc: Sequence[Any]) -> str:
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else ("." if out else "") + str(p)
    return out or "(top level)"


def _error_line(err: dict[str, Any], source: str) -> str:
    loc = [p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
    exc = (err.get("ctx") or {}).get("error")
    if isinstance(exc, _FieldError):
        return f"{source}: {exc.path}: {exc.msg}"
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "missing":
        msg = "required key is missing"
    elif kind == "extra_forbidden":
        parent = next((str(p) for p in reversed(loc[:-1]) if isinstance(p, str)), "")
        model = _FIELDS.get(parent, StudySpec)
        known = [f.alias or n for n, f in model.model_fields.items()]
        hint = difflib.get_close_matches(str(loc[-1]), known, n=1)
        msg = "unknown key" + (f" (did you mean '{hint[0]}'?)" if hint else "")
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}[kind]
        msg = f"must be {op} {next(iter(ctx.values()), '')} (got {err.get('input')!r})"
    elif kind == "literal_error":
        msg = f"must be one of {ctx.get('expected', '')} (got {err.get('input')!r})"
    elif kind == "value_error":
        msg = str(ctx.get("error", err["msg"]))
    else:
        msg = err["msg"][0].lower() + err["msg"][1:]
    return f"{source}: {_path_text(loc)}: {msg}"


@dataclass(frozen=True)
class Study:
    """A loaded study: its validated spec, where it came from, and its base scenario's data."""

    spec: StudySpec
    path: Path
    base_path: Path
    base_data: dict[str, Any]

    @property
    def name(self) -> str:
        return self.spec.name

    def layout(self) -> Layout:
        """What the statistics and figures need to know about the study's shape."""
        s = self.spec
        return Layout(
            arms=tuple(a.label for a in s.arms),
            swept=frozenset(a.label for a in s.arms if s.sweep is not None and a.sweep),
            sweep_key=s.sweep.key if s.sweep else None,
            sweep_values=tuple(s.sweep.values) if s.sweep else (),
            sweep_axis=(s.sweep.label or s.sweep.key) if s.sweep else None,
            baseline=s.baseline,
        )

    def fingerprint(self) -> str:
        """A hash of the definition and of the base scenario's content (not of ``trials``)."""
        blob = json.dumps({"study": self.spec.definition(), "base_scenario": self.base_data},
                          sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


def load_study(path: str | Path) -> Study:
    """Read and validate a study file and its base scenario; errors are :class:`ScenarioError`
    naming the file and the field path."""
    data = read_yaml(path)
    try:
        spec = StudySpec.model_validate(data)
    except ValidationError as e:
        lines = dict.fromkeys(_error_line(err, str(path)) for err in e.errors())
        raise ScenarioError("\n".join(lines)) from None
    except _FieldError as e:
        raise ScenarioError(f"{path}: {e.path}: {e.msg}") from None
    base_path = Path(path).parent / spec.base
    if not base_path.is_file():
        raise ScenarioError(f"{path}: base: no scenario file {base_path}")
    base_data = read_yaml(base_path)
    study = Study(spec=spec, path=Path(path), base_path=base_path, base_data=base_data)
    for arm in spec.arms:  # every arm and sweep value must make a valid scenario before any run
        for value in _arm_values(spec, arm):
            study_scenario(study, arm, value, seed=0)
    return study


def _arm_values(spec: StudySpec, arm: ArmSpec) -> list[Any]:
    """The sweep values an arm runs at ([None]: once per trial, outside any sweep)."""
    return list(spec.sweep.values) if spec.sweep is not None and arm.sweep else [None]


def study_scenario(study: Study, arm: ArmSpec, value: Any, seed: int) -> dict[str, Any]:
    """The validated scenario data of one run: the base, the study's and the arm's overrides, the
    sweep value (None: no sweep) and the run seed."""
    spec = study.spec
    k = spec.arms.index(arm)
    data = copy.deepcopy(study.base_data)
    texts = [*spec.overrides, f"algorithm.name={arm.algorithm}", *arm.overrides]
    if value is not None:
        assert spec.sweep is not None
        texts.append(f"{spec.sweep.key}={json.dumps(value)}")
    where = f"{study.path}: arms[{k}] ({arm.label})"
    if value is not None:
        where += f" at sweep value {sweep_label(value)}"
    try:
        for text in texts:
            key_path, v = parse_override(text)
            apply_override(data, key_path, v)
        data["seed"] = seed
        sc = validate_scenario(data, str(study.base_path))
    except ScenarioError as e:
        raise ScenarioError(f"{where}: {e}") from None
    return sc.to_dict()


def trial_seed(study_seed: int, trial: int) -> int:
    """Trial ``trial``'s run seed: a 32-bit hash of (study seed, trial), the same in every arm."""
    return int(np.random.SeedSequence([study_seed, trial]).generate_state(1)[0])


# --- the plan ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunTask:
    """One run to do: its key in ``runs.csv`` and the scenario data to run (seed included)."""

    arm: str
    sweep_value: str  # sweep_label of the value, "" for a run outside the sweep
    trial: int
    seed: int
    algorithm: str
    scenario: dict[str, Any]

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.arm, self.sweep_value, self.trial)


def make_plan(study: Study, trials: int) -> list[RunTask]:
    """Every run of the study, trial by trial (so an interrupted study has whole trials first)."""
    spec = study.spec
    scen = {(a.label, sweep_label(v)): study_scenario(study, a, v, seed=0)
            for a in spec.arms for v in _arm_values(spec, a)}
    plan = []
    for k in range(trials):
        seed = trial_seed(spec.seed, k)
        for arm in spec.arms:
            for v in _arm_values(spec, arm):
                data = {**scen[(arm.label, sweep_label(v))], "seed": seed}
                plan.append(RunTask(arm.label, sweep_label(v), k, seed, arm.algorithm, data))
    return plan


# --- one run, in a worker ---------------------------------------------------------------------

COLUMNS = (
    "arm", "sweep_value", "trial", "seed", "algorithm", "completed", "reason",
    "coverage_time_s", "end_time_s", "total_distance_m", "lower_bound_s", "ratio_to_lower_bound",
    "rounds", "rounds_moving_cells", "cells_moved", "messages_sent", "messages_delivered",
    "messages_dropped", "ownership_violations", "double_covered_cells", "cells_covered",
    "cells_total", "targets_sha", "error", "wall_s",
)
"""``runs.csv``'s columns. All but ``wall_s`` are determined by the study and the trial."""


def targets_digest(cells: Iterable[Sequence[int]]) -> str:
    """A short hash of a set of target cells (equal across the arms of one trial: CRN)."""
    blob = json.dumps(sorted([int(i), int(j)] for i, j in cells), separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def execute_run(task: RunTask) -> dict[str, str]:
    """Run one task in this process (no trace, no figures) and return its ``runs.csv`` row.

    An exception from the run becomes a row with ``completed`` false and the error, so that one
    failing run does not stop the study."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"arm": task.arm, "sweep_value": task.sweep_value,
                           "trial": task.trial, "seed": task.seed, "algorithm": task.algorithm}
    try:
        from mdcpp_sim.kernel.simulation import Simulation

        sc = validate_scenario(task.scenario, f"<{task.arm} trial {task.trial}>")
        r = Simulation(sc).run().result
        msgs = r.get("messages") or {}
        row.update(
            completed=r["completed"], reason=r["reason"], coverage_time_s=r["coverage_time_s"],
            end_time_s=r["end_time_s"], total_distance_m=r["total_distance_m"],
            lower_bound_s=r["lower_bound_s"], ratio_to_lower_bound=r["ratio_to_lower_bound"],
            rounds=r["rounds"], rounds_moving_cells=r["rounds_moving_cells"],
            cells_moved=r["cells_moved"], messages_sent=msgs.get("sent", 0),
            messages_delivered=msgs.get("delivered", 0),
            messages_dropped=sum((msgs.get("dropped") or {}).values()),
            ownership_violations=r["invariants"]["ownership_violations"],
            double_covered_cells=r["invariants"]["double_covered_cells"],
            cells_covered=r["cells_covered"], cells_total=r["cells_total"],
            targets_sha=targets_digest(r["targets"]),
        )
    except Exception as e:  # recorded, not raised: the study goes on
        tb = traceback.extract_tb(e.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        row.update(completed=False, reason="error", error=f"{type(e).__name__}: {e}{where}")
    row["wall_s"] = round(time.perf_counter() - t0, 4)
    return {c: _cell(row.get(c)) for c in COLUMNS}


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return " | ".join(str(v).splitlines())  # one row is one line: a torn line is then detectable


# --- the out folder: study.json and runs.csv --------------------------------------------------


class RunStore:
    """``runs.csv`` of one out folder: the rows already there, and appending new ones durably.

    Rows are written only by this process, one whole line per ``write`` followed by flush and
    fsync. A kill can at worst leave a last line without its newline; :meth:`open` drops it.
    """

    def __init__(self, path: Path, rows: dict[tuple[str, str, int], dict[str, str]],
                 notes: list[str]) -> None:
        self.path = path
        self.rows = rows
        self.notes = notes

    @classmethod
    def open(cls, path: Path) -> RunStore:
        """Read ``path`` (creating it with its header if missing), dropping a torn last line."""
        notes: list[str] = []
        data = path.read_bytes() if path.exists() else b""
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with path.open("r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
            notes.append(f"dropped a torn last line of {path} (an interrupted write)")
            data = data[:cut]
        if not data:
            _append_line(path, _csv_line(COLUMNS))
            return cls(path, {}, notes)
        reader = csv.reader(io.StringIO(data.decode("utf-8")))
        header = tuple(next(reader))
        if header != COLUMNS:
            raise ScenarioError(f"{path}: unexpected columns {list(header)}; it was not written "
                                f"by this version of mdcpp study (use another --out)")
        rows: dict[tuple[str, str, int], dict[str, str]] = {}
        dups = 0
        for n, fields in enumerate(reader, start=2):
            if len(fields) != len(COLUMNS):
                raise ScenarioError(f"{path}: line {n} has {len(fields)} fields, expected "
                                    f"{len(COLUMNS)}; fix or remove that line to resume")
            row = dict(zip(COLUMNS, fields, strict=True))
            try:
                key = (row["arm"], row["sweep_value"], int(row["trial"]))
            except ValueError:
                raise ScenarioError(f"{path}: line {n}: trial {row['trial']!r} is not an "
                                    f"integer") from None
            if key in rows:
                dups += 1
                continue
            rows[key] = row
        if dups:
            notes.append(f"{path}: ignored {dups} duplicate rows (the first of each is kept)")
        return cls(path, rows, notes)

    def append(self, row: dict[str, str]) -> bool:
        """Append a finished run's row (flushed and fsynced); False if its key is already in."""
        key = (row["arm"], row["sweep_value"], int(row["trial"]))
        if key in self.rows:
            return False
        _append_line(self.path, _csv_line([row[c] for c in COLUMNS]))
        self.rows[key] = row
        return True


def _csv_line(fields: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(fields))
    return buf.getvalue()


def _append_line(path: Path, line: str) -> None:
    with path.open("a", encoding="utf-8") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def prepare_out(out: Path, study: Study, trials: int) -> None:
    """Create the out folder and its ``study.json``; refuse a folder made by another study."""
    record = out / "study.json"
    if record.exists():
        try:
            old = json.loads(record.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise ScenarioError(f"{record}: cannot read: {e}") from None
        if old.get("fingerprint") != study.fingerprint():
            new = {"base_scenario": study.base_data, **study.spec.definition()}
            prev = {"base_scenario": old.get("base_scenario"), **(old.get("definition") or {})}
            differ = sorted(k for k in set(new) | set(prev) if new.get(k) != prev.get(k))
            raise ScenarioError(
                f"{out}: holds results of a different study definition "
                f"(study {old.get('definition', {}).get('name')!r}; differs in: "
                f"{', '.join(differ) or 'its fingerprint'}). Resuming would mix two studies: "
                f"give another --out, or remove {out} to start again"
            )
    elif (out / "runs.csv").exists():
        raise ScenarioError(f"{out}: has a runs.csv but no study.json, so it cannot be checked "
                            f"against this study; give another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ScenarioError(f"--out {out}: cannot create folder: {e}") from None
    from mdcpp_sim.output.records import write_json

    write_json(record, {
        "mdcpp_sim": __version__,
        "study_file": str(study.path),
        "base_file": str(study.base_path),
        "fingerprint": study.fingerprint(),
        "trials": trials,
        "definition": study.spec.definition(),
        "base_scenario": study.base_data,
    })


# --- executors ----------------------------------------------------------------------------------


class ExecutorError(Exception):
    """The executor itself failed (a worker process died, the cluster went away)."""


OnRow = Callable[[dict[str, str]], None]


def run_local(tasks: Sequence[RunTask], workers: int, on_row: OnRow) -> None:
    """Run ``tasks`` on a pool of ``workers`` processes started with ``spawn`` (never ``fork``:
    a forked child inherits zenoh's runtime threads in a broken state)."""
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(tasks))), mp_context=ctx)
    try:
        pending: set[Future[dict[str, str]]] = {pool.submit(execute_run, t) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    row = fut.result()
                except Exception as e:  # execute_run catches run errors: this is the pool's
                    raise ExecutorError(f"the worker pool failed: {type(e).__name__}: {e}") from e
                on_row(row)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def run_dask(tasks: Sequence[RunTask], scheduler: str, on_row: OnRow) -> None:
    """Run ``tasks`` on the dask.distributed cluster whose scheduler is at ``scheduler``.

    The cluster's workers must have mdcpp-sim installed; dask's own nanny starts worker processes
    with ``spawn`` by default."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ScenarioError("--executor dask needs dask.distributed: pip install "
                            "'mdcpp-sim[dask]' (or 'dask[distributed]')") from None
    try:
        client = Client(scheduler, timeout="20s", set_as_default=False)
    except Exception as e:  # OSError, TimeoutError, ValueError for a malformed address
        raise ScenarioError(f"--scheduler {scheduler}: cannot connect: {e}") from None
    try:
        tag = os.urandom(4).hex()  # fresh keys: never reuse results cached on the cluster
        futures = [client.submit(execute_run, t, pure=False,
                                 key=f"mdcpp-{tag}-{t.arm}-{t.sweep_value}-{t.trial}")
                   for t in tasks]
        try:
            with client.as_current():  # as_completed looks for the current client
                for fut in as_completed(futures):
                    try:
                        row = fut.result()
                    except Exception as e:
                        raise ExecutorError(f"the dask cluster failed a run: "
                                            f"{type(e).__name__}: {e}") from e
                    on_row(row)
        finally:
            client.cancel([f for f in futures if not f.done()])
    finally:
        client.close()


# --- the command --------------------------------------------------------------------------------


def run_study_command(args: Any) -> int:
    """``mdcpp study``: run what is missing, then write the summary and figures.

    Exit 0 when every planned run is recorded and none raised; 1 when some raised (their rows
    say why) or the executor failed or was interrupted (rerun to resume); bad input raises
    :class:`ScenarioError` (exit 2)."""
    from tqdm import tqdm

    study = load_study(args.study)
    trials = args.trials if args.trials is not None else study.spec.trials
    if trials < 1:
        raise ScenarioError(f"--trials {trials}: must be >= 1")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ScenarioError(f"--workers {workers}: must be >= 1")
    if args.executor == "dask" and not args.scheduler:
        raise ScenarioError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if args.executor != "dask" and args.scheduler:
        raise ScenarioError("--scheduler is only for --executor dask")
    out = args.out if args.out is not None else Path("runs") / f"study-{study.name}"
    plan = make_plan(study, trials)
    prepare_out(out, study, trials)
    store = RunStore.open(out / "runs.csv")
    for note in store.notes:
        print(f"mdcpp study: {note}", file=sys.stderr)
    todo = [t for t in plan if t.key not in store.rows]
    where = "a local pool" if args.executor == "local" else f"dask at {args.scheduler}"
    print(f"mdcpp study {study.name}: {len(plan)} runs ({trials} trials), "
          f"{len(plan) - len(todo)} already in {out / 'runs.csv'}, {len(todo)} to run on {where}",
          file=sys.stderr)
    failure: str | None = None
    t0 = time.perf_counter()
    if todo:
        bar = tqdm(total=len(plan), initial=len(plan) - len(todo), unit="run", desc=study.name,
                   file=sys.stderr, smoothing=0.05, mininterval=0.5, dynamic_ncols=True)

        def on_row(row: dict[str, str]) -> None:
            store.append(row)
            bar.update(1)

        try:
            if args.executor == "dask":
                run_dask(todo, args.scheduler, on_row)
            else:
                run_local(todo, workers, on_row)
        except ExecutorError as e:
            failure = str(e)
        except KeyboardInterrupt:
            failure = "interrupted"
        finally:
            bar.close()
    wall = time.perf_counter() - t0
    keys = [t.key for t in plan]
    rows = [store.rows[k] for k in keys if k in store.rows]
    if failure is not None:
        print(f"mdcpp study: {failure}; {len(rows)} of {len(plan)} runs are recorded in "
              f"{out / 'runs.csv'}: run the same command again to resume", file=sys.stderr)
        return 130 if failure == "interrupted" else 1
    from mdcpp_sim.output.records import write_json
    from mdcpp_sim.studies.stats import markdown_table, summarise

    summary = summarise(rows, study.layout(), study.name, trials)
    write_json(out / "summary.json", summary)
    (out / "summary.md").write_text(markdown_table(summary), encoding="utf-8")
    from mdcpp_sim.studies.figures import write_study_figures

    figures = write_study_figures(out, summary, rows, study.layout())
    errors = sum(1 for r in rows if r["error"])
    print(markdown_table(summary), end="")
    print(f"mdcpp study {study.name}: {len(todo)} runs in {wall:.1f} s; {len(rows)} runs in "
          f"{out} (summary.json, {', '.join(p.name for p in figures)})", file=sys.stderr)
    if errors:
        print(f"mdcpp study: {errors} runs raised an error (see the 'error' column of "
              f"{out / 'runs.csv'}); remove their rows to retry them", file=sys.stderr)
        return 1
    return 0

