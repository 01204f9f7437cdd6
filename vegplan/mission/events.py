"""What a mission tells as it runs (its events) and what it did (:class:`MissionReport`).

A mission yields :class:`Planned`, :class:`Measured`, :class:`Bounded` and :class:`Progress`
events as they happen, and last :class:`Ended`, which carries the report. The command line, the
recorder (:mod:`vegplan.bridges.record`) and the live view (:mod:`vegplan.bridges.live`) read
this one stream. :class:`ReportBuilder` folds it into the :class:`MissionReport`: the plans from
:class:`Planned`, the measurements and bounds from :class:`Measured` and :class:`Bounded`, and
the trajectory from the robot's :class:`~vegplan.sim.base.Proprioception` at every
control tick (too many to be events), with the beliefs and their history from the learning core
(:class:`~vegplan.mission.core.LearningCore`) at the end.

Timings are carried, not patched in: the planner's own time is on :attr:`Planned.result`
(``time_s``), the learning updates' on :attr:`Measured.fuse_s` and :attr:`Bounded.fuse_s`, and
:attr:`Ended.timings` (:class:`MissionTimings`) sums the wall time of every part of the mission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from ..beliefs import Belief, BeliefDB
from ..costmap import ScenarioCostmap
from ..costs import LETHAL, GridCostField
from ..scenario import Scenario
from ..types import PlanResult, Pose
from .config import MissionEnd
from .proprioception import Bound, Measurement
from ..sim.base import Proprioception

__all__ = ["map_learnt", "Planned", "Measured", "Bounded", "Progress", "Ended", "Event", "MissionReport", "MissionTimings",
           "ReportBuilder"]


@dataclass(frozen=True)
class MissionTimings:
    """Where a mission's wall time went (s), summed over the mission.

    Attributes
    ----------
    setup_s : float
        From the start to the first plan (the scenario loaded, the learner started, the costmap
        built, the planner made, the simulator reset, the value of information weighed).
    costmap_s : float
        Building costmaps: the mission's, and the route probe's (:mod:`vegplan.mission.probe`).
    planner_s : float
        Making and warming up planners: the mission's, and the route probe's A*.
    sim_reset_s : float
        The simulator's ``reset``.
    voi_s : float
        The learner's ``consider`` (a value of information), less the route probe's costmap and
        planner (counted in ``costmap_s`` and ``planner_s``).
    sim_step_s : float
        The simulator's ``step`` (its own contact sensing included).
    follower_s : float
        The path follower's commands.
    sense_s : float
        The learning core's own contact queries (only for a simulator that reports no overlaps)
        and its slowdown meter.
    fuse_s : float
        The learner's ``observe`` and the costmap updates after it (the sum of the events'
        ``fuse_s``).
    planning_s : float
        Every plan, wall time (the planner's own ``time_s`` and the loop's checks).
    wall_s : float
        The whole mission.
    """

    setup_s: float = 0.0
    costmap_s: float = 0.0
    planner_s: float = 0.0
    sim_reset_s: float = 0.0
    voi_s: float = 0.0
    sim_step_s: float = 0.0
    follower_s: float = 0.0
    sense_s: float = 0.0
    fuse_s: float = 0.0
    planning_s: float = 0.0
    wall_s: float = 0.0

    @property
    def loop_s(self) -> float:
        """Wall time after the set-up (s)."""
        return self.wall_s - self.setup_s

    def to_dict(self) -> dict[str, float]:
        """The timings by name, and ``loop_s``."""
        out = {f.name: float(getattr(self, f.name)) for f in fields(self)}
        out["loop_s"] = self.loop_s
        return out


@dataclass(frozen=True)
class Planned:
    """The planner (re)planned. ``reason``: ``start``, ``measurement``, ``bound`` or ``backed off``
    (the robot was held by an obstacle planned lethal and reversed a second). ``path`` is what the
    robot follows (from its pose to the exact goal); ``field`` is the live costmap the plan was
    made on (read it while handling the event: the loop changes it later)."""

    t_s: float
    pose: Pose
    result: PlanResult
    reason: str
    path: np.ndarray | None = None
    field: GridCostField | None = None


@dataclass(frozen=True)
class Measured:
    """The robot measured an obstacle (and, when learning, updated its beliefs).

    ``true_slowdown`` is the hidden world's (for the report, never seen by the learner);
    ``changed_cells`` the costmap cells the update repainted; ``info`` what the learner reported
    (e.g. that it gated the measurement as an outlier); ``fuse_s`` the wall time (s) of the
    learner's ``observe`` and the costmap's update."""

    t_s: float
    pose: Pose
    measurement: Measurement
    type: str
    true_slowdown: float
    belief_before: Belief
    belief_after: Belief
    changed_cells: int
    info: Mapping[str, Any] = field(default_factory=dict)
    fuse_s: float = 0.0


@dataclass(frozen=True)
class Bounded:
    """The robot felt several unmeasured obstacles at once: each costs at most ``bound.cost``
    (the learner, if it uses bounds, capped them and updated their types). ``true_slowdowns``:
    the hidden world's, one per obstacle; ``fuse_s`` as for :class:`Measured`."""

    t_s: float
    pose: Pose
    bound: Bound
    types: tuple[str, ...]
    changed_cells: int
    true_slowdowns: tuple[float, ...] = ()
    fuse_s: float = 0.0


