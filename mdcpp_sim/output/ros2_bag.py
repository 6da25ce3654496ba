"""A run as a ROS 2 bag: ``mdcpp ros2-bag RUN_DIR`` writes ``RUN_DIR/ros2_bag/``.

The folder is a rosbag2 bag (``metadata.yaml`` and one MCAP file of CDR messages with their ROS 2
schemas) that ``ros2 bag play``, RViz 2 (through the play) and Foxglove's ROS 2 mode read.
Timestamps are simulated time since the run's start, the bag's clock starting at 0; every
message is in the frame ``map``: the grid's frame moved by ``grid.origin`` when the scenario has
one. The topics (``docs/ros2.md``, "Topics"):

- ``/clock`` (``rosgraph_msgs/Clock``): every simulated second, and at the end;
- ``/map`` (``nav_msgs/OccupancyGrid``, transient local): the grid, blocked cells 100, free 0;
- ``/mdcpp/coverage`` (``nav_msgs/OccupancyGrid``): covered 100, not yet 0, blocked -1; at the
  start, as cells are covered (every cell up to 400 cells, about 400 grids on larger ones) and
  at the end;
- ``/mdcpp/ownership`` (``nav_msgs/OccupancyGrid``): each cell's owner as the algorithm's
  partitions give it, ``1 + (k mod 100)`` for the team's ``k``-th robot in id order, 0 none,
  blocked -1; at the start and after each partition;
- ``/robot_K/pose`` (``geometry_msgs/PoseStamped``): at each leg part's start, every
  :data:`~mdcpp_sim.output.viz.POSE_STEP_S` along it and at its end, heading along the part;
- ``/rosout`` (``rcl_interfaces/Log``): the run's start, each partition and team event the run
  page shows, and its end.

The same records give the same bytes. Writing needs ``mcap-ros2-support`` (the ``ros2`` extra),
not a ROS installation.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from mdcpp_sim.api.algorithm import PARTITION
from mdcpp_sim.errors import InputError, WriteError
from mdcpp_sim.output import ros2_msgs as msgs
from mdcpp_sim.output.records import ROS2_BAG, ROS2_BAG_FILES
from mdcpp_sim.output.replay import (
    TEAM_EVENTS,
    Motion,
    PartitionNamer,
    Replay,
    start_line,
    team_event_line,
)
from mdcpp_sim.output.run_folder import RunFolder, read_run_folder, warn_on_stderr, within_memory
from mdcpp_sim.output.viz import GRID_COVER_STEPS, POSE_STEP_S, ns, summary_text

FRAME = "map"
CLOCK, MAP, LOG = "/clock", "/map", "/rosout"
COVERAGE, OWNERSHIP = "/mdcpp/coverage", "/mdcpp/ownership"
NODE = "mdcpp"
"""The ``name`` of every ``/rosout`` line."""
_FOREVER = {"sec": 9223372036, "nsec": 854775807}  # rmw's infinite duration


def _qos(depth: int, durability: str) -> dict:
    """An offered QoS profile as rosbag2's ``metadata.yaml`` (version 9) writes it."""
    return {"history": "keep_last", "depth": depth, "reliability": "reliable",
            "durability": durability, "deadline": dict(_FOREVER), "lifespan": dict(_FOREVER),
            "liveliness": "automatic", "liveliness_lease_duration": dict(_FOREVER),
            "avoid_ros_namespace_conventions": False}


_LATCHED, _VOLATILE = _qos(1, "transient_local"), _qos(10, "volatile")
"""``/map``'s profile (a late subscriber gets the map) and every other topic's."""


def pose_topic(robot_id: int) -> str:
    """Robot ``robot_id``'s pose topic (its namespace ``/robot_K``)."""
    return f"/robot_{robot_id}/pose"


def require_writer(option: str) -> None:
    """Raise an :class:`InputError` naming ``option`` and the ``ros2`` extra if the ROS 2 MCAP
    writer is not installed."""
    try:
        import mcap_ros2.writer  # noqa: F401
    except ImportError:
        raise InputError(f"{option} needs mcap-ros2-support, which is not installed: install "
                         f"mdcpp-sim's ros2 extra (pip install -e '.[ros2]')") from None


