"""A long fuzzing campaign over the same targets as ``tests/test_fuzz.py``.

CI runs each target's bounded, derandomized examples; this runs them for as long as asked, in
chunks of fresh random examples, and prints per target the examples run, the distinct outcomes
reached (``ok`` and each kind of refusal, see ``tests/fuzz_targets.py``) and the failures found
(each with hypothesis's shrunk falsifying example). A failure is a bug: fix it, and add its
example as a regression test in ``tests/test_fuzz.py``. docs/testing.md, "Fuzzing", has
the figures of the last campaign.

    python benchmarks/fuzz_campaign.py [--examples 20000] [--minutes 10] [--targets a,b]

``--examples`` is per target; ``--minutes`` is the whole campaign's budget, shared equally by
the targets (a target stops at whichever limit comes first).

With ``--processes N`` it runs instead N hostile cases as whole ``mdcpp`` processes
(``tests/hostile_runs.py``: grid, map, team, events, agents and study families in turn, case
``--first``, ``--first + 1``, ... of each), ``--jobs`` at a time, and prints per family the cases
in each outcome class, the slowest case and the largest peak memory, then every case whose
outcome is a bug (a traceback, a library's warning, past the wall-clock limit, over 2 GiB) with
how to run it again.

    python benchmarks/fuzz_campaign.py --processes 500 [--jobs 2] [--first 0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fuzz_targets import TARGETS, Target, close_session  # noqa: E402
from hostile_runs import FAMILIES, OUTCOMES, Outcome, generate, run_case  # noqa: E402
from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

CHUNK = 500  # examples per hypothesis run (each run draws from a fresh random seed)


@dataclass
class Figures:
    """What one target's campaign reached."""

    examples: int = 0
    outcomes: set[str] = field(default_factory=set)
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0


def campaign(target: Target, examples: int, seconds: float, rng: random.Random) -> Figures:
    """Run ``target`` until ``examples`` examples or ``seconds`` of wall time."""
    fig = Figures()
    t0 = time.monotonic()
    while fig.examples < examples and time.monotonic() - t0 < seconds:
        n = min(CHUNK, examples - fig.examples)

        @seed(rng.getrandbits(64))
        @settings(max_examples=n, deadline=None, database=None, derandomize=False,
                  suppress_health_check=list(HealthCheck), print_blob=False)
        @given(target.strategy)
        def run(x):  # noqa: ANN001, ANN202
            if time.monotonic() - t0 >= seconds:
                return  # out of time: the rest of the chunk is skipped cheaply
            fig.examples += 1
            fig.outcomes.add(target.check(x))

        report = io.StringIO()
        try:
            with contextlib.redirect_stdout(report):
                run()
        except Exception as e:  # noqa: BLE001 - a failure found: record it and go on
            notes = "\n".join(getattr(e, "__notes__", []))
            fig.failures.append(f"{type(e).__name__}: {(str(e) or '?').splitlines()[0][:200]}"
                                f"\n{notes[:2000]}\n{report.getvalue().strip()[:2000]}")
    fig.seconds = time.monotonic() - t0
    return fig


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--examples", type=int, default=20000, help="examples per target")
    p.add_argument("--minutes", type=float, default=10.0, help="the whole campaign's budget")
    p.add_argument("--targets", default=",".join(TARGETS), help="comma-separated target names")
    p.add_argument("--seed", type=int, default=None, help="seed the chunks' seeds (repeatable)")
    p.add_argument("--processes", type=int, default=0,
                   help="run this many hostile cases as mdcpp processes instead")
    p.add_argument("--jobs", type=int, default=2, help="processes at a time (--processes)")
    p.add_argument("--first", type=int, default=0, help="the first case of each family")
    p.add_argument("--keep", default=None, help="keep every case's folder under this folder")
    args = p.parse_args(argv)
    if args.processes:
        return process_campaign(args.processes, args.jobs, args.first, args.keep)
    names = [n for n in args.targets.split(",") if n]
    unknown = [n for n in names if n not in TARGETS]
    if unknown:
        p.error(f"unknown targets {unknown}; choose from {sorted(TARGETS)}")
    rng = random.Random(args.seed)
    per_target = args.minutes * 60 / len(names)
    print(f"{'target':<15} {'examples':>9} {'outcomes':>9} {'failures':>9} {'seconds':>8}")
    total = Figures()
    found: list[tuple[str, str]] = []
    try:
        for name in names:
            fig = campaign(TARGETS[name], args.examples, per_target, rng)
            print(f"{name:<15} {fig.examples:>9} {len(fig.outcomes):>9} {len(fig.failures):>9} "
                  f"{fig.seconds:>8.0f}", flush=True)
            total.examples += fig.examples
            total.seconds += fig.seconds
            found += [(name, f) for f in fig.failures]
    finally:
        close_session()
    print(f"{'total':<15} {total.examples:>9} {'':>9} {len(found):>9} {total.seconds:>8.0f}")
    for name, failure in found:
        print(f"\n--- {name}: {failure}")
    return 1 if found else 0


BUGS = ("traceback", "warning", "past_limit", "over_memory")


def process_campaign(n: int, jobs: int, first: int, keep: str | None) -> int:
    """``n`` hostile cases as processes (module doc); 1 if any is a bug."""
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    cases = [generate(FAMILIES[k % len(FAMILIES)], first + k // len(FAMILIES)) for k in range(n)]
    root = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="mdcpp-campaign-"))
    t0 = time.monotonic()
    done: list[Outcome] = []

    def one(k: int) -> Outcome:
        c = cases[k]
        got = run_case(c, root / f"{c.family}-{c.seed}")
        if not keep:
            import shutil

            shutil.rmtree(root / f"{c.family}-{c.seed}", ignore_errors=True)
        return got

    with ThreadPoolExecutor(jobs) as pool:
        for got in pool.map(one, range(n)):
            done.append(got)
            print(f"\r{len(done)}/{n} cases, {time.monotonic() - t0:.0f} s", end="",
                  file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"{'family':<8}" + "".join(f"{o:>12}" for o in OUTCOMES)
          + f"{'slowest s':>11}{'peak MiB':>10}")
    for family in (*FAMILIES, "total"):
        mine = [d for d in done if family in (d.case.family, "total")]
        print(f"{family:<8}" + "".join(f"{sum(d.outcome == o for d in mine):>12}"
                                       for o in OUTCOMES)
              + f"{max(d.seconds for d in mine):>11.1f}"
              + f"{max(d.max_rss for d in mine) / 2**20:>10.0f}")
    bugs = [d for d in done if d.outcome in BUGS]
    for d in bugs:
        print(f"\n--- {d.case.family} case {d.case.seed} ({d.case.what}): {d.outcome}, exit "
              f"{d.code}, {d.seconds:.1f} s, {d.max_rss / 2**20:.0f} MiB\n    {d.line}\n"
              f"    again: python -c 'import sys; sys.path.insert(0, \"tests\"); import "
              f"hostile_runs as h; from pathlib import Path; print(h.run_case(h.generate("
              f"\"{d.case.family}\", {d.case.seed}), Path(\"case\")))'")
    return 1 if bugs else 0


if __name__ == "__main__":
    sys.exit(main())
