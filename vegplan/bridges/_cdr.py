"""Fast CDR encoders for the messages sent at the control rate (``/tf``, ``/odom``,
``/footprint``, ``/fix``).

The generic encoder of ``mcap_ros2`` walks a dict per field; these pack one precomputed
:class:`struct.Struct` each, since the frame names, hence the layout, are fixed. The bytes are those of the generic encoder
(``tests/bridges/test_live.py`` compares them): little-endian CDR with its 4-byte encapsulation
header, every primitive aligned to its size relative to the end of the header.
"""

from __future__ import annotations

import math
import struct
from typing import Any

__all__ = ["pack_tf", "pack_odom", "pack_footprint", "pack_navsatfix", "pack_path", "stamp"]


class _Layout:
    """A CDR layout built field by field into a :class:`struct.Struct` format (pad bytes ``x``)."""

    def __init__(self) -> None:
        self.fmt = "<4s"  # encapsulation header, passed as a constant
        self.off = 0

    def _align(self, n: int) -> None:
        pad = -self.off % n
        self.fmt += "x" * pad
        self.off += pad

    def i32(self, k: int = 1) -> None:
        self._align(4)
        self.fmt += "i" * k
        self.off += 4 * k

    def u32(self, k: int = 1) -> None:
        self._align(4)
        self.fmt += "I" * k
        self.off += 4 * k

    def f32(self, k: int = 1) -> None:
        self._align(4)
        self.fmt += "f" * k
        self.off += 4 * k

    def f64(self, k: int = 1) -> None:
        self._align(8)
        self.fmt += "d" * k
        self.off += 8 * k

    def i8(self) -> None:
        self.fmt += "b"
        self.off += 1

    def u8(self) -> None:
        self.fmt += "B"
        self.off += 1

    def u16(self) -> None:
        self._align(2)
        self.fmt += "H"
        self.off += 2

    def const_string(self, s: str) -> bytes:
        """A string whose value is fixed: its length (with the NUL) and bytes are in the format."""
        b = s.encode("utf-8") + b"\0"
        self._align(4)
        self.fmt += f"I{len(b)}s"
        self.off += 4 + len(b)
        return b

    def header(self, frame: str) -> bytes:
        self.i32()
        self.u32()
        return self.const_string(frame)

    def build(self) -> struct.Struct:
        return struct.Struct(self.fmt)


_ENCAP = b"\x00\x01\x00\x00"


