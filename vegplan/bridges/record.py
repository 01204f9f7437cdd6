"""A mission recorded as MCAP with ROS 2 messages (CDR), for Foxglove and ``ros2 bag``.

:func:`record_mission` wraps a mission's event stream (:func:`vegplan.mission.iter_mission`),
passes every event through unchanged, and when the :class:`~vegplan.mission.Ended` event comes
writes the recording (before passing it on), in simulated time (``t_s`` of the mission, from 0 ns), in log-time
order, atomically (a temporary file in the same folder renamed into place: a mission that raises,
or a consumer that stops early, leaves no file).

Topics (frame ``map`` everywhere: the simulated pose is the ground truth, so there is no
``odom`` drift)::

    /map           nav_msgs/msg/OccupancyGrid       the costmap at the start and each time it changed
    /plan          nav_msgs/msg/Path                every (re)plan; an empty path when none was found
    /odom          nav_msgs/msg/Odometry            every control step (report.trajectory)
    /cmd_vel       geometry_msgs/msg/TwistStamped   every control step: the commanded speed
    /footprint     geometry_msgs/msg/PolygonStamped every control step: the Husky's 0.99 x 0.67 m box
    /measurements  std_msgs/msg/String              JSON, one per measurement
    /beliefs       std_msgs/msg/String              JSON, at 0 s and after each measurement

- ``/map``: ``data[row * width + col]`` is the costmap's cell ``(row, col)`` (row 0 at the
  bottom, as both conventions have it), ``info.origin`` its lower-left corner. Occupancy from
  costmap units as in :func:`vegplan.bridges.nav2.occupancy_from_cost`: 100 for lethal (254),
  else ``min(99, ceil(c * 100 / 254))``; no cell is unknown (-1).
- ``/plan``: the path the robot follows (from its pose to the goal), each pose heading along the
  next segment.
- ``/odom``: ``pose.pose`` the robot's pose (x, y, yaw as a quaternion about z);
  ``twist.twist.linear.x`` the *achieved* speed (m/s, the body's speed along its heading, what
  the slowdown is measured from), ``twist.twist.angular.z`` the yaw rate between control steps
  (rad/s); ``child_frame_id`` ``base_link``; covariances zero.
- ``/cmd_vel``: ``twist.linear.x`` the *commanded* speed (m/s), as Nav2's controller publishes
  it; ``twist.angular.z`` is 0 (the mission report does not keep the commanded turn rate).
- ``/measurements``: ``{"t_s", "obstacle", "id", "type", "true_slowdown", "measured_slowdown",
  "std", "samples", "blocked", "belief_before": {"mean", "std"}, "belief_after": {...},
  "changed_cells"}``: the report's measurement record (slowdowns in [0, 1], beliefs in costmap
  units).
- ``/beliefs``: ``{"t_s": ..., "beliefs": {type: {"mean": ..., "std": ...}}}`` (costmap units),
  every type's belief at that time.

The schemas are the ROS 2 message definitions (``ros2msg``, dependencies appended as ROS 2
tooling writes them); the file's profile is ``ros2``.
"""

from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Iterator

import numpy as np

from . import BridgeError
from .nav2 import occupancy_from_cost

if TYPE_CHECKING:
    from ..costs import GridCostField
    from ..mission import Event

__all__ = ["record_mission", "check_record_path", "MSGDEFS", "TOPICS"]

log = logging.getLogger(__name__)

_SEP = "=" * 80

