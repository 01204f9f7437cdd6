"""The live view as the clients Foxglove users have see it: an independent WebSocket client (the
``websockets`` package) on the loopback address offers either subprotocol, joins a mission late,
reads ``/cmd_vel`` and closes the connection; every message is decoded with rosbags' ROS 2 Humble
type store. Every wait is bounded."""

import asyncio
import json
import math
import struct
import threading
import time

import pytest

websockets = pytest.importorskip("websockets")
pytest.importorskip("foxglove")

from websockets.exceptions import InvalidStatus

SDK, SPEC = "foxglove.sdk.v1", "foxglove.websocket.v1"


@pytest.fixture
def live():
    from vegplan.bridges.live import LiveView

    lv = LiveView(0)
    try:
        yield lv
    finally:
        lv.close()


async def _handshake(port: int, offered):
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=offered, open_timeout=5,
                                  close_timeout=2) as ws:
        first = json.loads(await asyncio.wait_for(ws.recv(), 5))
        return ws.subprotocol, first


@pytest.mark.parametrize("offered, chosen", [([SPEC], SPEC), ([SDK], SDK), ([SPEC, SDK], SDK), ([SDK, SPEC], SDK),
                                             (["x.other", SPEC], SPEC)])
def test_both_subprotocols_are_accepted(live, offered, chosen):
    """Lichtblick, Foxglove Studio up to 1.87 and the ws-protocol clients offer only the spec's
    ``foxglove.websocket.v1``; the SDK's clients ``foxglove.sdk.v1``: both connect, and are
    answered with a subprotocol they offered (the SDK's when both are)."""
    protocol, first = asyncio.run(_handshake(live.port, offered))
    assert protocol == chosen
    assert first["op"] == "serverInfo" and first["name"] == "vegplan"


@pytest.mark.parametrize("offered", [None, ["x.other"], ["foxglove.websocket.v2"]])
def test_other_subprotocols_are_refused_with_http_400(live, offered):
    with pytest.raises(InvalidStatus) as e:
        asyncio.run(_handshake(live.port, offered))
    assert e.value.response.status_code == 400
    assert protocol_survives(live.port)


def protocol_survives(port: int) -> bool:
    """A refused handshake leaves the server serving the next client."""
    return asyncio.run(_handshake(port, [SPEC]))[0] == SPEC


@pytest.mark.parametrize("offered", [[SPEC], [SDK]])
def test_a_close_is_answered_promptly_with_its_code(live, offered):
    async def close_it():
        async with websockets.connect(f"ws://127.0.0.1:{live.port}", subprotocols=offered, open_timeout=5,
                                      close_timeout=2) as ws:
            await asyncio.wait_for(ws.recv(), 5)
            t0 = time.monotonic()
            await ws.close(code=4001, reason="bye")
            return time.monotonic() - t0, ws.protocol.close_rcvd, ws.protocol.close_rcvd_then_sent

    elapsed, rcvd, _ = asyncio.run(close_it())
    assert rcvd is not None, "the server never answered the Close"
    assert rcvd.code == 4001
    assert elapsed < 1.0
    assert protocol_survives(live.port)


def test_the_server_stopping_sends_a_close(live):
    async def wait_close():
        async with websockets.connect(f"ws://127.0.0.1:{live.port}", subprotocols=[SPEC], open_timeout=5,
                                      close_timeout=2) as ws:
            await asyncio.wait_for(ws.recv(), 5)
            closer = threading.Thread(target=live.close)
            closer.start()
            with pytest.raises(websockets.ConnectionClosed):
                while True:
                    await asyncio.wait_for(ws.recv(), 5)
            rcvd = ws.protocol.close_rcvd
        closer.join(10)
        assert not closer.is_alive()
        return rcvd

    assert asyncio.run(wait_close()) is not None


async def _watch(port: int, offered, ready: threading.Event, stop: threading.Event, seconds: float):
    """Subscribe to every channel advertised; keep every message as (topic, log time, bytes)."""
    chans: dict[int, dict] = {}
    got: list[tuple[str, int, bytes]] = []
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=offered, open_timeout=5, max_size=None,
                                  close_timeout=2) as ws:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (stop.is_set() and ready.is_set()):
            try:
                m = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                continue
            except websockets.ConnectionClosed:
                break
            if isinstance(m, str):
                d = json.loads(m)
                if d.get("op") == "advertise":
                    chans.update({c["id"]: c for c in d["channels"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in d["channels"]]}))
                    ready.set()
            elif m[0] == 1:
                _, sid, t = struct.unpack_from("<BIQ", m)
                got.append((chans[sid]["topic"], t, bytes(m[13:])))
    return chans, got


