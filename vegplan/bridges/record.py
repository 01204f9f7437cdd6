"""A mission recorded as MCAP with ROS 2 messages (CDR), for Foxglove, ``ros2 bag`` and rosbags.

:func:`record_mission` wraps a mission's event stream (:func:`vegplan.mission.iter_mission`) and
passes every event through unchanged. It writes, in simulated time (``t_s`` of the mission, from
0 ns):

- ``record_mission(events, "run.mcap")``: one MCAP file (profile ``ros2``);
- ``record_mission(events, "run/")`` (a name ending in ``/``, or an empty existing folder): a
  rosbag2 folder, ``run/run_0.mcap`` and ``run/metadata.yaml`` (rosbag2 metadata version 5, as
  ROS 2 Humble writes it), which ``ros2 bag play run/`` and ``rosbags`` open.

The output is streamed: each ``/map`` is encoded and written (compressed, in 1 MiB chunks) when
the costmap changes, so a recording never holds more than one map in memory. The messages that
come from the mission report (everything at the control rate) are written when the
:class:`~vegplan.mission.Ended` event arrives, before it is passed on; the file is then out of
log-time order, which MCAP allows (its chunk indexes carry each chunk's time range; readers sort).
Everything goes to a temporary file (or folder) beside the target that is renamed into place when
complete: a mission that raises, or a consumer that stops before ``Ended``, leaves no output and
the previous file untouched.

Frames, per REP-105: ``map`` (the scenario's frame, x east, y north, metres), ``odom`` (equal to
``map``: the simulated pose is the ground truth, so ``map -> odom`` is the identity) and
``base_link`` (the robot: the Husky's chassis, 0.14493 m above the ground point
``base_footprint``). One tree: ``map -> odom -> base_link`` on ``/tf``, and below ``base_link``
the robot model's joints on ``/tf_static``, each parent to child as the URDF has it.

Playback: every stamp is simulated time from 0 s, and ``/clock`` carries it, so the nodes that
read a replayed recording run with ``use_sim_time``.

Topics (QoS: reliable, keep-all, volatile; the latched ones transient-local, depth 1)::

    /map                nav_msgs/msg/OccupancyGrid         the costmap at the start and each change (latched)
    /plan               nav_msgs/msg/Path                  every (re)plan; an empty path when none was found
    /clock              rosgraph_msgs/msg/Clock            the simulated time: 0 s and every control step
    /tf                 tf2_msgs/msg/TFMessage             map -> odom, odom -> base_link, every control step
    /tf_static          tf2_msgs/msg/TFMessage             the URDF's joints under base_link (latched)
    /robot_description  std_msgs/msg/String                the Husky URDF, of primitives (latched)
    /odom               nav_msgs/msg/Odometry              every control step, in odom
    /cmd_vel            geometry_msgs/msg/TwistStamped     every control step: the commanded speed
    /footprint          geometry_msgs/msg/PolygonStamped   every control step: the Husky's 0.99 x 0.67 m box
    /obstacles          visualization_msgs/msg/MarkerArray every obstacle's outline, coloured by type (latched)
    /measured           visualization_msgs/msg/MarkerArray the instance measured, at each measurement
    /measurements       std_msgs/msg/String                JSON, one per measurement
    /beliefs            std_msgs/msg/String                JSON, at 0 s and after each measurement
    /fix                sensor_msgs/msg/NavSatFix          every control step, with a [frame]: lon/lat (WGS 84)
    /beliefs/TYPE/mean  std_msgs/msg/Float64               each type's belief mean (costmap units), same times
    /beliefs/TYPE/std   std_msgs/msg/Float64               its standard deviation (costmap units)
    /measurements/TYPE/measured_slowdown  std_msgs/msg/Float64   each measurement of the type, in [0, 1]
    /measurements/TYPE/true_slowdown      std_msgs/msg/Float64   the simulator's true slowdown there

(``TYPE`` is the obstacle type's name with characters other than letters, digits and ``_``
replaced by ``_``.) The ``Float64`` channels are what Foxglove's Plot panel charts
(``/beliefs/grass/mean.data``); the JSON strings carry the whole records.

- ``/map``: ``data[row * width + col]`` is the costmap's cell ``(row, col)`` (row 0 at the
  bottom, as both conventions have it), ``info.origin`` its lower-left corner. Occupancy as the
  Nav2 export writes it (:func:`vegplan.bridges.nav2.occupancy_from_cost`, ``lethal_above``
  250 by default): 100 from cost 250, else ``min(99, ceil(c * 100 / 254))``; no cell is unknown.
- ``/plan``: the path the robot follows (from its pose to the goal), each pose heading along the
  next segment; frame ``map``.
- ``/tf``: one message per control step with two transforms: ``map -> odom`` (identity) and
  ``odom -> base_link`` (x, y, 0.14493 m; yaw about z).
- ``/clock``: ``clock`` the simulated time, at 0 s and at every control step (the times of
  ``/tf``); nothing in the recording comes after its last tick.
- ``/robot_description``: the Husky of :func:`husky_urdf`, built of URDF primitives (a box
  chassis, four cylinder wheels, a thin top plate) with the dimensions of the collision model of
  ``pybullet_data``'s ``husky.urdf`` that the PyBullet simulator drives; it names no mesh and no
  file or package URI, so it shows on any machine. Its root link is ``base_link`` (as in
  Clearpath's Husky description) and ``base_footprint`` a fixed child 0.14493 m below.
- ``/tf_static``: at 0 s, every joint of the URDF at its zero position, parent to child exactly
  as the joint has it (``base_link -> base_footprint``, ``base_link -> front_left_wheel_link``,
  ...), so that a viewer which adds the URDF's joints itself (Foxglove's 3D panel, a
  ``robot_state_publisher``) builds the same tree, without a cycle.
- ``/odom``: ``header.frame_id`` ``odom``, ``child_frame_id`` ``base_link``; ``pose.pose`` the
  robot's pose (z 0, yaw as a quaternion about z); ``twist.twist.linear.x`` the *achieved*
  speed (m/s, the body's speed along its heading, what the slowdown is measured from),
  ``twist.twist.angular.z`` the yaw rate between control steps (rad/s); covariances zero.
- ``/cmd_vel``: ``twist.linear.x`` the *commanded* speed (m/s), as Nav2's controller publishes
  it, frame ``base_link``; ``twist.angular.z`` is 0 (the report does not keep the commanded turn).
- ``/obstacles``: one ``LINE_STRIP`` per obstacle (namespace the type, id the obstacle's index),
  in its type's colour (a hex ``color`` of the scenario, else a colour per common type name).
- ``/measured``: at each measurement, the instance measured, once: a filled ``TRIANGLE_LIST``
  (namespace ``measured``, id the obstacle's index) in its type's colour and a
  ``TEXT_VIEW_FACING`` label (namespace ``measured_label``, the same id) with its type and
  measured slowdown; both ``ADD`` with lifetime 0, so a viewer keeps them, and an instance
  measured again replaces its pair. Each array has unique (ns, id), and the topic grows by two
  markers a measurement. A viewer that starts playback part-way shows the instances measured
  from there on.
- ``/measurements``: ``{"t_s", "obstacle", "id", "type", "true_slowdown", "measured_slowdown",
  "std", "samples", "blocked", "belief_before": {"mean", "std"}, "belief_after": {...},
  "changed_cells"}``: the report's measurement record.
- ``/beliefs``: ``{"t_s": ..., "beliefs": {type: {"mean": ..., "std": ...}}}`` (costmap units).

Every channel carries the rosbag2 ``offered_qos_profiles`` metadata key (the YAML text
rosbag2 Humble writes), and the file an MCAP metadata record ``vegplan`` (scenario, seed,
planner, simulator, baseline, frame and its origin, time base). The schemas are the ROS 2 Humble
message definitions (``ros2msg``, dependencies appended as ROS 2 tooling writes them).
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import math
import os
import re
import shutil
import struct
import tempfile
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Callable, Iterable, Iterator

import numpy as np

from .._io import atomic_write, check_output_path
from ..errors import OutputFileError
from . import BridgeError
from ._cdr import pack_footprint, pack_navsatfix, pack_odom, pack_tf, stamp
from .nav2 import DEFAULT_LETHAL_ABOVE, occupancy_from_cost

if TYPE_CHECKING:
    from ..costs import GridCostField
    from ..maps.gis import LocalFrame
    from ..mission import Event

__all__ = ["CLOCK", "LATCHED", "MSGDEFS", "TOPICS", "RecordError", "check_record_path", "husky_urdf", "qos_profile",
           "record_mission"]

log = logging.getLogger(__name__)

_SEP = "=" * 80

_MARKER = """int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
builtin_interfaces/Duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string texture_resource
sensor_msgs/CompressedImage texture
UVCoordinate[] uv_coordinates
string text
string mesh_resource
MeshFile mesh_file
bool mesh_use_embedded_materials
"""

_DEFS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/String": "string data\n",
    "std_msgs/Float64": "float64 data\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Point32": "float32 x\nfloat32 y\nfloat32 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/TwistStamped": "std_msgs/Header header\nTwist twist\n",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Polygon": "Point32[] points\n",
    "geometry_msgs/PolygonStamped": "std_msgs/Header header\nPolygon polygon\n",
    "nav_msgs/MapMetaData": ("builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\n"
                             "uint32 height\ngeometry_msgs/Pose origin\n"),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    "nav_msgs/Odometry": ("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                          "geometry_msgs/TwistWithCovariance twist\n"),
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": _MARKER,
    "visualization_msgs/MarkerArray": "Marker[] markers\n",
    "sensor_msgs/NavSatStatus": ("int8 STATUS_NO_FIX=-1\nint8 STATUS_FIX=0\nint8 STATUS_SBAS_FIX=1\nint8 STATUS_GBAS_FIX=2\n"
                                 "int8 status\nuint16 SERVICE_GPS=1\nuint16 SERVICE_GLONASS=2\nuint16 SERVICE_COMPASS=4\n"
                                 "uint16 SERVICE_GALILEO=8\nuint16 service\n"),
    "sensor_msgs/NavSatFix": ("uint8 COVARIANCE_TYPE_UNKNOWN=0\nuint8 COVARIANCE_TYPE_APPROXIMATED=1\n"
                              "uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN=2\nuint8 COVARIANCE_TYPE_KNOWN=3\n"
                              "std_msgs/Header header\nNavSatStatus status\nfloat64 latitude\nfloat64 longitude\n"
                              "float64 altitude\nfloat64[9] position_covariance\nuint8 position_covariance_type\n"),
}
_DEPS: dict[str, list[str]] = {
    "std_msgs/Header": ["builtin_interfaces/Time"],
    "geometry_msgs/Pose": ["geometry_msgs/Point", "geometry_msgs/Quaternion"],
    "geometry_msgs/PoseStamped": ["std_msgs/Header", "geometry_msgs/Pose"],
    "geometry_msgs/PoseWithCovariance": ["geometry_msgs/Pose"],
    "geometry_msgs/Transform": ["geometry_msgs/Vector3", "geometry_msgs/Quaternion"],
    "geometry_msgs/TransformStamped": ["std_msgs/Header", "geometry_msgs/Transform"],
    "geometry_msgs/Twist": ["geometry_msgs/Vector3"],
    "geometry_msgs/TwistStamped": ["std_msgs/Header", "geometry_msgs/Twist"],
    "geometry_msgs/TwistWithCovariance": ["geometry_msgs/Twist"],
    "geometry_msgs/Polygon": ["geometry_msgs/Point32"],
    "geometry_msgs/PolygonStamped": ["std_msgs/Header", "geometry_msgs/Polygon"],
    "nav_msgs/MapMetaData": ["builtin_interfaces/Time", "geometry_msgs/Pose"],
    "nav_msgs/OccupancyGrid": ["std_msgs/Header", "nav_msgs/MapMetaData"],
    "nav_msgs/Path": ["std_msgs/Header", "geometry_msgs/PoseStamped"],
    "nav_msgs/Odometry": ["std_msgs/Header", "geometry_msgs/PoseWithCovariance", "geometry_msgs/TwistWithCovariance"],
    "tf2_msgs/TFMessage": ["geometry_msgs/TransformStamped"],
    "rosgraph_msgs/Clock": ["builtin_interfaces/Time"],
    "sensor_msgs/CompressedImage": ["std_msgs/Header"],
    "visualization_msgs/Marker": ["std_msgs/Header", "geometry_msgs/Pose", "geometry_msgs/Vector3",
                                  "std_msgs/ColorRGBA", "builtin_interfaces/Duration", "geometry_msgs/Point",
                                  "sensor_msgs/CompressedImage", "visualization_msgs/UVCoordinate",
                                  "visualization_msgs/MeshFile"],
    "visualization_msgs/MarkerArray": ["visualization_msgs/Marker"],
    "sensor_msgs/NavSatFix": ["std_msgs/Header", "sensor_msgs/NavSatStatus"],
}


def _msgdef(name: str) -> str:
    """The full ``ros2msg`` text of ``name``: its definition, then every dependency once."""
    order: list[str] = []

    def visit(n: str) -> None:
        for d in _DEPS.get(n, []):
            if d not in order:
                order.append(d)
                visit(d)

    visit(name)
    return _DEFS[name] + "".join(f"{_SEP}\nMSG: {d}\n{_DEFS[d]}" for d in order)


TOPICS: dict[str, str] = {
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/plan": "nav_msgs/msg/Path",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
    "/odom": "nav_msgs/msg/Odometry",
    "/cmd_vel": "geometry_msgs/msg/TwistStamped",
    "/footprint": "geometry_msgs/msg/PolygonStamped",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/measured": "visualization_msgs/msg/MarkerArray",
    "/measurements": "std_msgs/msg/String",
    "/beliefs": "std_msgs/msg/String",
    "/fix": "sensor_msgs/msg/NavSatFix",
}
"""Each fixed topic and its ROS 2 message type (the per-type ``Float64`` topics come on top;
``/fix`` only when the scenario has a ``[frame]``)."""

LATCHED = frozenset({"/map", "/tf_static", "/robot_description", "/obstacles"})
"""Topics offered transient-local (a late subscriber gets the last message), as ``map_server``,
``robot_state_publisher`` and ``static_transform_publisher`` offer theirs."""

_FLOAT64 = "std_msgs/msg/Float64"

CLOCK = ("/clock", "rosgraph_msgs/msg/Clock")
"""The recording's clock topic and type: the simulated time at every control step (not in
:data:`TOPICS`, which the live view advertises: a live client has the server's clock)."""

