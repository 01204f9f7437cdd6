"""The ROS 2 messages of ``vegplan ros2`` on the wire: their DDS types and their CDR bytes.

ROS 2 names the DDS type of ``pkg/msg/Type`` ``pkg::msg::dds_::Type_`` and its topic ``/name``
``rt/name``; the bytes are CDR (XCDR1, little-endian, with the 4-byte encapsulation header
``00 01 00 00``), every primitive aligned to its size counted from the end of that header.

:func:`dds_type` gives the Cyclone DDS type of a message (an ``IdlStruct`` of the ROS 2 Humble
definition, field for field: it names the type in discovery and gives Cyclone its key-less
layout; the node writes and takes the CDR bytes itself). The encoders (:func:`pack_grid`,
:func:`pack_grid_update`, :func:`pack_string`) build the bytes that ``rosbags``' typestore reads
(``tests/bridges/test_ros2.py`` decodes them with it). Incoming messages are read by the bag
readers' decoders (:mod:`vegplan.bridges.bag`), which take the same bytes.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import Any

import numpy as np

__all__ = ["MSG_TYPES", "dds_type", "dds_type_name", "pack_grid", "pack_grid_update", "pack_string"]

MSG_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped", "nav_msgs/msg/Odometry",
             "tf2_msgs/msg/TFMessage", "nav_msgs/msg/OccupancyGrid", "map_msgs/msg/OccupancyGridUpdate",
             "std_msgs/msg/String")
"""The messages the node takes and sends."""

_ENCAP = b"\x00\x01\x00\x00"  # CDR, little-endian, no options


def dds_type_name(msgtype: str) -> str:
    """``pkg::msg::dds_::Type_`` of ``pkg/msg/Type``, as ROS 2's DDS middlewares name it."""
    pkg, _, name = msgtype.split("/")
    return f"{pkg}::msg::dds_::{name}_"


@lru_cache(maxsize=None)
def _types() -> dict[str, Any]:
    """The Cyclone DDS types of :data:`MSG_TYPES` and the types they hold (made once, on first use:
    importing cyclonedds loads its C library)."""
    from cyclonedds.idl import make_idl_struct
    from cyclonedds.idl import types as idl

    array: Any = idl.array  # subscripted at run time: array[float64, 36], sequence[int8]
    sequence: Any = idl.sequence
    float32, float64, int8, int32, uint32 = idl.float32, idl.float64, idl.int8, idl.int32, idl.uint32

    made: dict[str, Any] = {}

    def struct_(msgtype: str, fields: dict[str, Any]) -> Any:
        made[msgtype] = make_idl_struct(msgtype.rsplit("/", 1)[1] + "_", dds_type_name(msgtype), fields)
        return made[msgtype]

    time = struct_("builtin_interfaces/msg/Time", {"sec": int32, "nanosec": uint32})
    header = struct_("std_msgs/msg/Header", {"stamp": time, "frame_id": str})
    vec = struct_("geometry_msgs/msg/Vector3", {"x": float64, "y": float64, "z": float64})
    point = struct_("geometry_msgs/msg/Point", {"x": float64, "y": float64, "z": float64})
    quat = struct_("geometry_msgs/msg/Quaternion", {"x": float64, "y": float64, "z": float64, "w": float64})
    pose = struct_("geometry_msgs/msg/Pose", {"position": point, "orientation": quat})
    twist = struct_("geometry_msgs/msg/Twist", {"linear": vec, "angular": vec})
    struct_("geometry_msgs/msg/TwistStamped", {"header": header, "twist": twist})
    pwc = struct_("geometry_msgs/msg/PoseWithCovariance", {"pose": pose, "covariance": array[float64, 36]})
    twc = struct_("geometry_msgs/msg/TwistWithCovariance", {"twist": twist, "covariance": array[float64, 36]})
    struct_("nav_msgs/msg/Odometry", {"header": header, "child_frame_id": str, "pose": pwc, "twist": twc})
    transform = struct_("geometry_msgs/msg/Transform", {"translation": vec, "rotation": quat})
    stamped = struct_("geometry_msgs/msg/TransformStamped",
                      {"header": header, "child_frame_id": str, "transform": transform})
    struct_("tf2_msgs/msg/TFMessage", {"transforms": sequence[stamped]})
    meta = struct_("nav_msgs/msg/MapMetaData", {"map_load_time": time, "resolution": float32, "width": uint32,
                                                "height": uint32, "origin": pose})
    struct_("nav_msgs/msg/OccupancyGrid", {"header": header, "info": meta, "data": sequence[int8]})
    struct_("map_msgs/msg/OccupancyGridUpdate", {"header": header, "x": int32, "y": int32, "width": uint32,
                                                 "height": uint32, "data": sequence[int8]})
    struct_("std_msgs/msg/String", {"data": str})
    return made