def _typestore(chans):
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.ROS2_HUMBLE)
    for c in chans.values():
        store.register(get_types_from_msg(c["schema"].split("=" * 80)[0], c["schemaName"]))
    return store


def test_a_client_that_joins_late_gets_the_beliefs_and_the_state_then_cmd_vel():
    """A client (offering only ``foxglove.websocket.v1``) joins once the mission has started, after
    the beliefs at 0 s went out with nobody listening: on subscribing it gets those beliefs, the
    map, the robot description, the static transforms, the obstacles and the current plan; then
    ``/cmd_vel`` at the control rate, with the commanded speed of the report's trajectory."""
    from vegplan.bridges.live import LiveView
    from vegplan.mission import Ended, Measured, MissionConfig, Progress, iter_mission
    from vegplan.scenario import load_scenario

    sc = load_scenario("tests/data/geo/geo_field.toml")
    priors = sc.prior_beliefs()
    live = LiveView(0, scenario=sc, beliefs=priors, max_pose_hz=1e9)
    ready, stop, result = threading.Event(), threading.Event(), {}
    client = threading.Thread(target=lambda: result.update(zip(("chans", "got"), asyncio.run(
        _watch(live.port, [SPEC], ready, stop, 180.0)))))
    report = None
    try:
        events = live.publish(iter_mission(MissionConfig(sc, simulator="kinematic", progress_every_s=0.05)))
        before = []
        for ev in events:  # the mission starts, nobody listening
            before.append(ev)
            if isinstance(ev, Progress) and ev.t_s > 0.2:
                break
        assert not any(isinstance(ev, Measured) for ev in before)
        assert live.subscribed() == frozenset()
        client.start()
        deadline = time.monotonic() + 20.0
        while live.subscribed() != frozenset(live._channels) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert live.subscribed() == frozenset(live._channels), "the client did not subscribe to every topic"
        live.hold(0.5)  # the state goes out as the client subscribes, before the mission goes on
        for ev in events:
            if isinstance(ev, Ended):
                report = ev.report
        live.hold(0.3)
    finally:
        stop.set()
        client.join(15)
        live.close()
    assert not client.is_alive()
    chans, got = result["chans"], result["got"]
    store = _typestore(chans)
    by_topic = {c["topic"]: c["schemaName"] for c in chans.values()}
    first_pose = next(i for i, (topic, _, _) in enumerate(got) if topic == "/tf")
    on_join = {topic for topic, _, _ in got[:first_pose]}
    assert {"/beliefs", "/map", "/robot_description", "/tf_static", "/obstacles", "/plan"} <= on_join
    from vegplan.bridges.record import _topic_token

    name = min(priors)
    tok = _topic_token(name)
    assert f"/beliefs/{tok}/mean" in on_join and f"/beliefs/{tok}/std" in on_join
    topic, t, data = next(m for m in got if m[0] == "/beliefs")
    beliefs = json.loads(store.deserialize_cdr(data, by_topic[topic]).data)
    assert t == 0 and beliefs["t_s"] == 0.0
    assert beliefs["beliefs"] == {n: {"mean": float(priors[n].mean), "std": float(priors[n].std)} for n in priors}
    mean0 = next(d for topic, _, d in got if topic == f"/beliefs/{tok}/mean")
    assert store.deserialize_cdr(mean0, "std_msgs/msg/Float64").data == float(priors[name].mean)
    for topic, _, data in got:  # everything decodes
        store.deserialize_cdr(data, by_topic[topic])
    # /cmd_vel at the rate of /odom, the commanded speed of the trajectory at the same stamp
    cmds = [(t, store.deserialize_cdr(d, "geometry_msgs/msg/TwistStamped")) for topic, t, d in got
            if topic == "/cmd_vel"]
    odoms = [t for topic, t, _ in got if topic == "/odom"]
    assert len(cmds) == len(odoms) and len(cmds) > 20
    assert [t for t, _ in cmds] == odoms
    rows = {int(round(r[0] * 1e9)): r for r in report.trajectory}
    moving = 0
    for t, msg in cmds:
        assert msg.header.frame_id == "base_link"
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == t
        assert msg.twist.linear.x == rows[t][4]
        assert math.isfinite(msg.twist.angular.z)
        moving += msg.twist.linear.x > 0.1
    assert moving > 0.5 * len(cmds)


