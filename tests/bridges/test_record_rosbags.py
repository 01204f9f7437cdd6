"""Recordings read back with an independent library, rosbags (``AnyReader`` on the ``.mcap`` file
and on the rosbag2 folder), every message decoded with rosbags' own ROS 2 Humble type store (not
with the schemas in the file), and checked against the mission report."""

import math
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.interfaces import QosDurability  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from vegplan import load_scenario  # noqa: E402
from vegplan.bridges import BridgeError  # noqa: E402
from vegplan.bridges.nav2 import occupancy_from_cost  # noqa: E402
from vegplan.bridges.record import LATCHED, record_mission  # noqa: E402
from vegplan.mission import Ended, Measured, MissionConfig, Planned, iter_mission  # noqa: E402

HUMBLE = get_typestore(Stores.ROS2_HUMBLE)


def read_all(source):
    """{topic: [(t_ns, msgtype, decoded)]}, {topic: qos list}, and the reader's metadata."""
    out, qos = {}, {}
    with AnyReader([Path(source)], default_typestore=HUMBLE) as reader:
        times = []
        for conn in reader.connections:
            qos[conn.topic] = conn.ext.offered_qos_profiles
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, conn.msgtype, HUMBLE.deserialize_cdr(raw, conn.msgtype)))
            times.append(t)
        assert times == sorted(times)  # the reader merges the out-of-order chunks
        count = reader.message_count
    return out, qos, count


