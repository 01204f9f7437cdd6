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
So every solve runs in a child process forked for it (the parent never touches OMPL's random
numbers), seeded first thing. With ``seed`` and an ``iterations`` limit two runs give the same path;
``time_limit`` is then only a safety net (a solve cut short by time is not reproducible).
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import time
from typing import Any, Sequence

import numpy as np

from vegplan.costs import GridCostField
from vegplan.planner import polyline_length, resolve_endpoints
from vegplan.types import PlanResult, PlanStatus, Pose, as_pose

__all__ = ["OMPLRRTStarPlanner", "ALGORITHMS"]

log = logging.getLogger(__name__)

ALGORITHMS = ("RRTstar", "InformedRRTstar", "SORRTstar", "BITstar")
"""The cost-aware OMPL planners this plugin drives."""


class OMPLRRTStarPlanner:
    """RRT* (or Informed RRT*, BIT*) from OMPL, minimising vegplan's motion cost.

    Parameters
    ----------
    time_limit : float
        Seconds of planning (> 0); default 1.0.
    iterations : int, optional
        Stop after this many planner iterations (deterministic with ``seed``).
    range : float, optional
        Longest motion added to the tree (m); OMPL's default (a fraction of the space) if omitted.
    goal_bias : float
        Probability of sampling the goal, in [0, 1]; default 0.05.
    goal_tolerance : float, optional
        Distance (m) within which the goal is reached; default half a cell. The returned path ends
        exactly at the goal when the last straight step to it is valid.
    seed : int, optional
        OMPL's random seed. ``None``: OMPL seeds itself (not reproducible).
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
    ``motion_cost_calls``, ``solve_time_s``, ``poses`` (``(N, 3)`` x, y, yaw of the path's states)
    and ``simplified``. ``expansions`` counts planner iterations. An iteration limit that ends with
    no solution gives ``no_path``; a time limit, ``timeout`` (a sampling planner proves nothing).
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

    def __init__(self, time_limit: float = 1.0, iterations: int | None = None, range: float | None = None,
                 goal_bias: float = 0.05, goal_tolerance: float | None = None, seed: int | None = None,
                 simplify: bool = False, space: str = "se2", algorithm: str = "RRTstar") -> None:
        if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
            raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
        if iterations is not None and (isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1):
            raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
        if range is not None and not (isinstance(range, (int, float)) and math.isfinite(range) and range > 0):
            raise ValueError(f"range must be a positive number of metres, got {range!r}")
        if not (isinstance(goal_bias, (int, float)) and 0.0 <= goal_bias <= 1.0):
            raise ValueError(f"goal_bias must be in [0, 1], got {goal_bias!r}")
        if goal_tolerance is not None and not (isinstance(goal_tolerance, (int, float)) and goal_tolerance > 0):
            raise ValueError(f"goal_tolerance must be a positive number of metres, got {goal_tolerance!r}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if space not in ("se2", "r2"):
            raise ValueError(f"space must be 'se2' or 'r2', got {space!r}")
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
        self.time_limit = float(time_limit)
        self.iterations = iterations
        self.range = None if range is None else float(range)
        self.goal_bias = float(goal_bias)
        self.goal_tolerance = None if goal_tolerance is None else float(goal_tolerance)
        self.seed = seed
        self.simplify = bool(simplify)
        self.space = space
        self.algorithm = algorithm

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
        self.warm_up()  # before the fork: the worker then starts with compiled kernels
        t0 = time.perf_counter()
        ends = resolve_endpoints(field, start, goal)
        if isinstance(ends, PlanResult):
            return ends
        s, g = as_pose(start, "start"), as_pose(goal, "goal")
        lethal = field.lethal_polygons() if self.space == "se2" else ()
        problem = {
            "m": np.ascontiguousarray(field.multipliers), "res": field.resolution, "origin": field.origin,
            "bounds": field.bounds, "start": (s.x, s.y, s.yaw), "goal": (g.x, g.y, g.yaw),
            "goal_has_yaw": len(goal) == 3 if not isinstance(goal, Pose) else True,
            "lethal_polygons": [np.asarray(p) for p in lethal],
            "options": {"time_limit": self.time_limit, "iterations": self.iterations, "range": self.range,
                        "goal_bias": self.goal_bias, "seed": self.seed, "simplify": self.simplify,
                        "space": self.space, "algorithm": self.algorithm,
                        "goal_tolerance": self.goal_tolerance if self.goal_tolerance is not None
                        else 0.5 * field.resolution},
        }
        out = _run_in_child(problem, self.time_limit + 60.0)
        dt = time.perf_counter() - t0
        if "error" in out:
            raise RuntimeError(f"ompl_rrtstar: the OMPL solve failed: {out['error']}")
        extras: dict[str, Any] = {k: out[k] for k in ("progress", "motion_cost_calls", "solve_time_s", "iterations",
                                      "first_solution_s", "ompl_status", "simplified", "algorithm", "invalid",
                                      "poses")
                  if k in out}
        if "poses" in extras:
            extras["poses"] = np.asarray(extras["poses"], dtype=float)
        if out.get("invalid") == "start":
            return PlanResult.failure(PlanStatus.INVALID_START, time_s=dt, extras=extras)
        if out.get("invalid") == "goal":
            return PlanResult.failure(PlanStatus.INVALID_GOAL, time_s=dt, extras=extras)
        path = out.get("path")
        if path is None:
            status = PlanStatus.NO_PATH if out.get("stopped_by") == "iterations" else PlanStatus.TIMEOUT
            return PlanResult.failure(status, expansions=out.get("iterations", 0), time_s=dt, extras=extras)
        path = np.asarray(path, dtype=float)
        cost = field.path_cost(path)
        if not math.isfinite(cost):  # guarded by the motion validator; never report a bad path
            log.warning("ompl_rrtstar: OMPL's path crosses a lethal cell; reporting no path")
            return PlanResult.failure(PlanStatus.TIMEOUT, expansions=out.get("iterations", 0), time_s=dt, extras=extras)
        return PlanResult(PlanStatus.EXACT, path, cost, polyline_length(path), int(out.get("iterations", 0)), dt, extras)


def _child(problem: dict[str, Any], conn) -> None:
    try:
        from vegplan.plugins.ompl_rrtstar._solve import solve

        result = solve(problem)
    except BaseException as e:  # reported to the parent, which raises
        result = {"error": f"{type(e).__name__}: {e}"}
    conn.send(result)
    conn.close()


def _run_in_child(problem: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    """Solve in a forked child process (fresh OMPL random state; the child's stdout noise and
    nanobind's exit-time leak report never reach the parent)."""
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(problem, send), daemon=True)  # type: ignore[attr-defined]
    proc.start()
    send.close()
    try:
        if not recv.poll(timeout_s):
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
