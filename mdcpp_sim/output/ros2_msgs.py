"""The ROS 2 message definitions the ROS 2 topics of a run use (``docs/ros2.md``), as the
concatenated ``.msg`` text ROS 2 tools store beside each schema (the type, then each type it
uses after a ``MSG:`` line), written out here so that writing a bag needs no ROS installation;
and their CDR encoders (:func:`encoder`), for the bag and for ``--ros2`` alike. They are the
standard definitions (kilted); the tests decode both with ``rosbags``' own copy of them."""

from __future__ import annotations

import functools
from collections.abc import Callable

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
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
        "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
        "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
        "int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n"
        "std_msgs/ColorRGBA[] colors\nstring texture_resource\n"
        "sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\n"
        "string mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n"),
    "visualization_msgs/MarkerArray": "Marker[] markers\n",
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
    "nav_msgs/Path": ["std_msgs/Header", "geometry_msgs/PoseStamped"],
    "sensor_msgs/CompressedImage": ["std_msgs/Header"],
    "visualization_msgs/Marker": [
        "std_msgs/Header", "geometry_msgs/Pose", "geometry_msgs/Vector3", "std_msgs/ColorRGBA",
        "builtin_interfaces/Duration", "geometry_msgs/Point", "sensor_msgs/CompressedImage",
        "visualization_msgs/UVCoordinate", "visualization_msgs/MeshFile"],
    "visualization_msgs/MarkerArray": ["visualization_msgs/Marker"],
}

CLOCK, LOG = "rosgraph_msgs/msg/Clock", "rcl_interfaces/msg/Log"
OCCUPANCY_GRID, POSE_STAMPED = "nav_msgs/msg/OccupancyGrid", "geometry_msgs/msg/PoseStamped"
PATH, MARKER_ARRAY = "nav_msgs/msg/Path", "visualization_msgs/msg/MarkerArray"
INFO, WARN = 20, 30
"""``rcl_interfaces/Log`` levels."""
MARKER_ADD = 0
MARKER_LINE_LIST, MARKER_CUBE_LIST, MARKER_SPHERE_LIST = 5, 6, 7
"""``visualization_msgs/Marker``'s action and the types the markers use."""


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


@functools.cache
def encoder(msgtype: str) -> Callable[[dict], bytes]:
    """What turns a ``msgtype`` message (a dict of its fields) into its CDR bytes, as rmw
    serialises it (the encapsulation header first): what a bag stores and ``--ros2``
    publishes."""
    from mcap_ros2.writer import serialize_dynamic

    return serialize_dynamic(msgtype, definition(msgtype))[msgtype]
