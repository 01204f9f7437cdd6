"""``vegplan ros2``: the node's learning against ``vegplan learn`` on the same recording, its
handling of hostile input, and, over DDS on loopback only, a robot process (a second participant)
replaying a recorded mission to the node while a subscriber decodes what the node publishes with
rosbags' typestore (not vegplan's types)."""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rosbags")

sys.path.insert(0, str(Path(__file__).parent))
import bagdrives as bd
import ros2ends as ends

from vegplan.bridges import BridgeError
from vegplan.bridges.bag import learn_from_bags
from vegplan.bridges.ros2 import LOCALHOST_CONFIG, Topics, TopicLearner, check_topic_name, dds_config, domain_id
from vegplan.cli import main

SCENARIO = "resistance_zone"
HERE = Path(__file__).parent
ROOT = HERE.parents[1]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A kinematic mission recorded as a rosbag2 folder (``/cmd_vel`` TwistStamped, ``/odom``, ``/tf``)."""
    rec = tmp_path_factory.mktemp("rec") / "rec"
    assert main(["run", SCENARIO, "--sim", "kinematic", "--record", f"{rec}/", "--no-plot", "-q"]) == 0
    return rec


@pytest.fixture(scope="module")
def learnt(recording: Path):
    """``vegplan learn`` on the recording: the reference."""
    return learn_from_bags([recording], SCENARIO)


def _feed(tl: TopicLearner, msgs: list[tuple[int, str, bytes]]) -> None:
    for ts, topic, data in msgs:
        if topic == "/cmd_vel":
            tl.on_cmd(data, ts)
        elif topic == "/odom":
            tl.on_odom(data, ts)
        else:
            tl.on_tf(data, ts, static=topic == "/tf_static")


def _same_file(a, b) -> bool:
    """Belief files (JSON data) the same but for the rounding of a shared file's merge (its
    natural parameters added and taken back: 1e-12 relative); counts, names and keys exactly."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_file(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_file(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return a == pytest.approx(b, rel=1e-12, abs=1e-12)
    return a == b


def _grid(msg) -> np.ndarray:
    return np.asarray(msg.data, dtype=np.int8).reshape(msg.info.height, msg.info.width)


def _export_grid(tmp_path: Path, costs: np.ndarray) -> np.ndarray:
    """The occupancy Nav2's map_server reads from ``vegplan export``'s files for these costs: the
    PGM decoded with map_server's arithmetic, rows from the bottom."""
    from PIL import Image

    from vegplan.bridges.nav2 import write_nav2_map
    from vegplan.costmap import costmap_for
    from vegplan.maps.nav2 import decode_pixels
    from vegplan.scenario import load_scenario

    files = write_nav2_map(costmap_for(load_scenario(SCENARIO), costs).field, tmp_path, "m", params=False)
    pixels = np.asarray(Image.open(files.image))
    return decode_pixels(pixels, "scale")[::-1].astype(np.int8)


def _forced(costs: np.ndarray) -> np.ndarray:
    """Solids and lethal plans at 254, as the export forces them."""
    from vegplan.scenario import load_scenario

    sc = load_scenario(SCENARIO)
    solid = np.array([sc.types[t].solid for t in sc.obstacle_types()])
    c = np.clip(costs, 0.0, 254.0)
    return np.where(solid | (c >= 254.0), 254.0, c)


# -- without DDS ---------------------------------------------------------------------------------------


def test_fed_the_recording_the_node_learns_what_vegplan_learn_learns(recording, learnt, tmp_path):
    """Same messages, same beliefs (to the bit), same planned costs; the first grid is the export's."""
    from vegplan.bridges.nav2 import export_costs
    from vegplan.scenario import load_scenario

    out: list[tuple[str, bytes]] = []
    tl = TopicLearner(SCENARIO, lambda k, b: out.append((k, b)), stamped=True)
    tl.start()
    _feed(tl, ends.bag_messages(recording))
    tl.finish()
    assert learnt.measurements and tl.beliefs.to_json() == learnt.beliefs.to_json()
    assert [m.t_s for m in tl.feeder.measurements] == [m.t_s for m in learnt.measurements]
    np.testing.assert_array_equal(tl.core.planned_costs, learnt.planned_costs)
    ts = ends.typestore()
    grids = [ts.deserialize_cdr(b, "nav_msgs/msg/OccupancyGrid") for k, b in out if k == "costmap"]
    first = _export_grid(tmp_path, export_costs(load_scenario(SCENARIO)))
    np.testing.assert_array_equal(_grid(grids[0]), first)
    np.testing.assert_array_equal(_grid(grids[-1]), _export_grid(tmp_path, _forced(learnt.planned_costs)))
    assert not np.array_equal(first, _grid(grids[-1]))  # it learnt something the grid shows
    beliefs = [json.loads(ts.deserialize_cdr(b, "std_msgs/msg/String").data) for k, b in out if k == "beliefs"]
    assert beliefs[-1] == json.loads(json.dumps(learnt.beliefs.to_json()))
    assert sum(k == "measurements" for k, _ in out) == len(learnt.measurements)


