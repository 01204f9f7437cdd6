"""The OMPL side of the plugin: runs inside a solve process (see ``_worker.py``).

This is the only module of vegplan that imports ``ompl``. OMPL's camelCase stays in here.
Importing it touches none of OMPL's random numbers, so a zygote process may import it once and
fork a child per solve that seeds OMPL first thing.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from vegplan.plugins.ompl_rrtstar.kernels import INF, segment_integral


def quiet() -> None:
    """Silence OMPL's console log (it writes on C-level stdout)."""
    ou.setLogLevel(ou.LOG_NONE)


def solve(problem: dict[str, Any], m: np.ndarray, world: Any = None,
          orphaned: Callable[[], bool] | None = None) -> dict[str, Any]:
    """Solve one planning problem; call it in a process whose OMPL random state is untouched.

    Parameters
    ----------
    problem : dict
        Grid geometry (``res`` m, ``origin`` m, ``bounds`` m), ``start``/``goal`` poses (m, rad;
        yaws in [-pi, pi]), ``goal_has_yaw`` and the planner ``options``.
    m : numpy.ndarray
        The field's time multipliers ``(rows, cols)`` (``inf`` lethal).
    world : vegplan.geometry.CollisionWorld, optional
        The lethal polygons (SE2 only); ``None``: the raster alone decides validity.
    orphaned : callable, optional
        Polled during the solve; returning True stops it (the requesting process is gone).
    """
    opts = problem["options"]
    quiet()
    if opts["seed"] is not None:
        ou.RNG.setSeed(int(opts["seed"]))  # first OMPL randomness in this process
    res = float(problem["res"])
    ox, oy = problem["origin"]
    xmin, ymin, xmax, ymax = problem["bounds"]
    se2 = opts["space"] == "se2"
    nr, nc = m.shape

    if not se2:
        world = None

    def xy_free(x: float, y: float) -> bool:
        c = int(math.floor((x - ox) / res))
        r = int(math.floor((y - oy) / res))
        return 0 <= r < nr and 0 <= c < nc and bool(m[r, c] != INF)

    def pose_free(x: float, y: float, yaw: float) -> bool:
        # a Python bool, never numpy's: the wheel's BIT* refuses numpy.False_ from a validity
        # checker with std::bad_cast (RRT* happens to accept it)
        return xy_free(x, y) and (world is None or not bool(world.overlapping(x, y, yaw)))

    if se2:
        space = ob.SE2StateSpace()

        def get(s):
            return s.getX(), s.getY(), s.getYaw()

        def put(s, x, y, yaw):
            s.setX(x)
            s.setY(y)
            s.setYaw(yaw)
    else:
        space = ob.RealVectorStateSpace(2)

        def get(s):
            return s[0], s[1], 0.0

        def put(s, x, y, yaw):
            s[0] = x
            s[1] = y
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, xmin)
    bounds.setHigh(0, xmax)
    bounds.setLow(1, ymin)
    bounds.setHigh(1, ymax)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: pose_free(*get(s)))
    step = min(res, 0.2)

    class MotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):
            x0, y0, a0 = get(s1)
            x1, y1, a1 = get(s2)
            if segment_integral(m, res, ox, oy, x0, y0, x1, y1) == INF:
                return False
            if world is not None:
                n = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / step)))
                da = math.remainder(a1 - a0, 2 * math.pi)
                for i in range(1, n + 1):
                    t = i / n
                    if world.overlapping(x0 + t * (x1 - x0), y0 + t * (y1 - y0), a0 + t * da):
                        return False
            return True

    validator = MotionValidator(si)
    si.setMotionValidator(validator)
    si.setup()

    calls = [0]

    class Objective(ob.OptimizationObjective):
        """Line integral of the time multiplier (s at 1 m/s): vegplan's cost model."""

        def stateCost(self, s):
            x, y, _ = get(s)
            c = int(math.floor((x - ox) / res))
            r = int(math.floor((y - oy) / res))
            return ob.Cost(float(m[r, c]) if 0 <= r < nr and 0 <= c < nc else INF)

        def motionCost(self, s1, s2):
            calls[0] += 1
            x0, y0, _ = get(s1)
            x1, y1, _ = get(s2)
            return ob.Cost(segment_integral(m, res, ox, oy, x0, y0, x1, y1))

        def motionCostHeuristic(self, s1, s2):
            x0, y0, _ = get(s1)
            x1, y1, _ = get(s2)
            return ob.Cost(math.hypot(x1 - x0, y1 - y0))  # admissible: every multiplier >= 1

    objective = Objective(si)
    gx, gy, gyaw = problem["goal"]
    tol = float(opts["goal_tolerance"])
    goal_yaw_free = se2 and not problem["goal_has_yaw"]
    yaws = [i * 2 * math.pi / 16 - math.pi for i in range(16)]
    bad = _invalid_end(problem, se2, goal_yaw_free, yaws, pose_free)
    if bad is not None:
        return {"invalid": bad}
    sx, sy, syaw = problem["start"]

    class Goal(ob.GoalSampleableRegion):
        """Within ``tol`` metres of the goal position; any heading unless the goal gave one."""

        def __init__(self, si_):
            super().__init__(si_)
            self.setThreshold(tol)
            self.k = 0

        def distanceGoal(self, s):
            x, y, a = get(s)
            d = math.hypot(x - gx, y - gy)
            if se2 and not goal_yaw_free:
                d += abs(math.remainder(a - gyaw, 2 * math.pi))
            return d

        def sampleGoal(self, s):
            # deterministic cycle over headings that are free at the goal
            for _ in range(len(yaws)):
                a = gyaw if (se2 and not goal_yaw_free) else yaws[self.k % len(yaws)]
                self.k += 1
                if pose_free(gx, gy, a):
                    break
            put(s, gx, gy, a)

        def maxSampleCount(self):
            # BIT* draws this many goal states up front: one per heading it may use
            return len(yaws) if goal_yaw_free else 1

    goal = Goal(si)
    start = space.allocState()
    put(start, sx, sy, syaw)
    pdef = ob.ProblemDefinition(si)
    pdef.addStartState(start)
    pdef.setGoal(goal)
    pdef.setOptimizationObjective(objective)

    planner = _make_planner(si, pdef, opts)
    stopper = _Stopper(planner, opts["iterations"], float(opts["time_limit"]), orphaned)
    planner.solve(ob.PlannerTerminationCondition(stopper))
    solve_time = time.perf_counter() - stopper.t0
    out: dict[str, Any] = {"progress": stopper.progress, "motion_cost_calls": calls[0], "solve_time_s": solve_time,
                           "memory_mb": _peak_rss_mb(),
                           "iterations": stopper.it - 1, "first_solution_s": stopper.first,
                           "stopped_by": stopper.stopped_by, "algorithm": opts["algorithm"]}
    if not pdef.hasExactSolution():
        return out
    path = pdef.getSolutionPath()
    out["ompl_status"] = "exact"
    pts = _points(path, get)
    if opts["simplify"]:
        simplified = og.PathGeometric(path)
        og.PathSimplifier(si, goal, objective).simplify(simplified, 1.0)
        spts = _points(simplified, get)
        out["simplified"] = _cost(m, res, ox, oy, spts) < _cost(m, res, ox, oy, pts)
        if out["simplified"]:
            pts = spts
    _end_at_goal(pts, (gx, gy), m, (res, ox, oy), world, step)
    out["path"] = [(p[0], p[1]) for p in pts]
    out["poses"] = [tuple(p) for p in pts]
    return out


