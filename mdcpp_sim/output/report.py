"""``report.html``: one self-contained page that replays a run, or shows a study.

A run's page is built from its folder alone (``result.json`` and ``trace.jsonl``), so that
``mdcpp run`` (at the end of a run) and ``mdcpp report RUN_DIR`` (again, later) are one code path:
:func:`write_run_report`. The page is plain HTML, CSS and a small script drawing on canvases
(``report_run.html`` beside this module), with the run's data embedded as JSON: it needs no
server, no network and no plotting library, and stays small (a plotly page carries ~4 MB of
script before any data). ``docs/architecture.md``, "The report page", says what it shows.

What is embedded, and how big runs stay small (every size is bounded or proportional to the
run's own record, never to frames x cells):

- coverage: each cell's first covering time and robot (one entry a cell, exact);
- ownership: the first partition and, per later partition (a ``partition`` trace event of the
  algorithm's: a re-partition), only the cells whose owner changed (the page replays these
  changes up to the slider's time);
- robots: positions, busy time and distance so far at :data:`MAX_FRAMES` evenly spaced times
  (exact at those times: linear within a leg part, still between parts, a part cut by a
  failure or a pause ending at the cut), each robot's mode in :data:`MODE_BINS` time bins (the
  mode it spent most of the bin in; idle when it was in no leg part, failed from its failure
  on), its failure time and its paused spans;
- messages: the router's running totals (``messages`` trace events) at the same frames:
  messages sent, and copies dropped by cause;
- re-partitions: every later partition, named as every view names it
  (:class:`~mdcpp_sim.output.replay.PartitionNamer`), with its members and the cells it moved
  from whom to whom (``changes``: the cells the page outlines when it is selected);
- events: the kernel's team events and the algorithm's logged events, each with the line
  ``/log`` gives it, the robot's position then and the grid cells it lists;
- the algorithm's own figures (the scalars of ``result.json``'s ``algorithm`` section, and of
  each robot's entry in its ``robots``), whatever they are;
- searching: each robot's spans of moving to find work (``search_start`` to ``search_end``), one
  pair a search.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mdcpp_sim.api.algorithm import PARTITION, SEARCH_END, SEARCH_START
from mdcpp_sim.api.grid import Point
from mdcpp_sim.errors import InputError
from mdcpp_sim.output.animation import frame_times, robot_positions
from mdcpp_sim.output.colours import robot_colour
from mdcpp_sim.output.comparison import arm_colours, caption, change_text
from mdcpp_sim.output.records import AtomicFile
from mdcpp_sim.output.replay import (
    TEAM_EVENTS,
    Motion,
    PartitionNamer,
    log_line,
    team_event_line,
)
from mdcpp_sim.output.run_folder import (
    blocked_mask,
    read_run_folder,
    warn_on_stderr,
    within_memory,
)

MAX_FRAMES = 400  # robot positions and message totals are sampled at this many times at most
MODE_BINS = 600  # the timeline's time bins per robot
PAUSED, FAILED = "paused", "failed"
MODES = ("transit", "detect", "interact", PAUSED, FAILED)
"""What a robot can be doing, as the trace names it: a leg part's mode (a ``paused`` robot
stands still in a part of its own), or failed (from its ``failed`` event on); ``idle`` is none
of them. ``run.mcap`` names them the same (:meth:`~mdcpp_sim.output.replay.Replay.mode`)."""
MODE_CODES = {"transit": "T", "detect": "D", "interact": "I", PAUSED: "P", FAILED: "X",
              None: "-"}
NOT_BUSY = (PAUSED, FAILED)  # as the kernel counts busy time: moving, detecting, interacting


@dataclass
class _Robot:
    start: Point
    parts: list[Motion] = field(default_factory=list)  # in trace order, cut where cut
    search: list[list[float]] = field(default_factory=list)  # [start, end] moving to find work
    failed_t: float | None = None

    def move(self, e: dict[str, Any], t: float) -> None:
        """A leg part starts at ``t``; one under way is cut there (a ``move`` at the cut)."""
        frm = (float(e["from"][0]), float(e["from"][1]))
        self.cut(t, frm)
        self.parts.append(Motion(t, max(t, float(e["until"])), str(e["mode"]), frm,
                                 (float(e["to"][0]), float(e["to"][1]))))

    def cut(self, t: float, at: Point | None = None) -> None:
        """The part under way at ``t``, if any, ends there (``at``: where; else where it had
        got to)."""
        if self.parts and self.parts[-1].until > t:
            last = self.parts[-1]
            self.parts[-1] = Motion(last.t0, max(last.t0, t), last.mode, last.start,
                                    at if at is not None else last.position(t))

    def waypoints(self) -> list[tuple[float, Point]]:
        """``(t, position)`` at its start (t = 0) and at the start and the end of each of its
        parts, in time order: what ``robot_positions`` interpolates (linear within a part,
        still between parts)."""
        out = [(0.0, self.start)]
        for p in self.parts:
            out += [(p.t0, p.start), (p.until, p.end)]
        return out

    def so_far(self, times: np.ndarray, amount: Callable[[Motion], float]) -> list[float]:
        """The sum of ``amount`` over its parts up to each time, exactly: a part under way
        counts in proportion to the time it has run (its speed is constant)."""
        parts = [(p, amount(p)) for p in self.parts]
        parts = [(p, x) for p, x in parts if x > 0]
        if not parts:
            return [0.0] * len(times)
        a = np.array([p.t0 for p, _ in parts])
        span = np.array([p.until - p.t0 for p, _ in parts])
        x = np.array([x for _, x in parts])
        before = np.concatenate([[0.0], np.cumsum(x)])  # the sum before each part began
        k = np.searchsorted(a, times, side="right")  # parts begun by each time
        j = np.maximum(k - 1, 0)
        share = np.clip((times - a[j]) / np.where(span[j] > 0, span[j], 1.0), 0.0, 1.0)
        total = np.where(k > 0, before[j] + share * x[j], 0.0)
        return [round(float(v), 3) for v in total]


def _busy(p: Motion) -> float:
    """A part's busy time, as the kernel counts it (a pause is not busy)."""
    return 0.0 if p.mode in NOT_BUSY else p.until - p.t0


