"""The ROS 2 message definitions a ROS 2 bag of a run uses (``docs/ros2.md``), as the
concatenated ``.msg`` text ROS 2 tools store beside each schema (the type, then each type it
uses after a ``MSG:`` line), written out here so that writing a bag needs no ROS installation.
They are the standard definitions (kilted); ``tests/test_ros2_bag.py`` reads the bag with
``rosbags``' own copy of them."""

from __future__ import annotations

_RULE = "=" * 80

_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "nav_msgs/MapMetaData": ("builtin_interfaces/Time map_load_time\nfloat32 resolution\n"
                             "uint32 width\nuint32 height\ngeometry_msgs/Pose origin\n"),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock\n",
    "rcl_interfaces/Log": ("byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\n"
                           "byte FATAL=50\nbuiltin_interfaces/Time stamp\nuint8 level\n"
                           "string name\nstring msg\nstring file\nstring function\n"
                           "uint32 line\n"),
}
_USES = {
    "std_msgs/Header": ["builtin_interfaces/Time"],
    "geometry_msgs/Pose": ["geometry_msgs/Point", "geometry_msgs/Quaternion"],
    "geometry_msgs/PoseStamped": ["std_msgs/Header", "geometry_msgs/Pose"],
    "nav_msgs/MapMetaData": ["builtin_interfaces/Time", "geometry_msgs/Pose"],
    "nav_msgs/OccupancyGrid": ["std_msgs/Header", "nav_msgs/MapMetaData"],
    "rosgraph_msgs/Clock": ["builtin_interfaces/Time"],
    "rcl_interfaces/Log": ["builtin_interfaces/Time"],
}

CLOCK, LOG = "rosgraph_msgs/msg/Clock", "rcl_interfaces/msg/Log"
OCCUPANCY_GRID, POSE_STAMPED = "nav_msgs/msg/OccupancyGrid", "geometry_msgs/msg/PoseStamped"
INFO, WARN = 20, 30
"""``rcl_interfaces/Log`` levels."""


def _closure(name: str) -> list[str]:
    """``name``'s types, depth first, each once, in the order a ``.msg`` text lists them."""
    out: list[str] = []

    def visit(n: str) -> None:
        for used in _USES.get(n, []):
            if used not in out:
                out.append(used)
                visit(used)

    visit(name)
    return out


def definition(msgtype: str) -> str:
    """The concatenated definition of ``msgtype`` (``pkg/msg/Name``)."""
    pkg, _, name = msgtype.split("/")
    short = f"{pkg}/{name}"
    parts = [_DEFS[short]] + [f"{_RULE}\nMSG: {n}\n{_DEFS[n]}" for n in _closure(short)]
    return "".join(parts)
