"""Learning vegetation costs from a robot's own bags (``vegplan learn``).

:func:`learn_from_bags` reads recorded drives (rosbag2 folders in sqlite3 or mcap storage, single
``.mcap`` files, ROS 1 ``.bag`` files; through ``rosbags``) and feeds what they hold, as
:class:`~vegplan.sim.base.Proprioception` samples, to the mission's own learning core
(:class:`~vegplan.mission.core.LearningCore`): the same slowdown meter, contact sensing and
learner as a mission. :func:`read_bag` reads one bag into a :class:`BagTrack` of samples.

What is read
------------
- **Commands**: ``geometry_msgs/Twist`` or ``TwistStamped`` on ``cmd_topic`` (``/cmd_vel``):
  ``linear.x`` the commanded speed (m/s), ``angular.z`` the commanded turn rate (rad/s).
- **Odometry**: ``nav_msgs/Odometry`` on ``odom_topic`` (``/odom``): the pose in the odometry
  frame, and ``twist.twist.linear.x`` the achieved body speed (m/s; there are no wheel encoders in
  the message, so the wheel speed is taken as the body speed).
- **Pose** (``pose``): ``"tf"`` composes ``map_frame -> odom`` (the odometry's ``header.frame_id``)
  from ``/tf`` and ``/tf_static``, latest at each sample, with the odometry's pose; ``"odom"``
  takes the odometry frame as the map frame; ``"fix"`` takes the position from
  ``sensor_msgs/NavSatFix`` on ``/fix`` projected with the scenario's ``[frame]``
  (:class:`vegplan.maps.gis.LocalFrame`), interpolated at the odometry's stamps, and the heading
  from the odometry turned by the mean angle between the odometry's and the fixes' directions of
  travel; ``"auto"`` (default) is ``"tf"`` where the bag has ``map_frame -> odom``, else ``"odom"``.
  Which one was used is in :attr:`BagTrack.pose_source`.

Sampling
--------
- One sample per odometry message, at its stamp, with the latest command at or before it; a
  command older than ``cmd_timeout_s`` counts as zero (the robot's own ``cmd_vel`` timeout).
- Stamps: the messages' header stamps when every odometry message and every command
  (``TwistStamped``) has one set (non-zero; the first may be 0, as simulated time starts there),
  else the receive times of both (plain ``Twist`` has no header): one clock, never a mix. Which one was used is in :attr:`BagTrack.stamps`.
- Times are relative to the bag's first sample (the clock may start anywhere). Messages out of
  order are sorted; a repeated stamp is dropped.
- A gap (no odometry for more than ``gap_s``) ends the meter's contact: what was felt before it
  counts, nothing is bridged across it, and the command's steadiness restarts after it.
- Stops, reversing and turns on the spot give no samples: the meter takes samples only while
  the command is steady, at least ``min_command_mps`` forward and not turning
  (:class:`~vegplan.mission.proprioception.SlowdownMeter`).

Several bags are one campaign: learnt in the order of their first sample, each as one mission
(a fresh meter, so that an obstacle driven through again is measured again) started from the
beliefs the bags before it left, as ``vegplan run --beliefs FILE`` missions one after another
(bag ``k`` seeds the learner's draws with ``seed + k``). A bag whose clock starts before the previous one ended (bags recorded on
simulated time all start at 0) follows it after a gap.
"""

from __future__ import annotations

import logging
import math
import os
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..beliefs import Belief, BeliefDB
from ..errors import BridgeError
from ..scenario import Scenario

__all__ = [
    "DEFAULT_CMD_TOPIC",
    "DEFAULT_FIX_TOPIC",
    "DEFAULT_ODOM_TOPIC",
    "DEFAULT_TF_TOPIC",
    "POSE_SOURCES",
    "BagLearning",
    "BagTrack",
    "LearntMeasurement",
    "learn_from_bags",
    "read_bag",
]

log = logging.getLogger(__name__)

DEFAULT_CMD_TOPIC = "/cmd_vel"
DEFAULT_ODOM_TOPIC = "/odom"
DEFAULT_TF_TOPIC = "/tf"
DEFAULT_FIX_TOPIC = "/fix"
POSE_SOURCES = ("auto", "tf", "odom", "fix")
"""The values of ``pose``: where a sample's pose comes from (see the module notes)."""

_CMD_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
_ODOM_TYPES = ("nav_msgs/msg/Odometry",)
_TF_TYPES = ("tf2_msgs/msg/TFMessage",)
_FIX_TYPES = ("sensor_msgs/msg/NavSatFix",)
_GAP_RESET_S = 1e-3  # how long before the first sample after a gap its reset sample lies (s)