_DEFS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/String": "string data\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Point32": "float32 x\nfloat32 y\nfloat32 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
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
}
_DEPS: dict[str, list[str]] = {
    "std_msgs/Header": ["builtin_interfaces/Time"],
    "geometry_msgs/Pose": ["geometry_msgs/Point", "geometry_msgs/Quaternion"],
    "geometry_msgs/PoseStamped": ["std_msgs/Header", "geometry_msgs/Pose"],
    "geometry_msgs/PoseWithCovariance": ["geometry_msgs/Pose"],
    "geometry_msgs/Twist": ["geometry_msgs/Vector3"],
    "geometry_msgs/TwistStamped": ["std_msgs/Header", "geometry_msgs/Twist"],
    "geometry_msgs/TwistWithCovariance": ["geometry_msgs/Twist"],
    "geometry_msgs/Polygon": ["geometry_msgs/Point32"],
    "geometry_msgs/PolygonStamped": ["std_msgs/Header", "geometry_msgs/Polygon"],
    "nav_msgs/MapMetaData": ["builtin_interfaces/Time", "geometry_msgs/Pose"],
    "nav_msgs/OccupancyGrid": ["std_msgs/Header", "nav_msgs/MapMetaData"],
    "nav_msgs/Path": ["std_msgs/Header", "geometry_msgs/PoseStamped"],
    "nav_msgs/Odometry": ["std_msgs/Header", "geometry_msgs/PoseWithCovariance", "geometry_msgs/TwistWithCovariance"],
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
    "/odom": "nav_msgs/msg/Odometry",
    "/cmd_vel": "geometry_msgs/msg/TwistStamped",
    "/footprint": "geometry_msgs/msg/PolygonStamped",
    "/measurements": "std_msgs/msg/String",
    "/beliefs": "std_msgs/msg/String",
}
"""Each recorded topic and its ROS 2 message type."""

MSGDEFS: dict[str, str] = {t: _msgdef(t.replace("/msg/", "/")) for t in sorted(set(TOPICS.values()))}
"""The schema text of each message type (``ros2msg`` encoding)."""

_FRAME = "map"
_ZERO36 = [0.0] * 36


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _header(t_s: float) -> dict[str, Any]:
    ns = _ns(t_s)
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": _FRAME}


