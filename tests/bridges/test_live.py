"""The live view (``vegplan run --live``) seen by an independent Foxglove WebSocket client (the
``websockets`` package) on the loopback address, every message decoded with rosbags' ROS 2
Humble type store; the control-rate CDR packers give the generic encoder's bytes."""

import asyncio
import json
import math
import struct
import threading
import time

import numpy as np
import pytest

from vegplan.bridges import _cdr
from vegplan.bridges.record import MSGDEFS, _header, _pose, _transform, _quat, _IDENTITY, _ZERO36

websockets = pytest.importorskip("websockets")
pytest.importorskip("foxglove")


def _generic(msgtype, msg):
    from mcap_ros2._dynamic import serialize_dynamic

    return bytes(serialize_dynamic(msgtype, MSGDEFS[msgtype])[msgtype](msg))


@pytest.mark.parametrize("t, x, y, yaw, v, w", [(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (12.35, -3.5, 1e3, -2.9, 0.7, -1.1),
                                                  (1e5 + 1e-9, 1e6, -1e6, math.pi, -0.25, 2.0)])
def test_fast_packers_give_the_generic_encoders_bytes(t, x, y, yaw, v, w):
    assert _cdr.pack_tf(t, x, y, 0.14493, yaw) == _generic("tf2_msgs/msg/TFMessage", {"transforms": [
        _transform(t, "map", "odom", (0, 0, 0), dict(_IDENTITY)), _transform(t, "odom", "base_link", (x, y, 0.14493),
                                                                          _quat(yaw))]})
    assert _cdr.pack_odom(t, x, y, yaw, v, w) == _generic("nav_msgs/msg/Odometry", {
        "header": _header(t, "odom"), "child_frame_id": "base_link",
        "pose": {"pose": _pose(x, y, yaw), "covariance": _ZERO36},
        "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": w}},
                  "covariance": _ZERO36}})
    corners = [(x, y), (x + 1, y), (x + 1, y + 0.5), (x, y + 0.5)]
    assert _cdr.pack_footprint(t, corners) == _generic("geometry_msgs/msg/PolygonStamped", {
        "header": _header(t), "polygon": {"points": [{"x": float(a), "y": float(b), "z": 0.0} for a, b in corners]}})
    assert _cdr.pack_navsatfix(t, 8.6, 47.4) == _generic("sensor_msgs/msg/NavSatFix", {
        "header": _header(t, "base_link"), "status": {"status": 0, "service": 1}, "latitude": 47.4,
        "longitude": 8.6, "altitude": 0.0, "position_covariance": [0.0] * 9, "position_covariance_type": 0})


async def _watch(port: int, seconds: float) -> tuple[dict, dict]:
    """A Foxglove WebSocket client: subscribe to every channel advertised, keep every message."""
    chans: dict[int, dict] = {}
    got: dict[str, list[tuple[int, bytes]]] = {}
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  open_timeout=5, max_size=None) as ws:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                m = await asyncio.wait_for(ws.recv(), max(0.05, end - time.monotonic()))
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(m, str):
                d = json.loads(m)
                if d.get("op") == "advertise":
                    for c in d["channels"]:
                        chans[c["id"]] = c
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in d["channels"]]}))
            elif m[0] == 1:
                _, sid, t = struct.unpack_from("<BIQ", m)
                got.setdefault(chans[sid]["topic"], []).append((t, bytes(m[13:])))
    return chans, got


