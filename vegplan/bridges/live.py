"""A mission served live over the Foxglove WebSocket protocol (``foxglove-sdk``), as it runs.

:class:`LiveView` starts a Foxglove WebSocket server (loopback only unless told otherwise, port
8765 by default) and :meth:`LiveView.publish` wraps a mission's event stream, passing every event
through unchanged while it publishes the recording's topics (:mod:`vegplan.bridges.record`), in
ROS 2 CDR with the ROS 2 Humble schemas (``ros2msg``), so that Foxglove (``ws://localhost:8765``)
shows the robot drive, feel and replan:

- ``/map`` at the start and every costmap change, ``/plan`` every (re)plan;
- ``/tf``, ``/odom``, ``/footprint`` and, with a ``[frame]``, ``/fix`` at every
  :class:`~vegplan.mission.Progress` event (run the mission with ``progress_every_s`` equal to
  ``control_dt_s`` for the control rate, as ``vegplan run --live`` does). ``/odom``'s twist is
  the speed and yaw rate between successive poses (the events do not carry the odometry);
  there is no live ``/cmd_vel``;
- ``/tf_static``, ``/robot_description``, ``/obstacles`` at the start;
- ``/measured``, ``/measurements``, ``/measurements/TYPE/...`` at every measurement, and
  ``/beliefs``, ``/beliefs/TYPE/mean|std`` at the start (the beliefs given) and after each
  measurement (the measured type's belief; the whole table at the end).

The latched topics (``/map``, ``/tf_static``, ``/robot_description``, ``/obstacles``) are sent
again when a client subscribes to them, at the next event (or while :meth:`LiveView.hold`
waits), so a viewer that connects late still gets the map and the robot model. Messages are
stamped in simulated time (from 0 ns), as in the recording.

A message is encoded only when a client is subscribed to its channel, and the control-rate
ones are packed directly (:mod:`vegplan.bridges._cdr`). With no client, ``--live`` costs a
mission little; with a client subscribed to every channel, foxglove-sdk's ``Channel.log`` (three
calls per control step) and the generic encoding of the markers and plans slow a kinematic
mission down severalfold.
"""

from __future__ import annotations

import json
import logging
import math
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Mapping, cast

from . import BridgeError
from ._cdr import pack_footprint, pack_navsatfix, pack_odom, pack_tf
from .nav2 import DEFAULT_LETHAL_ABOVE, occupancy_from_cost
from .record import (_BASE_Z, _FLOAT64, LATCHED, MSGDEFS, TOPICS, _header, _measured_markers, _obstacle_markers,
                     _path_bytes, _pose, _stamp, _static_transforms, _topic_token, qos_profile)

if TYPE_CHECKING:
    from ..beliefs import BeliefDB
    from ..maps.gis import LocalFrame
    from ..mission import Event
    from ..scenario import Scenario

