"""Run the shipped studies and write their results pages: ``docs/results/<study>.md``.

    python scripts/results.py                    # every study under scenarios/ (about half an hour)
    python scripts/results.py --only paper_fig4  # one page (repeatable)

Each page is stamped with the command that makes it again, the commit, the date, the machine
and the wall time, and holds the study's own summary table (``summary.md``), what each arm
cost in rounds and messages, the invariants over every run, and the study's figures. The
index (``docs/results/README.md``) lists every page from their stamps, and every block of the
README and ``docs/`` between ``<!-- results:NAME -->`` and ``<!-- /results:NAME -->`` is
replaced by page NAME's summary table, so that every result in the prose is a generated one.

Numbers are never edited by hand: change the study or the code, run this, and say in
``CHANGELOG.md`` what moved and why. ``--trials N`` and ``--out DIR`` are for trying the
generator itself (a page made with fewer trials says so).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's mdcpp_sim, whatever is installed

import mdcpp_sim  # noqa: E402
from mdcpp_sim.errors import InputError  # noqa: E402

SCENARIOS = ROOT / "scenarios"
PAGES = ROOT / "docs" / "results"
GENERATED = "<!-- made by scripts/results.py: change the study or the code and run it again -->"
BLOCK = re.compile(r"(<!-- results:(?P<name>[\w-]+) -->\n).*?(<!-- /results:(?P=name) -->)",
                   re.S)
"""A block of a doc that holds page ``name``'s summary table."""


@dataclass(frozen=True)
class Stamp:
    """Where a page's numbers came from."""

    command: str
    study: str
    trials: int
    runs: int
    commit: str
    date: str
    machine: str
    wall_s: float
    workers: int


def study_files() -> dict[str, Path]:
    """Every shipped study, by page name (its file's stem): a YAML file with ``arms``."""
    found = {}
    for path in sorted(SCENARIOS.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        if isinstance(data, dict) and "arms" in data:
            found[path.stem] = path
    return found


def description(path: Path) -> str:
    """The study's leading comment, as prose (its usage line left out)."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        text = line[1:].strip()
        if text.startswith("mdcpp study"):
            continue
        lines.append(text)
    return " ".join(t for t in lines if t).strip()


def commit(pages: str = "docs/results") -> str:
    """The checkout's commit, and whether code differs from it (the folder of the pages being
    made, ``pages``, aside)."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=ROOT, text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", ".", f":!{pages}"],
                               cwd=ROOT, text=True, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return f"{head} with uncommitted changes" if dirty.strip() else head