def _invalid_end(problem: dict[str, Any], se2: bool, goal_yaw_free: bool, yaws: list[float],
                 pose_free: Callable[[float, float, float], bool]) -> str | None:
    """``"start"`` or ``"goal"`` when that end is not a free pose (a goal without a heading: free
    at one of ``yaws`` at least), else ``None``."""
    gx, gy, gyaw = problem["goal"]
    if not pose_free(*problem["start"]):
        return "start"
    if se2 and not goal_yaw_free and not pose_free(gx, gy, gyaw):
        return "goal"
    if goal_yaw_free and not any(pose_free(gx, gy, a) for a in yaws):
        return "goal"
    if not se2 and not pose_free(gx, gy, 0.0):
        return "goal"
    return None


def _make_planner(si: Any, pdef: Any, opts: dict[str, Any]) -> Any:
    """The OMPL planner ``opts["algorithm"]`` with its range and goal bias, set up on ``pdef``."""
    planner = getattr(og, opts["algorithm"])(si)
    if opts["range"] is not None and hasattr(planner, "setRange"):
        planner.setRange(float(opts["range"]))
    if hasattr(planner, "setGoalBias"):
        planner.setGoalBias(float(opts["goal_bias"]))
    planner.setProblemDefinition(pdef)
    planner.setup()
    return planner


