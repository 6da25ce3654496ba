"""A run as Foxglove messages: the channels of ``run.mcap`` and of the live view.

:class:`RunPublisher` is a trace sink: each event the kernel writes to the trace is folded into
a :class:`~mdcpp_sim.output.replay.Replay` and becomes messages of Foxglove's well-known schemas
on the channels of one ``foxglove.Context`` (``docs/foxglove.md`` lists them). Whatever listens
on that context gets them: an MCAP writer (:class:`McapRecorder`, ``run.mcap``) or the
WebSocket server of the live view (:mod:`mdcpp_sim.output.live`). Every timestamp is simulated
time, in nanoseconds since the run's start.

The Foxglove SDK (``foxglove-sdk``) is the optional ``viz`` extra: :func:`require_sdk` turns its
absence into an input error that names the extra.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mdcpp_sim.api.algorithm import PARTITION
from mdcpp_sim.api.grid import Cell, Point
from mdcpp_sim.errors import InputError
from mdcpp_sim.output.colours import ROBOT_COLOURS
from mdcpp_sim.output.records import AtomicFile
from mdcpp_sim.output.replay import (
    FAILED,
    TEAM_EVENTS,
    Moved,
    PartitionNamer,
    Replay,
    cells_to_cover,
    log_line,
    start_line,
    team_event_line,
)
from mdcpp_sim.output.run_folder import read_run_folder, warn_on_stderr, within_memory

WORLD = "world"  # the frame every message is in: metres, origin at the grid's lower-left corner
MAP = "map"
"""The map's frame (``docs/scenario.md``, "The map's frame"): ``/tf``'s one transform puts
``world``'s origin at ``grid.origin`` in it (at its own origin without one)."""
CELLS, ROBOTS, GRID, LOG, COVERAGE, TF = ("/cells", "/robots", "/grid", "/log", "/coverage",
                                         "/tf")
"""Every run's topics, besides one ``/robot/K/pose`` per robot (:func:`pose_topic`): the MCAP
file and the live view publish exactly these (:class:`RunPublisher`, docs/foxglove.md,
"Channels")."""
POSE_STEP_S = 1.0
"""Simulated seconds between a moving robot's poses on ``/robot/K/pose``: each leg part has
one at its start, one every ``POSE_STEP_S`` along it and one at its end."""
COVERAGE_SCHEMA = {
    "title": "mdcpp.Coverage", "type": "object",
    "description": "Cells covered so far, at the message's simulated time",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                       "nsec": {"type": "integer"}}},
        "covered": {"type": "integer", "description": "cells covered"},
        "total": {"type": "integer", "description": "cells of the grid"},
        "fraction": {"type": "number", "description": "covered / total, 0 to 1"}}}
"""``/coverage``'s JSON schema: one message at the start and one per newly covered cell (what a
Plot panel draws: ``/coverage.fraction``)."""
LAYOUT = Path(__file__).with_name("foxglove-layout.json")
"""The Foxglove layout that shows these channels (docs/foxglove.md, "A layout")."""
GRID_COVER_STEPS = 400
"""Between partitions, ``/grid`` is published each time ``ceil(cells / GRID_COVER_STEPS)`` more
cells are covered: every cell up to 20 x 20, fewer grids (each one every cell) on large grids."""
GRID_FIELDS = (("owner", 0), ("covered_by", 2))  # uint16 each, then "covered" (uint8) at 4
GRID_CELL_BYTES = 5


def require_sdk(option: str) -> None:
    """Raise an :class:`InputError` naming ``option`` and the ``viz`` extra if the Foxglove SDK
    is not installed."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise InputError(f"{option} needs the Foxglove SDK, which is not installed: install "
                         f"mdcpp-sim's viz extra (pip install -e '.[viz]', or pip install "
                         f"foxglove-sdk)") from None


def pose_topic(robot_id: int) -> str:
    """Robot ``robot_id``'s pose topic."""
    return f"/robot/{robot_id}/pose"