def machine() -> str:
    """Cores, processor, OS and Python: what a wall time depends on."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{os.cpu_count()} cores ({model}), {platform.system()}, "
            f"Python {platform.python_version()}")


def _f(value: float, digits: int = 0) -> str:
    return f"{value:,.{digits}f}"


def cost_table(rows: list[dict[str, str]]) -> str:
    """Per arm (and swept value): runs completed, rounds (those that moved cells), cells moved
    and messages per run, from ``runs.csv``."""
    groups: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        groups[(r["arm"], r["sweep_value"])].append(r)
    swept = any(v for _, v in groups)
    head = ["arm", *(["value"] if swept else []), "completed", "rounds per run (moving cells)",
            "cells moved per run", "messages sent per run", "copies dropped per run"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def mean(rs: list[dict[str, str]], key: str) -> float | None:
        vals = [float(r[key]) for r in rs if r.get(key) not in (None, "")]
        return sum(vals) / len(vals) if vals else None

    for (arm, value), rs in groups.items():
        rounds, moving = mean(rs, "rounds"), mean(rs, "rounds_moving_cells")
        moved = mean(rs, "cells_moved")
        done = sum(r["completed"] == "true" for r in rs)
        cells = [arm, *([value or "-"] if swept else []), f"{done}/{len(rs)}",
                 "-" if rounds is None else f"{_f(rounds)} ({_f(moving or 0)})",
                 "-" if moved is None else _f(moved),
                 _f(mean(rs, "messages_sent") or 0), _f(mean(rs, "messages_dropped") or 0)]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def invariants(rows: list[dict[str, str]]) -> str:
    """One sentence over every run: completed, errors, cells covered twice, violations."""
    n = len(rows)
    done = sum(r["completed"] == "true" for r in rows)
    errors = sum(bool(r["error"]) for r in rows)
    twice = sum(int(r["double_covered_cells"] or 0) for r in rows)
    viol = sum(int(r["ownership_violations"] or 0) for r in rows)
    return (f"Over the {n} runs: {done} completed, {errors} ended in an error, "
            f"{_cells(twice)} covered twice, and {_cells(viol)} in hand-over beyond the bound "
            f"(ownership violations; `docs/model.md`).")


def _cells(n: int) -> str:
    return "1 cell was" if n == 1 else f"{n} cells were"


def write_page(name: str, path: Path, folder: Path, rows: list[dict[str, str]], stamp: Stamp,
               pages: Path) -> Path:
    """``pages/<name>.md`` from a finished study folder and its ``runs.csv`` rows in the plan's
    order (so its tables list the arms as the study does), with its figures beside it."""
    summary = (folder / "summary.md").read_text().strip()
    figures = sorted(folder.glob("*.png"))
    shown = []
    for fig in figures:
        dest = f"{name}.png" if len(figures) == 1 else f"{name}-{fig.stem}.png"
        shutil.copyfile(fig, pages / dest)
        shown.append(dest)
    rel = os.path.relpath(path, pages)
    study = yaml.safe_load(path.read_text())
    fewer = "" if stamp.trials == int(study["trials"]) else " (fewer than the study file's)"
    lines = [
        GENERATED, "",
        f"# {study['name']}", "",
        description(path), "",
        "| made by | |", "| --- | --- |",
        f"| command | `{stamp.command}` |",
        f"| study | [`scenarios/{path.name}`]({rel}): {stamp.trials} "
        f"trial{'s' if stamp.trials != 1 else ''}{fewer}, "
        f"{stamp.runs} runs |",
        f"| commit | `{stamp.commit}` |",
        f"| date | {stamp.date} |",
        f"| machine | {stamp.machine} |",
        f"| wall time | {stamp.wall_s:.0f} s on {stamp.workers} worker processes |", "",
        "## Summary", "",
        summary, "",
        invariants(rows), "",
        "## What each arm cost", "",
        cost_table(rows), "",
    ]
    if shown:
        lines += ["## Figures", ""] + [f"![{name}: {Path(f).stem}]({f})" for f in shown] + [""]
    page = pages / f"{name}.md"
    page.write_text("\n".join(lines))
    return page


def read_stamp(page: Path) -> dict[str, str]:
    """The rows of a page's "made by" table."""
    out = {}
    for line in page.read_text().splitlines():
        m = re.match(r"^\| (command|study|commit|date|machine|wall time) \| (.*) \|$", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def write_index(pages: Path) -> None:
    """``pages/README.md``: every page, what it holds and when it was made."""
    lines = [GENERATED, "", "# Results", "",
             "Every page here is made by `python scripts/results.py` from a shipped study "
             "(`--only NAME` makes one again). The README and the docs cite these pages; what "
             "moved between versions, and why, is in `CHANGELOG.md`.", "",
             "| page | study | commit | date | wall time |", "| --- | --- | --- | --- | --- |"]
    for page in sorted(pages.glob("*.md")):
        if page.name == "README.md":
            continue
        s = read_stamp(page)
        lines.append(f"| [{page.stem}]({page.name}) | {s.get('study', '?')} | "
                     f"{s.get('commit', '?')} | {s.get('date', '?')} | {s.get('wall time', '?')} |")
    (pages / "README.md").write_text("\n".join(lines) + "\n")


def fill_blocks(pages: Path) -> list[Path]:
    """Replace every results block of the README and ``docs/`` by its page's summary table;
    the files changed."""
    changed = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text()
        prefix = "docs/results/" if doc.name == "README.md" else "results/"
        new = BLOCK.sub(lambda m, prefix=prefix: _block(m, pages, prefix), text)
        if new != text:
            doc.write_text(new)
            changed.append(doc)
    return changed


def _block(m: re.Match[str], pages: Path, prefix: str) -> str:
    """A results block filled with its page's summary table and a link to the page (a block
    naming no page is left as it is)."""
    page = pages / f"{m.group('name')}.md"
    if not page.exists():
        return m.group(0)
    link = f"([`{prefix}{page.name}`]({prefix}{page.name}))"
    return f"{m.group(1)}{summary_table_of(page)}\n\n{link}\n{m.group(3)}"


def summary_table_of(page: Path) -> str:
    """The summary table of ``page``."""
    lines = page.read_text().split("## Summary", 1)[1].splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return "\n".join(lines[start:end])


def main(argv: list[str] | None = None) -> int:
    """Run each study asked for (every shipped one by default) and write its page, then the
    index and the results blocks of the docs; the exit status (2: an unknown study or bad
    input)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", action="append", metavar="NAME",
                   help="only this study (its file's stem, e.g. paper_fig4); repeatable")
    p.add_argument("--trials", type=int, metavar="N", help="fewer trials, to try the generator")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N")
    p.add_argument("--out", type=Path, default=PAGES, metavar="DIR",
                   help="where the pages go (default docs/results)")
    args = p.parse_args(argv)
    studies = study_files()
    names = list(dict.fromkeys(args.only or studies))  # a study named twice runs once
    unknown = [n for n in names if n not in studies]
    bad = ([f"no study {', '.join(unknown)} (there are: {', '.join(studies)})"] if unknown
           else [f"--{k} {v}: must be >= 1" for k, v in (("trials", args.trials),
                                                       ("workers", args.workers))
                 if v is not None and v < 1])
    if not bad:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            bad = [f"--out {args.out}: cannot make the folder: {e.strerror or e}"]
    if bad:  # before any study runs
        print(f"results: {bad[0]}", file=sys.stderr)
        return 2
    sha, host = commit(), machine()
    for k, name in enumerate(names, 1):
        path = studies[name]
        print(f"results [{k}/{len(names)}] {name}", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory(prefix=f"results-{name}-") as tmp:
            t0 = time.perf_counter()
            try:
                s = mdcpp_sim.study(path, out=Path(tmp) / "study", trials=args.trials,
                                    workers=args.workers)
            except InputError as e:
                print(f"results: {e}", file=sys.stderr)
                return 2
            wall = time.perf_counter() - t0
            command = " ".join(["python scripts/results.py", f"--only {name}",
                                *([f"--trials {args.trials}"] if args.trials else [])])
            stamp = Stamp(command=command, study=name, trials=int(s.summary["trials"]),
                          runs=len(s.rows), commit=sha, machine=host, wall_s=wall,
                          date=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d"),
                          workers=args.workers)
            page = write_page(name, path, s.out, s.rows, stamp, args.out)
        print(f"results: {page} ({len(s.rows)} runs, {wall:.0f} s)", file=sys.stderr)
    write_index(args.out)
    if args.out.resolve() == PAGES.resolve():
        for doc in fill_blocks(args.out):
            print(f"results: updated the results blocks of {doc.relative_to(ROOT)}",
                  file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