__all__ = ["LiveView", "DEFAULT_PORT", "DEFAULT_HOST"]

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""
DEFAULT_HOST = "127.0.0.1"
"""The loopback address: the live view is not reachable from other machines unless asked."""


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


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

        if pace is not None and not (math.isfinite(pace) and pace > 0):
            raise BridgeError(f"live pace must be a positive number of simulated seconds per second, got {pace!r}")
        occupancy_from_cost(0.0, lethal_above)  # a bad threshold fails now
        self._fg = foxglove
        self._ctx = foxglove.Context()
        self._lock = threading.Lock()
        self._pending: set[str] = set()
        self._channels: dict[str, Any] = {}
        self._encoders: dict[str, Callable[[Any], bytes]] = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        if not (math.isfinite(max_pose_hz) and max_pose_hz > 0):
            raise BridgeError(f"live max_pose_hz must be a positive number of messages per second, got {max_pose_hz!r}")
        self._scenario, self._frame, self._pace = scenario, frame, pace
        self._pose_gap_s = 1.0 / float(max_pose_hz)
        self._to_lonlat = frame.to_lonlat() if frame is not None else None
        self._lethal_above = float(lethal_above)
        self._beliefs: dict[str, dict[str, float]] = ({n: {"mean": float(beliefs[n].mean), "std": float(beliefs[n].std)}
                                                       for n in beliefs} if beliefs is not None else {})
        try:
            self._server = foxglove.start_server(name="vegplan", host=host, port=int(port), context=self._ctx,
                                                 server_listener=cast(Any, self))
        except Exception as e:  # the SDK raises its own errors (port in use, bad address)
            raise BridgeError(f"--live {port}: cannot serve on {host}:{port} ({' '.join(str(e).split())})") from None
        self.host = host
        self.messages = 0
        try:
            self._advertise()  # at once: a viewer connecting now sees every topic before the mission starts
        except BaseException:
            self._server.stop()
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
        return int(self._server.port)

    @property
    def url(self) -> str:
        """``ws://HOST:PORT``, what Foxglove's "Open connection" takes."""
        return f"ws://{'localhost' if self.host in ('127.0.0.1', '::1') else self.host}:{self.port}"

    # -- foxglove.websocket.ServerListener ---------------------------------------------------------

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed: a latched topic is sent again at the next event (the server's
        thread only notes it)."""
        if channel.topic in LATCHED:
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

    def _send(self, topic: str, t_s: float, msg: Any, msgtype: str | None = None) -> None:
        """Publish ``msg`` (bytes, or a dict or a callable giving one, encoded only when someone
        listens; a latched topic is always encoded, to be sent again to late subscribers)."""
        msgtype = msgtype or TOPICS[topic]
        ch = self._channel(topic, msgtype)
        latched = topic in LATCHED
        if not latched and not ch.has_sinks():
            return
        if callable(msg):
            msg = msg()
        data = msg if isinstance(msg, bytes) else self._encode(msgtype, msg)
        t = _ns(t_s)
        if latched:
            self._latched[topic] = (t, data)
        ch.log(data, log_time=t)
        self.messages += 1

    def _resend(self) -> None:
        if not self._pending:
            return
        with self._lock:
            topics, self._pending = self._pending, set()
        for topic in topics:
            if topic in self._latched:
                t, data = self._latched[topic]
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

    def _send_pose(self, st: _Stream, t: float, x: float, y: float, yaw: float, v: float, w: float) -> None:
        """``/tf``, ``/odom``, ``/footprint`` and (with a frame) ``/fix`` of the robot at ``t``."""
        self._send("/tf", t, lambda: pack_tf(t, x, y, _BASE_Z, yaw))
        self._send("/odom", t, lambda: pack_odom(t, x, y, yaw, v, w))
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
        self._send_pose(st, t, p.x, p.y, p.yaw, v, w)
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
            measured = st.measured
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
            te, xe, ye, yawe = (float(v) for v in tr[-1, :4])
            self._send_pose(st, te, xe, ye, yawe, 0.0, 0.0)
        cm = ev.costmap
        if cm is not None and (cm.field is not st.last_field or cm.field.version != st.last_version):
            self._grid(cm.field, t_end)
        final: Mapping[str, Any] = ev.report.beliefs
        self._beliefs = {n: {"mean": float(final[n].mean), "std": float(final[n].std)} for n in final}
        self._send_beliefs(t_end, sorted(self._beliefs))

    def hold(self, seconds: float) -> None:
        """Keep serving for ``seconds`` (wall time), sending the latched topics to clients that
        subscribe meanwhile (after the mission, so that a viewer can look at its end)."""
        end = time.perf_counter() + max(0.0, float(seconds))
        while time.perf_counter() < end:
            self._resend()
            time.sleep(min(0.05, max(0.0, end - time.perf_counter())))

    def close(self) -> None:
        """Stop the server (clients are disconnected)."""
        try:
            self._server.stop()
        except Exception:  # pragma: no cover - already stopped
            log.debug("stopping the live view failed", exc_info=True)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
