"""The other ends of ``vegplan ros2`` in its tests and benchmark: DDS participants that know
nothing of vegplan's own message types.

- Their DDS types are made from rosbags' ROS 2 Humble message definitions (:func:`dds_type`), so
  that a field that vegplan's types get wrong shows as a type mismatch in discovery.
- :func:`replay` is the robot: it sends a bag's ``/cmd_vel``, ``/odom``, ``/tf`` and
  ``/tf_static`` bytes as recorded, at ``speed`` times real time (``python ros2ends.py robot
  BAG DOMAIN SPEED``).
- :class:`Subscriber` takes the node's topics as raw CDR bytes, decoded by rosbags' typestore.

Every participant uses the loopback configuration only (the 127.0.0.1 interface, no multicast,
peer 127.0.0.1).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

LOOPBACK = (
    '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><General><Interfaces>'
    '<NetworkInterface address="127.0.0.1"/></Interfaces><AllowMulticast>false</AllowMulticast></General>'
    '<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>'
    '<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>')

UPDATE_MSG = "std_msgs/Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\nint8[] data\n"


def typestore() -> Any:
    """rosbags' Humble typestore, with ``map_msgs/msg/OccupancyGridUpdate`` (not in it) from its
    definition in map_msgs."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(UPDATE_MSG, "map_msgs/msg/OccupancyGridUpdate"))
    return ts


_MADE: dict[str, Any] = {}


def dds_type(msgtype: str, ts: Any = None) -> Any:
    """A Cyclone DDS type for ``msgtype`` made from rosbags' field definitions (ROS 2 naming)."""
    from cyclonedds.idl import make_idl_struct
    from cyclonedds.idl import types as t

    if msgtype in _MADE:
        return _MADE[msgtype]
    ts = ts or typestore()
    base = {"float64": t.float64, "float32": t.float32, "int8": t.int8, "uint8": t.uint8, "int16": t.int16,
            "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32, "int64": t.int64, "uint64": t.uint64,
            "string": str, "bool": bool, "byte": t.uint8, "char": t.uint8}

    def one(node: Any) -> Any:
        kind, spec = node
        if kind.name == "BASE":
            return base[spec[0]]
        if kind.name == "NAME":
            return dds_type(spec, ts)
        if kind.name == "ARRAY":
            return t.array[one(spec[0]), spec[1]]
        return t.sequence[one(spec[0])]

    fields = {name: one(node) for name, node in ts.fielddefs[msgtype][1]}
    pkg, _, name = msgtype.split("/")
    _MADE[msgtype] = make_idl_struct(name + "_", f"{pkg}::msg::dds_::{name}_", fields)
    return _MADE[msgtype]


def qos(reliable: bool = True, latched: bool = False, depth: int | None = None) -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(Policy.Reliability.Reliable(duration(seconds=1)) if reliable else Policy.Reliability.BestEffort,
               Policy.Durability.TransientLocal if latched else Policy.Durability.Volatile,
               Policy.History.KeepAll if depth is None else Policy.History.KeepLast(depth),
               Policy.DataRepresentation(use_cdrv0_representation=True))


def participant(domain: int) -> Any:
    from cyclonedds.domain import Domain, DomainParticipant

    dom = Domain(domain, LOOPBACK)
    dp = DomainParticipant(domain)
    dp._vegplan_test_domain = dom  # keep the domain alive with its participant
    return dp


def write_raw(writer: Any, data: bytes) -> None:
    from cyclonedds._clayer import ddspy_write

    if ddspy_write(writer._ref, data) < 0:
        raise RuntimeError("write failed")


def take_raw(reader: Any) -> list[tuple[bytes, int]]:
    """What ``reader`` holds, as (CDR bytes, source timestamp in ns)."""
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    got = ddspy_take(reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, 1000)
    return [] if isinstance(got, int) else [(d, i.source_timestamp) for d, i in got if i.valid_data]


