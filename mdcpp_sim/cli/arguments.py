"""The command line's arguments: every command and option, and the checks of their form.

A malformed argument (a run id keys cannot carry, an empty ``--out``, an algorithm that is not
installed) is an error of the parser, exit 2, before anything is written.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from mdcpp_sim import __version__
from mdcpp_sim.comm.keys import check_run_id
from mdcpp_sim.comm.ros2_node import namespace_problem
from mdcpp_sim.runner.deployment import AGENTS
from mdcpp_sim.scenario import ROBOT_ID_MAX, AlgorithmUnavailable, algorithm_spec
from mdcpp_sim.scenario.schema import endpoint_problem

EXIT_BAD_INPUT = 2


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


LIVE_WAIT_S = 60.0  # --live-wait without a number: how long to wait for a Foxglove client


def _wait(text: str) -> float:
    """``--live-wait S``: a positive, finite number of seconds."""
    return _positive(text, "the seconds to wait for a Foxglove client (--live-wait [S] "
                           f"takes a positive number, or none for {LIVE_WAIT_S:g})")


def _ros2_wait(text: str) -> float:
    """``--ros2-wait S``: a positive, finite number of seconds."""
    return _positive(text, "the seconds to wait for ROS 2 subscribers (--ros2-wait [S] takes "
                           f"a positive number, or none for {LIVE_WAIT_S:g})")


def _speed(text: str) -> float:
    """``--speed``: a positive, finite factor of real time, or ``max`` (infinite: unpaced)."""
    if text == "max":
        return math.inf
    return _positive(text, "a positive number (simulated seconds per wall second), or max")


def _ros2_body(text: str) -> tuple[int, str]:
    """``--ros2-body K=NAMESPACE``: a robot id and a ROS namespace."""
    robot, sep, ns = text.partition("=")
    ns = ns.rstrip("/")
    if not (sep and robot.isascii() and robot.isdigit() and namespace_problem(ns) is None):
        raise argparse.ArgumentTypeError(
            f"{text!r}: give K=NAMESPACE, a robot id and a ROS namespace (e.g. 1=/robot_1: "
            f"'/'-parted names of ASCII letters, digits and '_', none starting with a digit)")
    return int(robot), ns


def _metres(text: str) -> float:
    """``--ros2-tolerance``: a positive, finite number of metres."""
    return _positive(text, "a positive number of metres")


def _metres_or_zero(text: str) -> float:
    """``--goal-tolerance``: a finite number of metres, 0 or more."""
    try:
        if float(text) == 0:
            return 0.0
    except ValueError:
        pass
    return _positive(text, "a number of metres, 0 or more")


def _time_scale(text: str) -> float:
    """``--time-scale``: a positive, finite factor of real time."""
    return _positive(text, "a positive number (simulated seconds per wall second)")


def _factor(text: str) -> float:
    """``--budget-factor``: a positive, finite factor of the run budget."""
    return _positive(text, "a positive number (the factor of the run budget)")


def _budget_args(p: argparse.ArgumentParser) -> None:
    """``--budget-factor`` and ``--no-budget``: how much a run may cost (docs/scenario.md,
    "The run budget")."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--budget-factor", type=_factor, metavar="F",
                       help="allow runs F times the run budget's memory (2 GiB) and events "
                            "(2,000,000) (docs/scenario.md, \"The run budget\")")
    group.add_argument("--no-budget", action="store_true",
                       help="no run budget: run whatever the scenario asks for, however much "
                            "memory or time it takes")


