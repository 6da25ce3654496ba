"""The ``mdcpp`` command line: ``mdcpp run``, ``validate``, ``agent``, ``certs``, ``study`` and
``report``.

Exit status, decided in one place (:func:`main`, from the classes of :mod:`mdcpp_sim.errors`):
0 on success; 2 on input the user can fix (:class:`InputError`: the message names the file and
the field, or the setting); 1 when the run could not start (:class:`SetupError`: nothing is
written), when it started and failed (:class:`RunError`: ``error.txt`` has the details), or when
it did not cover every cell (its records are written); 130 when interrupted (Ctrl-C), 143
when terminated (SIGTERM), after the same clean-up. Never a traceback for any of these.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import gc
import math
import os
import signal
import sys
import textwrap
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path

from mdcpp_sim.api.algorithm import OnFailure
from mdcpp_sim.comm.keys import check_run_id
from mdcpp_sim.errors import InputError, RunError, SetupError
from mdcpp_sim.output.progress import RunProgress
from mdcpp_sim.output.records import (
    TraceWriter,
    claim_run_folder,
    make_out_dir,
    missing_folders,
    remove_empty,
    write_json,
)
from mdcpp_sim.output.viz import summary_text
from mdcpp_sim.scenario import (
    ROBOT_ID_MAX,
    AlgorithmUnavailable,
    Scenario,
    ZenohConfig,
    algorithm_spec,
    load_scenario,
)

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it is cleaned up exactly like Ctrl-C."""

