"""One run, from a scenario to its records: the one path that ``mdcpp run``, the studies and
Python users take (:func:`run`, also :func:`mdcpp_sim.run`)::

    import mdcpp_sim
    r = mdcpp_sim.run("scenarios/paper_fig3.yaml", seed=3, overrides=["comm.range=80"])
    r.result["coverage_time_s"], len(r.trace)

Every check of the input (the scenario, the overrides, the deployment, the views asked for, the
out folder) comes before anything is written; a run that cannot start removes what it wrote; a
run that fails keeps its trace and ``error.txt``; an interrupted one (Ctrl-C) writes its records
as of the time it reached and lets the interrupt through (``docs/architecture.md``, "Errors").
"""

from __future__ import annotations

import contextlib
import copy
import gc
import os
import sys
import tempfile
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from mdcpp_sim.api.algorithm import OnFailure
from mdcpp_sim.errors import InputError, RunError, WriteError
from mdcpp_sim.output.progress import RunProgress
from mdcpp_sim.output.records import TraceWriter, write_error_txt, write_json
from mdcpp_sim.output.replay import read_trace
from mdcpp_sim.runner.deployment import (
    Deployment,
    Say,
    check_zenoh,
    deployed,
    team_factory,
    warn_if_exposed,
    warn_if_insecure,
)
from mdcpp_sim.runner.folders import (
    DISK_ERRORS,
    claim_run_folder,
    fresh_out_dir,
    make_out_dir,
    missing_folders,
    remove_empty,
)
from mdcpp_sim.runner.views import Live, Ros2, Views, open_views
from mdcpp_sim.scenario import (
    Scenario,
    algorithm_spec,
    load_scenario,
    scenario_with,
    validate_scenario,
)
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget

ScenarioSource = str | os.PathLike | Mapping[str, Any] | Scenario
"""A scenario file, a scenario as plain data, or a validated :class:`Scenario`."""


def say_on_stderr(text: str) -> None:
    """The command line's way of telling: ``mdcpp: <text>`` on stderr."""
    print(f"mdcpp: {text}", file=sys.stderr, flush=True)


@dataclass
class RunResult:
    """What a run produced: ``result`` is what ``result.json`` holds (also when no folder was
    written), ``timing`` what ``timing.json`` holds, ``out`` the folder of its records (None:
    none), ``events`` its trace as it happened, if kept in memory, ``scenario`` the validated
    scenario it ran."""

    result: dict[str, Any]
    timing: dict[str, Any]
    out: Path | None
    events: list[dict[str, Any]] | None = None
    outcome: Any = field(default=None, repr=False)  # the kernel's RunOutcome: world, bodies
    scenario: Scenario | None = field(default=None, repr=False)  # the validated scenario run

    @property
    def completed(self) -> bool:
        """Was every cell covered?"""
        return bool(self.result["completed"])

    @property
    def trace(self) -> list[dict[str, Any]]:
        """The trace's events, in order: kept in memory, or read from ``out/trace.jsonl``."""
        if self.events is not None:
            return self.events
        if self.out is None:
            raise ValueError("this run kept no trace: run it with keep_trace=True or an out "
                             "folder")
        return list(read_trace(self.out / "trace.jsonl"))