def _msgs(ts, drive: bd.Drive) -> list[tuple[int, str, bytes]]:
    """A drive's stamped commands and odometry as CDR bytes from rosbags' serializer, in time order."""
    out = []
    for t, v, w in zip(drive.cmd_t, drive.cmd_v, drive.cmd_w):
        m = ts.types["geometry_msgs/msg/TwistStamped"](header=bd._header(ts, t, "base_link", False),
                                                         twist=bd._twist(ts, float(v), float(w)))
        out.append((round(t * 1e9), "/cmd_vel", bytes(ts.serialize_cdr(m, "geometry_msgs/msg/TwistStamped"))))
    for t, x, y, yaw, v in zip(drive.odom_t, drive.x, drive.y, drive.yaw, drive.v):
        m = bd._odometry(ts, float(t), float(x), float(y), float(yaw), float(v), False)
        out.append((round(t * 1e9) + 1, "/odom", bytes(ts.serialize_cdr(m, "nav_msgs/msg/Odometry"))))
    out.sort(key=lambda m: m[0])
    return out


def _one_zone(tmp_path: Path) -> Path:
    """The bag tests' one-zone scenario, written as a TOML file."""
    p = tmp_path / "one_zone.toml"
    p.write_text(bd.SCENARIO)
    return p


def _clean_drive(tmp_path: Path) -> tuple[Path, Any, list[Any]]:
    """The one-zone scenario, rosbags' typestore and the straight drive's messages."""
    ts = ends.typestore()
    return _one_zone(tmp_path), ts, _msgs(ts, bd.straight_drive())