MSGDEFS: dict[str, str] = {t: _msgdef(t.replace("/msg/", "/"))
                           for t in sorted(set(TOPICS.values()) | {_FLOAT64, CLOCK[1]})}
"""The schema text of each message type (``ros2msg`` encoding)."""

_MAP, _ODOM, _BASE = "map", "odom", "base_link"
_BASE_Z = 0.14493  # husky.urdf: chassis_joint, base_footprint -> base_link
_ZERO36 = [0.0] * 36
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}

# ROS 2 Humble rmw enums, as rosbag2 Humble writes them into offered_qos_profiles
_RELIABLE, _TRANSIENT_LOCAL, _VOLATILE, _KEEP_LAST, _KEEP_ALL, _AUTOMATIC = 1, 1, 2, 1, 2, 1


def qos_profile(latched: bool) -> str:
    """The ``offered_qos_profiles`` text (YAML, rosbag2 Humble's integer enums) of a channel:
    reliable, and transient-local with depth 1 when ``latched``, else volatile, keep-all."""
    durability, history, depth = (_TRANSIENT_LOCAL, _KEEP_LAST, 1) if latched else (_VOLATILE, _KEEP_ALL, 0)
    zero = "{sec: 0, nsec: 0}"
    return (f"- history: {history}\n  depth: {depth}\n  reliability: {_RELIABLE}\n  durability: {durability}\n"
            f"  deadline: {zero}\n  lifespan: {zero}\n  liveliness: {_AUTOMATIC}\n"
            f"  liveliness_lease_duration: {zero}\n  avoid_ros_namespace_conventions: false")


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _stamp(t_s: float) -> dict[str, int]:
    ns = _ns(t_s)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(t_s: float, frame: str = _MAP) -> dict[str, Any]:
    return {"stamp": _stamp(t_s), "frame_id": frame}