def _endpoint(text: str) -> str:
    """``--listen`` and ``--connect``: a zenoh endpoint whose port is a port."""
    why = endpoint_problem(text)
    if why is not None:
        raise argparse.ArgumentTypeError(why)
    return text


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
    p.add_argument("--version", action="version", version=f"mdcpp {__version__}")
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
    run.add_argument("--ros2-bag", action="store_true",
                     help="also write ros2_bag/, the run as a ROS 2 bag (needs the ros2 extra; "
                          "docs/ros2.md)")
    run.add_argument("--live", action="store_true",
                     help="serve the run live over the Foxglove WebSocket protocol, paced to "
                          "--speed times real time (needs the viz extra)")
    run.add_argument("--ros2", action="store_true",
                     help="publish the run's ROS 2 topics as it goes (for RViz 2), paced to "
                          "--speed times real time (needs the ros2 extra; docs/ros2.md)")
    run.add_argument("--ros2-wait", nargs="?", const=LIVE_WAIT_S, type=_ros2_wait, metavar="S",
                     help="with --ros2: start once every topic has a subscriber, or after S "
                          "seconds (default 60), with a warning")
    run.add_argument("--speed", type=_speed, metavar="X",
                     help="with --live or --ros2: simulated seconds per wall second (default "
                          "10); with --ros2, max runs as fast as it can (follow /clock)")
    run.add_argument("--live-host", default="127.0.0.1", metavar="HOST",
                     help="with --live: the address to serve on (default 127.0.0.1; 0.0.0.0 "
                          "for every interface, to watch from another machine)")
    run.add_argument("--live-port", type=_port, default=8765, metavar="P",
                     help="with --live: the port (default 8765, Foxglove's; 0 for any free one)")
    run.add_argument("--live-wait", nargs="?", const=LIVE_WAIT_S, type=_wait, metavar="S",
                     help="with --live: start the clock once a Foxglove client has "
                          "subscribed, or after S seconds without one (default 60), with a "
                          "warning")
    run.add_argument("--ros2-body", action="append", default=[], metavar="K=NAMESPACE",
                     type=_ros2_body,
                     help="robot K's body is the ROS 2 robot at NAMESPACE (goals on "
                          "NAMESPACE/goal_pose, odometry on NAMESPACE/odom): the run's clock is "
                          "then the wall's (needs the ros2 extra; docs/ros2.md)")
    run.add_argument("--time-scale", type=_time_scale, metavar="X",
                     help="with --ros2-body: simulated seconds per wall second (default 1; "
                          "the robots' own --time-scale)")
    run.add_argument("--ros2-tolerance", type=_metres, metavar="M",
                     help="with --ros2-body: how near (m) a robot's odometry must come to a "
                          "waypoint to be there (default a twentieth of a cell)")
    run.add_argument("--agents", choices=AGENTS, default="inprocess",
                     help="where the robots' agents run: in this process (default), in local "
                          "subprocesses, or in processes you start (docs/agents.md)")
    run.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                     type=_endpoint,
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
                          "tls/HOST:PORT (default tls/127.0.0.1:0); sets comm.zenoh.tls. "
                          "Spawned agents without it get certificates made for the run")
    run.add_argument("--insecure", action="store_true",
                     help="run the agents' links (--agents spawn or external) in plain zenoh, "
                          "without TLS: anyone who reaches the kernel can join or forge robots")

    agent = sub.add_parser("agent", help="run one robot's agent for a kernel elsewhere")
    agent.add_argument("--scenario", help="scenario file (its comm.zenoh settings are used)")
    agent.add_argument("--id", type=_robot_id, required=True, help="the robot's id")
    agent.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       type=_endpoint,
                       help="the kernel's zenoh endpoint, e.g. tcp/192.0.2.10:7447")
    agent.add_argument("--run", dest="run_id", type=_run_id, required=True, metavar="RUN_ID",
                       help="the run id the kernel printed")
    agent.add_argument("--zenoh-config", metavar="FILE", help="a zenoh JSON5 config file")
    agent.add_argument("--tls", metavar="DIR",
                       help="secure LAN mode: DIR holds ca.pem and this robot's robot-K.pem and "
                            "robot-K.key (from mdcpp certs); --connect tls/HOST:PORT")
    agent.add_argument("--insecure", action="store_true",
                       help="connect in plain zenoh, without TLS (a kernel run with --insecure)")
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
    study.add_argument("--seed", type=int, metavar="N",
                       help="the study seed (trial k's run seed derives from it and k); "
                            "default: the file's")
    _set_arg(study, "; of every run's scenario, after the study file's set, and refused for a "
                    "field an arm or the sweep sets (docs/studies.md)")
    study.add_argument("--quiet", action="store_true",
                       help="no progress bar and no summary table: only warnings, errors and "
                            "the final line")
    study.add_argument("--force", action="store_true",
                       help="start afresh in an --out folder that holds a study: its records "
                            "(study.json, runs.csv, the summary, the figure, the page) are "
                            "removed first; without it the same study resumes")
    _budget_args(study)

    report = sub.add_parser("report", help="write report.html again: a run folder's replay "
                                           "page, or a study folder's page")
    report.add_argument("folder", type=Path, metavar="DIR",
                        help="a run folder (result.json, trace.jsonl) or a study folder "
                             "(summary.json, runs.csv)")

    mcap = sub.add_parser("mcap", help="make a run folder's run.mcap (for Foxglove) again from "
                                       "its records")
    mcap.add_argument("run_dir", metavar="RUN_DIR", type=Path,
                      help="a folder mdcpp run wrote (trace.jsonl, result.json)")

    bag = sub.add_parser("ros2-bag", help="make a run folder's ROS 2 bag (ros2_bag/, for ros2 bag "
                                          "play, RViz 2 and Foxglove) from its records")
    bag.add_argument("run_dir", metavar="RUN_DIR", type=Path,
                     help="a folder mdcpp run wrote (trace.jsonl, result.json)")

    robot = sub.add_parser("ros2-robot", help="a small kinematic ROS 2 robot, for --ros2-body "
                                              "(docs/ros2.md)")
    robot.add_argument("--namespace", required=True, metavar="NS",
                       help="its ROS namespace: goals on NS/goal_pose, odometry on NS/odom")
    robot.add_argument("--speed", type=_time_scale, default=1.0, metavar="V",
                       help="metres per simulated second (default 1)")
    robot.add_argument("--start", type=float, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"),
                       help="where it starts, in frame map (the scenario's start of its robot)")
    robot.add_argument("--time-scale", type=_time_scale, default=1.0, metavar="X",
                       help="simulated seconds per wall second, as the run's (default 1)")
    robot.add_argument("--goal-tolerance", type=_metres_or_zero, default=0.0, metavar="M",
                       help="stop once within M metres of a goal, as nav2 does (default 0: at "
                            "the goal)")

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
    _set_arg(p)
    _budget_args(p)


def _set_arg(p: argparse.ArgumentParser, more: str = "") -> None:
    """``--set KEY=VALUE``, repeatable, into ``args.overrides``; ``more`` ends its help."""
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one field, VALUE in YAML (e.g. --set comm.range=80); "
                        f"repeatable{more}")


