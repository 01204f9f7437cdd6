"""A live ROS 2 node over DDS, without rclpy: learn from ``/cmd_vel`` and ``/odom`` as the robot
drives and feed Nav2 the learnt costmap (``vegplan ros2``).

ROS 2 talks DDS. A plain DDS participant that names its topics ``rt/<name>`` and its types
``<pkg>::msg::dds_::<Type>_``, sends CDR, and offers the QoS each ROS 2 subscriber asks for is a
ROS 2 node to every other node. This one is an Eclipse Cyclone DDS participant (the ``cyclonedds``
binding, the library under ``rmw_cyclonedds``); :mod:`vegplan.bridges._ros2msgs` has the types and
the bytes.

Two parts:

- :class:`TopicLearner` knows no DDS: it takes the messages' CDR bytes as they come
  (:meth:`~TopicLearner.on_cmd`, :meth:`~TopicLearner.on_odom`, :meth:`~TopicLearner.on_tf`),
  builds the same :class:`~vegplan.sim.base.Proprioception` samples as ``vegplan learn``
  (:mod:`vegplan.bridges.bag`) and feeds them through the same feeder to the mission's
  :class:`~vegplan.mission.core.LearningCore` (same meter, same learner, same seeds), then hands
  what is to be published to a ``publish(key, bytes)`` function and the beliefs to ``save``.
- :class:`Ros2Node` is the participant: the readers and writers, a wait set, and a loop that
  takes what arrived and gives it to the learner until told to stop.

Samples (as ``vegplan learn``)
------------------------------
One per odometry message: ``TwistStamped`` commands put every time on the messages' header stamps,
plain ``Twist`` (no header) on the node's receive times, for both topics (one clock, never a mix):
:class:`Ros2Node` gives each message its own (:meth:`Ros2Node._rx_ns`: its DDS source timestamp
plus its writer's least delay, on a clock that never steps back), so that messages taken together
keep their own times. The command in force is the latest at or before the odometry's time, zero
once older than ``cmd_timeout_s``. ``map -> odom`` on ``/tf`` or ``/tf_static`` (the latest at or
before, or the first heard) is composed with the odometry; until one is heard the odometry frame
is the map frame (said once). Each ``map -> X`` is kept for the last ``_TF_WINDOW_S`` (10 s) before
its newest (at most ``_TF_KEEP``, 1000). Odometry silent for more than ``gap_s`` ends the meter's
contact. Times are from the first sample. Fed the messages of a bag in order, the node gives the
beliefs ``vegplan learn`` gives on that bag (``tests/bridges/test_ros2.py``).

Bad input never stops it: a message that does not decode, a NaN or infinite twist, odometry or
transform, odometry out of order or repeated, a command out of order (up to a second behind the
newest), a jump in the odometry (more than ``0.5 m + 10 m/s`` over the time since the previous
message: skipped, and the contact ends), a clock that goes back by more than a second: the
odometry's is a restart (the time goes on after a gap from there), the commands' a restart of the
commands (those heard before are dropped: a single command stamped far ahead costs only them).
Each is counted (:attr:`TopicLearner.bad`), logged once per kind, and skipped. Transforms between
other frames (``odom -> base_link``, the joints) are ordinary traffic, not counted.

Resistance cells (a learner that learns them, :mod:`vegplan.learners.resistance`) are painted into
the grid as they change, as the mission paints them, and sent as updates; the beliefs (whose
``site`` holds them) are sent and saved for them at most once a second, and at :meth:`finish`.

What it publishes (keys of ``publish``)
---------------------------------------
- ``costmap``: ``nav_msgs/OccupancyGrid`` in ``map_frame``, occupancy as the Nav2 export
  (:func:`vegplan.bridges.nav2.occupancy_from_cost` of the costmap of the planned costs, every
  solid and every type planned lethal at 254, as :func:`~vegplan.bridges.nav2.export_costs`); at
  the start (stamped 0), when a repaint covers more than ``full_above`` of the grid, and again
  (stamped as the last change) once updates have made the last one stale and ``refresh_s`` passed
  without a change, so that a subscriber that joins late gets the latest grid;
- ``costmap_updates``: ``map_msgs/OccupancyGridUpdate``, the window of cells a measurement
  changed, stamped as the odometry sample that completed the measurement;
- ``beliefs``: ``std_msgs/String``, the belief file's JSON (:meth:`vegplan.beliefs.BeliefDB.to_json`),
  at the start and after every change;
- ``measurements``: ``std_msgs/String``, one JSON object per measurement.

The beliefs are saved (``save``, atomically) after every change, before the next sample is read:
a ``kill -9`` loses at most the measurement being fused.
"""

from __future__ import annotations

import bisect
import json
import logging
import math
import os
import re
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..beliefs import Belief, BeliefDB
from ..errors import BridgeError, VegplanError
from ..scenario import Scenario

__all__ = ["DISCOVERY", "DEFAULT_TOPICS", "LOCALHOST_CONFIG", "Topics", "TopicLearner", "Ros2Node",
           "check_topic_name", "dds_config", "domain_id", "nav2_static_layer_params", "nav2_params_text"]

log = logging.getLogger(__name__)

DISCOVERY = ("localhost", "subnet")
"""The discovery ranges: ``localhost`` (the default; the loopback interface, unicast, no
multicast, as ROS 2's ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) or ``subnet`` (the robot's
network: the user's ``CYCLONEDDS_URI``, else Cyclone DDS's defaults)."""

LOCALHOST_CONFIG = (
    '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><General><Interfaces>'
    '<NetworkInterface address="127.0.0.1"/></Interfaces><AllowMulticast>false</AllowMulticast></General>'
    '<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>'
    '<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>')
"""Cyclone DDS's configuration for localhost discovery: the 127.0.0.1 interface, no multicast,
the peers found by unicast on 127.0.0.1 (participant indices 0..32)."""

DEFAULT_TOPICS: Mapping[str, str] = {
    "cmd_vel": "/cmd_vel", "odom": "/odom", "tf": "/tf", "tf_static": "/tf_static",
    "costmap": "/vegplan/costmap", "beliefs": "/vegplan/beliefs", "measurements": "/vegplan/measurements"}
