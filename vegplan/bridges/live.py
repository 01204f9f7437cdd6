"""A mission served live over the Foxglove WebSocket protocol (``foxglove-sdk``), as it runs.

:class:`LiveView` starts a Foxglove WebSocket server (loopback only unless told otherwise, port
8765 by default) and :meth:`LiveView.publish` wraps a mission's event stream, passing every event
through unchanged while it publishes the recording's topics (:mod:`vegplan.bridges.record`), in
ROS 2 CDR with the ROS 2 Humble schemas (``ros2msg``), so that Foxglove (``ws://localhost:8765``)
shows the robot drive, feel and replan:

- ``/map`` at the start and every costmap change, ``/plan`` every (re)plan;
- ``/tf``, ``/odom``, ``/cmd_vel``, ``/footprint`` and, with a ``[frame]``, ``/fix`` at every
  :class:`~vegplan.mission.Progress` event (run the mission with ``progress_every_s`` equal to
  ``control_dt_s`` for the control rate, as ``vegplan run --live`` does). ``/odom``'s twist is
  the speed and yaw rate between successive poses (the events do not carry the odometry);
  ``/cmd_vel`` (``geometry_msgs/msg/TwistStamped``, frame ``base_link``) the forward speed
  (``twist.linear.x``, m/s) and turn rate (``twist.angular.z``, rad/s) commanded over the last
  control step (:attr:`Progress.command <vegplan.mission.Progress>`), as the recording's;
- ``/tf_static``, ``/robot_description``, ``/obstacles`` at the start;
- ``/measured``, ``/measurements``, ``/measurements/TYPE/...`` at every measurement, and
  ``/beliefs``, ``/beliefs/TYPE/mean|std`` at the start (the beliefs given) and after each
  measurement (the measured type's belief; the whole table at the end).

The topics that carry a state rather than a stream (the latched ``/map``, ``/tf_static``,
``/robot_description``, ``/obstacles``, and ``/beliefs``, ``/beliefs/TYPE/mean|std``, ``/plan``,
``/measured``) send their last message again when a client subscribes to them, at the next
event (or while :meth:`LiveView.hold` waits), so a viewer that connects late still gets the
map, the robot model, the current plan and the latest beliefs (those at 0 s, when nothing has
been measured yet). Messages are stamped in simulated time (from 0 ns), as in the recording.

Clients. foxglove-sdk's server (0.30) accepts a WebSocket handshake only when the client offers
the subprotocol ``foxglove.sdk.v1`` (it answers any other with HTTP 400), and it drops the
connection on a client's Close frame without answering it. The live view therefore listens
itself, on the port asked for, and relays each connection to the SDK's server on a private
loopback port: a handshake offering ``foxglove.sdk.v1`` or ``foxglove.websocket.v1`` (the
Foxglove WebSocket protocol's own name, which Lichtblick, Foxglove Studio up to 1.87 and the
``@foxglove/ws-protocol`` clients offer) is accepted with the subprotocol offered
(``foxglove.sdk.v1`` when both are), any other with HTTP 400; frames pass unchanged (the wire
protocol is the same), and a client's Close is answered with a Close carrying its status code.

A message is encoded only when a client is subscribed to its channel, and the control-rate
ones are packed directly (:mod:`vegplan.bridges._cdr`). With no client, ``--live`` costs a
mission little; with a client subscribed to every channel, foxglove-sdk's ``Channel.log`` (four
calls per control step) and the generic encoding of the markers and plans slow a kinematic
mission down severalfold.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Mapping, cast

from . import BridgeError
from ._cdr import _ENCAP, _Layout, pack_footprint, pack_navsatfix, pack_odom, pack_tf, stamp
from .nav2 import DEFAULT_LETHAL_ABOVE, occupancy_from_cost
from .record import (_BASE_Z, _FLOAT64, LATCHED, MSGDEFS, TOPICS, _header, _measured_markers, _obstacle_markers,
                     _path_bytes, _pose, _stamp, _static_transforms, _topic_token, qos_profile)

if TYPE_CHECKING:
    from ..beliefs import BeliefDB
    from ..maps.gis import LocalFrame
    from ..mission import Event
    from ..scenario import Scenario

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "SUBPROTOCOLS", "LiveView", "pack_cmd_vel", "route_foxglove_logging",
           "FOXGLOVE_LOGGER"]

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""
DEFAULT_HOST = "127.0.0.1"
"""The loopback address: the live view is not reachable from other machines unless asked."""


SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
"""The WebSocket subprotocols the live view accepts, in order of preference."""
_SDK_SUBPROTOCOL = "foxglove.sdk.v1"
"""The only one foxglove-sdk's server accepts (``rust/foxglove/src/websocket/handshake.rs``)."""
_STATE = LATCHED | {"/beliefs", "/plan", "/measured"}
"""Topics whose last message a late subscriber gets (with ``/beliefs/TYPE/...``)."""

