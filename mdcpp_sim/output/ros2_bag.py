"""A run as a ROS 2 bag: ``mdcpp ros2-bag RUN_DIR`` writes ``RUN_DIR/ros2_bag/``.

The folder is a rosbag2 bag (``metadata.yaml`` and one MCAP file of CDR messages with their ROS 2
schemas) that ``ros2 bag play``, RViz 2 (through the play) and Foxglove's ROS 2 mode read: the
topics of ``mdcpp run --ros2`` (:mod:`mdcpp_sim.output.ros2_scene`, ``docs/ros2.md``), made from
the run folder's records. Timestamps are simulated time since the run's start, the bag's clock
starting at 0. The same records give the same bytes. Writing needs ``mcap-ros2-support`` (the
``ros2`` extra), not a ROS installation.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from mdcpp_sim.errors import InputError, WriteError
from mdcpp_sim.output import ros2_msgs as msgs
from mdcpp_sim.output.records import ROS2_BAG, ROS2_BAG_FILES
from mdcpp_sim.output.ros2_scene import Qos, Ros2Scene, SceneSetup
from mdcpp_sim.output.run_folder import read_run_folder, warn_on_stderr, within_memory
from mdcpp_sim.output.viz import ns, summary_text

_FOREVER = {"sec": 9223372036, "nsec": 854775807}  # rmw's infinite duration
MAX_BAG_TIME_S = 2.0**31
"""A bag's times are before this many seconds (a ROS 2 time's seconds are a 32-bit integer)."""


def bag_qos(qos: Qos) -> dict:
    """An offered QoS profile as rosbag2's ``metadata.yaml`` (version 9) writes it."""
    return {"history": "keep_last", "depth": qos.depth, "reliability": "reliable",
            "durability": "transient_local" if qos.latched else "volatile",
            "deadline": dict(_FOREVER), "lifespan": dict(_FOREVER),
            "liveliness": "automatic", "liveliness_lease_duration": dict(_FOREVER),
            "avoid_ros_namespace_conventions": False}


def require_writer(option: str) -> None:
    """Raise an :class:`InputError` naming ``option`` and the ``ros2`` extra if the ROS 2 MCAP
    writer is not installed."""
    try:
        import mcap_ros2.writer  # noqa: F401
    except ImportError:
        raise InputError(f"{option} needs mcap-ros2-support, which is not installed: install "
                         f"mdcpp-sim's ros2 extra (pip install -e '.[ros2]')") from None


class _Writer:
    """The MCAP file: one schema per message type, one channel per topic carrying its QoS as
    rosbag2 writes it, and what each topic has carried."""

    def __init__(self, stream: Any) -> None:
        from mcap.writer import CompressionType, Writer

        self._mcap = Writer(stream, compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library="mdcpp-sim")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, tuple[str, dict]] = {}  # topic -> type, QoS, in first use order
        self.counts: dict[str, int] = {}
        self.end_ns = 0

    def put(self, topic: str, msgtype: str, t: float, message: dict, qos: Qos) -> None:
        """One message (a :data:`~mdcpp_sim.output.ros2_scene.Sink`)."""
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = self._channel(topic, msgtype, bag_qos(qos))
        self.counts[topic] = self.counts.get(topic, 0) + 1
        at = ns(t)
        self.end_ns = max(self.end_ns, at)
        self._mcap.add_message(channel, log_time=at, publish_time=at,
                               sequence=self.counts[topic], data=msgs.encoder(msgtype)(message))

    def _channel(self, topic: str, msgtype: str, qos: dict) -> int:
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._mcap.register_schema(
                msgtype, "ros2msg", msgs.definition(msgtype).encode())
        self.topics[topic] = (msgtype, qos)
        return self._mcap.register_channel(
            topic, "cdr", self._schemas[msgtype],
            {"offered_qos_profiles": yaml.safe_dump([qos], sort_keys=False)})

    def finish(self) -> None:
        self._mcap.finish()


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


def _remove(path: Path) -> None:
    """Remove what is at ``path``, if anything: a folder's tree, or a file, link or FIFO itself
    (never opened, never followed)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.is_symlink() or path.exists():
        path.unlink()


def write_ros2_bag(run_dir: Path, say: Callable[[str], None] = warn_on_stderr) -> Path:
    """``mdcpp ros2-bag RUN_DIR``: ``RUN_DIR/ros2_bag/`` from the folder's records, made in
    ``ros2_bag.part/`` and renamed into place (an earlier bag is replaced); returns its path.
    ``say`` is told of the trace lines skipped, in one line."""
    require_writer("mdcpp ros2-bag")
    target, tmp = run_dir / ROS2_BAG, run_dir / f"{ROS2_BAG}.part"
    mcap_name = f"{ROS2_BAG}_0.mcap"
    with within_memory(run_dir):
        folder = read_run_folder(run_dir)
        if float(folder.result["end_time_s"]) >= MAX_BAG_TIME_S:
            raise InputError(f"{run_dir / 'result.json'}: end_time_s: a ROS 2 bag's times end "
                             f"before {MAX_BAG_TIME_S:.0f} s (builtin_interfaces/Time's seconds "
                             f"are 32-bit)")
        _check_replaceable(target)
        try:
            _remove(tmp)
            tmp.mkdir()
            with open(tmp / mcap_name, "wb") as stream:
                w = _Writer(stream)
                end = float(folder.result["end_time_s"])
                scene = Ros2Scene(SceneSetup.from_config(
                    folder.result["config"], folder.grid, folder.start, len(folder.targets)
                ).ticking_until(end), w.put)
                scene.begin()
                for event in folder.events():
                    scene(event)
                scene.end(end, summary_text(folder.result))
                w.finish()
            (tmp / "metadata.yaml").write_text(yaml.dump(_metadata(w, mcap_name),
                                                         Dumper=_Plain, sort_keys=False))
            if target.exists():
                shutil.rmtree(target)
            tmp.rename(target)
        except BaseException as e:  # nothing half-made is left: no ros2_bag.part
            try:
                _remove(tmp)
            except OSError:
                pass
            if isinstance(e, OSError):
                where = e.filename or target
                raise WriteError(f"cannot write {where}: {e.strerror or e}") from None
            raise
    warning = folder.warning()
    if warning:
        say(warning)
    return target
