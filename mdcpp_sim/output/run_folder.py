"""Reading a run folder (``result.json`` and ``trace.jsonl``), checked, for every tool that reads
one: ``mdcpp report``, ``mdcpp mcap`` and the page they build (``docs/records.md``, "What the
tools accept").

A run folder may have been edited by hand, truncated, written by another version, or come from
someone else, so nothing in it is trusted. :func:`read_run_folder` checks ``result.json`` whole:
strict JSON of at most :data:`MAX_RESULT_BYTES`, this version's layout, and every field the tools
read of the type they read it as; anything else is an :class:`~mdcpp_sim.errors.InputError`
naming the file and the field. :meth:`RunFolder.events` streams ``trace.jsonl``'s events, each
line at most :meth:`RunFolder.max_line` bytes (read in bounded pieces, never whole), and keeps an
event only if it is one the run could have written: the kernel's events with their fields of
their types, robots of the team, cells of the grid and times from 0 to the run's end (at most
:data:`MAX_TIME_S`); an
agent's event as the kernel checks it when the run writes it
(:class:`~mdcpp_sim.kernel.agent_events.EventCheck`). A line that fails is skipped and counted,
and :meth:`RunFolder.warning` says so in one line.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mdcpp_sim.api.grid import Cell, Grid, Point, is_point
from mdcpp_sim.errors import InputError
from mdcpp_sim.kernel.agent_events import EventCheck, Refused
from mdcpp_sim.output.records import check_result
from mdcpp_sim.scenario import AlgorithmUnavailable, algorithm_spec

MAX_RESULT_BYTES = 128 * 2**20
"""The largest ``result.json`` the tools read."""
LINE_BASE_BYTES = 2**20
LINE_BYTES_PER_CELL = 64
"""A trace line may hold ``LINE_BASE_BYTES + LINE_BYTES_PER_CELL x`` (the grid's cells) bytes:
a partition of every cell takes about 10 per cell."""
MAX_SIDE = 10_000
"""The most cells a grid may have along a side (the scenario's own limit)."""
MAX_ROBOT_ID = 999_999_999
"""The largest robot id (the scenario's own limit)."""
MAX_TIME_S = 2.0**32 - 1
"""The latest simulated time the tools take (``run.mcap`` stamps times in 32-bit seconds)."""
END_SLACK_S = 1e-6
"""How much later than ``result.json``'s ``end_time_s`` (rounded to 9 decimals) an event may
be."""
MAX_COORD_M = 1e12
"""The largest coordinate magnitude the tools take (a grid is at most 1e10 m wide)."""
MAX_TEXT = 4096
"""The longest string a kernel event's field may be (as an agent's, ``agent_events``)."""
KERNEL_EVENTS = ("move", "covered", "double_covered", "messages", "failed", "paused",
                 "slowed", "joined")
"""The kinds of events the kernel writes (``docs/records.md``, "trace.jsonl")."""


def warn_on_stderr(text: str) -> None:
    """The command line's way of warning: ``mdcpp: warning: <text>`` on stderr."""
    print(f"mdcpp: warning: {text}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def within_memory(run_dir: Path) -> Iterator[None]:
    """A :class:`MemoryError` in the block (a folder whose records claim more than this machine
    holds: a grid of 10^8 cells) as an :class:`InputError` naming the folder."""
    try:
        yield
    except MemoryError:
        raise InputError(f"{run_dir}: too large for this machine's memory") from None


def _finite(s: str) -> float:
    x = float(s)
    if not math.isfinite(x):
        raise ValueError(f"number {s[:20]} out of range")
    return x


def _no_constant(s: str) -> Any:
    raise ValueError(f"{s} is not a number in strict JSON")


def loads_strict(text: str | bytes) -> Any:
    """Strict JSON (no NaN, Infinity or numbers that overflow to them); a ``ValueError`` or
    ``RecursionError`` says why not."""
    return json.loads(text, parse_float=_finite, parse_constant=_no_constant)


def regular_file(path: Path) -> os.stat_result:
    """``path``'s status, if it is a regular file (a symlink followed); else an
    :class:`InputError` saying what it is (missing, a folder, a device, a loop)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        what = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise InputError(f"{path}: {what}")
    return st


def read_json_file(path: Path, cap: int = MAX_RESULT_BYTES) -> Any:
    """The strict JSON in regular file ``path`` of at most ``cap`` bytes; else an
    :class:`InputError` naming the file and what is wrong."""
    if regular_file(path).st_size > cap:
        raise InputError(f"{path}: over {cap // 2**20} MiB, larger than any record mdcpp writes")
    try:
        with path.open("rb") as f:
            data = f.read(cap + 1)
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None
    if len(data) > cap:
        raise InputError(f"{path}: over {cap // 2**20} MiB, larger than any record mdcpp writes")
    try:
        return loads_strict(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not JSON (line {e.lineno}: {e.msg})") from None
    except ValueError as e:
        raise InputError(f"{path}: not strict JSON ({str(e)[:80]})") from None
    except RecursionError:
        raise InputError(f"{path}: not JSON mdcpp wrote (nested too deep)") from None


# --- values ------------------------------------------------------------------------------------

def _int(x: object, lo: int = 0, hi: int = 2**63 - 1) -> bool:
    return type(x) is int and lo <= x <= hi


def _num(x: object, lo: float = -math.inf, hi: float = math.inf) -> bool:
    """A JSON number that is a finite float (an integer too: 10^400 is not one), in [lo, hi]
    (the comparisons are exact, and false for NaN)."""
    if type(x) not in (int, float):
        return False
    big = sys.float_info.max
    return -big <= x <= big and lo <= x <= hi


def _time(x: object) -> bool:
    return _num(x, 0.0, MAX_TIME_S)


def _point(p: object) -> bool:
    """A point the tools can draw: :func:`~mdcpp_sim.api.grid.is_point` within
    ``MAX_COORD_M``."""
    return is_point(p, MAX_COORD_M)


def _pair(c: object) -> bool:
    return isinstance(c, list) and len(c) == 2 and _int(c[0], -2**63) and _int(c[1], -2**63)


class _Fields:
    """Checks of one JSON file's fields, each failure an :class:`InputError` naming the file
    and the field."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, what: str) -> InputError:
        return InputError(f"{self.path}: {where}: {what}")

    def get(self, node: Any, where: str, key: str) -> Any:
        if not isinstance(node, dict):
            raise self.fail(where or "the file", "must be a map")
        if key not in node:
            raise self.fail(f"{where}.{key}" if where else key, "missing")
        return node[key]

    def need(self, node: Any, where: str, key: str, ok: Any, what: str,
             optional: bool = False) -> Any:
        """``node[key]``, if ``ok`` of it (or it is null and ``optional``)."""
        value = self.get(node, where, key)
        if not (ok(value) or (optional and value is None)):
            raise self.fail(f"{where}.{key}" if where else key,
                            f"must be {what}{' or null' if optional else ''}")
        return value


def blocked_mask(items: list[Any], nx: int, ny: int) -> np.ndarray:
    """``grid.blocked`` (cells and ``{from, to}`` rectangles, checked in the grid) as a
    ``ny`` x ``nx`` mask, in time proportional to the items and the cells (a difference array,
    however large the rectangles)."""
    if not items:
        return np.zeros((ny, nx), dtype=bool)
    diff = np.zeros((ny + 1, nx + 1), dtype=np.int32)  # fewer items than 2^31: result.json's cap
    for b in items:
        (i0, j0), (i1, j1) = (b["from"], b["to"]) if isinstance(b, dict) else (b, b)
        diff[j0, i0] += 1
        diff[j0, i1 + 1] -= 1
        diff[j1 + 1, i0] -= 1
        diff[j1 + 1, i1 + 1] += 1
    rows = np.cumsum(diff, axis=0, dtype=np.int32)
    return np.cumsum(rows, axis=1, dtype=np.int32)[:ny, :nx] > 0


# --- the folder ---------------------------------------------------------------------------------

@dataclass
class Skipped:
    """The trace lines a reader skipped: how many, of how many, and the first one's place."""

    count: int = 0
    lines: int = 0
    first: str = ""

    def add(self, line: int, why: str) -> None:
        self.count += 1
        if not self.first:
            self.first = f"line {line}: {why}"


@dataclass
class RunFolder:
    """A run folder as the tools read it: its checked ``result.json`` (the fields the tools read
    have their types: ``result``), the grid, the team and their starts, the target cells, and
    its trace (:meth:`events`)."""

    path: Path
    result: dict[str, Any]
    grid: Grid
    blocked: np.ndarray  # ny x nx, True where a cell is an obstacle
    team: tuple[int, ...]
    start: dict[int, Point]
    targets: frozenset[Cell]
    algorithm: str
    skipped: Skipped = field(default_factory=Skipped)

    @property
    def trace(self) -> Path:
        return self.path / "trace.jsonl"

    def max_line(self) -> int:
        """The longest trace line taken, in bytes (with its newline)."""
        return LINE_BASE_BYTES + LINE_BYTES_PER_CELL * self.grid.nx * self.grid.ny

    def events(self) -> Iterator[dict[str, Any]]:
        """The trace's events that pass the checks (module doc), in order; :attr:`skipped`
        counts the others (blank lines are neither)."""
        self.skipped = Skipped()
        check = _EventChecks(self)
        for n, line in trace_lines(self.trace, self.max_line()):
            self.skipped.lines = n
            if isinstance(line, str):  # why the line was not read
                self.skipped.add(n, line)
                continue
            if not line.strip():
                continue
            try:
                event = loads_strict(line.decode("utf-8"))
            except UnicodeDecodeError:
                self.skipped.add(n, "not UTF-8 text")
                continue
            except (ValueError, RecursionError) as e:
                why = "nested too deep" if isinstance(e, RecursionError) else str(e)[:60]
                self.skipped.add(n, f"not JSON ({why})")
                continue
            why = check(event)
            if why is None:
                yield event
            else:
                self.skipped.add(n, why)

    def warning(self) -> str | None:
        """One line saying which trace lines the last :meth:`events` skipped (None: none)."""
        s = self.skipped
        if not s.count:
            return None
        return (f"{self.trace}: skipped {s.count} of {s.lines} lines that are not events of "
                f"this run (first {s.first})")


def trace_lines(path: Path, cap: int) -> Iterator[tuple[int, bytes | str]]:
    """Each line of regular file ``path`` with its number, as bytes, or as the reason it was
    not read (over ``cap`` bytes: the rest of it is read in pieces and dropped); an
    :class:`InputError` when the file cannot be read."""
    regular_file(path)
    try:
        with path.open("rb") as f:
            n = 0
            while True:
                line = f.readline(cap + 1)
                if not line:
                    return
                n += 1
                if len(line) > cap:
                    while not line.endswith(b"\n"):
                        line = f.readline(2**20)
                        if not line:
                            break
                    yield n, f"over {cap} bytes"
                    continue
                yield n, line
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None


class _EventChecks:
    """Whether one trace event is one the run could have written (None) or why not."""

    def __init__(self, folder: RunFolder) -> None:
        self.folder = folder
        self.team = frozenset(folder.team)
        self.nx, self.ny = folder.grid.nx, folder.grid.ny
        try:
            kinds: Any = algorithm_spec(folder.algorithm).events
            self.declared = True
        except AlgorithmUnavailable:  # an algorithm not installed here: any kind it names
            kinds, self.declared = (), False
        self.agent = EventCheck(kinds, folder.grid, folder.team)
        self.end = float(folder.result["end_time_s"])

    def __call__(self, e: Any) -> str | None:
        if not isinstance(e, dict):
            return "not a map"
        kind = e.get("type")
        if not isinstance(kind, str) or len(kind) > MAX_TEXT:
            return "no 'type'"
        if not _time(e.get("t")):
            return f"a {kind[:40]!r} event's 't' is not a time from 0 to {MAX_TIME_S:.0f} s"
        if e["t"] > self.end + END_SLACK_S:
            return f"a {kind[:40]!r} event after the run's end (t={self.end:g} s)"
        if "robot" in e or kind != "messages":
            if not (_int(e.get("robot")) and e["robot"] in self.team):
                return f"a {kind[:40]!r} event's 'robot' is not a robot of the team"
        if kind in KERNEL_EVENTS:
            return self.kernel(kind, e)
        fields = {k: v for k, v in e.items() if k not in ("t", "type", "robot")}
        try:
            if self.declared or kind in self.agent.kinds:
                self.agent.check(kind, fields)
            else:
                self.agent.check_fields(kind, fields)
        except Refused as r:
            return f"a {kind[:40]!r} event the kernel would refuse ({str(r)[:80]})"
        return None

    def kernel(self, kind: str, e: dict[str, Any]) -> str | None:
        where = f"a {kind!r} event's"
        if kind == "move":
            if not (isinstance(e.get("mode"), str) and len(e["mode"]) <= MAX_TEXT):
                return f"{where} 'mode' is not a string"
            if not (_point(e.get("from")) and _point(e.get("to"))):
                return f"{where} 'from' and 'to' are not points [x, y]"
            if not _num(e.get("until"), e["t"]):  # a leg may end after the run does
                return f"{where} 'until' is not a time from its 't' on"
            if "speed" in e and not _num(e["speed"], 0.0):
                return f"{where} 'speed' is not a number >= 0"
        elif kind in ("covered", "double_covered"):
            c = e.get("cell")
            if not (_pair(c) and 0 <= c[0] < self.nx and 0 <= c[1] < self.ny):
                return f"{where} 'cell' is not a cell of the grid"
            if "targets" in e and not isinstance(e["targets"], bool):
                return f"{where} 'targets' is not true or false"
        elif kind == "messages":
            if not _int(e.get("sent")):
                return f"{where} 'sent' is not a count"
            dropped = e.get("dropped")
            if not (isinstance(dropped, dict) and len(dropped) <= 64
                    and all(_int(v) for v in dropped.values())):
                return f"{where} 'dropped' is not a map of counts"
            if sum(dropped.values()) > 2**63 - 1:
                return f"{where} 'dropped' counts more than 2^63 messages"
        elif kind == "failed":
            if not (isinstance(e.get("reason", ""), str) and len(e.get("reason", "")) <= MAX_TEXT):
                return f"{where} 'reason' is not a string"
        elif kind == "paused":
            if not _num(e.get("until"), e["t"]):
                return f"{where} 'until' is not a time from its 't' on"
        elif kind == "slowed":
            if not (_num(e.get("factor")) and e["factor"] > 0):
                return f"{where} 'factor' is not a number > 0"
        elif kind == "joined":
            if not _point(e.get("at")):
                return f"{where} 'at' is not a point [x, y]"
        return None


def read_run_folder(run_dir: Path) -> RunFolder:
    """``run_dir``'s records, checked (module doc); an :class:`InputError` names the file and
    the field that is not what this version writes."""
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: no such folder")
    path = run_dir / "result.json"
    for need in (run_dir / "trace.jsonl", path):
        if not need.exists() and not need.is_symlink():
            raise InputError(f"{run_dir}: no {need.name} (not a run folder, or a run that did "
                             f"not finish writing its records)")
        regular_file(need)
    result = read_json_file(path)
    check_result(result, path)
    return _folder(run_dir, result, _Fields(path))


def _folder(run_dir: Path, r: dict[str, Any], f: _Fields) -> RunFolder:
    """The checks of ``result.json``'s fields (``r``: its data, of this version)."""
    cfg = f.get(r, "", "config")
    g = f.get(cfg, "config", "grid")
    nx = f.need(g, "config.grid", "nx", lambda x: _int(x, 1, MAX_SIDE), f"an integer from 1 "
                f"to {MAX_SIDE}")
    ny = f.need(g, "config.grid", "ny", lambda x: _int(x, 1, MAX_SIDE), f"an integer from 1 "
                f"to {MAX_SIDE}")
    side = f.need(g, "config.grid", "cell", lambda x: _num(x, 1e-9, 1e6), "a size in metres")

    def in_grid(c: object) -> bool:
        return _pair(c) and 0 <= c[0] < nx and 0 <= c[1] < ny

    def shape(b: object) -> bool:
        if isinstance(b, dict):
            a, z = b.get("from"), b.get("to")
            return in_grid(a) and in_grid(z) and a[0] <= z[0] and a[1] <= z[1]
        return in_grid(b)

    blocked = g.get("blocked") or []
    if not (isinstance(blocked, list) and all(shape(b) for b in blocked)):
        raise f.fail("config.grid.blocked", "must be cells and {from, to} ranges of the grid")
    mask = blocked_mask(blocked, nx, ny)
    jj, ii = np.nonzero(mask)
    grid = Grid(nx, ny, float(side), frozenset(zip(ii.tolist(), jj.tolist(), strict=True)))

    robots = f.get(cfg, "config", "robots")
    start = f.need(robots, "config.robots", "start", _point, "a point [x, y]")
    team = f.need(robots, "config.robots", "team", lambda x: isinstance(x, list) and x,
                  "a list of robots")
    starts: dict[int, Point] = {}
    for k, spec in enumerate(team):
        where = f"config.robots.team[{k}]"
        rid = f.need(spec, where, "id", lambda x: _int(x, 1, MAX_ROBOT_ID),
                     f"a robot id from 1 to {MAX_ROBOT_ID}")
        if rid in starts:
            raise f.fail(f"{where}.id", f"robot {rid} is in the team twice")
        p = spec.get("start")
        if p is not None and not _point(p):
            raise f.fail(f"{where}.start", "must be a point [x, y] or null")
        starts[rid] = (float((p or start)[0]), float((p or start)[1]))
    f.need(cfg, "config", "name", lambda x: isinstance(x, str), "a string")
    f.need(cfg, "config", "seed", _int, "a seed")
    algo = f.get(cfg, "config", "algorithm")
    name = f.need(algo, "config.algorithm", "name", lambda x: isinstance(x, str), "a string")

    section = f.get(r, "", "algorithm")
    f.need(section, "algorithm", "name", lambda x: x == name, f"the config's {name[:40]!r}")
    if not isinstance(section.get("robots", []), list):
        raise f.fail("algorithm.robots", "must be a list")
    for key, ok, what, optional in (
            ("scenario", lambda x: isinstance(x, str), "a string", False),
            ("seed", _int, "a seed", False),
            ("completed", lambda x: isinstance(x, bool), "true or false", False),
            ("reason", lambda x: isinstance(x, str), "a string", True),
            ("coverage_time_s", _time, "a time", not r.get("completed")),
            ("end_time_s", _time, "a time", False),
            ("cells_total", _int, "a count", False),
            ("cells_covered", _int, "a count", False),
            ("target_cells", _int, "a count", True),
            ("total_distance_m", _num, "a number", False),
            ("fluid_bound_s", _num, "a number", True),
            ("ratio_to_fluid_bound", _num, "a number", True),
            ("blind_bound_s", _num, "a number", True),
            ("ratio_to_blind_bound", _num, "a number", True)):
        f.need(r, "", key, ok, what, optional)
    targets = f.need(r, "", "targets", lambda x: isinstance(x, list) and all(map(in_grid, x)),
                     "a list of cells of the grid")
    entries = f.need(r, "", "robots", lambda x: isinstance(x, list), "a list")
    seen = []
    for k, entry in enumerate(entries):
        where = f"robots[{k}]"
        seen.append(f.need(entry, where, "id", lambda x: _int(x) and x in starts,
                           "a robot of the team"))
        for key in ("distance_m", "busy_time_s", "idle_time_s"):
            f.need(entry, where, key, _num, "a number")
        f.need(entry, where, "cells_covered", _int, "a count")
    if sorted(seen) != sorted(starts):
        raise f.fail("robots", "must be the team's robots (config.robots.team), once each")
    inv = f.get(r, "", "invariants")
    for key in ("double_covered_cells", "ownership_violations"):
        f.need(inv, "invariants", key, _int, "a count")
    f.need(r, "", "failures", lambda x: isinstance(x, list), "a list")
    msgs = r.get("messages")
    if msgs is not None:
        if not isinstance(msgs, dict):
            raise f.fail("messages", "must be a map")
        if "sent" in msgs and not _int(msgs["sent"]):
            raise f.fail("messages.sent", "must be a count")
        dropped = msgs.get("dropped") or {}
        if not (isinstance(dropped, Mapping) and all(_int(v) for v in dropped.values())):
            raise f.fail("messages.dropped", "must be a map of counts")
    return RunFolder(run_dir, r, grid, mask, tuple(sorted(starts)), starts,
                     frozenset((c[0], c[1]) for c in targets), name)