_tw = _Layout()
_tw.header("base_link")
_tw.f64(6)
_TWIST = _tw.build()
_BASE_B = b"base_link\0"


FOXGLOVE_LOGGER = "foxglove"
"""The logger foxglove-sdk logs under (``foxglove.websocket.connected_client`` and the like)."""


class _RateLimited(logging.Handler):
    """foxglove-sdk's log records, at most ``burst`` every ``period_s`` seconds, handed on to the
    root logger's handlers; the next record after a quiet spell says how many were dropped. A
    client sending a flood of bad messages (one ERROR line each) then costs neither the terminal
    nor the mission."""

    def __init__(self, burst: int = 5, period_s: float = 10.0) -> None:
        super().__init__()
        self.burst, self.period_s = int(burst), float(period_s)
        self._t0 = -math.inf
        self._count = 0
        self.dropped = 0
        """Records dropped since the last one handed on."""

    def emit(self, record: logging.LogRecord) -> None:
        now = time.monotonic()
        if now - self._t0 >= self.period_s:
            self._t0, self._count = now, 0
        self._count += 1
        if self._count > self.burst:
            self.dropped += 1
            return
        if self.dropped:
            record.msg, record.args = f"{record.getMessage()} (and {self.dropped} more foxglove-sdk messages, " \
                                      f"dropped: at most {self.burst} every {self.period_s:g} s)", ()
            self.dropped = 0
        for h in logging.getLogger().handlers:
            if record.levelno >= h.level:
                h.handle(record)


def route_foxglove_logging(quiet: bool = False) -> logging.Handler:
    """Route foxglove-sdk's logging through a rate limit (:class:`_RateLimited`, installed once);
    ``quiet`` (``vegplan run -q``) silences it below CRITICAL, which the SDK never logs at.
    Returns the handler."""
    logger = logging.getLogger(FOXGLOVE_LOGGER)
    handler = next((h for h in logger.handlers if isinstance(h, _RateLimited)), None)
    if handler is None:
        handler = _RateLimited()
        logger.addHandler(handler)
        logger.propagate = False  # its records reach the root's handlers through the limit only
    if quiet:
        logger.setLevel(logging.CRITICAL)
    return handler


STOP_WAIT_S = 2.0
"""Longest wait (s) for foxglove-sdk's server to stop before the live view drops its connections."""


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _is_state(topic: str) -> bool:
    return topic in _STATE or topic.startswith("/beliefs/")


def pack_cmd_vel(t_s: float, v: float, w: float) -> bytes:
    """``/cmd_vel`` (``geometry_msgs/msg/TwistStamped``, frame ``base_link``) at ``t_s``: forward
    speed ``v`` (m/s) and turn rate ``w`` (rad/s), in CDR (the generic encoder's bytes)."""
    sec, nsec = stamp(t_s)
    return _TWIST.pack(_ENCAP, sec, nsec, len(_BASE_B), _BASE_B, v, 0.0, 0.0, 0.0, 0.0, w)


# -- the front: accepts both subprotocols, answers Close, relays to foxglove-sdk's server ---------

_OP_CLOSE = 0x8
_HEAD_LIMIT = 64 * 1024
_REFUSED = b"Missing expected sec-websocket-protocol header"
_RELAY_ERRORS = (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError, OSError)


def _offered(head: bytes) -> list[str]:
    """The subprotocols an HTTP upgrade request offers (every ``Sec-WebSocket-Protocol`` header)."""
    out: list[str] = []
    for line in head.decode("latin-1").split("\r\n")[1:]:
        name, _, value = line.partition(":")
        if name.strip().lower() == "sec-websocket-protocol":
            out += [v.strip() for v in value.split(",") if v.strip()]
    return out


