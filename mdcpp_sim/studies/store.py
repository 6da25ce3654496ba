"""A study's out folder: ``study.json`` (what the folder holds) and ``runs.csv`` (one row a run).

Resume rules: a folder is resumed only by the study that made it (same fingerprint: the
definition and the base scenario's content, not ``trials``); rows already in ``runs.csv`` are not
run again. Every row is checked on resume (types, a key and seed of the study's plan, no
duplicate): a bad row is moved to ``runs.rejected.csv`` and its run runs again. Rows are
written only by the study's process, one whole line per ``write`` followed by flush and fsync,
so a kill can at worst leave a last line without its newline, which :meth:`RunStore.read`
drops; a write that fails part-way (a full disk) is cut off again at once
(:class:`~mdcpp_sim.errors.WriteError`). The whole folder is checked before anything is written
to it (:func:`check_folder`): problems with it are :class:`~mdcpp_sim.errors.InputError`
naming the file (and the line or field) and what to do.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import stat
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from mdcpp_sim import __version__
from mdcpp_sim.errors import InputError, WriteError
from mdcpp_sim.output.records import AtomicFile, write_json
from mdcpp_sim.runner.folders import RUN_MARKERS, make_out_dir
from mdcpp_sim.scenario import algorithm_spec
from mdcpp_sim.studies.layout import figure_name
from mdcpp_sim.studies.spec import NAME, Study

RUNS_SCHEMA = 3
"""The version of ``runs.csv``'s layout, each row's ``schema_version`` (``docs/records.md``)."""

KEY_COLUMNS = ("schema_version", "arm", "sweep_value", "trial", "seed", "algorithm",
               "completed", "reason")
KERNEL_FIGURES: dict[str, type] = {
    "coverage_time_s": float, "end_time_s": float, "total_distance_m": float,
    "fluid_bound_s": float, "ratio_to_fluid_bound": float, "blind_bound_s": float,
    "ratio_to_blind_bound": float, "messages_sent": int,
    "messages_delivered": int, "messages_dropped": int, "ownership_violations": int,
    "double_covered_cells": int, "cells_covered": int, "cells_total": int,
}
"""The kernel's figures of a run that every row holds, and their types."""
TAIL_COLUMNS = ("targets_sha", "error", "wall_s")
NON_NEGATIVE = frozenset(KERNEL_FIGURES) | {"wall_s"}
"""The columns that count or time something: a row with a negative one is not a run's."""


def study_columns(algorithms: Iterable[str]) -> dict[str, type | None]:
    """``runs.csv``'s columns for a study whose arms run ``algorithms``, and the type of each
    figure (None: text): the keys, the kernel's figures, each algorithm's own (its spec's
    ``columns``, in the arms' order; empty in the rows of an algorithm without them), then
    ``targets_sha``, ``error`` and ``wall_s``. All but ``wall_s`` are determined by the study
    and the trial."""
    out: dict[str, type | None] = {c: None for c in KEY_COLUMNS}
    out["trial"] = out["seed"] = out["schema_version"] = int
    out.update(KERNEL_FIGURES)
    for name in dict.fromkeys(algorithms):
        for col in algorithm_spec(name).columns:
            out.setdefault(col.name, col.kind)
    out.update({c: None for c in TAIL_COLUMNS})
    out["wall_s"] = float
    return out


Row = dict[str, str]
Key = tuple[str, str, int]


def make_row(values: dict[str, Any]) -> Row:
    """A ``runs.csv`` row from plain values (the columns a study has and ``values`` lacks are
    empty when it is written)."""
    return {c: _cell(v) for c, v in values.items()}


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return " | ".join(str(v).splitlines())  # one row is one line: a torn line is then detectable