class _Stopper:
    """The solve's termination condition (called by OMPL once per iteration): records the best
    cost's progress and stops at the iteration budget, the time limit, or when orphaned."""

    def __init__(self, planner: Any, limit_iter: int | None, time_limit: float,
                 orphaned: Callable[[], bool] | None) -> None:
        self.planner, self.limit_iter, self.time_limit, self.orphaned = planner, limit_iter, time_limit, orphaned
        self.progress: list[tuple[float, int, float]] = []
        self.it = 0
        self.best = INF
        self.stopped_by: str | None = None
        self.first: float | None = None
        self.t0 = time.perf_counter()

    def _record(self) -> None:
        best = self.planner.bestCost().value()
        if best < self.best:
            self.best = best
            el = time.perf_counter() - self.t0
            if self.first is None:
                self.first = el
            self.progress.append((el, self.it, best))

    def __call__(self) -> bool:
        self.it += 1
        it = self.it
        if it % 16 == 0 or it < 16:
            self._record()
        if self.limit_iter is not None and it > self.limit_iter:
            self.stopped_by = "iterations"
            return True
        if time.perf_counter() - self.t0 >= self.time_limit:
            self.stopped_by = "time"
            return True
        if self.orphaned is not None and it % 64 == 0 and self.orphaned():
            self.stopped_by = "orphaned"
            return True
        return False


def _end_at_goal(pts: list[tuple[float, float, float]], goal: tuple[float, float], m: np.ndarray,
                 grid: tuple[float, float, float], world: Any, step: float) -> None:
    """Append the goal point to ``pts`` when the path ends elsewhere and the last straight step
    there is valid (finite cost; no collision at the poses ``step`` m apart along it)."""
    gx, gy = goal
    res, ox, oy = grid
    ax, ay, aa = pts[-1]
    if (ax, ay) == (gx, gy) or segment_integral(m, res, ox, oy, ax, ay, gx, gy) == INF:
        return
    n = max(2, int(math.hypot(gx - ax, gy - ay) / step) + 1)
    if world is None or all(not world.overlapping(ax + t * (gx - ax), ay + t * (gy - ay), aa)
                            for t in np.linspace(0, 1, n)):
        pts.append((gx, gy, aa))


def _peak_rss_mb() -> float:
    """Peak resident memory (MB) of this process, the solve's child (``ru_maxrss``: KiB on Linux,
    bytes on macOS); NaN where ``resource`` is missing."""
    try:
        import resource
        import sys
    except ImportError:  # pragma: no cover - Windows
        return math.nan
    rss = float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return rss / 2**20 if sys.platform == "darwin" else rss / 1024.0


def _points(path, get) -> list[tuple[float, float, float]]:
    return [get(path.getState(i)) for i in range(path.getStateCount())]


def _cost(m, res, ox, oy, pts) -> float:
    total = 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        total += segment_integral(m, res, ox, oy, a[0], a[1], b[0], b[1])
    return total


def build_world(polygons: list[np.ndarray]) -> Any:
    """The FCL collision world of ``polygons`` (``(K, 2)`` vertices in m each), or ``None``."""
    if not polygons:
        return None
    from shapely.geometry import Polygon

    from vegplan.geometry import CollisionWorld

    return CollisionWorld([Polygon(p) for p in polygons])