def load(scenario: ScenarioSource, *, seed: int | None = None, algorithm: str | None = None,
         overrides: Sequence[str] = (), budget: Budget | None = DEFAULT_BUDGET,
         say: Say | None = None) -> Scenario:
    """The validated scenario of a file, plain data or a :class:`Scenario`, with
    ``algorithm`` (``--algorithm``: another algorithm with its defaults), ``overrides``
    (``--set``) and ``seed`` applied (to a :class:`Scenario`'s options as given: each
    ``auto`` is chosen again for the changed scenario), refused if a run of it would be over
    ``budget`` (:mod:`mdcpp_sim.scenario.budget`; None: no budget); problems are
    :class:`~mdcpp_sim.errors.InputError`\\ s naming the file (``<scenario>`` for data) and
    the field. ``say`` is told what a map file holds that the user should know (obstacles it
    leaves out)."""
    if isinstance(scenario, str | os.PathLike):
        return load_scenario(scenario, list(overrides), seed=seed, algorithm=algorithm,
                             budget=budget, say=say)
    if isinstance(scenario, Scenario):
        if seed is None and algorithm is None and not overrides:
            if budget is not None:  # checked as data: the model's own checks are cheap
                validate_scenario(scenario.to_dict(), "<scenario>", budget)
            return scenario
        data = scenario.to_dict(as_given=True)  # its auto options chosen again, for the change
    elif isinstance(scenario, Mapping):
        data = copy.deepcopy(dict(scenario))
    else:
        raise InputError(f"a scenario is a file, a mapping or a Scenario, not "
                         f"{type(scenario).__name__}")
    return scenario_with(data, "<scenario>", overrides, seed=seed, algorithm=algorithm,
                         budget=budget, say=say)


def check(sc: Scenario, deployment: Deployment, say: Say) -> None:
    """What ``run`` and ``validate`` check of a valid scenario before anything is written: the
    zenoh configuration (built, not opened), and what the user should know: robots that fail
    under options that leave their cells to nobody, plain mode exposed to a network."""
    check_zenoh(sc.comm.zenoh)
    note_failures(sc, say, processes=deployment.agents == "external")
    warn_if_insecure(deployment, say)
    if deployment.agents == "external":
        warn_if_exposed(sc.comm.zenoh, say)


def map_line(sc: Scenario) -> str | None:
    """``map: F free, B blocked cells (of N)`` for a scenario whose grid was read from a map
    file (:attr:`Scenario.map_file`), None for any other (one with a ``grid.origin`` of its
    own too): what ``mdcpp validate`` and ``mdcpp run`` print of a map."""
    if sc.map_file is None:
        return None
    grid = sc.grid
    total, blocked = grid.nx * grid.ny, len(grid.blocked_cells())
    return f"map: {total - blocked} free, {blocked} blocked cells (of {total})"


def note_failures(sc: Scenario, say: Say, processes: bool = False) -> None:
    """Robots that fail for good (:meth:`Scenario.robots_lost`: a pause that ends is no
    failure), or agents in processes the user starts (``processes``: one can be lost), with
    options under which the team does not take their cells over though the algorithm could:
    say so, and how (not an error: the paper's model, and a valid study; the options do not
    change with where agents run, so that the result does not)."""
    algorithm = algorithm_spec(sc.algorithm.name)
    if not (algorithm.failure_hint and algorithm.on_failure(sc.algorithm) is OnFailure.ORPHAN):
        return
    lost = sc.robots_lost()
    if lost:
        who = (f"robots {', '.join(map(str, lost))} fail" if len(lost) > 1
               else f"robot {lost[0]} fails")
        say(f"note: {who} (events) and the team will not take over their cells with these "
            f"{algorithm.name} options (a failure that leaves cells stops the run "
            f"incomplete); {algorithm.failure_hint}")
    elif processes:
        say(f"note: the agents are processes you start (--agents external), and if one is lost "
            f"the team will not take over its cells with these {algorithm.name} options (the "
            f"run stops there, incomplete); where agents may be lost, {algorithm.failure_hint}")