class RunStore:
    """``runs.csv`` of one out folder: the rows already there, and appending new ones durably."""

    def __init__(self, path: Path, columns: dict[str, type | None], rows: dict[Key, Row],
                 notes: list[str]) -> None:
        self.path = path
        self.columns = columns
        self.rows = rows
        self.notes = notes

    @classmethod
    def read(cls, path: Path, columns: dict[str, type | None], plan: PlanCheck | None = None
             ) -> tuple[RunStore, Callable[[], None]]:
        """Read ``path`` and check it, with nothing written: the store, and the repair that
        makes ``path`` hold what the store holds (created with its header if missing, its torn
        last line cut off, its bad rows moved aside).

        ``columns`` are the study's (:func:`study_columns`). Every row is checked
        (:func:`row_problem`, and against ``plan`` when given); the repair moves a bad or
        duplicated row, with its line number and what is wrong, to ``runs.rejected.csv``
        beside ``path`` and rewrites ``path`` atomically without it, so that its run is run
        again and nothing is lost. A file that cannot be resumed is an :class:`InputError`
        before anything is written to the folder."""
        notes: list[str] = []
        try:
            data = path.read_bytes() if path.exists() else b""
        except OSError as e:
            raise InputError(f"{path}: cannot read: {e.strerror or e}; use another --out") from None
        cut = None
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            notes.append(f"dropped a torn last line of {path} (an interrupted write)")
            data = data[:cut]
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise InputError(f"{path}: not a runs.csv ({e}); use another --out") from None
        names = tuple(columns)
        if not text:
            def start() -> None:
                if cut is not None:
                    _truncate(path, 0)
                _append_line(path, _csv_line(names))

            return cls(path, columns, {}, notes), start
        lines = text.splitlines(keepends=True)
        try:
            header = tuple(next(csv.reader([lines[0]]), []))
        except csv.Error as e:
            raise InputError(f"{path}: line 1: not a runs.csv header ({e}); use another "
                             f"--out") from None
        if header != names:
            if "schema_version" in header:
                version = f"columns {list(header)}"
            elif {"arm", "trial", "seed"} <= set(header):
                version = "schema_version 1, written by an older mdcpp study"
            else:
                raise InputError(f"{path}: line 1: not a runs.csv header "
                                 f"({_shown(lines[0].rstrip())}); use another --out")
            raise InputError(f"{path}: {version}; this study writes {list(names)} "
                             f"(schema_version {RUNS_SCHEMA}, docs/records.md): use another "
                             f"--out")
        rows: dict[Key, Row] = {}
        first: dict[Key, int] = {}
        kept = [lines[0]]
        rejected: list[tuple[int, str, str]] = []
        for n, line in enumerate(lines[1:], start=2):
            row, problem = _read_row(line, names)
            if row is not None:
                problem = row_problem(row, columns) or (plan.problem(row) if plan else None)
            if row is not None and problem is None:
                key = (row["arm"], row["sweep_value"], int(row["trial"]))
                if key in rows:
                    problem = f"a duplicate of line {first[key]} (the first is kept)"
            if problem is not None:
                rejected.append((n, problem, line.rstrip("\r\n")))
                continue
            rows[key] = row
            first[key] = n
            kept.append(line)
        side = path.with_name(REJECTED)
        for n, problem, _ in rejected:
            notes.append(f"{path}: line {n}: {problem}; moved to {side.name}, its run runs again")

        def repair() -> None:
            if rejected:  # aside first: should the rewrite fail, they are in both files
                _reject(side, rejected)
                _replace(path, "".join(kept))
            elif cut is not None:
                _truncate(path, cut)

        return cls(path, columns, rows, notes), repair

    def append(self, row: Row) -> bool:
        """Append a finished run's row (flushed and fsynced; the study's columns it lacks
        empty); False if its key is already in."""
        key = (row["arm"], row["sweep_value"], int(row["trial"]))
        if key in self.rows:
            return False
        full = {c: row.get(c, "") for c in self.columns}
        _append_line(self.path, _csv_line(full.values()))
        self.rows[key] = full
        return True


def _read_row(line: str, names: tuple[str, ...]) -> tuple[Row | None, str | None]:
    """The row of one line of ``runs.csv`` with columns ``names``, or what is wrong with it."""
    try:
        fields = next(csv.reader([line]), [])
    except csv.Error as e:  # a NUL byte, a field over the csv module's limit
        return None, f"not a CSV row ({e})"
    if len(fields) != len(names):
        return None, f"{len(fields)} fields, expected {len(names)}"
    return dict(zip(names, fields, strict=True)), None


