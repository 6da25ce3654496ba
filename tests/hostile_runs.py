"""Hostile inputs run as whole ``mdcpp`` processes: the process-level fuzz campaign.

:func:`generate` draws one :class:`Case` of a family (the files it needs and the command that
reads them) from a seed; :func:`run_case` runs it as a process of its own, as a user would,
with a wall-clock limit and an address-space cap well above the memory budget, and classifies
what happened (:data:`OUTCOMES`). ``tests/test_hostile_runs.py`` runs a few cases of every family
in CI; ``benchmarks/fuzz_campaign.py --processes N`` runs many (docs/testing.md, "Fuzzing").

The families are the inputs a user, a map file, a hostile agent or a damaged folder can give:

- ``grid``: sizes, cells, origins and obstacle lists at and past the edges of their types (huge,
  non-finite, negative, tiny, over-long integers, rectangles far outside the grid);
- ``map``: map_server maps (PGM headers that claim huge images, cut or junk data, tiny or huge
  resolutions, origins off the pixel grid) and polygon maps (GeoJSON and WKT with non-finite or
  huge coordinates, many vertices, self-intersections, nothing);
- ``team``: speeds, jitters, team sizes, targets and periods that make a run huge or endless;
- ``events``: fail, slow, pause and join events at odd times, for odd robots, with odd factors;
- ``agents``: a run whose agents' reports also carry random commands and trace events, through
  the kernel's wire form (``hostile_agent.py``);
- ``study``: a finished study's folder with its records damaged, resumed.
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import re
import resource
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

HERE = Path(__file__).resolve().parent
FAMILIES = ("grid", "map", "team", "events", "agents", "study")
OUTCOMES = ("ran", "refused", "failed", "traceback", "warning", "past_limit", "over_memory")
"""``ran``: exit 0; ``refused``: exit 2 (the input is wrong), ``failed``: exit 1 (a valid input
that could not run or finish), each saying why in an ``mdcpp:`` line, with no traceback; the
rest are bugs: ``traceback`` (a traceback, a signal, another exit code, or an error that says
nothing), ``warning`` (a library's Python warning printed, as ``warnings.warn`` prints one),
``past_limit`` (still running at the wall-clock limit), ``over_memory`` (a peak resident memory
over :data:`MEMORY_LIMIT`)."""
MEMORY_LIMIT = 2 * 2**30
"""The most a process may hold (bytes of peak resident memory): the default memory budget."""
ADDRESS_CAP = 4 * 2**30
"""The address space each process is given: a runaway fails fast instead of swapping."""
PYTHON_WARNING = re.compile(r"^\S.*:\d+: \w*Warning: ", re.MULTILINE)
"""A warning as Python's ``warnings`` module prints it: ``file:line: Category: message``."""
WALL_LIMIT_S = 120.0
"""How long a process may run."""

TABLE1 = [
    {"id": 1, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.10},
    {"id": 2, "alpha": 1.0, "v_max": 2.0, "v_det": 0.8, "v_int": 0.12},
    {"id": 3, "alpha": 1.0, "v_max": 5.0, "v_det": 0.6, "v_int": 0.08},
    {"id": 4, "alpha": 1.0, "v_max": 4.0, "v_det": 0.12, "v_int": 0.06},
]
BASE = {"name": "hostile", "seed": 1, "grid": {"nx": 6, "ny": 6, "cell": 10.0},
        "targets": {"cells": [[0, 0], [3, 3]]},
        "robots": {"start": [0.0, 0.0], "jitter": 0.3, "team": TABLE1[:3]},
        "algorithm": {"name": "mdcpp"}, "limits": {"max_time_s": 20000.0}}
"""A small valid scenario every case starts from."""


@dataclass
class Case:
    """One hostile input: ``files`` (name -> bytes) written into a fresh folder, and ``argv``
    (the command after ``python -m``, run in that folder)."""

    family: str
    seed: int
    what: str  # a short description of what was drawn
    files: dict[str, bytes]
    argv: list[str]


@dataclass
class Outcome:
    """What running a :class:`Case` gave."""

    case: Case
    outcome: str
    code: int | None
    seconds: float
    max_rss: int  # bytes
    line: str  # the first line of stderr's error, or of its traceback
    stderr: str = field(repr=False, default="")


# --- values at the edges --------------------------------------------------------------------

EDGE_NUMBERS = [0, 1, -1, 2, 0.5, -0.0, 1e-300, 5e-324, 1e-17, 1e-9, 1e6, 1e300, 2**31, 2**63,
                2**64, 10**4400, math.nan, math.inf, -math.inf, True, "8", None, [], {}]


def edge(rng: random.Random) -> Any:
    """A value at the edge of a number's type (or not a number at all)."""
    return rng.choice(EDGE_NUMBERS)


def _short(x: Any) -> str:
    """``repr(x)``, but a few words for an integer too long to print."""
    if isinstance(x, int) and x.bit_length() > 64:
        return f"<an integer of {x.bit_length()} bits>"
    return repr(x)


def _yaml(data: Any) -> bytes:
    """``data`` as YAML, integers of any length included (Python's limit on converting them to
    text is lifted for the dump, then put back)."""
    limit = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)
    try:
        return yaml.safe_dump(data, sort_keys=False, width=10**9).encode()
    finally:
        sys.set_int_max_str_digits(limit)


