"""How long ``vegplan learn`` takes on an hour-long bag (50 Hz odometry, 20 Hz commands).

The bag is written with rosbags' own rosbag2 writer (mcap storage, or ``--storage sqlite3``) into
a temporary folder: a robot mowing ``resistance_zone`` row after row for an hour, commanded
1 m/s, slowed to 0.88 m/s in the grass. Then :func:`vegplan.bridges.bag.learn_from_bags` is timed
(reading, sampling, contact sensing, the meter and the learner), best of ``--repeat`` runs.

    python benchmarks/bench_learn_bag.py [--hours 1] [--storage mcap] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

import _results  # benchmarks/_results.py: writes this run's figures into docs/results.md


def mow(hours: float, odom_hz: float = 50.0, cmd_hz: float = 20.0) -> dict[str, np.ndarray]:
    """The drive: rows 2 m apart across the field, turning at each end, for ``hours``."""
    from vegplan.scenario import load_scenario

    sc = load_scenario("resistance_zone")
    grass = [np.asarray(o.vertices, dtype=float) for o in sc.obstacles if o.type == "grass"]
    centres = np.array([g.mean(axis=0) for g in grass])
    n = int(hours * 3600 * odom_hz)
    dt = 1.0 / odom_hz
    t = np.arange(n) * dt
    x = np.empty(n)
    y = np.empty(n)
    yaw = np.empty(n)
    v = np.empty(n)
    px, py, heading, row = -8.0, -8.0, 0.0, 0
    for k in range(n):
        near = np.min(np.hypot(centres[:, 0] - px, centres[:, 1] - py)) < 1.4
        speed = 0.88 if near else 1.0
        x[k], y[k], yaw[k], v[k] = px, py, heading, speed
        px += speed * dt * math.cos(heading)
        if (heading == 0.0 and px > 8.0) or (heading == math.pi and px < -8.0):  # next row
            row = (row + 1) % 9
            py = -8.0 + 2.0 * row
            heading = math.pi - heading
    cmd_t = np.arange(0.0, t[-1] + 1.0 / cmd_hz, 1.0 / cmd_hz)
    return {"t": 1_700_000_000.0 + t, "x": x, "y": y, "yaw": yaw, "v": v, "cmd_t": 1_700_000_000.0 + cmd_t}


def write(folder: Path, d: dict[str, np.ndarray], storage: str) -> Path:
    """Write the drive with rosbags' rosbag2 writer: ``/odom`` and ``/cmd_vel`` (Twist)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    zero = np.zeros(36)
    path = folder / "hour"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP if storage == "mcap"
                else StoragePlugin.SQLITE3) as w:
        odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        cmd = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts)
        V = T["geometry_msgs/msg/Vector3"]
        tw = ts.serialize_cdr(T["geometry_msgs/msg/Twist"](linear=V(x=1.0, y=0.0, z=0.0),
                                                           angular=V(x=0.0, y=0.0, z=0.0)), "geometry_msgs/msg/Twist")
        cmd_ns = np.round(d["cmd_t"] * 1e9).astype(np.int64)
        j = 0
        for t, x, y, yaw, v in zip(d["t"], d["x"], d["y"], d["yaw"], d["v"]):
            ns = round(t * 1e9)
            while j < len(cmd_ns) and cmd_ns[j] <= ns:
                w.write(cmd, int(cmd_ns[j]), tw)
                j += 1
            msg = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                                  w=math.cos(yaw / 2))), covariance=zero),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                    linear=V(x=float(v), y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=0.0)), covariance=zero))
            w.write(odom, ns, ts.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    from vegplan.bridges.bag import learn_from_bags, read_bag

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        bag = write(Path(tmp), mow(a.hours), a.storage)
        print(f"wrote {a.hours:g} h ({a.storage}) in {time.perf_counter() - t0:.1f} s")
        best_read = best = math.inf
        for _ in range(max(1, a.repeat)):
            t0 = time.perf_counter()
            read_bag(bag)
            best_read = min(best_read, time.perf_counter() - t0)
            t0 = time.perf_counter()
            r = learn_from_bags([bag], "resistance_zone")
            best = min(best, time.perf_counter() - t0)
        grass = r.beliefs["grass"]
        print(f"samples {len(r.bags[0])}, measurements {len(r.measurements)}, grass N({grass.mean:.1f}, "
              f"{grass.std:.1f})")
        print(f"read_bag {best_read:.2f} s, learn_from_bags {best:.2f} s (best of {a.repeat})")


if __name__ == "__main__":
    with _results.recorded("bench_learn_bag"):
        main()