def _with_protocol(head: bytes, protocol: str) -> bytes:
    """An HTTP head (request or response) with its ``Sec-WebSocket-Protocol`` set to ``protocol``."""
    lines = [ln for ln in head.decode("latin-1").split("\r\n") if ln]
    kept = [lines[0]] + [ln for ln in lines[1:] if ln.partition(":")[0].strip().lower() != "sec-websocket-protocol"]
    return ("\r\n".join([*kept, f"Sec-WebSocket-Protocol: {protocol}"]) + "\r\n\r\n").encode("latin-1")


async def _read_frame(reader: asyncio.StreamReader) -> tuple[int, bytes, bytes]:
    """One WebSocket frame: its opcode, its bytes as read, and its payload (unmasked for a
    control frame, whose payload is at most 125 bytes)."""
    head = await reader.readexactly(2)
    n = head[1] & 0x7F
    ext = b""
    if n == 126:
        ext = await reader.readexactly(2)
        n = struct.unpack(">H", ext)[0]
    elif n == 127:
        ext = await reader.readexactly(8)
        n = struct.unpack(">Q", ext)[0]
    mask = await reader.readexactly(4) if head[1] & 0x80 else b""
    payload = await reader.readexactly(n)
    op = head[0] & 0x0F
    body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload)) if mask and op >= 0x8 else payload
    return op, b"".join((head, ext, mask, payload)), body


def _close_frame(body: bytes) -> bytes:
    """The server's Close answering a client's Close of payload ``body``: its status code echoed."""
    code = body[:2]
    return bytes((0x80 | _OP_CLOSE, len(code))) + code


class _Front:
    """A loopback-facing WebSocket front (its own thread and event loop) relaying each connection
    to foxglove-sdk's server at ``127.0.0.1:inner_port`` (see the module notes).

    Raises
    ------
    OSError
        When ``host:port`` cannot be bound.
    """

    def __init__(self, host: str, port: int, inner_port: int) -> None:
        self._inner = int(inner_port)
        self._conns: set[asyncio.Task[None]] = set()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="vegplan-live-front", daemon=True)
        self._thread.start()
        start = asyncio.start_server(self._serve, host, int(port), limit=_HEAD_LIMIT)
        try:
            self._server = asyncio.run_coroutine_threadsafe(start, self._loop).result(10.0)
        except BaseException:
            self._stop_loop()
            raise
        self.port = int(self._server.sockets[0].getsockname()[1])

    async def _serve(self, creader: asyncio.StreamReader, cwriter: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._conns.add(cast("asyncio.Task[None]", task))
        try:
            await self._connection(creader, cwriter)
        except _RELAY_ERRORS + (asyncio.TimeoutError,):
            log.debug("live view: a connection ended abruptly", exc_info=True)
        except asyncio.CancelledError:  # the live view closing: the connection ends here, quietly
            # at once: a viewer that stopped reading would keep a closed transport's unsent bytes,
            # and its socket, waiting for ever
            cwriter.transport.abort()
        finally:
            cwriter.close()
            if task is not None:
                self._conns.discard(cast("asyncio.Task[None]", task))

    async def _connection(self, creader: asyncio.StreamReader, cwriter: asyncio.StreamWriter) -> None:
        """The handshake (the subprotocol chosen, the SDK's server offered its own), then the relay."""
        head = await asyncio.wait_for(creader.readuntil(b"\r\n\r\n"), 10.0)
        offered = _offered(head)
        chosen = next((p for p in SUBPROTOCOLS if p in offered), None)
        if chosen is None:
            log.info("live view: refused a client offering the subprotocols %s (accepted: %s)",
                     offered or "none", ", ".join(SUBPROTOCOLS))
            cwriter.write(b"HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain\r\nConnection: close\r\n"
                          b"Content-Length: %d\r\n\r\n%s" % (len(_REFUSED), _REFUSED))
            await cwriter.drain()
            return
        sreader, swriter = await asyncio.open_connection("127.0.0.1", self._inner, limit=_HEAD_LIMIT)
        try:
            swriter.write(_with_protocol(head, _SDK_SUBPROTOCOL))
            response = await asyncio.wait_for(sreader.readuntil(b"\r\n\r\n"), 10.0)
            upgraded = response.split(b" ", 2)[1:2] == [b"101"]
            cwriter.write(_with_protocol(response, chosen) if upgraded else response)
            await cwriter.drain()
            if upgraded:
                await _relay(creader, cwriter, sreader, swriter)
        finally:
            swriter.close()

    def _stop_loop(self) -> None:
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5.0)
        if not self._thread.is_alive():
            self._loop.close()

    def close(self) -> None:
        """Stop listening, let the connections finish their Close (1 s at most), stop the thread."""
        async def shut() -> None:
            self._server.close()
            conns = list(self._conns)
            if conns:
                _, pending = await asyncio.wait(conns, timeout=1.0)
                for c in pending:
                    c.cancel()
                await asyncio.gather(*pending, return_exceptions=True)
            await asyncio.sleep(0.05)  # the sockets closed (a transport closes in a later callback)

        try:
            asyncio.run_coroutine_threadsafe(shut(), self._loop).result(5.0)
        except Exception:  # pragma: no cover - the loop is gone
            log.debug("stopping the live view's front failed", exc_info=True)
        self._stop_loop()