def _quat(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def _quat_rpy(roll: float, pitch: float, yaw: float) -> dict[str, float]:
    cr, sr, cp, sp = math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return {"x": sr * cp * cy - cr * sp * sy, "y": cr * sp * cy + sr * cp * sy,
            "z": cr * cp * sy - sr * sp * cy, "w": cr * cp * cy + sr * sp * sy}


def _pose(x: float, y: float, yaw: float, z: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": float(x), "y": float(y), "z": float(z)}, "orientation": _quat(float(yaw))}


def _transform(t_s: float, parent: str, child: str, xyz: Iterable[float], q: dict[str, float]) -> dict[str, Any]:
    x, y, z = (float(v) for v in xyz)
    return {"header": _header(t_s, parent), "child_frame_id": child,
            "transform": {"translation": {"x": x, "y": y, "z": z}, "rotation": q}}


def _path_poses(path: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """A path's points ``(N, 2)`` (m) and the heading of each (rad): towards the next point, the
    last one keeping the one before."""
    if path is None or not len(path):
        return np.zeros((0, 2)), np.zeros(0)
    p = np.asarray(path, dtype=float)
    d = np.diff(p, axis=0)
    yaws = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
    return p, np.append(yaws, yaws[-1] if len(yaws) else 0.0)


def _path(path: np.ndarray | None, t_s: float) -> dict[str, Any]:
    p, yaws = _path_poses(path)
    poses = [{"header": _header(t_s), "pose": _pose(x, y, a)} for (x, y), a in zip(p, yaws)]
    return {"header": _header(t_s), "poses": poses}


def _path_bytes(path: np.ndarray | None, t_s: float) -> bytes:
    """:func:`_path` encoded at once (``_cdr.pack_path``: the same bytes, tested)."""
    from ._cdr import pack_path

    p, yaws = _path_poses(path)
    return pack_path(t_s, p[:, 0], p[:, 1], yaws)


def _clock_bytes(t_s: float) -> bytes:
    """``rosgraph_msgs/msg/Clock`` at ``t_s``, CDR (the encapsulation header, then ``sec``, ``nanosec``)."""
    return struct.pack("<4siI", b"\x00\x01\x00\x00", *stamp(t_s))


def _json(obj: Any) -> dict[str, str]:
    return {"data": json.dumps(obj, sort_keys=True, allow_nan=True)}


_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_HASHED = re.compile(r"_h[0-9a-f]{12}$")


def _topic_token(name: str) -> str:
    """A ROS topic name token for an obstacle type name: letters, digits and ``_``, starting
    with a letter, one per name (deterministic, never shared by two names).

    A name that is such a token already is its own token (``grass``, ``tall_grass``). Any other
    (``tall grass``, ``tall-grass``, ``1bush``, ``Grasß``) is sanitised and suffixed with
    ``_h`` and 12 hex digits of the SHA-256 of the name, so that two names that sanitise alike
    get two topics; a plain name that happens to end like such a suffix is hashed too, so that no
    plain name can take a hashed one's token.
    """
    text = str(name)
    if _TOKEN.match(text) and not _HASHED.search(text):
        return text
    tok = re.sub(r"[^A-Za-z0-9_]", "_", text)
    if not tok or not tok[0].isalpha():
        tok = "t_" + tok
    return f"{tok}_h{hashlib.sha256(text.encode('utf-8', 'surrogatepass')).hexdigest()[:12]}"


# -- the robot model -----------------------------------------------------------------------------
# The Husky as the simulator has it: pybullet_data's husky/husky.urdf (which vegplan.sim.bullet
# loads) collides as a box chassis and four cylinder wheels; these are its numbers (m, rad).
_CHASSIS_SIZE = (1.0074, 0.5709, 0.2675)  # the collision box, centred 0.12498 m above base_link
_CHASSIS_Z = 0.12498
_WHEEL_RADIUS, _WHEEL_WIDTH = 0.17775, 0.1143
_WHEEL_X, _WHEEL_Y, _WHEEL_Z = 0.256, 0.2854, 0.03282  # wheel joints from base_link
_IMU_XYZ, _IMU_RPY = (0.19, 0.0, 0.149), (0.0, -1.5708, 3.1416)
_PLATE_THICKNESS = 0.006
_COLOURS = {"dark_grey": "0.3 0.3 0.3 1.0", "black": "0.1 0.1 0.1 1.0", "yellow": "0.8 0.8 0.0 1.0"}

UrdfJoint = tuple[str, str, tuple[float, float, float], dict[str, float]]
"""A joint of the robot model: ``(parent link, child link, xyz (m), rotation quaternion)``."""


def _xyz(v: Iterable[float]) -> str:
    return " ".join(repr(float(c)) for c in v)


def _visual_and_collision(geometry: str, xyz: tuple[float, float, float], rpy: tuple[float, float, float],
                          material: str) -> str:
    origin = f'<origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>'
    return (f"    <visual>{origin}<geometry>{geometry}</geometry><material name=\"{material}\"/></visual>\n"
            f"    <collision>{origin}<geometry>{geometry}</geometry></collision>\n")


def _husky_parts() -> tuple[list[tuple[str, str]], list[tuple[str, str, str, tuple[float, float, float],
                                                               tuple[float, float, float]]]]:
    """The model's links ``(name, body XML)`` and joints ``(name, type, parent -> child as
    "parent child", xyz, rpy)``, rooted at ``base_link`` (the frame ``/tf`` moves)."""
    sx, sy, sz = _CHASSIS_SIZE
    plate_z = _CHASSIS_Z + sz / 2 + _PLATE_THICKNESS / 2
    links = [("base_link", _visual_and_collision(f'<box size="{_xyz(_CHASSIS_SIZE)}"/>', (0.0, 0.0, _CHASSIS_Z),
                                                 (0.0, 0.0, 0.0), "black")),
             ("base_footprint", ""), ("imu_link", ""),
             ("top_plate_link", (f'    <visual><origin xyz="0.0 0.0 {plate_z!r}" rpy="0.0 0.0 0.0"/><geometry>'
                                 f'<box size="{_xyz((sx, sy, _PLATE_THICKNESS))}"/></geometry>'
                                 f'<material name="yellow"/></visual>\n'))]
    joints = [("base_footprint_joint", "fixed", "base_link base_footprint", (0.0, 0.0, -_BASE_Z), (0.0, 0.0, 0.0)),
              ("imu_joint", "fixed", "base_link imu_link", _IMU_XYZ, _IMU_RPY),
              ("top_plate", "fixed", "base_link top_plate_link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]
    wheel = f'<cylinder radius="{_WHEEL_RADIUS!r}" length="{_WHEEL_WIDTH!r}"/>'
    for name, x, y in (("front_left", _WHEEL_X, _WHEEL_Y), ("front_right", _WHEEL_X, -_WHEEL_Y),
                       ("rear_left", -_WHEEL_X, _WHEEL_Y), ("rear_right", -_WHEEL_X, -_WHEEL_Y)):
        links.append((f"{name}_wheel_link", _visual_and_collision(wheel, (0.0, 0.0, 0.0), (1.570795, 0.0, 0.0),
                                                                  "dark_grey")))
        joints.append((f"{name}_wheel", "continuous", f"base_link {name}_wheel_link", (x, y, _WHEEL_Z),
                       (0.0, 0.0, 0.0)))
    return links, joints


def husky_urdf() -> tuple[str, list[UrdfJoint]]:
    """The robot model for ``/robot_description``: the simulated Husky built of URDF primitives
    (a box chassis, cylinder wheels, a thin top plate), so that it shows on any machine (no mesh,
    no file or package URI).

    Returns
    -------
    urdf : str
        The URDF text. Its root link is ``base_link`` (the frame ``/tf`` moves, as Clearpath's
        Husky description has it) and ``base_footprint`` its child on the ground, 0.14493 m below;
        the dimensions are those of the collision model of ``pybullet_data``'s ``husky.urdf``,
        which the PyBullet simulator drives.
    joints : list of (str, str, (float, float, float), dict)
        Every joint as ``(parent, child, xyz (m), quaternion)`` at its zero position, in the
        URDF's own direction (parent to child), as ``/tf_static`` publishes them.
    """
    links, joints = _husky_parts()
    parts = ['<?xml version="1.0"?>\n<robot name="husky">\n']
    parts += [f'  <material name="{n}"><color rgba="{c}"/></material>\n' for n, c in _COLOURS.items()]
    for name, body in links:
        parts.append(f'  <link name="{name}">\n{body}  </link>\n' if body else f'  <link name="{name}"/>\n')
    out: list[UrdfJoint] = []
    for name, kind, edge, xyz, rpy in joints:
        parent, child = edge.split()
        axis = '\n    <axis xyz="0 1 0"/>' if kind == "continuous" else ""
        parts.append(f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
                     f'    <child link="{child}"/>\n    <origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>{axis}\n'
                     f'  </joint>\n')
        out.append((parent, child, (float(xyz[0]), float(xyz[1]), float(xyz[2])), _quat_rpy(*rpy)))
    parts.append("</robot>\n")
    return "".join(parts), out


def _static_transforms() -> tuple[str, list[dict[str, Any]]]:
    """The URDF and ``/tf_static``'s transforms: every joint of it, parent to child as the URDF
    says (REP 105), so that a viewer that adds the URDF's joints itself (Foxglove, a
    ``robot_state_publisher``) builds the same tree."""
    text, joints = husky_urdf()
    return text, [_transform(0.0, parent, child, xyz, q) for parent, child, xyz, q in joints]


# -- markers ---------------------------------------------------------------------------------------

_PALETTE = {"grass": "#7cb342", "bush": "#558b2f", "hedge": "#33691e", "tree": "#6d4c41", "trunk": "#6d4c41",
            "rock": "#757575", "wall": "#212121"}
_CYCLE = ("#1f77b4", "#ff7f0e", "#9467bd", "#17becf", "#e377c2", "#bcbd22")


def _rgba(color: str | None, name: str, alpha: float) -> dict[str, float]:
    """A marker colour: the type's hex colour, else one for its name (a fixed cycle otherwise)."""
    h = color if isinstance(color, str) and re.fullmatch(r"#[0-9a-fA-F]{6}([0-9a-fA-F]{2})?", color) else None
    if h is None:
        h = _PALETTE.get(name.lower(), _CYCLE[sum(map(ord, name)) % len(_CYCLE)])
    return {"r": int(h[1:3], 16) / 255.0, "g": int(h[3:5], 16) / 255.0, "b": int(h[5:7], 16) / 255.0, "a": alpha}


def _marker(t_s: float, ns: str, mid: int, mtype: int, color: dict[str, float], *, points: list[Any] | None = None,
            scale: tuple[float, float, float] = (1.0, 1.0, 1.0), position: tuple[float, float, float] = (0, 0, 0),
            text: str = "") -> dict[str, Any]:
    return {"header": _header(t_s), "ns": ns, "id": int(mid), "type": mtype, "action": 0,
            "pose": {"position": dict(zip("xyz", map(float, position))), "orientation": dict(_IDENTITY)},
            "scale": dict(zip("xyz", map(float, scale))), "color": color,
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False, "points": points or [], "colors": [],
            "texture_resource": "", "texture": {"header": _header(0.0, ""), "format": "", "data": b""},
            "uv_coordinates": [], "text": text, "mesh_resource": "", "mesh_file": {"filename": "", "data": b""},
            "mesh_use_embedded_materials": False}


def _triangles(vertices: Any) -> list[dict[str, float]]:
    """Points of a triangle list covering the polygon (Delaunay triangles of its vertices whose
    centroid lies inside)."""
    from shapely.geometry import Polygon
    from shapely.ops import triangulate

    poly = Polygon(vertices)
    pts: list[dict[str, float]] = []
    for tri in triangulate(poly):
        if poly.contains(tri.centroid):
            pts += [{"x": float(x), "y": float(y), "z": 0.02} for x, y in list(tri.exterior.coords)[:3]]
    return pts


def _obstacle_markers(scenario: Any) -> dict[str, Any]:
    markers = []
    for i, o in enumerate(scenario.obstacles):
        t = scenario.types.get(o.type)
        ring = list(o.vertices) + [o.vertices[0]]
        markers.append(_marker(0.0, o.type, i, 4, _rgba(getattr(t, "color", None), o.type, 1.0), scale=(0.05, 0, 0),
                               points=[{"x": float(x), "y": float(y), "z": 0.01} for x, y in ring]))
    return {"markers": markers}


def _measured_markers(scenario: Any, measured: list[tuple[int, str, float]], t_s: float) -> dict[str, Any]:
    markers = []
    for idx, type_name, slowdown in measured:
        o = scenario.obstacles[idx]
        t = scenario.types.get(type_name)
        markers.append(_marker(t_s, "measured", idx, 11, _rgba(getattr(t, "color", None), type_name, 0.6),
                               points=_triangles(o.vertices)))
        cx, cy = np.mean(np.asarray(o.vertices, dtype=float), axis=0)
        markers.append(_marker(t_s, "measured_label", idx, 9, {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                               scale=(0, 0, 0.4), position=(cx, cy, 0.5), text=f"{type_name} {slowdown:.2f}"))
    return {"markers": markers}


# -- the writer ------------------------------------------------------------------------------------

class _Bag:
    """An MCAP stream of ROS 2 messages: schemas and channels registered on first use (each
    channel with its QoS metadata), messages encoded to CDR as they come, counts and time range
    kept for a rosbag2 ``metadata.yaml``."""

    def __init__(self, fh: IO[bytes]) -> None:
        from mcap.writer import CompressionType, Writer

        from .. import __version__

        self._w = Writer(fh, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        self._w.start(profile="ros2", library=f"vegplan {__version__}")
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, Callable[[Any], bytes]] = {}
        self.channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, type)
        self.counts: dict[str, int] = {}
        self.t_min: int | None = None
        self.t_max: int | None = None

    def _encoder(self, msgtype: str) -> Callable[[Any], bytes]:
        if msgtype not in self._encoders:
            from mcap_ros2._dynamic import serialize_dynamic

            self._encoders[msgtype] = serialize_dynamic(msgtype, MSGDEFS[msgtype])[msgtype]
        return self._encoders[msgtype]

    def _channel(self, topic: str, msgtype: str) -> int:
        if topic not in self.channels:
            if msgtype not in self._schemas:
                self._schemas[msgtype] = self._w.register_schema(msgtype, "ros2msg", MSGDEFS[msgtype].encode())
            cid = self._w.register_channel(topic, "cdr", self._schemas[msgtype],
                                           metadata={"offered_qos_profiles": qos_profile(topic in LATCHED)})
            self.channels[topic] = (cid, msgtype)
            self.counts[topic] = 0
        return self.channels[topic][0]

    def write(self, topic: str, t_s: float, msg: Any, msgtype: str | None = None) -> None:
        """Write one message (a dict, encoded with the type's schema, or CDR bytes) at ``t_s``."""
        msgtype = msgtype or TOPICS[topic]
        cid = self._channel(topic, msgtype)
        data = msg if isinstance(msg, (bytes, bytearray)) else self._encoder(msgtype)(msg)
        t = _ns(t_s)
        self._w.add_message(cid, log_time=t, publish_time=t, sequence=self.counts[topic], data=bytes(data))
        self.counts[topic] += 1
        self.t_min = t if self.t_min is None else min(self.t_min, t)
        self.t_max = t if self.t_max is None else max(self.t_max, t)

    def grid(self, field: GridCostField, t_s: float, lethal_above: float) -> None:
        """Write ``/map``: the header encoded by the schema, the occupancy appended as raw int8
        (the generic encoder would go through a Python list of every cell)."""
        rows, cols = field.shape
        head = self._encoder(TOPICS["/map"])({
            "header": _header(t_s),
            "info": {"map_load_time": _stamp(t_s), "resolution": float(field.resolution), "width": cols,
                     "height": rows, "origin": _pose(field.origin[0], field.origin[1], 0.0)},
            "data": [],
        })
        if head[-4:] != b"\0\0\0\0":  # pragma: no cover - the empty sequence's length comes last
            raise RuntimeError("unexpected CDR layout of nav_msgs/msg/OccupancyGrid")
        occ = occupancy_from_cost(field.costs, lethal_above)
        self.write("/map", t_s, b"".join((head[:-4], struct.pack("<I", occ.size), occ.tobytes())))

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, data)

    def finish(self) -> None:
        self._w.finish()  # type: ignore[no-untyped-call]


def _rosbag2_metadata(bag: _Bag, file_name: str) -> str:
    """rosbag2 ``metadata.yaml`` text, version 5 (ROS 2 Humble)."""
    import yaml

    start = bag.t_min or 0
    duration = (bag.t_max or 0) - start
    total = sum(bag.counts.values())
    info = {"rosbag2_bagfile_information": {
        "version": 5, "storage_identifier": "mcap", "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start}, "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": topic, "type": msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": qos_profile(topic in LATCHED)},
             "message_count": bag.counts[topic]}
            for topic, (_, msgtype) in bag.channels.items()],
        "compression_format": "", "compression_mode": "", "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
    }}
    return str(yaml.safe_dump(info, sort_keys=False, width=1000))


def _is_folder_target(path: str | os.PathLike[str]) -> bool:
    s = os.fspath(path)
    return s.endswith(("/", os.sep)) or Path(s).is_dir()


def check_record_path(path: str | os.PathLike[str]) -> Path:
    """Validate a recording's target before a mission runs: a ``.mcap`` file in an existing
    folder, or a rosbag2 folder (a name ending in ``/``, or an existing empty folder) whose
    parent exists. Raises :class:`~vegplan.bridges.BridgeError` otherwise."""
    p = Path(path)
    if _is_folder_target(path):
        if not p.parent.is_dir():
            raise BridgeError(f"--record {path}: folder {p.parent} does not exist")
        if p.exists() and (not p.is_dir() or any(p.iterdir())):
            raise BridgeError(f"--record {path}: a rosbag2 folder must be new or empty; {p} is not")
        if p.name in ("", ".", ".."):
            raise BridgeError(f"--record {path}: give the rosbag2 folder a name")
        return p
    if p.suffix.lower() != ".mcap":
        raise BridgeError(f"--record {path}: a recording is an MCAP file (a name ending in .mcap) "
                          f"or a rosbag2 folder (a name ending in /)")
    if not p.parent.is_dir():
        raise BridgeError(f"--record {path}: folder {p.parent} does not exist")
    check_output_path(p, "--record", folder=False, error=BridgeError)  # a FIFO, a device, a socket: refused
    return p


class RecordError(OutputFileError):
    """The recording could not be written (a full disk, a file size limit): raised by
    :func:`record_mission` in place of the :class:`~vegplan.mission.Ended` event, which the
    mission reached and which is kept in :attr:`ended` (so a caller loses no result). Nothing
    is left at the target, nor any temporary file."""

    ended: Any = None


def record_mission(events: Iterable[Event], path: str | os.PathLike[str], *,
                   lethal_above: float = DEFAULT_LETHAL_ABOVE, frame: LocalFrame | None = None) -> Iterator[Event]:
    """Pass a mission's events through and record them to ``path`` (see the module notes).

    Parameters
    ----------
    events : iterable of Event
        A mission's events, as :func:`vegplan.mission.iter_mission` yields them.
    path : path
        A ``.mcap`` file, or a rosbag2 folder (a name ending in ``/``, or an existing empty
        folder). Complete when the :class:`~vegplan.mission.Ended` event is passed on; nothing is
        left if the mission raises or the consumer stops before.
    lethal_above : float
        ``/map`` occupancy is 100 from this cost (costmap units), as in the Nav2 export.
    frame : LocalFrame, optional
        The scenario's ``[frame]`` (:func:`vegplan.bridges.geojson.scenario_frame`): adds
        ``/fix`` (``sensor_msgs/msg/NavSatFix``, the robot's longitude and latitude at every
        control step) for Foxglove's Map panel, and the frame to the metadata record.

    Returns
    -------
    iterator of Event
        The same events, unchanged. The path is checked at once (:func:`check_record_path`).

    Raises
    ------
    RecordError
        When the output cannot be written, mid-mission or at the end: the recording is dropped
        at once (its temporary file removed), the events keep flowing, and the error is raised
        when ``Ended`` arrives, carrying it.

    Examples
    --------
    >>> from vegplan.mission import MissionConfig, iter_mission
    >>> import tempfile, os
    >>> out = os.path.join(tempfile.mkdtemp(), "run.mcap")
    >>> events = list(record_mission(iter_mission(MissionConfig("boxed_in", simulator="kinematic")), out))
    >>> os.path.getsize(out) > 0
    True
    """
    target = check_record_path(path)
    occupancy_from_cost(0.0, lethal_above)  # a bad threshold fails now, not at the first map
    return _record(events, target, _is_folder_target(path), float(lethal_above), frame)


def _failure(e: OSError, target: Path) -> RecordError:
    return RecordError(e.errno, e.strerror or str(e), str(target))


def _record(events: Iterable[Event], target: Path, folder: bool, lethal_above: float,
            frame: LocalFrame | None) -> Iterator[Event]:
    from ..mission import Ended, Measured, Planned

    real = Path(os.path.realpath(target))  # through a symbolic link (to a folder, to a file): the link stays
    parent = real.parent  # the temporary beside what it replaces: one file system, one rename
    try:
        if folder:
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
            mcap_path = tmp / f"{target.name}_0.mcap"
        else:
            fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
            os.close(fd)
            tmp = mcap_path = Path(name)
        fh = open(mcap_path, "wb")
    except OSError as e:
        raise OutputFileError(e.errno, e.strerror or str(e), str(target)) from e
    done = False
    failed: RecordError | None = None

    def drop(e: OSError) -> None:
        """Give the recording up after a write failure: free its space now, report at the end."""
        nonlocal failed
        failed = e if isinstance(e, RecordError) else _failure(e, target)
        log.info("recording to %s failed (%s): the mission goes on unrecorded", target, e.strerror or e)
        try:
            fh.close()
        except OSError:
            pass
        if folder:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)

    try:
        bag = _Bag(fh)
        urdf, statics = _static_transforms()
        try:
            bag.write("/robot_description", 0.0, {"data": urdf})
            bag.write("/tf_static", 0.0, {"transforms": statics})
        except OSError as e:
            drop(e)
        last_version: int | None = None
        last_field: Any = None
        measured: list[tuple[float, int, str, float]] = []
        for ev in events:
            if isinstance(ev, Planned):
                if failed is None:
                    try:
                        f = ev.field
                        if f is not None and (f is not last_field or f.version != last_version):
                            bag.grid(f, ev.t_s, lethal_above)  # the live field: encoded now, it changes later
                            last_field, last_version = f, f.version
                        bag.write("/plan", ev.t_s, _path(ev.path, ev.t_s))
                    except OSError as e:
                        drop(e)
            elif isinstance(ev, Measured):
                measured.append((ev.t_s, int(ev.measurement.obstacle), ev.type, float(ev.measurement.slowdown)))
            elif isinstance(ev, Ended):
                if failed is None:
                    try:
                        _finish(bag, fh, ev, tmp, mcap_path, (target, real), folder, lethal_above, last_field,
                                last_version, measured, frame)
                    except OSError as e:
                        drop(e)
                if failed is not None:
                    done = True  # dropped: nothing left to clean
                    failed.ended = ev
                    raise failed
                done = True
                log.info("recorded %d messages to %s", sum(bag.counts.values()), target)
                yield ev  # after the output is complete: a consumer may stop at Ended
                return
            yield ev
        log.warning("the mission's events ended without an Ended event: nothing recorded to %s", target)
    finally:
        if not done and failed is None:
            fh.close()
            if folder:
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)