def wait_matched(writers: list[Any], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if all(w.get_publication_matched_status().current_count > 0 for w in writers):
            return True
        time.sleep(0.05)
    return False


class Robot:
    """The robot's publishers of ``/cmd_vel`` (TwistStamped), ``/odom``, ``/tf``, ``/tf_static``."""

    def __init__(self, dp: Any, stamped: bool = True) -> None:
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        cmd = "geometry_msgs/msg/TwistStamped" if stamped else "geometry_msgs/msg/Twist"
        self.w = {}
        for topic, msgtype, latched in (("/cmd_vel", cmd, False), ("/odom", "nav_msgs/msg/Odometry", False),
                                        ("/tf", "tf2_msgs/msg/TFMessage", False),
                                        ("/tf_static", "tf2_msgs/msg/TFMessage", True)):
            self.w[topic] = DataWriter(dp, Topic(dp, "rt" + topic, dds_type(msgtype)),
                                       qos(True, latched, 1 if latched else 100))

    def send(self, topic: str, data: bytes) -> None:
        write_raw(self.w[topic], data)


def bag_messages(bag: Path) -> list[tuple[int, str, bytes]]:
    """The bag's ``/cmd_vel``, ``/odom``, ``/tf``, ``/tf_static`` as (log time ns, topic, bytes),
    in time order, the odometry of a step after its command and transforms (a robot sends those
    first)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic in ("/cmd_vel", "/odom", "/tf", "/tf_static")]
        msgs = [(ts, c.topic == "/odom", c.topic, bytes(d)) for c, ts, d in r.messages(connections=conns)]
    msgs.sort(key=lambda m: (m[0], m[1]))
    return [(ts, topic, d) for ts, _, topic, d in msgs]


def replay(bag: Path, domain: int, speed: float, match_timeout_s: float = 20.0) -> int:
    """Send the bag as the robot would, ``speed`` times faster than recorded; exit status."""
    msgs = bag_messages(bag)
    dp = participant(domain)
    robot = Robot(dp, stamped=any(t == "/cmd_vel" for _, t, _ in msgs))
    if not wait_matched([robot.w["/odom"], robot.w["/cmd_vel"]], match_timeout_s):
        print("robot: no subscriber matched", file=sys.stderr)
        return 3
    time.sleep(0.3)  # the node's other readers match at the same time
    t0, w0 = msgs[0][0], time.monotonic()
    for ts, topic, data in msgs:
        delay = w0 + (ts - t0) * 1e-9 / speed - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        robot.send(topic, data)
    for w in robot.w.values():
        w.wait_for_acks(int(5e9))
    print(f"robot: sent {len(msgs)} messages", flush=True)
    return 0


class Subscriber:
    """Takes the node's costmap (transient-local, as Nav2's static layer), its updates, the beliefs
    (transient-local) and the measurements, as raw bytes decoded by rosbags."""

    TOPICS = {"costmap": ("/vegplan/costmap", "nav_msgs/msg/OccupancyGrid", True),
              "updates": ("/vegplan/costmap_updates", "map_msgs/msg/OccupancyGridUpdate", False),
              "beliefs": ("/vegplan/beliefs", "std_msgs/msg/String", True),
              "measurements": ("/vegplan/measurements", "std_msgs/msg/String", False)}

    def __init__(self, dp: Any, keys: tuple[str, ...] = tuple(TOPICS)) -> None:
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.ts = typestore()
        self.r = {}
        for k in keys:
            name, msgtype, latched = self.TOPICS[k]
            self.r[k] = DataReader(dp, Topic(dp, "rt" + name, dds_type(msgtype, self.ts)), qos(True, latched, None))
        self.got: dict[str, list[tuple[Any, bytes, int]]] = {k: [] for k in keys}

    def poll(self) -> None:
        for k, r in self.r.items():
            msgtype = self.TOPICS[k][1]
            for data, src in take_raw(r):
                self.got[k].append((self.ts.deserialize_cdr(data, msgtype), data, src))

    def wait_for(self, cond: Any, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.poll()
            if cond(self):
                return True
            time.sleep(0.02)
        self.poll()
        return bool(cond(self))


if __name__ == "__main__":  # python ros2ends.py robot BAG DOMAIN SPEED
    if sys.argv[1] == "robot":
        sys.exit(replay(Path(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])))
    sys.exit(2)