def ns(t: float) -> int:
    """Simulated seconds as integer nanoseconds since the run's start."""
    return int(round(t * 1e9))


@dataclass(frozen=True)
class RunSetup:
    """What a view needs before the first event: the grid, the target cells, the team and where
    each robot starts, and a title."""

    nx: int
    ny: int
    cell: float
    targets: frozenset[Cell]
    robots: tuple[int, ...]
    start: dict[int, Point]
    title: str
    algorithm: str = ""
    origin: tuple[float, float] = (0.0, 0.0)  # grid.origin: the grid's corner in the map frame

    @classmethod
    def from_config(cls, config: dict[str, Any], targets: Iterable[Any]) -> RunSetup:
        """From a resolved scenario (``result.json``'s ``config``, or ``Scenario.meaning()``)
        and the run's target cells (``result.json``'s ``targets``)."""
        g = config["grid"]
        start = robot_starts(config)
        origin = g.get("origin") or (0.0, 0.0)
        return cls(int(g["nx"]), int(g["ny"]), float(g["cell"]),
                   frozenset((int(c[0]), int(c[1])) for c in targets),
                   tuple(sorted(start)), start, run_title(config), config["algorithm"]["name"],
                   (float(origin[0]), float(origin[1])))

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny


def run_title(config: dict[str, Any]) -> str:
    """A run's title in every view: its scenario, algorithm and seed (a resolved scenario:
    ``result.json``'s ``config``, or ``Scenario.meaning()``)."""
    return f"{config['name']} - {config['algorithm']['name']} - seed {config['seed']}"


def robot_starts(config: dict[str, Any]) -> dict[int, tuple]:
    """Where each robot of a resolved scenario starts: its own start, or the team's."""
    robots = config["robots"]
    return {int(r["id"]): tuple(r.get("start") or robots["start"]) for r in robots["team"]}


def _u16(robot_id: int) -> int:
    """A robot id as ``/grid`` holds it: 16 bits, ids beyond 65535 as 65535."""
    return min(robot_id, 0xFFFF)


def _rgb(hex_colour: str) -> tuple[float, float, float]:
    h = hex_colour.lstrip("#")
    return (int(h[0:2], 16) / 255, int(h[2:4], 16) / 255, int(h[4:6], 16) / 255)