def run(scenario: ScenarioSource, *, seed: int | None = None, algorithm: str | None = None,
        overrides: Sequence[str] = (), out: str | os.PathLike | None = None,
        force: bool = False, runs_root: str | os.PathLike | None = None,
        agents: str | Deployment = "inprocess", figures: bool = True,
        snapshots: int | None = 24, animate: bool = False, report: bool = True,
        mcap: bool = False, live: Live | None = None, ros2: Ros2 | None = None,
        progress: bool = False, keep_trace: bool | None = None, say: Say = say_on_stderr,
        freeze_imports: bool = False, budget: Budget | None = DEFAULT_BUDGET) -> RunResult:
    """Run one scenario (a file, plain data or a :class:`Scenario`; ``seed``, ``algorithm``
    and ``overrides`` as :func:`load` applies them) and return what it produced.

    Records: into ``out`` (refused if it holds anything, unless ``force`` clears an earlier
    run's records there), or a fresh folder under ``runs_root`` (named by the scenario, the
    algorithm, the seed and the overrides: :func:`~mdcpp_sim.runner.folders.run_folder_name`),
    or nowhere (both None): then
    only :attr:`RunResult.result` and, unless ``keep_trace`` is false, the trace in memory.
    With a folder: ``result.json``, ``timing.json``, ``trace.jsonl``, and unless turned off the
    figures (``snapshots`` partition maps, None: all), ``coverage.gif`` with ``animate``,
    ``report.html``, ``run.mcap`` with ``mcap``. ``agents`` says where the agents run
    (:class:`~mdcpp_sim.runner.deployment.Deployment`); ``live`` serves the run live as it
    goes, ``ros2`` publishes its ROS 2 topics as it goes; ``progress`` draws a progress line
    on a terminal's stderr; ``say`` is told what the user should know (notes, warnings,
    waits). ``freeze_imports``: move every object alive once
    the run's modules are loaded out of the cyclic collector's reach (``gc.freeze``; the
    command line's choice, a short-lived process's). ``budget``: a run estimated over it is
    refused before anything is written (:mod:`mdcpp_sim.scenario.budget`; ``--budget-factor``
    is ``Budget.scaled(F)``, ``--no-budget`` None)."""
    sc = load(scenario, seed=seed, algorithm=algorithm, overrides=overrides, budget=budget,
              say=say)
    deployment = agents if isinstance(agents, Deployment) else Deployment(agents=agents)
    with contextlib.ExitStack() as certs:
        if deployment.throwaway_tls:
            deployment = secured(deployment, sc, certs)
        return _prepare(scenario, sc, deployment, out, force, runs_root, overrides,
                        figures=figures, snapshots=snapshots, animate=animate, report=report,
                        views=Views(mcap, live, ros2), progress=progress, keep_trace=keep_trace,
                        say=say, freeze_imports=freeze_imports)


def secured(deployment: Deployment, sc: Scenario, certs: contextlib.ExitStack) -> Deployment:
    """Spawned agents without ``--tls`` or ``--insecure``: the deployment with certificates
    made for this run, removed when ``certs`` closes (docs/agents.md, "Secure by default")."""
    from mdcpp_sim.comm.certs import throwaway_certs

    if deployment.listen or {"listen", "connect"} & sc.comm.zenoh.model_fields_set:
        raise InputError("spawned agents talk to the kernel over TLS with certificates made "
                         "for loopback: with --listen (or comm.zenoh.listen or connect), give "
                         "--tls DIR (mdcpp certs --hosts ...) or --insecure")
    folder = certs.enter_context(throwaway_certs(sorted(r.id for r in sc.robots.team)))
    return replace(deployment, tls=str(folder))


def _prepare(scenario: ScenarioSource, sc: Scenario, deployment: Deployment,
             out: str | os.PathLike | None, force: bool, runs_root: str | os.PathLike | None,
             overrides: Sequence[str], *, figures: bool, snapshots: int | None,
             animate: bool, report: bool, views: Views, progress: bool,
             keep_trace: bool | None, say: Say, freeze_imports: bool) -> RunResult:
    """:func:`run` once the deployment is settled: its checks, its folder, then the run."""
    sc = deployed(sc, deployment)
    check(sc, deployment, say)
    views.require()
    if snapshots is not None and snapshots < 0:
        raise InputError(f"snapshots {snapshots}: give a count >= 0 or all")
    if (views.mcap or deployment.agents == "spawn") and out is None and runs_root is None:
        needs = "run.mcap needs" if views.mcap else "spawned agents' logs need"
        raise InputError(f"{needs} an out folder (--out)")
    if out is not None:
        folder: Path | None = Path(out)
        made = make_out_dir(folder)
        claim_run_folder(folder, force)
    elif runs_root is not None:
        made = missing_folders(Path(runs_root))
        folder = fresh_out_dir(Path(runs_root), sc, overrides)
        made.insert(0, folder)
    else:
        folder, made = None, []
    keep = keep_trace if keep_trace is not None else folder is None
    with _scenario_file(scenario, sc) as scenario_file:
        return _run(sc, deployment, folder, made, keep, scenario_file, figures=figures,
                    snapshots=snapshots, animate=animate, report=report, asked=views,
                    progress=progress, say=say, freeze=freeze_imports)