@dataclass(frozen=True)
class Progress:
    """A periodic update while driving."""

    t_s: float
    pose: Pose
    distance_m: float
    to_goal_m: float
    command: tuple[float, float] = (0.0, 0.0)  # the (forward m/s, turn rad/s) commanded over the last tick


@dataclass(frozen=True, eq=False)
class MissionReport:
    """What a mission did.

    Attributes
    ----------
    scenario, planner, simulator, baseline : str
    seed : int
    reached : bool
        True when the robot ended within the goal tolerance.
    end : MissionEnd
    time_driven_s : float
        Simulated time from the start to the end (s).
    distance_m : float
        Distance driven (m).
    replans : int
        Plans after the first.
    plan_times_s, plan_expansions : tuple
        Wall time (s) and expansions of every plan, the first included.
    measurements : tuple of dict
        Every measurement: obstacle index and id, type, true and measured slowdown (and std),
        whether blocked, time, belief before and after (costmap units).
    beliefs : BeliefDB
        The beliefs at the end.
    belief_history : dict of str to list of (t_s, mean, std)
        Each type's belief over the mission (costmap units), starting at t = 0.
    true_costs : dict of str to float
        Each type's true mean cost (``254 x true_slowdown_mean``).
    trajectory : numpy.ndarray
        ``(N, 6)``: t (s), x, y (m), yaw (rad), commanded and achieved speed (m/s).
    plans : tuple of numpy.ndarray
        Every planned path (``(K, 2)``, m).
    wall_s : float
        Wall time of the whole mission (s), set-up included.
    learner : str
        The learner (empty for a baseline that does not learn).
    bounds : tuple of dict
        Every bound felt: obstacles, types, bound slowdown and std, samples, time, changed cells.
    plan_repaired : tuple
        Per plan, whether an incremental planner repaired its search (True) or searched afresh
        (False); None for a planner that does not say.
    map_offset : (float, float) or None
        The shift (m) the mission estimated between its map and the world, when it found one
        and moved its map back by it (a mapped polygon lay at the world's plus this, as
        ``[map] offset`` says it); None when it found none (a right map, or a learner that does
        not estimate one). In :meth:`to_dict` as ``map_offset_m`` only when found.
    """

    scenario: str
    planner: str
    simulator: str
    baseline: str
    seed: int
    reached: bool
    end: MissionEnd
    time_driven_s: float
    distance_m: float
    replans: int
    plan_times_s: tuple[float, ...]
    plan_expansions: tuple[int, ...]
    measurements: tuple[dict[str, Any], ...]
    beliefs: BeliefDB
    belief_history: dict[str, list[tuple[float, float, float]]]
    true_costs: dict[str, float]
    trajectory: np.ndarray
    plans: tuple[np.ndarray, ...]
    wall_s: float = 0.0
    learner: str = ""
    bounds: tuple[dict[str, Any], ...] = ()
    plan_repaired: tuple[bool | None, ...] = ()
    map_offset: tuple[float, float] | None = None

    @property
    def map_learnt(self) -> dict[str, Any]:
        """Where the beliefs at the end say the map is wrong: :func:`map_learnt` of them."""
        return map_learnt(self.beliefs)

    @property
    def planning_s(self) -> float:
        """Planning time over the whole mission (s), first plan included."""
        return float(sum(self.plan_times_s))

    @property
    def replan_median_s(self) -> float | None:
        """Median planning time of the replans (s), the first plan left out; None without any."""
        return float(np.median(self.plan_times_s[1:])) if len(self.plan_times_s) > 1 else None

    @property
    def replan_max_s(self) -> float | None:
        """Longest replan (s), the first plan left out; None without any."""
        return float(max(self.plan_times_s[1:])) if len(self.plan_times_s) > 1 else None

    def to_dict(self, *, trajectory: bool = False) -> dict[str, Any]:
        """A JSON-ready summary (the trajectory and plans only on request)."""
        out: dict[str, Any] = {
            "scenario": self.scenario, "planner": self.planner, "simulator": self.simulator,
            "baseline": self.baseline, "learner": self.learner, "seed": self.seed, "reached": self.reached,
            "end": self.end.value,
            "time_driven_s": self.time_driven_s, "distance_m": self.distance_m, "replans": self.replans,
            "planning": {
                "times_s": list(self.plan_times_s), "expansions": list(self.plan_expansions),
                "total_s": self.planning_s, "replan_median_s": self.replan_median_s,
                "replan_max_s": self.replan_max_s,
            },
            "measurements": list(self.measurements),
            "bounds": list(self.bounds),
            "beliefs": {k: {"mean": b.mean, "std": b.std, "observations": b.observations}
                        for k, b in self.beliefs.items()},
            "true_costs": dict(self.true_costs),
            "wall_s": self.wall_s,
        }
        out["map_learnt"] = self.map_learnt
        if self.map_offset is not None:
            out["map_offset_m"] = [float(self.map_offset[0]), float(self.map_offset[1])]
        if trajectory:
            out["trajectory"] = self.trajectory.tolist()
            out["plans"] = [p.tolist() for p in self.plans]
        return out