class RunPublisher:
    """Turns trace events into Foxglove messages on the channels of ``context`` (a new one by
    default); call it with each event, in trace order, and :meth:`finish` once at the end.

    Channels: ``/cells`` and ``/robots`` (``foxglove.SceneUpdate``: one entity per cell, one
    per robot), ``/grid`` (``foxglove.Grid``: owner, covered_by, covered), ``/log``
    (``foxglove.Log``: the run's start, each partition, failure, double cover, the events the
    algorithm logs, and its end), ``/coverage`` (JSON, :data:`COVERAGE_SCHEMA`),
    ``/robot/K/pose`` (``foxglove.PoseInFrame``: at each leg part's start, every
    :data:`POSE_STEP_S` along it, at its end) and ``/tf`` (``foxglove.FrameTransform``: the
    frame ``world`` in the map's, with the scene).

    A pose along a leg part is written once the kernel's clock has passed its time (the next
    kernel event, or :meth:`poses_until`), so that every channel's messages stay in time order
    and a part cut short (the robot lost) gets no pose beyond where it stopped."""

    def __init__(self, setup: RunSetup, context: Any = None) -> None:
        require_sdk("a Foxglove view")
        import foxglove
        from foxglove import channels as ch
        from foxglove import messages as m

        self.m = m
        self.setup = setup
        self.context = context if context is not None else foxglove.Context()
        kw = {"context": self.context}
        self.cells_channel = ch.SceneUpdateChannel(CELLS, **kw)
        self.robots_channel = ch.SceneUpdateChannel(ROBOTS, **kw)
        self.grid_channel = ch.GridChannel(GRID, **kw)
        self.log_channel = ch.LogChannel(LOG, **kw)
        self.coverage_channel = foxglove.Channel(COVERAGE, schema=COVERAGE_SCHEMA, **kw)
        self.tf_channel = ch.FrameTransformChannel(TF, **kw)
        self.pose_channels = {robot_id: ch.PoseInFrameChannel(pose_topic(robot_id), **kw)
                              for robot_id in setup.robots}
        self._pose_at: dict[int, int] = {}  # robot -> the step of its next pose along its part
        self.replay = Replay()
        self.colour = {robot_id: _rgb(ROBOT_COLOURS[k % len(ROBOT_COLOURS)])
                       for k, robot_id in enumerate(setup.robots)}
        self._owner = np.zeros((setup.ny, setup.nx), dtype="<u2")
        self._covered_by = np.zeros((setup.ny, setup.nx), dtype="<u2")
        self._since_grid = 0
        self._covered = 0  # cells covered so far
        self._grid_step = max(1, math.ceil(setup.n_cells / GRID_COVER_STEPS))
        self._started = False
        self._name, self._line = PartitionNamer(setup.algorithm), log_line(setup.algorithm)

    # --- the sink ---------------------------------------------------------------------------

    def __call__(self, event: dict[str, Any]) -> None:
        """Publish what one trace event changed (the first call publishes the scene at t=0)."""
        if not self._started:
            self.publish_state(0.0)
            self._log(0.0, "run", "Info", start_line(self.setup.title, self.setup.n_cells,
                                                     len(self.setup.targets), self.setup.robots))
            self._started = True
        kind = event.get("type")
        if kind in Replay.KERNEL_EVENTS:
            self.poses_until(self.replay.time_of(event))
        moved = self.replay.apply(event)
        t = self.replay.time_of(event)
        if kind == "move":
            robot_id = int(event["robot"])
            self._publish_robot(robot_id, t)
            self._publish_pose(robot_id, t)
            self._pose_at.pop(robot_id, None)  # a part it had not finished ends here
            if self.replay.motion[robot_id].until > t:
                self._pose_at[robot_id] = 1
        elif kind == "covered":
            cell = (int(event["cell"][0]), int(event["cell"][1]))
            if cell in self.replay.covered_by and self._covered_by[cell[1], cell[0]] == 0:
                self._covered_by[cell[1], cell[0]] = _u16(self.replay.covered_by[cell])
                self._covered += 1
                self._publish_cells([cell], t)
                self._publish_coverage(t)
                self._since_grid += 1
                if self._since_grid >= self._grid_step:
                    self.publish_grid(t)
        elif kind == "double_covered":
            self._log(t, "run", "Warning", f"robot {event.get('robot')} covered cell "
                      f"{event.get('cell')} again (first by robot {event.get('first')})")
        elif kind == PARTITION:
            self._partition(event, moved, t)
        elif kind in TEAM_EVENTS:
            failed = kind == "failed"
            if failed:
                self._pose_at.pop(int(event["robot"]), None)  # it stopped where it was
            self._log(t, "failure" if failed else "team", "Error" if failed else "Info",
                      team_event_line(event, t) or str(kind))
            if failed:
                self._publish_robot(int(event["robot"]), t)
        elif kind not in Replay.KERNEL_EVENTS:
            line = self._line(event)
            if line is not None:
                self._log(t, str(kind), line[0].level.capitalize(), line[1])

    def finish(self, end: float, summary: str) -> None:
        """The run ended at ``end``: the last grid and a closing log line (``summary``)."""
        if not self._started:
            self.publish_state(0.0)
            self._started = True
        end = max(end, self.replay.t)
        self.poses_until(end, inclusive=True)
        self.publish_grid(end)
        self._log(end, "run", "Info", summary)

    # --- what is published ------------------------------------------------------------------

    def publish_state(self, t: float) -> None:
        """Every cell, every robot and the grid as they are: the scene at the start, and what
        a viewer who joins late is sent."""
        s, m = self.setup, self.m
        self.tf_channel.log(m.FrameTransform(
            timestamp=self._stamp(t), parent_frame_id=MAP, child_frame_id=WORLD,
            translation=m.Vector3(x=s.origin[0], y=s.origin[1], z=0.0),
            rotation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)), log_time=ns(t))
        self._publish_cells([(i, j) for j in range(s.ny) for i in range(s.nx)], t)
        for robot_id in s.robots:
            self._publish_robot(robot_id, t)
        self.publish_grid(t)
        self._publish_coverage(t)

    def poses_until(self, t: float, inclusive: bool = False) -> None:
        """Each moving robot's poses along its leg part up to ``t`` (before it, or up to and
        including it with ``inclusive``) not yet written: every :data:`POSE_STEP_S` after the
        part's start, and its end."""
        for robot_id in sorted(self._pose_at):
            times, k = self.replay.motion[robot_id].steps(self._pose_at[robot_id], POSE_STEP_S,
                                                          t, inclusive)
            for at in times:
                self._publish_pose(robot_id, at)
            if k is None:
                del self._pose_at[robot_id]
            else:
                self._pose_at[robot_id] = k

    def publish_robots(self, t: float) -> None:
        """Every robot where it is at ``t`` (between events: the live view's motion)."""
        for robot_id in self.setup.robots:
            self._publish_robot(robot_id, t)

    def publish_grid(self, t: float) -> None:
        """``/grid``: each cell's owner (0: unknown), covering robot (0: not yet) and whether it
        is covered, row by row from the lower-left cell."""
        m, s = self.m, self.setup
        data = np.zeros((s.ny, s.nx), dtype=[("owner", "<u2"), ("covered_by", "<u2"),
                                               ("covered", "u1")])
        data["owner"], data["covered_by"] = self._owner, self._covered_by
        data["covered"] = self._covered_by > 0
        u16, u8 = m.PackedElementFieldNumericType.Uint16, m.PackedElementFieldNumericType.Uint8
        fields = [m.PackedElementField(name=n, offset=o, type=u16) for n, o in GRID_FIELDS]
        fields.append(m.PackedElementField(name="covered", offset=4, type=u8))
        self.grid_channel.log(m.Grid(
            timestamp=self._stamp(t), frame_id=WORLD, pose=self._pose(0.0, 0.0),
            column_count=s.nx, cell_size=m.Vector2(x=s.cell, y=s.cell),
            row_stride=s.nx * GRID_CELL_BYTES, cell_stride=GRID_CELL_BYTES, fields=fields,
            data=data.tobytes()), log_time=ns(t))
        self._since_grid = 0

    def _partition(self, event: dict[str, Any], moved: list[Moved], t: float) -> None:
        for mv in moved:
            self._owner[mv.cell[1], mv.cell[0]] = _u16(mv.after)
        members = ", ".join(str(r) for r in event.get("members", []))
        name = self._name(event)
        if event.get("initial"):
            shares = ", ".join(f"robot {r} {n}" for r, n in cells_to_cover(moved).items())
            text = f"{name}, members {members}: cells to cover: {shares}"
        else:
            flows: dict[tuple[Any, int], int] = {}
            for mv in moved:
                key = ("?" if mv.before is None else mv.before, mv.after)
                flows[key] = flows.get(key, 0) + 1
            flow = "; ".join(f"{a} -> {b}: {n}" for (a, b), n in sorted(flows.items(),
                                                                         key=str))
            text = (f"{name} at t={t:.1f} s, members {members}: {len(moved)} cells moved"
                    + (f" ({flow})" if flow else ""))
        self._log(t, PARTITION, "Info", text)
        self._publish_cells([mv.cell for mv in moved], t)
        self.publish_grid(t)

    def _publish_cells(self, cells: list[Cell], t: float) -> None:
        if not cells:
            return
        m, c = self.m, self.setup.cell
        stamp = self._stamp(t)
        entities = []
        for i, j in cells:
            by = int(self._covered_by[j, i])
            owner = int(self._owner[j, i])
            if by:
                rgb, alpha = self.colour.get(by, (0.5, 0.5, 0.5)), 0.9
            elif owner:
                rgb = tuple(1.0 - 0.35 * (1.0 - x) for x in self.colour.get(owner, (.5, .5, .5)))
                alpha = 0.6
            else:
                rgb, alpha = (0.85, 0.85, 0.85), 0.4
            x, y = (i + 0.5) * c, (j + 0.5) * c
            spheres = ([m.SpherePrimitive(pose=self._pose(x, y, 0.2 * c),
                                          size=m.Vector3(x=0.25 * c, y=0.25 * c, z=0.25 * c),
                                          color=m.Color(r=0, g=0, b=0, a=1))]
                       if (i, j) in self.setup.targets else [])
            entities.append(m.SceneEntity(
                timestamp=stamp, frame_id=WORLD, id=f"cell/{i}/{j}",
                cubes=[m.CubePrimitive(pose=self._pose(x, y, 0.0),
                                       size=m.Vector3(x=0.96 * c, y=0.96 * c, z=0.05 * c),
                                       color=m.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha))],
                spheres=spheres,
                metadata=[m.KeyValuePair(key="owner", value=str(owner or "")),
                          m.KeyValuePair(key="covered_by", value=str(by or ""))]))
        self.cells_channel.log(m.SceneUpdate(entities=entities), log_time=ns(t))

    def _heading(self, robot_id: int) -> float:
        """The direction of the robot's current leg part (0 before its first, or in place)."""
        motion = self.replay.motion.get(robot_id)
        if motion is None or motion.end == motion.start:
            return 0.0
        return math.atan2(motion.end[1] - motion.start[1], motion.end[0] - motion.start[0])

    def _publish_pose(self, robot_id: int, t: float) -> None:
        """``/robot/K/pose``: where the robot is at ``t`` on its current leg part, heading
        along it."""
        x, y = self.replay.position(robot_id, t, self.setup.start[robot_id])
        self.pose_channels[robot_id].log(self.m.PoseInFrame(
            timestamp=self._stamp(t), frame_id=WORLD,
            pose=self._pose(x, y, 0.0, self._heading(robot_id))), log_time=ns(t))

    def _publish_coverage(self, t: float) -> None:
        """``/coverage``: how many cells are covered at ``t``."""
        sec, nsec = divmod(ns(t), 1_000_000_000)
        total = self.setup.n_cells
        self.coverage_channel.log({"timestamp": {"sec": sec, "nsec": nsec},
                                   "covered": self._covered, "total": total,
                                   "fraction": self._covered / total}, log_time=ns(t))

    def _publish_robot(self, robot_id: int, t: float) -> None:
        m, c, r = self.m, self.setup.cell, self.replay
        x, y = r.position(robot_id, t, self.setup.start[robot_id])
        mode = r.mode(robot_id, t)
        motion = r.motion.get(robot_id)
        rgb = (0.5, 0.5, 0.5) if mode == FAILED else self.colour[robot_id]
        colour = m.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=1.0)
        lines = []
        if motion is not None and mode != FAILED and t < motion.until:
            lines.append(m.LinePrimitive(
                thickness=0.05 * c, points=[m.Point3(x=x, y=y, z=0.3 * c),
                                            m.Point3(x=motion.end[0], y=motion.end[1],
                                                     z=0.3 * c)], color=colour))
        stamp = self._stamp(t)
        self.robots_channel.log(m.SceneUpdate(entities=[m.SceneEntity(
            timestamp=stamp, frame_id=WORLD, id=f"robot/{robot_id}",
            spheres=[m.SpherePrimitive(pose=self._pose(x, y, 0.3 * c),
                                       size=m.Vector3(x=0.5 * c, y=0.5 * c, z=0.5 * c),
                                       color=colour)],
            lines=lines,
            texts=[m.TextPrimitive(pose=self._pose(x, y, 0.9 * c), billboard=True,
                                   font_size=14.0, scale_invariant=True, color=colour,
                                   text=f"{robot_id}: {mode}")],
            metadata=[m.KeyValuePair(key="mode", value=mode)])]), log_time=ns(t))

    def _log(self, t: float, name: str, level: str, text: str) -> None:
        m = self.m
        self.log_channel.log(m.Log(timestamp=self._stamp(t), level=getattr(m.LogLevel, level),
                                   message=text, name=name), log_time=ns(t))

    def _stamp(self, t: float) -> Any:
        sec, nsec = divmod(ns(t), 1_000_000_000)
        return self.m.Timestamp(sec=sec, nsec=nsec)

    def _pose(self, x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Any:
        m = self.m
        return m.Pose(position=m.Vector3(x=x, y=y, z=z),
                      orientation=m.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2),
                                               w=math.cos(yaw / 2)))