EXIT_STATUS: tuple[tuple[type[BaseException], int, str], ...] = (
    (InputError, EXIT_BAD_INPUT, "error: "),
    (SetupError, EXIT_FAILED, "error: "),
    (RunError, EXIT_FAILED, ""),
    (Terminated, EXIT_TERMINATED, "terminated"),
    (KeyboardInterrupt, EXIT_INTERRUPTED, "interrupted"),
)
"""Each error class, its exit status and the prefix of its one-line message."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # usage errors are bad input: exit 2, no traceback
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"mdcpp: error: {message}\n")


def _run_id(text: str) -> str:
    """``--run``: a run id keys can carry (checked before anything is written)."""
    try:
        return check_run_id(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _out_folder(text: str) -> Path:
    """``--out``: a folder name (an empty one would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("give a folder name (not an empty string)")
    return Path(text)


def _positive(text: str, what: str) -> float:
    """A positive, finite number, or an argparse error asking for ``what``."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give {what}")
    return value


def _seconds(text: str) -> float:
    """``--join-timeout``: a positive, finite number of seconds."""
    return _positive(text, "a positive number of seconds")


LIVE_SPEED = 10.0  # --live's default pace: simulated seconds per wall second


def _speed(text: str) -> float:
    """``--speed``: a positive, finite factor of real time."""
    return _positive(text, "a positive number (simulated seconds per wall second)")


def _port(text: str) -> int:
    """``--live-port``: a TCP port, 0 for any free one."""
    if not text.isdigit() or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: give a port from 0 to 65535")
    return int(text)


def _algorithm(text: str) -> str:
    """``--algorithm``: the name of an installed algorithm (the error lists them)."""
    try:
        algorithm_spec(text)
    except AlgorithmUnavailable as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def _robot_id(text: str) -> int:
    """``mdcpp agent --id``: a robot id as a scenario's ``robots.team[*].id`` may be."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= ROBOT_ID_MAX:
        raise argparse.ArgumentTypeError(
            f"{text!r}: a robot id is a whole number from 1 to {ROBOT_ID_MAX}")
    return value


def _robot_list(text: str) -> list[int]:
    """``mdcpp certs --robots``: robot ids and ranges, e.g. ``1,2,3,4`` or ``1-4,7``."""
    ids: list[int] = []
    for item in text.split(","):
        lo, sep, hi = item.strip().partition("-")
        try:
            first, last = (_robot_id(lo), _robot_id(hi)) if sep else (_robot_id(lo),) * 2
        except argparse.ArgumentTypeError:
            first = last = 0
        if not first or last < first or last - first >= 10_000:
            raise argparse.ArgumentTypeError(
                f"{text!r}: give robot ids from 1 to {ROBOT_ID_MAX} separated by commas, or "
                f"ranges like 1-4 (bad item {item.strip()!r})")
        ids.extend(range(first, last + 1))
    twice = sorted({r for r in ids if ids.count(r) > 1})
    if twice:
        raise argparse.ArgumentTypeError(f"{text!r}: robot {twice[0]} is named twice")
    return sorted(ids)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mdcpp", description="Multi-robot dynamic coverage simulator.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run one scenario")
    _scenario_args(run)
    run.add_argument("--out", type=_out_folder,
                     help="output folder (default: a fresh one under runs/); refused if it "
                          "already holds anything, unless --force")
    run.add_argument("--force", action="store_true",
                     help="let --out name a folder that is not empty: an earlier run's records "
                          "there (result.json, error.txt, trace, figures, partitions/) are "
                          "removed first")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--snapshots", default="24", metavar="N|all",
                     help="partition snapshots to draw (default 24; 'all' for every one)")

    run.add_argument("--no-report", action="store_true",
                     help="skip report.html, the run's replay page (mdcpp report DIR makes it "
                          "later)")
    run.add_argument("--quiet", action="store_true",
                     help="no progress line on stderr (shown only on a terminal, and only once "
                          "a run has taken 2 s)")
    run.add_argument("--animate", action="store_true", help="also write coverage.gif")
    run.add_argument("--mcap", action="store_true",
                     help="also write run.mcap, the run for Foxglove (needs the viz extra; "
                          "docs/foxglove.md)")
    run.add_argument("--live", action="store_true",
                     help="serve the run live over the Foxglove WebSocket protocol, paced to "
                          "--speed times real time (needs the viz extra)")
    run.add_argument("--speed", type=_speed, metavar="X",
                     help=f"with --live: simulated seconds per wall second (default "
                          f"{LIVE_SPEED:g})")
    run.add_argument("--live-host", default="127.0.0.1", metavar="HOST",
                     help="with --live: the address to serve on (default 127.0.0.1; 0.0.0.0 "
                          "for every interface, to watch from another machine)")
    run.add_argument("--live-port", type=_port, default=8765, metavar="P",
                     help="with --live: the port (default 8765, Foxglove's; 0 for any free one)")
    run.add_argument("--live-wait", action="store_true",
                     help="with --live: start the clock only once a Foxglove client has "
                          "subscribed")
    run.add_argument("--agents", choices=("inprocess", "spawn", "external"), default="inprocess",
                     help="where the robots' agents run: in this process (default), in local "
                          "subprocesses, or in processes you start (docs/agents.md)")
    run.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                     help="zenoh endpoint the kernel listens on (e.g. tcp/0.0.0.0:7447)")
    run.add_argument("--run", dest="run_id", type=_run_id, metavar="RUN_ID",
                     help="the run id that namespaces its keys (default: a fresh one); "
                          "1-64 letters, digits, '_', '-' or '.'")
    run.add_argument("--join-timeout", type=_seconds, default=60.0, metavar="S",
                     help="how long to wait for external agents to join (default 60 s)")
    run.add_argument("--zenoh-config", metavar="FILE",
                     help="a zenoh JSON5 config file (overrides comm.zenoh.config_file)")
    run.add_argument("--tls", metavar="DIR",
                     help="secure LAN mode: mutual TLS with the certificates in DIR (made by "
                          "mdcpp certs) and access control per robot; endpoints are "
                          "tls/HOST:PORT (default tls/127.0.0.1:0); sets comm.zenoh.tls")

    agent = sub.add_parser("agent", help="run one robot's agent for a kernel elsewhere")
    agent.add_argument("--scenario", help="scenario file (its comm.zenoh settings are used)")
    agent.add_argument("--id", type=_robot_id, required=True, help="the robot's id")
    agent.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="the kernel's zenoh endpoint, e.g. tcp/192.0.2.10:7447")
    agent.add_argument("--run", dest="run_id", type=_run_id, required=True, metavar="RUN_ID",
                       help="the run id the kernel printed")
    agent.add_argument("--zenoh-config", metavar="FILE", help="a zenoh JSON5 config file")
    agent.add_argument("--tls", metavar="DIR",
                       help="secure LAN mode: DIR holds ca.pem and this robot's robot-K.pem and "
                            "robot-K.key (from mdcpp certs); --connect tls/HOST:PORT")
    agent.add_argument("--join-timeout", type=_seconds, default=60.0, metavar="S",
                       help="how long to keep asking the kernel to let this agent join "
                            "(default 60 s)")

    certs = sub.add_parser("certs", help="make a run CA and certificates for secure LAN mode "
                                         "(docs/agents.md)")
    certs.add_argument("dir", metavar="DIR", help="folder to write them into (created if missing)")
    certs.add_argument("--robots", type=_robot_list, required=True, metavar="IDS",
                       help="the team's robot ids, e.g. 1,2,3,4 or 1-4")
    certs.add_argument("--hosts", default="localhost,127.0.0.1", metavar="NAMES",
                       help="host names and IP addresses the kernel is dialled by, comma-"
                            "separated (default localhost,127.0.0.1)")
    certs.add_argument("--days", type=int, default=365, metavar="N",
                       help="how long the certificates are valid (default 365 days)")
    certs.add_argument("--force", action="store_true",
                       help="replace certificates already in DIR (the old ones stop working)")

    study = sub.add_parser("study", help="run many seeded trials across arms (docs/studies.md)")
    study.add_argument("study", help="study YAML file")
    study.add_argument("--out", type=Path, help="output folder (default: runs/study-<name>)")
    study.add_argument("--workers", type=int, help="worker processes (default: CPU count)")
    study.add_argument("--trials", type=int, help="override the study's trial count")
    study.add_argument("--executor", choices=("local", "dask"), default="local",
                       help="local process pool (default) or a dask.distributed cluster")
    study.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address")

    report = sub.add_parser("report", help="write report.html again: a run folder's replay "
                                           "page, or a study folder's page")
    report.add_argument("folder", type=Path, metavar="DIR",
                        help="a run folder (result.json, trace.jsonl) or a study folder "
                             "(summary.json, runs.csv)")

    mcap = sub.add_parser("mcap", help="make a run folder's run.mcap (for Foxglove) again from "
                                       "its records")
    mcap.add_argument("run_dir", metavar="RUN_DIR", type=Path,
                      help="a folder mdcpp run wrote (trace.jsonl, result.json)")

    algorithms = sub.add_parser("algorithms", help="list the installed algorithms, with each "
                                                   "one's options and defaults")
    algorithms.add_argument("name", nargs="?", type=_algorithm, help="only this algorithm")
    algorithms.add_argument("--markdown", action="store_true",
                            help="each one's options as a Markdown table")

    val = sub.add_parser("validate", help="check a scenario file and its overrides")
    _scenario_args(val)
    return p


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--algorithm", type=_algorithm, metavar="NAME",
                   help="run this algorithm (an installed one: mdcpp algorithms lists them) "
                        "with its defaults, unless the file's algorithm is NAME already")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one field, VALUE in YAML (e.g. --set comm.range=80); repeatable",
    )