def _run(sc: Scenario, deployment: Deployment, out: Path | None, made: list[Path], keep: bool,
         scenario_file: Callable[[], str], *, figures: bool, snapshots: int | None,
         animate: bool, report: bool, asked: Views, progress: bool,
         say: Say, freeze: bool) -> RunResult:
    from mdcpp_sim.kernel.simulation import Simulation

    trace = None
    if out is not None:
        try:
            trace = TraceWriter(out / "trace.jsonl")
        except OSError as e:
            remove_empty(made)
            if e.errno in DISK_ERRORS:
                raise WriteError.of(out / "trace.jsonl", e) from None
            raise InputError(f"--out {out}: cannot write {out / 'trace.jsonl.part'}: "
                             f"{e.strerror or e}") from None
    events: list[dict[str, Any]] | None = [] if keep else None
    sinks: list = [s for s in (trace, None if events is None else events.append) if s]
    views: list = []

    def sink(event: dict) -> None:  # the trace writer, the memory, then the views
        for s in sinks:
            s(event)

    watch = RunProgress(sink, sc.grid.nx * sc.grid.ny, enabled=progress)
    if deployment.agents == "inprocess":
        algorithm_spec(sc.algorithm.name).agent_class()  # loaded now (and frozen, if asked)
    if freeze:
        gc.freeze()  # the kernel, zenoh, SimPy and the agents are loaded now
    try:
        sim = Simulation(sc, trace=watch, run_id=deployment.run_id,
                         team=team_factory(deployment, sc, scenario_file, out or Path("."),
                                           say), real=deployment.real)
        with contextlib.ExitStack() as opening:
            opening.callback(sim.close)
            views = open_views(sc, sim.targets, out, asked, say)
            opening.pop_all()
    except BaseException:
        for view in views:
            view.close(keep=False)
        if trace is not None:
            trace.close(keep=False)
        remove_empty(made)
        raise
    sinks.extend(views)
    try:
        return _finish(sim, out, trace, views, watch, events, say, figures=figures,
                       snapshots=snapshots, animate=animate, report=report)
    except WriteError as e:
        if out is None:
            raise
        told = write_error_txt(out, f"{e}\n\nThe records left in {out} are whole: the one "
                                    f"named was not written (nor its .part kept). Free some "
                                    f"space (or fix the folder) and run again.\n")
        raise WriteError(f"{e}; the records left are whole ({told})") from None