def _travelled(p: Motion) -> float:
    return math.hypot(p.end[0] - p.start[0], p.end[1] - p.start[1])


def run_report_data(result: dict[str, Any], events: Iterator[dict[str, Any]]
                    ) -> dict[str, Any]:
    """What the run page embeds, from ``result.json`` and the trace's events (module doc);
    the algorithm named in ``result.json`` names its partitions and events, if installed."""
    cfg = result["config"]
    g = cfg["grid"]
    nx, ny, side = int(g["nx"]), int(g["ny"]), float(g["cell"])
    ids = sorted(int(r["id"]) for r in result["robots"])
    section = result["algorithm"]
    start = cfg["robots"].get("start") or [0.0, 0.0]
    robots = {int(spec["id"]): _Robot((float(p[0]), float(p[1])))
              for spec in cfg["robots"]["team"] for p in [spec.get("start") or start]}
    for robot_id in ids:
        robots.setdefault(robot_id, _Robot((float(start[0]), float(start[1]))))
    name_of, log = PartitionNamer(section["name"]), log_line(section["name"])
    cover_t: list[float | None] = [None] * (nx * ny)
    cover_by = [0] * (nx * ny)
    owner = np.zeros(nx * ny, dtype=np.int64)
    uncovered = np.ones(nx * ny, dtype=bool)  # so far in the trace (events come in time order)
    initial: list[int] = []
    partitions: list[dict[str, Any]] = []
    marks: list[dict[str, Any]] = []
    kinds: dict[str, dict[str, str]] = {}
    messages: list[tuple[float, int, dict[str, int]]] = []  # t, sent, dropped (running totals)
    for e in events:
        kind, t = e.get("type"), float(e.get("t", 0.0))
        r = robots.get(e.get("robot"))  # type: ignore[arg-type]
        if kind == "move":
            if r is not None:
                r.move(e, t)
        elif kind == "covered":
            k = e["cell"][1] * nx + e["cell"][0]
            if cover_t[k] is None:
                cover_t[k], cover_by[k] = t, int(e["robot"])
                uncovered[k] = False
        elif kind in (SEARCH_START, SEARCH_END):
            if r is None:
                continue
            if kind == SEARCH_START and (not r.search or r.search[-1][1] is not None):
                r.search.append([t, None])
            elif kind == SEARCH_END and r.search and r.search[-1][1] is None:
                r.search[-1][1] = t
        elif kind == "messages":
            messages.append((t, int(e["sent"]), {str(c): int(n) for c, n in e["dropped"].items()}))
        elif kind == PARTITION:
            shares = [(int(robot_id), c[1] * nx + c[0])
                      for robot_id, cells in e.get("cells", {}).items() for c in cells]
            name = name_of(e)
            if e.get("initial"):
                for robot_id, (i, j) in (e.get("goals") or {}).items():
                    shares.append((int(robot_id), j * nx + i))
                for robot_id, k in shares:
                    owner[k] = robot_id
                initial = owner.tolist()
                continue
            partitions.append(_partition(e, name, t, shares, owner, uncovered))
        elif kind in TEAM_EVENTS:
            if kind == "failed" and r is not None and r.failed_t is None:
                r.cut(t)
                r.failed_t = t
            text = team_event_line(e, t)
            if text is not None and isinstance(e.get("robot"), int):
                kinds.setdefault(str(kind), {"kind": str(kind), "level": (
                    "error" if kind == "failed" else "info")})
                marks.append({"t": round(t, 3), "kind": kind, "robot": e["robot"],
                              "text": text, "cells": []})
        else:
            line = log(e)
            if line is not None and isinstance(e.get("robot"), int):
                kinds.setdefault(str(kind), {"kind": str(kind), "level": line[0].level})
                marks.append({"t": round(t, 3), "kind": str(kind), "robot": e["robot"],
                              "text": line[1], "cells": _cells_of(e.get("cells"), nx, ny)})
    end = float(result["coverage_time_s"] if result["completed"] else result["end_time_s"])
    times = frame_times(end, min(MAX_FRAMES, max(2, int(end) + 1)))
    positions, modes, busy, distance = {}, {}, {}, {}
    for robot_id, r in robots.items():
        waypoints = r.waypoints()
        pts = robot_positions(waypoints, times)
        positions[robot_id] = [[round(float(x), 2), round(float(y), 2)] for x, y in pts]
        parts = [(p.t0, p.until, p.mode) for p in r.parts]
        if r.failed_t is not None:
            parts.append((r.failed_t, max(end, r.failed_t), FAILED))
        modes[robot_id] = _mode_bins(parts, end, MODE_BINS)
        busy[robot_id] = r.so_far(times, _busy)
        distance[robot_id] = r.so_far(times, _travelled)
    for m in marks:  # where the robot was (the map rings it when the mark is selected)
        x, y = robot_positions(robots[m["robot"]].waypoints(), np.array([m["t"]]))[0]
        m["at"] = [round(float(x), 2), round(float(y), 2)]
    msg_t = np.array([m[0] for m in messages])
    at = np.searchsorted(msg_t, times, side="right") - 1
    sent = [messages[k][1] if k >= 0 else 0 for k in at]
    causes = sorted({c for m in messages for c in m[2]})
    dropped = {c: [messages[k][2].get(c, 0) if k >= 0 else 0 for k in at] for c in causes}
    left = _cells_left(initial, partitions, cover_t, times, ids)
    by_id = {int(r["id"]): r for r in result["robots"]}
    figures = {r["id"]: _scalars(r) for r in section.get("robots", ())
               if isinstance(r, dict) and type(r.get("id")) is int}
    msgs = result.get("messages") or {}
    to_cover = Counter(initial)
    return {
        "summary": {
            "scenario": result["scenario"], "algorithm": section["name"],
            "figures": _scalars(section),
            "seed": result["seed"], "completed": result["completed"],
            "reason": result["reason"], "coverage_time_s": result["coverage_time_s"],
            "end_time_s": result["end_time_s"], "cells_total": result["cells_total"],
            "cells_covered": result["cells_covered"], "target_cells": result.get("target_cells"),
            "total_distance_m": result["total_distance_m"],
            **{k: result[k] for k in ("fluid_bound_s", "ratio_to_fluid_bound",
                                      "blind_bound_s", "ratio_to_blind_bound")},
            "messages": _message_counts(msgs),
            "failures": result.get("failures") or [],
            "double_covered_cells": result["invariants"]["double_covered_cells"],
            "ownership_violations": result["invariants"]["ownership_violations"],
        },
        "grid": {"nx": nx, "ny": ny, "cell": side},
        **({"blocked": np.flatnonzero(blocked_mask(g["blocked"], nx, ny)).tolist()}
           if g.get("blocked") else {}),
        "targets": [c[1] * nx + c[0] for c in result["targets"]],
        "end": round(end, 3),  # as the cover times: the last cell is covered at the end
        "mode_names": {code: mode or "idle" for mode, code in MODE_CODES.items()},
        "robots": [{"id": robot_id, "colour": robot_colour(k),
                    "busy_s": by_id[robot_id]["busy_time_s"],
                    "idle_s": by_id[robot_id]["idle_time_s"],
                    "distance_m": by_id[robot_id]["distance_m"],
                    "cells_covered": by_id[robot_id]["cells_covered"],
                    "to_cover": to_cover[robot_id] if initial else None,
                    "figures": figures.get(robot_id, {}),
                    "failed_t": (None if robots[robot_id].failed_t is None
                                 else round(robots[robot_id].failed_t, 3)),
                    "paused": [[round(p.t0, 3), round(p.until, 3)]
                               for p in robots[robot_id].parts
                               if p.mode == PAUSED and p.until > p.t0],
                    # when it moved to find work (search_start .. search_end): [start, end]
                    "search": [[round(a, 3), round(end if b is None else min(b, end), 3)]
                               for a, b in robots[robot_id].search if a <= end]}
                   for k, robot_id in enumerate(ids)],
        "cover_t": [None if v is None else round(v, 3) for v in cover_t],
        "cover_by": cover_by,
        "owner0": initial,
        "partitions": partitions,
        "marks": marks,
        "mark_kinds": [kinds[k] for k in TEAM_EVENTS if k in kinds]
                      + [v for k, v in kinds.items() if k not in TEAM_EVENTS],
        "frames": {"t": [round(float(x), 3) for x in times],
                   "pos": {str(robot_id): p for robot_id, p in positions.items()},
                   "sent": sent, "dropped": dropped,
                   "busy": {str(robot_id): busy[robot_id] for robot_id in ids},
                   "distance": {str(robot_id): distance[robot_id] for robot_id in ids},
                   "left": {str(robot_id): v for robot_id, v in left.items()}},
        "modes": {str(robot_id): m for robot_id, m in modes.items()},
    }