def _stamp(t: float) -> dict[str, int]:
    sec, nanosec = divmod(ns(t), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


class _Writer:
    """The MCAP file: one schema per message type, one channel per topic carrying its QoS as
    rosbag2 writes it, and what each topic has carried."""

    def __init__(self, stream: Any) -> None:
        from mcap.writer import CompressionType, Writer

        self._mcap = Writer(stream, compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library="mdcpp-sim")
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, Callable[[dict], bytes]] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, tuple[str, dict]] = {}  # topic -> type, QoS, in first use order
        self.counts: dict[str, int] = {}
        self.end_ns = 0

    def put(self, topic: str, msgtype: str, t: float, message: dict, qos: dict = _VOLATILE
            ) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = self._channel(topic, msgtype, qos)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        at = ns(t)
        self.end_ns = max(self.end_ns, at)
        self._mcap.add_message(channel, log_time=at, publish_time=at,
                               sequence=self.counts[topic], data=self._encoders[msgtype](message))

    def _channel(self, topic: str, msgtype: str, qos: dict) -> int:
        from mcap_ros2.writer import serialize_dynamic

        if msgtype not in self._schemas:
            text = msgs.definition(msgtype)
            self._schemas[msgtype] = self._mcap.register_schema(msgtype, "ros2msg", text.encode())
            self._encoders[msgtype] = serialize_dynamic(msgtype, text)[msgtype]
        self.topics[topic] = (msgtype, qos)
        return self._mcap.register_channel(
            topic, "cdr", self._schemas[msgtype],
            {"offered_qos_profiles": yaml.safe_dump([qos], sort_keys=False)})

    def finish(self) -> None:
        self._mcap.finish()


