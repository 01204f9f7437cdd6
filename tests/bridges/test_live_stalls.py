"""A viewer that stops reading at the TCP level (a frozen laptop, a client stopped with Ctrl-Z):
its receive buffer fills, and neither the mission, nor closing the live view, nor the
process's exit waits for it."""

import base64
import json
import os
import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("foxglove")


def _frozen_client(port: int) -> socket.socket:
    """Handshake, subscribe to every channel, then never read again (a 4 KiB receive buffer)."""
    deadline = time.monotonic() + 20
    while True:
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=5)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(("GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n").encode())
    buf = b""
    while b"\r\n\r\n" not in buf:
        buf += s.recv(4096)
    buf = buf.split(b"\r\n\r\n", 1)[1]
    while True:  # frames until the advertisement
        while len(buf) < 2:
            buf += s.recv(65536)
        n, off = buf[1] & 0x7F, 2
        if n in (126, 127):
            off = 4 if n == 126 else 10
            while len(buf) < off:
                buf += s.recv(65536)
            n = int.from_bytes(buf[2:off], "big")
        while len(buf) < off + n:
            buf += s.recv(65536)
        payload, buf = buf[off:off + n], buf[off + n:]
        try:
            d = json.loads(payload)
        except ValueError:
            continue
        if d.get("op") == "advertise":
            text = json.dumps({"op": "subscribe", "subscriptions": [{"id": c["id"], "channelId": c["id"]}
                                                                    for c in d["channels"]]}).encode()
            mask = os.urandom(4)
            head = bytes([0x81, 0x80 | 126]) + len(text).to_bytes(2, "big") if len(text) >= 126 else \
                bytes([0x81, 0x80 | len(text)])
            s.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(text)))
            return s


def test_a_frozen_viewer_holds_up_neither_the_mission_nor_the_close():
    from vegplan.bridges.live import LiveView
    from vegplan.mission import Ended, MissionConfig, iter_mission
    from vegplan.scenario import load_scenario

    sc = load_scenario("boxed_in")
    live = LiveView(0, scenario=sc, beliefs=sc.prior_beliefs(), max_pose_hz=1e9)
    client = _frozen_client(live.port)
    try:
        time.sleep(0.3)
        t0 = time.monotonic()
        ended = [ev for ev in live.publish(iter_mission(MissionConfig(sc, simulator="kinematic",
                                                                      progress_every_s=0.05)))
                 if isinstance(ev, Ended)]
        mission_s = time.monotonic() - t0
    finally:
        t0 = time.monotonic()
        live.close()
        close_s = time.monotonic() - t0
        client.close()
    assert ended and mission_s < 30.0
    assert close_s < 5.0


@pytest.mark.slow
def test_vegplan_run_exits_promptly_with_a_frozen_viewer(tmp_path):
    port = 20000 + os.getpid() % 20000
    p = subprocess.Popen([sys.executable, "-m", "vegplan", "run", "boxed_in", "--sim", "kinematic", "--live", str(port),
                          "--no-plot", "-q", "--live-hold", "0.5"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    try:
        client = _frozen_client(port)
        t0 = time.monotonic()
        out, err = p.communicate(timeout=60)
        took = time.monotonic() - t0
        client.close()
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert b"goal reached" in out and took < 20.0


@pytest.mark.slow
def test_ctrl_c_in_the_live_hold_keeps_the_report_and_the_beliefs(tmp_path):
    import signal

    beliefs = tmp_path / "b.json"
    p = subprocess.Popen([sys.executable, "-m", "vegplan", "run", "boxed_in", "--sim", "kinematic", "--live", "0",
                          "--no-plot", "--live-hold", "60", "--beliefs", str(beliefs)], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        line = ""
        while "serving the live view" not in line and time.monotonic() < deadline:
            line = p.stderr.readline()
            if not line and p.poll() is not None:
                break
        assert "serving the live view" in line
        assert beliefs.exists()  # written before the hold
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
    assert "end           goal" in out and str(beliefs) in out
    assert json.loads(beliefs.read_text())
    assert "Traceback" not in err
