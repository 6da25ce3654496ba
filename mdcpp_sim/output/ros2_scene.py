"""A run as ROS 2 messages: the topics of ``mdcpp run --ros2`` and of a run's ROS 2 bag.

:class:`Ros2Scene` turns trace events, in order, into ROS 2 messages (plain dicts of their
fields) and hands each to a sink, ``put(topic, msgtype, t, message, qos)``: the bag's MCAP
writer (:mod:`mdcpp_sim.output.ros2_bag`) or the live node's publishers
(:mod:`mdcpp_sim.output.ros2_live`). So the bag and the live topics are the same messages.
Timestamps are simulated seconds since the run's start; every message is in the frame ``map``:
the grid's frame moved by ``grid.origin`` when the scenario has one. The topics
(``docs/ros2.md``, "Topics"):

- ``/clock`` (``rosgraph_msgs/Clock``): every simulated second (every ``tick_s``: in the bag of
  a run longer than :data:`MAX_TICKS` seconds, fewer), and at the end;
- ``/map`` (``nav_msgs/OccupancyGrid``, latched): the grid, blocked cells 100, free 0;
- ``/mdcpp/coverage`` (``nav_msgs/OccupancyGrid``, latched): covered 100, not yet 0, blocked
  -1; at the start, as cells are covered (every cell up to 400 cells, about 400 grids on larger
  ones) and at the end;
- ``/mdcpp/ownership`` (``nav_msgs/OccupancyGrid``, latched): each cell's owner as the
  algorithm's partitions give it, ``1 + (k mod 100)`` for the team's ``k``-th robot in id
  order, 0 none, blocked -1; at the start and after each partition;
- ``/mdcpp/markers`` (``visualization_msgs/MarkerArray``): the robots (namespace ``robots``: one
  sphere list, each robot in its colour, grey once failed) and, at a limited range or with
  walls that block, the radio links between them (``links``: one line list), at every clock
  tick; after each partition, each member's cells not yet covered (``cells``: one cube list a
  robot, its id the robot's);
- ``/robot_K/pose`` (``geometry_msgs/PoseStamped``): at each leg part's start, every
  :data:`~mdcpp_sim.output.viz.POSE_STEP_S` along it and at its end, heading along the part;
- ``/robot_K/plan`` (``nav_msgs/Path``, latched): the robot's path each time it changes (the
  standard ``plan`` trace event): the point it plans from, then its cells' centroids in order;
- ``/rosout`` (``rcl_interfaces/Log``): the run's start, each partition and team event the run
  page shows, and its end.

"Latched" is transient-local durability with a depth of one: a subscriber that comes late gets
the latest message.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mdcpp_sim.api.algorithm import PARTITION, PLAN
from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.paths import paths_of
from mdcpp_sim.output import ros2_msgs as msgs
from mdcpp_sim.output.colours import rgb, robot_colour
from mdcpp_sim.output.replay import (
    TEAM_EVENTS,
    Motion,
    PartitionNamer,
    Replay,
    start_line,
    team_event_line,
)
from mdcpp_sim.output.viz import GRID_COVER_STEPS, POSE_STEP_S, ns, run_title

RVIZ_CONFIG = Path(__file__).with_name("mdcpp.rviz")
"""An RViz 2 configuration that shows these topics (docs/ros2.md, "RViz 2")."""
FRAME = "map"
CLOCK, MAP, LOG = "/clock", "/map", "/rosout"
COVERAGE, OWNERSHIP, MARKERS = "/mdcpp/coverage", "/mdcpp/ownership", "/mdcpp/markers"
NODE = "mdcpp"
"""The node's name: every ``/rosout`` line's ``name``, and the live node's."""
MAX_TICKS = 100_000
"""The most clock ticks (with the robots' markers) a bag of a run holds: a run longer than this
many seconds ticks every ``ceil(end / MAX_TICKS)`` s."""
FAILED_RGB = (0.5, 0.5, 0.5)
"""A failed robot's marker colour."""


@dataclass(frozen=True)
class Qos:
    """A topic's offered QoS: its history depth, and whether a late subscriber gets the latest
    message (transient-local durability) or only what comes after it subscribed (volatile)."""

    depth: int
    latched: bool


LATCHED, STREAM = Qos(1, True), Qos(10, False)
"""The state topics' profile (``/map``, coverage, ownership, plans) and every other topic's."""


def pose_topic(robot_id: int) -> str:
    """Robot ``robot_id``'s pose topic (its namespace ``/robot_K``)."""
    return f"/robot_{robot_id}/pose"


def plan_topic(robot_id: int) -> str:
    """Robot ``robot_id``'s path topic."""
    return f"/robot_{robot_id}/plan"