"""The node's topics by key; the costmap's updates are on the costmap's name + ``_updates``
(Nav2's static layer subscribes there)."""

_NAME = re.compile(r"^/?[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_JUMP_M, _JUMP_MPS = 0.5, 10.0  # odometry moving more than 0.5 m + 10 m/s x dt between messages jumped
_CLOCK_BACK_S = 1.0  # a clock this far behind the last sample restarted
_SITE_EVERY_S = 1.0  # beliefs sent and saved at most this often for resistance cells alone (s)
_TF_WINDOW_S, _TF_KEEP = 10.0, 1000  # the /tf history kept per child frame: 10 s before the newest, at most 1000


def check_topic_name(name: str, what: str = "topic") -> str:
    """``name`` as an absolute ROS 2 topic name (a relative one is taken from ``/``).

    Raises
    ------
    BridgeError
        Not a ROS 2 name: empty, a character other than letters, digits, ``_`` and ``/``, a
        token starting with a digit, ``//`` or a trailing ``/``.
    """
    if not isinstance(name, str) or not _NAME.match(name) or name.startswith("~"):
        raise BridgeError(f"{what} {name!r}: not a ROS 2 topic name (letters, digits, '_' and '/', "
                          "each token starting with a letter or '_', e.g. /robot/cmd_vel)")
    return name if name.startswith("/") else "/" + name


@dataclass(frozen=True)
class Topics:
    """The node's topic names (absolute ROS 2 names); :meth:`remapped` takes ``FROM:=TO`` rules."""

    cmd_vel: str = DEFAULT_TOPICS["cmd_vel"]
    odom: str = DEFAULT_TOPICS["odom"]
    tf: str = DEFAULT_TOPICS["tf"]
    tf_static: str = DEFAULT_TOPICS["tf_static"]
    costmap: str = DEFAULT_TOPICS["costmap"]
    beliefs: str = DEFAULT_TOPICS["beliefs"]
    measurements: str = DEFAULT_TOPICS["measurements"]

    def __post_init__(self) -> None:
        for key in DEFAULT_TOPICS:
            object.__setattr__(self, key, check_topic_name(getattr(self, key), f"topic {key}"))

    @property
    def costmap_updates(self) -> str:
        """The costmap's updates: ``costmap + "_updates"``, where Nav2's static layer listens."""
        return self.costmap + "_updates"

    def remapped(self, rules: Mapping[str, str]) -> "Topics":
        """These topics with every name ``FROM`` in ``rules`` renamed ``TO`` (ROS 2 remapping)."""
        rules = {check_topic_name(a, "remap"): check_topic_name(b, "remap") for a, b in rules.items()}
        unknown = sorted(set(rules) - {getattr(self, k) for k in DEFAULT_TOPICS})
        if unknown:
            raise BridgeError(f"remap {unknown[0]}: the node has no such topic "
                              f"({', '.join(getattr(self, k) for k in DEFAULT_TOPICS)})")
        return replace(self, **{k: rules.get(getattr(self, k), getattr(self, k)) for k in DEFAULT_TOPICS})

    def names(self) -> dict[str, str]:
        """Every topic by key, the updates' included."""
        return {**{k: getattr(self, k) for k in DEFAULT_TOPICS}, "costmap_updates": self.costmap_updates}


def domain_id(value: int | None, env: Mapping[str, str]) -> int:
    """The DDS domain: ``value``, else ``ROS_DOMAIN_ID``, else 0; in ``[0, 232]``.

    Raises
    ------
    BridgeError
        A value, or a ``ROS_DOMAIN_ID``, that is not an integer in ``[0, 232]``.
    """
    what, raw = ("--domain-id", value) if value is not None else ("ROS_DOMAIN_ID", env.get("ROS_DOMAIN_ID", "").strip())
    if raw == "":
        return 0
    try:
        d = int(raw)
    except (TypeError, ValueError):
        raise BridgeError(f"{what} {raw!r}: a DDS domain is an integer in [0, 232]") from None
    if not 0 <= d <= 232:
        raise BridgeError(f"{what} {raw}: a DDS domain is an integer in [0, 232]")
    return d


def dds_config(discovery: str, env: Mapping[str, str]) -> str | None:
    """Cyclone DDS's configuration for ``discovery`` (see :data:`DISCOVERY`): for ``localhost``,
    the user's ``CYCLONEDDS_URI`` (if set) with :data:`LOCALHOST_CONFIG` laid over it (their other
    settings hold, discovery stays on loopback); for ``subnet``, None (Cyclone reads the user's
    ``CYCLONEDDS_URI``, or takes its defaults)."""
    if discovery not in DISCOVERY:
        raise BridgeError(f"discovery must be one of {', '.join(DISCOVERY)}, got {discovery!r}")
    if discovery == "subnet":
        return None
    user = env.get("CYCLONEDDS_URI", "").strip()
    return f"{user},{LOCALHOST_CONFIG}" if user else LOCALHOST_CONFIG


def nav2_static_layer_params(costmap_topic: str, resolution_m: float, grown_by_m: float,
                             robot_radius_m: float) -> dict[str, Any]:
    """Nav2 parameters (``ros__parameters`` trees of both costmaps) for a static layer fed by the
    node: :func:`vegplan.bridges.nav2.nav2_params` (``trinary_costmap: false`` and
    ``lethal_cost_threshold: 100`` on the costmaps, the inflation advice of the export) with the
    static layer reading ``costmap_topic`` (``map_topic``), its updates
    (``subscribe_to_updates: true``) and the latched grid (``map_subscribe_transient_local: true``).
    No ``map_server``: the grid comes from the node."""
    from .nav2 import nav2_params

    params = nav2_params("", resolution_m, grown_by_m, robot_radius_m)
    params.pop("map_server")
    for name in ("global_costmap", "local_costmap"):
        layer = params[name][name]["ros__parameters"]["static_layer"]
        layer.update({"map_topic": costmap_topic, "subscribe_to_updates": True, "map_subscribe_transient_local": True})
    return params


def nav2_params_text(costmap_topic: str, resolution_m: float, grown_by_m: float, robot_radius_m: float) -> str:
    """:func:`nav2_static_layer_params` as YAML, with why each setting matters."""
    import yaml

    head = ("# Nav2 parameters for vegplan ros2 (Humble, Jazzy, Kilted): merge into your nav2_params.yaml.\n"
            "# The static layer reads the node's grid on map_topic and its changed windows on map_topic + _updates\n"
            "# (subscribe_to_updates), the grid latched (map_subscribe_transient_local: reliable, transient-local).\n"
            "# trinary_costmap: false on both costmaps keeps vegetation graded: Nav2's default (true) makes\n"
            "# every occupancy from 1 to 99 free. Only occupancy 100 is lethal (lethal_cost_threshold: 100).\n")
    doc = nav2_static_layer_params(costmap_topic, resolution_m, grown_by_m, robot_radius_m)
    return head + yaml.safe_dump(doc, sort_keys=False)


# -- the learner over messages --------------------------------------------------------------------


@dataclass
class _Grid:
    """The published grid: the costmap, its occupancy, and whether updates made the last full one stale."""

    cm: Any
    occ: np.ndarray
    stale_since_ns: int | None = None  # the stamp of the first update after the last full grid
    last_change_ns: int = 0
    last_change_wall: float = 0.0
    full: int = 0
    updates: int = 0


@dataclass
class _Cmds:
    """Commands heard, in time order (pruned to the one in force and later)."""

    t: list[int] = field(default_factory=list)
    v: list[tuple[float, float]] = field(default_factory=list)

    def add(self, t: int, vw: tuple[float, float]) -> str | None:
        """Take a command at ``t`` (ns); the kind of bad input it is, or None.

        A command up to ``_CLOCK_BACK_S`` (1 s) behind the newest is out of order (skipped); one
        further behind is the command clock going back (a restart, a clock step, or the newest
        was an outlier stamped ahead): the commands heard before are dropped and it is taken."""
        if self.t and t < self.t[-1]:
            if (self.t[-1] - t) * 1e-9 <= _CLOCK_BACK_S:
                return "command out of order"
            self.t.clear()
            self.v.clear()
            self.t.append(t)
            self.v.append(vw)
            return "command clock went back"
        self.t.append(t)
        self.v.append(vw)
        return None

    def at(self, t: int, timeout_ns: float) -> tuple[float, float]:
        k = bisect.bisect_right(self.t, t) - 1
        if k < 0:
            return 0.0, 0.0
        if k > 0:  # what is older than the one in force is never used again (odometry is in order)
            del self.t[:k], self.v[:k]
        return self.v[0] if (t - self.t[0]) <= timeout_ns else (0.0, 0.0)


@dataclass
class _Transforms:
    """The ``map -> child`` transforms heard for one child frame, in time order, bounded: those
    older than ``_TF_WINDOW_S`` (10 s) before the newest are dropped (but the latest of them, still
    in force there), and no more than ``_TF_KEEP`` (1000) are kept."""

    t: list[int] = field(default_factory=list)
    v: list[tuple[float, float, float]] = field(default_factory=list)

    def add(self, t: int, xyyaw: tuple[float, float, float]) -> None:
        k = bisect.bisect_right(self.t, t)
        self.t.insert(k, t)
        self.v.insert(k, xyyaw)
        cut = max(bisect.bisect_right(self.t, self.t[-1] - int(_TF_WINDOW_S * 1e9)) - 1, len(self.t) - _TF_KEEP, 0)
        if cut:
            del self.t[:cut], self.v[:cut]

    def at(self, t: int) -> tuple[float, float, float]:
        """The latest at or before ``t`` (or the first heard); older ones are dropped (odometry is in order)."""
        k = max(bisect.bisect_right(self.t, t) - 1, 0)
        if k > 0:
            del self.t[:k], self.v[:k]
        return self.v[0]


class TopicLearner:
    """Learns from ROS 2 messages as they arrive (see the module notes).

    Parameters
    ----------
    scenario : Scenario or str or os.PathLike
        The map the robot drives on (its frame is ``map_frame``).
    publish : callable
        ``publish(key, cdr_bytes)`` for ``costmap``, ``costmap_updates``, ``beliefs`` and
        ``measurements``.
    save : callable, optional
        ``save(beliefs)`` after every change of the beliefs (e.g. ``lambda b: b.save(path)``);
        its ``OSError`` or :class:`~vegplan.errors.VegplanError` (a shared file's lock held too
        long) is logged and counted, and the node goes on.
    beliefs : mapping of str to Belief, optional
        Beliefs to start from, over the scenario's priors.
    learner, learner_options, seed, meter_options
        As :func:`vegplan.bridges.bag.learn_from_bags`.
    stamped : bool
        The commands are ``TwistStamped`` (times from the header stamps) rather than ``Twist``
        (the receive times).
    map_frame : str
        The scenario's frame on ``/tf``, and the grid's ``frame_id``.
    cmd_timeout_s, gap_s : float
        As :func:`vegplan.bridges.bag.read_bag` (s).
    lethal_above : float
        Cells of at least this cost (costmap units) are occupancy 100.
    inflate : bool
        The grid's obstacles grown by the scenario's ``footprint_radius`` (as ``vegplan export``);
        False: as drawn (``--no-inflate``).
    full_above : float
        A repaint covering more than this fraction of the grid is sent as a whole grid.
    refresh_s : float
        Wall time (s) without a change after which a grid made stale by updates is sent whole.
    """

    def __init__(self, scenario: Scenario | str | os.PathLike[str], publish: Callable[[str, bytes], None], *,
                 save: Callable[[BeliefDB], None] | None = None, beliefs: Mapping[str, Belief] | None = None,
                 learner: str | None = None, learner_options: Mapping[str, Any] | None = None, seed: int = 0,
                 meter_options: Mapping[str, Any] | None = None, stamped: bool = False, map_frame: str = "map",
                 cmd_timeout_s: float = 0.5, gap_s: float = 0.5, lethal_above: float = 250.0, inflate: bool = True,
                 full_above: float = 0.5, refresh_s: float = 2.0) -> None:
        from ..learners import make_learner
        from ..learners.base import DEFAULT_LEARNER
        from ..mission.core import LearningCore
        from .bag import _Feeder, _load, near_boxes
        from .nav2 import check_lethal_above

        self.scenario = sc = _load(scenario)
        self.learner = learner or DEFAULT_LEARNER
        self._publish, self._save = publish, save
        self.stamped, self.map_frame = bool(stamped), map_frame.lstrip("/") or "map"
        self.cmd_timeout_ns, self.gap_s = float(cmd_timeout_s) * 1e9, float(gap_s)
        self.lethal_above = check_lethal_above(lethal_above)
        self.full_above, self.refresh_s = float(full_above), float(refresh_s)
        start = sc.prior_beliefs() if beliefs is None else sc.prior_beliefs().merged(beliefs)
        # as learn_from_bags' first bag: the draws of a mission with the seed
        _, draws, redraws, _ = np.random.SeedSequence(int(seed)).spawn(4)
        self.feeder = _Feeder(sc)
        self.feeder.core = self.core = LearningCore(
            sc, make_learner(self.learner, **dict(learner_options or {})), start, rng=np.random.default_rng(redraws),
            start_rng=np.random.default_rng(draws), meter_options=meter_options, t0_s=0.0)
        self.beliefs_before = self.core.beliefs
        self._boxes = near_boxes(sc, float(self.core.footprint.circumradius) + 1e-6)
        types = sc.obstacle_types()
        self._solid = np.fromiter((sc.types[t].solid for t in types), dtype=bool, count=len(types))
        self.bad: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self.samples = 0
        self.save_failures = 0
        self._cmds = _Cmds()
        self._tf: dict[str, _Transforms] = {}  # child of map_frame -> its transforms
        self._t0: int | None = None  # base of the times (ns) and the offset (s) after a restart
        self._offset_s = 0.0
        self._last_ns: int | None = None
        self._prev_t: float | None = None
        self._prev_odom: tuple[int, float, float] | None = None  # t, x, y of the last finite odometry
        self._last_pose: tuple[int, float, float] | None = None  # t, x, y of the last sample taken
        self._reset = False
        self._pose_source = ""
        self.cpu_s = 0.0
        self.first_wall: float | None = None
        self._site_dirty, self._site_sent = False, 0.0  # resistance cells not yet in the beliefs sent
        self._sent_site: Any = None
        self.latencies: list[tuple[int, float]] = []  # (stamp, wall time from the odometry's receipt to publish)
        self._grid = self._make_grid(inflate)

    # -- output -----------------------------------------------------------------------------------

    def _export_costs(self) -> np.ndarray:
        from .nav2 import exported_costs

        return exported_costs(self.core.planned_costs, self._solid, self.learner)

    def _make_grid(self, inflate: bool) -> _Grid:
        from ..costmap import costmap_for
        from .nav2 import occupancy_from_cost

        raster = self.scenario if inflate else replace(self.scenario, footprint_radius=0.0)
        self.grown_by_m = float(self.scenario.footprint_radius) if inflate else 0.0
        costs = self._export_costs()
        cm = costmap_for(raster, costs)
        cm.update(costs, np.arange(len(costs)))  # the repaint's kernels made ready now, not at the first measurement
        self._grid = _Grid(cm, np.zeros(0, dtype=np.int8))
        res = self.core.resistance
        if res is not None and res.planned:  # cells from the belief file, as a mission paints them
            self._paint_resistance(res.planned)
        self._grid.occ = occupancy_from_cost(cm.field.costs, self.lethal_above)
        return self._grid

    @property
    def costmap(self) -> Any:
        """The costmap published (:class:`vegplan.costmap.ScenarioCostmap`)."""
        return self._grid.cm

    @property
    def occupancy(self) -> np.ndarray:
        """The grid's occupancy as last published or updated (``int8``, rows from the bottom)."""
        return self._grid.occ

    def _send_grid(self, stamp_ns: int) -> None:
        from ._ros2msgs import pack_grid

        f = self._grid.cm.field
        self._publish("costmap", pack_grid(stamp_ns, self.map_frame, f.resolution, f.origin, self._grid.occ))
        self._grid.full += 1
        self._grid.stale_since_ns = None

    def _send_beliefs(self) -> None:
        from ._ros2msgs import pack_string

        b = self.core.beliefs
        self._sent_site = b.site
        self._publish("beliefs", pack_string(json.dumps(b.to_json(), sort_keys=True)))

    def start(self) -> None:
        """Publish the first grid (stamped 0) and the beliefs."""
        self._send_grid(0)
        self._send_beliefs()

    def tick(self, wall_s: float) -> None:
        """Send the grid whole when updates made it stale and ``refresh_s`` passed without a
        change; the beliefs, when resistance cells changed and a second passed."""
        if self._site_dirty and wall_s - self._site_sent >= _SITE_EVERY_S:
            self._flush_site()
        g = self._grid
        if g.stale_since_ns is not None and wall_s - g.last_change_wall >= self.refresh_s:
            self._send_grid(g.last_change_ns)

    def finish(self) -> None:
        """Send the beliefs (and save them) if resistance cells changed since they were last
        sent, and the grid whole if updates made it stale (the node is stopping)."""
        self._flush_site()
        if self._grid.stale_since_ns is not None:
            self._send_grid(self._grid.last_change_ns)

    def _repaint(self, stamp_ns: int) -> int:
        g = self._grid
        return self._send_window(g.cm.update(self._export_costs()), stamp_ns)

    def _send_window(self, changed: Any, stamp_ns: int) -> int:
        """Send the window of the ``changed`` cells (an update, or the whole grid when it covers
        more than ``full_above``) if their occupancy moved; the number of cells changed."""
        from ._ros2msgs import pack_grid_update
        from .nav2 import occupancy_from_cost

        g = self._grid
        if not len(changed):
            return 0
        r0, r1 = int(changed.rows.min()), int(changed.rows.max()) + 1
        c0, c1 = int(changed.cols.min()), int(changed.cols.max()) + 1
        window = occupancy_from_cost(g.cm.field.costs[r0:r1, c0:c1], self.lethal_above)
        if np.array_equal(window, g.occ[r0:r1, c0:c1]):
            return len(changed)
        g.occ[r0:r1, c0:c1] = window
        g.last_change_ns, g.last_change_wall = stamp_ns, time.monotonic()
        if window.size > self.full_above * g.occ.size:
            self._send_grid(stamp_ns)
        else:
            self._publish("costmap_updates", pack_grid_update(stamp_ns, self.map_frame, c0, r0, window))
            g.updates += 1
            if g.stale_since_ns is None:
                g.stale_since_ns = stamp_ns
        return len(changed)

    def _paint_resistance(self, cells: Mapping[tuple[int, int], float]) -> Any:
        """Paint learnt resistance cells (:mod:`vegplan.learners.resistance`) into the grid's
        costmap, as the mission paints them into its own (lethal ones grown as the grid's obstacles
        are, :func:`vegplan.bridges.nav2.paint_learnt_cells`): the costmap cells whose cost moved."""
        res = self.core.resistance
        assert res is not None
        f = self._grid.cm.field
        flat, costs = res.grid_cells(cells, f.shape, f.resolution, tuple(f.origin), self.grown_by_m)
        return self._grid.cm.set_resistance(flat, costs)

    def _resistance(self, stamp_ns: int) -> None:
        """The resistance cells the last sample changed: painted and sent as an update; the
        beliefs (their ``site`` holds the cells) sent and saved at most once a second for them."""
        changed, self.core.resistance_changed = self.core.resistance_changed, {}
        if changed:
            self._send_window(self._paint_resistance(changed), stamp_ns)
        self._site_dirty = True
        now = time.monotonic()
        if now - self._site_sent >= _SITE_EVERY_S:
            self._flush_site()

    def _flush_site(self) -> None:
        if self._site_dirty:
            self._site_dirty, self._site_sent = False, time.monotonic()
            if self.core.beliefs.site != self._sent_site:
                self._send_beliefs()
                self._save_beliefs()

    def _measurement(self, u: Any, stamp_ns: int, cells: int) -> None:
        from ._ros2msgs import pack_string

        ev = u.evidence
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        b0, b1 = u.belief_before, u.belief_after
        msg = {"t_s": float(u.t_s), "stamp": {"sec": sec, "nanosec": nsec}, "obstacle": int(ev.obstacle),
               "id": self.scenario.obstacles[ev.obstacle].id, "type": u.types[0], "slowdown": float(ev.slowdown),
               "std": float(ev.std), "samples": int(ev.samples), "blocked": bool(ev.blocked),
               "refined": bool(ev.refined), "belief_before": {"mean": b0.mean, "std": b0.std},
               "belief_after": {"mean": b1.mean, "std": b1.std}, "changed_cells": cells}
        self._publish("measurements", pack_string(json.dumps(msg)))

    def _updates(self, updates: list[Any], stamp_ns: int, rx_wall: float) -> None:
        from ..mission.proprioception import Measurement

        for u in updates:
            cells = self._repaint(stamp_ns) if u.costs_updated else 0
            if isinstance(u.evidence, Measurement):
                self.latencies.append((stamp_ns, time.perf_counter() - rx_wall))  # the costmap is out
                self._measurement(u, stamp_ns, cells)
            if u.beliefs_after is not u.beliefs_before and u.beliefs_after != u.beliefs_before:
                self._site_dirty, self._site_sent = False, time.monotonic()  # the cells go with them
                self._send_beliefs()
                self._save_beliefs()

    def _save_beliefs(self) -> None:
        if self._save is None:
            return
        try:
            self._save(self.core.beliefs)
        except (OSError, VegplanError) as e:  # a full disk, a lock held too long, a file made no belief file
            self.save_failures += 1
            self._bad("beliefs not written", f"{e}")

    # -- input ------------------------------------------------------------------------------------

    def _bad(self, kind: str, detail: str) -> None:
        self.bad[kind] += 1
        if self.bad[kind] == 1:
            log.warning("%s: %s (skipped; counted, not logged again)", kind, detail)

    def _decode(self, kind: str, data: bytes, fast: Callable[[], Any], msgtype: str,
                slow: Callable[[Any], Any]) -> Any:
        """A message's fields, from the fast reader (little-endian CDR) or rosbags' deserializer
        (big-endian); None, counted, when it does not decode."""
        self.received[kind] += 1
        try:
            got = fast()
            if got is None:
                got = slow(_typestore().deserialize_cdr(bytes(data), msgtype))
            return got
        except Exception as e:  # noqa: BLE001 - whatever the bytes make the readers raise
            self._bad(f"malformed {kind}", f"{type(e).__name__}: {e}")
            return None

    def on_cmd(self, data: bytes, rx_ns: int) -> None:
        """A velocity command (``Twist`` or ``TwistStamped`` bytes) received at ``rx_ns`` (ns)."""
        from .bag import _fast_cmd, _slow_cmd

        msgtype = "geometry_msgs/msg/TwistStamped" if self.stamped else "geometry_msgs/msg/Twist"
        got = self._decode("command", data, lambda: _fast_cmd(data, False, self.stamped), msgtype,
                           lambda m: _slow_cmd(m, self.stamped))
        if got is None:
            return
        stamp, v, w = got
        if not (math.isfinite(v) and math.isfinite(w)):
            self._bad("NaN or infinite twist", f"linear.x {v}, angular.z {w}")
            return
        t = stamp if self.stamped else rx_ns
        last = self._cmds.t[-1] if self._cmds.t else t
        kind = self._cmds.add(t, (v, w))
        if kind is not None:
            self._bad(kind, f"{(last - t) * 1e-9:.3f} s behind the previous command"
                      + (": the commands before it dropped" if kind == "command clock went back" else ""))

    def on_tf(self, data: bytes, rx_ns: int, static: bool = False) -> None:
        """A ``tf2_msgs/TFMessage`` received at ``rx_ns`` (ns) on ``/tf`` (or ``/tf_static``:
        ``static``, where transforms without ``map`` are the robot's own joints, not counted)."""
        from .bag import _fast_tf, _slow_tf

        trs = self._decode("transform", data, lambda: _fast_tf(data, False), "tf2_msgs/msg/TFMessage", _slow_tf)
        if trs is None:
            return
        for stamp, parent, child, tx, ty, tyaw in trs:
            if parent != self.map_frame:  # odom -> base_link, the joints: ordinary traffic, not the node's
                continue
            if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tyaw)):
                self._bad("NaN or infinite transform", f"{parent} -> {child}")
                continue
            t = stamp if (self.stamped and stamp > 0) else rx_ns
            self._tf.setdefault(child, _Transforms()).add(t, (tx, ty, tyaw))

    def _map_pose(self, odom_frame: str, t: int, x: float, y: float, yaw: float) -> tuple[float, float, float, bool]:
        """The pose in the map frame (``map -> odom`` composed, as ``vegplan learn`` does), and
        whether the pose source changed."""
        rows = self._tf.get(odom_frame)
        source = "tf" if rows is not None else "odom"
        switched = bool(self._pose_source) and source != self._pose_source
        if source != self._pose_source:
            if rows is not None:  # said loud only when it changes the frame the poses were in
                (log.warning if switched else log.info)(
                    "%s -> %s heard: poses in %s from now on%s", self.map_frame, odom_frame, self.map_frame,
                    " (the contact ends there)" if switched else "")
            else:
                log.warning("no %s -> %s heard on /tf: the odometry frame %s is the map frame until one comes",
                            self.map_frame, odom_frame, odom_frame)
            self._pose_source = source
        if rows is not None:
            tx, ty, tyaw = rows.at(t)
            c, s = float(np.cos(np.array([tyaw]))[0]), float(np.sin(np.array([tyaw]))[0])
            x, y, yaw = tx + c * x - s * y, ty + s * x + c * y, yaw + tyaw
        return x, y, float(np.angle(np.exp(1j * np.array([yaw])))[0]), switched

    def _jumped(self, t: int, x: float, y: float) -> bool:
        """True (counted) for odometry too far from both the previous message and the last sample
        taken: a single bad pose is skipped, and after a real jump (odometry reset) the next message
        goes on from the new pose; either way the contact ends."""
        def far(prev: tuple[int, float, float] | None) -> bool:
            return prev is not None and math.hypot(x - prev[1], y - prev[2]) > _JUMP_M + _JUMP_MPS * abs(t - prev[0]) * 1e-9

        prev, self._prev_odom = self._prev_odom, (t, x, y)
        if not (far(prev) and far(self._last_pose)):
            return False
        assert prev is not None
        self._bad("odometry jump", f"{math.hypot(x - prev[1], y - prev[2]):.2f} m in "
                                   f"{abs(t - prev[0]) * 1e-9:.3f} s: the contact ends there")
        self._reset = True
        return True

    def _time(self, t: int) -> float | None:
        """The sample time (s) of odometry at ``t`` (ns), or None when it is to be skipped."""
        if self._t0 is None:
            self._t0 = t
        elif self._last_ns is not None and t <= self._last_ns:
            if t == self._last_ns:
                self._bad("repeated odometry stamp", f"{t} ns")
                return None
            if (self._last_ns - t) * 1e-9 <= _CLOCK_BACK_S:
                self._bad("odometry out of order", f"{(self._last_ns - t) * 1e-9:.3f} s behind the last")
                return None
            self._bad("clock went back", f"by {(self._last_ns - t) * 1e-9:.3f} s: taken as a restart, after a gap")
            assert self._prev_t is not None
            self._t0, self._offset_s = t, self._prev_t + 2.0 * self.gap_s
        return self._offset_s + (t - self._t0) * 1e-9

    def on_odom(self, data: bytes, rx_ns: int) -> None:
        """An odometry message (``nav_msgs/Odometry`` bytes) received at ``rx_ns`` (ns): one sample."""
        from .bag import _fast_odom, _slow_odom

        rx_wall = time.perf_counter()
        c0 = time.process_time()
        got = self._decode("odometry", data, lambda: _fast_odom(data, False), "nav_msgs/msg/Odometry", _slow_odom)
        if got is None:
            return
        stamp, frame, (x, y, yaw, v) = got
        if not all(math.isfinite(a) for a in (x, y, yaw, v)):
            self._bad("NaN or infinite odometry", f"pose ({x}, {y}, {yaw}), speed {v}")
            return
        t_ns = stamp if self.stamped else rx_ns
        if self._jumped(t_ns, x, y):
            return
        ts = self._time(t_ns)
        if ts is None:
            return
        self._last_ns, self._last_pose = t_ns, (t_ns, x, y)
        if self.first_wall is None:
            self.first_wall = time.monotonic()
        cmd, w = self._cmds.at(t_ns, self.cmd_timeout_ns)
        mx, my, myaw, switched = self._map_pose(frame or "odom", t_ns, x, y, yaw)
        reset = self._reset or switched or (self._prev_t is not None and ts - self._prev_t > self.gap_s)
        dt = 0.0 if (reset or self._prev_t is None) else ts - self._prev_t
        self._reset, self._prev_t = False, ts
        b = self._boxes
        near = bool(len(b)) and bool(((b[:, 0] <= mx) & (mx <= b[:, 2]) & (b[:, 1] <= my) & (my <= b[:, 3])).any())
        self.samples += 1
        updates = self.feeder.step(ts, mx, my, myaw, cmd, v, w, near, reset and self.samples > 1, dt, "ros2")
        if updates:
            self._updates(updates, stamp or t_ns, rx_wall)
        if self.core.resistance is not None and (self.core.resistance_changed or self.core.slowdown is not None):
            self._resistance(stamp or t_ns)  # a steady sample may have added to a cell
        self.cpu_s += time.process_time() - c0

    # -- what was learnt ----------------------------------------------------------------------------

    @property
    def beliefs(self) -> BeliefDB:
        """The current beliefs."""
        return self.core.beliefs

    @property
    def learnt(self) -> bool:
        """True when any evidence was fused."""
        return bool(self.feeder.measurements) or self.feeder.bounds > 0

    def summary(self) -> dict[str, Any]:
        """What was learnt and heard, JSON-ready: per type the measurements, the belief before
        and after (``mean``, ``std``, costmap units) and the time in the type (s); the messages
        received and the bad ones by kind; the grids and updates sent."""
        def belief(b: Belief | None) -> dict[str, float] | None:
            return None if b is None else {"mean": b.mean, "std": b.std}

        types = {t: {"n": sum(1 for m in self.feeder.measurements if m.type == t),
                     "before": belief(self.beliefs_before.get(t)), **(belief(self.beliefs.get(t)) or {}),
                     "time_in_type_s": round(self.feeder.time_in.get(t, 0.0), 6)} for t in self.scenario.types}
        return {"scenario": self.scenario.name, "learner": self.learner, "learnt": self.learnt,
                "samples": self.samples, "measurements": len(self.feeder.measurements), "bounds": self.feeder.bounds,
                "touched": self.feeder.touched, "pose": self._pose_source or None,
                "stamps": "header" if self.stamped else "receive", "beliefs": types,
                "received": dict(self.received), "bad": dict(self.bad), "costmaps": self._grid.full,
                "costmap_updates": self._grid.updates, "cpu_s": round(self.cpu_s, 6)}


