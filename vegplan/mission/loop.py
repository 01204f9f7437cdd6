"""The learning mission: plan, drive, feel the vegetation, learn its cost, replan (seed paper, 3).

A :class:`Mission` advances one control tick per :meth:`Mission.step` and returns the events of
that tick (:class:`~vegplan.mission.events.Planned`, ``Measured``, ``Bounded``, ``Progress``, and
last ``Ended`` with the :class:`~vegplan.mission.events.MissionReport`), as a Gymnasium
environment's ``step`` does. :func:`iter_mission` drives it and yields the events;
:func:`run_mission` runs it to the end and returns the report. Nothing here prints or plots: the
command line turns the events into progress lines and pictures.

The mission, for a :class:`~vegplan.mission.config.MissionConfig`:

1. scenario -> beliefs (the scenario's priors, or given ones, e.g. from a belief file) -> the
   hidden world (true slowdowns drawn from each type's true distribution, never seen by the
   planner) -> the learning core (:class:`~vegplan.mission.core.LearningCore`: the learner's
   first instance costs, or what the baseline believes, see :mod:`vegplan.mission.baselines`)
   -> the learner's value of information (:mod:`vegplan.mission.probe`) -> costmap -> first plan;
2. every control step (``control_dt_s`` of simulated time) the path follower commands the robot
   (or :mod:`vegplan.mission.recovery` backs it off a solid that holds it), the simulator moves
   it, and its proprioception feeds the core's slowdown meter (the simulator's contact sensing,
   or the core's own);
3. at each measurement or bound the core fuses it into the learner (a learning baseline only);
   ``ScenarioCostmap.update`` applies exactly the changed cells; the planner replans from the
   current pose (D* Lite repairs its search);
4. until the goal (within ``goal_tolerance_m``) or an end: no path, stuck, time limit.

Randomness: one ``seed`` gives four independent streams (numpy ``SeedSequence.spawn``): the
hidden truth, the initial draws, the redraws, and the simulator's noise. The truth and the
initial draws therefore do not depend on the baseline or the planner: missions with one seed
run on the same world and compare directly (regret = time driven / the oracle's).

The names the recorder, the live view and the command line import from here (the config, the
events and the report) live in :mod:`vegplan.mission.config` and :mod:`vegplan.mission.events`,
and are re-exported.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any, Iterator

import numpy as np

from ..beliefs import InstanceCosts, warn_unknown_types
from ..costmap import ScenarioCostmap, costmap_for
from ..costs import LETHAL
from ..plugins.planner import between_plans, warm_up
from ..learners import make_learner
from ..learners.offset import OffsetEstimator
from ..plugins import make_planner
from ..registry import checked_plan_result
from ..sim import make_simulator
from ..scenario import Scenario, load_scenario
from ..types import PlanResult, PlanStatus, Pose
from .baselines import get_baseline
from .config import METERS, MissionConfig, MissionEnd
from .core import CoreUpdate, LearningCore
from .events import (Bounded, Ended, Event, Measured, MissionReport, MissionTimings, Planned, Progress,
                     ReportBuilder)
from .follow import PurePursuit
from .probe import PROBE_CELLS as _PROBE_CELLS  # noqa: F401  (re-exported: the route probe was here)
from .probe import RouteProbe
from .probe import route_probe as _route_probe  # noqa: F401  (re-exported)
from .proprioception import Bound, Measurement
from .recovery import HeldRecovery, Recovery
from ..sim.base import Command, Proprioception, SimWorld

__all__ = ["MissionConfig", "MissionEnd", "Planned", "Measured", "Bounded", "Progress", "Ended", "Event",
           "MissionReport", "MissionTimings", "ReportBuilder", "METERS", "Mission", "iter_mission", "run_mission"]
log = logging.getLogger(__name__)
# The mission makes its planner, simulator and learner with the make_* looked up in this module
# (tests replace them here), and the config, events and report stay importable from here.


def _resolve_scenario(s: str | Scenario) -> Scenario:
    return s if isinstance(s, Scenario) else load_scenario(s)


def _streams(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator, int]:
    truth, draws, redraws, sim = np.random.SeedSequence(int(seed)).spawn(4)
    return (np.random.default_rng(truth), np.random.default_rng(draws), np.random.default_rng(redraws),
            int(sim.generate_state(1)[0]))


def _plan(planner: Any, name: str, cm: ScenarioCostmap, pose: Pose, goal: tuple[float, float]
          ) -> tuple[PlanResult, np.ndarray]:
    """Plan from ``pose`` to ``goal``; the path to follow starts at the robot and ends exactly at
    the goal. A robot on a cell that became lethal (it measured the obstacle it touches as
    solid) plans from the nearest passable cell (within 1.5 m, else 3 m) and drives there first."""
    res = checked_plan_result(planner.plan(cm.field, pose.xy, goal), name)
    prefix = None
    if res.status is PlanStatus.INVALID_START:
        near = cm.nearest_free(pose.x, pose.y, goal=goal)
        if near is None:  # held deep in what it learnt lethal round it (a trunk the map shifted)
            near = cm.nearest_free(pose.x, pose.y, reach_m=3.0, goal=goal)
        if near is not None:
            res = checked_plan_result(planner.plan(cm.field, near, goal), name)
            prefix = np.array([pose.xy])
    if not res.ok:
        return res, np.empty((0, 2))
    path = np.asarray(res.path, dtype=float)
    if prefix is not None:
        path = np.vstack([prefix, path])
    if np.hypot(*(path[-1] - goal)) > 1e-9:
        path = np.vstack([path, goal])
    return res, path


class _Clock:
    """The wall time of a mission's parts (s), for :class:`MissionTimings`."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.s: dict[str, float] = {}

    def add(self, part: str, seconds: float) -> None:
        self.s[part] = self.s.get(part, 0.0) + seconds

    def since(self, part: str, t0: float) -> float:
        """Count the time since ``t0`` to ``part``; returns now."""
        now = time.perf_counter()
        self.s[part] = self.s.get(part, 0.0) + (now - t0)
        return now