class _Bag:
    """Trace events, in order, as the bag's messages (module doc)."""

    def __init__(self, folder: RunFolder, writer: _Writer) -> None:
        g, config = folder.grid, folder.result["config"]
        self.grid, self.w = g, writer
        self.origin = tuple(config["grid"].get("origin") or (0.0, 0.0))
        self.start = folder.start
        self.replay = Replay()
        self.parts: dict[int, tuple[Motion, int]] = {}  # robot -> its part, the next step
        self.heading: dict[int, float] = {}
        self.next_clock = 0
        self.coverage = [-1 if (i, j) in g.blocked else 0
                         for j in range(g.ny) for i in range(g.nx)]
        self.since_grid = 0
        self.step = max(1, math.ceil(g.n_cells / GRID_COVER_STEPS))
        self.name = PartitionNamer(folder.algorithm)
        self.rank = {robot_id: k for k, robot_id in enumerate(sorted(self.start))}
        self.ownership = [-1 if v < 0 else 0 for v in self.coverage]
        self.title = f"{config['name']} - {folder.algorithm} - seed {config['seed']}"

    def begin(self, targets: int) -> None:
        blocked = [100 if v < 0 else 0 for v in self.coverage]
        self.w.put(MAP, msgs.OCCUPANCY_GRID, 0.0, self._grid(0.0, blocked), _LATCHED)
        self._coverage(0.0)
        self._ownership(0.0)
        self._log(0.0, msgs.INFO, start_line(self.title, self.grid.n_cells, targets,
                                             sorted(self.start)))
        for robot_id in sorted(self.start):
            self._pose(robot_id, 0.0, self.start[robot_id])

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
            self._log(t, msgs.INFO, f"{self.name(event)}: "
                      f"{sum(len(c) for c in event.get('cells', {}).values())} cells dealt")
        elif kind in TEAM_EVENTS:
            line = team_event_line(event, t)
            if line:
                self._log(t, msgs.WARN, line)

    def until(self, t: float) -> None:
        """Every pose along a part and every clock tick due by ``t``, in time order."""
        due: list[tuple[float, int, Any]] = []
        for robot_id, (m, k) in sorted(self.parts.items()):
            times, k = m.steps(k, POSE_STEP_S, t, inclusive=True)
            due += [(at, robot_id, m.position(at)) for at in times]
            if k is None:
                del self.parts[robot_id]
            else:
                self.parts[robot_id] = (m, k)
        while self.next_clock <= t:
            due.append((float(self.next_clock), -1, None))
            self.next_clock += 1
        for at, robot_id, p in sorted(due, key=lambda d: (d[0], d[1])):
            if robot_id < 0:
                self.w.put(CLOCK, msgs.CLOCK, at, {"clock": _stamp(at)})
            else:
                self._pose(robot_id, at, p)

    def end(self, t: float, summary: str) -> None:
        self.until(t)
        self.w.put(CLOCK, msgs.CLOCK, t, {"clock": _stamp(t)})
        self._coverage(t)
        self._log(t, msgs.INFO, summary)

    def _pose(self, robot_id: int, t: float, p: tuple[float, float]) -> None:
        yaw = self.heading.get(robot_id, 0.0)
        self.w.put(pose_topic(robot_id), msgs.POSE_STAMPED, t, {
            "header": {"stamp": _stamp(t), "frame_id": FRAME},
            "pose": {"position": {"x": self.origin[0] + p[0], "y": self.origin[1] + p[1],
                                  "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                     "w": math.cos(yaw / 2)}}})

    def _grid(self, t: float, data: list[int]) -> dict:
        g = self.grid
        return {"header": {"stamp": _stamp(t), "frame_id": FRAME},
                "info": {"map_load_time": _stamp(0.0), "resolution": g.cell, "width": g.nx,
                         "height": g.ny,
                         "origin": {"position": {"x": self.origin[0], "y": self.origin[1],
                                                 "z": 0.0},
                                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
                "data": data}

    def _coverage(self, t: float) -> None:
        self.since_grid = 0
        self.w.put(COVERAGE, msgs.OCCUPANCY_GRID, t, self._grid(t, list(self.coverage)))

    def _ownership(self, t: float) -> None:
        self.w.put(OWNERSHIP, msgs.OCCUPANCY_GRID, t, self._grid(t, list(self.ownership)))

    def _log(self, t: float, level: int, text: str) -> None:
        self.w.put(LOG, msgs.LOG, t, {"stamp": _stamp(t), "level": level, "name": NODE,
                                      "msg": text, "file": "", "function": "", "line": 0})


class _Plain(yaml.SafeDumper):
    """YAML without anchors (every topic's QoS written out, as rosbag2 writes it)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _metadata(w: _Writer, mcap_name: str) -> dict:
    """rosbag2's ``metadata.yaml`` (version 9) of what ``w`` wrote."""
    total = sum(w.counts.values())
    return {"rosbag2_bagfile_information": {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": w.end_ns},
        "starting_time": {"nanoseconds_since_epoch": 0},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": topic, "type": msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": [qos], "type_description_hash": ""},
             "message_count": w.counts[topic]}
            for topic, (msgtype, qos) in w.topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": 0},
                   "duration": {"nanoseconds": w.end_ns}, "message_count": total}],
        "custom_data": {"mdcpp.time": "simulated seconds since the run's start"},
        "ros_distro": "kilted",
    }}


def _check_replaceable(target: Path) -> None:
    """An earlier bag may be replaced; anything else there is the user's: an
    :class:`InputError`, before anything is written."""
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"{target}: not a bag's folder (a file or a link): move it away")
    if target.is_dir():
        other = sorted(p.name for p in target.iterdir()
                       if not (p.is_file() and any(p.match(f) for f in ROS2_BAG_FILES)))
        if other:
            raise InputError(f"{target}: holds more than a bag ({', '.join(other[:3])}"
                             f"{', ...' if len(other) > 3 else ''}): move it away")


def write_ros2_bag(run_dir: Path, say: Callable[[str], None] = warn_on_stderr) -> Path:
    """``mdcpp ros2-bag RUN_DIR``: ``RUN_DIR/ros2_bag/`` from the folder's records, made in
    ``ros2_bag.part/`` and renamed into place (an earlier bag is replaced); returns its path.
    ``say`` is told of the trace lines skipped, in one line."""
    require_writer("mdcpp ros2-bag")
    target, tmp = run_dir / ROS2_BAG, run_dir / f"{ROS2_BAG}.part"
    mcap_name = f"{ROS2_BAG}_0.mcap"
    with within_memory(run_dir):
        folder = read_run_folder(run_dir)
        _check_replaceable(target)
        try:
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir()
            with open(tmp / mcap_name, "wb") as stream:
                w = _Writer(stream)
                bag = _Bag(folder, w)
                bag.begin(len(folder.targets))
                for event in folder.events():
                    bag(event)
                bag.end(float(folder.result["end_time_s"]), summary_text(folder.result))
                w.finish()
            (tmp / "metadata.yaml").write_text(yaml.dump(_metadata(w, mcap_name),
                                                         Dumper=_Plain, sort_keys=False))
            if target.exists():
                shutil.rmtree(target)
            tmp.rename(target)
        except BaseException as e:  # nothing half-made is left: no ros2_bag.part
            shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(e, OSError):
                raise WriteError(f"cannot write {target}: {e.strerror or e}") from None
            raise
    warning = folder.warning()
    if warning:
        say(warning)
    return target
