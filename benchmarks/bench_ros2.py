"""``vegplan ros2`` live: the latency from the odometry sample that completes a measurement to the
published costmap update, and the node's CPU per second of robot time at 50 Hz odometry.

A robot (this process, a DDS participant on loopback only) drives ``resistance_zone`` row after
row in real time: ``/odom`` at 50 Hz, ``/cmd_vel`` at 20 Hz (TwistStamped, and plain Twist: times
from each message's DDS source timestamp), slowed in the grass.
The node runs as ``vegplan ros2`` in its own process. A subscriber here stamps the arrival of each
``/vegplan/costmap_updates`` (or whole ``/vegplan/costmap``) and ``/vegplan/measurements``
message; the latency is its arrival minus the moment the odometry sample it is stamped with was
written. The node's CPU (user + system, every thread, from ``/proc``) is read over the drive.
The drive's change of row is a jump of 2 m (the mowing drive of ``bench_learn_bag.py``): the node
counts it as an odometry jump, as it should.

    python benchmarks/bench_ros2.py [--seconds 45] [--repeat 3] [--cmd both|stamped|twist] [--domain-id N]

Targets: the update within 50 ms at the median, at most 10 % of one core.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md
from bench_learn_bag import mow

from vegplan.bridges.ros2 import LOCALHOST_CONFIG


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _patchy(d: dict[str, np.ndarray]) -> np.ndarray:
    """The achieved speed with each grass patch slowing the robot by its own amount (0.08 to 0.44),
    so that each new patch measured changes the grid."""
    from vegplan.scenario import load_scenario

    sc = load_scenario("resistance_zone")
    centres = np.array([np.asarray(o.vertices, dtype=float).mean(axis=0) for o in sc.obstacles if o.type == "grass"])
    dist = np.hypot(centres[None, :, 0] - d["x"][:, None], centres[None, :, 1] - d["y"][:, None])
    k = dist.argmin(axis=1)
    return np.where(dist.min(axis=1) < 1.4, 1.0 - (0.08 + 0.04 * k), 1.0)


def _messages(seconds: float, stamped: bool = True) -> list[tuple[float, str, bytes]]:
    """The drive as (time from its start in s, topic, CDR bytes), in time order."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    d = mow(seconds / 3600.0)
    d["v"] = _patchy(d)
    t0 = d["t"][0]
    zero = np.zeros(36)

    def header(t: float, frame: str):
        ns = round(t * 1e9)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                        frame_id=frame)

    def vec(x=0.0, y=0.0, z=0.0):
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    out = []
    for t in d["cmd_t"]:
        tw = T["geometry_msgs/msg/Twist"](linear=vec(1.0), angular=vec())
        if stamped:
            m = T["geometry_msgs/msg/TwistStamped"](header=header(t, "base_link"), twist=tw)
            out.append((t - t0, "/cmd_vel", bytes(ts.serialize_cdr(m, "geometry_msgs/msg/TwistStamped"))))
        else:
            out.append((t - t0, "/cmd_vel", bytes(ts.serialize_cdr(tw, "geometry_msgs/msg/Twist"))))
    for t, x, y, yaw, v in zip(d["t"], d["x"], d["y"], d["yaw"], d["v"]):
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)))
        m = T["nav_msgs/msg/Odometry"](
            header=header(t, "odom"), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=zero),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(v), angular=vec()), covariance=zero))
        out.append((t - t0 + 1e-6, "/odom", bytes(ts.serialize_cdr(m, "nav_msgs/msg/Odometry"))))
    out.sort(key=lambda m: m[0])
    return out