@pytest.fixture(scope="module")
def missions(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    config = MissionConfig("field", simulator="kinematic", seed=0)
    runs = {}
    for target in (d / "field.mcap", str(d / "field") + "/"):
        maps, events = [], []
        for ev in record_mission(iter_mission(config), target):
            events.append(ev)
            if isinstance(ev, Planned):
                maps.append((ev.field.version, ev.field.costs.copy()))
        runs[Path(target).name] = (Path(target), events, maps)
    return runs


@pytest.mark.parametrize("name", ["field.mcap", "field"])
def test_rosbags_reads_every_message_with_its_humble_type(missions, name):
    path, events, maps = missions[name]
    if name == "field":
        assert sorted(p.name for p in path.iterdir()) == ["field_0.mcap", "metadata.yaml"]
    topics, qos, count = read_all(path)
    report = events[-1].report
    n = len(report.trajectory)
    assert count == sum(len(v) for v in topics.values())
    assert {t: v[0][1] for t, v in topics.items() if t.count("/") == 1} == {
        "/map": "nav_msgs/msg/OccupancyGrid", "/plan": "nav_msgs/msg/Path", "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage", "/robot_description": "std_msgs/msg/String",
        "/odom": "nav_msgs/msg/Odometry", "/cmd_vel": "geometry_msgs/msg/TwistStamped",
        "/footprint": "geometry_msgs/msg/PolygonStamped", "/obstacles": "visualization_msgs/msg/MarkerArray",
        "/measured": "visualization_msgs/msg/MarkerArray", "/measurements": "std_msgs/msg/String",
        "/beliefs": "std_msgs/msg/String", "/clock": "rosgraph_msgs/msg/Clock"}
    # QoS on every channel: transient-local for the latched ones
    for topic, profiles in qos.items():
        assert len(profiles) == 1
        want = QosDurability.TRANSIENT_LOCAL if topic in LATCHED else QosDurability.VOLATILE
        assert profiles[0].durability == want, topic
    assert {"/map", "/tf_static", "/robot_description"} <= LATCHED
    # /tf: map -> odom -> base_link at the control rate, /odom in odom (REP-105)
    assert len(topics["/tf"]) == len(topics["/odom"]) == n
    for k in (0, n // 2, n - 1):
        t, x, y, yaw, _, ach = report.trajectory[k]
        tfs = topics["/tf"][k][2].transforms
        assert [(f.header.frame_id, f.child_frame_id) for f in tfs] == [("map", "odom"), ("odom", "base_link")]
        assert tfs[0].transform.rotation.w == 1.0 and tfs[0].transform.translation.x == 0.0
        b = tfs[1].transform
        assert (b.translation.x, b.translation.y) == (x, y)
        assert math.isclose(2 * math.atan2(b.rotation.z, b.rotation.w), math.atan2(math.sin(yaw), math.cos(yaw)),
                            abs_tol=1e-12)
        assert topics["/tf"][k][0] == round(t * 1e9)
        o = topics["/odom"][k][2]
        assert o.header.frame_id == "odom" and o.child_frame_id == "base_link" and o.twist.twist.linear.x == ach
    # /tf_static links every frame of the URDF in /robot_description to base_link
    import xml.etree.ElementTree as ET

    urdf = ET.fromstring(topics["/robot_description"][0][2].data)
    links = {link.get("name") for link in urdf.iter("link")}
    static = topics["/tf_static"][0][2].transforms
    children = {f.child_frame_id for f in static}
    assert links - {"base_link"} == children and "base_footprint" in children
    parents = {f.child_frame_id: f.header.frame_id for f in static}
    for link in children:  # each chain ends at base_link
        seen = link
        while seen != "base_link":
            seen = parents[seen]
    # /map: one per distinct costmap, streamed; occupancy as the Nav2 export
    distinct = [c for i, (v, c) in enumerate(maps) if i == 0 or v != maps[i - 1][0]]
    assert len(topics["/map"]) == len(distinct) >= 2
    for (_, _, g), costs in zip(topics["/map"], distinct):
        assert (g.info.height, g.info.width) == costs.shape
        np.testing.assert_array_equal(g.data.reshape(costs.shape), occupancy_from_cost(costs))
    # obstacles coloured by type; measured instances
    s = load_scenario("field")
    markers = topics["/obstacles"][0][2].markers
    assert len(markers) == len(s.obstacles) and {m.ns for m in markers} == set(s.obstacle_types())
    colour = {}
    for m, o in zip(markers, s.obstacles):
        assert m.type == 4 and len(m.points) == len(o.vertices) + 1 and m.header.frame_id == "map"
        colour.setdefault(o.type, (m.color.r, m.color.g, m.color.b))
        assert (m.color.r, m.color.g, m.color.b) == colour[o.type]
    assert len(set(colour.values())) == len(colour)
    measured = [e for e in events if isinstance(e, Measured)]
    assert len(topics["/measured"]) == len(measured) >= 1
    shown = {}  # what a viewer holds at the end: each (ns, id) as last sent (ADD replaces)
    for (_, _, arr), e in zip(topics["/measured"], measured):
        assert {(m.ns, m.id) for m in arr.markers} == {("measured", e.measurement.obstacle),
                                                      ("measured_label", e.measurement.obstacle)}
        shown.update(((m.ns, m.id), m) for m in arr.markers)
    last = list(shown.values())
    assert {m.id for m in last if m.ns == "measured"} == {e.measurement.obstacle for e in measured}
    assert all(m.type == 11 and len(m.points) % 3 == 0 and len(m.points) for m in last if m.ns == "measured")
    # typed numeric channels for plots
    for m in report.measurements:
        got = [v for t, _, v in topics[f"/measurements/{m['type']}/measured_slowdown"] if t == round(m["t_s"] * 1e9)]
        assert m["measured_slowdown"] in [v.data for v in got]
    for name, h in report.belief_history.items():
        means = [v.data for _, _, v in topics[f"/beliefs/{name}/mean"]]
        stds = [v.data for _, _, v in topics[f"/beliefs/{name}/std"]]
        assert means[0] == h[0][1] and stds[0] == h[0][2] and means[-1] == h[-1][1]


def test_mcap_metadata_record_and_rosbag2_metadata(missions):
    from mcap.reader import make_reader

    path, events, _ = missions["field.mcap"]
    with open(path, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    report = events[-1].report
    v = meta["vegplan"]
    assert (v["scenario"], v["seed"], v["planner"], v["frame"]) == ("field", "0", report.planner, "map")
    s = load_scenario("field")
    assert v["map_origin_xy_m"] == f"{s.origin[0]!r} {s.origin[1]!r}"
    import yaml

    folder, events, _ = missions["field"]
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 5 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["field_0.mcap"]
    topics, _, _ = read_all(folder)
    assert info["message_count"] == sum(len(v) for v in topics.values())
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {t: len(v) for t, v in topics.items()}
    assert info["duration"]["nanoseconds"] == round(events[-1].report.trajectory[-1, 0] * 1e9)


def test_a_failed_mission_leaves_no_folder(tmp_path):
    def failing():
        for ev in iter_mission(MissionConfig("boxed_in", simulator="kinematic")):
            yield ev
            if isinstance(ev, Planned):
                raise RuntimeError("simulator crashed")

    with pytest.raises(RuntimeError):
        for _ in record_mission(failing(), str(tmp_path / "bag") + "/"):
            pass
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BridgeError, match="new or empty"):
        record_mission(iter(()), tmp_path / "full")
    # an empty existing folder is a rosbag2 target too
    (tmp_path / "empty").mkdir()
    assert any(isinstance(e, Ended) for e in record_mission(
        iter_mission(MissionConfig("boxed_in", simulator="kinematic")), tmp_path / "empty"))
    assert sorted(p.name for p in (tmp_path / "empty").iterdir()) == ["empty_0.mcap", "metadata.yaml"]