REJECTED = "runs.rejected.csv"
"""Beside ``runs.csv``: the rows taken out of it on resume (columns ``line``, ``problem``,
``text``: the line's number in ``runs.csv`` then, what was wrong, and the line as it was)."""

def row_problem(row: Row, columns: dict[str, type | None]) -> str | None:
    """What is wrong with the types of ``row`` (naming the column), or None.

    ``schema_version`` is this version's, ``trial`` and ``seed`` are integers (``trial`` >= 0),
    ``completed`` is ``true`` or ``false``, every figure is of its column's type (or empty), a
    finite number, not negative if it counts or times something (:data:`NON_NEGATIVE`), and a
    completed run has the coverage time and distance the summary reads."""
    if row["schema_version"] != str(RUNS_SCHEMA):
        return f"column schema_version: {_shown(row['schema_version'])} is not {RUNS_SCHEMA}"
    for c in ("trial", "seed"):
        if not _parses(int, row[c]) or (c == "trial" and int(row[c]) < 0):
            what = "a trial number (an integer >= 0)" if c == "trial" else "an integer"
            return f"column {c}: {_shown(row[c])} is not {what}"
    if row["completed"] not in ("true", "false"):
        return f"column completed: {_shown(row['completed'])} is not true or false"
    for c, kind in columns.items():
        if kind is None or c in ("trial", "seed", "schema_version") or not row[c]:
            continue
        if not _parses(kind, row[c]):
            what = "an integer" if kind is int else "a number"
            return f"column {c}: {_shown(row[c])} is not {what}"
        if kind is float and not math.isfinite(float(row[c])):
            return f"column {c}: {row[c]!r} is not a finite number"
        if c in NON_NEGATIVE and float(row[c]) < 0:
            return f"column {c}: {row[c]!r} is negative"
    if row["completed"] == "true":
        for c in ("coverage_time_s", "total_distance_m"):
            if not row[c]:
                return f"column {c}: empty in a completed run"
    return None


class PlanCheck:
    """What a study allows in a row: its (arm, sweep value) pairs with their algorithm, and each
    trial's seed (any trial >= 0: rows of trials beyond ``--trials`` are kept, not run)."""

    def __init__(self, algorithms: dict[tuple[str, str], str],
                 seed: Callable[[int], int]) -> None:
        self.algorithms = algorithms
        self.seed = seed

    def problem(self, row: Row) -> str | None:
        """What in a well-typed ``row`` does not belong to the study, or None."""
        algorithm = self.algorithms.get((row["arm"], row["sweep_value"]))
        if algorithm is None:
            return (f"columns arm, sweep_value: ({_shown(row['arm'])}, "
                    f"{_shown(row['sweep_value'])}) is not a run of this study")
        if row["algorithm"] != algorithm:
            return f"column algorithm: {_shown(row['algorithm'])}, the arm runs {algorithm!r}"
        if int(row["seed"]) != self.seed(int(row["trial"])):
            return f"column seed: {row['seed']} is not trial {row['trial']}'s seed"
        return None


def _shown(text: str, limit: int = 80) -> str:
    """``repr(text)``, cut to about ``limit`` characters (a field may be huge)."""
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} characters)"


def _parses(kind: type, text: str) -> bool:
    """Whether ``kind(text)`` (int or float) reads ``text`` without error."""
    try:
        kind(text)
    except ValueError:
        return False
    return True


def _reject(side: Path, rejected: list[tuple[int, str, str]]) -> None:
    """Append ``rejected`` (line, problem, text) to the side file, durably, header first (and
    on a line of its own, whatever the file ended with)."""
    lines = [] if side.exists() else [_csv_line(("line", "problem", "text"))]
    if lines == [] and not _ends_a_line(side):
        lines.append("\n")
    lines += [_csv_line((str(n), problem, text)) for n, problem, text in rejected]
    _append_line(side, "".join(lines))


def _ends_a_line(path: Path) -> bool:
    """Whether ``path`` is empty or ends with a newline."""
    try:
        with path.open("rb") as f:
            if f.seek(0, os.SEEK_END) == 0:
                return True
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b"\n"
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}; use another --out") from None