def test_a_client_on_loopback_sees_the_mission_and_every_message_decodes(tmp_path):
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    from vegplan.bridges.geojson import scenario_frame
    from vegplan.bridges.live import LiveView
    from vegplan.mission import Ended, MissionConfig, iter_mission
    from vegplan.scenario import load_scenario

    path = "tests/data/geo/geo_field.toml"
    sc = load_scenario(path)
    frame = scenario_frame(path)
    live = LiveView(0, scenario=sc, frame=frame, beliefs=sc.prior_beliefs(), max_pose_hz=1e9)  # every step
    assert live.host == "127.0.0.1"
    result: dict = {}
    # the client listens until the live view closes (180 s at most: a cold numba cache compiles first)
    client = threading.Thread(target=lambda: result.update(zip(("chans", "got"), asyncio.run(_watch(live.port, 180)))))
    client.start()
    deadline = time.monotonic() + 20.0  # the client connects and subscribes to every topic (advertised at once)
    while live.subscribed() != frozenset(live._channels) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert live.subscribed() == frozenset(live._channels), "the client did not subscribe to every topic"
    report = None
    try:
        for ev in live.publish(iter_mission(MissionConfig(sc, simulator="kinematic", progress_every_s=0.05))):
            if isinstance(ev, Ended):
                report = ev.report
        live.hold(0.5)
    finally:
        live.close()
        client.join(10)
    assert not client.is_alive()
    chans, got = result["chans"], result["got"]
    assert {c["schemaEncoding"] for c in chans.values()} == {"ros2msg"}
    assert {c["encoding"] for c in chans.values()} == {"cdr"}
    for topic in ("/map", "/plan", "/tf", "/odom", "/cmd_vel", "/footprint", "/fix", "/obstacles", "/tf_static",
                  "/robot_description", "/measured", "/measurements", "/beliefs", "/beliefs/grass/mean"):
        assert got.get(topic), f"nothing received on {topic}"
    store = get_typestore(Stores.ROS2_HUMBLE)
    for c in chans.values():  # every schema parses independently
        store.register(get_types_from_msg(c["schema"].split("=" * 80)[0], c["schemaName"]))
    by_topic = {c["topic"]: c["schemaName"] for c in chans.values()}
    n = 0
    for topic, msgs in got.items():
        for _, data in msgs:
            store.deserialize_cdr(data, by_topic[topic])
            n += 1
    assert n > 3 * len(report.trajectory) * 0.9
    tf = [store.deserialize_cdr(d, "tf2_msgs/msg/TFMessage") for _, d in got["/tf"]]
    last = tf[-1].transforms[1].transform.translation
    assert math.hypot(last.x - report.trajectory[-1, 1], last.y - report.trajectory[-1, 2]) < 1e-9
    fix = store.deserialize_cdr(got["/fix"][-1][1], "sensor_msgs/msg/NavSatFix")
    lon, lat = frame.to_lonlat()([report.trajectory[-1, 1]], [report.trajectory[-1, 2]])
    assert abs(fix.longitude - lon[0]) < 1e-12 and abs(fix.latitude - lat[0]) < 1e-12
    grid = store.deserialize_cdr(got["/map"][-1][1], "nav_msgs/msg/OccupancyGrid")
    assert grid.info.width * grid.info.height == len(grid.data)
    assert len(got["/measurements"]) == len(report.measurements)
    assert len(got["/tf"]) >= 0.9 * (len(report.trajectory) - 1)  # the control rate


def test_the_port_taken_is_a_one_line_error():
    from vegplan.bridges import BridgeError
    from vegplan.bridges.live import LiveView

    a = LiveView(0)
    try:
        with pytest.raises(BridgeError, match="cannot serve on 127.0.0.1"):
            LiveView(a.port)
    finally:
        a.close()


@pytest.mark.parametrize("n", [0, 1, 2, 7, 120])
def test_the_fast_path_packer_gives_the_generic_encoders_bytes(n):
    """/plan packed by hand (struct) is byte for byte what mcap_ros2's generic encoder writes."""
    from mcap_ros2._dynamic import serialize_dynamic

    from vegplan.bridges.record import MSGDEFS, _path, _path_bytes

    enc = serialize_dynamic("nav_msgs/msg/Path", MSGDEFS["nav_msgs/msg/Path"])["nav_msgs/msg/Path"]
    p = np.random.default_rng(n).uniform(-60.0, 60.0, (n, 2))
    assert _path_bytes(p, 12.345) == bytes(enc(_path(p if n else None, 12.345)))
