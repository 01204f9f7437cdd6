"""Drives written as bags by rosbags' own writers (rosbag2 in sqlite3 and mcap storage, rosbag1),
independent of vegplan's recorder: the tests of ``vegplan learn`` and its benchmark read them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ZONE = (4.0, 8.0, -2.0, 2.0)  # the grass zone of SCENARIO: xmin, xmax, ymin, ymax (m)
HALF_LENGTH = 0.495  # half the Husky footprint's length (m): vegplan.geometry.footprint.HUSKY

SCENARIO = """\
name = "one_zone"
description = "A 24 m x 10 m strip with one grass zone from x = 4 to 8 m"
resolution = 0.1

[bounds]
xmin = -2.0
ymin = -5.0
xmax = 22.0
ymax = 5.0

[start]
x = 0.0
y = 0.0
yaw = 0.0

[goal]
x = 20.0
y = 0.0
yaw = 0.0

[types.grass]
prior_mean = 20.0
prior_std = 15.0
true_slowdown_mean = 0.4
true_slowdown_std = 0.0
color = "#8bc34a"

[types.rock]
prior_mean = 250.0
prior_std = 6.0
true_slowdown_mean = 1.0
true_slowdown_std = 0.0

[[obstacles]]
id = "grass-0"
type = "grass"
polygon = [[4.0, -2.0], [8.0, -2.0], [8.0, 2.0], [4.0, 2.0]]

[[obstacles]]
id = "rock-0"
type = "rock"
circle = { center = [15.0, 4.0], radius = 0.3 }
"""


@dataclass(frozen=True)
class Drive:
    """A drive as messages: odometry samples and commands (times in s on the bag's clock)."""

    odom_t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    cmd_t: np.ndarray
    cmd_v: np.ndarray
    cmd_w: np.ndarray


def straight_drive(odom_hz: float = 50.0, cmd_hz: float = 20.0, t0: float = 1_700_000_000.0,
                   speed: float = 1.0, inside: float = 0.6, y: float = 0.0, x0: float = 0.0, x1: float = 12.0,
                   yaw: float = 0.0) -> Drive:
    """Straight along ``y`` from ``x0`` to ``x1``, commanded ``speed``, achieving ``inside`` (m/s)
    while the footprint overlaps the zone (a drive whose slowdown is set by hand)."""
    dt = 1.0 / odom_hz
    ts, xs, vs = [], [], []
    x, t = x0, 0.0
    in_y = ZONE[2] - 0.35 < y < ZONE[3] + 0.35
    while x < x1:
        v = inside if in_y and ZONE[0] < x + HALF_LENGTH and x - HALF_LENGTH < ZONE[1] else speed
        ts.append(t)
        xs.append(x)
        vs.append(v)
        x += v * dt * math.cos(yaw)
        t += dt
    odom_t = t0 + np.asarray(ts)
    cmd_t = t0 + np.arange(0.0, t + 1.0 / cmd_hz, 1.0 / cmd_hz)
    n = len(ts)
    return Drive(odom_t, np.asarray(xs), np.full(n, y), np.full(n, yaw), np.asarray(vs), cmd_t,
                 np.full(len(cmd_t), speed), np.zeros(len(cmd_t)))


def _time(ts: Any, t_s: float) -> Any:
    ns = round(t_s * 1e9)
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ts: Any, t_s: float, frame: str, ros1: bool) -> Any:
    H = ts.types["std_msgs/msg/Header"]
    kw = {"seq": 0} if ros1 else {}
    return H(stamp=_time(ts, t_s), frame_id=frame, **kw)