class McapRecorder:
    """``run.mcap``: a :class:`RunPublisher` whose context is written to an MCAP file (via
    ``run.mcap.part`` until :meth:`close`). Use it as the run's trace sink."""

    def __init__(self, path: Path, setup: RunSetup) -> None:
        require_sdk("--mcap")
        import foxglove

        self.path = path
        self._target = AtomicFile(path)
        self._target.discard()
        self.publisher = RunPublisher(setup)
        try:
            self._writer = foxglove.open_mcap(self._target.tmp, context=self.publisher.context)
        except RuntimeError as e:  # the SDK's I/O error (a read-only folder, a folder there)
            self._target.fail_unsaid(e)
        self._writer.write_metadata("mdcpp", {"title": setup.title, "time": "simulated "
                                    "seconds since the run's start, as nanoseconds"})

    def __call__(self, event: dict[str, Any]) -> None:
        self.publisher(event)

    def finish(self, end: float, summary: str, paced: bool = True) -> None:
        """The run ended at ``end``: the last grid and the ``summary`` line (a file is not
        paced)."""
        self.publisher.finish(end, summary)

    def close(self, keep: bool = True) -> None:
        """Finish the file; it takes its final name with ``keep``, else it is removed. One
        whose writer fails (foxglove raises ``RuntimeError``: a full disk) is removed: a
        :class:`~mdcpp_sim.errors.WriteError`."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        try:
            writer.close()
        except RuntimeError as e:
            self._target.fail_unsaid(e)
        self._target.end(keep)


def summary_text(result: dict[str, Any]) -> str:
    """The closing ``/log`` line of a run, from its ``result.json`` (with the scalar figures
    of its algorithm's section)."""
    if result["completed"]:
        figures = ", ".join(f"{k.replace('_', ' ')} {v}"
                            for k, v in result["algorithm"].items()
                            if isinstance(v, int | float) and not isinstance(v, bool))
        return (f"covered {result['cells_covered']}/{result['cells_total']} cells in "
                f"{result['coverage_time_s']:.1f} s" + (f"; {figures}" if figures else ""))
    return (f"stopped at t={result['end_time_s']:.1f} s with {result['cells_covered']}/"
            f"{result['cells_total']} cells covered: {result['reason']}")


def write_run_mcap(run_dir: Path, say: Callable[[str], None] = warn_on_stderr) -> Path:
    """``mdcpp mcap RUN_DIR``: make ``run.mcap`` again from the folder's ``trace.jsonl`` and
    ``result.json``, as :func:`~mdcpp_sim.output.run_folder.read_run_folder` reads them, by
    the same path a run takes; returns its path. ``say`` is told of the trace lines skipped,
    in one line."""
    with within_memory(run_dir):
        folder = read_run_folder(run_dir)
        result, config = folder.result, folder.result["config"]
        setup = RunSetup(folder.grid.nx, folder.grid.ny, folder.grid.cell, folder.targets,
                         folder.team, folder.start,
                         f"{config['name']} - {folder.algorithm} - seed {config['seed']}",
                         folder.algorithm)
        recorder = McapRecorder(run_dir / "run.mcap", setup)  # a WriteError if it cannot
        ok = False
        try:
            for event in folder.events():
                recorder(event)
            recorder.finish(float(result["end_time_s"]), summary_text(result))
            ok = True
        finally:
            recorder.close(keep=ok)
    warning = folder.warning()
    if warning:
        say(warning)
    return recorder.path