def _finish(sim: Any, out: Path | None, trace: TraceWriter | None, views: list,
            watch: RunProgress, events: list[dict[str, Any]] | None, say: Say, *,
            figures: bool, snapshots: int | None, animate: bool, report: bool) -> RunResult:
    """:func:`_run` once the simulation is built: run it, close its trace and views, write
    its records."""
    from mdcpp_sim.output.viz import summary_text

    try:
        with sim:
            outcome = sim.run(keep_partial=True)
        paced = not isinstance(outcome.stopped, KeyboardInterrupt)  # Ctrl-C: not paced on
        for view in views:
            view.finish(outcome.result["end_time_s"], summary_text(outcome.result), paced)
    except WriteError:
        raise
    except RunError as e:  # outside the run's steps (closing the team), or no result to write
        if out is None:
            raise
        raise _failed(out, e, partial=False) from None
    except KeyboardInterrupt:  # outside the run's steps (e.g. while closing): the trace only
        if out is not None:
            say(f"partial trace in {out / 'trace.jsonl'}")
        raise
    finally:
        # a run that started keeps its trace, whatever happened, and its run.mcap like it;
        # each is closed even if one before it cannot be (a full disk)
        _close_all([watch.close, *([trace.close] if trace is not None else []),
                    *(view.close for view in views)])
    if sim.refused:
        say(f"the kernel refused {sim.refused} command(s) or trace event(s) from the agents "
            f"(kernel.rejected.malformed), e.g. {sim.refusals[0]}")
    if sim.real is not None:
        _say_if_behind(outcome.timing["behind_wall_s"], sim.real.time_scale, say)
    r = outcome.result
    if out is not None:
        write_json(out / "result.json", r)
        write_json(out / "timing.json", outcome.timing)
    stopped = outcome.stopped  # the records as of the time reached, no figures
    if isinstance(stopped, RunError):
        if out is None:
            raise stopped
        raise _failed(out, stopped, partial=True) from None
    if stopped is not None:
        where = f": partial result in {out / 'result.json'}, trace in {out / 'trace.jsonl'}" \
            if out is not None else ""
        say(f"interrupted at t={r['end_time_s']:.1f} s{where}")
        raise stopped
    if out is not None:
        _pictures(out, outcome, figures, snapshots, animate, report)
    return RunResult(r, outcome.timing, out, events, outcome, sim.scenario)


BEHIND_S = 1.0
"""Simulated seconds a run with ROS 2 robots may fall behind their clock unsaid."""


def _say_if_behind(wall_s: float, scale: float, say: Say) -> None:
    """A warning if the kernel fell more than :data:`BEHIND_S` behind the ROS 2 robots' clock:
    the agents then decided later than the robots moved."""
    if wall_s * scale > BEHIND_S:
        say(f"warning: the kernel fell up to {wall_s:.2f} wall s ({wall_s * scale:.1f} "
            f"simulated s) behind the ROS 2 robots at --time-scale {scale:g}: the agents "
            f"decided that much after the robots moved; a smaller --time-scale keeps up")


def _failed(out: Path, e: RunError, *, partial: bool) -> RunError:
    """The error to raise for the run failure ``e``, once ``error.txt`` says it in ``out``
    if it can (``partial``: ``result.json`` holds the result as of the failure)."""
    told = write_error_txt(out, f"{e}\n\n{e.details}\n{''.join(traceback.format_exception(e))}")
    where = told + (f"; the result as of the failure in {out / 'result.json'}" if partial
                    else "")
    return RunError(f"run failed: {e} ({where})", e.details)


def _close_all(closers: list[Callable[[], None]]) -> None:
    """Call every one of ``closers``, whatever one raises; then raise the first error."""
    first: BaseException | None = None
    for close in closers:
        try:
            close()
        except BaseException as e:  # re-raised below, once the rest are closed
            first = first or e
    if first is not None:
        raise first


def _pictures(out: Path, outcome: Any, figures: bool, snapshots: int | None, animate: bool,
              report: bool) -> None:
    """The figures, the animation and the report page a finished run asked for."""
    if figures:
        from mdcpp_sim.output.figures import write_run_figures

        write_run_figures(out, outcome, snapshots)
    if animate:
        from mdcpp_sim.output.animation import write_animation

        write_animation(out / "coverage.gif", outcome)
    if report:
        from mdcpp_sim.output.report import write_run_report

        write_run_report(out)


@contextlib.contextmanager
def _scenario_file(source: ScenarioSource, sc: Scenario):  # noqa: ANN202
    """A file of the scenario for agents in processes of their own (they read its
    ``comm.zenoh``): the file the run was given, or a temporary one of the resolved scenario,
    made only if asked for and removed after the run."""
    made: list[str] = []

    def path() -> str:
        if isinstance(source, str | os.PathLike):
            return str(source)
        if not made:
            import yaml

            fd, name = tempfile.mkstemp(prefix=f"mdcpp-{sc.name}-", suffix=".yaml")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                yaml.safe_dump(sc.to_dict(), f)
            made.append(name)
        return made[0]

    try:
        yield path
    finally:
        for name in made:
            with contextlib.suppress(OSError):
                os.unlink(name)