# -- values -------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)  # holds arrays
class BagTrack:
    """One bag read into samples (arrays of one length, one entry per odometry message used).

    Attributes
    ----------
    path : str
        The bag.
    start_s : float
        Its first sample's time on the bag's own clock (s).
    t_s : numpy.ndarray
        Sample times (s) from the first sample.
    x, y, yaw : numpy.ndarray
        The pose in the scenario's frame (m, rad).
    commanded_mps, commanded_radps : numpy.ndarray
        The command in force (m/s, rad/s; zero once older than the timeout).
    achieved_mps : numpy.ndarray
        Body speed along the heading from odometry (m/s).
    segment : numpy.ndarray
        Index of the gap-free stretch each sample belongs to (``int64``; a new one after every gap).
    pose_source : str
        ``"tf"`` (``map -> odom`` composed with the odometry), ``"odom"`` (the odometry frame as
        the map frame) or ``"fix"``.
    stamps : str
        ``"header"`` (the messages' header stamps) or ``"receive"`` (receive times).
    topics : tuple of (str, str)
        Every topic of the bag with its message type.
    """

    path: str
    start_s: float
    t_s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    commanded_mps: np.ndarray
    commanded_radps: np.ndarray
    achieved_mps: np.ndarray
    segment: np.ndarray
    pose_source: str
    stamps: str
    topics: tuple[tuple[str, str], ...] = ()

    @property
    def duration_s(self) -> float:
        """Time (s) from the first sample to the last."""
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0

    @property
    def gaps(self) -> int:
        """Number of gaps in the odometry."""
        return int(self.segment[-1]) if len(self.segment) else 0

    def __len__(self) -> int:
        return len(self.t_s)


@dataclass(frozen=True)
class LearntMeasurement:
    """A measurement the meter took from a bag.

    Attributes
    ----------
    bag : str
        The bag it came from.
    t_s : float
        Campaign time (s) at which it was emitted.
    obstacle : int
        Obstacle index in the scenario.
    type : str
        The obstacle's type.
    slowdown, std : float
        The measured slowdown and its uncertainty (slowdown units, ``[0, 1]``).
    blocked, refined : bool
        As :class:`vegplan.mission.proprioception.Measurement`.
    """

    bag: str
    t_s: float
    obstacle: int
    type: str
    slowdown: float
    std: float
    blocked: bool = False
    refined: bool = False


