"""OMPL's cost-aware sampling planners on vegplan's cost model.

The space: SE2 (default; the Husky footprint is an oriented box) or R^2 (a point). A state is
valid when its cell is not lethal and, in SE2 on a field that carries polygons, when the FCL
footprint overlaps no lethal polygon (``vegplan.geometry``). A motion is valid when its line
integral over the field is finite (no lethal cell crossed, no lethal corner cut) and, in SE2 with
polygons, the footprint is collision-free at poses every ``min(resolution, 0.2)`` m along it.

The objective minimised is the line integral of the time multiplier (``motionCost``, a numba
kernel with the semantics of :meth:`GridCostField.segment_cost`), with the Euclidean distance as
the admissible ``motionCostHeuristic`` (every multiplier is >= 1) and the cell's multiplier as
``stateCost`` (which BIT* calls). The result's cost is re-evaluated by ``field.path_cost``.

Seeding: OMPL's ``RNG.setSeed`` takes effect only before any other OMPL randomness in a process.
So every solve runs in a fresh child process, seeded first thing: each planner keeps a small
long-lived *zygote* process (``_worker.py``) that has imported ``ompl`` and the kernels and holds
the FCL worlds of the lethal polygon sets, and forks one child per solve, so that a replan pays a
few milliseconds of process overhead rather than tens. The planner's own process never touches
OMPL. With ``seed`` and an ``iterations`` limit two runs give the same path, in one process or
across processes: with ``iterations`` and no ``time_limit`` the iteration budget alone stops the
solve (a solve cut short by a time limit is not reproducible). Call :meth:`OMPLRRTStarPlanner.close` (or drop the planner) to end the zygote; it
also ends when the planner's process does.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import threading
import time
import weakref
from typing import Any, Sequence

import numpy as np

from vegplan.costs import GridCostField
from vegplan.errors import PlannerOptionError
from vegplan.plugins.planner import polyline_length, resolve_endpoints
from vegplan.types import PlanResult, PlanStatus, Pose, as_pose
from vegplan.specs import check_seed, check_time_limit, parse_bool

from . import ALGORITHMS, MAX_ITERATIONS  # the plugin's option table declares them
from ._worker import WorkerDied, WorkerTimeout, Zygote, fork_available

__all__ = ["OMPLRRTStarPlanner", "ALGORITHMS", "GoalToleranceError", "WorkerDied", "WorkerTimeout"]

log = logging.getLogger(__name__)


_TWO_PI = 2.0 * math.pi


class GoalToleranceError(PlannerOptionError, ValueError):
    """``goal_tolerance`` exceeds what the field allows (its diagonal, m)."""


def _wrap_angle(yaw: float) -> float:
    """``yaw`` (rad) wrapped into [-pi, pi], as OMPL's SE2 space bounds it."""
    return math.remainder(yaw, _TWO_PI)