def _load(args: argparse.Namespace) -> Scenario:
    return load_scenario(args.scenario, args.overrides, seed=args.seed,
                         algorithm=args.algorithm)


RUNS_ROOT = Path("runs")  # where a run without --out gets a fresh folder


def fresh_out_dir(scenario: Scenario) -> Path:
    """Create and return a new folder ``runs/<name>-<algorithm>-s<seed>-<date>-<time>``."""
    root = RUNS_ROOT
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = f"{scenario.name}-{scenario.algorithm.name}-s{scenario.seed}-{stamp}"
    for k in range(1000):
        out = root / (base if k == 0 else f"{base}-{k}")
        try:
            out.mkdir(parents=True)
            return out
        except FileExistsError:
            continue
        except OSError as e:
            raise InputError(f"cannot create a folder under {root}: {e.strerror or e}; "
                             f"give one with --out") from None
    raise InputError(f"cannot make a fresh folder under {root}; give one with --out")


def _check_zenoh(sc: Scenario) -> None:
    """A zenoh configuration zenoh rejects is bad input, found before anything is written and
    without opening a session (``run`` and ``validate`` give the same message)."""
    from mdcpp_sim.comm.zenoh_session import make_config

    make_config(sc.comm.zenoh)
    _check_client(sc.comm.zenoh)