_TYPESTORE: Any = None


def _typestore() -> Any:
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore

        _TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
    return _TYPESTORE


# -- the DDS participant --------------------------------------------------------------------------------


def _qos(reliable: bool, latched: bool, depth: int | None) -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort,
               Policy.Durability.TransientLocal if latched else Policy.Durability.Volatile,
               Policy.History.KeepAll if depth is None else Policy.History.KeepLast(depth),
               Policy.DataRepresentation(use_cdrv0_representation=True))


_TYPE_POLICY = 24  # DDS_TYPE_CONSISTENCY_ENFORCEMENT_QOS_POLICY_ID: another type
_POLICIES = {2: "durability", 11: "reliability", 4: "deadline", 8: "liveliness", 23: "data representation"}


class Ros2Node:
    """The node's DDS participant: :meth:`open` it, build a :class:`TopicLearner` whose
    ``publish`` is :meth:`publish`, :meth:`spin` it until told to stop, :meth:`close` it.

    Parameters
    ----------
    topics : Topics
    domain : int
        The DDS domain (:func:`domain_id`).
    discovery : {"localhost", "subnet"}
    best_effort : bool
        Subscribe best-effort (matches every publisher, may lose messages) instead of reliable.
    stamped : bool
        ``/cmd_vel`` is ``geometry_msgs/TwistStamped`` (else ``Twist``).
    env : mapping, optional
        The environment (``CYCLONEDDS_URI``); default ``os.environ``.

    Notes
    -----
    QoS, as each ROS 2 subscriber asks: the grid reliable and transient-local, depth 1 (Nav2's
    static layer with ``map_subscribe_transient_local``); its updates reliable, volatile, depth
    100 (the layer's default QoS); the beliefs reliable and transient-local, depth 1; the
    measurements reliable, volatile, depth 100. Subscriptions: reliable (or best-effort), volatile,
    keep-all; ``/tf_static`` reliable and transient-local (tf2's static broadcasters latch).
    """

    def __init__(self, topics: Topics, *, domain: int = 0, discovery: str = "localhost", best_effort: bool = False,
                 stamped: bool = False, env: Mapping[str, str] | None = None) -> None:
        self.topics, self.domain, self.discovery = topics, int(domain), discovery
        self.best_effort, self.stamped = bool(best_effort), bool(stamped)
        self._env = os.environ if env is None else env
        self.config = dds_config(discovery, self._env)
        self.participant: Any = None
        self._writers: dict[str, Any] = {}
        self._readers: dict[str, Any] = {}
        self._entities: list[Any] = []
        self._types: dict[str, str] = {}  # DDS topic name -> the DDS type the node takes there
        self._told: set[tuple[str, str]] = set()
        self._wall0, self._mono0 = time.time_ns(), time.monotonic_ns()  # the node's clock (see _rx_ns)
        self._delay: dict[int, int] = {}  # a writer's least delay seen (ns)

    def open(self) -> "Ros2Node":
        """Create the participant, the writers and the readers.

        Raises
        ------
        BridgeError
            The ``cyclonedds`` package is missing, or the domain cannot be joined (a bad
            ``CYCLONEDDS_URI``, no such interface).
        """
        try:
            import cyclonedds  # noqa: F401 - a dependency, but a broken install should say so in one line
        except ImportError as e:
            raise BridgeError(f"vegplan ros2 needs the cyclonedds package (pip install cyclonedds): {e}") from None
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
        from cyclonedds.core import DDSException
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from ._ros2msgs import dds_type, dds_type_name

        cmd_type = "geometry_msgs/msg/TwistStamped" if self.stamped else "geometry_msgs/msg/Twist"
        outs = {"costmap": ("nav_msgs/msg/OccupancyGrid", True, 1), "costmap_updates":
                ("map_msgs/msg/OccupancyGridUpdate", False, 100), "beliefs": ("std_msgs/msg/String", True, 1),
                "measurements": ("std_msgs/msg/String", False, 100)}
        ins = {"cmd_vel": (cmd_type, False), "odom": ("nav_msgs/msg/Odometry", False),
               "tf": ("tf2_msgs/msg/TFMessage", False), "tf_static": ("tf2_msgs/msg/TFMessage", True)}
        names = self.topics.names()
        try:
            if self.config is not None:
                self._entities.append(Domain(self.domain, self.config))
            self.participant = dp = DomainParticipant(self.domain)
            for key, (msgtype, latched, depth) in outs.items():
                tp = Topic(dp, "rt" + names[key], dds_type(msgtype))
                self._writers[key] = DataWriter(dp, tp, _qos(True, latched, depth))
            for key, (msgtype, latched) in ins.items():
                tp = Topic(dp, "rt" + names[key], dds_type(msgtype))
                self._readers[key] = DataReader(dp, tp, _qos(latched or not self.best_effort, latched, None))
                self._types["rt" + names[key]] = dds_type_name(msgtype)
            self._publications = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
        except DDSException as e:
            self.close()
            uri = self._env.get("CYCLONEDDS_URI", "").strip()
            raise BridgeError(f"cannot join DDS domain {self.domain} ({self.discovery} discovery"
                              + (f", CYCLONEDDS_URI={uri}" if uri else "") + f"): {e}") from None
        return self

    def publish(self, key: str, data: bytes) -> None:
        """Write CDR bytes on the topic ``key`` (a key of :meth:`Topics.names`)."""
        from cyclonedds._clayer import ddspy_write

        ret = ddspy_write(self._writers[key]._ref, data)
        if ret < 0:
            log.warning("writing %s failed (DDS return code %d)", self.topics.names()[key], ret)

    def _take(self, key: str) -> list[tuple[bytes, int]]:
        """What arrived on ``key``: each sample's bytes and its receive time (:meth:`_rx_ns`)."""
        from cyclonedds._clayer import ddspy_take
        from cyclonedds.core import InstanceState, SampleState, ViewState

        got = ddspy_take(self._readers[key]._ref, SampleState.Any | ViewState.Any | InstanceState.Any, 256)
        if isinstance(got, int):
            return []
        now = self._wall0 + time.monotonic_ns() - self._mono0
        got = [(d, info) for d, info in got if info.valid_data]
        for _, info in got:  # each writer's least delay, this take's included, before any time is given
            src = int(getattr(info, "source_timestamp", 0) or 0)
            writer = getattr(info, "publication_handle", 0)
            if src > 0 and (writer not in self._delay or now - src < self._delay[writer]):
                self._delay[writer] = now - src
        return [(d, self._rx_ns(info, now)) for d, info in got]

    def _rx_ns(self, info: Any, now: int) -> int:
        """A sample's receive time (ns) on the node's clock (the wall time at the start, advanced
        by the monotonic clock, so that it never steps back): the time its writer sent it (the DDS
        source timestamp) plus the least delay seen from that writer (which takes the writer's
        clock offset out), at most ``now``. Samples taken together keep their own times; a
        writer whose clock steps back by more than a second is seen as a clock that went back
        (a restart)."""
        src = int(getattr(info, "source_timestamp", 0) or 0)
        least = self._delay.get(getattr(info, "publication_handle", 0))
        return now if src <= 0 or least is None else min(src + least, now)

    def check_graph(self) -> None:
        """Say (once each) when a publisher on a topic the node takes sends another type (it
        cannot match: ``Twist`` against ``TwistStamped``), or offers QoS the node's
        subscription cannot match."""
        for s in self._publications.take(N=256):
            want = self._types.get(getattr(s, "topic_name", None) or "")
            got = getattr(s, "type_name", None)
            if want is None or not got or got == want or (s.topic_name, got) in self._told:
                continue
            self._told.add((s.topic_name, got))
            ros_got = got.replace("::msg::dds_::", "/msg/").rstrip("_")
            hint = ""
            if s.topic_name == "rt" + self.topics.cmd_vel:
                hint = "; run with --twist-stamped" if got.endswith("TwistStamped_") else "; run without --twist-stamped"
            log.warning("%s: a publisher sends %s, which the node does not take (it takes %s)%s", s.topic_name[2:],
                        ros_got, want.replace("::msg::dds_::", "/msg/").rstrip("_"), hint)
        for key, r in self._readers.items():
            st = r.get_requested_incompatible_qos_status()
            if st.total_count_change > 0 and int(st.last_policy_id) != _TYPE_POLICY:  # a type: said above
                policy = _POLICIES.get(int(st.last_policy_id), f"policy {st.last_policy_id}")
                log.warning("%s: a publisher offers QoS this subscription cannot match (%s)%s",
                            self.topics.names()[key], policy,
                            "; run with --best-effort to take a best-effort publisher"
                            if policy == "reliability" else "")

    def spin(self, learner: TopicLearner, should_stop: Callable[[], bool], period_s: float = 0.1) -> None:
        """Take what arrives and feed ``learner`` until ``should_stop()``; then take what had
        arrived once more, so that nothing received before the stop is lost."""
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
        from cyclonedds.util import duration

        ws = WaitSet(self.participant)
        for r in self._readers.values():
            cond = ReadCondition(r, SampleState.Any | ViewState.Any | InstanceState.Any)
            ws.attach(cond)
            self._entities.append(cond)
        self._entities.append(ws)
        last_check = 0.0
        while True:
            stopping = should_stop()
            if not stopping:
                ws.wait(duration(seconds=period_s))
            self._drain(learner)
            now = time.monotonic()
            learner.tick(now)
            if now - last_check >= 1.0:
                self.check_graph()
                last_check = now
            if stopping:
                return

    def _drain(self, learner: TopicLearner) -> None:
        while True:
            # odometry first: the command and the transform sent before a sample are then taken
            # with it (a robot sends them first), whatever arrived after
            odom = self._take("odom")
            for d, rx in self._take("tf_static"):
                learner.on_tf(d, rx, static=True)
            for d, rx in self._take("tf"):
                learner.on_tf(d, rx)
            for d, rx in self._take("cmd_vel"):
                learner.on_cmd(d, rx)
            for d, rx in odom:
                learner.on_odom(d, rx)
            if len(odom) < 256:
                return

    def close(self, linger_s: float = 1.0) -> None:
        """Let the subscribers acknowledge what was written (up to ``linger_s``), then leave the domain."""
        from cyclonedds.util import duration

        for w in self._writers.values():
            try:
                w.wait_for_acks(duration(seconds=linger_s))
            except Exception:  # noqa: BLE001 - a writer without readers, or one already gone
                pass
        self._writers.clear()
        self._readers.clear()
        self._entities.clear()
        self.participant = None