UPSTREAM_BURST = 256
"""Frames a client may send at once before :data:`UPSTREAM_RATE` applies (a viewer sends a few:
subscriptions, their changes)."""
UPSTREAM_RATE = 200.0
"""Frames per second a client is read at beyond the burst: a flood of messages then waits in the
client's socket instead of taking the mission's CPU (the relay and the SDK parse each one)."""


class _Bucket:
    """A token bucket of :data:`UPSTREAM_BURST` frames refilled at :data:`UPSTREAM_RATE` a second."""

    def __init__(self) -> None:
        self.tokens = float(UPSTREAM_BURST)
        self.t = time.monotonic()

    async def take(self) -> None:
        now = time.monotonic()
        self.tokens = min(float(UPSTREAM_BURST), self.tokens + (now - self.t) * UPSTREAM_RATE)
        self.t = now
        if self.tokens < 1.0:
            await asyncio.sleep((1.0 - self.tokens) / UPSTREAM_RATE)
            self.tokens, self.t = 1.0, time.monotonic()
        self.tokens -= 1.0


async def _relay(creader: asyncio.StreamReader, cwriter: asyncio.StreamWriter,
                 sreader: asyncio.StreamReader, swriter: asyncio.StreamWriter) -> None:
    """Frames both ways, unchanged, until either side closes; a client's Close is answered."""
    closing = False  # a Close went to the client: nothing more goes after it

    async def down() -> None:  # the SDK's server -> the client
        nonlocal closing
        while not closing:
            op, frame, _ = await _read_frame(sreader)
            if closing:
                return
            cwriter.write(frame)
            closing = op == _OP_CLOSE
            await cwriter.drain()

    bucket = _Bucket()

    async def up() -> None:  # the client -> the SDK's server
        nonlocal closing
        while True:
            await bucket.take()  # a client flooding messages is slowed by TCP, not served at its pace
            op, frame, body = await _read_frame(creader)
            if op == _OP_CLOSE:
                if not closing:
                    closing = True
                    cwriter.write(_close_frame(body))
                    await cwriter.drain()
                swriter.write(frame)  # the SDK's server then drops the connection
                return
            swriter.write(frame)
            await swriter.drain()

    tasks = [asyncio.ensure_future(_quietly(down())), asyncio.ensure_future(_quietly(up()))]
    try:
        _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        if pending and closing:  # the server closed: the client's answer, briefly
            await asyncio.wait(pending, timeout=1.0)
    finally:
        for t in tasks:
            t.cancel()


async def _quietly(coro: Any) -> None:
    try:
        await coro
    except _RELAY_ERRORS:
        pass


@dataclass
class _Stream:
    """What publishing one mission remembers from one event to the next."""

    footprint: Any
    """The robot's footprint (``/footprint``'s corners)."""
    last_field: Any = None
    """The costmap last sent on ``/map``, and its version then."""
    last_version: int | None = None
    prev: tuple[float, float, float, float] | None = None
    """The last pose: (t_s, x, y, yaw)."""
    measured: list[tuple[int, str, float]] = field(default_factory=list)
    """(obstacle, type, measured slowdown) of every obstacle measured."""
    wall0: float = field(default_factory=time.perf_counter)
    """When publishing began (wall clock, s): the pace's origin."""
    last_pose_wall: float = -math.inf
    """When the last pose went out (wall clock, s)."""


