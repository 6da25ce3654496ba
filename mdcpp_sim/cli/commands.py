"""Each command: its arguments, the call that carries it out, what it prints, its exit status."""

from __future__ import annotations

import argparse
import math
import sys
import textwrap
from pathlib import Path

from mdcpp_sim.errors import InputError
from mdcpp_sim.kernel.ros2_body import RealRobots
from mdcpp_sim.runner import Deployment, Live, Ros2, load, run
from mdcpp_sim.runner.deployment import check_client, check_file
from mdcpp_sim.runner.runs import check, map_line, say_on_stderr
from mdcpp_sim.scenario import AlgorithmUnavailable, ZenohConfig, algorithm_spec, installed
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget

EXIT_OK, EXIT_FAILED = 0, 1
RUNS_ROOT = Path("runs")  # where a run without --out gets a fresh folder


def _deployment(args: argparse.Namespace, real: RealRobots | None) -> Deployment:
    return Deployment(agents=args.agents, listen=tuple(args.listen), run_id=args.run_id,
                      join_timeout_s=args.join_timeout, zenoh_config=args.zenoh_config,
                      tls=args.tls, insecure=args.insecure, real=real)


def _real(args: argparse.Namespace) -> RealRobots | None:
    """``--ros2-body``, ``--time-scale`` and ``--ros2-tolerance`` (which mean nothing without
    it: an error)."""
    bodies = getattr(args, "ros2_body", [])
    if not bodies:
        for option, value in (("--time-scale", getattr(args, "time_scale", None)),
                              ("--ros2-tolerance", getattr(args, "ros2_tolerance", None))):
            if value is not None:
                raise InputError(f"{option} is for ROS 2 robots: add --ros2-body K=NAMESPACE")
        return None
    if args.speed is not None:
        raise InputError("--speed: with --ros2-body the run, and its views, go at --time-scale")
    namespaces: dict[int, str] = {}
    for robot, ns in bodies:
        if robot in namespaces or ns in namespaces.values():
            raise InputError(f"--ros2-body {robot}={ns}: each robot and each namespace once")
        namespaces[robot] = ns
    return RealRobots(namespaces, 1.0 if args.time_scale is None else args.time_scale,
                      args.ros2_tolerance)


def _budget(args: argparse.Namespace) -> Budget | None:
    """``--budget-factor`` and ``--no-budget``: the run budget a command checks against."""
    if args.no_budget:
        return None
    return DEFAULT_BUDGET if args.budget_factor is None else Budget.scaled(args.budget_factor)


def _speed(args: argparse.Namespace, real: RealRobots | None) -> float:
    """A live view's pace: ``--speed`` (10 by default), or the ROS 2 robots' time scale."""
    if real is not None:
        return real.time_scale
    return 10.0 if args.speed is None else args.speed


def _live(args: argparse.Namespace, real: RealRobots | None) -> Live | None:
    """``--live`` and its options (which mean nothing without it: an error)."""
    if args.live:
        return Live(_speed(args, real), args.live_host, args.live_port, args.live_wait)
    given = [name for name, value in (("--live-wait", args.live_wait is not None),
             ("--live-port", args.live_port != 8765),
             ("--live-host", args.live_host != "127.0.0.1")) if value]
    if args.speed is not None and not args.ros2:
        raise InputError("--speed is an option of the live views: add --live or --ros2")
    if given:
        raise InputError(f"{given[0]} is an option of the live view: add --live")
    return None


def _ros2(args: argparse.Namespace, real: RealRobots | None) -> Ros2 | None:
    """``--ros2`` and ``--ros2-wait`` (which means nothing without it: an error)."""
    if args.ros2:
        return Ros2(_speed(args, real), args.ros2_wait)
    if args.ros2_wait is not None:
        raise InputError("--ros2-wait is an option of the ROS 2 topics: add --ros2")
    return None


