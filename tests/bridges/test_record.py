"""Missions recorded as MCAP, read back with the mcap reader and the ROS 2 (CDR) decoder and
checked against the mission report."""

import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from vegplan.bridges import BridgeError
from vegplan.bridges.record import record_mission
from vegplan.geometry.footprint import HUSKY
from vegplan.mission import Ended, Measured, MissionConfig, Planned, iter_mission, run_mission


def read_back(path):
    """{topic: [(log_time_ns, schema name, decoded message)]} and the file's profile."""
    out = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        profile = reader.get_header().profile
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            out.setdefault(channel.topic, []).append((message.log_time, schema.name, decoded))
    return out, profile


def stamp_s(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "field.mcap"
    config = MissionConfig("field", simulator="kinematic", seed=0)
    maps = []  # the costmap as each Planned event saw it
    events = []
    for ev in record_mission(iter_mission(config), path):
        events.append(ev)
        if isinstance(ev, Planned):
            maps.append((ev.t_s, ev.field.version, ev.field.costs.copy(), ev.field.resolution, ev.field.origin))
    report = events[-1].report
    topics, profile = read_back(path)
    return path, events, report, maps, topics, profile


def test_every_topic_decodes_with_its_ros2_type(recorded):
    _, _, _, _, topics, profile = recorded
    assert profile == "ros2"
    want = {"/map": "nav_msgs/msg/OccupancyGrid", "/plan": "nav_msgs/msg/Path", "/odom": "nav_msgs/msg/Odometry",
            "/cmd_vel": "geometry_msgs/msg/TwistStamped", "/footprint": "geometry_msgs/msg/PolygonStamped",
            "/measurements": "std_msgs/msg/String", "/beliefs": "std_msgs/msg/String",
            "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
            "/robot_description": "std_msgs/msg/String", "/obstacles": "visualization_msgs/msg/MarkerArray",
            "/measured": "visualization_msgs/msg/MarkerArray", "/clock": "rosgraph_msgs/msg/Clock"}
    fixed = {t: msgs[0][1] for t, msgs in topics.items() if t.count("/") == 1}
    assert fixed == want
    typed = {t for t in topics if t.count("/") > 1}
    assert {"/beliefs/grass/mean", "/beliefs/grass/std", "/measurements/grass/measured_slowdown"} <= typed
    assert all(topics[t][0][1] == "std_msgs/msg/Float64" for t in typed)
    frames = {"/odom": "odom", "/cmd_vel": "base_link"}
    for topic, msgs in topics.items():
        times = [m[0] for m in msgs]
        assert times == sorted(times)
        for log_ns, _, msg in msgs:
            if hasattr(msg, "header"):
                assert msg.header.frame_id == frames.get(topic, "map") and abs(stamp_s(msg.header) * 1e9 - log_ns) < 2


def test_odometry_footprint_and_commands_follow_the_trajectory(recorded):
    _, _, report, _, topics, _ = recorded
    tr = report.trajectory
    odom, cmd, fp = topics["/odom"], topics["/cmd_vel"], topics["/footprint"]
    assert len(odom) == len(cmd) == len(fp) == len(tr) > 100
    for k in (0, len(tr) // 3, len(tr) - 1):
        t, x, y, yaw, v_cmd, v_ach = tr[k]
        _, _, o = odom[k]
        assert math.isclose(stamp_s(o.header), t, abs_tol=1e-9)
        assert (o.pose.pose.position.x, o.pose.pose.position.y) == (x, y)
        q = o.pose.pose.orientation
        assert math.isclose(2 * math.atan2(q.z, q.w), math.atan2(math.sin(yaw), math.cos(yaw)), abs_tol=1e-12)
        assert o.twist.twist.linear.x == v_ach and o.child_frame_id == "base_link"
        assert cmd[k][2].twist.linear.x == v_cmd
        pts = np.array([[p.x, p.y] for p in fp[k][2].polygon.points])
        np.testing.assert_allclose(pts, HUSKY.corners(x, y, yaw), atol=1e-5)  # float32 points
    assert any(m[2].twist.twist.linear.x < m_c[2].twist.linear.x - 0.05 for m, m_c in zip(odom, cmd))  # slowed


def test_plans_and_maps_match_the_events(recorded):
    _, events, report, maps, topics, _ = recorded
    planned = [e for e in events if isinstance(e, Planned)]
    plans = topics["/plan"]
    assert len(plans) == len(planned) == report.replans + 1
    for ev, (log_ns, _, msg) in zip(planned, plans):
        assert math.isclose(log_ns * 1e-9, ev.t_s, abs_tol=1e-9)
        got = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses])
        np.testing.assert_allclose(got, ev.path)
    # one map per distinct costmap the planner saw
    distinct = [m for i, m in enumerate(maps) if i == 0 or m[1] != maps[i - 1][1]]
    grids = topics["/map"]
    assert len(grids) == len(distinct) >= 2
    for (t, _, costs, res, origin), (log_ns, _, g) in zip(distinct, grids):
        assert math.isclose(log_ns * 1e-9, t, abs_tol=1e-9)
        assert (g.info.height, g.info.width) == costs.shape
        assert math.isclose(g.info.resolution, res, rel_tol=1e-6)
        assert (g.info.origin.position.x, g.info.origin.position.y) == origin
        data = np.array(g.data, dtype=int).reshape(costs.shape)  # row-major from the lower-left cell
        np.testing.assert_array_equal(data == 100, costs >= 250)  # as the Nav2 export: lethal from 250
        np.testing.assert_array_equal(data == 0, costs == 0)
        veg = (costs > 0) & (costs < 250)
        assert np.all(np.abs(data[veg] * 2.54 - costs[veg]) < 2.54 + 1e-9)