class LiveView:
    """A Foxglove WebSocket server publishing one mission (see the module notes).

    Parameters
    ----------
    port : int
        TCP port (0: any free port; :attr:`port` tells which).
    host : str
        Address to bind (default the loopback address).
    scenario : Scenario, optional
        The mission's scenario: ``/obstacles`` and ``/measured`` markers need it.
    frame : LocalFrame, optional
        The scenario's ``[frame]``: adds ``/fix`` (``sensor_msgs/msg/NavSatFix``).
    beliefs : BeliefDB, optional
        The beliefs the mission starts from, published at 0 s.
    lethal_above : float
        ``/map`` occupancy is 100 from this cost (costmap units).
    pace : float, optional
        Simulated seconds per wall second to hold the mission to (1: real time), so that a
        viewer can follow it; None (default) runs as fast as the mission goes.
    max_pose_hz : float
        Unpaced, the robot's pose (``/tf``, ``/odom``, ``/footprint``, ``/fix``) goes out at most
        this often per wall-clock second (default 30: a mission runs many times faster than real
        time, and each message costs time once a client listens); paced, at every
        control step. The last pose is always sent.

    Attributes
    ----------
    messages : int
        Messages published so far (a latched topic sent again to a late subscriber not counted).

    Raises
    ------
    BridgeError
        When the server cannot be started (the port is taken, the address is not local).
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST, *, scenario: Scenario | None = None,
                 frame: LocalFrame | None = None, beliefs: BeliefDB | None = None,
                 lethal_above: float = DEFAULT_LETHAL_ABOVE, pace: float | None = None,
                 max_pose_hz: float = 30.0) -> None:
        import foxglove

        route_foxglove_logging()  # before the SDK's server starts: its loggers are made then
        if pace is not None and not (math.isfinite(pace) and pace > 0):
            raise BridgeError(f"live pace must be a positive number of simulated seconds per second, got {pace!r}")
        occupancy_from_cost(0.0, lethal_above)  # a bad threshold fails now
        self._fg = foxglove
        self._ctx = foxglove.Context()
        self._lock = threading.Lock()
        self._pending: set[str] = set()
        self._channels: dict[str, Any] = {}
        self._encoders: dict[str, Callable[[Any], bytes]] = {}
        self._latest: dict[str, tuple[int, str, Any]] = {}
        if not (math.isfinite(max_pose_hz) and max_pose_hz > 0):
            raise BridgeError(f"live max_pose_hz must be a positive number of messages per second, got {max_pose_hz!r}")
        self._scenario, self._frame, self._pace = scenario, frame, pace
        self._pose_gap_s = 1.0 / float(max_pose_hz)
        self._to_lonlat = frame.to_lonlat() if frame is not None else None
        self._lethal_above = float(lethal_above)
        self._beliefs: dict[str, dict[str, float]] = ({n: {"mean": float(beliefs[n].mean), "std": float(beliefs[n].std)}
                                                       for n in beliefs} if beliefs is not None else {})
        try:  # the SDK's server on a private loopback port, behind the front (see the module notes)
            self._server = foxglove.start_server(name="vegplan", host="127.0.0.1", port=0, context=self._ctx,
                                                 server_listener=cast(Any, self))
        except Exception as e:  # the SDK raises its own errors
            raise BridgeError(f"--live {port}: cannot start the Foxglove server ({' '.join(str(e).split())})") from None
        try:
            front = _Front(host, int(port), int(self._server.port))
        except Exception as e:  # the port in use, a bad address
            self._server.stop()
            raise BridgeError(f"--live {port}: cannot serve on {host}:{port} ({' '.join(str(e).split())})") from None
        self._front: _Front | None = front
        self._port = front.port
        self.host = host
        self.messages = 0
        try:
            self._advertise()  # at once: a viewer connecting now sees every topic before the mission starts
        except BaseException:
            self.close()
            raise
        log.info("live view on ws://%s:%d", host, self.port)

    def _advertise(self) -> None:
        """Every topic the mission will carry, advertised before it carries data, so that a client
        can subscribe before the first message (idempotent)."""
        for topic, msgtype in TOPICS.items():
            if topic != "/fix" or self._frame is not None:
                self._channel(topic, msgtype)
        names = set(self._beliefs) | (set(self._scenario.types) if self._scenario is not None else set())
        for name in sorted(names):
            tok = _topic_token(name)
            for key in ("beliefs/{}/mean", "beliefs/{}/std", "measurements/{}/measured_slowdown",
                        "measurements/{}/true_slowdown"):
                self._channel("/" + key.format(tok), _FLOAT64)

    def subscribed(self) -> frozenset[str]:
        """The advertised topics at least one client is subscribed to now."""
        return frozenset(t for t, ch in self._channels.items() if ch.has_sinks())

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return self._port

    @property
    def url(self) -> str:
        """``ws://HOST:PORT``, what Foxglove's "Open connection" takes."""
        return f"ws://{'localhost' if self.host in ('127.0.0.1', '::1') else self.host}:{self.port}"

    # -- foxglove.websocket.ServerListener ---------------------------------------------------------

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed: a state topic's last message is sent again at the next event (the
        server's thread only notes it)."""
        if _is_state(channel.topic):
            with self._lock:
                self._pending.add(channel.topic)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """A client unsubscribed (nothing to do)."""

    # -- publishing ------------------------------------------------------------------------------

    def _channel(self, topic: str, msgtype: str) -> Any:
        ch = self._channels.get(topic)
        if ch is None:
            schema = self._fg.Schema(name=msgtype, encoding="ros2msg", data=MSGDEFS[msgtype].encode("utf-8"))
            ch = self._fg.Channel(topic, schema=schema, message_encoding="cdr", context=self._ctx,
                                  metadata={"offered_qos_profiles": qos_profile(topic in LATCHED)})
            self._channels[topic] = ch
        return ch

    def _encode(self, msgtype: str, msg: Any) -> bytes:
        enc = self._encoders.get(msgtype)
        if enc is None:
            from mcap_ros2._dynamic import serialize_dynamic

            enc = self._encoders[msgtype] = serialize_dynamic(msgtype, MSGDEFS[msgtype])[msgtype]
        return bytes(enc(msg))

    def _data(self, msgtype: str, msg: Any) -> bytes:
        if callable(msg):
            msg = msg()
        return msg if isinstance(msg, bytes) else self._encode(msgtype, msg)

    def _send(self, topic: str, t_s: float, msg: Any, msgtype: str | None = None) -> None:
        """Publish ``msg`` (bytes, or a dict or a callable giving one, encoded only when someone
        listens; a latched topic is always sent; a state topic's last message is kept, to be sent
        again to late subscribers, and encoded then if it was not)."""
        msgtype = msgtype or TOPICS[topic]
        ch = self._channel(topic, msgtype)
        t = _ns(t_s)
        if topic not in LATCHED and not ch.has_sinks():
            if _is_state(topic):
                self._latest[topic] = (t, msgtype, msg)
            return
        data = self._data(msgtype, msg)
        if _is_state(topic):
            self._latest[topic] = (t, msgtype, data)
        ch.log(data, log_time=t)
        self.messages += 1

    def _resend(self) -> None:
        if not self._pending:
            return
        with self._lock:
            topics, self._pending = self._pending, set()
        for topic in sorted(topics):
            if topic in self._latest:
                t, msgtype, msg = self._latest[topic]
                data = self._data(msgtype, msg)
                self._latest[topic] = (t, msgtype, data)
                self._channels[topic].log(data, log_time=t)

    def _grid(self, field: Any, t_s: float) -> None:
        rows, cols = field.shape
        head = self._encode(TOPICS["/map"], {
            "header": _header(t_s),
            "info": {"map_load_time": _stamp(t_s), "resolution": float(field.resolution), "width": cols,
                     "height": rows, "origin": _pose(field.origin[0], field.origin[1], 0.0)},
            "data": []})
        occ = occupancy_from_cost(field.costs, self._lethal_above)
        self._send("/map", t_s, b"".join((head[:-4], struct.pack("<I", occ.size), occ.tobytes())))

    def _send_beliefs(self, t_s: float, names: Iterable[str]) -> None:
        self._send("/beliefs", t_s, lambda: {"data": json.dumps({"t_s": t_s, "beliefs": self._beliefs},
                                                                sort_keys=True)})
        for name in names:
            b, tok = self._beliefs[name], _topic_token(name)
            self._send(f"/beliefs/{tok}/mean", t_s, {"data": b["mean"]}, _FLOAT64)
            self._send(f"/beliefs/{tok}/std", t_s, {"data": b["std"]}, _FLOAT64)

    def publish(self, events: Iterable[Event]) -> Iterator[Event]:
        """Pass a mission's events through, publishing each as it comes (see the module notes).

        Parameters
        ----------
        events : iterable of Event
            A mission's events (:func:`vegplan.mission.iter_mission`).

        Returns
        -------
        iterator of Event
            The same events, unchanged.
        """
        from ..geometry.footprint import HUSKY
        from ..mission import Ended, Measured, Planned, Progress

        self._publish_start()
        st = _Stream(footprint=HUSKY)
        for ev in events:
            self._resend()
            if isinstance(ev, Progress):
                self._on_progress(ev, st)
            elif isinstance(ev, Planned):
                self._on_planned(ev, st)
            elif isinstance(ev, Measured):
                self._on_measured(ev, st)
            elif isinstance(ev, Ended):
                self._on_ended(ev, st)
            yield ev

    def _publish_start(self) -> None:
        """The topics of the start: the robot, its static transforms, the obstacles, the beliefs."""
        self._advertise()
        urdf, statics = _static_transforms()
        self._send("/robot_description", 0.0, {"data": urdf})
        self._send("/tf_static", 0.0, {"transforms": statics})
        if self._scenario is not None:
            self._send("/obstacles", 0.0, _obstacle_markers(self._scenario))
        if self._beliefs:
            self._send_beliefs(0.0, sorted(self._beliefs))

    def _send_pose(self, st: _Stream, t: float, x: float, y: float, yaw: float, v: float, w: float,
                   cmd: tuple[float, float]) -> None:
        """``/tf``, ``/odom``, ``/cmd_vel``, ``/footprint`` and (with a frame) ``/fix`` of the robot
        at ``t``; ``cmd`` the (forward m/s, turn rad/s) commanded."""
        self._send("/tf", t, lambda: pack_tf(t, x, y, _BASE_Z, yaw))
        self._send("/odom", t, lambda: pack_odom(t, x, y, yaw, v, w))
        self._send("/cmd_vel", t, lambda: pack_cmd_vel(t, float(cmd[0]), float(cmd[1])))
        self._send("/footprint", t, lambda: pack_footprint(t, st.footprint.corners(x, y, yaw)))
        to_lonlat = self._to_lonlat
        if to_lonlat is not None:
            self._send("/fix", t, lambda: pack_navsatfix(t, *(float(c[0]) for c in to_lonlat([x], [y]))))

    def _on_progress(self, ev: Any, st: _Stream) -> None:
        """The robot's pose, its speed and yaw rate since the last one; unpaced, at most
        ``max_pose_hz`` a wall second (a mission outruns any viewer); paced, held to the pace."""
        t, p = ev.t_s, ev.pose
        v = w = 0.0
        prev = st.prev
        if prev is not None and t > prev[0]:
            dt = t - prev[0]
            dx, dy = p.x - prev[1], p.y - prev[2]
            v = (dx * math.cos(p.yaw) + dy * math.sin(p.yaw)) / dt
            w = math.remainder(p.yaw - prev[3], math.tau) / dt
        st.prev = (t, p.x, p.y, p.yaw)
        now = time.perf_counter()
        if self._pace is None and now - st.last_pose_wall < self._pose_gap_s:
            return
        st.last_pose_wall = now
        self._send_pose(st, t, p.x, p.y, p.yaw, v, w, getattr(ev, "command", (0.0, 0.0)))
        if self._pace is not None:
            lag = t / self._pace - (time.perf_counter() - st.wall0)
            if lag > 0:
                time.sleep(lag)

    def _on_planned(self, ev: Any, st: _Stream) -> None:
        """``/map`` when the costmap changed since it was last sent, and ``/plan``."""
        f = ev.field
        if f is not None and (f is not st.last_field or f.version != st.last_version):
            self._grid(f, ev.t_s)
            st.last_field, st.last_version = f, f.version
        self._send("/plan", ev.t_s, lambda: _path_bytes(ev.path, ev.t_s))

    def _on_measured(self, ev: Any, st: _Stream) -> None:
        """The measured markers, the measurement (JSON and per type), the type's new belief."""
        m = ev.measurement
        refined = getattr(m, "refined", False)
        if refined:  # the same instance measured again: its value, not a new marker
            st.measured = [(i, t, float(m.slowdown) if i == int(m.obstacle) else v) for i, t, v in st.measured]
        else:
            st.measured.append((int(m.obstacle), ev.type, float(m.slowdown)))
        scenario = self._scenario
        if scenario is not None and (not refined or self._pace is not None):
            measured = list(st.measured)  # as it is now, should it be encoded later
            self._send("/measured", ev.t_s, lambda: _measured_markers(scenario, measured, ev.t_s))
        rec = {"t_s": ev.t_s, "obstacle": int(m.obstacle), "type": ev.type,
               "measured_slowdown": float(m.slowdown), "true_slowdown": float(ev.true_slowdown),
               "std": float(m.std), "blocked": bool(m.blocked),
               "belief_before": {"mean": ev.belief_before.mean, "std": ev.belief_before.std},
               "belief_after": {"mean": ev.belief_after.mean, "std": ev.belief_after.std},
               "changed_cells": int(ev.changed_cells)}
        self._send("/measurements", ev.t_s, lambda: {"data": json.dumps(rec, sort_keys=True)})
        tok = _topic_token(ev.type)
        self._send(f"/measurements/{tok}/measured_slowdown", ev.t_s, {"data": float(m.slowdown)}, _FLOAT64)
        self._send(f"/measurements/{tok}/true_slowdown", ev.t_s, {"data": float(ev.true_slowdown)}, _FLOAT64)
        self._beliefs[ev.type] = {"mean": float(ev.belief_after.mean), "std": float(ev.belief_after.std)}
        self._send_beliefs(ev.t_s, [ev.type])

    def _on_ended(self, ev: Any, st: _Stream) -> None:
        """The last pose (whether or not its step was sent), the final costmap, every belief."""
        t_end = float(ev.report.time_driven_s)
        tr = ev.report.trajectory
        if len(tr):
            te, xe, ye, yawe, cmd = (float(v) for v in tr[-1, :5])
            self._send_pose(st, te, xe, ye, yawe, 0.0, 0.0, (cmd, 0.0))
        cm = ev.costmap
        if cm is not None and (cm.field is not st.last_field or cm.field.version != st.last_version):
            self._grid(cm.field, t_end)
        final: Mapping[str, Any] = ev.report.beliefs
        self._beliefs = {n: {"mean": float(final[n].mean), "std": float(final[n].std)} for n in final}
        self._send_beliefs(t_end, sorted(self._beliefs))

    def hold(self, seconds: float) -> None:
        """Keep serving for ``seconds`` (wall time), sending the state topics' last messages to
        clients that subscribe meanwhile (after the mission, so that a viewer can look at its end)."""
        end = time.perf_counter() + max(0.0, float(seconds))
        while time.perf_counter() < end:
            self._resend()
            time.sleep(min(0.05, max(0.0, end - time.perf_counter())))

    def close(self) -> None:
        """Stop the server (clients get a Close and are disconnected), in a bounded time: the
        SDK's stop is waited for at most :data:`STOP_WAIT_S` (a viewer that stopped reading can
        hold a graceful stop up), then the front drops every connection."""
        def stop() -> None:
            try:
                self._server.stop()
            except Exception:  # pragma: no cover - already stopped
                log.debug("stopping the live view failed", exc_info=True)

        stopper = threading.Thread(target=stop, name="vegplan-live-stop", daemon=True)
        stopper.start()
        stopper.join(STOP_WAIT_S)
        if stopper.is_alive():
            log.info("live view: the Foxglove server's stop is held up by a client; dropping the connections")
        front, self._front = getattr(self, "_front", None), None  # once, whichever thread closes
        if front is not None:
            front.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