def topics(robots: Iterable[int]) -> dict[str, tuple[str, Qos]]:
    """Every topic a run of team ``robots`` publishes: its message type and QoS."""
    team = sorted(robots)
    return {CLOCK: (msgs.CLOCK, STREAM), MAP: (msgs.OCCUPANCY_GRID, LATCHED),
            COVERAGE: (msgs.OCCUPANCY_GRID, LATCHED), OWNERSHIP: (msgs.OCCUPANCY_GRID, LATCHED),
            MARKERS: (msgs.MARKER_ARRAY, STREAM), LOG: (msgs.LOG, STREAM),
            **{pose_topic(r): (msgs.POSE_STAMPED, STREAM) for r in team},
            **{plan_topic(r): (msgs.PATH, LATCHED) for r in team}}


def stamp(t: float) -> dict[str, int]:
    """Simulated seconds as ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(ns(t), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


Sink = Callable[[str, str, float, dict, Qos], None]
"""Where the scene's messages go: ``(topic, msgtype, t, message, qos)``."""


@dataclass(frozen=True)
class SceneSetup:
    """What the scene needs before the first event: the grid and the map frame's offset, where
    each robot starts, the radio's range and walls, what the run is and what it has to find."""

    grid: Grid
    origin: tuple[float, float]
    start: dict[int, Point]
    title: str
    algorithm: str
    targets: int
    range_m: float  # math.inf: unlimited
    walls: bool  # comm.walls: block (a link needs a free line of sight)
    tick_s: int = 1  # simulated seconds between two clock ticks

    def ticking_until(self, end: float) -> SceneSetup:
        """This setup for a run that ends at ``end``: at most :data:`MAX_TICKS` clock ticks."""
        return replace(self, tick_s=max(1, math.ceil(end / MAX_TICKS)))

    @classmethod
    def from_config(cls, config: dict[str, Any], grid: Grid, start: dict[int, Point],
                    targets: int) -> SceneSetup:
        """From a resolved scenario (``result.json``'s ``config``, or ``Scenario.meaning()``),
        its grid with its blocked cells, the robots' starts and the number of target cells."""
        comm = config.get("comm", {})
        r = comm.get("range", "unlimited")
        range_m = math.inf if r in (None, "unlimited") else float(r)
        return cls(grid, tuple(config["grid"].get("origin") or (0.0, 0.0)), dict(start),
                   run_title(config), config["algorithm"]["name"], targets, range_m,
                   comm.get("walls") == "block")


