"""Record every shipped scenario's and study's outputs, or compare two recordings.

A maintainer's check for changes that must not move results:

    python scripts/record_outputs.py record before/      # on the old commit
    python scripts/record_outputs.py record after/       # on the new one
    python scripts/record_outputs.py compare before/ after/ [--ignore FIELD]...

`record` runs each single-run scenario under `scenarios/` with both algorithms on a few seeds
(`result.json`, `trace.jsonl`) and each study with a few trials (`runs.csv`), through the CLI,
so that it works across refactors. `compare` reports every file that differs; `--ignore` names
a dotted `result.json` field (`robots.*.distance_m`, `algorithm.rounds`) or a `runs.csv` column
that a change is meant to move, and `--ignore-event` a trace event type that a change adds
(`prepared`), and the rest must be identical. Records of an older layout (`docs/records.md`,
"Versions") are lifted to the newer one's before they are compared: the layout moves, no value.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
SEEDS = (0, 1, 7)
STUDY_TRIALS = 3


def record(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for path in sorted((ROOT / "scenarios").glob("*.yaml")):
        if path.name.startswith("scale_"):
            continue  # minutes per run: benchmarks/bench_scale.py runs the scale scenarios
        if path.name == "reserve.yaml":
            continue  # its very slow robot's runs take up to a minute each
        doc = yaml.safe_load(path.read_text())
        if "grid" in doc:
            for algorithm in ("sweeping", "mdcpp"):
                for seed in SEEDS:
                    dest = out / f"{path.stem}-{algorithm}-s{seed}"
                    _cli("run", str(path), "--seed", str(seed), "--algorithm", algorithm,
                         "--no-figures", "--out", str(dest))
        else:
            dest = out / f"study-{path.stem}"
            _cli("study", str(path), "--trials", str(STUDY_TRIALS), "--workers", "2",
                 "--out", str(dest))
        print(f"recorded {path.name}", flush=True)


def _cli(*args: str) -> None:
    done = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", *args], capture_output=True,
                          text=True)
    if done.returncode not in (0, 1):
        raise SystemExit(f"mdcpp {' '.join(args)} failed:\n{done.stderr}")


def _drop(value: object, path: list[str]) -> object:
    if not path:
        return None
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        if head in value:
            value = dict(value)
            if rest:
                value[head] = _drop(value[head], rest)
            else:
                del value[head]
        return value
    if isinstance(value, list) and head == "*":
        return [_drop(v, rest) for v in value]
    return value


def _trace(path: Path, events: list[str]) -> list[str]:
    lines = path.read_text().splitlines()
    return [line for line in lines if json.loads(line).get("type") not in events] if events \
        else lines


def compare(a: Path, b: Path, ignore: list[str], events: list[str] | None = None) -> int:
    events = events or []
    differing = 0
    names = sorted({p.relative_to(a) for p in a.rglob("*") if p.is_file()}
                   | {p.relative_to(b) for p in b.rglob("*") if p.is_file()})
    for name in names:
        if name.name in ("timing.json", "summary.json", "summary.md", "study.json") or \
                name.suffix in (".png", ".gif", ".log", ".txt", ".html"):
            continue
        pa, pb = a / name, b / name
        if not (pa.exists() and pb.exists()):
            print(f"only in one: {name}")
            differing += 1
            continue
        if name.name == "result.json":
            ja, jb = _lift(json.loads(pa.read_text())), _lift(json.loads(pb.read_text()))
            for field in ignore:
                ja, jb = _drop(ja, field.split(".")), _drop(jb, field.split("."))
            same = ja == jb
        elif name.suffix == ".csv":
            same = _csv(pa, ignore) == _csv(pb, ignore)
        elif name.name == "trace.jsonl":
            same = _trace(pa, events) == _trace(pb, events)
        else:
            same = pa.read_bytes() == pb.read_bytes()
        if not same:
            print(f"differs: {name}")
            differing += 1
    print(f"{len(names)} files, {differing} differ")
    return 1 if differing else 0


def _csv(path: Path, ignore: list[str]) -> list[dict[str, str]]:
    with path.open() as f:
        rows = [{k: v for k, v in _lift_row(row).items() if k not in ignore and k != "wall_s"}
                for row in csv.DictReader(f)]
    return sorted(rows, key=lambda r: sorted(r.items()))


_MDCPP_ROBOT = ("locked_s", "prepared_s", "swap_pairs", "searching_s", "searching_m",
                "first_contact_s")
_MDCPP_RUN = ("rounds", "rounds_moving_cells", "cells_moved")
_MDCPP_FAILURES = ("presumptions", "reclaimed", "hand_backs")


def _lift(r: dict) -> dict:
    """A ``result.json`` of schema_version 1 in the layout of version 2 (``docs/records.md``,
    "Versions"): the same values, moved; newer records as they are."""
    if "schema_version" in r:
        return r
    from mdcpp_sim.scenario import algorithm_spec, validate_scenario

    name = r["algorithm"]
    section: dict = {"name": name}
    if name == "mdcpp":
        section.update({k: r[k] for k in _MDCPP_RUN})
        section["robots"] = [{"id": x["id"], **{k: x[k] for k in _MDCPP_ROBOT}}
                             for x in r["robots"]]
        section.update({k: r[k] for k in _MDCPP_FAILURES if k in r})
    robots = [{k: v for k, v in x.items() if k not in _MDCPP_ROBOT} for x in r["robots"]]
    out = {"schema_version": 2}
    for k, v in r.items():
        if k in (*_MDCPP_RUN, *_MDCPP_FAILURES):
            continue
        out[k] = {"algorithm": section, "robots": robots}.get(k, v)
        if k == "cells_total":
            out["cells_blocked"] = r.get("cells_blocked", 0)
    out["invariants"] = {"double_covered": [], **r["invariants"]}
    config = json.loads(json.dumps(r["config"]))
    known = algorithm_spec(name).params.model_fields
    config["algorithm"] = {k: v for k, v in config["algorithm"].items() if k in known}
    out["config"] = validate_scenario(config).meaning()
    return out


def _lift_row(row: dict[str, str]) -> dict[str, str]:
    """A ``runs.csv`` row of schema_version 1 as version 2 writes it (``_lift``)."""
    if "schema_version" in row:
        return row
    out = {"schema_version": "2", **row}
    if row["algorithm"] != "mdcpp":
        out.update(dict.fromkeys((*_MDCPP_RUN, "swap_pairs"), ""))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out", type=Path)
    cmp_ = sub.add_parser("compare")
    cmp_.add_argument("a", type=Path)
    cmp_.add_argument("b", type=Path)
    cmp_.add_argument("--ignore", action="append", default=[])
    cmp_.add_argument("--ignore-event", action="append", default=[], dest="events")
    args = parser.parse_args()
    if args.command == "record":
        record(args.out)
        return 0
    return compare(args.a, args.b, args.ignore, args.events)


if __name__ == "__main__":
    raise SystemExit(main())
