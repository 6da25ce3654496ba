"""A study's out folder: ``study.json`` (what the folder holds) and ``runs.csv`` (one row a run).

Resume rules: a folder is resumed only by the study that made it (same fingerprint: the
definition and the base scenario's content, not ``trials``); rows already in ``runs.csv`` are not
run again; the first row of a key wins. Rows are written only by the study's process, one whole
line per ``write`` followed by flush and fsync, so a kill can at worst leave a last line without
its newline, which :meth:`RunStore.open` drops. Problems with the folder are
:class:`~mdcpp_sim.errors.InputError` naming the file and what to do.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mdcpp_sim import __version__
from mdcpp_sim.errors import InputError
from mdcpp_sim.output.records import make_out_dir, write_json
from mdcpp_sim.studies.spec import Study

COLUMNS = (
    "arm", "sweep_value", "trial", "seed", "algorithm", "completed", "reason",
    "coverage_time_s", "end_time_s", "total_distance_m", "lower_bound_s", "ratio_to_lower_bound",
    "rounds", "rounds_moving_cells", "cells_moved", "messages_sent", "messages_delivered",
    "messages_dropped", "ownership_violations", "double_covered_cells", "cells_covered",
    "cells_total", "targets_sha", "error", "wall_s",
)
"""``runs.csv``'s columns. All but ``wall_s`` are determined by the study and the trial."""

Row = dict[str, str]
Key = tuple[str, str, int]


def make_row(values: dict[str, Any]) -> Row:
    """A ``runs.csv`` row from plain values (missing columns are empty)."""
    return {c: _cell(values.get(c)) for c in COLUMNS}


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

    def __init__(self, path: Path, rows: dict[Key, Row], notes: list[str]) -> None:
        self.path = path
        self.rows = rows
        self.notes = notes

    @classmethod
    def open(cls, path: Path) -> RunStore:
        """Read ``path`` (creating it with its header if missing), dropping a torn last line."""
        notes: list[str] = []
        try:
            data = path.read_bytes() if path.exists() else b""
        except OSError as e:
            raise InputError(f"{path}: cannot read: {e.strerror or e}; use another --out") from None
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with path.open("r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
            notes.append(f"dropped a torn last line of {path} (an interrupted write)")
            data = data[:cut]
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise InputError(f"{path}: not a runs.csv ({e}); use another --out") from None
        if not text:
            _append_line(path, _csv_line(COLUMNS))
            return cls(path, {}, notes)
        reader = csv.reader(io.StringIO(text))
        header = tuple(next(reader))
        if header != COLUMNS:
            raise InputError(f"{path}: unexpected columns {list(header)}; it was not written "
                             f"by this version of mdcpp study (use another --out)")
        rows: dict[Key, Row] = {}
        dups = 0
        for n, fields in enumerate(reader, start=2):
            if len(fields) != len(COLUMNS):
                raise InputError(f"{path}: line {n} has {len(fields)} fields, expected "
                                 f"{len(COLUMNS)}; fix or remove that line to resume")
            row = dict(zip(COLUMNS, fields, strict=True))
            try:
                key = (row["arm"], row["sweep_value"], int(row["trial"]))
            except ValueError:
                raise InputError(f"{path}: line {n}: trial {row['trial']!r} is not an "
                                 f"integer") from None
            if key in rows:
                dups += 1
                continue
            rows[key] = row
        if dups:
            notes.append(f"{path}: ignored {dups} duplicate rows (the first of each is kept)")
        return cls(path, rows, notes)

    def append(self, row: Row) -> bool:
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
            raise InputError(f"{record}: cannot read: {e}") from None
        if old.get("fingerprint") != study.fingerprint():
            new = {"base_scenario": study.base_data, **study.spec.definition()}
            prev = {"base_scenario": old.get("base_scenario"), **(old.get("definition") or {})}
            differ = sorted(k for k in set(new) | set(prev) if new.get(k) != prev.get(k))
            raise InputError(
                f"{out}: holds results of a different study definition "
                f"(study {old.get('definition', {}).get('name')!r}; differs in: "
                f"{', '.join(differ) or 'its fingerprint'}). Resuming would mix two studies: "
                f"give another --out, or remove {out} to start again"
            )
    elif (out / "runs.csv").exists():
        raise InputError(f"{out}: has a runs.csv but no study.json, so it cannot be checked "
                         f"against this study; give another --out")
    make_out_dir(out)
    write_json(record, {
        "mdcpp_sim": __version__,
        "study_file": str(study.path),
        "base_file": str(study.base_path),
        "fingerprint": study.fingerprint(),
        "trials": trials,
        "definition": study.spec.definition(),
        "base_scenario": study.base_data,
    })
