"""Measuring an obstacle's slowdown from proprioception (DESIGN "Cost model").

A :class:`SlowdownMeter` is fed, every control step, the robot's :class:`~vegplan.sim.base.
Proprioception` and the obstacles its footprint overlaps (index -> area, m^2, as
:meth:`vegplan.geometry.ContactSensor.overlaps` gives). It returns a :class:`Measurement` when it
has measured an obstacle, else None. Pure python and numpy: no I/O.

Semantics
---------
- **Contact.** A contact is an unbroken run of feeds in which the footprint overlaps at least one
  obstacle that is not yet measured (:attr:`SlowdownMeter.measured`). The contact's *leader*, the
  obstacle it is measuring, is the one with the most attributable samples so far (see below), or
  before there are any, the one overlapped most.
- **Samples.** A feed gives a sample ``clamp(1 - achieved_mps / commanded_mps, 0, 1)`` only once
  the contact is ``settle_s`` old (the speed transient on entering is skipped) and while the
  command is *steady*: commanded speed at least ``min_command_mps``, within ``steady_tol``
  (relative) of its value for the last ``steady_s`` seconds, and both the commanded turn rate
  (``Proprioception.commanded_radps``) and the heading's rate (from consecutive poses) below
  ``max_turn_radps`` over that time. Turning and slowing (for a curve, a stop) reset the
  steadiness clock: a skid-steer robot straining to turn in vegetation is slower than the
  vegetation alone would make it (in the PyBullet Husky a turn command of 0.2 rad/s in a zone
  slows it noticeably more than the zone alone, hence the strict default of 0.1 rad/s).
- **Attribution.** Where obstacles overlap, the worst of them sets the speed (that is how the
  simulators, and vegetation, behave), so a sample says something about one obstacle only when it
  cannot come from another: the footprint overlaps that obstacle alone, or every other obstacle it
  overlaps is already measured and slower than the sample by less than ``attribution_margin``
  (a trunk inside a measured grass patch, felt as the grass's slowdown, teaches nothing about the
  trunk); overlapping unmeasured instances of one type (``kind``) count as one, the sample going
  to the one overlapped most (a wall of overlapping grass discs still teaches what grass costs).
  Other samples are dropped.
- **Emission.** The measurement is the mean of the leader's attributable samples with
  ``std = max(sample std, min_std)`` (slowdown units). It is emitted when the leader is no longer
  overlapped (the contact with it ended) or as soon as ``window_s`` seconds of samples are in, so
  that a planner can react while the robot is still inside a large patch. A contact that ends with
  fewer than ``min_samples`` samples gives nothing (a grazed corner): the obstacle stays
  unmeasured and a later contact may measure it.
- **Blocked.** If in contact the robot moves less than ``min_progress_m`` over ``blocked_after_s``
  seconds during which the command stayed at least ``min_command_mps``, the meter emits slowdown 1
  (``blocked=True``, std ``min_std``) for the overlapped unmeasured obstacle believed most costly
  (``blame``; without it, the one entered last in the contact; ties: the larger overlap): a robot
  driving through grass into a trunk is stopped by the trunk, not by the grass. Held by an obstacle
  already measured solid, it learns nothing new.
- **Bounds** (``bounds=True``). A settled, steady sample that no single obstacle explains (unmeasured
  obstacles of different types overlapped at once) still says that every overlapped obstacle
  costs at most the sample: the worst of them set the speed. Such samples are gathered per set of
  overlapped unmeasured obstacles, and after ``window_s`` seconds of them (at least
  ``min_samples``) the meter emits a :class:`Bound` for the set (once per set and contact).
  Without ``bounds`` they are dropped, as the seed paper's loop does.
- **Refined** (``refine_s > 0``). The first estimate comes as early as ``window_s`` allows; while
  the robot stays in steady contact with that obstacle alone, every further ``refine_s`` seconds
  of samples give a refined measurement of it from all its samples (``refined=True``), which
  replaces the earlier one.
- **Once.** An obstacle is measured once (apart from refinements); after any emission the contact restarts (with a new
  settling period) if unmeasured obstacles are still overlapped. At most one measurement per feed.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable, Hashable, Mapping

import numpy as np

from .._checks import check_numbers
from ..specs import Option
from ..sim.base import Proprioception, wrap_angle

__all__ = ["Measurement", "Bound", "SlowdownMeter", "PerfectMeter", "LETHAL_COST", "METER_OPTIONS"]

LETHAL_COST = 254.0
"""Costmap units of slowdown 1 (Nav2's lethal)."""


class _InCostUnits:
    """``cost`` and ``cost_std`` of a ``slowdown`` and ``std``, in costmap units (``254 *``)."""

    __slots__ = ()
    slowdown: float
    std: float

    @property
    def cost(self) -> float:
        """The slowdown in costmap units (``254 * slowdown``)."""
        return LETHAL_COST * self.slowdown

    @property
    def cost_std(self) -> float:
        """Its standard deviation, costmap units (``254 * std``)."""
        return LETHAL_COST * self.std


@dataclass(frozen=True, slots=True)
class Measurement(_InCostUnits):
    """A measured slowdown of one obstacle instance.

    Attributes
    ----------
    obstacle : int
        Obstacle index (in its scenario).
    slowdown : float
        Mean slowdown in ``[0, 1]``: the fraction of commanded speed lost.
    std : float
        Its uncertainty (slowdown units), at least the meter's ``min_std``.
    samples : int
        Number of samples averaged.
    t0_s, t1_s : float
        Simulated time (s) of the first and last sample.
    blocked : bool
        True when the robot could not progress (slowdown 1, a solid obstacle).
    refined : bool
        True for a refinement (``refine_s``): the obstacle's measurement again, from all its
        samples so far, which replaces the earlier one.
    """

    obstacle: int
    slowdown: float
    std: float
    samples: int
    t0_s: float
    t1_s: float
    blocked: bool = False
    refined: bool = False


@dataclass(frozen=True, slots=True)
class Bound(_InCostUnits):
    """Several unmeasured obstacles overlapped while the robot moved steadily: each costs at most
    what was felt (the worst of them set the speed).

    Attributes
    ----------
    obstacles : tuple of int
        The overlapped unmeasured obstacles (indices, sorted).
    slowdown, std : float
        Mean and spread of the samples (slowdown units; std at least the meter's ``min_std``).
    samples : int
    t0_s, t1_s : float
        Simulated time (s) of the first and last sample.
    """

    obstacles: tuple[int, ...]
    slowdown: float
    std: float
    samples: int
    t0_s: float
    t1_s: float


def _meter_number(name: str, default: float, doc: str, low: float, high: float, low_open: bool = False) -> Option:
    return Option(name, "float", default, doc, low=low, high=high, low_open=low_open)


METER_OPTIONS = (
    _meter_number("settle_s", 0.5, "time skipped at the start of a contact, s", 0.0, 1e4),
    _meter_number("window_s", 1.0, "seconds of samples after which a measurement is emitted in contact", 0.0, 1e4,
                  low_open=True),
    _meter_number("blocked_after_s", 1.0, "time without progress, commanded to move, after which the robot is "
                  "blocked, s", 0.0, 1e4, low_open=True),
    _meter_number("min_progress_m", 0.05, "displacement below which the robot made no progress, m", 0.0, 100.0,
                  low_open=True),
    _meter_number("min_std", 0.02, "floor of a measurement's std, slowdown units", 0.0, 1.0),
    _meter_number("min_command_mps", 0.1, "smallest commanded speed that gives samples, m/s", 0.0, 20.0,
                  low_open=True),
    _meter_number("steady_s", 0.5, "how long the command must have been steady for a sample, s", 0.0, 1e4),
    _meter_number("steady_tol", 0.05, "relative change of the commanded speed that breaks steadiness", 0.0, 10.0),
    _meter_number("max_turn_radps", 0.1, "heading rate above which the robot is turning, rad/s", 0.0, 100.0,
                  low_open=True),
    Option("min_samples", "int", 3, "fewest samples for a measurement when a contact ends", low=1, high=10**6),
    _meter_number("attribution_margin", 0.05, "how much a sample must exceed measured obstacles' slowdowns to be "
                  "a new one's, slowdown units", 0.0, 1.0),
    Option("bounds", "bool", False, "emit upper bounds from samples no single obstacle explains"),
    Option("same_type", "str", "most", "the rule for several overlapped instances of one type",
           choices=("most", "fallback", "bound")),
    _meter_number("refine_s", 0.0, "seconds of further samples that refine a measured obstacle (0: once)", 0.0, 1e4),
)
"""The option table of the slowdown meter (:class:`SlowdownMeter`'s options but its callables),
what a mission's ``meter_options`` and a learner's ``meter_options`` may set; checked by
:class:`~vegplan.mission.MissionConfig` before the mission starts."""


class SlowdownMeter:
    """Turns proprioception during contacts into slowdown measurements (see the module's semantics).

    Parameters
    ----------
    settle_s : float
        Time (s) skipped at the start of a contact.
    window_s : float
        Seconds of samples after which a measurement is emitted while still in contact (a
        shorter window lets the planner react while the robot is still inside the patch; the
        default was chosen with ``benchmarks/bench_learning.py``).
    blocked_after_s : float
        Time (s) without progress, while commanded to move, after which the robot is blocked.
    min_progress_m : float
        Displacement (m) below which the robot made no progress over ``blocked_after_s``.
    min_std : float
        Floor of a measurement's std (slowdown units).
    min_command_mps : float
        Smallest commanded speed (m/s) that gives samples (and counts as "commanded to move").
    steady_s : float
        How long (s) the command must have been steady for a sample.
    steady_tol : float
        Relative change of the commanded speed that breaks steadiness.
    max_turn_radps : float
        Heading rate (rad/s) above which the robot is turning (not steady).
    min_samples : int
        Fewest samples for a (non-blocked) measurement when a contact ends.
    attribution_margin : float
        A sample taken while measured obstacles are overlapped too is the new obstacle's only if it
        exceeds their measured slowdowns by more than this (slowdown units).
    kind : callable, optional
        ``kind(index)``: an obstacle's type. A sample taken while several unmeasured obstacles of
        one type are overlapped measures that type (attributed to the one overlapped most);
        without ``kind`` such samples are dropped.
    blame : callable, optional
        ``blame(index) -> float``: how costly obstacle ``index`` is believed to be (a mission passes
        the current instance costs). When the robot is blocked, the unmeasured overlapped obstacle
        believed most costly is measured as solid (the trunk, not the grass around it); without
        ``blame``, the one entered last.
    bounds : bool
        Emit :class:`Bound` s from samples no single obstacle explains (default False: dropped).
    refine_s : float
        0 (default): an obstacle is measured once. Otherwise, while the robot stays in contact
        with an obstacle it measured, alone and steady, every further ``refine_s`` seconds of
        samples give a refined :class:`Measurement` of it from all its samples.
    same_type : str
        ``most`` (default, the seed loop's meter): a sample of several overlapped unmeasured
        instances of one type goes to the one overlapped most; ``fallback``: only while the
        contact has had no sample of an instance alone (the worst of several reads high for the
        one overlapped most); ``bound``: never, such a
        sample is a :class:`Bound` of them all (with ``bounds``) or dropped.
    """

    def __init__(self, settle_s: float = 0.5, window_s: float = 1.0, blocked_after_s: float = 1.0,
                 min_progress_m: float = 0.05, min_std: float = 0.02, min_command_mps: float = 0.1,
                 steady_s: float = 0.5, steady_tol: float = 0.05, max_turn_radps: float = 0.1,
                 min_samples: int = 3, attribution_margin: float = 0.05,
                 blame: Callable[[int], float] | None = None, kind: Callable[[int], Hashable] | None = None,
                 bounds: bool = False, same_type: str = "most", refine_s: float = 0.0) -> None:
        check_numbers((("settle_s", settle_s), ("steady_s", steady_s), ("min_std", min_std),
                       ("steady_tol", steady_tol)))
        check_numbers((("window_s", window_s), ("blocked_after_s", blocked_after_s),
                       ("min_progress_m", min_progress_m), ("min_command_mps", min_command_mps),
                       ("max_turn_radps", max_turn_radps)), strict=True)
        if int(min_samples) < 1:
            raise ValueError(f"min_samples must be >= 1, got {min_samples!r}")
        self.settle_s = float(settle_s)
        self.window_s = float(window_s)
        self.blocked_after_s = float(blocked_after_s)
        self.min_progress_m = float(min_progress_m)
        self.min_std = float(min_std)
        self.min_command_mps = float(min_command_mps)
        self.steady_s = float(steady_s)
        self.steady_tol = float(steady_tol)
        self.max_turn_radps = float(max_turn_radps)
        self.min_samples = int(min_samples)
        if not (math.isfinite(attribution_margin) and attribution_margin >= 0):
            raise ValueError(f"attribution_margin must be finite and >= 0, got {attribution_margin!r}")
        self.attribution_margin = float(attribution_margin)
        self.blame = blame
        self.kind = kind
        self.bounds = bool(bounds)
        if same_type not in ("most", "fallback", "bound"):
            raise ValueError(f"same_type must be 'most', 'fallback' or 'bound', got {same_type!r}")
        self.same_type = same_type
        if not (math.isfinite(refine_s) and refine_s >= 0):
            raise ValueError(f"refine_s must be finite and >= 0, got {refine_s!r}")
        self.refine_s = float(refine_s)
        self._refining: dict[int, list[tuple[float, float]]] = {}  # measured obstacle -> its samples
        self._refine_due: dict[int, float] = {}  # seconds of new samples still needed
        self._measured: set[int] = set()
        self._known: dict[int, float] = {}  # measured slowdown of each measured obstacle
        self._prev: Proprioception | None = None
        self._cmd_ref = 0.0
        self._steady_since = math.inf
        self._reset_contact()

    @property
    def measured(self) -> frozenset[int]:
        """Indices of the obstacles measured so far."""
        return frozenset(self._measured)

    @property
    def in_contact(self) -> bool:
        """True while the footprint overlaps an unmeasured obstacle."""
        return self._t_start is not None

    def _reset_contact(self) -> None:
        self._t_start: float | None = None
        self._max_area: dict[int, float] = {}
        self._entered: dict[int, int] = {}
        self._owned: dict[int, list[tuple[float, float]]] = {}  # per obstacle, its samples (slowdown, t_s)
        self._owned_s: dict[int, float] = {}  # seconds of attributable samples per obstacle
        self._track: deque[tuple[float, float, float]] = deque()
        self._bound: dict[frozenset[int], list[tuple[float, float]]] = {}  # per overlapped set, its samples
        self._bound_s: dict[frozenset[int], float] = {}
        self._bound_done: set[frozenset[int]] = set()
        self._lone_seen = False  # a sample of one unmeasured instance alone in this contact

    def _update_steadiness(self, obs: Proprioception) -> float:
        prev = self._prev
        dt = obs.t_s - prev.t_s if prev is not None else 0.0
        c = obs.commanded_mps
        if c < self.min_command_mps or abs(c - self._cmd_ref) > self.steady_tol * max(abs(self._cmd_ref), 1e-9):
            self._cmd_ref = c
            self._steady_since = obs.t_s if c >= self.min_command_mps else math.inf
        turning = abs(obs.commanded_radps) > self.max_turn_radps
        if prev is not None and dt > 0:
            turning = turning or abs(wrap_angle(obs.pose.yaw - prev.pose.yaw)) / dt > self.max_turn_radps
        if turning:
            self._steady_since = math.inf if c < self.min_command_mps else obs.t_s
        return dt

    def feed(self, obs: Proprioception, overlaps: Mapping[int, float]) -> Measurement | Bound | None:
        """Take one control step's sensing and overlaps (obstacle index -> area, m^2).

        Returns
        -------
        Measurement, Bound or None
            A measurement when one is complete, a bound (with ``bounds``), else None (see the
            module's semantics).
        """
        dt = self._update_steadiness(obs)
        self._prev = obs
        touched, cur = self._split(overlaps)
        if self._refining:
            r = self._refine(obs, touched, cur, dt)
            if r is not None:
                return r
        if self._t_start is None:
            if not cur:
                return None
            self._t_start = obs.t_s
        elif not cur:
            return self._end_contact(obs.t_s)
        self._note_overlaps(cur)
        if self._leader() not in cur:  # the contact with the leader ended, others go on
            return self._end_contact(obs.t_s)
        if obs.commanded_mps >= self.min_command_mps:
            blocked = self._blocked(obs, touched, cur)
            if blocked is not None:
                return blocked
        else:
            self._track.clear()
        if obs.t_s - self._t_start >= self.settle_s - 1e-9 and self._steady(obs):  # a settled, steady sample
            return self._sample(obs, touched, cur, dt)
        return None

    def _split(self, overlaps: Mapping[int, float]) -> tuple[list[int], dict[int, float]]:
        """The obstacles touched (indices), and the unmeasured ones among them with their areas."""
        touched = [int(i) for i, a in overlaps.items() if a > 0.0]
        cur = {int(i): float(a) for i, a in overlaps.items() if a > 0.0 and int(i) not in self._measured}
        return touched, cur

    def _note_overlaps(self, cur: dict[int, float]) -> None:
        """Each overlapped unmeasured obstacle's largest overlap, and the order they were entered."""
        for i, a in cur.items():
            if a > self._max_area.get(i, 0.0):
                self._max_area[i] = a
            if i not in self._entered:
                self._entered[i] = len(self._entered)

    def _end_contact(self, t_s: float) -> Measurement | None:
        """The contact (with its leader) ended: the leader's measurement if it has enough samples."""
        m = self._emit_leader(t_s)
        self._reset_contact()
        return m

    def _blocked(self, obs: Proprioception, touched: list[int], cur: dict[int, float]) -> Measurement | None:
        """Track the robot's progress while commanded to move; a blocked measurement (slowdown 1)
        of the obstacle to blame once it made none for ``blocked_after_s``."""
        self._track.append((obs.t_s, obs.pose.x, obs.pose.y))
        while len(self._track) > 1 and self._track[1][0] <= obs.t_s - self.blocked_after_s:
            self._track.popleft()
        t0, x0, y0 = self._track[0]
        if not (obs.t_s - t0 >= self.blocked_after_s - 1e-9
                and math.hypot(obs.pose.x - x0, obs.pose.y - y0) < self.min_progress_m):
            return None
        if any(self._known.get(j, 0.0) >= 1.0 - self.attribution_margin for j in touched):
            self._track.clear()  # held by an obstacle already measured solid: nothing new
            return None
        blame = self.blame
        if blame is not None:
            k = max(cur, key=lambda i: (blame(i), self._entered[i], cur[i]))
        else:
            k = max(cur, key=lambda i: (self._entered[i], cur[i]))
        self._measured.add(k)
        self._known[k] = 1.0
        m = Measurement(k, 1.0, self.min_std, len(self._track), t0, obs.t_s, blocked=True)
        self._reset_contact()
        return m

    def _sample(self, obs: Proprioception, touched: list[int], cur: dict[int, float], dt: float
                ) -> Measurement | Bound | None:
        """A settled, steady sample: its owner's (the leader's measurement once ``window_s`` of
        them are in), a bound's (with ``bounds``), or dropped when another obstacle may explain it."""
        sample = _slowdown(obs)
        self._lone_seen = self._lone_seen or len(cur) == 1
        owner = self._owner(touched, cur, sample)
        if owner is not None:
            self._owned.setdefault(owner, []).append((sample, obs.t_s))
            self._owned_s[owner] = self._owned_s.get(owner, 0.0) + dt
            if owner == self._leader() and self._owned_s[owner] >= self.window_s - 1e-9 \
                    and len(self._owned[owner]) >= self.min_samples:
                return self._end_contact(obs.t_s)
            return None
        if self.bounds and len(cur) > 1:
            return self._bound_sample(frozenset(cur), sample, obs.t_s, dt)
        return None

    def _bound_sample(self, key: frozenset[int], sample: float, t_s: float, dt: float) -> Bound | None:
        if key in self._bound_done:
            return None
        self._bound.setdefault(key, []).append((sample, t_s))
        self._bound_s[key] = self._bound_s.get(key, 0.0) + dt
        own = self._bound[key]
        if self._bound_s[key] < self.window_s - 1e-9 or len(own) < self.min_samples:
            return None
        self._bound_done.add(key)
        return Bound(tuple(sorted(key)), *self._summary(own))

    def _owner(self, touched: list[int], cur: dict[int, float], sample: float) -> int | None:
        """The obstacle this sample measures, or None when another may have set the speed."""
        if len(cur) == 1:
            (k,) = cur
        elif self.kind is not None and len({self.kind(j) for j in cur}) == 1 and self.same_type != "bound" and \
                (self.same_type == "most" or not self._lone_seen):
            # overlapping instances of one type: the worse of them still measures that type; the
            # one overlapped most takes it ("fallback": only while the contact had no sample of an
            # instance alone, since the worst of them reads high for the one overlapped most)
            k = max(cur, key=lambda j: (cur[j], -j))
        else:
            return None  # unmeasured obstacles of different types at once: which one is worse?
        others = [j for j in touched if j not in cur]
        if not others:
            return k
        known = max(self._known.get(j, 1.0) for j in others)
        return k if sample > known + self.attribution_margin else None

    def _leader(self) -> int:
        """The obstacle the contact is measuring: the one with the most attributable samples so
        far, else the one overlapped most."""
        return max(self._max_area, key=lambda i: (self._owned_s.get(i, 0.0), self._max_area[i], -i))

    def _emit_leader(self, t_s: float) -> Measurement | None:
        if not self._max_area:
            return None
        k = self._leader()
        own = self._owned.get(k, [])
        if len(own) < self.min_samples:
            return None  # too little attributable: it stays unmeasured, a later contact may measure it
        summary = self._summary(own)
        self._measured.add(k)
        self._known[k] = summary[0]
        if self.refine_s > 0:
            self._refining[k] = list(own)
            self._refine_due[k] = self.refine_s
        return Measurement(k, *summary, blocked=False)

    def _refine(self, obs: Proprioception, touched: list[int], cur: dict[int, float], dt: float
                ) -> Measurement | None:
        """Refine the measured obstacles the robot is still in steady contact with, alone."""
        for k in [k for k in self._refining if k not in touched]:  # the contact with it ended
            del self._refining[k], self._refine_due[k]
        if len(touched) != 1 or cur or touched[0] not in self._refining:
            return None
        k = touched[0]
        if not self._steady(obs):
            return None
        own = self._refining[k]
        own.append((_slowdown(obs), obs.t_s))
        self._refine_due[k] -= dt
        if self._refine_due[k] > 1e-9:
            return None
        self._refine_due[k] = self.refine_s
        summary = self._summary(own)
        self._known[k] = summary[0]
        return Measurement(k, *summary, blocked=False, refined=True)

    def steady(self, obs: Proprioception) -> bool:
        """Whether ``obs``, the last sample fed, was taken under a steady command (the rule a
        sample needs, see the module notes): for learners of what no obstacle explains."""
        return self._steady(obs)

    def _steady(self, obs: Proprioception) -> bool:
        """The command has been steady for ``steady_s`` and is a command to move."""
        return obs.t_s - self._steady_since >= self.steady_s - 1e-9 and obs.commanded_mps >= self.min_command_mps

    def _summary(self, own: list[tuple[float, float]]) -> tuple[float, float, int, float, float]:
        """Mean, std (at least ``min_std``), count, first and last time of ``(sample, t_s)`` pairs."""
        s = np.asarray([v for v, _ in own])
        std = float(s.std(ddof=1)) if len(s) > 1 else 0.0
        return float(s.mean()), max(std, self.min_std), len(s), own[0][1], own[-1][1]


def _slowdown(obs: Proprioception) -> float:
    """A sample: ``clamp(1 - achieved / commanded, 0, 1)`` (commanded speed > 0)."""
    return min(max(1.0 - obs.achieved_mps / obs.commanded_mps, 0.0), 1.0)


class PerfectMeter:
    """A benchmark's upper bound on sensing, not a sensor: at the first feed that overlaps
    unmeasured obstacles it reports the true slowdown of the worst of them, exactly (std
    ``min_std``), one per feed. Fed like :class:`SlowdownMeter`.

    Parameters
    ----------
    true_slowdowns : sequence of float
        Every obstacle's true slowdown (the hidden world's).
    min_std : float
        The std it reports (slowdown units).
    """

    def __init__(self, true_slowdowns: "np.ndarray | list[float]", min_std: float = 0.02) -> None:
        self._truth = np.asarray(true_slowdowns, dtype=float)
        self.min_std = float(min_std)
        self._measured: set[int] = set()

    @property
    def measured(self) -> frozenset[int]:
        return frozenset(self._measured)

    def feed(self, obs: Proprioception, overlaps: Mapping[int, float]) -> Measurement | None:
        cur = [int(i) for i, a in overlaps.items() if a > 0.0 and int(i) not in self._measured]
        if not cur:
            return None
        k = max(cur, key=lambda i: (self._truth[i], -i))
        self._measured.add(k)
        s = float(self._truth[k])
        return Measurement(k, s, self.min_std, 1, obs.t_s, obs.t_s, blocked=s >= 1.0)