def test_measurements_and_beliefs_are_json_matching_the_report(recorded):
    _, events, report, _, topics, _ = recorded
    meas = [json.loads(m[2].data) for m in topics["/measurements"]]
    assert len(meas) == len(report.measurements) == sum(isinstance(e, Measured) for e in events) >= 1
    for got, want in zip(meas, report.measurements):
        assert got == json.loads(json.dumps(want))
    beliefs = [json.loads(m[2].data) for m in topics["/beliefs"]]
    assert len(beliefs) == len(report.measurements) + 1 and beliefs[0]["t_s"] == 0.0
    for name, h in report.belief_history.items():
        assert beliefs[0]["beliefs"][name] == {"mean": h[0][1], "std": h[0][2]}
    last = beliefs[-1]["beliefs"]
    for name, b in report.beliefs.items():
        if name in last:
            assert math.isclose(last[name]["mean"], b.mean) and math.isclose(last[name]["std"], b.std)


def test_the_recorder_passes_events_through_unchanged(recorded):
    _, events, report, _, _, _ = recorded
    again = run_mission(MissionConfig("field", simulator="kinematic", seed=0))
    assert isinstance(events[-1], Ended)
    assert again.to_dict(trajectory=True)["measurements"] == report.to_dict(trajectory=True)["measurements"]
    np.testing.assert_array_equal(again.trajectory, report.trajectory)


def test_a_mission_that_raises_or_stops_early_leaves_no_file(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"an older recording")

    def failing():
        for ev in iter_mission(MissionConfig("boxed_in", simulator="kinematic")):
            yield ev
            if isinstance(ev, Planned):
                raise RuntimeError("simulator crashed")

    with pytest.raises(RuntimeError):
        for _ in record_mission(failing(), path):
            pass
    gen = record_mission(iter_mission(MissionConfig("boxed_in", simulator="kinematic")), path)
    next(gen)
    gen.close()
    assert path.read_bytes() == b"an older recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
    # a consumer that stops at Ended (as run_mission does) still gets the file
    for ev in record_mission(iter_mission(MissionConfig("boxed_in", simulator="kinematic")), path):
        if isinstance(ev, Ended):
            break
    assert read_back(path)[1] == "ros2"


@pytest.mark.parametrize("name, match", [("run.bag", "ending in .mcap"), ("nope/run.mcap", "does not exist")])
def test_bad_record_paths_fail_before_the_mission(tmp_path, name, match):
    with pytest.raises(BridgeError, match=match):
        record_mission(iter(()), tmp_path / name)