def run_once(msgs: list[tuple[float, str, bytes]], domain: int, folder: Path, stamped: bool = True) -> dict[str, object]:
    from cyclonedds._clayer import ddspy_take, ddspy_write
    from cyclonedds.core import InstanceState, Listener, SampleState, ViewState
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from vegplan.bridges._ros2msgs import dds_type
    from vegplan.bridges.ros2 import _qos

    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg("std_msgs/Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\n"
                                   "int8[] data\n", "map_msgs/msg/OccupancyGridUpdate"))
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    out, err = folder / "node.out", folder / "node.err"
    node = subprocess.Popen([sys.executable, "-m", "vegplan", "ros2", "resistance_zone",
                             *(["--twist-stamped"] if stamped else []), "--domain-id", str(domain), "--json", "--params-file", str(folder / "p.yaml")],
                            stdout=out.open("wb"), stderr=err.open("wb"), env=env, cwd=folder)
    try:
        while "listening" not in err.read_text(errors="replace"):
            if node.poll() is not None:
                raise RuntimeError(err.read_text())
            time.sleep(0.1)
        dom = Domain(domain, LOCALHOST_CONFIG)
        dp = DomainParticipant(domain)
        arrivals: dict[str, list[tuple[int, int]]] = {"grid": [], "measurement": []}
        lock = threading.Lock()
        mask = SampleState.Any | ViewState.Any | InstanceState.Any

        def on_data(reader: DataReader) -> None:
            now = time.perf_counter_ns()
            got = ddspy_take(reader._ref, mask, 64)
            kind, msgtype = reader._vegplan_kind
            with lock:
                for data, info in ([] if isinstance(got, int) else got):
                    if not info.valid_data:
                        continue
                    if msgtype == "std_msgs/msg/String":
                        s = json.loads(ts.deserialize_cdr(data, msgtype).data)["stamp"]
                    else:
                        s = ts.deserialize_cdr(data, msgtype).header.stamp
                        s = {"sec": s.sec, "nanosec": s.nanosec}
                    arrivals[kind].append((s["sec"] * 10**9 + s["nanosec"], now))

        readers = []
        for topic, msgtype, kind, latched in (("/vegplan/costmap_updates", "map_msgs/msg/OccupancyGridUpdate", "grid", False),
                                              ("/vegplan/costmap", "nav_msgs/msg/OccupancyGrid", "grid", True),
                                              ("/vegplan/measurements", "std_msgs/msg/String", "measurement", False)):
            r = DataReader(dp, Topic(dp, "rt" + topic, dds_type(msgtype)), _qos(True, latched, None),
                           listener=Listener(on_data_available=on_data))
            r._vegplan_kind = (kind, msgtype)
            readers.append(r)
        writers = {t: DataWriter(dp, Topic(dp, "rt" + t, dds_type(m)), _qos(True, False, 100))
                   for t, m in (("/cmd_vel", "geometry_msgs/msg/TwistStamped" if stamped else "geometry_msgs/msg/Twist"),
                                ("/odom", "nav_msgs/msg/Odometry"))}
        end = time.monotonic() + 30
        while any(w.get_publication_matched_status().current_count == 0 for w in writers.values()):
            if time.monotonic() > end:
                raise RuntimeError("the node's subscriptions did not match")
            time.sleep(0.05)
        time.sleep(0.5)
        sent: dict[int, int] = {}
        cpu0, w0 = _cpu_s(node.pid), time.monotonic()
        for t, topic, data in msgs:
            delay = w0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if topic == "/odom":
                sent[_stamp(data)] = time.perf_counter_ns()
            ddspy_write(writers[topic]._ref, data)
        robot_s = msgs[-1][0]
        time.sleep(0.3)
        cpu = _cpu_s(node.pid) - cpu0
        wall = time.monotonic() - w0
        node.send_signal(signal.SIGINT)
        node.wait(30)
        summary = json.loads(out.read_text())
        del readers, writers, dp, dom
    finally:
        if node.poll() is None:
            node.kill()
            node.wait(10)
    lat = {k: [(now - sent[s]) * 1e-6 for s, now in v if s in sent] for k, v in arrivals.items()}
    return {"robot_s": robot_s, "wall_s": wall, "cpu_s": cpu, "grid_ms": lat["grid"], "measurement_ms": lat["measurement"],
            "measurements": summary["measurements"], "updates": summary["costmap_updates"], "bad": summary["bad"],
            "samples": summary["samples"], "odom": sum(1 for m in msgs if m[1] == "/odom")}


def _stamp(cdr: bytes) -> int:
    sec, nsec = np.frombuffer(cdr, dtype="<i4", count=1, offset=4)[0], np.frombuffer(cdr, dtype="<u4", count=1, offset=8)[0]
    return int(sec) * 10**9 + int(nsec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=45.0, help="robot time of each drive (s, real time)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cmd", choices=("both", "stamped", "twist"), default="both",
                    help="/cmd_vel as TwistStamped, plain Twist, or both one after the other (default)")
    ap.add_argument("--domain-id", type=int, default=150 + os.getpid() % 60)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; resistance_zone, {args.seconds:g} s "
          f"of robot time in real time, /odom 50 Hz, /cmd_vel 20 Hz; {args.repeat} runs each")
    print("| /cmd_vel | figure | median | p99 | max | n | target |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    bad = []
    for stamped in {"both": (True, False), "stamped": (True,), "twist": (False,)}[args.cmd]:
        name = "TwistStamped" if stamped else "Twist"
        msgs = _messages(args.seconds, stamped)
        runs = []
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.repeat):
                runs.append(run_once(msgs, args.domain_id, Path(tmp), stamped))
                r = runs[-1]
                print(f"<!-- {name} run {k + 1}: {r['samples']} of {r['odom']} odometry messages sampled, "
                      f"{r['measurements']} measurements, {len(r['grid_ms'])} costmap messages -->")
        grid = [x for r in runs for x in r["grid_ms"]]
        meas = [x for r in runs for x in r["measurement_ms"]]
        cpu = [r["cpu_s"] / r["robot_s"] for r in runs]
        for fig, xs, target in (("odometry -> costmap update (ms)", grid, "<= 50 median"),
                                ("odometry -> measurement message (ms)", meas, "")):
            if xs:
                print(f"| {name} | {fig} | {np.median(xs):.1f} | {np.percentile(xs, 99):.1f} | {max(xs):.1f} | "
                      f"{len(xs)} | {target} |")
        print(f"| {name} | node CPU per second of robot time (% of one core) | {np.median(cpu) * 100:.1f} | | "
              f"{max(cpu) * 100:.1f} | {len(cpu)} | <= 10 |")
        print(f"| {name} | odometry messages sampled (of those sent) | {statistics.median(r['samples'] / r['odom'] for r in runs):.3f} "
              f"| | | {len(runs)} | 1 |")
        bad += [(name, r["bad"]) for r in runs if r["bad"]]
    print(f"\nbad input counted by the node: {bad or 'none'}")


if __name__ == "__main__":
    with _results.recorded("bench_ros2"):
        main()