def cmd_run(args: argparse.Namespace) -> int:
    """``mdcpp run``: the run API (:func:`mdcpp_sim.runner.runs.run`), then its summary line."""
    if args.snapshots != "all" and not args.snapshots.isdigit():
        raise InputError(f"--snapshots {args.snapshots!r}: give a count or 'all'")
    if args.ros2_bag:
        from mdcpp_sim.output.ros2_bag import require_writer

        require_writer("--ros2-bag")  # before the run, not after it
    real = _real(args)
    r = run(args.scenario, seed=args.seed, algorithm=args.algorithm, overrides=args.overrides,
            out=args.out, force=args.force, runs_root=None if args.out else RUNS_ROOT,
            agents=_deployment(args, real), figures=not args.no_figures,
            snapshots=None if args.snapshots == "all" else int(args.snapshots),
            animate=args.animate, report=not args.no_report, mcap=args.mcap,
            live=_live(args, real), ros2=_ros2(args, real),
            progress=not args.quiet and sys.stderr.isatty(), freeze_imports=True,
            budget=_budget(args))
    line = None if args.quiet or r.scenario is None else map_line(r.scenario)
    if line:
        print(line)
    print(summary_line(r.result, r.out))
    if not args.no_report:
        print(f"report: {r.out / 'report.html'}")
    if args.ros2_bag:
        from mdcpp_sim.output.ros2_bag import write_ros2_bag

        print(f"ros2 bag: {write_ros2_bag(r.out)}")
    return EXIT_OK if r.completed else EXIT_FAILED


def summary_line(r: dict, out: Path) -> str:
    head = f"{r['scenario']} {r['algorithm']['name']} seed={r['seed']}:"
    if r["completed"]:
        bounds = "; ".join(f"{b} bound {r[f'{b}_bound_s']:.1f} s, x{r[f'ratio_to_{b}_bound']:.2f}"
                           for b in ("blind", "fluid"))
        return (
            f"{head} covered {r['cells_covered']}/{r['cells_total']} cells in "
            f"{r['coverage_time_s']:.1f} s ({bounds}), distance {r['total_distance_m']:.0f} m "
            f"-> {out}"
        )
    return (
        f"{head} INCOMPLETE: {r['cells_covered']}/{r['cells_total']} cells covered by "
        f"t={r['end_time_s']:.1f} s ({r['reason']}) -> {out}"
    )


def cmd_validate(args: argparse.Namespace) -> int:
    """``mdcpp validate``: every check ``run`` makes on its input before it starts, the zenoh
    settings included (built, not opened)."""
    sc = load(args.scenario, seed=args.seed, algorithm=args.algorithm, overrides=args.overrides,
              budget=_budget(args), say=say_on_stderr)
    check(sc, Deployment(), say_on_stderr)
    if line := map_line(sc):
        print(line)
    print(f"{args.scenario}: ok ({sc.name}: {sc.grid.nx} x {sc.grid.ny} cells, "
          f"{len(sc.robots.team)} robots, algorithm {sc.algorithm.name}, seed {sc.seed})")
    return EXIT_OK


def cmd_agent(args: argparse.Namespace) -> int:
    """``mdcpp agent``: one robot's agent for a kernel elsewhere (``docs/agents.md``)."""
    from mdcpp_sim.deploy.agent_process import (
        agent_zenoh_config,
        plain_tls_endpoint,
        serve_agent,
    )

    if bool(args.tls) == args.insecure:
        raise InputError("give --tls DIR (this robot's certificate, from mdcpp certs) or "
                         "--insecure (plain zenoh, for a kernel run with --insecure)"
                         if not args.tls else "--insecure and --tls: give one")
    base = (load(args.scenario, budget=None).comm.zenoh if args.scenario  # the kernel budgets
            else ZenohConfig())
    if args.zenoh_config:
        check_file("--zenoh-config", args.zenoh_config)
        base = base.model_copy(update={"config_file": args.zenoh_config})
    if args.tls:
        base = base.model_copy(update={"tls": args.tls})
    cfg = agent_zenoh_config(base, args.connect)
    check_client(cfg)
    tls_endpoint = plain_tls_endpoint(cfg)
    if tls_endpoint is not None:
        raise InputError(f"--connect {tls_endpoint}: a tls/ endpoint is a kernel that speaks "
                         f"TLS; this agent is plain (--insecure): give --tls DIR (robot-"
                         f"{args.id}'s certificate, from mdcpp certs)")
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