@pytest.mark.parametrize("t, v, w", [(0.0, 0.0, 0.0), (12.35, 0.7, -1.1), (1e5 + 1e-9, -0.25, 2.0)])
def test_the_cmd_vel_packer_gives_the_generic_encoders_bytes(t, v, w):
    from mcap_ros2._dynamic import serialize_dynamic

    from vegplan.bridges.live import pack_cmd_vel
    from vegplan.bridges.record import MSGDEFS, _header

    enc = serialize_dynamic("geometry_msgs/msg/TwistStamped",
                            MSGDEFS["geometry_msgs/msg/TwistStamped"])["geometry_msgs/msg/TwistStamped"]
    assert pack_cmd_vel(t, v, w) == bytes(enc({"header": _header(t, "base_link"), "twist": {
        "linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": w}}}))


def test_a_client_that_stops_reading_holds_up_neither_the_mission_nor_the_close():
    """A subscribed client that reads nothing for a while: the mission runs to its end, closing
    takes a bounded time, and the client, reading again, gets the backlog and then a Close."""
    from vegplan.bridges.live import LiveView
    from vegplan.mission import Ended, MissionConfig, iter_mission
    from vegplan.scenario import load_scenario

    sc = load_scenario("tests/data/geo/geo_field.toml")
    live = LiveView(0, scenario=sc, beliefs=sc.prior_beliefs(), max_pose_hz=1e9)
    subscribed, closed, result = threading.Event(), threading.Event(), {}

    async def lazy():
        async with websockets.connect(f"ws://127.0.0.1:{live.port}", subprotocols=[SPEC], max_size=None,
                                      max_queue=1, open_timeout=5, close_timeout=2) as ws:
            while True:
                d = json.loads(await asyncio.wait_for(ws.recv(), 5))
                if d.get("op") == "advertise":
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in d["channels"]]}))
                    break
            subscribed.set()
            await asyncio.get_running_loop().run_in_executor(None, closed.wait, 30.0)  # reads nothing meanwhile
            n = 0
            with pytest.raises(websockets.ConnectionClosed):
                while True:
                    await asyncio.wait_for(ws.recv(), 10)
                    n += 1
            result.update(n=n, close=ws.protocol.close_rcvd)

    client = threading.Thread(target=lambda: asyncio.run(lazy()))
    client.start()
    try:
        assert subscribed.wait(20)
        deadline = time.monotonic() + 10.0
        while not live.subscribed() and time.monotonic() < deadline:
            time.sleep(0.02)
        config = MissionConfig(sc, simulator="kinematic", progress_every_s=0.05)
        ended = [ev for ev in live.publish(iter_mission(config)) if isinstance(ev, Ended)]
        assert ended
    finally:
        t0 = time.monotonic()
        live.close()
        took = time.monotonic() - t0
        closed.set()
        client.join(20)
    assert took < 5.0
    assert not client.is_alive()
    assert result["n"] > 0 and result["close"] is not None


@pytest.mark.parametrize("headers, chosen", [
    (["Sec-WebSocket-Protocol: foxglove.websocket.v1"], SPEC),
    (["sec-websocket-protocol: x.other", "SEC-WEBSOCKET-PROTOCOL: foxglove.websocket.v1 , foxglove.sdk.v1"], SDK),
    (["Sec-WebSocket-Protocol: foxglove.websocket.v1", "Sec-WebSocket-Protocol: foxglove.sdk.v1"], SDK),
    ([], None), (["Sec-WebSocket-Protocol: foxglove.websocket.v10"], None)])
def test_a_handshake_by_hand(live, headers, chosen):
    """The HTTP upgrade written by hand (RFC 6455 section 4): the subprotocol may come in several
    headers, in any case; the answer is 101 with the RFC's accept key and one subprotocol, or 400."""
    import base64
    import hashlib
    import os
    import socket

    key = base64.b64encode(os.urandom(16)).decode()
    request = "\r\n".join(["GET / HTTP/1.1", f"Host: 127.0.0.1:{live.port}", "Upgrade: websocket",
                           "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13",
                           *headers, "", ""]).encode()
    with socket.create_connection(("127.0.0.1", live.port), timeout=5) as s:
        s.sendall(request)
        response = b""
        while b"\r\n\r\n" not in response:
            chunk = s.recv(4096)
            if not chunk:
                break
            response += chunk
    head = response.split(b"\r\n\r\n")[0].decode("latin-1").split("\r\n")
    fields = {}
    for line in head[1:]:
        name, _, value = line.partition(":")
        fields.setdefault(name.strip().lower(), []).append(value.strip())
    if chosen is None:
        assert head[0].split()[1] == "400"
        return
    assert head[0].split()[1] == "101"
    accept = base64.b64encode(hashlib.sha1((key + "258EAFA5-E914-47DA-95CA-C5AB0DC85B11").encode()).digest()).decode()
    assert fields["sec-websocket-accept"] == [accept]
    assert fields["sec-websocket-protocol"] == [chosen]