def _finish(bag: _Bag, fh: IO[bytes], ev: Any, tmp: Path, mcap_path: Path, targets: tuple[Path, Path], folder: bool,
            lethal_above: float, last_field: Any, last_version: int | None,
            measured: list[tuple[float, int, str, float]], frame: LocalFrame | None) -> None:
    """Write what the report holds, close the MCAP and rename it (or its folder) into place:
    ``targets`` is the path given and what it resolves to (through symbolic links)."""
    target, real = targets
    cm = ev.costmap
    t_end = ev.report.time_driven_s
    if cm is not None and (cm.field is not last_field or cm.field.version != last_version):
        bag.grid(cm.field, t_end, lethal_above)
    scenario = getattr(cm, "scenario", None)
    _add_report(bag, ev.report, scenario, measured, frame)
    _add_map_learning(bag, ev.report, scenario, t_end)
    bag.metadata("vegplan", _metadata(ev.report, scenario, cm, lethal_above, frame))
    bag.finish()
    fh.flush()
    os.fsync(fh.fileno())
    fh.close()
    if folder:
        text = _rosbag2_metadata(bag, mcap_path.name).encode("utf-8")
        try:
            atomic_write(tmp / "metadata.yaml", lambda out: out.write(text))
        except OutputFileError as e:
            raise _failure(e, target) from e
        os.chmod(tmp, 0o777 & ~_umask())
        if real.is_dir():
            real.rmdir()  # an empty folder given as the target (a full one was refused at the start)
    else:
        os.chmod(tmp, 0o666 & ~_umask())
        if real.exists() and not real.is_file():  # became a FIFO or a device meanwhile: never replaced
            raise OutputFileError(errno.EEXIST, "it is not a regular file, and vegplan replaces only regular files",
                                  str(target))
    os.replace(tmp, real)