def _message_counts(msgs: dict[str, Any]) -> dict[str, Any]:
    """The router's counts as the page labels them (docs/records.md, "Names"): ``sent``
    counts messages, each once however many robots it was for; ``copies`` (one per receiver)
    are what is delivered or dropped, by cause; ``malformed`` publications are neither."""
    dropped = dict(msgs.get("dropped") or {})
    malformed = dropped.pop("malformed", 0)
    return {"sent": msgs.get("sent", 0), "copies": msgs.get("copies", 0),
            "delivered": msgs.get("delivered", 0), "dropped": dropped, "malformed": malformed}


def _cells_of(cells: Any, nx: int, ny: int) -> list[int]:
    """The grid cells (as indices, sorted, once each) an event's ``cells`` lists, or none when
    it is not a list of cells of the grid (an agent's event: anything JSON)."""
    if not isinstance(cells, list):
        return []
    out = set()
    for c in cells:
        if not (isinstance(c, list) and len(c) == 2 and all(type(v) is int for v in c)
                and 0 <= c[0] < nx and 0 <= c[1] < ny):
            return []
        out.add(c[1] * nx + c[0])
    return sorted(out)


def _partition(e: dict[str, Any], name: str, t: float, shares: list[tuple[int, int]],
               owner: np.ndarray, uncovered: np.ndarray) -> dict[str, Any]:
    """One re-partition: its name, members, and the cells it moved (applied to ``owner``).

    A cell is moved when the partition gives it to another robot than its owner so far (as
    the world's ledger counts them): ``changes`` lists them, ``[cell index, new owner]`` in
    the event's order, and they are the cells the page highlights when it is selected;
    ``left`` is each member's uncovered cells before it."""
    members = [int(m) for m in e["members"]]
    owners, counts = np.unique(owner[uncovered], return_counts=True)
    held = dict(zip(owners.tolist(), counts.tolist(), strict=True))
    left = {str(m): held.get(m, 0) for m in members}
    flows: dict[tuple[int, int], int] = {}
    changes = []
    for robot_id, k in shares:
        was = int(owner[k])
        if was != robot_id:
            flows[(was, robot_id)] = flows.get((was, robot_id), 0) + 1
            changes.append([k, robot_id])
            owner[k] = robot_id
    return {"t": round(t, 3), "name": name, "members": members, "moved": len(changes),
            "left": left, "flows": [[a, b, n] for (a, b), n in sorted(flows.items())],
            "changes": changes}


