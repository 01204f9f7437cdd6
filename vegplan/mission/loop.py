"""The learning mission: plan, drive, feel the vegetation, learn its cost, replan (seed paper, 3).

:func:`iter_mission` runs one mission and yields what happens as events (:class:`Planned`,
:class:`Measured`, :class:`Progress`, and last :class:`Ended` with the :class:`MissionReport`);
:func:`run_mission` runs it to the end and returns the report. Nothing here prints or plots: the
command line turns the events into progress lines and pictures.

The loop, for a :class:`MissionConfig`:

1. scenario -> beliefs (the scenario's priors, or given ones, e.g. from a belief file) -> the
   hidden world (true slowdowns drawn from each type's true distribution, never seen by the
   planner) -> instance costs drawn from the beliefs (or what the baseline believes, see
   :mod:`vegplan.mission.baselines`) -> costmap -> first plan;
2. every control step (``control_dt_s`` of simulated time) the path follower commands the robot,
   the simulator moves it, the FCL footprint is checked against the obstacle polygons and the
   slowdown meter is fed;
3. at each measurement (a learning baseline only): ``InstanceCosts.observe`` fixes the instance's
   cost, fuses it into its type's belief and redraws the type's untouched instances;
   ``ScenarioCostmap.update`` applies exactly the changed cells; the planner replans from the
   current pose (D* Lite repairs its search);
4. until the goal (within ``goal_tolerance_m``) or an end: no path, stuck, time limit.

Randomness: one ``seed`` gives four independent streams (numpy ``SeedSequence.spawn``): the
hidden truth, the initial draws, the redraws, and the simulator's noise. The truth and the
initial draws therefore do not depend on the baseline or the planner: missions with one seed
run on the same world and compare directly (regret = time driven / the oracle's).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections import deque
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from .._checks import check_numbers
from .baselines import get_baseline
from ..beliefs import Belief, BeliefDB, InstanceCosts, warn_unknown_types
from ..costmap import ScenarioCostmap, costmap_for
from ..costs import LETHAL, GridCostField
from .follow import PurePursuit
from ..planner import warm_up
from .learners import DEFAULT_LEARNER, BoundEvidence, PointEvidence
from .proprioception import Bound, Measurement, PerfectMeter, SlowdownMeter
from ..registry import checked_plan_result, make_learner, make_planner, make_simulator
from ..scenario import Scenario, load_scenario
from .simulator import Command, Proprioception, SimWorld
from ..types import PlanResult, PlanStatus, Pose

__all__ = ["MissionConfig", "MissionEnd", "Planned", "Measured", "Bounded", "Progress", "Ended", "MissionReport",
           "METERS",
           "iter_mission", "run_mission"]


class MissionEnd(str, enum.Enum):
    """Why a mission ended."""

    GOAL = "goal"
    NO_PATH = "no_path"
    STUCK = "stuck"
    TIME_LIMIT = "time_limit"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class MissionConfig:
    """Everything a mission needs, as names and plain values (so that it pickles).

    Attributes
    ----------
    scenario : str or Scenario
        A built-in scenario name, a scenario file path, or a :class:`Scenario`.
    planner : str
        A registered planner (``vegplan plugins``).
    planner_options : mapping
        Keyword options of the planner.
    simulator : str
        A registered simulator (``kinematic``, ``pybullet``).
    simulator_options : mapping
        Keyword options of the simulator.
    baseline : str
        ``learning`` (vegplan's loop), ``obstacle-layer``, ``prior-only`` or ``oracle``.
    seed : int
        Seed of everything random (see the module notes).
    beliefs : BeliefDB, optional
        Starting beliefs; types the scenario has and these lack take the scenario's priors.
    speed_mps : float
        Cruise speed commanded by the path follower (m/s).
    control_dt_s : float
        Control period (s of simulated time).
    goal_tolerance_m : float
        The goal is reached within this distance (m).
    time_limit_s : float
        Simulated time (s) after which the mission ends unfinished.
    stuck_after_s : float
        The mission ends as stuck after this long (s) with less than 0.25 m of progress.
    progress_every_s : float
        Simulated seconds between :class:`Progress` events.
    meter_options : mapping
        Keyword options of the :class:`~vegplan.mission.proprioception.SlowdownMeter`; they
        override the ones the learner asks for (its ``meter_options``).
    learner : str
        A registered learner (``vegplan plugins``): ``explore`` (vegplan's) or ``paper`` (the
        seed paper's loop); used when the baseline learns.
    learner_options : mapping
        Keyword options of the learner.
    meter : str
        ``proprioception`` (the slowdown meter) or ``perfect`` (a benchmark's upper bound: the
        true slowdown of every obstacle at first touch, see
        :class:`~vegplan.mission.proprioception.PerfectMeter`).
    """

    scenario: str | Scenario = "field"
    planner: str = "dstar_lite"
    planner_options: Mapping[str, Any] = field(default_factory=dict)
    simulator: str = "pybullet"
    simulator_options: Mapping[str, Any] = field(default_factory=dict)
    baseline: str = "learning"
    seed: int = 0
    beliefs: BeliefDB | None = None
    speed_mps: float = 1.0
    control_dt_s: float = 0.05
    goal_tolerance_m: float = 0.3
    time_limit_s: float = 600.0
    stuck_after_s: float = 20.0
    progress_every_s: float = 1.0
    meter_options: Mapping[str, Any] = field(default_factory=dict)
    learner: str = DEFAULT_LEARNER
    learner_options: Mapping[str, Any] = field(default_factory=dict)
    meter: str = "proprioception"

    def __post_init__(self) -> None:
        check_numbers(((name, getattr(self, name)) for name in ("speed_mps", "control_dt_s", "goal_tolerance_m",
                                                                 "time_limit_s", "stuck_after_s", "progress_every_s")),
                      strict=True, prefix="mission ")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**63:
            raise ValueError(f"mission seed must be an integer in [0, 2**63), got {self.seed!r}")
        for name in ("planner", "simulator", "baseline", "learner"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"mission {name} must be a name, got {getattr(self, name)!r}")
        if self.meter not in METERS:
            raise ValueError(f"mission meter must be one of {', '.join(METERS)}, got {self.meter!r}")
        for name in ("planner_options", "simulator_options", "meter_options", "learner_options"):
            opts = getattr(self, name)
            if not isinstance(opts, Mapping) or not all(isinstance(k, str) for k in opts):
                raise ValueError(f"mission {name} must be a mapping of option names to values, got {opts!r}")
        if self.beliefs is not None and not isinstance(self.beliefs, BeliefDB):
            raise ValueError(f"mission beliefs must be a BeliefDB or None, got {type(self.beliefs).__name__}")
        if not isinstance(self.scenario, (str, Path, Scenario)):
            raise ValueError(f"mission scenario must be a name, a path or a Scenario, got {self.scenario!r}")
        get_baseline(self.baseline)  # an unknown name fails here, before anything runs


# -- events ------------------------------------------------------------------------------------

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
    """The robot measured an obstacle (and, when learning, updated its beliefs)."""

    t_s: float
    pose: Pose
    measurement: Measurement
    type: str
    true_slowdown: float
    belief_before: Belief
    belief_after: Belief
    changed_cells: int


@dataclass(frozen=True)
class Bounded:
    """The robot felt several unmeasured obstacles at once: each costs at most ``bound.cost``
    (the learner, if it uses bounds, capped them and updated their types)."""

    t_s: float
    pose: Pose
    bound: Bound
    types: tuple[str, ...]
    changed_cells: int


@dataclass(frozen=True)
class Progress:
    """A periodic update while driving."""

    t_s: float
    pose: Pose
    distance_m: float
    to_goal_m: float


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
        if trajectory:
            out["trajectory"] = self.trajectory.tolist()
            out["plans"] = [p.tolist() for p in self.plans]
        return out


@dataclass(frozen=True)
class Ended:
    """The mission ended; ``report`` says how, ``costmap`` is the costmap at the end (what the
    robot believed last: for pictures)."""

    report: MissionReport
    costmap: ScenarioCostmap | None = None


Event = Planned | Measured | Bounded | Progress | Ended

_STALL_S = 1.5  # s commanded forward at a fifth of the speed or less, touching a lethal obstacle: held
_BACK_OFF_S = 1.0  # s of reversing
_BACK_OFF_MPS = 0.3
_MAX_BACK_OFFS = 5  # in one place: the count starts again _BACK_OFF_PLACE_M away
_BACK_OFF_PLACE_M = 5.0

METERS = ("proprioception", "perfect")
"""The meters a mission can use (:attr:`MissionConfig.meter`)."""


# -- the loop ----------------------------------------------------------------------------------

def _resolve_scenario(s: str | Scenario) -> Scenario:
    return s if isinstance(s, Scenario) else load_scenario(s)


def _streams(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator, int]:
    truth, draws, redraws, sim = np.random.SeedSequence(int(seed)).spawn(4)
    return (np.random.default_rng(truth), np.random.default_rng(draws), np.random.default_rng(redraws),
            int(sim.generate_state(1)[0]))


class _BackOffs:
    """The back-offs of a mission, counted by place: at most :data:`_MAX_BACK_OFFS` in a row
    within :data:`_BACK_OFF_PLACE_M` (m) of each other. A mission across a farm may be held in many
    places; held over and over in one, it ends as stuck."""

    def __init__(self) -> None:
        self.count = 0  # in the current place
        self.at = (math.inf, math.inf)  # where the last one began

    def _new_place(self, x: float, y: float) -> bool:
        return math.hypot(x - self.at[0], y - self.at[1]) > _BACK_OFF_PLACE_M

    def may(self, x: float, y: float) -> bool:
        """Whether a robot held at ``(x, y)`` (m) may back off."""
        return self.count < _MAX_BACK_OFFS or self._new_place(x, y)

    def start(self, x: float, y: float) -> None:
        """Count a back-off beginning at ``(x, y)`` (m)."""
        if self._new_place(x, y):
            self.count = 0
        self.count += 1
        self.at = (x, y)


def _solids_near(scenario: Scenario, cm: ScenarioCostmap, pose: Pose, reach_m: float,
                 spare: tuple[tuple[float, float], float] | None = None) -> list[int]:
    """Indices of the obstacles planned lethal within ``reach_m`` (m) of the robot's centre;
    with ``spare = (point, radius_m)``, not those that, grown by ``radius_m``, would cover the
    point's cell (the goal: grown over, it could not be reached)."""
    import shapely

    from ..geometry.polygons import polygons_of_vertices

    lethal = np.nonzero(cm.obstacle_costs >= LETHAL)[0]
    if not lethal.size:
        return []
    polys = polygons_of_vertices([scenario.obstacles[int(j)].vertices for j in lethal])
    near = shapely.distance(polys, shapely.Point(pose.x, pose.y)) <= reach_m
    if spare is not None:
        (px, py), radius = spare
        # the point's cell centre lies within half a cell's diagonal of it
        near &= shapely.distance(polys, shapely.Point(px, py)) > radius + cm.field.resolution / math.sqrt(2.0)
    return [int(j) for j in lethal[near]]


def _turn_held(stall: deque[tuple[float, float, float, float, float, float]], pose: Pose) -> bool:
    """Whether the robot was told to turn on the spot throughout ``stall`` (entries ``t, x, y, v,
    yaw, omega``) and turned by less than a fifth of that: a box corner held by a solid (the
    kinematic simulator refuses a turn that presses into one)."""
    t0, x0, y0, _, yaw0, w0 = stall[0]
    if not all(abs(e[3]) < 0.1 and abs(e[5]) >= 0.1 for e in stall):
        return False
    turned = abs(math.remainder(pose.yaw - yaw0, math.tau))
    return turned < 0.2 * (stall[-1][0] - t0) * abs(w0) and math.hypot(pose.x - x0, pose.y - y0) < 0.05


def _nearest_free(cm: ScenarioCostmap, x: float, y: float, reach_m: float = 1.5,
                  goal: tuple[float, float] | None = None) -> tuple[float, float] | None:
    """The centre of the passable cell nearest to ``(x, y)`` within ``reach_m`` (m), or None.

    A cell in a pocket is passed over: one whose passable area, within ``reach_m`` + 2 m, neither
    reaches that window's edge (where it is not the grid's) nor holds ``goal``. The planners move
    8-connected without cutting corners, so the cells connect as 4-neighbours. A solid grown by
    the box's circumradius can close such a pocket round a robot it held. Only when every cell
    within reach is in a pocket is the nearest of those returned.
    """
    f = cm.field
    r0, c0 = f.world_to_cell(x, y)
    k = int(math.ceil(reach_m / f.resolution))
    w = k + int(math.ceil(2.0 / f.resolution))
    rows, cols = f.shape
    ra, rb, ca, cb = max(0, r0 - w), min(rows, r0 + w + 1), max(0, c0 - w), min(cols, c0 + w + 1)
    if ra >= rb or ca >= cb:  # far off the grid
        return None
    free = f.costs[ra:rb, ca:cb] < LETHAL
    rr, cc = np.mgrid[ra:rb, ca:cb]
    near = free & (np.abs(rr - r0) <= k) & (np.abs(cc - c0) <= k)
    if not near.any():
        return None
    out = np.zeros_like(free)  # the free cells joined to the window's open edges or the goal
    if ra > 0:
        out[0] = free[0]
    if rb < rows:
        out[-1] |= free[-1]
    if ca > 0:
        out[:, 0] |= free[:, 0]
    if cb < cols:
        out[:, -1] |= free[:, -1]
    if goal is not None:
        gr, gc = f.world_to_cell(*goal)
        if ra <= gr < rb and ca <= gc < cb:
            out[gr - ra, gc - ca] = free[gr - ra, gc - ca]
    while True:  # grown 4-connected within the free cells (a few window widths at most)
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        grown &= free
        if np.array_equal(grown, out):
            break
        out = grown
    pts = f.cell_centers(rr[near], cc[near])
    d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
    d[d > reach_m] = np.inf
    if not np.isfinite(d).any():
        return None
    d_open = np.where(out[near], d, np.inf)
    j = int(np.argmin(d_open)) if np.isfinite(d_open).any() else int(np.argmin(d))
    return (float(pts[j, 0]), float(pts[j, 1]))


def _plan(planner: Any, name: str, cm: ScenarioCostmap, pose: Pose, goal: tuple[float, float]
          ) -> tuple[PlanResult, np.ndarray]:
    """Plan from ``pose`` to ``goal``; the path to follow starts at the robot and ends exactly at
    the goal. A robot on a cell that became lethal (it measured the obstacle it touches as
    solid) plans from the nearest passable cell and drives there first."""
    res = checked_plan_result(planner.plan(cm.field, pose.xy, goal), name)
    prefix = None
    if res.status is PlanStatus.INVALID_START:
        near = _nearest_free(cm, pose.x, pose.y, goal=goal)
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


def _logged(history: dict[str, list[tuple[float, float, float]]], before: BeliefDB, after: BeliefDB, t_s: float,
            always: tuple[str, ...]) -> BeliefDB:
    """Append ``(t_s, mean, std)`` to the history of every type whose belief moved (a learner may
    move types besides the one felt), and of those in ``always``; returns ``after``."""
    for t, h in history.items():
        if t in after and (t in always or t not in before or after[t] != before[t]):
            h.append((t_s, after[t].mean, after[t].std))
    return after


_PROBE_CELLS = 250_000
"""The value-of-information routes (:func:`_route_probe`) are planned on at most this many cells."""


def _route_probe(scenario: Scenario, costs: np.ndarray) -> Callable[[np.ndarray], float]:
    """``route_cost(costs)`` for a learner's ``consider``: A*'s route cost from the start to the
    goal on the scenario's costmap with those obstacle costs. A map of more cells than
    ``_PROBE_CELLS`` is weighed on coarser cells (700 x 700 m at 0.1 m: 1.4 m cells), which is
    enough to tell whether a type lies across the way, at a small cost in start-up."""
    built: list[tuple[ScenarioCostmap, Any]] = []  # on the first call: a learner may not ask

    def route_cost(c: np.ndarray) -> float:
        if not built:
            rows, cols = scenario.grid_shape
            sc = scenario
            if rows * cols > _PROBE_CELLS:
                # coarser cells, and obstacles grown by half a cell's diagonal more, so that a
                # trunk smaller than a cell still covers one (and no gap opens that is not there)
                cell = scenario.resolution * math.sqrt(rows * cols / _PROBE_CELLS)
                sc = dataclasses.replace(scenario, resolution=cell,
                                         footprint_radius=scenario.footprint_radius + cell / math.sqrt(2.0))
            built.append((costmap_for(sc, costs), make_planner("astar")))
        cm, planner = built[0]
        cm.update(c)
        f = cm.field
        ends = []
        for x, y in (scenario.start.xy, scenario.goal.xy):  # an end on a lethal cell: the nearest passable one
            r, k = f.world_to_cell(x, y)
            ok = f.in_bounds(r, k) and f.costs[r, k] < LETHAL
            ends.append((x, y) if ok else _nearest_free(cm, x, y, max(1.5, 2.0 * f.resolution)))
        if ends[0] is None or ends[1] is None:
            return math.inf
        res = checked_plan_result(planner.plan(f, ends[0], ends[1]), "astar")
        return float(res.cost) if res.ok else math.inf

    return route_cost


def iter_mission(config: MissionConfig) -> Iterator[Event]:
    """Run a mission, yielding its events; the last is :class:`Ended`.

    Raises
    ------
    VegplanError
        For an unknown scenario, planner, simulator or baseline, or bad options (before the
        robot moves).
    """
    wall0 = time.perf_counter()
    scenario = _resolve_scenario(config.scenario)
    baseline = get_baseline(config.baseline)
    beliefs = scenario.prior_beliefs()
    if config.beliefs is not None:
        warn_unknown_types(config.beliefs, scenario.types, "mission beliefs")
        beliefs = beliefs.merged(config.beliefs)
    rng_truth, rng_draw, rng_redraw, sim_seed = _streams(config.seed)
    world = SimWorld.draw(scenario, rng_truth)
    types = scenario.obstacle_types()
    learner = make_learner(config.learner, **dict(config.learner_options)) if baseline.learns else None
    if learner is not None:
        lstate = learner.start(beliefs, types, rng_draw)
        costs = np.asarray(learner.planned_costs(lstate), dtype=float)
        current = learner.beliefs(lstate)
    else:  # a baseline: what it believes at the start, never updated
        drawn = InstanceCosts.draw(beliefs, types, rng_draw)
        costs = baseline.initial(drawn, world)
        current = drawn.beliefs
    consider = getattr(learner, "consider", None)
    if learner is not None and consider is not None:  # the learner weighs what trying a type would gain
        lstate = consider(lstate, _route_probe(scenario, costs))
        costs = np.asarray(learner.planned_costs(lstate), dtype=float)
    cm = costmap_for(scenario, costs)
    planner = make_planner(config.planner, **dict(config.planner_options))
    warm_up(planner)
    sim = make_simulator(config.simulator, **dict(config.simulator_options))
    from ..geometry.contact import LazyContactSensor  # FCL: built only for a simulator that does not sense contact

    sensor = LazyContactSensor(lambda: [o.vertices for o in scenario.obstacles], broad_phase="fcl")
    # a blockage is blamed on what the robot believes costliest: the costmap's current instance costs
    meter_opts = {**(dict(learner.meter_options) if learner is not None else {}), **dict(config.meter_options)}
    meter: SlowdownMeter | PerfectMeter
    if config.meter == "perfect":
        meter = PerfectMeter(world.true_slowdowns, min_std=meter_opts.get("min_std", 0.02))  # knows, needs no rules
    else:
        meter = SlowdownMeter(**{"blame": cm.obstacle_cost, "kind": types.__getitem__, **meter_opts})
    follower = PurePursuit(speed_mps=config.speed_mps)
    goal = scenario.goal.xy
    history = {t: [(0.0, b.mean, b.std)] for t, b in current.items() if t in scenario.types}
    plan_times: list[float] = []
    plan_exp: list[int] = []
    plan_repaired: list[bool | None] = []
    plans: list[np.ndarray] = []
    measurements: list[dict[str, Any]] = []
    bounds: list[dict[str, Any]] = []
    traj: list[tuple[float, float, float, float, float, float]] = []
    distance = 0.0
    end: MissionEnd | None = None

    def replan(pose: Pose, t_s: float, reason: str) -> Planned:
        res, path = _plan(planner, config.planner, cm, pose, goal)
        plan_times.append(res.time_s)
        plan_exp.append(int(res.expansions))
        rep = res.extras.get("repaired") if isinstance(res.extras, Mapping) else None
        plan_repaired.append(None if rep is None else bool(rep))
        if res.ok:
            plans.append(path)
            follower.set_path(path)
        return Planned(t_s, pose, res, reason, path if res.ok else None, cm.field)

    try:
        obs: Proprioception = sim.reset(world, scenario.start, seed=sim_seed)
        traj.append((obs.t_s, obs.pose.x, obs.pose.y, obs.pose.yaw, 0.0, 0.0))
        ev = replan(obs.pose, obs.t_s, "start")
        yield ev
        if not ev.result.ok:
            end = MissionEnd.NO_PATH
        next_progress = config.progress_every_s
        anchor = (obs.t_s, obs.pose.x, obs.pose.y)  # for the stuck test
        stall: deque[tuple[float, float, float, float, float, float]] = deque()  # t, x, y, v, yaw, omega
        backing, prev_backing = 0.0, 0.0
        backoffs = _BackOffs()
        grown: set[int] = set()  # solids planned grown by the box's circumradius since they held it
        while end is None:
            if math.hypot(obs.pose.x - goal[0], obs.pose.y - goal[1]) <= config.goal_tolerance_m:
                end = MissionEnd.GOAL
                break
            if obs.t_s >= config.time_limit_s:
                end = MissionEnd.TIME_LIMIT
                break
            if backing > 0.0:  # backing off a solid it is held by, straight back
                cmd = Command(-_BACK_OFF_MPS, 0.0)
                backing -= config.control_dt_s
            else:
                cmd = follower.command(obs.pose) if not follower.done else Command(0.0, 0.0)
            prev = obs
            obs = sim.step(cmd, config.control_dt_s)
            distance += math.hypot(obs.pose.x - prev.pose.x, obs.pose.y - prev.pose.y)
            traj.append((obs.t_s, obs.pose.x, obs.pose.y, obs.pose.yaw, obs.commanded_mps, obs.achieved_mps))
            if math.hypot(obs.pose.x - anchor[1], obs.pose.y - anchor[2]) >= 0.25:
                anchor = (obs.t_s, obs.pose.x, obs.pose.y)
            elif obs.t_s - anchor[0] >= config.stuck_after_s:
                end = MissionEnd.STUCK
                break
            overlaps = obs.overlaps if obs.overlaps is not None else sensor.overlaps(obs.pose)
            m = meter.feed(obs, overlaps)
            # held by an obstacle planned lethal (the disk raster lets the box's corners graze
            # it), driving on or turning on the spot: back off for a second and replan from
            # there, a few times at most
            stall.append((obs.t_s, obs.pose.x, obs.pose.y, cmd.v_mps, obs.pose.yaw, cmd.omega_radps))
            while stall and stall[0][0] < obs.t_s - _STALL_S - 1e-6:
                stall.popleft()
            # (the cheap and rarely true tests first: this runs at every control step)
            if backing <= 0.0 and m is None and backoffs.may(obs.pose.x, obs.pose.y) \
                    and any(cm.obstacle_cost(j) >= LETHAL for j, a in overlaps.items() if a > 0.0) \
                    and obs.t_s - stall[0][0] >= _STALL_S - 1e-9 \
                    and (math.hypot(obs.pose.x - stall[0][1], obs.pose.y - stall[0][2]) < 0.2 * _STALL_S * stall[0][3]
                         and all(e[3] >= 0.1 for e in stall) or _turn_held(stall, obs.pose)):
                backing = _BACK_OFF_S
                backoffs.start(obs.pose.x, obs.pose.y)
                stall.clear()
                # the disk raster let the path pass the solid closer than the box can turn: from
                # now on the solids it could turn into are planned grown by the box's circumradius,
                # so the replan after the back-off goes round them (otherwise it is the same path,
                # into the same trunk)
                reach = max(scenario.footprint_radius, sensor.footprint.circumradius)
                held = [j for j in _solids_near(scenario, cm, obs.pose, reach + 0.2, spare=(goal, reach))
                        if j not in grown]
                if held:
                    grown.update(held)
                    cm.grow(held, reach)
            elif backing <= 0.0 < prev_backing:
                ev = replan(obs.pose, obs.t_s, "backed off")
                yield ev
                if not ev.result.ok:
                    end = MissionEnd.NO_PATH
                    break
            prev_backing = backing
            why: str | None = None  # a replan the evidence calls for
            if isinstance(m, Bound):
                btypes = tuple(types[j] for j in m.obstacles)
                changed_cells = 0
                if learner is not None:
                    lstate, changed, _ = learner.observe(lstate, BoundEvidence(m.obstacles, m.cost, m.cost_std),
                                                         rng_redraw)
                    if len(changed):
                        changed_cells = len(cm.update(learner.planned_costs(lstate), changed))
                    current = _logged(history, current, learner.beliefs(lstate), obs.t_s, ())
                bounds.append({"obstacles": list(m.obstacles), "types": list(btypes), "t_s": obs.t_s,
                               "bound_slowdown": m.slowdown, "std": m.std, "samples": m.samples,
                               "true_slowdowns": [float(world.true_slowdowns[j]) for j in m.obstacles],
                               "changed_cells": changed_cells})
                yield Bounded(obs.t_s, obs.pose, m, btypes, changed_cells)
                why = "bound" if changed_cells else None
            elif m is not None:
                tname = types[m.obstacle]
                truth = float(world.true_slowdowns[m.obstacle])
                before = current[tname]  # a baseline that does not learn keeps its beliefs
                changed_cells = 0
                info: Mapping[str, Any] = {}
                if learner is not None:
                    lstate, changed, info = learner.observe(
                        lstate, PointEvidence(m.obstacle, m.cost, m.cost_std, m.blocked, m.samples, m.refined),
                        rng_redraw)
                    current = _logged(history, current, learner.beliefs(lstate), obs.t_s, (tname,))
                    changed_cells = len(cm.update(learner.planned_costs(lstate), changed))
                after = current[tname]
                record = {
                    "obstacle": m.obstacle, "id": scenario.obstacles[m.obstacle].id, "type": tname,
                    "t_s": obs.t_s, "true_slowdown": truth,
                    "measured_slowdown": m.slowdown, "std": m.std, "samples": m.samples, "blocked": m.blocked,
                    "belief_before": {"mean": before.mean, "std": before.std},
                    "belief_after": {"mean": after.mean, "std": after.std},
                    "changed_cells": changed_cells,
                }
                if m.refined:
                    record["refined"] = True
                record.update(info)  # e.g. whether the learner gated it as an outlier
                measurements.append(record)
                yield Measured(obs.t_s, obs.pose, m, tname, truth, before, after, changed_cells)
                why = "measurement" if changed_cells else None
            if why is not None:  # the evidence changed the costmap: plan again from here
                ev = replan(obs.pose, obs.t_s, why)
                yield ev
                if not ev.result.ok:
                    end = MissionEnd.NO_PATH
                    break
            if obs.t_s >= next_progress:
                next_progress += config.progress_every_s
                yield Progress(obs.t_s, obs.pose, distance, math.hypot(obs.pose.x - goal[0], obs.pose.y - goal[1]))
    finally:
        sim.close()
    report = MissionReport(
        scenario=scenario.name, planner=config.planner, simulator=config.simulator, baseline=config.baseline,
        seed=int(config.seed), reached=end is MissionEnd.GOAL, end=end, time_driven_s=float(obs.t_s),
        distance_m=distance, replans=max(0, len(plan_times) - 1), plan_times_s=tuple(plan_times),
        plan_expansions=tuple(plan_exp), measurements=tuple(measurements), beliefs=current,
        belief_history=history,
        true_costs={n: LETHAL * t.true_slowdown_mean for n, t in scenario.types.items()},
        trajectory=np.array(traj, dtype=float).reshape(-1, 6), plans=tuple(plans),
        wall_s=time.perf_counter() - wall0, learner=config.learner if learner is not None else "",
        bounds=tuple(bounds), plan_repaired=tuple(plan_repaired))
    yield Ended(report, cm)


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
