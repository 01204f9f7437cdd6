"""Sensing and learning in one core: time-stamped samples in, measurements, bounds and belief updates out.

A :class:`LearningCore` is what the robot learns with, whoever feeds it. It knows no simulator and
no planner: the mission loop (:mod:`vegplan.mission.loop`) feeds it the simulator's
:class:`~vegplan.sim.base.Proprioception` every control tick; a learner over a recorded
bag, or a live ROS 2 node, feeds it the same values built from messages. All of them run this
code.

It holds

- the slowdown meter (:class:`~vegplan.mission.proprioception.SlowdownMeter`, or the benchmark's
  :class:`~vegplan.mission.proprioception.PerfectMeter`), with the learner's ``meter_options``
  under the ones given;
- the contact sensor, used only for samples whose ``overlaps`` are None (the robot's box against
  the scenario's obstacle polygons, :class:`vegplan.geometry.contact.LazyContactSensor`);
- the learner and its state, and the planned cost of every obstacle (costmap units), which the
  meter's blame reads (a blocked robot is held by what it believes costliest);
- the current beliefs and each type's belief history.

Feeding it from odometry and commands
-------------------------------------
One sample per control period (the meter's time constants are in seconds: 10 to 50 Hz is right),
in time order::

    from vegplan.sim.base import Proprioception
    from vegplan.types import Pose

    core = LearningCore(scenario, make_learner("explore"), scenario.prior_beliefs(),
                        rng=np.random.default_rng(1), start_rng=np.random.default_rng(0))
    sample = Proprioception(
        t_s=stamp_s,                           # the odometry's stamp (s), increasing
        pose=Pose(x, y, yaw),                  # localised pose in the scenario's frame (m, rad)
        commanded_mps=cmd_vel.linear.x,        # the last velocity command (m/s)
        achieved_mps=odom.twist.linear.x,      # body speed along the heading (m/s)
        wheel_mps=wheels,                      # mean wheel speed (m/s); the body speed if unknown
        commanded_radps=cmd_vel.angular.z)     # overlaps left None: the core senses contact itself
    update = core.feed(sample)
    if update is not None:                     # a measurement or a bound was fused
        costmap.update(core.planned_costs, update.changed)   # when update.costs_updated

``feed`` is :meth:`sense` followed by :meth:`fuse`; a caller that must act between the two (the
mission loop replans before it fuses evidence felt in the tick it backed off) calls them itself.

Randomness: ``start_rng`` draws the learner's initial state, ``rng`` every redraw after evidence;
with the same seeds and samples, the same updates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..beliefs import Belief, BeliefDB
from ..scenario import Scenario
from ..learners.base import BoundEvidence, Learner, PointEvidence
from ..learners.resistance import ResistanceCells, ResistanceLearner
from .proprioception import Bound, Measurement, PerfectMeter, SlowdownMeter
from ..sim.base import Proprioception

__all__ = ["LearningCore", "CoreUpdate", "log_beliefs"]

History = dict[str, list[tuple[float, float, float]]]


@dataclass(frozen=True, eq=False)
class CoreUpdate:
    """What one piece of evidence did.

    Attributes
    ----------
    t_s : float
        The sample's time (s).
    evidence : Measurement or Bound
        What the meter emitted.
    types : tuple of str
        The type of each obstacle it is about (one for a measurement).
    beliefs_before, beliefs_after : BeliefDB
        The beliefs before and after it was fused (the same for a core without a learner).
    changed : numpy.ndarray
        Indices of the obstacles whose planned cost the learner says moved (``int64``).
    costs_updated : bool
        True when :attr:`LearningCore.planned_costs` was read anew from the learner: a costmap kept
        in step applies it then (``costmap.update(core.planned_costs, changed)``).
    info : mapping
        What the learner wants reported (e.g. that it gated a measurement as an outlier).
    fuse_s : float
        Wall time (s) of the learner's update.
    """

    t_s: float
    evidence: Measurement | Bound
    types: tuple[str, ...]
    beliefs_before: BeliefDB
    beliefs_after: BeliefDB
    changed: np.ndarray
    costs_updated: bool
    info: Mapping[str, Any] = field(default_factory=dict)
    fuse_s: float = 0.0

    @property
    def belief_before(self) -> Belief:
        """The belief of the (first) type felt, before."""
        return self.beliefs_before[self.types[0]]

    @property
    def belief_after(self) -> Belief:
        """The belief of the (first) type felt, after."""
        return self.beliefs_after[self.types[0]]


def log_beliefs(history: History, before: BeliefDB, after: BeliefDB, t_s: float, always: tuple[str, ...]) -> None:
    """Append ``(t_s, mean, std)`` (costmap units) to the history of every type whose belief moved
    from ``before`` to ``after`` (a learner may move types besides the one felt), and of those in
    ``always``."""
    for t, h in history.items():
        if t in after and (t in always or t not in before or after[t] != before[t]):
            h.append((t_s, after[t].mean, after[t].std))


class LearningCore:
    """The sensing and learning of a robot (see the module notes).

    Parameters
    ----------
    scenario : Scenario
        The obstacles (their polygons for contact, their types).
    learner : Learner or None
        What learns; None for a baseline that never learns (then ``planned_costs`` is required
        and ``beliefs`` are kept as they are).
    beliefs : BeliefDB
        The beliefs to start from.
    rng : numpy.random.Generator
        The learner's redraws after evidence.
    start_rng : numpy.random.Generator, optional
        The learner's initial draw (default ``rng``).
    planned_costs : array_like, optional
        Without a learner: each obstacle's cost to plan on (costmap units), never changed.
    meter : {"proprioception", "perfect"}
        The slowdown meter, or the perfect one (needs ``true_slowdowns``).
    meter_options : mapping, optional
        Options of the meter; over the learner's ``meter_options``.
    true_slowdowns : array_like, optional
        Every obstacle's true slowdown, for the perfect meter only.
    t0_s : float
        Time (s) of the beliefs' first history entry.
    """

    def __init__(self, scenario: Scenario, learner: Learner | None, beliefs: BeliefDB, *,
                 rng: np.random.Generator, start_rng: np.random.Generator | None = None,
                 planned_costs: Sequence[float] | np.ndarray | None = None, meter: str = "proprioception",
                 meter_options: Mapping[str, Any] | None = None,
                 true_slowdowns: Sequence[float] | np.ndarray | None = None, t0_s: float = 0.0) -> None:
        self.scenario = scenario
        self.learner = learner
        self.types = scenario.obstacle_types()
        self._rng = rng
        self.state: Any = None
        if learner is not None:
            self.state = learner.start(beliefs, self.types, start_rng if start_rng is not None else rng)
            self._costs = np.asarray(learner.planned_costs(self.state), dtype=float)
            self._beliefs = learner.beliefs(self.state)
        else:
            if planned_costs is None:
                raise ValueError("a core without a learner needs the planned_costs")
            self._costs = np.asarray(planned_costs, dtype=float)
            self._beliefs = beliefs
        self.history: History = {t: [(float(t0_s), b.mean, b.std)] for t, b in self._beliefs.items()
                                 if t in scenario.types}
        self.meter = self._make_meter(meter, meter_options or {}, true_slowdowns)
        from ..geometry.contact import LazyContactSensor  # FCL: built only for samples without overlaps

        self.sensor = LazyContactSensor(lambda: [o.vertices for o in scenario.obstacles], broad_phase="fcl")
        self.overlaps: Mapping[int, float] = {}
        self.sense_s = 0.0
        self.resistance: ResistanceLearner | None = None
        """The learnt resistance cells (slowdowns no mapped obstacle explains), for a learner that
        asks for them (its ``resistance`` attribute true) with the proprioception meter; else None."""
        self.resistance_changed: dict[tuple[int, int], float] = {}
        """The resistance cells whose planned cost the last :meth:`sense` changed (their costs)."""
        self.slowdown: float | None = None
        """The last sample's slowdown when its command was steady (with :attr:`resistance`), else None."""
        if learner is not None and getattr(learner, "resistance", False) and isinstance(self.meter, SlowdownMeter):
            start = getattr(beliefs, "site", {}).get("resistance")
            self.resistance = ResistanceLearner(scenario.bounds, scenario.name, start=None if start is None else
                                                ResistanceCells.from_json(start))

    def _make_meter(self, name: str, options: Mapping[str, Any], true_slowdowns: Any) -> SlowdownMeter | PerfectMeter:
        opts = {**(dict(self.learner.meter_options) if self.learner is not None else {}), **dict(options)}
        if name == "perfect":
            if true_slowdowns is None:
                raise ValueError("the perfect meter needs the true_slowdowns")
            return PerfectMeter(true_slowdowns, min_std=opts.get("min_std", 0.02))  # knows, needs no rules
        if name != "proprioception":
            raise ValueError(f"meter must be 'proprioception' or 'perfect', got {name!r}")
        # a blockage is blamed on what the robot believes costliest: the current planned costs
        return SlowdownMeter(**{"blame": self.planned_cost, "kind": self.types.__getitem__, **opts})

    def rebase(self, scenario: Scenario) -> None:
        """Sense contact against ``scenario`` from now on: the same obstacles (indices, types),
        moved (a map found shifted, :mod:`vegplan.learners.offset`)."""
        if scenario.obstacle_types() != self.types:
            raise ValueError("a rebased scenario must have the same obstacles, of the same types")
        from ..geometry.contact import LazyContactSensor

        self.scenario = scenario
        self.sensor = LazyContactSensor(lambda: [o.vertices for o in scenario.obstacles], broad_phase="fcl")

    # -- what it holds --------------------------------------------------------------------------

    @property
    def planned_costs(self) -> np.ndarray:
        """The cost of each obstacle to plan on (costmap units), as the learner last gave it."""
        return self._costs

    def planned_cost(self, index: int) -> float:
        """The planned cost of obstacle ``index`` (costmap units)."""
        return float(self._costs[index])

    @property
    def beliefs(self) -> BeliefDB:
        """The current beliefs (with the learnt resistance cells, when there are any, in their
        ``site``)."""
        site: dict[str, Any] = {}
        if self.resistance is not None and len(self.resistance.cells):
            site["resistance"] = self.resistance.cells.to_json()
        apart = self.apart
        if apart:
            site["apart"] = {self.scenario.obstacles[i].id: {"type": self.types[i], "cost": c} for i, c in apart.items()}
        return self._beliefs.with_site(**site) if site else self._beliefs

    @property
    def apart(self) -> dict[int, float]:
        """The obstacles the learner learnt apart from their type (its optional ``apart``):
        index -> measured cost (costmap units); empty without such a learner."""
        fn = getattr(self.learner, "apart", None)
        return {} if fn is None or self.state is None else dict(fn(self.state))

    def felt_passable(self, index: int) -> bool:
        """Whether the learner felt obstacle ``index``'s type passable (its optional
        ``felt_passable``): False without such a learner."""
        fn = getattr(self.learner, "felt_passable", None)
        return fn is not None and self.state is not None and bool(fn(self.state, index))

    @property
    def learns(self) -> bool:
        """True when a learner fuses the evidence."""
        return self.learner is not None

    @property
    def footprint(self) -> Any:
        """The robot's footprint the contact sensor uses (:class:`vegplan.geometry.Footprint`)."""
        return self.sensor.footprint

    def consider(self, route_cost: Callable[[np.ndarray], float]) -> bool:
        """Let the learner weigh what trying a type would gain (its optional ``consider``), before
        the first plan; ``route_cost(costs)`` is the route's cost on those obstacle costs
        (:data:`vegplan.learners.base.RouteCost`). Returns whether the learner weighed (False:
        no learner, or one without ``consider``)."""
        consider = getattr(self.learner, "consider", None)
        if self.learner is None or consider is None:
            return False
        self.state = consider(self.state, route_cost)
        self._costs = np.asarray(self.learner.planned_costs(self.state), dtype=float)
        return True

    # -- feeding it -----------------------------------------------------------------------------

    def feed(self, sample: Proprioception) -> CoreUpdate | None:
        """One sample in: the update it caused, or None (:meth:`sense` then :meth:`fuse`)."""
        evidence = self.sense(sample)
        return None if evidence is None else self.fuse(evidence, sample.t_s)

    def sense(self, sample: Proprioception) -> Measurement | Bound | None:
        """Feed the meter one sample (its ``overlaps``, or the core's own contact query when they
        are None, are kept in :attr:`overlaps`); what it emitted, not yet fused."""
        t0 = time.perf_counter()
        self.overlaps = sample.overlaps if sample.overlaps is not None else self.sensor.overlaps(sample.pose)
        evidence = self.meter.feed(sample, self.overlaps)
        if self.resistance is not None:
            assert isinstance(self.meter, SlowdownMeter)
            steady = self.meter.steady(sample) and sample.commanded_mps > 0
            raw = 1.0 - sample.achieved_mps / sample.commanded_mps if steady else None  # not clamped: noise averages to 0
            self.slowdown = None if raw is None else min(max(raw, 0.0), 1.0)
            self.resistance_changed = self.resistance.feed(
                sample.t_s, sample.pose.x, sample.pose.y, sample.pose.yaw, sample.commanded_mps, raw,
                not any(a > 0.0 for a in self.overlaps.values()))
        self.sense_s += time.perf_counter() - t0
        return evidence

    def fuse(self, evidence: Measurement | Bound, t_s: float) -> CoreUpdate:
        """Fuse what the meter emitted at ``t_s`` (s) into the learner (nothing without one)."""
        t0 = time.perf_counter()
        before = self._beliefs
        changed = np.empty(0, dtype=np.int64)
        info: Mapping[str, Any] = {}
        updated = False
        if isinstance(evidence, Bound):
            types = tuple(self.types[j] for j in evidence.obstacles)
            if self.learner is not None:
                self.state, changed, _ = self.learner.observe(
                    self.state, BoundEvidence(evidence.obstacles, evidence.cost, evidence.cost_std), self._rng)
                if len(changed):
                    self._costs, updated = np.asarray(self.learner.planned_costs(self.state), dtype=float), True
                self._moved(before, t_s, ())
        else:
            types = (self.types[evidence.obstacle],)
            if self.learner is not None:
                self.state, changed, info = self.learner.observe(
                    self.state, PointEvidence(evidence.obstacle, evidence.cost, evidence.cost_std, evidence.blocked,
                                              evidence.samples, evidence.refined), self._rng)
                self._moved(before, t_s, types)
                self._costs, updated = np.asarray(self.learner.planned_costs(self.state), dtype=float), True
        return CoreUpdate(t_s, evidence, types, before, self._beliefs, np.asarray(changed), updated, info,
                          time.perf_counter() - t0)

    def _moved(self, before: BeliefDB, t_s: float, always: tuple[str, ...]) -> None:
        assert self.learner is not None
        self._beliefs = self.learner.beliefs(self.state)
        log_beliefs(self.history, before, self._beliefs, t_s, always)