def _scalars(section: dict[str, Any]) -> dict[str, Any]:
    """The numbers (and None) of an algorithm's section of the result: what the page shows of
    figures it does not otherwise know."""
    return {k: v for k, v in section.items() if k not in ("name", "id")
            and (v is None or (isinstance(v, int | float) and not isinstance(v, bool)))}


def _cells_left(owner0: list[int], partitions: list[dict[str, Any]],
                cover_t: list[float | None], times: np.ndarray, ids: list[int]
                ) -> dict[int, list[int]]:
    """Each robot's owned, not yet covered cells at each frame time."""
    # owners as 1 + their place in ids (0: nobody), so that counting takes len(ids) bins
    # however large the ids
    place = {robot_id: k + 1 for k, robot_id in enumerate(ids)}
    own = np.array([place.get(o, 0) for o in owner0] if owner0 else [0] * len(cover_t),
                   dtype=np.int64)
    covered_at = np.array([math.inf if c is None else c for c in cover_t])
    out: dict[int, list[int]] = {robot_id: [] for robot_id in ids}
    k = 0
    for t in times:
        while k < len(partitions) and partitions[k]["t"] <= t:
            for cell, robot_id in partitions[k]["changes"]:
                own[cell] = place.get(robot_id, 0)
            k += 1
        counts = np.bincount(own[covered_at > t], minlength=len(ids) + 1)
        for robot_id in ids:
            out[robot_id].append(int(counts[place[robot_id]]))
    return out