MAP_LEARNING = ("/map_learning", "visualization_msgs/msg/MarkerArray")
"""Where the map was wrong, as learnt (written once, at the end, when anything was): the learnt
resistance cells (``ns`` ``resistance``: a flat cube per cell, its cost in costmap units as the
colour's opacity and in ``text``) and the instances learnt apart from their type (``ns``
``apart``: the polygon outlined in red; ``apart_label``: its type and learnt cost)."""


def _map_learning_markers(report: Any, scenario: Any, t_s: float) -> dict[str, Any] | None:
    """The markers of :data:`MAP_LEARNING` from the report's beliefs' ``site``, or None."""
    site = getattr(getattr(report, "beliefs", None), "site", None) or {}
    markers = []
    res = site.get("resistance")
    if res is not None:
        c, (ox, oy) = float(res["cell_m"]), res["origin"]
        for k, (i, j, cost, _n) in enumerate(res["cells"]):
            if cost < float(res["min_cost"]):
                continue
            m = _marker(t_s, "resistance", k, 1, {"r": 1.0, "g": 0.44, "b": 0.0, "a": 0.2 + 0.7 * min(cost, 254.0) / 254},
                        scale=(c, c, 0.05), position=(ox + (i + 0.5) * c, oy + (j + 0.5) * c, 0.03),
                        text=f"{cost:.0f}")
            markers.append(m)
    ids = {o.id: (n, o) for n, o in enumerate(getattr(scenario, "obstacles", ()))}
    for oid, a in (site.get("apart") or {}).items():
        if oid not in ids:
            continue
        n, o = ids[oid]
        ring = list(o.vertices) + [o.vertices[0]]
        markers.append(_marker(t_s, "apart", n, 4, {"r": 0.84, "g": 0.0, "b": 0.0, "a": 1.0}, scale=(0.1, 0, 0),
                               points=[{"x": float(x), "y": float(y), "z": 0.05} for x, y in ring]))
        cx, cy = np.mean(np.asarray(o.vertices, dtype=float), axis=0)
        markers.append(_marker(t_s, "apart_label", n, 9, {"r": 1.0, "g": 0.3, "b": 0.3, "a": 1.0}, scale=(0, 0, 0.4),
                               position=(cx, cy, 0.6), text=f"mapped {a['type']}, learnt {a['cost']:.0f}"))
    return {"markers": markers} if markers else None