class Mission:
    """One mission, a control tick at a time.

    Set-up happens here (the scenario, the learner, the costmap, the planner and the simulator
    are made; nothing is driven): a bad name or option fails before the robot moves. Then
    :meth:`reset` puts the robot at the start and plans, and every :meth:`step` advances one
    control tick; both return the events of what they did, the last of a mission being
    :class:`~vegplan.mission.events.Ended`. The simulator is closed when the mission ends (or by
    :meth:`close`, which a mission stopped early needs; a ``with`` block calls it).

    Parameters
    ----------
    config : MissionConfig

    Raises
    ------
    VegplanError
        For an unknown scenario, planner, simulator, learner or baseline, or bad options.

    Examples
    --------
    >>> with Mission(MissionConfig("field", simulator="kinematic", seed=0)) as m:
    ...     events = m.reset()
    ...     while not m.done:
    ...         events = m.step()
    >>> m.report.end.value
    'goal'
    """

    def __init__(self, config: MissionConfig) -> None:
        self._clock = clock = _Clock()
        self.config = config
        self.world_scenario = world_scenario = _resolve_scenario(config.scenario)
        baseline = get_baseline(config.baseline)
        # the simulator and the oracle run on the world; the planner and the learner on the map
        self.scenario = scenario = world_scenario if baseline.name == "oracle" else world_scenario.map_view()
        self._own_contact = scenario is not world_scenario  # the simulator's contacts are the world's
        beliefs = scenario.prior_beliefs()
        if config.beliefs is not None:
            warn_unknown_types(config.beliefs, scenario.types, "mission beliefs")
            beliefs = beliefs.merged(config.beliefs)
        rng_truth, rng_draw, rng_redraw, self._sim_seed = _streams(config.seed)
        self.world = world = SimWorld.draw(world_scenario, rng_truth)
        self._truth = (world.true_slowdowns if scenario.world_indices is None
                       else world.true_slowdowns[list(scenario.world_indices)])  # by map obstacle
        learner = make_learner(config.learner, **dict(config.learner_options)) if baseline.learns else None
        opts: dict[str, Any] = {"meter": config.meter, "meter_options": config.meter_options,
                                "true_slowdowns": self._truth}
        if learner is not None:
            self.core = LearningCore(scenario, learner, beliefs, rng=rng_redraw, start_rng=rng_draw, **opts)
        else:  # a baseline: what it believes at the start, never updated
            drawn = InstanceCosts.draw(beliefs, scenario.obstacle_types(), rng_draw)
            self.core = LearningCore(scenario, None, drawn.beliefs, rng=rng_redraw,
                                     planned_costs=baseline.initial(drawn, world), **opts)
        self._weigh()
        t = time.perf_counter()
        self.costmap = costmap_for(scenario, self.core.planned_costs)
        if self.core.resistance is not None and self.core.resistance.planned:  # cells from a belief file
            self.costmap.set_resistance(*self.core.resistance.grid_cells(
                self.core.resistance.planned, self.costmap.field.shape, scenario.resolution, scenario.origin,
                scenario.footprint_radius))
        self.map = scenario
        """The scenario the robot planned on at the start (its map, or the world for the oracle)."""
        self.offset: OffsetEstimator | None = None
        """With a learner that learns resistance cells: the estimate of a shifted map."""
        if self.core.resistance is not None:
            self.offset = _offset_estimator(scenario)
        t = clock.since("costmap", t)
        self.planner = make_planner(config.planner, **dict(config.planner_options))
        warm_up(self.planner)
        clock.since("planner", t)
        self.follower = PurePursuit(speed_mps=config.speed_mps)
        self.recovery = HeldRecovery(config.control_dt_s)
        self.goal = scenario.goal.xy
        self.builder = ReportBuilder(scenario, config.planner, config.simulator, config.baseline, int(config.seed),
                                     config.learner if learner is not None else "")
        self.simulator = make_simulator(config.simulator, **dict(config.simulator_options))  # last: close() closes it
        self.obs: Proprioception | None = None
        self.end: MissionEnd | None = None
        self.report: MissionReport | None = None
        self.timings: MissionTimings | None = None
        self._closed = False
        self._next_progress = config.progress_every_s
        self._anchor = (0.0, math.inf, math.inf)  # for the stuck test: (t, x, y) of the last progress
        self._events: list[Event] = []

    def _weigh(self) -> None:
        """The learner's value of information before the first plan (if it weighs)."""
        if getattr(self.core.learner, "consider", None) is None:
            return
        probe = RouteProbe(self.scenario, self.core.planned_costs)
        t = time.perf_counter()
        self.core.consider(probe)
        self._clock.add("voi", time.perf_counter() - t - probe.costmap_s - probe.planner_s)
        self._clock.add("costmap", probe.costmap_s)
        self._clock.add("planner", probe.planner_s)

    # -- the driver's interface -------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """True once the mission ended (its :class:`Ended` event was returned)."""
        return self.report is not None

    def __enter__(self) -> Mission:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the simulator (again: nothing)."""
        if not self._closed:
            self._closed = True
            self.simulator.close()

    def reset(self) -> list[Event]:
        """Put the robot at the start and plan: ``[Planned]``, with :class:`Ended` after it when
        there is no path (or the robot starts at the goal)."""
        if self.obs is not None:
            raise RuntimeError("a mission is reset once")
        self._events = []
        t = time.perf_counter()
        obs = self.simulator.reset(self.world, self.scenario.start, seed=self._sim_seed)
        self._clock.since("sim_reset", t)
        self._clock.add("setup", time.perf_counter() - self._clock.t0)
        self.obs = obs
        self.builder.sample(obs)
        self._anchor = (obs.t_s, obs.pose.x, obs.pose.y)
        if self._replan(obs, "start"):
            self._check_end(obs)
        return self._events

    def step(self) -> list[Event]:
        """Advance one control tick; its events (often none), :class:`Ended` last when the
        mission ends in it."""
        if self.obs is None:
            raise RuntimeError("reset the mission before its first step")
        if self.done:
            raise RuntimeError("the mission has ended")
        self._events = []
        cmd, obs = self._drive()
        if self._stuck(obs):
            self._finish(MissionEnd.STUCK)
            return self._events
        evidence = self.core.sense(dataclasses.replace(obs, overlaps=None) if self._own_contact else obs)
        if self.core.resistance_changed and not self._resist(obs):
            return self._events
        if self.offset is not None and not self._estimate_offset(obs):
            return self._events
        action = self.recovery.observe(obs.t_s, obs.pose, cmd, evidence=evidence is not None,
                                       touching_lethal=self._touching_lethal)
        if action is Recovery.NONE and evidence is None:
            self._held_unexplained(obs)
        if action is Recovery.BACK_OFF:
            self._grow_held(obs.pose)
        elif action is Recovery.BACKED_OFF and not self._replan(obs, "backed off"):
            return self._events
        if evidence is not None and self._held_elsewhere(evidence, obs):
            evidence = None
            if not self._replan(obs, "held"):
                return self._events
        if evidence is not None:
            why = self._fuse(evidence, obs)
            if why is not None and not self._replan(obs, why):  # the costmap changed: plan again from here
                return self._events
        if obs.t_s >= self._next_progress:
            self._next_progress += self.config.progress_every_s
            self._emit(Progress(obs.t_s, obs.pose, self.builder.distance_m,
                                math.hypot(obs.pose.x - self.goal[0], obs.pose.y - self.goal[1]),
                                (obs.commanded_mps, obs.commanded_radps)))
        self._check_end(obs)
        return self._events

    # -- one tick's parts -------------------------------------------------------------------------

    def _emit(self, ev: Event) -> None:
        self.builder.add(ev)
        self._events.append(ev)

    def _drive(self) -> tuple[Command, Proprioception]:
        """Command the robot (backing off, or following the path) and move it one tick."""
        assert self.obs is not None
        t = time.perf_counter()
        cmd = self.recovery.command()
        if cmd is None:
            cmd = self.follower.command(self.obs.pose) if not self.follower.done else Command(0.0, 0.0)
            t = self._clock.since("follower", t)
        obs = self.simulator.step(cmd, self.config.control_dt_s)
        self._clock.since("sim_step", t)
        self.obs = obs
        self.builder.sample(obs)
        return cmd, obs

    def _stuck(self, obs: Proprioception) -> bool:
        """Whether the robot made less than 0.25 m of progress for ``stuck_after_s``."""
        t0, x0, y0 = self._anchor
        if math.hypot(obs.pose.x - x0, obs.pose.y - y0) >= 0.25:
            self._anchor = (obs.t_s, obs.pose.x, obs.pose.y)
            return False
        return obs.t_s - t0 >= self.config.stuck_after_s

    def _touching_lethal(self) -> bool:
        cm = self.costmap
        if any(cm.obstacle_cost(j) >= LETHAL for j, a in self.core.overlaps.items() if a > 0.0):
            return True
        res = self.core.resistance
        if res is None or not res.held_cells or self.obs is None:  # held by a solid the map does not show
            return False
        p = self.obs.pose
        ahead = res.cells.key(p.x + res.front_m * math.cos(p.yaw), p.y + res.front_m * math.sin(p.yaw))
        return res.planned.get(ahead, 0.0) >= LETHAL

    def _estimate_offset(self, obs: Proprioception) -> bool:
        """Feed the offset estimator; when its estimate moved, move the map by it and replan
        (False: no path, the mission ended)."""
        assert self.offset is not None and self.core.resistance is not None
        if self.core.slowdown is not None:
            self.offset.add(obs.pose.x, obs.pose.y, obs.pose.yaw, self.core.slowdown)
        held = self.core.resistance.held_points
        while len(self.offset.held) < len(held):
            self.offset.add_held(*held[len(self.offset.held)])
        est = self.offset.update(obs.t_s, self.core.planned_costs)
        if est is None:
            return True
        log.info("the map looks shifted by (%.2f, %.2f) m from the world: moved back", *est)
        dx, dy = est
        moved = tuple(dataclasses.replace(o, vertices=tuple((x - dx, y - dy) for x, y in o.vertices))
                      for o in self.map.obstacles)
        self.scenario = dataclasses.replace(self.map, obstacles=moved)
        self.core.rebase(self.scenario)
        self._own_contact = True
        t = time.perf_counter()
        self.costmap = costmap_for(self.scenario, self.core.planned_costs)
        res = self.core.resistance
        if res.planned:
            self.costmap.set_resistance(*res.grid_cells(res.planned, self.costmap.field.shape,
                                                        self.scenario.resolution, self.scenario.origin,
                                                        self.scenario.footprint_radius))
        if self.recovery.grown:
            self.costmap.grow(sorted(self.recovery.grown), max(self.scenario.footprint_radius,
                                                               self.core.footprint.circumradius))
        self._clock.add("costmap", time.perf_counter() - t)
        return self._replan(obs, "map shifted")

    def _resist(self, obs: Proprioception) -> bool:
        """Paint the resistance cells the core's last sense changed into the costmap, and replan
        when any cell moved (False: no path, the mission ended)."""
        res = self.core.resistance
        assert res is not None
        flat, costs = res.grid_cells(self.core.resistance_changed, self.costmap.field.shape,
                                     self.scenario.resolution, self.scenario.origin,
                                                        self.scenario.footprint_radius)
        self.core.resistance_changed = {}
        t = time.perf_counter()
        moved = len(self.costmap.set_resistance(flat, costs))
        self._clock.add("fuse", time.perf_counter() - t)
        return not moved or self._replan(obs, "resistance")

    def _grow_held(self, pose: Pose) -> None:
        """Held by a solid the disk raster let the path pass closer than the box can turn: from
        now on the solids it could turn into are planned grown by the box's circumradius, so the
        replan after the back-off goes round them (otherwise it is the same path, into the same
        trunk)."""
        reach = max(self.scenario.footprint_radius, self.core.footprint.circumradius)
        held = self.recovery.to_grow(self.costmap, pose, reach, self.goal)
        if held:
            self.costmap.grow(held, reach)
        res = self.core.resistance
        n = self.recovery.back_offs.count
        unexplained = n >= 3 and not self._on_mapped_solid()
        if res is not None and not held and n >= 2 \
                and (unexplained or not self.costmap.lethal_near(pose.x, pose.y, reach + 0.2)):
            # held again here with no mapped solid near, or a third time, touching no mapped
            # solid, with the solids near already grown round: what holds it is not where the
            # map says
            changed = res.mark_held(pose.x, pose.y, pose.yaw)
            if changed:
                self.costmap.set_resistance(*res.grid_cells(changed, self.costmap.field.shape,
                                                            self.scenario.resolution, self.scenario.origin,
                                                        self.scenario.footprint_radius))

    def _on_mapped_solid(self) -> bool:
        """Whether the footprint overlaps an obstacle of a solid type in the map (a trunk, a rock):
        a robot held there is held by what the map shows."""
        sc = self.scenario
        return any(a > 0.0 and sc.types[sc.obstacles[j].type].solid for j, a in self.core.overlaps.items())

    def _held_unexplained(self, obs: Proprioception) -> None:
        """Held (pushed on and not moving, :meth:`~vegplan.mission.recovery.Stall.held`) with no
        obstacle planned lethal under the footprint or ahead: nothing in the map explains it (a
        trunk the map shifted away or misses, behind a patch already measured). The cell past the
        robot's front is learnt lethal; the recovery then backs off from it and the plan goes
        round.

        Only a robot that is still now (:meth:`_still`) is held so: one crawling on through
        vegetation costlier than believed (a bush after rain, at a fifth of the commanded speed
        or less) is slowed, not held, and what slows it is measured, not learnt lethal."""
        res = self.core.resistance
        if res is None or self.recovery.backing or not self.recovery.stall.held(obs.t_s, obs.pose) \
                or not self._still(obs) or self._touching_lethal():
            return
        self._mark_held(obs.pose)

    def _still(self, obs: Proprioception) -> bool:
        """Whether the robot made no progress over the meter's last ``blocked_after_s``: it moved
        less than the meter's ``min_progress_m`` (the rule by which it measures an obstacle
        blocked) along its heading. Vegetation slows a robot, only a solid stops it; a robot
        pressed against a trunk may slide along it or bounce back, which is no progress either."""
        meter = self.core.meter
        window_s = float(getattr(meter, "blocked_after_s", 1.0))
        min_m = float(getattr(meter, "min_progress_m", 0.05))
        recent = [e for e in self.recovery.stall.entries if e.t_s >= obs.t_s - window_s - 1e-9]
        if not recent:
            return False
        p, e = obs.pose, recent[0]
        return (p.x - e.x) * math.cos(p.yaw) + (p.y - e.y) * math.sin(p.yaw) < min_m

    def _mark_held(self, p: Pose) -> None:
        res = self.core.resistance
        assert res is not None
        changed = res.mark_held(p.x, p.y, p.yaw)
        if changed:
            self.costmap.set_resistance(*res.grid_cells(changed, self.costmap.field.shape,
                                                        self.scenario.resolution, self.scenario.origin,
                                                        self.scenario.footprint_radius))

    def _held_elsewhere(self, evidence: Measurement | Bound, obs: Proprioception) -> bool:
        """A robot measured blocked on an obstacle planned passable whose type the learner felt
        passable elsewhere: what holds it is not that obstacle (a trunk the map shifted away or
        misses). The cell past its front is learnt lethal instead (a resistance cell, and a held
        place for the map's offset), and the type is not condemned. True when so handled."""
        res = self.core.resistance
        if res is None or not isinstance(evidence, Measurement) or not evidence.blocked:
            return False
        i = evidence.obstacle
        if self.costmap.obstacle_cost(i) >= LETHAL or not self.core.felt_passable(i):
            return False
        self._mark_held(obs.pose)
        log.info("held on %s, a type felt passable: the cell ahead learnt lethal, the type kept",
                 self.scenario.obstacles[i].id)
        return True

    def _fuse(self, evidence: Measurement | Bound, obs: Proprioception) -> str | None:
        """Fuse the evidence, update the costmap, emit the event; the replan's reason if the
        costmap changed."""
        u: CoreUpdate = self.core.fuse(evidence, obs.t_s)
        t = time.perf_counter()
        changed_cells = len(self.costmap.update(self.core.planned_costs, u.changed)) if u.costs_updated else 0
        fuse_s = u.fuse_s + (time.perf_counter() - t)
        self._clock.add("fuse", fuse_s)
        truth = self._truth
        if isinstance(evidence, Bound):
            self._emit(Bounded(obs.t_s, obs.pose, evidence, u.types, changed_cells,
                               tuple(float(truth[j]) for j in evidence.obstacles), fuse_s))
            return "bound" if changed_cells else None
        self._emit(Measured(obs.t_s, obs.pose, evidence, u.types[0], float(truth[evidence.obstacle]),
                            u.belief_before, u.belief_after, changed_cells, u.info, fuse_s))
        return "measurement" if changed_cells else None

    def _replan(self, obs: Proprioception, reason: str) -> bool:
        """Plan from the robot's pose and emit :class:`Planned`; without a path the mission ends
        (False)."""
        t = time.perf_counter()
        res, path = _plan(self.planner, self.config.planner, self.costmap, obs.pose, self.goal)
        if res.ok:
            between_plans(self.planner)  # work a planner does while the robot drives on the path
        self._clock.since("planning", t)
        if res.ok:
            self.follower.set_path(path)
        self._emit(Planned(obs.t_s, obs.pose, res, reason, path if res.ok else None, self.costmap.field))
        if not res.ok:
            self._finish(MissionEnd.NO_PATH)
        return res.ok

    def _check_end(self, obs: Proprioception) -> None:
        if math.hypot(obs.pose.x - self.goal[0], obs.pose.y - self.goal[1]) <= self.config.goal_tolerance_m:
            self._finish(MissionEnd.GOAL)
        elif obs.t_s >= self.config.time_limit_s:
            self._finish(MissionEnd.TIME_LIMIT)

    def _finish(self, end: MissionEnd) -> None:
        """End the mission: close the simulator, build the report, emit :class:`Ended`."""
        self.end = end
        self.close()
        wall = time.perf_counter() - self._clock.t0
        self._clock.add("sense", self.core.sense_s)
        s = self._clock.s
        self.timings = MissionTimings(
            setup_s=s.get("setup", 0.0), costmap_s=s.get("costmap", 0.0), planner_s=s.get("planner", 0.0),
            sim_reset_s=s.get("sim_reset", 0.0), voi_s=s.get("voi", 0.0), sim_step_s=s.get("sim_step", 0.0),
            follower_s=s.get("follower", 0.0), sense_s=s.get("sense", 0.0), fuse_s=s.get("fuse", 0.0),
            planning_s=s.get("planning", 0.0), wall_s=wall)
        shift = self.offset.estimate if self.offset is not None else (0.0, 0.0)
        self.report = self.builder.build(end, beliefs=self.core.beliefs, belief_history=self.core.history,
                                         wall_s=wall, map_offset=None if shift == (0.0, 0.0) else shift)
        self._events.append(Ended(self.report, self.costmap, self.timings))


def _offset_estimator(scenario: Scenario) -> OffsetEstimator:
    """An offset estimator on the map's obstacles (the Husky's box footprint, as the simulators')."""
    return OffsetEstimator([o.vertices for o in scenario.obstacles],
                           [scenario.types[o.type].solid for o in scenario.obstacles], scenario.bounds)


def iter_mission(config: MissionConfig) -> Iterator[Event]:
    """Run a mission, yielding its events; the last is :class:`Ended`.

    A short driver over :class:`Mission`: ``reset`` and then ``step`` until it is done. Nothing
    runs before the first event is asked for; a consumer that stops early closes the simulator
    (with the generator).

    Raises
    ------
    VegplanError
        For an unknown scenario, planner, simulator or baseline, or bad options (before the
        robot moves).
    """
    mission = Mission(config)
    try:
        yield from mission.reset()
        while not mission.done:
            yield from mission.step()
    finally:
        mission.close()


def run_mission(config: MissionConfig) -> MissionReport:
    """Run a mission to its end and return its report (see :func:`iter_mission`).

    Examples
    --------
    >>> r = run_mission(MissionConfig("field", simulator="kinematic", seed=0))
    >>> r.reached, r.end.value
    (True, 'goal')
    """
    for ev in iter_mission(config):
        if isinstance(ev, Ended):
            return ev.report
    raise AssertionError("a mission always ends with an Ended event")  # pragma: no cover