@dataclass(frozen=True, eq=False)  # holds arrays
class BagLearning:
    """What :func:`learn_from_bags` learnt.

    Attributes
    ----------
    scenario : Scenario
    learner : str
    bags : tuple of BagTrack
        The bags, in the order learnt.
    offsets_s : tuple of float
        Campaign time (s) of each bag's first sample.
    beliefs_before, beliefs : BeliefDB
        The beliefs at the start (priors, merged with those given) and after the campaign.
    measurements : tuple of LearntMeasurement
    bounds : int
        Number of bounds fused (a learner whose meter emits them).
    time_in_type_s : mapping of str to float
        Seconds the footprint overlapped an obstacle of each type.
    history : mapping of str to tuple of (float, float, float)
        Per type, ``(t_s, mean, std)`` (campaign time, costmap units) of every belief change.
    touched : bool
        True when the path touched any obstacle of the scenario.
    planned_costs : numpy.ndarray, optional
        The cost of each obstacle (costmap units) the learner plans on after the last bag: what a
        mission would plan its next path on (before solids are forced lethal for an export).
    """

    scenario: Scenario
    learner: str
    bags: tuple[BagTrack, ...]
    offsets_s: tuple[float, ...]
    beliefs_before: BeliefDB
    beliefs: BeliefDB
    measurements: tuple[LearntMeasurement, ...]
    bounds: int
    time_in_type_s: Mapping[str, float]
    history: Mapping[str, tuple[tuple[float, float, float], ...]]
    touched: bool
    planned_costs: np.ndarray | None = None

    @property
    def learnt(self) -> bool:
        """True when any evidence was fused (a measurement or a bound) or the bags changed what the
        beliefs say of where the map is wrong (a resistance cell's cost, an instance learnt apart):
        the beliefs may have moved."""
        return bool(self.measurements) or self.bounds > 0 or _site_learnt(self.beliefs_before) != _site_learnt(self.beliefs)

    @property
    def map_learnt(self) -> dict[str, Any]:
        """Where the beliefs after the bags say the map is wrong
        (:func:`vegplan.mission.events.map_learnt`: resistance cells that cost, instances apart)."""
        from ..mission.events import map_learnt

        return map_learnt(self.beliefs)

    def measurements_of(self, type_name: str) -> int:
        """Number of measurements of type ``type_name`` (refinements included)."""
        return sum(1 for m in self.measurements if m.type == type_name)

    def types(self) -> tuple[str, ...]:
        """The scenario's types, in its order."""
        return tuple(self.scenario.types)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: ``beliefs`` keyed by type (``mean``, ``std``, ``n``: the
        measurements), with the belief before, the time in the type, and the bags."""
        def belief(b: Belief | None) -> dict[str, float] | None:
            return None if b is None else {"mean": b.mean, "std": b.std}

        beliefs = {t: {**(belief(self.beliefs.get(t)) or {}), "n": self.measurements_of(t),
                       "before": belief(self.beliefs_before.get(t)),
                       "time_in_type_s": round(self.time_in_type_s.get(t, 0.0), 6)}
                   for t in self.types()}
        bags = [{"path": b.path, "samples": len(b), "duration_s": round(b.duration_s, 6), "gaps": b.gaps,
                 "pose": b.pose_source, "stamps": b.stamps, "offset_s": round(o, 6)}
                for b, o in zip(self.bags, self.offsets_s)]
        meas = [{"bag": m.bag, "t_s": round(m.t_s, 6), "obstacle": m.obstacle, "type": m.type,
                 "slowdown": m.slowdown, "std": m.std, "blocked": m.blocked, "refined": m.refined}
                for m in self.measurements]
        return {"scenario": self.scenario.name, "learner": self.learner, "touched": self.touched,
                "learnt": self.learnt, "bounds": self.bounds, "beliefs": beliefs, "bags": bags,
                "map_learnt": self.map_learnt,
                "measurements": meas}

    def trajectory(self) -> np.ndarray:
        """``(N, 6)`` rows ``(t_s, x, y, yaw, commanded_mps, achieved_mps)`` over every bag (campaign
        time), as :attr:`vegplan.mission.MissionReport.trajectory`."""
        rows = [np.column_stack([b.t_s + o, b.x, b.y, b.yaw, b.commanded_mps, b.achieved_mps])
                for b, o in zip(self.bags, self.offsets_s)]
        return np.concatenate(rows) if rows else np.empty((0, 6))


# -- reading ------------------------------------------------------------------------------------


def _typestore(path: Path) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.ROS2_HUMBLE)


def _open(path: Path) -> Any:
    """An open ``AnyReader`` on one bag; a missing or unreadable bag is a one-line error."""
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise BridgeError(f"{path}: no such bag (a rosbag2 folder, an .mcap or a ROS 1 .bag file)")
    try:  # rosbags checks the folder's metadata or the file's suffix when the reader is made
        reader = AnyReader([path], default_typestore=_typestore(path))
        reader.open()
    except Exception as e:  # noqa: BLE001 - rosbags raises what its storages raise (sqlite3, struct, lz4, ...)
        raise BridgeError(f"{path}: not a readable bag ({type(e).__name__}: {_short(e)})") from None
    return reader


def _check_distinct(paths: Sequence[Path]) -> None:
    """Refuse a bag given twice, under one name or as a folder and a file in it: learnt twice, its
    measurements would count twice."""
    seen: list[tuple[Path, Path]] = []
    for p in paths:
        r = p.resolve()
        for q, rq in seen:
            if r == rq or rq in r.parents or r in rq.parents:
                raise BridgeError(f"{q} and {p} are the same bag: learnt twice, its measurements would count twice")
        seen.append((p, r))


def _short(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _frame_id(name: str) -> str:
    return name.lstrip("/")


def _stamp_ns(header: Any) -> int:
    st = header.stamp
    return int(st.sec) * 1_000_000_000 + int(getattr(st, "nanosec", getattr(st, "nsec", 0)))


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _topics_text(topics: Sequence[tuple[str, str]]) -> str:
    return ", ".join(f"{t} ({m})" for t, m in topics) if topics else "no topics at all"


def _pick(reader: Any, topic: str, types: Sequence[str], what: str, path: Path,
          topics: Sequence[tuple[str, str]], required: bool = True) -> list[Any]:
    conns = [c for c in reader.connections if c.topic == topic]
    good = [c for c in conns if c.msgtype in types]
    if good or not required:
        return good
    wanted = " or ".join(t.replace("/msg/", "/") for t in types)
    got = f"it is {conns[0].msgtype}" if conns else "there is no such topic"
    raise BridgeError(f"{path}: no {what} on {topic} ({wanted}; {got}); the bag has: {_topics_text(topics)}")


@dataclass
class _Raw:
    """The messages of one bag, as read."""

    odom_rx: list[int] = field(default_factory=list)
    odom_hdr: list[int] = field(default_factory=list)
    odom: list[tuple[float, float, float, float]] = field(default_factory=list)  # x, y, yaw, v
    odom_frame: str = ""
    cmd_rx: list[int] = field(default_factory=list)
    cmd_hdr: list[int] = field(default_factory=list)
    cmd: list[tuple[float, float]] = field(default_factory=list)  # v, w
    cmd_stamped: bool = False
    tf: dict[str, list[tuple[int, int, float, float, float]]] = field(default_factory=dict)  # child -> rx, hdr, x, y, yaw
    fix_rx: list[int] = field(default_factory=list)
    fix_hdr: list[int] = field(default_factory=list)
    fix: list[tuple[float, float]] = field(default_factory=list)  # lon, lat


# Fast readers of the three high-rate messages (odometry, commands, transforms) straight from
# their bytes: ROS 2 CDR (little-endian, aligned from after the 4-byte encapsulation header) and
# ROS 1 (packed). They return None for what they do not read (big-endian CDR), and the caller
# falls back to rosbags' deserializer; a short or malformed message raises struct.error.
_U32 = struct.Struct("<I")
_I32U32 = struct.Struct("<iI")
_D = struct.Struct("<d")
_D7 = struct.Struct("<7d")


class _Bytes:
    """A cursor over one message's bytes (``ros1``: packed; else CDR, aligned from offset 4)."""

    __slots__ = ("align", "b", "base", "o")

    def __init__(self, data: bytes, ros1: bool) -> None:
        self.b, self.o, self.base, self.align = data, 0 if ros1 else 4, 0 if ros1 else 4, not ros1

    def pad(self, n: int) -> None:
        if self.align:
            self.o += (-(self.o - self.base)) % n

    def u32(self) -> int:
        self.pad(4)
        (v,) = _U32.unpack_from(self.b, self.o)
        self.o += 4
        return int(v)

    def stamp_ns(self) -> int:
        self.pad(4)
        sec, nsec = _I32U32.unpack_from(self.b, self.o)
        self.o += 8
        return int(sec) * 1_000_000_000 + int(nsec)

    def string(self) -> str:
        n = self.u32()
        raw = self.b[self.o:self.o + n]
        if len(raw) != n:
            raise struct.error("string past the end of the message")
        self.o += n
        return raw.rstrip(b"\0").decode("utf-8", "replace")

    def header(self, ros1: bool) -> tuple[int, str]:
        if ros1:
            self.o += 4  # seq
        return self.stamp_ns(), self.string()

    def doubles(self, st: struct.Struct) -> tuple[float, ...]:
        self.pad(8)
        v = st.unpack_from(self.b, self.o)
        self.o += st.size
        return tuple(v)