def _scenario_case(family: str, seed: int, what: str, data: dict[str, Any],
                   files: dict[str, bytes] | None = None, run: bool = True) -> Case:
    files = {**(files or {}), "scenario.yaml": _yaml(data)}
    argv = (["mdcpp_sim.cli", "run", "scenario.yaml", "--out", "out", "--no-figures"] if run
            else ["mdcpp_sim.cli", "validate", "scenario.yaml"])
    return Case(family, seed, what, files, argv)


# --- the families -------------------------------------------------------------------------

def _grid(rng: random.Random, seed: int) -> Case:
    data = copy.deepcopy(BASE)
    g = data["grid"]
    key = rng.choice(["nx", "ny", "cell", "blocked", "blocked", "origin", "size"])
    if key in ("nx", "ny", "cell"):
        g[key] = edge(rng)
    elif key == "size":
        g["nx"] = g["ny"] = rng.choice([12, 40, 256, 1000, 3000, 10000, 10**6])
    elif key == "origin":
        g["map"] = {"file": "none.pgm", "origin": [edge(rng), edge(rng)]}
    else:
        far = rng.choice([6, 7, 100, 100000, 2**40, -1])
        g["blocked"] = rng.choice([
            [{"from": [0, 0], "to": [far, far]}],
            [[i % 6, i // 6 % 6] for i in range(rng.choice([1, 36, 5000]))],
            [[edge(rng), edge(rng)]],
            [{"from": [edge(rng), 0], "to": [1, 1]}],
        ])
    return _scenario_case("grid", seed, f"grid.{key}", data, run=rng.random() < 0.5)


def _pgm(w: int, h: int, body: bytes | None, rng: random.Random) -> bytes:
    """A PGM image of ``w`` x ``h`` pixels: ``body`` as its data, or (None) a plausible floor
    plan, free with walls and blocks."""
    if body is None:
        pixels = bytearray(b"\xfe" * (w * h))
        for _ in range(rng.randrange(6)):  # blocks: occupied pixels
            x0, y0 = rng.randrange(max(w, 1)), rng.randrange(max(h, 1))
            n = min(w, x0 + rng.randrange(1, 25)) - x0
            for y in range(y0, min(h, y0 + rng.randrange(1, 25))):
                pixels[y * w + x0: y * w + x0 + n] = b"\x00" * n
        body = bytes(pixels[: w * h])
    return f"P5\n{w} {h}\n255\n".encode() + body


def _maybe(rng: random.Random, good: Any, *bad: Any) -> Any:
    """``good`` mostly; now and then one of ``bad``."""
    return good if rng.random() < 0.8 else rng.choice(bad)


def _map(rng: random.Random, seed: int) -> Case:
    """A map that is mostly right (a plausible floor plan or area), with now and then a field,
    the file or the grid wrong; the targets drawn from the free cells, the robots starting in
    the middle of the area."""
    data = copy.deepcopy(BASE)
    data["targets"] = {"random": {"count": 3, "layout": "uniform"}}
    data["robots"]["start"] = [15.0, 30.0]
    if rng.random() < 0.5:
        w, h = _maybe(rng, (60, 60), (20000, 20000), (0, 0), (60, 1), (10**6, 10**6))
        body = _maybe(rng, None, b"", b"\x00" * 17, bytes(rng.getrandbits(8) for _ in range(64)))
        if w * h > 10**6:
            body = body or b""  # the header lies: the data is short
        meta = {"image": _maybe(rng, "map.pgm", "missing.pgm", "/dev/zero", "."),
                "resolution": _maybe(rng, rng.choice([1.0, 0.5, 2.0]), 0.001, 1e6, 3.0, edge(rng)),
                "origin": _maybe(rng, [0.0, 0.0, 0.0], [-10.0, -10.0, 0.0], [0.25, 0.0, 0.0],
                                 [math.nan, 0.0, 0.0]),
                "negate": _maybe(rng, 0, 1, 2, edge(rng)), "occupied_thresh": 0.65,
                "free_thresh": _maybe(rng, 0.196, 0.9, -1)}
        data["grid"]["map"] = {"file": "map.yaml",
                               "unknown": _maybe(rng, "blocked", "free", "maybe")}
        if rng.random() < 0.2:
            data["grid"][rng.choice(["nx", "ny", "cell"])] = edge(rng)
        files = {"map.yaml": _yaml(meta), "map.pgm": _pgm(w, h, body, rng)}
        what = f"map_server {w}x{h} resolution {_short(meta['resolution'])}"
    else:
        n = _maybe(rng, rng.choice([5, 8, 40]), 4, 100000)
        ring = [[30 + 29 * math.cos(2 * math.pi * k / n), 30 + 29 * math.sin(2 * math.pi * k / n)]
                for k in range(n)]
        bad = _maybe(rng, None, math.inf, math.nan, 1e308, -1e308)
        if bad is not None and ring:
            ring[rng.randrange(len(ring))] = [bad, 1.0]
        ring.append(list(ring[0]))
        hole = [[25, 25], [35, 25], [35, 35], [25, 35], [25, 25]]
        shape = _maybe(rng, "ring", "bowtie", "empty", "point")
        coords = {"ring": [ring, hole] if rng.random() < 0.5 else [ring],
                  "bowtie": [[[0, 0], [60, 60], [60, 0], [0, 60], [0, 0]]],
                  "empty": [], "point": [[[1, 1]]]}.get(shape, [])
        if rng.random() < 0.5:
            text = json.dumps({"type": "Polygon", "coordinates": coords}).encode()
            name = "area.geojson"
        else:
            rings = ", ".join("(" + ", ".join(f"{x!r} {y!r}" for x, y in r) + ")" for r in coords)
            text = f"POLYGON ({rings})".replace("nan", "NaN").replace("inf", "Inf").encode()
            name = "area.wkt"
        data["grid"]["map"] = {"file": name,
                               "origin": _maybe(rng, [0.0, 0.0], [1e300, 0], [edge(rng), 0])}
        files = {name: text}
        what = f"polygon {name} {shape} n={_short(n)} bad={bad!r}"
    return _scenario_case("map", seed, what, data, files, run=rng.random() < 0.7)


def _team(rng: random.Random, seed: int) -> Case:
    data = copy.deepcopy(BASE)
    key = rng.choice(["speed", "jitter", "size", "targets", "period", "limit"])
    if key == "speed":
        robot = rng.choice(data["robots"]["team"])
        robot[rng.choice(["v_max", "v_det", "v_int", "alpha"])] = rng.choice(
            [1e-300, 1e-9, 1e300, edge(rng)])
    elif key == "jitter":
        data["robots"]["jitter"] = rng.choice([1e-17, 1e-16, 1e-9, 0.999999, 1.0, edge(rng)])
    elif key == "size":
        n = rng.choice([64, 1000, 5000])
        data["robots"]["team"] = [{**TABLE1[k % 4], "id": k + 1} for k in range(n)]
    elif key == "targets":
        data["grid"] = {"nx": 2000, "ny": 2000, "cell": 1.0}
        data["targets"] = {"random": {"count": rng.choice([10, 4_000_000]), "layout": "uniform"}}
    elif key == "period":
        data["algorithm"][rng.choice(["eta_s", "heartbeat_s"])] = rng.choice(
            [1e-9, 1e-300, 1e300, edge(rng)])
    else:
        data["limits"]["max_time_s"] = rng.choice([1e-300, 1e300, 1e12, edge(rng)])
    return _scenario_case("team", seed, f"robots/algorithm {key}", data, run=rng.random() < 0.7)


def _events(rng: random.Random, seed: int) -> Case:
    data = copy.deepcopy(BASE)
    data["algorithm"]["failures"] = rng.choice(["reclaim", "ignore"])
    events = []
    for _ in range(rng.randint(1, 4)):
        do = rng.choice(["fail", "slow", "pause", "join", "explode"])
        e: dict[str, Any] = {"t": rng.choice([0.0, 1e-9, 50.0, 300.0, 1e12, edge(rng)]),
                             "robot": rng.choice([1, 2, 3, 9, 0, edge(rng)]), "do": do}
        if do == "slow":
            e["factor"] = rng.choice([0.5, 1e-300, 1e-9, 2.0, edge(rng)])
        elif do == "pause":
            e["until"] = rng.choice([100.0, 1e12, 1e300, edge(rng)])
        elif do == "join":
            e["start"] = rng.choice([[0.0, 0.0], [59.0, 59.0], [1e9, 0], [edge(rng), 0]])
        events.append(e)
    data["events"] = events
    return _scenario_case("events", seed, ", ".join(str(e["do"]) for e in events), data)


def _agents(rng: random.Random, seed: int) -> Case:
    data = copy.deepcopy(BASE)
    data["seed"] = rng.randint(1, 10**6)
    return Case("agents", seed, "random commands and trace events in the agents' reports",
                {"scenario.yaml": _yaml(data)},
                [str(HERE / "hostile_agent.py"), "scenario.yaml", str(seed), "out"])


STUDY = {"name": "hostile-study", "base": "scenario.yaml", "trials": 2, "arms": [
    {"label": "MDCPP", "algorithm": "mdcpp"}, {"label": "Sweep", "algorithm": "sweeping"}]}
DAMAGE = ("delete", "truncate", "junk", "folder", "devnull", "nan", "huge", "json_any", "empty")


def _study(rng: random.Random, seed: int) -> Case:
    """A study run to the end, then damaged and resumed: ``hostile_study.py`` does all three
    (the damage needs the finished folder)."""
    base = copy.deepcopy(BASE)
    base["robots"]["team"] = TABLE1[:2]
    base["grid"] = {"nx": 4, "ny": 4, "cell": 10.0}
    damage = [(rng.choice(["study.json", "runs.csv", "runs.csv", "summary.json",
                           "runs.rejected.csv", "summary.md"]), rng.choice(DAMAGE),
               rng.getrandbits(32))
              for _ in range(rng.randint(1, 3))]
    return Case("study", seed, "; ".join(f"{f}: {d}" for f, d, _ in damage),
                {"scenario.yaml": _yaml(base), "study.yaml": _yaml(STUDY),
                 "damage.json": json.dumps(damage).encode()},
                [str(HERE / "hostile_study.py"), "study.yaml", "damage.json", "out"])


GENERATORS = {"grid": _grid, "map": _map, "team": _team, "events": _events, "agents": _agents,
              "study": _study}


def generate(family: str, seed: int) -> Case:
    """Case ``seed`` of ``family`` (the same case for the same pair, on every machine)."""
    return GENERATORS[family](random.Random(f"{family}-{seed}"), seed)


# --- running one ----------------------------------------------------------------------------

def _cap() -> None:  # in the child, before it runs python
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_CAP, ADDRESS_CAP))