def _quat(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def _pose(x: float, y: float, yaw: float) -> dict[str, Any]:
    return {"position": {"x": float(x), "y": float(y), "z": 0.0}, "orientation": _quat(float(yaw))}


def _grid(field: GridCostField, t_s: float) -> dict[str, Any]:
    rows, cols = field.shape
    return {
        "header": _header(t_s),
        "info": {"map_load_time": _header(t_s)["stamp"], "resolution": float(field.resolution), "width": cols,
                 "height": rows, "origin": _pose(field.origin[0], field.origin[1], 0.0)},
        "data": occupancy_from_cost(field.costs).ravel().tolist(),
    }


def _path(path: np.ndarray | None, t_s: float) -> dict[str, Any]:
    poses = []
    if path is not None and len(path):
        p = np.asarray(path, dtype=float)
        d = np.diff(p, axis=0)
        yaws = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
        yaws = np.append(yaws, yaws[-1] if len(yaws) else 0.0)
        poses = [{"header": _header(t_s), "pose": _pose(x, y, a)} for (x, y), a in zip(p, yaws)]
    return {"header": _header(t_s), "poses": poses}


def _json(obj: Any) -> dict[str, str]:
    return {"data": json.dumps(obj, sort_keys=True, allow_nan=True)}


def check_record_path(path: str | os.PathLike[str]) -> Path:
    """Validate a recording's file name before a mission runs: it ends in ``.mcap`` and its
    folder exists. Raises :class:`~vegplan.bridges.BridgeError` otherwise."""
    p = Path(path)
    if p.suffix.lower() != ".mcap":
        raise BridgeError(f"--record {path}: a recording is an MCAP file; give a file name ending in .mcap")
    folder = p.parent
    if not folder.is_dir():
        raise BridgeError(f"--record {path}: folder {folder} does not exist")
    if p.is_dir():
        raise BridgeError(f"--record {path}: is a folder")
    return p


def record_mission(events: Iterable[Event], path: str | os.PathLike[str]) -> Iterator[Event]:
    """Pass a mission's events through and write them to ``path`` as MCAP (see the module notes).

    Parameters
    ----------
    events : iterable of Event
        A mission's events, as :func:`vegplan.mission.iter_mission` yields them.
    path : path
        The ``.mcap`` file, written when the :class:`~vegplan.mission.Ended` event arrives
        (replaced atomically; nothing is written if the mission raises or ends without one).

    Returns
    -------
    iterator of Event
        The same events, unchanged. The path is checked at once (:func:`check_record_path`).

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
    return _record(events, target)


def _record(events: Iterable[Event], target: Path) -> Iterator[Event]:
    from ..mission import Ended, Planned

    msgs: list[tuple[int, int, str, dict[str, Any]]] = []  # (log time, order, topic, message)
    last_version: int | None = None
    last_field: Any = None

    def add(t_s: float, topic: str, msg: dict[str, Any]) -> None:
        msgs.append((_ns(t_s), len(msgs), topic, msg))

    for ev in events:
        if isinstance(ev, Planned):
            f = ev.field
            if f is not None and (f is not last_field or f.version != last_version):
                add(ev.t_s, "/map", _grid(f, ev.t_s))  # the live field: encoded now, it changes later
                last_field, last_version = f, f.version
            add(ev.t_s, "/plan", _path(ev.path, ev.t_s))
        elif isinstance(ev, Ended):
            cm = ev.costmap
            if cm is not None and (cm.field is not last_field or cm.field.version != last_version):
                add(ev.report.time_driven_s, "/map", _grid(cm.field, ev.report.time_driven_s))
            _add_report(ev.report, add)
            _write(target, msgs)  # before passing Ended on: a consumer may stop at it
            yield ev
            return
        yield ev
    log.warning("the mission's events ended without an Ended event: nothing recorded to %s", target)


def _add_report(report: Any, add: Any) -> None:
    from ..geometry.footprint import HUSKY

    tr = np.asarray(report.trajectory, dtype=float).reshape(-1, 6)
    yaw_rate = np.zeros(len(tr))
    if len(tr) > 1:
        dt = np.diff(tr[:, 0])
        dyaw = np.angle(np.exp(1j * np.diff(tr[:, 3])))
        yaw_rate[1:] = np.where(dt > 0, dyaw / np.where(dt > 0, dt, 1.0), 0.0)
    for k, (t, x, y, yaw, cmd, ach) in enumerate(tr):
        add(t, "/odom", {
            "header": _header(t), "child_frame_id": "base_link",
            "pose": {"pose": _pose(x, y, yaw), "covariance": _ZERO36},
            "twist": {"twist": {"linear": {"x": float(ach), "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": float(yaw_rate[k])}},
                      "covariance": _ZERO36},
        })
        add(t, "/cmd_vel", {"header": _header(t), "twist": {"linear": {"x": float(cmd), "y": 0.0, "z": 0.0},
                                                             "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}})
        corners = HUSKY.corners(float(x), float(y), float(yaw))
        add(t, "/footprint", {"header": _header(t), "polygon": {
            "points": [{"x": float(cx), "y": float(cy), "z": 0.0} for cx, cy in corners]}})
    for m in report.measurements:
        add(m["t_s"], "/measurements", _json(m))
    history = report.belief_history
    times = sorted({t for h in history.values() for (t, _, _) in h})
    for t in times:
        table = {}
        for name, h in history.items():
            past = [(mean, std) for (tt, mean, std) in h if tt <= t]
            if past:
                table[name] = {"mean": past[-1][0], "std": past[-1][1]}
        add(t, "/beliefs", _json({"t_s": t, "beliefs": table}))


def _write(target: Path, msgs: list[tuple[int, int, str, dict[str, Any]]]) -> None:
    from mcap_ros2.writer import Writer

    from .._io import atomic_write

    msgs.sort(key=lambda m: (m[0], m[1]))

    def write(fh) -> None:
        writer = Writer(fh)
        schemas = {name: writer.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        seq: dict[str, int] = {}
        for t_ns, _, topic, msg in msgs:
            seq[topic] = seq.get(topic, -1) + 1
            writer.write_message(topic, schemas[TOPICS[topic]], msg, log_time=t_ns, publish_time=t_ns,
                                 sequence=seq[topic])
        writer.finish()

    atomic_write(target, write)  # a temporary file renamed into place; an OSError names the target
    log.info("recorded %d messages to %s", len(msgs), target)