def _check_client(z: ZenohConfig) -> None:
    """A zenoh client with nothing to connect to cannot open (zenoh only says so then)."""
    if z.mode == "client" and not z.connect and not z.multicast_scouting:
        raise InputError("comm.zenoh.mode = 'client' needs a router to connect to: give "
                         "comm.zenoh.connect (--connect) or multicast_scouting: true")


def cmd_validate(args: argparse.Namespace) -> int:
    """``mdcpp validate``: every check ``run`` makes on its input before it starts, the zenoh
    settings included (built, not opened)."""
    sc = _load(args)
    _check_zenoh(sc)
    _note_failures(sc)
    print(
        f"{args.scenario}: ok ({sc.name}: {sc.grid.nx} x {sc.grid.ny} cells, "
        f"{len(sc.robots.team)} robots, algorithm {sc.algorithm.name}, seed {sc.seed})"
    )
    return EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    """``mdcpp run``: every check that can fail on the user's input comes before anything is
    written; a run that then cannot start removes what it wrote (keeping spawned agents' logs)."""
    from mdcpp_sim.kernel.simulation import Simulation  # keeps `validate` light

    if args.snapshots != "all" and not args.snapshots.isdigit():
        raise InputError(f"--snapshots {args.snapshots!r}: give a count or 'all'")
    _check_views(args)
    sc = _with_zenoh_overrides(_load(args), args.listen, args.zenoh_config, args.tls)
    _check_zenoh(sc)
    _note_failures(sc)
    if args.agents == "external":
        _warn_if_exposed(sc)
    if args.out is not None:
        out, made = args.out, make_out_dir(args.out)
        claim_run_folder(out, args.force)
    else:
        made = missing_folders(Path("runs"))
        out = fresh_out_dir(sc)
        made.insert(0, out)
    try:
        trace = TraceWriter(out / "trace.jsonl")
    except OSError as e:
        remove_empty(made)
        raise InputError(f"--out {out}: cannot write {out / 'trace.jsonl.part'}: "
                         f"{e.strerror or e}") from None
    sinks: list = [trace]  # the trace writer, then the views of the run (--mcap, --live)
    views: list = []
    progress = RunProgress(_tee(sinks), sc.grid.nx * sc.grid.ny,
                           enabled=not args.quiet and sys.stderr.isatty())
    if args.agents == "inprocess":
        algorithm_spec(sc.algorithm.name).agent_class()  # loaded now, to be frozen as well
    freeze_imports()  # again: the kernel, zenoh, SimPy and the agents are loaded now
    try:
        sim = Simulation(sc, trace=progress, run_id=args.run_id,
                         team=_team_factory(args, sc, out))
        with contextlib.ExitStack() as opening:
            opening.callback(sim.close)
            views = _open_views(args, sc, sim, out)
            opening.pop_all()
    except BaseException:
        for view in views:
            view.close(keep=False)
        trace.close(keep=False)
        remove_empty(made)
        raise
    sinks.extend(views)
    try:
        with sim:
            outcome = sim.run(keep_interrupted=True)
        for view in views:
            view.finish(outcome.result["end_time_s"], summary_text(outcome.result))
    except RunError as e:
        (out / "error.txt").write_text(f"{e}\n\n{e.details}\n{traceback.format_exc()}",
                                       encoding="utf-8")
        raise RunError(f"run failed: {e} (details in {out / 'error.txt'})") from None
    except KeyboardInterrupt:  # outside the run's steps (e.g. while closing): the trace only
        print(f"mdcpp: partial trace in {out / 'trace.jsonl'}", file=sys.stderr)
        raise
    finally:
        progress.close()
        trace.close()  # a run that started keeps its trace, whatever happened
        for view in views:  # and its run.mcap, like the trace
            view.close()
    r = outcome.result
    write_json(out / "result.json", r)
    write_json(out / "timing.json", outcome.timing)
    if outcome.interrupted is not None:  # the records as of the time reached, no figures
        print(f"mdcpp: interrupted at t={r['end_time_s']:.1f} s: partial result in "
              f"{out / 'result.json'}, trace in {out / 'trace.jsonl'}", file=sys.stderr)
        raise outcome.interrupted
    if not args.no_figures:
        from mdcpp_sim.output.figures import write_run_figures

        write_run_figures(out, outcome, None if args.snapshots == "all" else int(args.snapshots))
    if args.animate:
        from mdcpp_sim.output.animation import write_animation

        write_animation(out / "coverage.gif", outcome)
    print(summary_line(r, out))
    if not args.no_report:
        from mdcpp_sim.output.report import write_run_report

        print(f"report: {write_run_report(out)}")
    return EXIT_OK if r["completed"] else EXIT_FAILED