def cmd_study(args: argparse.Namespace) -> int:
    """``mdcpp study``: 0 when every planned run is recorded and none raised, 1 when some
    raised (their rows say why). ``--quiet``: no progress bar, no table, only warnings,
    errors and the final line."""
    from mdcpp_sim.studies.api import study
    from mdcpp_sim.studies.stats import markdown_table

    s = study(args.study, out=args.out, trials=args.trials, workers=args.workers,
              executor=args.executor, scheduler=args.scheduler, budget=_budget(args),
              overrides=args.overrides, seed=args.seed, force=args.force,
              progress=not args.quiet)
    if not args.quiet:
        print(markdown_table(s.summary), end="")
    print(f"mdcpp study {s.summary['study']}: {s.ran} runs in {s.wall_s:.1f} s; "
          f"{len(s.rows)} runs in {s.out} (summary.json, {', '.join(p.name for p in s.files)})",
          file=sys.stderr)
    if s.errors:
        print(f"mdcpp study: {s.errors} runs raised an error (see the 'error' column of "
              f"{s.out / 'runs.csv'}); remove their rows to retry them", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """``mdcpp report DIR``: write the folder's report.html again from its records."""
    from mdcpp_sim.output.report import write_report

    print(f"report: {write_report(args.folder)}")
    return EXIT_OK


def cmd_mcap(args: argparse.Namespace) -> int:
    """``mdcpp mcap RUN_DIR``: write the folder's ``run.mcap`` again from its records."""
    from mdcpp_sim.output.viz import LAYOUT, require_sdk, write_run_mcap

    require_sdk("mdcpp mcap")
    if not args.run_dir.is_dir():
        raise InputError(f"{args.run_dir}: no such folder")
    print(f"mdcpp mcap: wrote {write_run_mcap(args.run_dir)} (a Foxglove layout for it: "
          f"{LAYOUT})")
    return EXIT_OK


def cmd_ros2_bag(args: argparse.Namespace) -> int:
    """``mdcpp ros2-bag RUN_DIR``: write the folder's ROS 2 bag from its records."""
    from mdcpp_sim.output.ros2_bag import write_ros2_bag

    if not args.run_dir.is_dir():
        raise InputError(f"{args.run_dir}: no such folder")
    print(f"mdcpp ros2-bag: wrote {write_ros2_bag(args.run_dir)} (ros2 bag play it; "
          f"docs/ros2.md)")
    return EXIT_OK


def cmd_ros2_robot(args: argparse.Namespace) -> int:
    """``mdcpp ros2-robot``: a kinematic ROS 2 robot, until interrupted."""
    from mdcpp_sim.deploy.ros2_robot import run_robot

    if not all(math.isfinite(v) for v in args.start):
        raise InputError(f"--start {args.start[0]} {args.start[1]}: give finite coordinates")
    return run_robot(args.namespace, args.speed, tuple(args.start), args.time_scale,
                     args.goal_tolerance)


def cmd_algorithms(args: argparse.Namespace) -> int:
    """``mdcpp algorithms``: each installed algorithm, where it comes from, and its options."""
    from mdcpp_sim.scenario.algorithms import options, origin

    for name in [args.name] if args.name else installed():
        try:
            spec = algorithm_spec(name)
        except AlgorithmUnavailable as e:
            print(f"{name}: unavailable: {e}\n")
            continue
        docs = f"; {spec.docs}" if spec.docs else ""
        rows = options(spec.params)
        if args.markdown:  # docs/scenario.md's tables, as they are
            print(markdown(name, spec.summary, rows))
            continue
        print(f"{name}: {spec.summary}\n  ({origin(name)}{docs})")
        for o in rows:
            print(textwrap.fill(f"{o.name} = {o.default} ({o.kind}): {o.doc}", width=100,
                                initial_indent="  ", subsequent_indent="      "))
        print("  (no options)\n" if not rows else "")
    return EXIT_OK


def markdown(name: str, summary: str, rows: list) -> str:
    """An algorithm's options as a Markdown section: its name, what it is, a table."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    if not rows:
        return f"### `{name}`\n\n{summary[0].upper()}{summary[1:]}. No options.\n"
    table = "".join(f"| `{o.name}` | {cell(o.kind)} | {cell(o.default)} | {cell(o.doc)} |\n"
                    for o in rows)
    return (f"### `{name}`\n\n{summary[0].upper()}{summary[1:]}.\n\n"
            f"| option | takes | default | meaning |\n| --- | --- | --- | --- |\n{table}")


COMMANDS = {"run": cmd_run, "validate": cmd_validate, "study": cmd_study, "agent": cmd_agent,
            "certs": cmd_certs, "report": cmd_report, "mcap": cmd_mcap,
            "ros2-bag": cmd_ros2_bag, "ros2-robot": cmd_ros2_robot,
            "algorithms": cmd_algorithms}