def _mode_bins(parts: list[tuple[float, float, str]], end: float, bins: int) -> str:
    """The mode a robot spent most of each of ``bins`` equal time bins of [0, end] in, one
    letter a bin (:data:`MODE_CODES`; ``-`` for idle: in no leg part)."""
    width = end / bins
    if not width > 0:
        return "-" * bins
    spent = np.zeros((bins, len(MODES)))
    col = {m: k for k, m in enumerate(MODES)}
    for a, b, mode in parts:
        a, b = max(a, 0.0), min(b, end)
        if b <= a or mode not in col:
            continue
        first, last = int(a // width), min(bins - 1, int(b // width))
        for k in range(first, last + 1):
            lo, hi = max(a, k * width), min(b, (k + 1) * width)
            if hi > lo:
                spent[k, col[mode]] += hi - lo
    idle = width - spent.sum(axis=1)
    codes = []
    for k in range(bins):
        m = int(np.argmax(spent[k]))
        codes.append(MODE_CODES[MODES[m]] if spent[k, m] > idle[k] else "-")
    return "".join(codes)


def _page(template: str, title: str, data: dict[str, Any]) -> str:
    # every "<" as \u003c (only strings hold one): no text of the records can end the
    # script or open a comment in it
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    text = resources.files("mdcpp_sim.output").joinpath(template).read_text(encoding="utf-8")
    fill = {"__TITLE__": _escape(title), "__DATA__": blob}  # in one pass: neither inside other
    return re.sub("__TITLE__|__DATA__", lambda m: fill[m.group()], text)


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _write(path: Path, text: str) -> Path:
    """``text`` into ``path``, atomically; a :class:`~mdcpp_sim.errors.WriteError` naming it
    when it cannot be written (a folder in its place, a read-only folder, a full disk)."""
    with AtomicFile(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def _load_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not JSON ({e.msg})") from None


def write_run_report(run_dir: Path, say: Callable[[str], None] = warn_on_stderr) -> Path:
    """Write ``report.html`` into a run's folder from its ``result.json`` and ``trace.jsonl``,
    as :func:`~mdcpp_sim.output.run_folder.read_run_folder` reads them; ``say`` is told of the
    trace lines skipped, in one line."""
    with within_memory(run_dir):
        folder = read_run_folder(run_dir)
        result, name = folder.result, folder.algorithm
        data = run_report_data(result, folder.events())
        title = f"{result['scenario']} - {name} - seed {result['seed']}"
        path = _write(run_dir / "report.html", _page("report_run.html", title, data))
    warning = folder.warning()
    if warning:
        say(warning)
    return path


def study_report_data(summary: dict[str, Any], rows: list[dict[str, str]],
                      study_dir: Path) -> dict[str, Any]:
    """What the study page embeds: the summary with its groups (those that are maps: the
    page's, each with its change), each run's row (its numbers, and the relative link to its
    run page when the study kept one, ``RUNS_KEPT``), each arm's colour and each group's change
    against the baseline as the figure says them (:mod:`~mdcpp_sim.output.comparison`), and the
    line saying what the study ran with."""
    def num(v: str) -> float | None:
        try:
            x = float(v)
        except ValueError:
            return None
        return x if math.isfinite(x) else None

    runs = []
    for r in rows:
        link = _run_page(study_dir, r)
        runs.append({"arm": r["arm"], "sweep_value": r["sweep_value"], "trial": int(r["trial"]),
                     "seed": int(r["seed"]), "completed": r["completed"] == "true",
                     "coverage_time_s": num(r["coverage_time_s"]),
                     "total_distance_m": num(r["total_distance_m"]),
                     "ratio_to_fluid_bound": num(r["ratio_to_fluid_bound"]),
                     "ratio_to_blind_bound": num(r["ratio_to_blind_bound"]),
                     "figures": {c: num(r.get(c, "")) for c in summary.get("figures", ())},
                     "messages_sent": num(r["messages_sent"]), "error": r["error"],
                     "page": link})
    # runs.csv holds rows in the order the workers finished them: the page must not
    runs.sort(key=lambda r: (r["arm"], r["sweep_value"], r["trial"]))
    listed = summary.get("groups")
    groups = [g for g in listed if isinstance(g, dict)] if isinstance(listed, list) else []
    return {"summary": {**summary, "groups": groups}, "runs": runs,  # the page's groups
            "runs_kept": any(r["page"] for r in runs),
            "colours": arm_colours(list(dict.fromkeys(str(g.get("arm")) for g in groups)),
                                   rows),
            "changes": [change_text(g.get("reduction_vs_baseline")) for g in groups],
            "caption": caption(summary)}


def _run_page(study_dir: Path, row: dict[str, str]) -> str | None:
    """The relative path of a trial's run page, if the study folder holds one
    (``runs/<arm>[-<sweep value>]-t<trial>/report.html``); studies keep no runs' records today
    (docs/studies.md), so this is None unless someone put them there."""
    name = row["arm"] + (f"-{row['sweep_value']}" if row["sweep_value"] else "")
    rel = Path("runs") / f"{name}-t{row['trial']}" / "report.html"
    return rel.as_posix() if (study_dir / rel).is_file() else None


def write_study_report(study_dir: Path) -> Path:
    """Write ``report.html`` into a study's folder from its ``summary.json`` and ``runs.csv``."""
    summary = _load_json(study_dir / "summary.json")
    try:
        with (study_dir / "runs.csv").open(encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        raise InputError(f"{study_dir / 'runs.csv'}: cannot read: {e.strerror or e}") from None
    data = study_report_data(summary, rows, study_dir)
    return _write(study_dir / "report.html",
                  _page("report_study.html", f"study {summary['study']}", data))


def write_report(folder: Path) -> Path:
    """``mdcpp report FOLDER``: the run page of a run folder, or the study page of a study
    folder, told apart by what the folder holds."""
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder")
    if any(os.path.lexists(folder / name) for name in ("result.json", "trace.jsonl")):
        return write_run_report(folder)
    if (folder / "summary.json").is_file() and (folder / "runs.csv").is_file():
        return write_study_report(folder)
    raise InputError(f"{folder}: neither a run folder (result.json and trace.jsonl) nor a "
                     f"study folder (summary.json and runs.csv)")