def _add_map_learning(bag: _Bag, report: Any, scenario: Any, t_s: float) -> None:
    msg = _map_learning_markers(report, scenario, t_s)
    if msg is not None:
        bag.write(MAP_LEARNING[0], t_s, msg, MAP_LEARNING[1])


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _metadata(report: Any, scenario: Any, cm: Any, lethal_above: float, frame: LocalFrame | None) -> dict[str, str]:
    from .. import __version__

    out = {"scenario": str(report.scenario), "seed": str(report.seed), "planner": str(report.planner),
           "simulator": str(report.simulator), "baseline": str(report.baseline), "frame": _MAP,
           "time": "simulated seconds of the mission from 0 ns", "vegplan_version": __version__,
           "occupancy_lethal_above": repr(lethal_above)}
    if cm is not None:
        ox, oy = cm.field.origin
        out["map_origin_xy_m"] = f"{float(ox)!r} {float(oy)!r}"
        out["map_resolution_m"] = repr(float(cm.field.resolution))
    if frame is not None:  # the scenario's [frame]: where map's (0, 0) is on the Earth
        out["frame_kind"] = frame.kind
        if frame.origin_lonlat is not None:
            out["frame_origin_lonlat"] = f"{frame.origin_lonlat[0]!r} {frame.origin_lonlat[1]!r}"
        if frame.zone is not None:
            out["frame_utm_zone"] = frame.zone
    return out