def _truncate(path: Path, size: int) -> None:
    """Cut ``path`` to ``size`` bytes, durably (a :class:`WriteError` if it cannot be)."""
    try:
        with path.open("r+b") as f:
            f.truncate(size)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        raise WriteError.of(path, e) from None


def _replace(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically: a temporary file, fsynced, then renamed over it
    (a :class:`WriteError` if it cannot be, ``path`` as it was)."""
    with AtomicFile(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    with contextlib.suppress(OSError):  # the rename is done; this only hastens it to disk
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _csv_line(fields: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(fields))
    return buf.getvalue()


def _append_line(path: Path, text: str) -> None:
    """Append ``text`` (whole lines) to ``path`` and fsync it, or not at all: a write that
    fails part-way (a full disk, a file over its size limit) is cut off again, so the file
    never ends in a torn line, and is a :class:`WriteError`."""
    data = memoryview(text.encode("utf-8"))
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except OSError as e:
        raise WriteError.of(path, e) from None
    try:
        start = os.fstat(fd).st_size
        while data:
            data = data[os.write(fd, data):]
        os.fsync(fd)
    except OSError as e:
        with contextlib.suppress(OSError):  # if even this fails, the next open drops the tear
            os.ftruncate(fd, start)
            os.fsync(fd)
        raise WriteError.of(path, e) from None
    finally:
        os.close(fd)


RECORD = "study.json"
"""The study's record (its definition and fingerprint): written first, removed last."""
STUDY_FILES = (RECORD, "runs.csv", REJECTED, "summary.json", "summary.md", "report.html",
               "error.txt")
"""What every study writes into its folder (and, for each, its temporary ``.part``), besides
its figure (:func:`~mdcpp_sim.studies.layout.figure_name`)."""
OLD_FIGURES = ("fig4.png", "sweep.png")
"""The names a study's figure had in earlier versions: ``--force`` removes them too."""


def _with_parts(out: Path, names: Sequence[str]) -> list[Path]:
    """``names`` in ``out``, each with its temporary files."""
    return [path for n in names for path in (out / n, out / f"{n}.part", out / f"{n}.part.png")]


def study_files(out: Path, name: str) -> list[Path]:
    """Every path the study ``name`` writes in ``out``, with the temporary ones, ``study.json``
    last."""
    return _with_parts(out, [*(n for n in STUDY_FILES if n != RECORD), figure_name(name),
                             RECORD])


def check_folder(out: Path, name: str) -> None:
    """Refuse, before anything is written, an out folder the study ``name`` cannot resume:
    one holding a run's records (:data:`~mdcpp_sim.runner.folders.RUN_MARKERS`), or where a
    file the study writes is a folder, a symbolic link or a device (a rename over it would
    fail, or write somewhere else), or an ``out`` that is not a folder. Every such file is
    named, not only the first."""
    if os.path.lexists(out) and not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
    if not out.is_dir():
        return  # nothing there yet
    found = [name for name in RUN_MARKERS if os.path.lexists(out / name)]
    if found:
        raise InputError(f"--out {out}: holds a run's records ({', '.join(found)}), not a "
                         f"study's: give the study another --out")
    wrong = [(path, what) for path in sorted(study_files(out, name))
             if (what := _not_a_file(path))]
    if len(wrong) == 1:
        (path, what), = wrong
        raise InputError(f"{path}: {what}, not a file this study writes; move it away, or "
                         f"give another --out")
    if wrong:
        raise InputError(f"{out}: {len(wrong)} names of the files this study writes are not "
                         f"files: {'; '.join(f'{path} is {what}' for path, what in wrong)}; "
                         f"move them away, or give another --out")


def _not_a_file(path: Path) -> str | None:
    """What ``path`` is if it is there and not a regular file (None: absent, or a file)."""
    if path.is_symlink():
        return "a symbolic link"
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return None
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    if stat.S_ISDIR(mode):
        return "a folder"
    return None if stat.S_ISREG(mode) else "not a regular file"


def read_record(record: Path) -> dict[str, Any]:
    """The ``study.json`` at ``record``, checked for what a resume reads of it (an object with
    a text ``fingerprint`` and an object ``definition``), or an :class:`InputError` saying what
    is wrong with it."""
    try:
        old = json.loads(record.read_text(encoding="utf-8"))
    except OSError as e:
        raise InputError(f"{record}: cannot read: {e.strerror or e}") from None
    except (ValueError, RecursionError) as e:  # not UTF-8, not JSON, nested too deep
        what = "nested too deep" if isinstance(e, RecursionError) else str(e)
        raise InputError(f"{record}: not a study.json mdcpp wrote (not JSON: {what}); give "
                         f"another --out, or remove {record.parent} to start again") from None
    problem = None
    if not isinstance(old, dict):
        problem = f"a JSON {type(old).__name__ if old is not None else 'null'}, not an object"
    elif not isinstance(old.get("fingerprint"), str):
        problem = "field fingerprint: not a text"
    elif not isinstance(old.get("definition"), dict):
        problem = "field definition: not an object"
    elif not isinstance(old.get("base_scenario"), dict):
        problem = "field base_scenario: not an object"
    if problem:
        raise InputError(f"{record}: not a study.json mdcpp wrote ({problem}); give another "
                         f"--out, or remove {record.parent} to start again")
    return old


def check_out(out: Path, study: Study, force: bool = False) -> None:
    """Refuse, with nothing written, a folder made by another study (unless ``force``), a
    run's folder, and one in whose files a study cannot write (:func:`check_folder`). With
    ``force`` the folder must still be a study's: a ``study.json`` mdcpp wrote, or none of the
    files a study writes (:func:`clear_study` then removes them)."""
    record = out / RECORD
    check_folder(out, study.name)
    if record.exists():
        old = read_record(record)
        if not force and old["fingerprint"] != study.fingerprint():
            new = {"base_scenario": study.base_data, **study.spec.definition(),
                   "overrides": list(study.overrides)}
            prev = {"base_scenario": old["base_scenario"], **old["definition"],
                    "overrides": old.get("overrides", [])}
            differ = sorted(k for k in set(new) | set(prev) if new.get(k) != prev.get(k))
            raise InputError(
                f"{out}: holds results of a different study definition "
                f"(study {old['definition'].get('name')!r}; differs in: "
                f"{', '.join(differ) or 'its fingerprint'}). Resuming would mix two studies: "
                f"give another --out, or add --force to replace its records"
            )
    elif (out / "runs.csv").exists():
        raise InputError(f"{out}: has a runs.csv but no study.json, so it cannot be checked "
                         f"against this study; give another --out")


def clear_study(out: Path, study: Study) -> None:
    """``--force``: remove the records of a study in ``out``, once :func:`check_out` has
    accepted the folder: every file a study of this name writes, the figure of the study its
    ``study.json`` names and the figures of :data:`OLD_FIGURES`. ``study.json`` goes last, so
    that a kill half-way leaves a folder that resumes the old study or starts afresh. Other
    files stay (a folder of such a name too: :func:`check_folder` refused those of this
    study's names)."""
    record = out / RECORD
    earlier = read_record(record)["definition"].get("name") if record.exists() else None
    figures = list(OLD_FIGURES)
    if isinstance(earlier, str) and NAME.fullmatch(earlier) and earlier != study.name:
        figures.append(figure_name(earlier))
    paths = [*_with_parts(out, figures), *study_files(out, study.name)]
    for path in paths:
        if path.is_dir() and not path.is_symlink():
            continue
        try:
            path.unlink(missing_ok=True)
        except OSError as e:
            raise InputError(f"--out {out}: --force cannot remove {path}: "
                             f"{e.strerror or e}") from None


def write_record(out: Path, study: Study, trials: int) -> None:
    """Create the out folder (if need be) and write its ``study.json``."""
    make_out_dir(out)
    write_json(out / RECORD, {
        "mdcpp_sim": __version__,
        "study_file": str(study.path),
        "base_file": str(study.base_path),
        "fingerprint": study.fingerprint(),
        "trials": trials,
        "definition": study.spec.definition(),
        "overrides": list(study.overrides),
        "base_scenario": study.base_data,
    })