def _check_views(args: argparse.Namespace) -> None:
    """``--mcap`` and ``--live`` need the viz extra; the live options need ``--live``."""
    if args.live:
        args.speed = LIVE_SPEED if args.speed is None else args.speed
    else:
        given = [name for name, value in (("--speed", args.speed), ("--live-wait",
                 args.live_wait), ("--live-port", args.live_port != 8765),
                 ("--live-host", args.live_host != "127.0.0.1")) if value]
        if given:
            raise InputError(f"{given[0]} is an option of the live view: add --live")
    if args.mcap or args.live:
        from mdcpp_sim.output.viz import require_sdk

        require_sdk("--mcap" if args.mcap else "--live")


def _open_views(args: argparse.Namespace, sc: Scenario, sim, out: Path) -> list:  # noqa: ANN001
    """The run's views that the command line asked for: ``run.mcap`` and the live view."""
    if not (args.mcap or args.live):
        return []
    from mdcpp_sim.output.viz import McapRecorder, RunSetup

    setup = RunSetup.from_config(sc.meaning(), sim.targets)
    views: list = []
    try:
        if args.mcap:
            views.append(McapRecorder(out / "run.mcap", setup))
        if args.live:
            from mdcpp_sim.output.live import LiveView

            live = LiveView(setup, args.speed, args.live_host, args.live_port, args.live_wait)
            views.append(live)
            wait = "; the clock starts when a client subscribes" if args.live_wait else ""
            if args.live_host in ("0.0.0.0", "::"):
                wait += (f"; from another machine, use this machine's address for "
                         f"{args.live_host}")
            print(f"mdcpp: live view on {live.url} at {args.speed:g} x real time (in Foxglove: "
                  f"Open connection, Foxglove WebSocket, {live.url}){wait}", file=sys.stderr,
                  flush=True)
    except BaseException:
        for view in views:
            view.close(keep=False)
        raise
    return views


def _tee(sinks: list) -> Callable[[dict], None]:
    """One trace sink that hands each event to every sink of ``sinks``, in order (the list may
    grow once the simulation exists: its views need its targets)."""
    def sink(event: dict) -> None:
        for s in sinks:
            s(event)

    return sink