def stamp(t_s: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``t_s`` seconds (rounded to the nanosecond, as the recording does)."""
    ns = int(round(t_s * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def _string(b: bytes) -> tuple[int, bytes]:
    return len(b), b


# -- tf2_msgs/msg/TFMessage: map -> odom (identity), odom -> base_link --------------------------
_tf = _Layout()
_tf.u32()  # two transforms
for _parent, _child in (("map", "odom"), ("odom", "base_link")):
    _tf.header(_parent)
    _tf.const_string(_child)
    _tf.f64(3)
    _tf.f64(4)
_TF = _tf.build()
_MAP_B, _ODOM_B, _BASE_B = b"map\0", b"odom\0", b"base_link\0"


def pack_tf(t_s: float, x: float, y: float, z: float, yaw: float) -> bytes:
    """``/tf`` at ``t_s``: ``map -> odom`` identity, ``odom -> base_link`` at ``(x, y, z)`` (m), ``yaw`` (rad)."""
    sec, nsec = stamp(t_s)
    qz, qw = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
    return _TF.pack(_ENCAP, 2, sec, nsec, *_string(_MAP_B), *_string(_ODOM_B), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
                    sec, nsec, *_string(_ODOM_B), *_string(_BASE_B), x, y, z, 0.0, 0.0, qz, qw)


# -- nav_msgs/msg/Odometry ------------------------------------------------------------------------
_od = _Layout()
_od.header("odom")
_od.const_string("base_link")
_od.f64(3 + 4 + 36)
_od.f64(6 + 36)
_ODOM = _od.build()
_Z36 = (0.0,) * 36


def pack_odom(t_s: float, x: float, y: float, yaw: float, v_mps: float, yaw_rate: float) -> bytes:
    """``/odom`` (frame ``odom``, child ``base_link``): pose, forward speed ``v_mps`` (m/s), ``yaw_rate`` (rad/s)."""
    sec, nsec = stamp(t_s)
    return _ODOM.pack(_ENCAP, sec, nsec, *_string(_ODOM_B), *_string(_BASE_B), x, y, 0.0, 0.0, 0.0,
                      math.sin(yaw / 2.0), math.cos(yaw / 2.0), *_Z36, v_mps, 0.0, 0.0, 0.0, 0.0, yaw_rate, *_Z36)


# -- geometry_msgs/msg/PolygonStamped with 4 points -----------------------------------------------
_fp = _Layout()
_fp.header("map")
_fp.u32()
_fp.f32(12)
_FOOTPRINT = _fp.build()


def pack_footprint(t_s: float, corners: Any) -> bytes:
    """``/footprint`` (frame ``map``): the four ``corners`` (m) of the robot's box."""
    sec, nsec = stamp(t_s)
    pts: list[float] = []
    for cx, cy in corners:
        pts += (float(cx), float(cy), 0.0)
    if len(pts) != 12:
        raise ValueError(f"a footprint has 4 corners, got {len(pts) // 3}")
    return _FOOTPRINT.pack(_ENCAP, sec, nsec, *_string(_MAP_B), 4, *pts)


# -- sensor_msgs/msg/NavSatFix ---------------------------------------------------------------------
_nf = _Layout()
_nf.header("base_link")
_nf.i8()
_nf.u16()
_nf.f64(3 + 9)
_nf.u8()
_NAVSATFIX = _nf.build()
_STATUS_FIX, _SERVICE_GPS, _COV_UNKNOWN = 0, 1, 0
_Z9 = (0.0,) * 9


def pack_navsatfix(t_s: float, lon: float, lat: float, altitude: float = 0.0) -> bytes:
    """``/fix`` (frame ``base_link``): a fix at ``lon``, ``lat`` (degrees, WGS 84), ``altitude``
    (m); status FIX, service GPS, covariance unknown (the pose is the simulator's ground truth)."""
    sec, nsec = stamp(t_s)
    return _NAVSATFIX.pack(_ENCAP, sec, nsec, *_string(_BASE_B), _STATUS_FIX, _SERVICE_GPS, lat, lon, altitude,
                           *_Z9, _COV_UNKNOWN)


# -- nav_msgs/msg/Path in frame map, every pose stamped alike ---------------------------------------
# Offsets from the data's start (after the encapsulation header): the header and the pose count
# end at 20; the first PoseStamped's stamp and "map" end at 36, so its doubles start at 40 (4 bytes
# of padding); it ends at 96, a multiple of 8, and every later pose is 16 + 56 = 72 bytes unpadded.
_PATH_HEAD = struct.Struct("<4siII4sI")
_POSE_FIRST = struct.Struct("<iII4s4x7d")
_POSE_NEXT = struct.Struct("<iII4s7d")


def pack_path(t_s: float, xs: Any, ys: Any, yaws: Any) -> bytes:
    """``/plan`` (frame ``map``): poses at ``xs``, ``ys`` (m) heading ``yaws`` (rad), all stamped
    ``t_s``; the bytes the generic encoder gives for the same message."""
    sec, nsec = stamp(t_s)
    n = len(xs)
    out = [_PATH_HEAD.pack(_ENCAP, sec, nsec, 4, _MAP_B, n)]
    for k, (x, y, a) in enumerate(zip(xs, ys, yaws)):
        a = float(a)
        packer = _POSE_FIRST if k == 0 else _POSE_NEXT
        out.append(packer.pack(sec, nsec, 4, _MAP_B, float(x), float(y), 0.0, 0.0, 0.0,
                               math.sin(a / 2.0), math.cos(a / 2.0)))
    return b"".join(out)