def _cdr_ok(data: bytes, ros1: bool) -> bool:
    return ros1 or (len(data) >= 4 and data[1] == 1)  # CDR little-endian


def _fast_odom(data: bytes, ros1: bool) -> tuple[int, str, tuple[float, float, float, float]] | None:
    if not _cdr_ok(data, ros1):
        return None
    o = 4  # ROS 1: past seq; CDR: past the encapsulation header
    sec, nsec = _I32U32.unpack_from(data, o)
    (n,) = _U32.unpack_from(data, o + 8)
    o += 12
    frame = data[o:o + n]
    o += n
    if not ros1:
        o += (-o) % 4  # (o - 4) % 4 == o % 4
    (n,) = _U32.unpack_from(data, o)
    o += 4 + n
    if not ros1:
        o += (-(o - 4)) % 8
    px, py, _, qx, qy, qz, qw = _D7.unpack_from(data, o)
    (vx,) = _D.unpack_from(data, o + 56 + 36 * 8)  # past the pose covariance
    return (int(sec) * 1_000_000_000 + int(nsec), frame.rstrip(b"\0").decode("utf-8", "replace").lstrip("/"),
            (px, py, _yaw_q(qx, qy, qz, qw), vx))


_TWIST = struct.Struct("<6d")


def _fast_cmd(data: bytes, ros1: bool, stamped: bool) -> tuple[int, float, float] | None:
    if not _cdr_ok(data, ros1):
        return None
    if not stamped:
        lx, _, _, _, _, az = _TWIST.unpack_from(data, 0 if ros1 else 4)
        return 0, lx, az
    c = _Bytes(data, ros1)
    stamp = c.header(ros1)[0]
    lx, _, _, _, _, az = c.doubles(_TWIST)
    return stamp, lx, az


def _fast_tf(data: bytes, ros1: bool) -> list[tuple[int, str, str, float, float, float]] | None:
    if not _cdr_ok(data, ros1):
        return None
    c = _Bytes(data, ros1)
    out = []
    for _ in range(c.u32()):
        stamp, parent = c.header(ros1)
        child = c.string()
        tx, ty, _, qx, qy, qz, qw = c.doubles(_D7)
        out.append((stamp, _frame_id(parent), _frame_id(child), tx, ty, _yaw_q(qx, qy, qz, qw)))
    return out