def cmd_mcap(args: argparse.Namespace) -> int:
    """``mdcpp mcap RUN_DIR``: write the folder's ``run.mcap`` again from its records."""
    from mdcpp_sim.output.viz import require_sdk, write_run_mcap

    require_sdk("mdcpp mcap")
    if not args.run_dir.is_dir():
        raise InputError(f"{args.run_dir}: no such folder")
    print(f"mdcpp mcap: wrote {write_run_mcap(args.run_dir)}")
    return EXIT_OK


def summary_line(r: dict, out: Path) -> str:
    head = f"{r['scenario']} {r['algorithm']['name']} seed={r['seed']}:"
    if r["completed"]:
        ratio = r["ratio_to_lower_bound"]
        return (
            f"{head} covered {r['cells_covered']}/{r['cells_total']} cells in "
            f"{r['coverage_time_s']:.1f} s (expected-time lower bound {r['lower_bound_s']:.1f} s, "
            f"x{ratio:.2f}), distance {r['total_distance_m']:.0f} m -> {out}"
        )
    return (
        f"{head} INCOMPLETE: {r['cells_covered']}/{r['cells_total']} cells covered by "
        f"t={r['end_time_s']:.1f} s ({r['reason']}) -> {out}"
    )


def _with_zenoh_overrides(sc: Scenario, listen: list[str], config_file: str | None,
                          tls: str | None = None) -> Scenario:
    """The scenario with the command line's zenoh settings (not part of the run's meaning)."""
    z = sc.comm.zenoh
    update: dict = {}
    if listen:
        update["listen"] = list(listen)
    if config_file:
        _check_file("--zenoh-config", config_file)
        update["config_file"] = config_file
    if tls:
        update["tls"] = tls
    if not update:
        return sc
    return sc.model_copy(update={"comm": sc.comm.model_copy(
        update={"zenoh": z.model_copy(update=update)})})


def _note_failures(sc: Scenario) -> None:
    """Robots that fail or pause, with options under which the team does not take their cells
    over though the algorithm could: say so, and how (not an error: the paper's model, and a
    valid study)."""
    algorithm = algorithm_spec(sc.algorithm.name)
    silent = sorted({e.robot for e in sc.events if e.do in ("fail", "pause")})
    if (silent and algorithm.failure_hint
            and algorithm.on_failure(sc.algorithm) is OnFailure.ORPHAN):
        who = (f"robots {', '.join(map(str, silent))} fail or pause" if len(silent) > 1
               else f"robot {silent[0]} fails or pauses")
        print(f"mdcpp: note: {who} (events) and the team will not take over their cells with "
              f"these {algorithm.name} options (a failure that leaves cells stops the run "
              f"incomplete); {algorithm.failure_hint}", file=sys.stderr, flush=True)


def _warn_if_exposed(sc: Scenario) -> None:
    """Plain mode listening beyond loopback: anyone on the network can read and forge the run's
    messages; say so (secure LAN mode is ``--tls``)."""
    from mdcpp_sim.comm.security import exposed_endpoints

    z = sc.comm.zenoh
    exposed = exposed_endpoints(z.listen if z.mode == "peer" else z.connect)
    if z.tls is None and exposed:
        print(f"mdcpp: warning: listening on {', '.join(exposed)} without --tls: anyone who "
              f"can reach it can read this run's messages and join or forge robots; use "
              f"secure LAN mode (mdcpp certs, then --tls; docs/agents.md)",
              file=sys.stderr, flush=True)


def _check_file(option: str, path: str) -> None:
    if not Path(path).is_file():
        raise InputError(f"{option} {path}: no such file")