def run_case(case: Case, folder: Path, wall_limit_s: float = WALL_LIMIT_S) -> Outcome:
    """Run ``case`` in ``folder`` as its own process; what happened, with the process's own peak
    resident memory (its children, e.g. spawned agents, are not counted)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in [str(HERE.parent), os.environ.get("PYTHONPATH", "")] if p)}
    command = [sys.executable, *(["-m"] if case.argv[0].startswith("mdcpp_sim") else []),
               *case.argv]
    t0 = time.monotonic()
    with open(folder / "stdout.txt", "wb") as stdout:
        proc = subprocess.Popen(command, cwd=folder, stdout=stdout, stderr=subprocess.PIPE,
                                env=env, preexec_fn=_cap)
    err: list[bytes] = []
    reader = threading.Thread(target=lambda: err.append(proc.stderr.read()))
    reader.start()
    killed = threading.Event()
    timer = threading.Timer(wall_limit_s, lambda: (killed.set(), proc.kill()))
    timer.start()
    _, status, usage = os.wait4(proc.pid, 0)  # the rusage of this child alone
    timer.cancel()
    reader.join()
    proc.stderr.close()
    proc.returncode = code = os.waitstatus_to_exitcode(status)
    text = b"".join(err).decode("utf-8", "replace")
    rss = usage.ru_maxrss * 1024
    seconds = time.monotonic() - t0
    said = (folder / "stdout.txt").read_text(encoding="utf-8", errors="replace")
    return Outcome(case, classify(code, text, killed.is_set(), rss, said), code, seconds, rss,
                   _first_line(text), text)


def classify(code: int | None, stderr: str, past: bool, rss: int, stdout: str = "") -> str:
    """The :data:`OUTCOMES` class of a process that exited with ``code`` and wrote ``stderr``
    and ``stdout``: a refusal or failure says ``mdcpp: ...`` why (the problems of a scenario
    each on a line of their own after it), or is a run that did not cover every cell (exit 1,
    ``INCOMPLETE`` in its summary), and shows no traceback."""
    if past:
        return "past_limit"
    if rss > MEMORY_LIMIT:
        return "over_memory"
    if "Traceback" in stderr or code not in (0, 1, 2):
        return "traceback"
    if PYTHON_WARNING.search(stderr):
        return "warning"
    if code == 0:
        return "ran"
    said = [line for line in stderr.splitlines()
            if line.startswith("mdcpp: ") and not line.startswith("mdcpp: warning: ")]
    if not said and not (code == 1 and "INCOMPLETE" in stdout):
        return "traceback"
    return "refused" if code == 2 else "failed"


def _first_line(stderr: str) -> str:
    """The line that says what happened: the first error, else a traceback's last line."""
    lines = stderr.strip().splitlines()
    said = [line for line in lines if line.startswith(("mdcpp: error: ", "mdcpp: run failed"))]
    return (said or lines or [""])[-1 if not said else 0][:300]