class Ros2Scene:
    """Trace events, in order, as the ROS 2 topics' messages (module doc), given to ``sink``.
    Call :meth:`begin` first, then with each event, then :meth:`end`; :meth:`until` publishes
    what is due by a time (a view that moves its clock between events)."""

    def __init__(self, setup: SceneSetup, sink: Sink) -> None:
        g = setup.grid
        self.setup, self.grid, self.put = setup, g, sink
        self.topics = topics(setup.start)
        self.origin = setup.origin
        self.replay = Replay()
        self.robots = tuple(sorted(setup.start))
        self.parts: dict[int, tuple[Motion, int]] = {}  # robot -> its part, the next step
        self.heading: dict[int, float] = {}
        self.next_clock = 0
        self.coverage = [-1 if (i, j) in g.blocked else 0
                         for j in range(g.ny) for i in range(g.nx)]
        self.since_grid = 0
        self.step = max(1, math.ceil(g.n_cells / GRID_COVER_STEPS))
        self.name = PartitionNamer(setup.algorithm)
        self.rank = {robot_id: k for k, robot_id in enumerate(self.robots)}
        self.ownership = [-1 if v < 0 else 0 for v in self.coverage]
        self.colour = {robot_id: tuple(c / 255 for c in rgb(robot_colour(k)))
                       for k, robot_id in enumerate(self.robots)}
        self.line_free = paths_of(g).line_free if setup.walls and g.blocked else None
        self.links = math.isfinite(setup.range_m) or self.line_free is not None

    def begin(self) -> None:
        """The scene at t = 0: the map, the grids, the start line, each robot where it is."""
        blocked = [100 if v < 0 else 0 for v in self.coverage]
        self._emit(MAP, 0.0, self._grid(0.0, blocked))
        self._coverage(0.0)
        self._ownership(0.0)
        s = self.setup
        self._log(0.0, msgs.INFO, start_line(s.title, self.grid.n_cells, s.targets, self.robots))
        for robot_id in self.robots:
            self._pose(robot_id, 0.0, s.start[robot_id])
        self._robots(0.0)

    def __call__(self, event: dict[str, Any]) -> None:
        kind = event.get("type")
        if kind in Replay.KERNEL_EVENTS:
            self.until(self.replay.time_of(event))
        moved = self.replay.apply(event)
        t = self.replay.time_of(event)
        if kind == "move":
            robot_id = int(event["robot"])
            m = self.replay.motion[robot_id]
            if m.end != m.start:
                self.heading[robot_id] = math.atan2(m.end[1] - m.start[1],
                                                    m.end[0] - m.start[0])
            self._pose(robot_id, t, m.start)
            self.parts.pop(robot_id, None)  # a part it had not finished ends here
            if m.until > t:  # a part of no duration has its one pose at its start
                self.parts[robot_id] = (m, 1)
        elif kind == "covered":
            i, j = (int(c) for c in event["cell"])
            if self.coverage[j * self.grid.nx + i] == 0:
                self.coverage[j * self.grid.nx + i] = 100
                self.since_grid += 1
                if self.since_grid >= self.step:
                    self._coverage(t)
        elif kind == PARTITION:
            for change in moved:
                k = self.rank.get(change.after)
                i, j = change.cell
                self.ownership[j * self.grid.nx + i] = 0 if k is None else 1 + k % 100
            self._ownership(t)
            owned = {int(r): [(int(i), int(j)) for i, j in cells]
                     for r, cells in event.get("cells", {}).items()}
            for r, goal in (event.get("goals", {}) if event.get("initial") else {}).items():
                owned.setdefault(int(r), []).append((int(goal[0]), int(goal[1])))
            self._cells(t, owned)
            self._log(t, msgs.INFO, f"{self.name(event)}: "
                      f"{sum(len(c) for c in event.get('cells', {}).values())} cells dealt")
        elif kind == PLAN and int(event["robot"]) in self.colour:
            self._plan(int(event["robot"]), t, event["start"], event["cells"])
        elif kind in TEAM_EVENTS:
            line = team_event_line(event, t)
            if line:
                self._log(t, msgs.WARN, line)
            if kind == "failed":
                self._robots(t)

    def until(self, t: float) -> None:
        """Every pose along a part and every clock tick (with the robots' markers) due by
        ``t``, in time order, a tick at a time (however far ``t`` is)."""
        while self.next_clock <= t:
            at = float(self.next_clock)
            self._poses_until(at, inclusive=False)
            self._emit(CLOCK, at, {"clock": stamp(at)})
            if at > 0:  # t = 0's are begin()'s
                self._robots(at)
            self.next_clock += self.setup.tick_s
        self._poses_until(t, inclusive=True)

    def _poses_until(self, t: float, inclusive: bool) -> None:
        """The poses along the robots' parts due before ``t`` (or by it, ``inclusive``), in
        time order, robots in id order at one time."""
        due: list[tuple[float, int, Point]] = []
        for robot_id, (m, k) in sorted(self.parts.items()):
            times, k = m.steps(k, POSE_STEP_S, t, inclusive)
            due += [(at, robot_id, m.position(at)) for at in times]
            if k is None:
                del self.parts[robot_id]
            else:
                self.parts[robot_id] = (m, k)
        for at, robot_id, p in sorted(due, key=lambda d: (d[0], d[1])):
            self._pose(robot_id, at, p)

    def end(self, t: float, summary: str) -> None:
        """The run ended at ``t``: what is due by then, the last clock, grid, markers and the
        summary line."""
        self.until(t)
        self._emit(CLOCK, t, {"clock": stamp(t)})
        self._coverage(t)
        self._robots(t)
        self._log(t, msgs.INFO, summary)

    # --- messages ---------------------------------------------------------------------------

    def _emit(self, topic: str, t: float, message: dict) -> None:
        msgtype, qos = self.topics[topic]
        self.put(topic, msgtype, t, message, qos)

    def _header(self, t: float) -> dict:
        return {"stamp": stamp(t), "frame_id": FRAME}

    def _pose_of(self, p: Point, yaw: float = 0.0, z: float = 0.0) -> dict:
        return {"position": {"x": self.origin[0] + p[0], "y": self.origin[1] + p[1], "z": z},
                "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                "w": math.cos(yaw / 2)}}

    def _pose(self, robot_id: int, t: float, p: Point) -> None:
        self._emit(pose_topic(robot_id), t, {
            "header": self._header(t), "pose": self._pose_of(p, self.heading.get(robot_id, 0.0))})

    def _plan(self, robot_id: int, t: float, start: Any, cells: list) -> None:
        points = [(float(start[0]), float(start[1]))]
        points += [self.grid.centroid((int(i), int(j))) for i, j in cells]
        self._emit(plan_topic(robot_id), t, {
            "header": self._header(t),
            "poses": [{"header": self._header(t), "pose": self._pose_of(p)} for p in points]})

    def _grid(self, t: float, data: list[int]) -> dict:
        g = self.grid
        return {"header": self._header(t),
                "info": {"map_load_time": stamp(0.0), "resolution": g.cell, "width": g.nx,
                         "height": g.ny, "origin": self._pose_of((0.0, 0.0))},
                "data": data}

    def _coverage(self, t: float) -> None:
        self.since_grid = 0
        self._emit(COVERAGE, t, self._grid(t, list(self.coverage)))

    def _ownership(self, t: float) -> None:
        self._emit(OWNERSHIP, t, self._grid(t, list(self.ownership)))

    def _log(self, t: float, level: int, text: str) -> None:
        self._emit(LOG, t, {"stamp": stamp(t), "level": level, "name": NODE, "msg": text,
                            "file": "", "function": "", "line": 0})

    # --- markers ----------------------------------------------------------------------------

    def _marker(self, t: float, space: str, marker_id: int, kind: int, rgba: tuple, *,
                scale: tuple[float, float, float], at: Point = (0.0, 0.0), z: float = 0.0,
                points: list[dict] | None = None, colors: list[dict] | None = None) -> dict:
        return {"header": self._header(t), "ns": space, "id": marker_id, "type": kind,
                "action": msgs.MARKER_ADD, "pose": self._pose_of(at, z=z),
                "scale": dict(zip("xyz", scale, strict=True)),
                "color": dict(zip("rgba", rgba, strict=True)),
                "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False,
                "points": points or [], "colors": colors or [], "texture_resource": "",
                "texture": {"header": {"stamp": stamp(0.0), "frame_id": ""}, "format": "",
                            "data": b""},
                "uv_coordinates": [], "text": "", "mesh_resource": "",
                "mesh_file": {"filename": "", "data": b""}, "mesh_use_embedded_materials": False}

    def _robots(self, t: float) -> None:
        """The robots' marker (one sphere list, grey once failed) and, at a limited range or
        with walls, the links' (one line list) at ``t``."""
        c = self.grid.cell
        where = {r: self.replay.position(r, t, self.setup.start[r]) for r in self.robots}
        colours = [FAILED_RGB if r in self.replay.failed else self.colour[r] for r in self.robots]
        markers = [self._marker(t, "robots", 0, msgs.MARKER_SPHERE_LIST, (1.0, 1.0, 1.0, 1.0),
                                scale=(0.6 * c,) * 3,
                                points=[self._point(where[r], 0.3 * c) for r in self.robots],
                                colors=[dict(zip("rgba", (*rgb_, 1.0), strict=True))
                                        for rgb_ in colours])]
        if self.links:
            points = []
            alive = [r for r in self.robots if r not in self.replay.failed]
            for n, a in enumerate(alive):
                for b in alive[n + 1:]:
                    if self._linked(where[a], where[b]):
                        points += [self._point(where[a], 0.3 * c),
                                   self._point(where[b], 0.3 * c)]
            markers.append(self._marker(t, "links", 0, msgs.MARKER_LINE_LIST,
                                        (0.2, 0.2, 0.2, 0.6), scale=(0.05 * c, 0.0, 0.0),
                                        points=points))
        self._emit(MARKERS, t, {"markers": markers})

    def _cells(self, t: float, owned: dict[int, list[Cell]]) -> None:
        """The cells ``owned`` (robot -> cells) not yet covered: one cube list a robot."""
        c = self.grid.cell
        markers = [self._marker(t, "cells", robot_id, msgs.MARKER_CUBE_LIST,
                                (*self.colour[robot_id], 0.35), scale=(0.9 * c, 0.9 * c, 0.02 * c),
                                points=[self._point(self.grid.centroid(cell), 0.0)
                                        for cell in sorted(set(cells))
                                        if cell not in self.replay.covered_by])
                   for robot_id, cells in sorted(owned.items()) if robot_id in self.colour]
        if markers:
            self._emit(MARKERS, t, {"markers": markers})

    def _point(self, p: Point, z: float) -> dict:
        return {"x": self.origin[0] + p[0], "y": self.origin[1] + p[1], "z": z}

    def _linked(self, a: Point, b: Point) -> bool:
        """Whether the radio carries a message between robots at ``a`` and ``b`` (range and
        walls; docs/bus.md, "The router")."""
        if math.dist(a, b) > self.setup.range_m:
            return False
        return self.line_free is None or self.line_free(a, b)