def _team_factory(args: argparse.Namespace, sc: Scenario, out: Path):  # noqa: ANN202
    """Where the agents run, as a factory for :class:`Simulation`."""
    from mdcpp_sim.deploy.local_team import local_team
    from mdcpp_sim.deploy.remote_team import RemoteTeam, spawn_agents

    if args.agents == "inprocess":
        return local_team
    ids = sorted(r.id for r in sc.robots.team)

    def remote(sim):  # noqa: ANN001, ANN202
        endpoints = sim.bus.endpoints()
        procs = []
        if args.agents == "spawn":
            procs = spawn_agents(args.scenario, ids, endpoints, sim.run_id, out,
                                 args.zenoh_config, sc.comm.zenoh.tls)
            hint = f"see the agents' logs in {out}"
        else:
            tls = (f" --tls DIR (DIR holds ca.pem, robot-K.pem and robot-K.key from "
                   f"{sc.comm.zenoh.tls})" if sc.comm.zenoh.tls else "")
            hint = (f"start each with: mdcpp agent --scenario {args.scenario} --id K "
                    f"--connect {endpoints[0]} --run {sim.run_id}{tls}")
            print(f"mdcpp: run {sim.run_id} waiting for agents {', '.join(map(str, ids))} on "
                  f"{', '.join(endpoints)}; {hint}", file=sys.stderr, flush=True)
        return RemoteTeam(sim.bus.session, sim.run_id, sc.to_dict(), ids,
                          join_timeout=args.join_timeout, hint=hint, processes=procs)

    return remote


def cmd_agent(args: argparse.Namespace) -> int:
    from mdcpp_sim.deploy.agent_process import agent_zenoh_config, serve_agent

    base = load_scenario(args.scenario).comm.zenoh if args.scenario else ZenohConfig()
    if args.zenoh_config:
        _check_file("--zenoh-config", args.zenoh_config)
        base = base.model_copy(update={"config_file": args.zenoh_config})
    if args.tls:
        base = base.model_copy(update={"tls": args.tls})
    cfg = agent_zenoh_config(base, args.connect)
    _check_client(cfg)
    serve_agent(args.id, args.run_id, cfg, join_timeout=args.join_timeout)
    return EXIT_OK


def cmd_certs(args: argparse.Namespace) -> int:
    """``mdcpp certs``: a run CA, the kernel's certificate and one per robot (docs/agents.md)."""
    from mdcpp_sim.comm.certs import make_certs, parse_hosts

    if not 1 <= args.days <= 36_500:
        raise InputError(f"--days {args.days}: give a number of days from 1 to 36500")
    made = make_certs(Path(args.dir), args.robots, parse_hosts(args.hosts), days=args.days,
                      force=args.force)
    robots = ", ".join(f"robot-{r}" for r in args.robots)
    print(f"mdcpp certs: wrote {made.ca} and certificates for kernel, {robots} "
          f"(valid {args.days} days, for hosts {args.hosts}). Keep kernel.key on the kernel's "
          f"machine; copy ca.pem, robot-K.pem and robot-K.key to robot K's machine only.")
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """``mdcpp report DIR``: write the folder's report.html again from its records."""
    from mdcpp_sim.output.report import write_report

    print(f"report: {write_report(args.folder)}")
    return EXIT_OK


def cmd_algorithms(args: argparse.Namespace) -> int:
    """``mdcpp algorithms``: each installed algorithm, where it comes from, and its options."""
    from mdcpp_sim.scenario.algorithms import installed, options, origin

    for name in [args.name] if args.name else installed():
        try:
            s = algorithm_spec(name)
        except AlgorithmUnavailable as e:
            print(f"{name}: unavailable: {e}\n")
            continue
        docs = f"; {s.docs}" if s.docs else ""
        print(f"{name}: {s.summary}\n  ({origin(name)}{docs})")
        rows = options(s.params)
        if args.markdown:
            print("\n| option | takes | default | meaning |\n| --- | --- | --- | --- |")
            print("".join(f"| `{o.name}` | {o.kind} | {o.default} | {o.doc} |\n" for o in rows))
            continue
        for o in rows:
            print(textwrap.fill(f"{o.name} = {o.default} ({o.kind}): {o.doc}", width=100,
                                initial_indent="  ", subsequent_indent="      "))
        print("  (no options)\n" if not rows else "")
    return EXIT_OK