@dataclass(frozen=True)
class Ended:
    """The mission ended; ``report`` says how, ``costmap`` is the costmap at the end (what the
    robot believed last: for pictures), ``timings`` where the wall time went."""

    report: MissionReport
    costmap: ScenarioCostmap | None = None
    timings: MissionTimings | None = None


Event = Planned | Measured | Bounded | Progress | Ended
"""Any of a mission's events."""


class ReportBuilder:
    """Folds a mission's events, and the robot's proprioception at every control tick, into its
    :class:`MissionReport`.

    Parameters
    ----------
    scenario : Scenario
        The mission's scenario (obstacle ids, true type costs).
    planner, simulator, baseline : str
        Names, as the :class:`~vegplan.mission.config.MissionConfig` gives them.
    seed : int
    learner : str
        The learner's name, empty for a baseline that does not learn.

    Examples
    --------
    >>> from vegplan import load_scenario
    >>> b = ReportBuilder(load_scenario("field"), "astar", "kinematic", "learning", 0)
    >>> r = b.build(MissionEnd.NO_PATH, beliefs=BeliefDB({}), belief_history={})
    >>> r.replans, r.trajectory.shape
    (0, (0, 6))
    """

    def __init__(self, scenario: Scenario, planner: str, simulator: str, baseline: str, seed: int,
                 learner: str = "") -> None:
        self.scenario = scenario
        self._names = (planner, simulator, baseline, int(seed), learner)
        self.plan_times: list[float] = []
        self.plan_expansions: list[int] = []
        self.plan_repaired: list[bool | None] = []
        self.plans: list[np.ndarray] = []
        self.measurements: list[dict[str, Any]] = []
        self.bounds: list[dict[str, Any]] = []
        self._traj: list[tuple[float, float, float, float, float, float]] = []
        self.distance_m = 0.0
        self.t_s = 0.0

    def sample(self, obs: Proprioception) -> None:
        """One control tick's proprioception: a trajectory row, and the distance driven since the
        last (the first sample, the reset's, is the start: no speeds)."""
        p = obs.pose
        if self._traj:
            last = self._traj[-1]
            self.distance_m += math.hypot(p.x - last[1], p.y - last[2])
            self._traj.append((obs.t_s, p.x, p.y, p.yaw, obs.commanded_mps, obs.achieved_mps))
        else:
            self._traj.append((obs.t_s, p.x, p.y, p.yaw, 0.0, 0.0))
        self.t_s = obs.t_s

    def add(self, ev: Event) -> None:
        """Fold one event in (:class:`Progress` and :class:`Ended` add nothing)."""
        if isinstance(ev, Planned):
            res = ev.result
            self.plan_times.append(res.time_s)
            self.plan_expansions.append(int(res.expansions))
            rep = res.extras.get("repaired") if isinstance(res.extras, Mapping) else None
            self.plan_repaired.append(None if rep is None else bool(rep))
            if res.ok and ev.path is not None:
                self.plans.append(ev.path)
        elif isinstance(ev, Measured):
            self.measurements.append(self._measurement(ev))
        elif isinstance(ev, Bounded):
            b = ev.bound
            self.bounds.append({"obstacles": list(b.obstacles), "types": list(ev.types), "t_s": ev.t_s,
                                "bound_slowdown": b.slowdown, "std": b.std, "samples": b.samples,
                                "true_slowdowns": list(ev.true_slowdowns), "changed_cells": ev.changed_cells})

    def _measurement(self, ev: Measured) -> dict[str, Any]:
        m = ev.measurement
        record = {
            "obstacle": m.obstacle, "id": self.scenario.obstacles[m.obstacle].id, "type": ev.type,
            "t_s": ev.t_s, "true_slowdown": ev.true_slowdown,
            "measured_slowdown": m.slowdown, "std": m.std, "samples": m.samples, "blocked": m.blocked,
            "belief_before": {"mean": ev.belief_before.mean, "std": ev.belief_before.std},
            "belief_after": {"mean": ev.belief_after.mean, "std": ev.belief_after.std},
            "changed_cells": ev.changed_cells,
        }
        if m.refined:
            record["refined"] = True
        record.update(ev.info)  # e.g. whether the learner gated it as an outlier
        return record

    def build(self, end: MissionEnd, *, beliefs: BeliefDB,
              belief_history: dict[str, list[tuple[float, float, float]]], wall_s: float = 0.0,
              map_offset: tuple[float, float] | None = None) -> MissionReport:
        """The report of what was folded in, ending with ``end``; ``beliefs`` and
        ``belief_history`` as the learning core holds them at the end, ``map_offset`` (m) the map's
        shift the mission estimated (None: none found)."""
        planner, simulator, baseline, seed, learner = self._names
        sc = self.scenario
        return MissionReport(
            scenario=sc.name, planner=planner, simulator=simulator, baseline=baseline, seed=seed,
            reached=end is MissionEnd.GOAL, end=end,
            time_driven_s=float(self.t_s), distance_m=self.distance_m, replans=max(0, len(self.plan_times) - 1),
            plan_times_s=tuple(self.plan_times), plan_expansions=tuple(self.plan_expansions),
            measurements=tuple(self.measurements), beliefs=beliefs, belief_history=belief_history,
            true_costs={n: LETHAL * t.true_slowdown_mean for n, t in sc.types.items()},
            trajectory=np.array(self._traj, dtype=float).reshape(-1, 6), plans=tuple(self.plans),
            wall_s=wall_s, learner=learner, bounds=tuple(self.bounds), plan_repaired=tuple(self.plan_repaired),
            map_offset=None if map_offset is None else (float(map_offset[0]), float(map_offset[1])))


def map_learnt(beliefs: BeliefDB) -> dict[str, Any]:
    """Where beliefs say the map is wrong (plain JSON values).

    Parameters
    ----------
    beliefs : BeliefDB
        Beliefs with a ``site`` section or without.

    Returns
    -------
    dict
        ``resistance_cells``: learnt resistance cells that cost (at or above their ``min_cost``,
        :class:`vegplan.learners.resistance.ResistanceCells`), of which ``held_cells`` are lethal
        (the robot was held there); ``apart``: obstacles learnt apart from their type,
        ``{id: {"type": TYPE, "cost": C}}`` (costmap units). Cells carried in from earlier
        missions on the site count too.
    """
    from ..learners.resistance import LETHAL_CELL, ResistanceCells

    site = beliefs.site
    costs = []
    if "resistance" in site:
        cells = ResistanceCells.from_json(site["resistance"])
        costs = [c for _, c in cells.centres_and_costs() if c > 0.0]
    return {"resistance_cells": len(costs), "held_cells": sum(c >= LETHAL_CELL for c in costs),
            "apart": {str(k): {"type": str(v["type"]), "cost": float(v["cost"])}
                      for k, v in sorted(site.get("apart", {}).items())}}