def _yaw_q(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _slow_odom(msg: Any) -> tuple[int, str, tuple[float, float, float, float]]:
    p = msg.pose.pose
    return (_stamp_ns(msg.header), _frame_id(msg.header.frame_id),
            (p.position.x, p.position.y, _yaw(p.orientation), msg.twist.twist.linear.x))


def _slow_cmd(msg: Any, stamped: bool) -> tuple[int, float, float]:
    tw = msg.twist if stamped else msg
    return (_stamp_ns(msg.header) if stamped else 0), tw.linear.x, tw.angular.z


def _slow_tf(msg: Any) -> list[tuple[int, str, str, float, float, float]]:
    out = []
    for tr in msg.transforms:
        tt = tr.transform
        out.append((_stamp_ns(tr.header), _frame_id(tr.header.frame_id), _frame_id(tr.child_frame_id),
                    tt.translation.x, tt.translation.y, _yaw(tt.rotation)))
    return out


def _read_messages(reader: Any, conns: dict[str, list[Any]], map_frame: str) -> _Raw:
    raw = _Raw()
    by_id = {id(c): kind for kind, cs in conns.items() for c in cs}
    raw.cmd_stamped = any(c.msgtype.endswith("TwistStamped") for c in conns["cmd"])
    ros1, stamped, deser = not reader.is2, raw.cmd_stamped, reader.deserialize
    for conn, rx, data in reader.messages(connections=[c for cs in conns.values() for c in cs]):
        kind = by_id[id(conn)]
        if kind == "odom":
            od = _fast_odom(data, ros1) or _slow_odom(deser(data, conn.msgtype))
            raw.odom_rx.append(rx)
            raw.odom_hdr.append(od[0])
            raw.odom.append(od[2])
            raw.odom_frame = raw.odom_frame or od[1]
        elif kind == "cmd":
            cm = _fast_cmd(data, ros1, stamped) or _slow_cmd(deser(data, conn.msgtype), stamped)
            raw.cmd_rx.append(rx)
            raw.cmd_hdr.append(cm[0])
            raw.cmd.append(cm[1:])
        elif kind == "tf":
            trs = _fast_tf(data, ros1)
            for stamp, parent, child, tx, ty, tyaw in (trs if trs is not None else _slow_tf(deser(data, conn.msgtype))):
                if parent == map_frame:
                    raw.tf.setdefault(child, []).append((rx, stamp, tx, ty, tyaw))
        else:
            msg: Any = deser(data, conn.msgtype)
            if math.isfinite(msg.latitude) and math.isfinite(msg.longitude):
                raw.fix_rx.append(rx)
                raw.fix_hdr.append(_stamp_ns(msg.header))
                raw.fix.append((msg.longitude, msg.latitude))
    return raw


def _stamped(hdr: list[int]) -> bool:
    """Every stamp set (non-zero), but for the first message's (simulated time starts at 0)."""
    return len(hdr) > 0 and (len(hdr) == 1 or min(hdr[1:]) > 0) and (hdr[0] > 0 or len(hdr) > 1)


def _clock(raw: _Raw) -> str:
    """``header`` when every odometry message, and every command (``TwistStamped``), has its stamp
    set, else ``receive``: one clock for both."""
    cmd_ok = not raw.cmd or (raw.cmd_stamped and _stamped(raw.cmd_hdr))
    return "header" if _stamped(raw.odom_hdr) and cmd_ok else "receive"


def _times(rx: list[int], hdr: list[int], clock: str) -> np.ndarray:
    if clock == "header":
        return np.asarray(hdr, dtype=np.int64)
    return np.asarray(rx, dtype=np.int64)


def read_bag(path: str | os.PathLike[str], *, cmd_topic: str = DEFAULT_CMD_TOPIC, odom_topic: str = DEFAULT_ODOM_TOPIC,
             tf_topic: str = DEFAULT_TF_TOPIC, fix_topic: str = DEFAULT_FIX_TOPIC, map_frame: str = "map",
             pose: str = "auto", frame: Any = None, cmd_timeout_s: float = 0.5, gap_s: float = 0.5) -> BagTrack:
    """Read one bag into samples (see the module notes).

    Parameters
    ----------
    path : str or os.PathLike
        A rosbag2 folder (sqlite3 or mcap storage), an ``.mcap`` file or a ROS 1 ``.bag`` file.
    cmd_topic, odom_topic, tf_topic, fix_topic : str
        The topics of the commands, the odometry, the transforms and the satellite fixes.
    map_frame : str
        The frame the scenario's coordinates are in (``/tf``'s parent of the odometry frame).
    pose : {"auto", "tf", "odom", "fix"}
        Where the pose comes from.
    frame : vegplan.maps.gis.LocalFrame, optional
        The scenario's ``[frame]``, for ``pose="fix"``.
    cmd_timeout_s : float
        A command older than this (s) counts as zero.
    gap_s : float
        Odometry silent for longer than this (s) is a gap.

    Raises
    ------
    BridgeError
        A missing or unreadable bag, no usable command or odometry topic (the message lists the
        topics and types the bag has), no ``map_frame -> odom`` for ``pose="tf"``, no fixes or no
        frame for ``pose="fix"``.
    """
    if pose not in POSE_SOURCES:
        raise BridgeError(f"pose must be one of {', '.join(POSE_SOURCES)}, got {pose!r}")
    p = Path(path)
    reader = _open(p)
    try:
        topics = tuple(sorted({(c.topic, c.msgtype) for c in reader.connections}))
        conns = {"cmd": _pick(reader, cmd_topic, _CMD_TYPES, "velocity commands", p, topics),
                 "odom": _pick(reader, odom_topic, _ODOM_TYPES, "odometry", p, topics),
                 "tf": [c for c in reader.connections if c.topic in (tf_topic, "/tf_static") and c.msgtype in _TF_TYPES],
                 "fix": _pick(reader, fix_topic, _FIX_TYPES, "fixes", p, topics, required=False)
                 if pose == "fix" else []}
        try:
            raw = _read_messages(reader, conns, _frame_id(map_frame))
        except BridgeError:
            raise
        except Exception as e:  # noqa: BLE001 - a corrupt message or chunk: rosbags, struct, decompression errors
            raise BridgeError(f"{p}: not a readable bag ({type(e).__name__}: {_short(e)})") from None
    finally:
        reader.close()
    if not raw.odom:
        raise BridgeError(f"{p}: no odometry message on {odom_topic}; the bag has: {_topics_text(topics)}")
    return _track(p, raw, topics, _frame_id(map_frame), pose, frame, cmd_timeout_s, gap_s)


def _track(p: Path, raw: _Raw, topics: tuple[tuple[str, str], ...], map_frame: str, pose: str, frame: Any,
           cmd_timeout_s: float, gap_s: float) -> BagTrack:
    clock = _clock(raw)
    t_ns = _times(raw.odom_rx, raw.odom_hdr, clock)
    od = np.asarray(raw.odom, dtype=float)
    order = np.argsort(t_ns, kind="stable")
    t_ns, od = t_ns[order], od[order]
    keep = np.concatenate([[True], np.diff(t_ns) > 0])  # a repeated stamp: the first
    t_ns, od = t_ns[keep], od[keep]
    x, y, yaw, v = od[:, 0], od[:, 1], od[:, 2], od[:, 3]
    cv, cw = _commands(raw, clock, t_ns, cmd_timeout_s)
    source = pose
    odom_frame = raw.odom_frame or "odom"
    if pose == "auto":
        source = "tf" if raw.tf.get(odom_frame) else "odom"
    if source == "tf":
        x, y, yaw = _compose_tf(raw, odom_frame, map_frame, clock, t_ns, x, y, yaw, p)
    elif source == "fix":
        x, y, yaw, ok = _from_fix(raw, clock, t_ns, x, y, yaw, frame, gap_s, p)
        t_ns, x, y, yaw, v, cv, cw = (a[ok] for a in (t_ns, x, y, yaw, v, cv, cw))
    t = (t_ns - t_ns[0]) * 1e-9
    segment = np.concatenate([[0], np.cumsum(np.diff(t) > gap_s)]).astype(np.int64)
    return BagTrack(str(p), float(t_ns[0]) * 1e-9, t, x, y, np.angle(np.exp(1j * yaw)), cv, cw, v, segment, source,
                    clock, topics)


def _commands(raw: _Raw, clock: str, t_ns: np.ndarray, timeout_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The latest command at or before each sample, zero once older than ``timeout_s``."""
    if not raw.cmd:
        return np.zeros(len(t_ns)), np.zeros(len(t_ns))
    tc = _times(raw.cmd_rx, raw.cmd_hdr, clock)
    c = np.asarray(raw.cmd, dtype=float)
    order = np.argsort(tc, kind="stable")
    tc, c = tc[order], c[order]
    k = np.searchsorted(tc, t_ns, side="right") - 1
    ok = (k >= 0) & ((t_ns - tc[np.maximum(k, 0)]) <= timeout_s * 1e9)
    kk = np.maximum(k, 0)
    return np.where(ok, c[kk, 0], 0.0), np.where(ok, c[kk, 1], 0.0)


def _latest(stamps: np.ndarray, t_ns: np.ndarray) -> np.ndarray:
    """Index of the latest stamp at or before each time (the first before any)."""
    return np.maximum(np.searchsorted(stamps, t_ns, side="right") - 1, 0)


def _compose_tf(raw: _Raw, odom_frame: str, map_frame: str, clock: str, t_ns: np.ndarray, x: np.ndarray,
                y: np.ndarray, yaw: np.ndarray, p: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = raw.tf.get(odom_frame)
    if not rows:
        raise BridgeError(f"{p}: no {map_frame} -> {odom_frame} transform on /tf or /tf_static "
                          f"(use the odometry frame as the map frame: pose odom)")
    tf = np.asarray(rows, dtype=float)
    st = np.where((tf[:, 1] > 0) & (clock == "header"), tf[:, 1], tf[:, 0])
    order = np.argsort(st, kind="stable")
    st, tf = st[order], tf[order]
    k = _latest(st, t_ns.astype(float))
    tx, ty, tyaw = tf[k, 2], tf[k, 3], tf[k, 4]
    c, s = np.cos(tyaw), np.sin(tyaw)
    return tx + c * x - s * y, ty + s * x + c * y, yaw + tyaw


def _from_fix(raw: _Raw, clock: str, t_ns: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, frame: Any,
              gap_s: float, p: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions from the fixes at the odometry's stamps (no interpolation across a gap), the
    odometry's heading turned onto the fixes' directions of travel; and which samples have one."""
    if frame is None:
        raise BridgeError(f"{p}: pose fix needs the scenario's [frame] to project longitude and latitude")
    if len(raw.fix) < 2:
        raise BridgeError(f"{p}: pose fix needs sensor_msgs/NavSatFix messages; fewer than two were read")
    tf_ = _times(raw.fix_rx, raw.fix_hdr, clock).astype(float)
    lonlat = np.asarray(raw.fix, dtype=float)
    order = np.argsort(tf_, kind="stable")
    tf_, lonlat = tf_[order], lonlat[order]
    fx, fy = frame.transformer()(lonlat[:, 0], lonlat[:, 1])
    t = t_ns.astype(float)
    k = np.searchsorted(tf_, t, side="right")
    ok = (k > 0) & (k < len(tf_))
    kk = np.clip(k, 1, len(tf_) - 1)
    ok &= (tf_[kk] - tf_[kk - 1]) <= gap_s * 1e9
    px, py = np.interp(t, tf_, fx), np.interp(t, tf_, fy)
    # the heading: odometry's yaw turned by the mean angle from its direction of travel to the fixes'
    dxo, dyo, dxf, dyf = np.diff(x[ok]), np.diff(y[ok]), np.diff(px[ok]), np.diff(py[ok])
    moving = (np.hypot(dxo, dyo) > 0.02) & (np.hypot(dxf, dyf) > 0.02)
    turn = 0.0
    if moving.any():
        d = np.exp(1j * (np.arctan2(dyf, dxf) - np.arctan2(dyo, dxo)))[moving]
        turn = float(np.angle(d.mean()))
    return px, py, yaw + turn, ok


# -- learning -----------------------------------------------------------------------------------


def near_boxes(scenario: Scenario, radius: float) -> np.ndarray:
    """``(N, 4)`` rows ``(xmin, ymin, xmax, ymax)`` (m): each obstacle's bounding box grown by
    ``radius``. A footprint centred outside every box touches no obstacle."""
    rows = []
    for o in scenario.obstacles:
        v = np.asarray(o.vertices, dtype=float)
        rows.append((v[:, 0].min() - radius, v[:, 1].min() - radius, v[:, 0].max() + radius, v[:, 1].max() + radius))
    return np.asarray(rows, dtype=float).reshape(-1, 4)


def _prefilter(scenario: Scenario, radius: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """True for the samples whose footprint may touch an obstacle (within ``radius`` of its bounding
    box): the others' overlaps are empty without asking the contact sensor."""
    near = np.zeros(len(x), dtype=bool)
    if not scenario.obstacles or not len(x):
        return near
    from shapely import STRtree, box, points

    boxes = [box(*b) for b in near_boxes(scenario, radius).tolist()]
    hits = STRtree(boxes).query(points(np.column_stack([x, y])), predicate="intersects")
    near[np.unique(hits[0])] = True
    return near


def _site_learnt(beliefs: BeliefDB) -> tuple[Any, Any]:
    """What beliefs hold of where the map is wrong, to compare: the costs and sample counts of
    the resistance cells planned on (free cells left out: they plan as nothing) and the instances
    learnt apart."""
    from ..learners.resistance import ResistanceCells

    site = beliefs.site
    costly: list[Any] = []
    if "resistance" in site:
        cells = ResistanceCells.from_json(site["resistance"])
        costly = sorted((k, v) for k, v in cells.cells.items() if cells.own_cost(k))
    return costly, dict(site.get("apart", {}))


def _load(scenario: Scenario | str | os.PathLike[str]) -> Scenario:
    """The robot's map of the scenario (:meth:`Scenario.map_view`): what a robot learns against."""
    if isinstance(scenario, Scenario):
        return scenario.map_view()
    from ..scenario import load_scenario

    return load_scenario(Path(scenario) if not isinstance(scenario, str) else scenario).map_view()


def _campaign(tracks: list[BagTrack], gap_s: float) -> tuple[list[BagTrack], list[float]]:
    """The bags in the order of their first sample, and each one's campaign offset (s)."""
    tracks = sorted(tracks, key=lambda b: b.start_s)
    offsets: list[float] = []
    end = -math.inf
    for b in tracks:
        o = b.start_s - tracks[0].start_s
        if o <= end + gap_s:  # starts before the previous ended (or right after): after a gap
            o = end + 2.0 * gap_s
        offsets.append(o)
        end = o + b.duration_s
    return tracks, offsets


class _Feeder:
    """Feeds one campaign's samples to a learning core, keeping what the report needs."""

    def __init__(self, scenario: Scenario) -> None:
        self.core: Any = None
        self.types = scenario.obstacle_types()
        self.measurements: list[LearntMeasurement] = []
        self.bounds = 0
        self.time_in: dict[str, float] = {t: 0.0 for t in scenario.types}
        self.touched = False
        self.history: dict[str, list[tuple[float, float, float]]] = {}
        self._empty: dict[int, float] = {}  # the overlaps of a sample far from every obstacle

    def keep_history(self) -> None:
        """Add the current core's belief history (its first entry only for the first bag)."""
        for t, h in self.core.history.items():
            if t in self.history:
                self.history[t].extend(h[1:])
            else:
                self.history[t] = list(h)

    def _note(self, update: Any, bag: str) -> None:
        if update is None:
            return
        from ..mission.proprioception import Measurement

        ev = update.evidence
        if isinstance(ev, Measurement):
            self.measurements.append(LearntMeasurement(bag, float(update.t_s), int(ev.obstacle),
                                                       self.types[ev.obstacle], float(ev.slowdown), float(ev.std),
                                                       bool(ev.blocked), bool(ev.refined)))
        else:
            self.bounds += 1

    def step(self, ts: float, x: float, y: float, yaw: float, cmd: float, ach: float, w: float, near: bool,
             reset: bool, dt: float, bag: str) -> list[Any]:
        """Feed one sample (campaign time ``ts``, s; pose m, rad; the command and the achieved speed
        m/s, rad/s), after a reset sample when it starts a stretch after a gap; ``near`` says whether
        its footprint may touch an obstacle, ``dt`` (s) the time since the previous sample of its
        stretch. Returns the core's updates (:class:`~vegplan.mission.core.CoreUpdate`), in order."""
        from ..sim.base import Proprioception
        from ..types import Pose

        pose = Pose(x, y, yaw)
        out = []
        if reset:
            u = self.core.feed(Proprioception(ts - _GAP_RESET_S, pose, 0.0, 0.0, 0.0, 0.0, overlaps={}))
            self._note(u, "")
            if u is not None:
                out.append(u)
        u = self.core.feed(Proprioception(ts, pose, cmd, ach, ach, w, overlaps=None if near else self._empty))
        self._note(u, bag)
        if near and self.core.overlaps:
            self.touched = True
            for name in {self.types[i] for i in self.core.overlaps}:
                self.time_in[name] += dt
        if u is not None:
            out.append(u)
        return out

    def feed(self, b: BagTrack, offset: float, near: np.ndarray) -> None:
        t = b.t_s + offset
        new_seg = np.concatenate([[False], np.diff(b.segment) > 0])
        dt = np.concatenate([[0.0], np.diff(t)])
        dt[new_seg] = 0.0
        step, path = self.step, b.path
        rows = zip(t.tolist(), b.x.tolist(), b.y.tolist(), b.yaw.tolist(), b.commanded_mps.tolist(),
                   b.achieved_mps.tolist(), b.commanded_radps.tolist(), near.tolist(), new_seg.tolist(), dt.tolist())
        for ts, x, y, yaw, cmd, ach, w, nr, reset, d in rows:
            step(ts, x, y, yaw, cmd, ach, w, nr, reset, d, path)


def learn_from_bags(paths: Iterable[str | os.PathLike[str]], scenario: Scenario | str | os.PathLike[str], *,
                    beliefs: Mapping[str, Belief] | None = None, learner: str | None = None,
                    learner_options: Mapping[str, Any] | None = None, seed: int = 0,
                    meter_options: Mapping[str, Any] | None = None, cmd_topic: str = DEFAULT_CMD_TOPIC,
                    odom_topic: str = DEFAULT_ODOM_TOPIC, tf_topic: str = DEFAULT_TF_TOPIC,
                    fix_topic: str = DEFAULT_FIX_TOPIC, map_frame: str = "map", pose: str = "auto",
                    cmd_timeout_s: float = 0.5, gap_s: float = 0.5) -> BagLearning:
    """Learn the scenario's vegetation costs from recorded drives, as a mission learns them.

    Every bag is read first (a bad one fails before anything is learnt), then the bags are fed,
    in the order of their first sample, to one :class:`~vegplan.mission.core.LearningCore` with
    the learner ``learner`` (:func:`vegplan.registry.make_learner`) and its meter.

    Parameters
    ----------
    paths : iterable of path
        The bags (see :func:`read_bag`).
    scenario : Scenario or str or os.PathLike
        The map driven on (a loaded scenario, a built-in name or a ``.toml`` file).
    beliefs : mapping of str to Belief, optional
        Beliefs to start from, over the scenario's priors (e.g. a belief file's).
    learner : str, optional
        The learner's name (default the default learner).
    learner_options, meter_options : mapping, optional
        Options of the learner and of the meter (over the learner's ``meter_options``).
    seed : int
        Seeds the learner's draws as a mission's ``seed`` does.
    cmd_topic, odom_topic, tf_topic, fix_topic, map_frame, pose, cmd_timeout_s, gap_s
        See :func:`read_bag`.

    Returns
    -------
    BagLearning
        The beliefs before and after, the measurements, the time in each type, the bags.

    Raises
    ------
    BridgeError
        A bag that cannot be read or has no usable topics (see :func:`read_bag`).
    """
    from ..mission.core import LearningCore
    from ..learners.base import DEFAULT_LEARNER
    from ..learners import make_learner

    sc = _load(scenario)
    name = learner or DEFAULT_LEARNER
    fresh = make_learner(name, **dict(learner_options or {}))  # a wrong name fails before any bag is read
    paths = [Path(p) for p in paths]
    if not paths:
        raise BridgeError("no bag to learn from")
    _check_distinct(paths)
    frame = None
    if pose == "fix":
        from .geojson import scenario_frame

        frame = scenario_frame(sc)
    tracks = [read_bag(p, cmd_topic=cmd_topic, odom_topic=odom_topic, tf_topic=tf_topic, fix_topic=fix_topic,
                       map_frame=map_frame, pose=pose, frame=frame, cmd_timeout_s=cmd_timeout_s, gap_s=gap_s)
              for p in paths]
    tracks, offsets = _campaign(tracks, gap_s)
    start = sc.prior_beliefs() if beliefs is None else sc.prior_beliefs().merged(beliefs)
    feeder = _Feeder(sc)
    now, before = start, None
    for k, (b, o) in enumerate(zip(tracks, offsets)):
        # each bag as one mission, started from the beliefs the bags before it left
        _, draws, redraws, _ = np.random.SeedSequence(int(seed) + k).spawn(4)  # a mission's streams
        if k:  # a fresh learner per bag, as every mission makes its own
            fresh = make_learner(name, **dict(learner_options or {}))
        feeder.core = core = LearningCore(sc, fresh, now,
                                          rng=np.random.default_rng(redraws), start_rng=np.random.default_rng(draws),
                                          meter_options=meter_options, t0_s=o)
        before = core.beliefs if before is None else before
        feeder.feed(b, o, _prefilter(sc, float(core.footprint.circumradius) + 1e-6, b.x, b.y))
        feeder.keep_history()
        now = core.beliefs
        log.info("%s: %d samples, pose from %s, %s stamps", b.path, len(b), b.pose_source, b.stamps)
    assert before is not None
    history = {t: tuple(h) for t, h in feeder.history.items()}
    return BagLearning(sc, name, tuple(tracks), tuple(offsets), before, now, tuple(feeder.measurements),
                       feeder.bounds, dict(feeder.time_in), history, feeder.touched,
                       np.array(feeder.core.planned_costs, dtype=float))