def cmd_study(args: argparse.Namespace) -> int:
    from mdcpp_sim.studies.command import run_study_command

    return run_study_command(args)


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run, "validate": cmd_validate, "study": cmd_study, "agent": cmd_agent,
    "certs": cmd_certs, "report": cmd_report, "mcap": cmd_mcap, "algorithms": cmd_algorithms}


def main(argv: list[str] | None = None) -> int:
    """Run one command; every error class becomes its exit status and one message here."""
    freeze_imports()
    args = build_parser().parse_args(argv)
    prog = "mdcpp" if args.command != "agent" else "mdcpp agent"
    sigterm: list[Terminated] = []  # the SIGTERM raised, once one is
    try:
        with _sigterm_as_terminated(sigterm), _reader_may_leave():
            return COMMANDS[args.command](args)
    except (InputError, SetupError, RunError, KeyboardInterrupt) as e:
        return _exit_status(prog, e)
    except Exception as e:
        # Ctrl-C or SIGTERM that landed inside a library's call back into Python (pydantic
        # turns it into a PydanticSerializationError, chained to it or only naming it in its
        # text): the interrupt it is, not a traceback
        interrupt = _interrupt_behind(e) or (sigterm[0] if sigterm else None)
        if interrupt is None:
            raise
        return _exit_status(prog, interrupt)


def freeze_imports() -> None:
    """Move every object alive now out of the cyclic garbage collector's reach (``gc.freeze``):
    called when the modules a command needs are imported, before it builds anything.

    What is alive then is those modules, their classes and constants, which live until the
    process ends. A full collection walks every tracked object, and the interpreter runs
    several at exit: with the ~460 modules of a run that was about 40 ms of the paper's
    0.55 s run, besides every full collection during a run. Only the time changes: objects
    freed by their reference counts are freed as before, and the run's own objects (built
    after the freeze) are collected as before."""
    gc.freeze()


def _exit_status(prog: str, e: BaseException) -> int:
    """Print the one-line message of error ``e`` and give its exit status."""
    status, prefix = next((code, prefix) for cls, code, prefix in EXIT_STATUS
                          if isinstance(e, cls))
    message = "" if isinstance(e, KeyboardInterrupt) else str(e)
    print(f"{prog}: {prefix}{message}", file=sys.stderr)
    return status


def _interrupt_behind(e: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM that caused ``e``, if one did (through ``__cause__`` or
    ``__context__``)."""
    seen: set[int] = set()
    cause: BaseException | None = e
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return cause
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return None


class _Stdout:
    """``sys.stdout`` while a command runs: once its reader has gone (``mdcpp run ... | head
    -1``), the rest of the command's output is dropped and the command goes on, so that its
    records are still written. Each write is flushed, so that a reader's going is noticed at
    the write it cuts off rather than at exit."""

    def __init__(self, stream: object) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            n = self._stream.write(text)
            self._stream.flush()
            return n
        except BrokenPipeError:
            self._drop()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._drop()

    def _drop(self) -> None:
        """Point the stream at /dev/null, so that its last unwritten bytes do not fail again
        when the interpreter flushes it at exit."""
        with contextlib.suppress(OSError, ValueError):  # a stream without a descriptor
            fd = self._stream.fileno()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)


@contextlib.contextmanager
def _reader_may_leave() -> Iterator[None]:
    """Run a command with :class:`_Stdout` as ``sys.stdout``."""
    stream = sys.stdout
    sys.stdout = _Stdout(stream)
    try:
        yield
    finally:
        sys.stdout = stream


@contextlib.contextmanager
def _sigterm_as_terminated(raised: list[Terminated]) -> Iterator[None]:
    """While a command runs, SIGTERM raises :class:`Terminated` in the main thread (and
    appends it to ``raised``), so that a run killed politely removes or keeps its files as
    Ctrl-C does; a repeat while cleaning up is ignored (the clean-up is bounded). Off the main
    thread (a library caller) nothing changes.
    """
    def on_term(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raised.append(Terminated())
        raise raised[-1]

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