class OMPLRRTStarPlanner:
    """RRT* (or Informed RRT*, BIT*) from OMPL, minimising vegplan's motion cost.

    Parameters
    ----------
    time_limit : float, optional
        Seconds of planning (> 0, finite). Default: 1.0 without ``iterations``; with
        ``iterations``, none (the iteration budget alone stops the solve, so that ``seed`` and
        ``iterations`` reproduce the path on a machine of any speed or load).
    iterations : int, optional
        Stop after this many planner iterations (deterministic with ``seed``).
    range : float, optional
        Longest motion added to the tree (m); OMPL's default (a fraction of the space) if omitted.
    goal_bias : float
        Probability of sampling the goal, in [0, 1]; default 0.05.
    goal_tolerance : float, optional
        Distance (m) within which the goal is reached; default half a cell. A positive finite
        number, at most the field's diagonal (checked by :meth:`plan`, which raises
        :class:`GoalToleranceError`). The returned path ends exactly at the goal when the last
        straight step to it is valid; a result is ``exact`` only if its path ends within
        ``goal_tolerance`` of the goal (plus the heading error in rad, for a goal with a heading).
    seed : int, optional
        OMPL's random seed, in ``[0, 2**64)`` (OMPL treats 0 as 1). ``None``: OMPL seeds itself
        (not reproducible).
    simplify : bool
        Run OMPL's path simplifier on the solution, keeping it only if it is cheaper in vegplan's
        cost model (default False).
    space : {"se2", "r2"}
        Plan oriented poses with the Husky footprint, or points.
    algorithm : {"RRTstar", "InformedRRTstar", "SORRTstar", "BITstar"}

    Notes
    -----
    ``extras``: ``progress`` (list of ``(time_s, iteration, best cost)`` as the best solution
    improved, OMPL's cost, which is vegplan's model), ``first_solution_s``, ``iterations``,
    ``motion_cost_calls``, ``solve_time_s`` (OMPL's ``solve``, what ``time_limit`` bounds),
    ``setup_time_s`` (the rest of the result's ``time_s``: checking the endpoints, handing the
    field to the worker, building the space and the planner, reading the path back),
    ``memory_mb`` (peak resident memory of the solve's process, MB), ``poses`` (``(N, 3)`` x, y, yaw of the path's states),
    ``simplified``, ``stopped_by`` (``"iterations"`` or ``"time"``; ``None`` when the planner
    returned by itself) and ``collision_world`` (SE2 with lethal polygons: ``"built"`` when this
    solve built the FCL world of the lethal polygons, ``"cached"`` when it reused one; else
    ``None``) and ``multipliers_copied`` (what reached the worker's shared copy of the field:
    ``"none"``, the ``"cells"`` changed since the last solve, or the ``"full"`` grid).
    ``expansions`` counts planner iterations. An iteration limit that ends with
    no solution gives ``no_path``; a time limit, ``timeout`` (a sampling planner proves nothing).
    Start and goal yaws (rad) outside [-pi, pi] are wrapped into it.
    Informed RRT* samples by rejection here (the wheel does not bind a cost-to-go heuristic for
    a Python objective), so it informs less than with OMPL's path-length objective.

    Examples
    --------
    >>> import numpy as np
    >>> from vegplan import GridCostField
    >>> f = GridCostField(np.zeros((20, 20)), 0.5)
    >>> r = OMPLRRTStarPlanner(iterations=300, seed=1, space="r2").plan(f, (0.5, 0.5), (9.5, 9.5))
    >>> r.status.value, round(r.cost / r.length, 6)
    ('exact', 1.0)
    """

    name = "ompl_rrtstar"

    def __init__(self, time_limit: float | None = None, iterations: int | None = None, range: float | None = None,
                 goal_bias: float = 0.05, goal_tolerance: float | None = None, seed: int | None = None,
                 simplify: bool = False, space: str = "se2", algorithm: str = "RRTstar") -> None:
        if time_limit is not None:
            time_limit = check_time_limit(time_limit)  # the rule every planner's time_limit follows
        if iterations is not None and (isinstance(iterations, bool) or not isinstance(iterations, int)
                                       or not 1 <= iterations <= MAX_ITERATIONS):
            raise ValueError(f"iterations must be an integer in [1, {MAX_ITERATIONS:g}], got {iterations!r}")
        if range is not None and not (isinstance(range, (int, float)) and math.isfinite(range) and range > 0):
            raise ValueError(f"range must be a positive number of metres, got {range!r}")
        if not (isinstance(goal_bias, (int, float)) and 0.0 <= goal_bias <= 1.0):
            raise ValueError(f"goal_bias must be in [0, 1], got {goal_bias!r}")
        if goal_tolerance is not None and not (isinstance(goal_tolerance, (int, float))
                                               and not isinstance(goal_tolerance, bool)
                                               and math.isfinite(goal_tolerance) and goal_tolerance > 0):
            raise ValueError(f"goal_tolerance must be a positive, finite number of metres, got {goal_tolerance!r}")
        if seed is not None:
            seed = check_seed(seed)
        if space not in ("se2", "r2"):
            raise ValueError(f"space must be 'se2' or 'r2', got {space!r}")
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
        self.time_limit = None if time_limit is None else float(time_limit)
        self.iterations = iterations
        self.range = None if range is None else float(range)
        self.goal_bias = float(goal_bias)
        self.goal_tolerance = None if goal_tolerance is None else float(goal_tolerance)
        self.seed = seed
        self.simplify = parse_bool(simplify, "simplify")
        self.space = space
        self.algorithm = algorithm
        self._zygote: Zygote | None = None
        self._finalizer: weakref.finalize | None = None
        self._lock = threading.Lock()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for k in ("_zygote", "_finalizer", "_lock"):
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._zygote, self._finalizer, self._lock = None, None, threading.Lock()

    def close(self) -> None:
        """End this planner's worker process (a later :meth:`plan` starts a new one)."""
        with self._lock:
            self._close_zygote()

    def _close_zygote(self) -> None:
        if self._finalizer is not None:
            self._finalizer()  # closes the zygote, once
            self._finalizer = None
        self._zygote = None

    @property
    def effective_time_limit(self) -> float:
        """The solve's time limit (s): ``time_limit``, else 1.0 without ``iterations``, else ``inf``."""
        if self.time_limit is not None:
            return self.time_limit
        return 1.0 if self.iterations is None else math.inf

    @property
    def worker_pid(self) -> int | None:
        """Process id of this planner's zygote, or ``None`` when none is running."""
        z = self._zygote
        return None if z is None or z.closed else z.pid

    def goal_tolerance_for(self, field: GridCostField) -> float:
        """The goal tolerance (m) used on ``field``: the option, or half a cell.

        Raises
        ------
        GoalToleranceError
            If the option exceeds the field's diagonal.
        """
        if self.goal_tolerance is None:
            return 0.5 * field.resolution
        xmin, ymin, xmax, ymax = field.bounds
        diagonal = math.hypot(xmax - xmin, ymax - ymin)
        if self.goal_tolerance > diagonal:
            raise GoalToleranceError(f"ompl_rrtstar: goal_tolerance {self.goal_tolerance!r} m exceeds the field's "
                                     f"diagonal ({diagonal:.6g} m): every pose would count as the goal")
        return self.goal_tolerance

    def warm_up(self) -> float:
        """Compile the motion-cost kernels (or load them from numba's disk cache) in this process,
        so that every forked worker inherits them; returns the seconds taken."""
        from vegplan.plugins.ompl_rrtstar.kernels import warm_up

        t0 = time.perf_counter()
        warm_up()
        return time.perf_counter() - t0

    def plan(self, field: GridCostField, start: Pose | Sequence[float], goal: Pose | Sequence[float]) -> PlanResult:
        """Plan on ``field`` from ``start`` to ``goal`` (m, rad).

        In SE2 the start heading is used as given; a goal given as ``(x, y, yaw)`` or a
        :class:`~vegplan.types.Pose` must be reached with that heading (the heading error in
        rad counts towards ``goal_tolerance``), while ``(x, y)`` leaves it free. Lethal polygons
        are the field's polygons whose current cost is 254.
        """
        tol = self.goal_tolerance_for(field)
        self.warm_up()  # before the zygote forks: it and every child then start with compiled kernels
        t0 = time.perf_counter()
        ends = resolve_endpoints(field, start, goal)
        if isinstance(ends, PlanResult):
            return ends
        s, g = as_pose(start, "start"), as_pose(goal, "goal")
        se2 = self.space == "se2"
        goal_has_yaw = isinstance(goal, Pose) or len(goal) == 3
        gyaw = _wrap_angle(g.yaw)
        problem = {
            "shape": field.shape, "res": field.resolution, "origin": field.origin, "bounds": field.bounds,
            "start": (s.x, s.y, _wrap_angle(s.yaw)), "goal": (g.x, g.y, gyaw), "goal_has_yaw": goal_has_yaw,
            "options": {"time_limit": self.effective_time_limit, "iterations": self.iterations, "range": self.range,
                        "goal_bias": self.goal_bias, "seed": self.seed, "simplify": self.simplify,
                        "space": self.space, "algorithm": self.algorithm, "goal_tolerance": tol},
        }
        timeout_s = self.effective_time_limit + 60.0  # inf: a live worker is waited for (deaths still raise)
        if fork_available():
            with self._lock:
                out = self._solve_in_zygote(field, problem, se2, timeout_s)
        else:
            problem["m"] = np.ascontiguousarray(field.multipliers)
            problem["lethal_polygons"] = [np.asarray(p) for p in field.lethal_polygons()] if se2 else []
            out = _run_in_child(problem, timeout_s)
        dt = time.perf_counter() - t0
        if "error" in out:
            raise RuntimeError(f"ompl_rrtstar: the OMPL solve failed: {out['error']}")
        extras: dict[str, Any] = {k: out[k] for k in ("progress", "motion_cost_calls", "solve_time_s", "iterations",
                                      "first_solution_s", "ompl_status", "simplified", "algorithm", "invalid",
                                      "poses", "stopped_by", "collision_world",
                                      "multipliers_copied", "memory_mb")
                  if k in out}
        if "solve_time_s" in extras:  # the rest of plan(): endpoints, handing the field over, OMPL's set-up, the path
            extras["setup_time_s"] = max(0.0, dt - float(extras["solve_time_s"]))
        if "poses" in extras:
            extras["poses"] = np.asarray(extras["poses"], dtype=float)
        if out.get("invalid") == "start":
            return PlanResult.failure(PlanStatus.INVALID_START, time_s=dt, extras=extras)
        if out.get("invalid") == "goal":
            return PlanResult.failure(PlanStatus.INVALID_GOAL, time_s=dt, extras=extras)
        fail = PlanStatus.NO_PATH if out.get("stopped_by") == "iterations" else PlanStatus.TIMEOUT
        path = out.get("path")
        if path is None:
            return PlanResult.failure(fail, expansions=out.get("iterations", 0), time_s=dt, extras=extras)
        path = np.asarray(path, dtype=float)
        miss = math.hypot(path[-1, 0] - g.x, path[-1, 1] - g.y)
        if se2 and goal_has_yaw:
            miss += abs(_wrap_angle(float(extras["poses"][-1, 2]) - gyaw))
        if not miss <= tol * (1 + 1e-9) + 1e-12:  # never claim a goal that was not reached
            log.warning("ompl_rrtstar: OMPL's path ends %.6g from the goal, beyond goal_tolerance %.6g; "
                        "reporting no path", miss, tol)
            return PlanResult.failure(fail, expansions=out.get("iterations", 0), time_s=dt, extras=extras)
        cost = field.path_cost(path)
        if not math.isfinite(cost):  # guarded by the motion validator; never report a bad path
            log.warning("ompl_rrtstar: OMPL's path crosses a lethal cell; reporting no path")
            return PlanResult.failure(fail, expansions=out.get("iterations", 0), time_s=dt, extras=extras)
        return PlanResult(PlanStatus.EXACT, path, cost, polyline_length(path), int(out.get("iterations", 0)), dt, extras)

    def _solve_in_zygote(self, field: GridCostField, problem: dict[str, Any], se2: bool,
                         timeout_s: float) -> dict[str, Any]:
        need = field.multipliers.nbytes
        z = self._zygote
        if z is not None and (z.closed or z.capacity < need):
            self._close_zygote()
            z = None
        if z is None:
            z = Zygote(need)
            self._zygote = z
            self._finalizer = weakref.finalize(self, z.close)
        copied = z.sync_multipliers(field)
        world = z.world_spec(field, se2)
        try:
            out = z.solve(problem, world, timeout_s)
            out["multipliers_copied"] = copied
            return out
        finally:
            if z.closed:  # it failed; the next plan starts a new one
                self._close_zygote()


def _child(problem: dict[str, Any], conn) -> None:
    try:
        from vegplan.plugins.ompl_rrtstar._solve import build_world, solve

        result = solve(problem, problem["m"], build_world(problem["lethal_polygons"]))
    except BaseException as e:  # reported to the parent, which raises
        result = {"error": f"{type(e).__name__}: {e}"}
    conn.send(result)
    conn.close()


def _run_in_child(problem: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    """Where there is no ``fork``: solve in a spawned process made for this solve (slow, but a
    fresh OMPL random state), the whole problem pickled to it."""
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(problem, send), daemon=True)  # type: ignore[attr-defined]
    proc.start()
    send.close()
    try:
        if not recv.poll(None if math.isinf(timeout_s) else timeout_s):
            raise RuntimeError(f"ompl_rrtstar: the OMPL worker did not answer within {timeout_s:.0f} s")
        return recv.recv()
    except EOFError:
        raise RuntimeError(f"ompl_rrtstar: the OMPL worker died (exit code {proc.exitcode})") from None
    finally:
        recv.close()
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()
            proc.join()