def _add_report(bag: _Bag, report: Any, scenario: Any, measured: list[tuple[float, int, str, float]],
                frame: LocalFrame | None = None) -> None:
    from ..geometry.footprint import HUSKY

    tr = np.asarray(report.trajectory, dtype=float).reshape(-1, 6)
    yaw_rate = np.zeros(len(tr))
    if len(tr) > 1:
        dt = np.diff(tr[:, 0])
        dyaw = np.angle(np.exp(1j * np.diff(tr[:, 3])))
        yaw_rate[1:] = np.where(dt > 0, dyaw / np.where(dt > 0, dt, 1.0), 0.0)
    for t in np.unique(np.append(tr[:, 0], 0.0)):  # from 0 s, every control step
        bag.write(CLOCK[0], float(t), _clock_bytes(float(t)), CLOCK[1])
    for k, (t, x, y, yaw, cmd, ach) in enumerate(tr):
        t, yaw = float(t), float(yaw)
        bag.write("/tf", t, pack_tf(t, float(x), float(y), _BASE_Z, yaw))
        bag.write("/odom", t, pack_odom(t, float(x), float(y), yaw, float(ach), float(yaw_rate[k])))
        bag.write("/cmd_vel", t, {"header": _header(t, _BASE),
                                  "twist": {"linear": {"x": float(cmd), "y": 0.0, "z": 0.0},
                                            "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}})
        bag.write("/footprint", t, pack_footprint(t, HUSKY.corners(float(x), float(y), yaw)))
    if frame is not None and len(tr):
        lons, lats = frame.to_lonlat()(tr[:, 1], tr[:, 2])
        for t, lon, lat in zip(tr[:, 0], lons, lats):
            bag.write("/fix", float(t), pack_navsatfix(float(t), float(lon), float(lat)))
    if scenario is not None:
        bag.write("/obstacles", 0.0, _obstacle_markers(scenario))
        for t, idx, type_name, slowdown in measured:  # the instance measured, once: ADD replaces its (ns, id)
            bag.write("/measured", t, _measured_markers(scenario, [(idx, type_name, slowdown)], t))
    for m in report.measurements:
        bag.write("/measurements", m["t_s"], _json(m))
        tok = _topic_token(m["type"])
        for key in ("measured_slowdown", "true_slowdown"):
            bag.write(f"/measurements/{tok}/{key}", m["t_s"], {"data": float(m[key])}, _FLOAT64)
    history = report.belief_history
    times = sorted({t for h in history.values() for (t, _, _) in h})
    for t in times:
        table = {}
        for name, h in history.items():
            past = [(mean, std) for (tt, mean, std) in h if tt <= t]
            if past:
                table[name] = {"mean": past[-1][0], "std": past[-1][1]}
        bag.write("/beliefs", t, _json({"t_s": t, "beliefs": table}))
        for name, b in table.items():
            tok = _topic_token(name)
            bag.write(f"/beliefs/{tok}/mean", t, {"data": float(b["mean"])}, _FLOAT64)
            bag.write(f"/beliefs/{tok}/std", t, {"data": float(b["std"])}, _FLOAT64)