def test_hostile_input_is_counted_logged_once_and_skipped(tmp_path, caplog):
    """Malformed bytes, NaN twists and odometry, odometry out of order, repeated, jumping, a clock
    that goes back: each counted, logged once, skipped; the drive around them is still learnt, as
    the clean drive is. A /tf of other frames (odom -> base_link) is ordinary traffic: not counted."""
    p, ts, clean = _clean_drive(tmp_path)
    ref = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(ref, clean)
    assert ref.feeder.measurements and not ref.bad

    odom = [m for m in clean if m[1] == "/odom"]
    t_mid, _, od_mid = odom[len(odom) // 2]
    nan_cmd = ts.types["geometry_msgs/msg/TwistStamped"](header=bd._header(ts, 1e9, "base_link", False),
                                                           twist=bd._twist(ts, math.nan, 0.0))
    nan_odom = bd._odometry(ts, 1_700_000_000.5, math.nan, 0.0, 0.0, 1.0, False)
    jump = bd._odometry(ts, 1_700_000_000.0 + 3.01, 50.0, 0.0, 0.0, 1.0, False)
    tf_other = bd._tf(ts, 1_700_000_000.0, "odom", "base_link", 0.0, 0.0, 0.0, False)
    back = bd._odometry(ts, 1_700_000_000.0 - 100.0, 0.1, 0.0, 0.0, 1.0, False)
    hostile = [
        (t_mid, "/odom", od_mid[:40]),  # truncated
        (t_mid, "/cmd_vel", b"\x00\x01\x00\x00\x01"),  # too short
        (t_mid, "/odom", bytes(ts.serialize_cdr(nan_odom, "nav_msgs/msg/Odometry"))),
        (t_mid, "/cmd_vel", bytes(ts.serialize_cdr(nan_cmd, "geometry_msgs/msg/TwistStamped"))),
        (t_mid, "/odom", od_mid),  # repeated: it was fed already below
        (t_mid, "/odom", odom[len(odom) // 2 - 5][2]),  # 0.1 s out of order
        (t_mid, "/tf", bytes(ts.serialize_cdr(tf_other, "tf2_msgs/msg/TFMessage"))),
    ]
    stream = []
    for m in clean:
        stream.append(m)
        if m[2] is od_mid:
            stream += hostile
    cut = stream.index(odom[150])
    stream.insert(cut, (0, "/odom", bytes(ts.serialize_cdr(jump, "nav_msgs/msg/Odometry"))))
    caplog.set_level(logging.WARNING, logger="vegplan.bridges.ros2")
    tl = TopicLearner(p, lambda k, b: None, stamped=True)
    cmds = [m for m in clean if m[1] == "/cmd_vel"]
    # the end again (repeated, 40 ms out of order), an old command, then 100 s back: a restart
    _feed(tl, stream + [odom[-1], odom[-3], cmds[-3], (0, "/odom", bytes(ts.serialize_cdr(back, "nav_msgs/msg/Odometry")))])
    assert tl.bad == {"malformed odometry": 1, "malformed command": 1, "NaN or infinite odometry": 1,
                      "NaN or infinite twist": 1, "repeated odometry stamp": 2, "odometry out of order": 2,
                      "odometry jump": 1, "clock went back": 1,
                      "command out of order": 1}
    for kind in tl.bad:
        assert sum(kind in r.getMessage() for r in caplog.records) == 1, kind
    assert len(tl.feeder.measurements) >= 1
    assert tl.beliefs["grass"].mean == pytest.approx(ref.beliefs["grass"].mean, abs=3.0)


def test_big_endian_cdr_is_read_too(tmp_path):
    """A publisher sending big-endian CDR (allowed by DDS): read by rosbags' deserializer, same samples."""
    p, ts, clean = _clean_drive(tmp_path)
    a = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(a, clean)

    def big(topic: str, data: bytes) -> bytes:
        msgtype = "nav_msgs/msg/Odometry" if topic == "/odom" else "geometry_msgs/msg/TwistStamped"
        return bytes(ts.serialize_cdr(ts.deserialize_cdr(data, msgtype), msgtype, little_endian=False))

    b = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(b, [(t, topic, big(topic, d)) for t, topic, d in clean])
    assert not b.bad and b.beliefs.to_json() == a.beliefs.to_json()


def test_topic_names_remaps_domain_and_discovery(monkeypatch):
    assert check_topic_name("cmd_vel") == "/cmd_vel"
    for bad in ("", "/a//b", "/a/", "1abc", "/a b", "/a-b", "~/x"):
        with pytest.raises(BridgeError, match="not a ROS 2 topic name"):
            check_topic_name(bad)
    t = Topics().remapped({"/cmd_vel": "/husky/cmd_vel", "/vegplan/costmap": "/map2"})
    assert (t.cmd_vel, t.costmap, t.costmap_updates, t.odom) == ("/husky/cmd_vel", "/map2", "/map2_updates", "/odom")
    with pytest.raises(BridgeError, match="no such topic"):
        Topics().remapped({"/scan": "/x"})
    assert domain_id(None, {}) == 0 and domain_id(None, {"ROS_DOMAIN_ID": "42"}) == 42 and domain_id(7, {}) == 7
    for env in ({"ROS_DOMAIN_ID": "x"}, {"ROS_DOMAIN_ID": "233"}):
        with pytest.raises(BridgeError, match="ROS_DOMAIN_ID"):
            domain_id(None, env)
    assert dds_config("localhost", {}) == LOCALHOST_CONFIG
    assert dds_config("localhost", {"CYCLONEDDS_URI": "file:///etc/my.xml"}) == f"file:///etc/my.xml,{LOCALHOST_CONFIG}"
    assert dds_config("subnet", {"CYCLONEDDS_URI": "file:///etc/my.xml"}) is None  # Cyclone reads the user's own
    for needle in ('address="127.0.0.1"', "<AllowMulticast>false</AllowMulticast>", '<Peer address="127.0.0.1"/>'):
        assert needle in LOCALHOST_CONFIG


def test_cli_user_errors_are_one_line(capsys, tmp_path):
    for argv, needle in ((["-r", "/cmd_vel"], "FROM:=TO"), (["--domain-id", "500"], "--domain-id 500"),
                         (["-r", "/nope:=/x"], "no such topic"), (["--lethal-above", "0"], "--lethal-above")):
        assert main(["ros2", SCENARIO, "--params-file", str(tmp_path / "p.yaml"), *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
    scenario = tmp_path / "one_zone.toml"
    scenario.write_text(bd.SCENARIO)
    for argv, needle in ((["--params-file", str(scenario)], "--params-file"),
                         (["--beliefs", str(scenario), "--params-file", str(tmp_path / "p.yaml")], "--beliefs"),
                         (["--beliefs", str(tmp_path / "b.json"), "--params-file", str(tmp_path / "b.json")], "--")):
        assert main(["ros2", str(scenario), *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
    assert scenario.read_text() == bd.SCENARIO and not (tmp_path / "b.json").exists()


def test_each_save_adds_only_what_the_node_learnt_since_the_last_to_a_shared_file(tmp_path):
    """Another robot saves the shared belief file between the node's saves: both robots' evidence
    is in it, counted once (observations add up), after every save of the node."""
    from vegplan.beliefstore import SharedBeliefFile
    from vegplan.beliefs import Belief, BeliefDB
    from vegplan.cli.ros2 import _BeliefSaver

    p = _one_zone(tmp_path)
    path = tmp_path / "site.json"
    from vegplan.scenario import load_scenario

    sc = load_scenario(p)
    TopicLearner(sc, lambda k, b: None).beliefs.save(path)  # the learner's priors (NIG)

    def measured(db, y):  # another robot's conjugate measurement of grass at y
        b = db["grass"]
        n = b.nig.updated(y)
        return db.merged({"grass": Belief(n.mu, n.predictive_std, b.observations + 1, n, b.missions)})

    other = SharedBeliefFile.open(path)
    other.save(measured(other.loaded, 120.0))  # the other robot, before the node started
    shared = SharedBeliefFile.open(path)
    tl = TopicLearner(sc, lambda k, b: None, stamped=True, save=_BeliefSaver(shared, sc.prior_beliefs()),
                      beliefs=shared.loaded)
    msgs = _msgs(ends.typestore(), bd.straight_drive())
    saves, other_gain = [], []
    orig = tl._save

    def natural(b):  # a NIG in the quantities updates add up in
        n = b.nig
        return np.array([n.kappa, n.kappa * n.mu, n.alpha, 2.0 * n.beta + n.kappa * n.mu ** 2])

    def save(b):
        orig(b)
        saves.append(BeliefDB.load(path)["grass"].observations)
        if len(saves) == 1:  # the other robot again, between the node's saves
            o = SharedBeliefFile.open(path)
            after = measured(o.loaded, 140.0)
            other_gain.append(natural(after["grass"]) - natural(o.loaded["grass"]))
            o.save(after)

    tl._save = save
    _feed(tl, msgs)
    node_obs = tl.beliefs["grass"].observations - 1  # the node started from the file's one observation
    assert len(saves) >= 2 and node_obs >= 1
    assert BeliefDB.load(path)["grass"].observations == saves[-1] == node_obs + 2
    # the file: the node's beliefs with the other robot's second update added, neither lost nor twice
    np.testing.assert_allclose(natural(BeliefDB.load(path)["grass"]), natural(tl.beliefs["grass"]) + other_gain[0],
                               rtol=1e-9)


# -- over DDS, loopback only ------------------------------------------------------------------------------


def _domain(k: int) -> int:
    return 120 + (os.getpid() % 18) * 6 + k  # 120..227, six per process: away from ROS 2's usual 0..101


def _start_node(tmp_path: Path, domain: int, *extra: str) -> tuple[subprocess.Popen, Path, Path]:
    out, err = tmp_path / "node.out", tmp_path / "node.err"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("CYCLONEDDS_URI", None)
    proc = subprocess.Popen([sys.executable, "-m", "vegplan", "ros2", SCENARIO, "--domain-id", str(domain),
                             "--twist-stamped", "--params-file", str(tmp_path / "nav2.yaml"), "--json", *extra],
                            stdout=out.open("wb"), stderr=err.open("wb"), env=env, cwd=tmp_path)
    end = time.monotonic() + 60
    while "listening" not in err.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > end:
            proc.kill()
            pytest.fail(f"the node did not start: {err.read_text()}")
        time.sleep(0.1)
    return proc, out, err


def _robot(recording: Path, domain: int, speed: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(HERE / "ros2ends.py"), "robot", str(recording), str(domain), str(speed)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _stop(proc: subprocess.Popen, sig: int, timeout_s: float = 30.0) -> int:
    proc.send_signal(sig)
    try:
        return proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)
        pytest.fail("the node did not stop")


@pytest.mark.slow
def test_over_dds_a_robot_replaying_a_mission_feeds_the_node_and_nav2_would_get_the_grid(recording, learnt, tmp_path):
    """A robot process replays the recorded mission at 8x; a subscriber decodes the node's topics
    with rosbags: the grid is the export's, the updates applied to the first grid give the final
    one, the beliefs are vegplan learn's, a late subscriber gets the latest grid; SIGTERM: exit 0."""
    import yaml

    from vegplan.bridges.nav2 import export_costs
    from vegplan.scenario import load_scenario

    domain = _domain(0)
    beliefs = tmp_path / "beliefs.json"
    node, out, err = _start_node(tmp_path, domain, "--beliefs", str(beliefs), "--full-above", "1", "--refresh", "0.5")
    dp = ends.participant(domain)
    try:
        sub = ends.Subscriber(dp)
        assert sub.wait_for(lambda s: s.got["costmap"] and s.got["beliefs"], 20), "no latched grid or beliefs"
        robot = _robot(recording, domain, 8.0)
        assert robot.wait(60) == 0, robot.stderr.read().decode()
        n = len(learnt.measurements)
        assert sub.wait_for(lambda s: len(s.got["measurements"]) >= n and len(s.got["costmap"]) >= 2, 20)
        time.sleep(0.3)
        sub.poll()
        late = ends.Subscriber(dp, ("costmap",))  # joins after everything: transient-local
        assert late.wait_for(lambda s: s.got["costmap"], 10)
        assert _stop(node, signal.SIGTERM) == 0, err.read_text()
        sub.poll()  # the beliefs sent as it stopped (the resistance cells learnt in its last second)
    finally:
        if node.poll() is None:
            node.kill()
        dp = None
    summary = json.loads(out.read_text())
    grids = [_grid(m) for m, _, _ in sub.got["costmap"]]
    first = _export_grid(tmp_path, export_costs(load_scenario(SCENARIO)))
    np.testing.assert_array_equal(grids[0], first)
    state = grids[0].copy()
    for u, _, _ in sub.got["updates"]:
        state[u.y:u.y + u.height, u.x:u.x + u.width] = np.asarray(u.data, dtype=np.int8).reshape(u.height, u.width)
    assert sub.got["updates"] and summary["costmap_updates"] == len(sub.got["updates"])
    final = _export_grid(tmp_path, _forced(learnt.planned_costs))
    np.testing.assert_array_equal(state, final)
    np.testing.assert_array_equal(grids[-1], final)
    np.testing.assert_array_equal(_grid(late.got["costmap"][-1][0]), final)
    assert len(late.got["costmap"]) == 1
    m0 = sub.got["costmap"][0][0]
    assert (m0.header.frame_id, m0.info.resolution, m0.info.origin.orientation.w) == ("map", pytest.approx(0.1), 1.0)
    ref = json.loads(json.dumps(learnt.beliefs.to_json()))
    assert json.loads(sub.got["beliefs"][-1][0].data) == ref
    assert json.loads(beliefs.read_text()) == ref  # saved through the shared file's merge: no other writer, to the digit
    meas = [json.loads(m.data) for m, _, _ in sub.got["measurements"]]
    assert [m["t_s"] for m in meas] == [m.t_s for m in learnt.measurements]
    assert summary["measurements"] == len(meas) and summary["bad"] == {} and summary["beliefs_file"] == str(beliefs)
    layer = yaml.safe_load((tmp_path / "nav2.yaml").read_text())["global_costmap"]["global_costmap"]["ros__parameters"]
    assert layer["trinary_costmap"] is False and layer["static_layer"] == {
        "plugin": "nav2_costmap_2d::StaticLayer", "map_subscribe_transient_local": True,
        "map_topic": "/vegplan/costmap", "subscribe_to_updates": True}


@pytest.mark.slow
def test_sigint_while_messages_arrive_loses_nothing_measured_before(recording, tmp_path):
    """SIGINT in the middle of a replay: exit 0, and every measurement published before it is in
    the belief file (the file is the beliefs published last)."""
    domain = _domain(1)
    beliefs = tmp_path / "beliefs.json"
    node, out, err = _start_node(tmp_path, domain, "--beliefs", str(beliefs))
    dp = ends.participant(domain)
    robot = None
    try:
        sub = ends.Subscriber(dp, ("beliefs", "measurements"))
        robot = _robot(recording, domain, 4.0)
        assert sub.wait_for(lambda s: len(s.got["measurements"]) >= 2, 40), "no measurement came"
        assert _stop(node, signal.SIGINT) == 0, err.read_text()
        assert robot.poll() is None  # the robot was still sending
        sub.poll()
    finally:
        for p in (node, robot):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)
    summary = json.loads(out.read_text())
    assert summary["measurements"] == len(sub.got["measurements"]) >= 2
    assert _same_file(json.loads(beliefs.read_text()), json.loads(sub.got["beliefs"][-1][0].data))
    grass = json.loads(beliefs.read_text())["types"]["grass"]
    assert grass["observations"] >= 1


def test_the_grid_bytes_decode_as_rosbags_reads_them():
    """The node's own encoders against rosbags' deserializer, an odd frame name shifting the alignment."""
    from vegplan.bridges._ros2msgs import pack_grid, pack_grid_update, pack_string

    ts = ends.typestore()
    occ = (np.arange(35) % 101).astype(np.int8).reshape(5, 7)
    for frame in ("map", "odom_x", "a"):
        b = pack_grid(3_000_000_007, frame, 0.05, (-1.25, 2.5), occ)
        assert len(b) % 4 == 0 and b[:2] == b"\x00\x01"
        m = ts.deserialize_cdr(b, "nav_msgs/msg/OccupancyGrid")
        assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (3, 7, frame)
        assert (m.info.width, m.info.height, m.info.origin.position.x, m.info.origin.position.y) == (7, 5, -1.25, 2.5)
        np.testing.assert_array_equal(_grid(m), occ)
        u = ts.deserialize_cdr(pack_grid_update(5, frame, 2, 1, occ[1:3, 2:6]), "map_msgs/msg/OccupancyGridUpdate")
        assert (u.x, u.y, u.width, u.height, u.header.frame_id) == (2, 1, 4, 2, frame)
        np.testing.assert_array_equal(np.asarray(u.data).reshape(2, 4), occ[1:3, 2:6])
    assert ts.deserialize_cdr(pack_string('{"a": "é"}'), "std_msgs/msg/String").data == '{"a": "é"}'
    assert struct.unpack_from(">H", pack_string("ab"), 2)[0] == (-(4 + 4 + 3)) % 4  # padding in the options


def test_a_cmd_vel_publisher_of_the_other_type_is_named_with_the_fix(caplog):
    """Twist and TwistStamped never match in DDS: the node says which it sees and which option fits."""
    from vegplan.bridges.ros2 import Ros2Node

    domain = _domain(2)
    node = Ros2Node(Topics(), domain=domain, discovery="localhost", stamped=False, env={}).open()
    try:
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        dp = DomainParticipant(domain)  # the node's domain (its loopback configuration), a second participant
        w = DataWriter(dp, Topic(dp, "rt/cmd_vel", ends.dds_type("geometry_msgs/msg/TwistStamped")), ends.qos())
        caplog.set_level(logging.WARNING, logger="vegplan.bridges.ros2")
        end = time.monotonic() + 10
        while not caplog.records and time.monotonic() < end:
            node.check_graph()
            time.sleep(0.05)
        node.check_graph()
        msgs = [r.getMessage() for r in caplog.records]
        assert msgs == ["/cmd_vel: a publisher sends geometry_msgs/msg/TwistStamped, which the node does not take "
                        "(it takes geometry_msgs/msg/Twist); run with --twist-stamped"], msgs
        del w, dp
    finally:
        node.close(linger_s=0.0)


@pytest.mark.slow
def test_kill_9_leaves_a_whole_belief_file_of_what_was_published(recording, tmp_path):
    """``kill -9`` in the middle of a replay: the belief file is whole, the beliefs published last
    or the ones before (the measurement being fused when it died)."""
    domain = _domain(3)
    beliefs = tmp_path / "beliefs.json"
    node, out, err = _start_node(tmp_path, domain, "--beliefs", str(beliefs))
    dp = ends.participant(domain)
    robot = None
    try:
        sub = ends.Subscriber(dp, ("beliefs",))
        robot = _robot(recording, domain, 4.0)
        assert sub.wait_for(lambda s: len(s.got["beliefs"]) >= 3, 40), "no measurement came"
        node.kill()
        node.wait(10)
        sub.poll()
    finally:
        for p in (node, robot):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)
    published = [json.loads(m.data) for m, _, _ in sub.got["beliefs"]]
    assert any(_same_file(json.loads(beliefs.read_text()), b) for b in published[-2:])


def test_a_users_cyclonedds_uri_is_read_under_the_loopback_settings(tmp_path):
    """``CYCLONEDDS_URI`` is honoured: its file is read (a missing one is a one-line error naming
    it), the loopback settings laid over it."""
    from vegplan.bridges.ros2 import Ros2Node

    user, trace = tmp_path / "cyclonedds.xml", tmp_path / "trace.log"
    user.write_text('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><Tracing><Verbosity>config'
                    f'</Verbosity><OutputFile>{trace}</OutputFile></Tracing></Domain></CycloneDDS>')
    node = Ros2Node(Topics(), domain=_domain(4), env={"CYCLONEDDS_URI": user.as_uri()}).open()
    node.close(linger_s=0.0)
    text = trace.read_text()  # the user's file was read: its trace file was written, with the loopback settings
    assert "127.0.0.1" in text and "AllowMulticast" in text
    missing = (tmp_path / "missing.xml").as_uri()
    with pytest.raises(BridgeError, match=f"CYCLONEDDS_URI={missing}"):
        Ros2Node(Topics(), domain=_domain(5), env={"CYCLONEDDS_URI": missing}).open()


def test_a_localiser_map_to_odom_is_composed_as_vegplan_learn_composes_it(tmp_path):
    """Odometry turned by 0.4 rad and shifted, ``map -> odom`` on /tf at 1 Hz putting it back:
    the node's beliefs are ``vegplan learn``'s on the same bag, to the bit."""
    p = _one_zone(tmp_path)
    drive = bd.straight_drive()
    import dataclasses

    tx, ty, a = 1.5, -0.5, 0.4  # map -> odom
    c, s = math.cos(a), math.sin(a)
    dx, dy = drive.x - tx, drive.y - ty  # the odometry is the map pose seen from odom: R(-a) (p - t)
    turned = dataclasses.replace(drive, x=c * dx + s * dy, y=-s * dx + c * dy, yaw=drive.yaw - a)
    bag = bd.write_bag(tmp_path / "drive", turned, stamped=True, map_to_odom=(tx, ty, a))
    ref = learn_from_bags([bag], p)
    assert ref.bags[0].pose_source == "tf" and ref.measurements
    np.testing.assert_allclose(ref.bags[0].x, drive.x, atol=1e-9)
    tl = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(tl, ends.bag_messages(bag))
    assert tl.summary()["pose"] == "tf" and not tl.bad
    assert tl.beliefs.to_json() == ref.beliefs.to_json()


def test_plain_twist_uses_the_receive_times_as_vegplan_learn_does(tmp_path):
    """``Twist`` has no header: commands and odometry on the receive times (here the bag's), the
    beliefs ``vegplan learn``'s on a bag of unstamped messages."""
    p = _one_zone(tmp_path)
    bag = bd.write_bag(tmp_path / "drive", bd.straight_drive(), stamped=False, header_stamps=False)
    ref = learn_from_bags([bag], p)
    assert ref.bags[0].stamps == "receive" and ref.measurements
    tl = TopicLearner(p, lambda k, b: None, stamped=False)
    _feed(tl, ends.bag_messages(bag))
    assert tl.summary()["stamps"] == "receive" and not tl.bad
    assert tl.beliefs.to_json() == ref.beliefs.to_json()


def test_a_command_stamped_ahead_or_a_restarted_drive_does_not_stop_the_learning(tmp_path, caplog):
    """One TwistStamped stamped an hour ahead: the drive after it is learnt as the clean one (the
    command clock going back is taken as a restart of the commands). A drive fed again from its
    first stamps (a simulator restart) after 3 s of another: learnt as if fed alone."""
    p, ts, clean = _clean_drive(tmp_path)
    ref = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(ref, clean)
    assert len(ref.feeder.measurements) >= 3 and not ref.bad
    ahead = ts.types["geometry_msgs/msg/TwistStamped"](header=bd._header(ts, clean[0][0] * 1e-9 + 3600.0, "base_link", False),
                                                         twist=bd._twist(ts, 1.0, 0.0))
    stream = list(clean)
    stream.insert(3, (0, "/cmd_vel", bytes(ts.serialize_cdr(ahead, "geometry_msgs/msg/TwistStamped"))))
    caplog.set_level(logging.WARNING, logger="vegplan.bridges.ros2")
    tl = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(tl, stream)
    assert tl.bad == {"command clock went back": 1}
    assert sum("command clock went back" in r.getMessage() for r in caplog.records) == 1
    assert [m.t_s for m in tl.feeder.measurements] == [m.t_s for m in ref.feeder.measurements]
    assert tl.beliefs.to_json() == ref.beliefs.to_json()

    first = [m for m in clean if m[0] < clean[0][0] + 3_000_000_000]  # 3 s, before the grass
    again = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(again, first)
    assert not again.feeder.measurements
    _feed(again, clean)
    assert again.bad == {"clock went back": 1, "command clock went back": 1}
    assert len(again.feeder.measurements) == len(ref.feeder.measurements)
    assert again.beliefs["grass"].mean == pytest.approx(ref.beliefs["grass"].mean, abs=1e-6)


def test_ordinary_tf_traffic_is_not_bad_input_and_tf_history_stays_bounded(tmp_path, caplog):
    """map -> odom heard, then odom -> base_link and joint transforms on /tf with every odometry
    message: nothing counted as bad, no "no map -> odom" said. 20 000 map -> gps transforms (a
    frame the node never composes): the history kept stays bounded."""
    from vegplan.bridges.ros2 import _TF_KEEP

    p, ts, clean = _clean_drive(tmp_path)
    t0 = clean[0][0] * 1e-9

    def tf(t: float, parent: str, child: str) -> bytes:
        return bytes(ts.serialize_cdr(bd._tf(ts, t, parent, child, 0.0, 0.0, 0.0, False), "tf2_msgs/msg/TFMessage"))

    stream = [(clean[0][0] - 1, "/tf", tf(t0 - 1e-9, "map", "odom"))]
    for m in clean:
        stream.append(m)
        if m[1] == "/odom":
            stream += [(m[0], "/tf", tf(m[0] * 1e-9, "odom", "base_link")), (m[0], "/tf", tf(m[0] * 1e-9, "base_link", "wheel"))]
    caplog.set_level(logging.INFO, logger="vegplan.bridges.ros2")
    tl = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(tl, stream)
    assert not tl.bad and tl.summary()["pose"] == "tf"
    assert not [r for r in caplog.records if "no map -> odom" in r.getMessage() or "without" in r.getMessage()]
    ref = TopicLearner(p, lambda k, b: None, stamped=True)
    _feed(ref, clean)
    assert tl.beliefs.to_json() == ref.beliefs.to_json()

    gps = tf(t0, "map", "gps")
    for k in range(20_000):
        tl.on_tf(gps, 0)
    for k in range(2_000):  # 2000 s of them at 1 Hz: those older than the window go
        tl.on_tf(tf(t0 + k, "map", "gps"), 0)
    assert len(tl._tf["gps"].t) <= _TF_KEEP
    assert tl._tf["gps"].t[0] >= round((t0 + 1999 - 11) * 1e9)


@pytest.mark.slow
def test_over_dds_plain_twist_odometry_sent_three_at_a_time_keeps_every_sample(tmp_path):
    """A robot sending plain Twist and odometry three odometry periods at a time (4x real time):
    every odometry message is a sample on its own receive time (none "repeated"), and the node
    learns what a learner fed the same messages at the times they were sent learns."""
    import threading

    from vegplan.bridges.ros2 import Ros2Node

    p = _one_zone(tmp_path)
    ts = ends.typestore()
    drive = bd.straight_drive()
    msgs = sorted([(float(t), 0, "/cmd_vel", bytes(ts.serialize_cdr(bd._twist(ts, float(v), float(w)), "geometry_msgs/msg/Twist")))
                   for t, v, w in zip(drive.cmd_t, drive.cmd_v, drive.cmd_w)]
                  + [(float(t), 1, "/odom", bytes(ts.serialize_cdr(bd._odometry(ts, float(t), float(x), float(y), float(yaw), float(v), False),
                                                                    "nav_msgs/msg/Odometry")))
                     for t, x, y, yaw, v in zip(drive.odom_t, drive.x, drive.y, drive.yaw, drive.v)])
    speed, burst = 4.0, 3
    domain = _domain(5)  # in this process: a domain no other test joins here
    node = Ros2Node(Topics(), domain=domain, discovery="localhost", stamped=False, env={}).open()
    tl = TopicLearner(p, node.publish, stamped=False)
    stop = threading.Event()
    spinner = threading.Thread(target=node.spin, args=(tl, stop.is_set, 0.05))
    spinner.start()
    try:
        from cyclonedds.domain import DomainParticipant

        dp = DomainParticipant(domain)  # the node's domain (its loopback configuration), a second participant
        robot = ends.Robot(dp, stamped=False)
        assert ends.wait_matched([robot.w["/odom"], robot.w["/cmd_vel"]], 20)
        time.sleep(0.3)
        i, w0, sent = 0, time.monotonic(), []
        while i < len(msgs):
            j, k = i, 0
            while j < len(msgs) and k < burst:
                k += msgs[j][1]
                j += 1
            delay = w0 + (msgs[j - 1][0] - msgs[0][0]) / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for m in msgs[i:j]:
                robot.send(m[2], m[3])
                sent.append((time.time_ns(), m[2], m[3]))
            i = j
        for w in robot.w.values():
            w.wait_for_acks(int(5e9))
        end = time.monotonic() + 10
        while tl.samples < len(drive.odom_t) and time.monotonic() < end:
            time.sleep(0.05)
    finally:
        stop.set()
        spinner.join(10)
        node.close(linger_s=0.0)
    assert tl.bad == {} and tl.samples == len(drive.odom_t)
    ref = TopicLearner(p, lambda k, b: None, stamped=False)
    _feed(ref, sent)
    assert ref.feeder.measurements and not ref.bad
    assert len(tl.feeder.measurements) == len(ref.feeder.measurements)
    assert tl.beliefs["grass"].mean == pytest.approx(ref.beliefs["grass"].mean, abs=3.0)


def test_ctrl_c_during_start_up_stops_the_node_and_signals_at_the_end_are_ignored(tmp_path, monkeypatch, capsys):
    """SIGINT while the node starts up (the learner being built): it comes up, stops, prints its
    summary, exit 0. Three more during the summary: ignored, the summary printed whole."""
    from vegplan.bridges import ros2

    p = _one_zone(tmp_path)
    init, summary = ros2.TopicLearner.__init__, ros2.TopicLearner.summary

    def slow_start(self, *a, **k):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of the start-up
        init(self, *a, **k)

    def interrupted_summary(self):
        for _ in range(3):
            os.kill(os.getpid(), signal.SIGINT)
        return summary(self)

    monkeypatch.setattr(ros2.TopicLearner, "__init__", slow_start)
    monkeypatch.setattr(ros2.TopicLearner, "summary", interrupted_summary)
    code = main(["ros2", str(p), "--domain-id", str(_domain(1)), "--params-file", str(tmp_path / "p.yaml"), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    s = json.loads(out)
    assert s["samples"] == 0 and s["beliefs_file"] is None and "Traceback" not in err


def test_a_slowdown_the_map_does_not_explain_is_painted_as_resistance_and_sent(tmp_path):
    """The grass drawn 3 m off the path: the slowdown at x = 4..8 m is learnt as resistance cells
    (as ``vegplan learn`` learns them from a bag of the same drive), painted into the grid as the
    costmap painted with all of them at once, sent as updates, and in the beliefs sent last."""
    from vegplan.costmap import costmap_for
    from vegplan.scenario import load_scenario

    p = tmp_path / "moved.toml"
    p.write_text(bd.SCENARIO.replace("[[4.0, -2.0], [8.0, -2.0], [8.0, 2.0], [4.0, 2.0]]",
                                     "[[4.0, 3.0], [8.0, 3.0], [8.0, 4.5], [4.0, 4.5]]"))
    drive = bd.straight_drive()
    bag = bd.write_bag(tmp_path / "drive", drive, stamped=True)
    ref = learn_from_bags([bag], p)
    out: list[tuple[str, bytes]] = []
    tl = TopicLearner(p, lambda k, b: out.append((k, b)), stamped=True)
    tl.start()
    _feed(tl, ends.bag_messages(bag))
    tl.finish()
    res = tl.core.resistance
    assert res is not None and max(res.planned.values()) > 0.0
    assert tl.beliefs.to_json() == ref.beliefs.to_json() and "resistance" in ref.beliefs.site
    sc = load_scenario(p)
    once = costmap_for(sc, tl._export_costs())
    f = once.field
    once.set_resistance(*res.grid_cells(res.planned, f.shape, f.resolution, tuple(f.origin)))
    np.testing.assert_array_equal(tl.costmap.field.costs, once.field.costs)
    assert (once.field.costs > costmap_for(sc, tl._export_costs()).field.costs).any()
    ts = ends.typestore()
    state = _grid(ts.deserialize_cdr(next(b for k, b in out if k == "costmap"), "nav_msgs/msg/OccupancyGrid")).copy()
    for k, b in out:
        if k == "costmap_updates":
            u = ts.deserialize_cdr(b, "map_msgs/msg/OccupancyGridUpdate")
            state[u.y:u.y + u.height, u.x:u.x + u.width] = np.asarray(u.data, dtype=np.int8).reshape(u.height, u.width)
    from vegplan.bridges.nav2 import occupancy_from_cost

    np.testing.assert_array_equal(state, occupancy_from_cost(once.field.costs, tl.lethal_above))
    beliefs = [json.loads(ts.deserialize_cdr(b, "std_msgs/msg/String").data) for k, b in out if k == "beliefs"]
    assert beliefs[-1] == json.loads(json.dumps(ref.beliefs.to_json()))