def dds_type(msgtype: str) -> Any:
    """The Cyclone DDS type (an ``IdlStruct`` class) of ``msgtype``, one of :data:`MSG_TYPES`."""
    if msgtype not in MSG_TYPES:
        raise ValueError(f"no DDS type for {msgtype!r}; known: {', '.join(MSG_TYPES)}")
    return _types()[msgtype]


class _Writer:
    """CDR bytes built field by field (little-endian, aligned from after the header)."""

    def __init__(self) -> None:
        self.b = bytearray(_ENCAP)

    def _align(self, n: int) -> None:
        self.b += b"\0" * ((-(len(self.b) - 4)) % n)

    def pack(self, size: int, fmt: str, *values: Any) -> None:
        self._align(size)
        self.b += struct.pack("<" + fmt, *values)

    def string(self, s: str) -> None:
        raw = s.encode("utf-8") + b"\0"
        self.pack(4, "I", len(raw))
        self.b += raw

    def header(self, stamp_ns: int, frame: str) -> None:
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        self.pack(4, "iI", sec, nsec)
        self.string(frame)

    def octets(self, data: bytes) -> None:
        self.pack(4, "I", len(data))
        self.b += data

    def bytes(self) -> bytes:
        """The message, padded to a multiple of 4 bytes with the padding counted in the
        encapsulation options (as Cyclone DDS's own serializer does)."""
        pad = (-len(self.b)) % 4
        self.b += b"\0" * pad
        self.b[2:4] = pad.to_bytes(2, "big")
        return bytes(self.b)


def pack_grid(stamp_ns: int, frame: str, resolution_m: float, origin_xy: tuple[float, float],
              occupancy: np.ndarray) -> bytes:
    """``nav_msgs/msg/OccupancyGrid``: ``occupancy`` (``int8``, rows from the bottom, as the
    costmap) at ``resolution_m`` (m) with its lower-left corner at ``origin_xy`` (m) in ``frame``,
    stamped ``stamp_ns`` (ns; also its ``map_load_time``); the origin's orientation the identity."""
    rows, cols = occupancy.shape
    w = _Writer()
    w.header(stamp_ns, frame)
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    w.pack(4, "iIfII", sec, nsec, float(resolution_m), cols, rows)
    w.pack(8, "7d", float(origin_xy[0]), float(origin_xy[1]), 0.0, 0.0, 0.0, 0.0, 1.0)
    w.octets(np.ascontiguousarray(occupancy, dtype=np.int8).tobytes())
    return w.bytes()


def pack_grid_update(stamp_ns: int, frame: str, col0: int, row0: int, window: np.ndarray) -> bytes:
    """``map_msgs/msg/OccupancyGridUpdate``: the ``int8`` ``window`` of the grid whose lower-left
    cell is ``(row0, col0)`` (``x`` the column, ``y`` the row, as Nav2's static layer reads it)."""
    rows, cols = window.shape
    w = _Writer()
    w.header(stamp_ns, frame)
    w.pack(4, "iiII", int(col0), int(row0), cols, rows)
    w.octets(np.ascontiguousarray(window, dtype=np.int8).tobytes())
    return w.bytes()


def pack_string(text: str) -> bytes:
    """``std_msgs/msg/String`` holding ``text``."""
    w = _Writer()
    w.string(text)
    return w.bytes()