def _odometry(ts: Any, t_s: float, x: float, y: float, yaw: float, v: float, ros1: bool) -> Any:
    T = ts.types
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=T["geometry_msgs/msg/Quaternion"](
                                           x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    twist = _twist(ts, v, 0.0)
    return T["nav_msgs/msg/Odometry"](
        header=_header(ts, t_s, "odom", ros1), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def _twist(ts: Any, v: float, w: float) -> Any:
    V = ts.types["geometry_msgs/msg/Vector3"]
    return ts.types["geometry_msgs/msg/Twist"](linear=V(x=v, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=w))


def _tf(ts: Any, t_s: float, parent: str, child: str, x: float, y: float, yaw: float, ros1: bool) -> Any:
    T = ts.types
    tr = T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                                          rotation=T["geometry_msgs/msg/Quaternion"](
                                              x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    st = T["geometry_msgs/msg/TransformStamped"](header=_header(ts, t_s, parent, ros1), child_frame_id=child,
                                                 transform=tr)
    return T["tf2_msgs/msg/TFMessage"](transforms=[st])


def write_bag(path: str | Path, drive: Drive, *, storage: str = "mcap", stamped: bool = False,
              cmd_topic: str = "/cmd_vel", odom_topic: str = "/odom", header_stamps: bool = True,
              map_to_odom: tuple[float, float, float] | None = None, extra: Sequence[tuple[str, str]] = (),
              fixes: tuple[Any, np.ndarray, np.ndarray, np.ndarray] | None = None, late_s: float = 0.0,
              jitter_s: float = 0.0) -> Path:
    """Write ``drive`` with rosbags' writer: ``storage`` ``sqlite3`` or ``mcap`` (rosbag2) or ``ros1``.

    ``stamped`` writes ``TwistStamped`` commands; ``header_stamps=False`` leaves every header
    stamp 0 (receive times only); ``map_to_odom`` adds ``/tf`` ``map -> odom`` at 1 Hz (x, y, yaw);
    ``fixes = (frame, t, x, y)`` adds ``/fix`` (NavSatFix) of the positions ``x, y`` (m, in the
    :class:`vegplan.maps.gis.LocalFrame` ``frame``) at times ``t``; ``late_s`` and ``jitter_s``
    delay the receive times (by ``late_s`` plus uniform noise up to ``jitter_s``) behind the stamps.
    """
    from rosbags.typesys import Stores, get_typestore

    ros1 = storage == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if "tf2_msgs/msg/TFMessage" not in ts.types:  # Noetic's store has no tf2_msgs
        from rosbags.typesys import get_types_from_msg

        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    path = Path(path)
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        writer: Any = W1(path)
        ser = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        writer = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP if storage == "mcap"
                        else StoragePlugin.SQLITE3)
        ser = ts.serialize_cdr
    cmd_type = "geometry_msgs/msg/TwistStamped" if stamped else "geometry_msgs/msg/Twist"
    msgs: list[tuple[float, str, Any, str]] = []
    for t, x, y, yaw, v in zip(drive.odom_t, drive.x, drive.y, drive.yaw, drive.v):
        hs = float(t) if header_stamps else 0.0
        msgs.append((float(t), odom_topic, _odometry(ts, hs, float(x), float(y), float(yaw), float(v), ros1),
                     "nav_msgs/msg/Odometry"))
    for t, v, w in zip(drive.cmd_t, drive.cmd_v, drive.cmd_w):
        tw = _twist(ts, float(v), float(w))
        if stamped:
            hs = float(t) if header_stamps else 0.0
            tw = ts.types[cmd_type](header=_header(ts, hs, "base_link", ros1), twist=tw)
        msgs.append((float(t), cmd_topic, tw, cmd_type))
    if map_to_odom is not None and len(drive.odom_t):
        for t in np.arange(drive.odom_t[0], drive.odom_t[-1] + 1.0, 1.0):
            msgs.append((float(t), "/tf", _tf(ts, float(t) if header_stamps else 0.0, "map", "odom", *map_to_odom, ros1),
                         "tf2_msgs/msg/TFMessage"))
    if fixes is not None:
        frame, ft, fx, fy = fixes
        lon, lat = frame.to_lonlat()(fx, fy)
        for t, lo, la in zip(ft, lon, lat):
            st = ts.types["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
            msgs.append((float(t), "/fix", ts.types["sensor_msgs/msg/NavSatFix"](
                header=_header(ts, float(t), "gps", ros1), status=st, latitude=float(la), longitude=float(lo),
                altitude=400.0, position_covariance=np.zeros(9), position_covariance_type=0),
                "sensor_msgs/msg/NavSatFix"))
    for topic, msgtype in extra:
        msgs.append((float(drive.odom_t[0]), topic, ts.types[msgtype](data="x"), msgtype))
    rng = np.random.default_rng(0)
    msgs = [(t + late_s + jitter_s * float(rng.random()), *rest) for t, *rest in msgs]
    msgs.sort(key=lambda m: m[0])
    with writer:
        conns: dict[str, Any] = {}
        for topic, msgtype in {(m[1], m[3]) for m in msgs}:
            conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
        for t, topic, msg, msgtype in msgs:
            writer.write(conns[topic], round(t * 1e9), ser(msg, msgtype))
    return path


GEO_SCENARIO = SCENARIO.replace('resolution = 0.1\n', 'resolution = 0.1\nvegetation_geojson = "veg.json"\n') + """
[frame]
kind = "local"
origin_lonlat = [8.6012, 47.4120]
"""
GEO_VEGETATION = ('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"type": "rock", '
                  '"id": "rock-1"}, "geometry": {"type": "Polygon", "coordinates": '
                  '[[[8.60144, 47.41195], [8.60158, 47.41195], [8.60158, 47.41196], [8.60144, 47.41196], '
                  '[8.60144, 47.41195]]]}}]}')  # a rock near (18.5, -3.5) m, in longitude and latitude
