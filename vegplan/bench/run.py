"""Execute one benchmark run; never raise.

:func:`execute` takes a :class:`RunTask` (a :class:`~vegplan.bench.request.RunKey`, the scenario
itself, so that a worker on another machine needs no files, and the limits) and returns a
:class:`RunRecord`. Whatever happens becomes the record's ``status``: ``ok`` (query: a path to
the goal; mission: the goal reached), ``no_path``, ``invalid`` (start or goal on a lethal cell),
``stuck`` (mission), ``timeout`` (the planner's own time limit, the mission's simulated time limit,
or the run's wall-clock limit) or ``crashed`` (an exception, with its message in ``error``, or a
process that died).

Isolation: on systems with ``os.fork`` each run executes in a forked child of the calling worker,
so that a planner that crashes the interpreter, leaks, or runs past the wall-clock limit (the
child is killed) costs only its own run. The worker first warms up (JIT compilation, once per
planner and scenario) so that every child inherits the compiled code. A local sweep runs its
runs with ``isolate=False`` in the long-lived workers of a
:class:`~vegplan.bench.workers.WorkerPool` instead: there the worker is the isolation.

Modes:

- ``query``: instance costs drawn from the scenario's priors with ``seed``
  (``numpy.random.default_rng(seed)``, as ``vegplan plan`` does), the costmap, one ``plan`` from
  the start to the goal (pair 0) or between a random pair of passable cells at least 40 % of the
  map's diagonal apart (pair ``k``, drawn from ``SeedSequence([seed, k])`` on that costmap: the
  same pair for every planner).
- ``mission``: :func:`vegplan.mission.run_mission` on the key's simulator and baseline.
"""

from __future__ import annotations

import copy
import logging
import math
import multiprocessing.process
import os
import pickle
import select
import signal
import socket
import time
import traceback
from dataclasses import asdict, dataclass, field, fields
from datetime import datetime, timezone
from typing import Any

import numpy as np

from ..scenario import Scenario
from .request import RunKey

__all__ = ["RunTask", "RunRecord", "execute", "random_pair", "arena_details", "STATUSES", "DETAILS_KEY"]

log = logging.getLogger(__name__)

STATUSES = ("ok", "no_path", "invalid", "stuck", "timeout", "crashed")
"""Every status a record can have."""


class Interrupted(Exception):
    """The run was interrupted (Ctrl-C): nothing is recorded, so that a resumed sweep runs it."""


@dataclass(frozen=True)
class RunTask:
    """One run to execute (it pickles: it crosses process and machine boundaries).

    Attributes
    ----------
    key : RunKey
    scenario : Scenario
        The scenario the key names.
    time_limit_s : float
        Wall-clock seconds the run may take before it is killed and recorded as ``timeout``.
    sim_time_limit_s : float
        Mission mode: simulated seconds before the mission ends unfinished (``timeout``).
    isolate : bool
        Run in a forked child (default, where ``os.fork`` exists).
    """

    key: RunKey
    scenario: Scenario
    time_limit_s: float = 60.0
    sim_time_limit_s: float = 600.0
    isolate: bool = True


@dataclass(frozen=True)
class RunRecord:
    """What one run did (a row of the result store).

    Attributes
    ----------
    key : RunKey
    status : str
        One of :data:`STATUSES`.
    outcome : str
        The planner's status (query) or the mission's end (mission), or ``crashed``/``timeout``.
    success : bool
        ``status == "ok"``.
    time_s : float
        Planning wall time (s): the one plan (query), or every plan of the mission summed.
    expansions : int
        States expanded (grid planners) or samples drawn (sampling planners), summed in mission
        mode.
    length_m : float
        Path length (query) or distance driven (mission), m; NaN without a path.
    cost : float
        Path cost in the shared cost model (query; s at 1 m/s), or time driven (mission, s); NaN
        when there is none.
    time_driven_s : float
        Mission: simulated seconds driven (NaN in query mode).
    replans, measurements : int
        Mission: plans after the first, obstacles measured (0 in query mode).
    replan_median_s, replan_max_s : float
        Mission: wall time of the replans (s), NaN without replans.
    wall_s : float
        Wall time of the whole run (s), set-up included.
    error : str
        Why it crashed or timed out ("" otherwise).
    host : str
    pid : int
        Where it ran.
    finished_at : str
        ISO 8601 UTC time the run finished.
    details : dict
        JSON-ready extras: start and goal (m), the path (query) or the driven trajectory
        (mission, at most 400 points), mission belief history and true costs.
    """

    key: RunKey
    status: str
    outcome: str
    success: bool
    time_s: float = math.nan
    expansions: int = 0
    length_m: float = math.nan
    cost: float = math.nan
    time_driven_s: float = math.nan
    replans: int = 0
    measurements: int = 0
    replan_median_s: float = math.nan
    replan_max_s: float = math.nan
    wall_s: float = math.nan
    error: str = ""
    host: str = ""
    pid: int = 0
    finished_at: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, *, details: bool = False) -> dict[str, Any]:
        """A JSON-ready dictionary (the key's fields flattened; NaN as None)."""
        out: dict[str, Any] = asdict(self.key)
        for f in fields(self):  # not asdict(self): that deep-copies the details (a trajectory) to drop them
            if f.name not in ("key", "details"):
                out[f.name] = getattr(self, f.name)
        if details:
            out["details"] = copy.deepcopy(self.details)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


DETAILS_KEY = "arena"
"""Where a record's ``details`` keep :func:`arena_details`."""


def arena_details(result: Any) -> dict[str, Any]:
    """What the OMPL log needs from a plan result beyond the record's fields, JSON-ready, as
    ``{DETAILS_KEY: {...}}`` to merge into a record's ``details``.

    Parameters
    ----------
    result : PlanResult
        Its ``extras`` may hold ``solve_time_s``, ``setup_time_s`` (s), ``memory_mb`` (MB) and
        ``progress`` (``(time_s, iteration, best cost)`` each time the best solution improved).

    Returns
    -------
    dict
        ``{"arena": {"solve_time_s", "setup_time_s", "memory_mb", "progress"}}`` with what the
        result has (missing values left out).
    """
    ex = getattr(result, "extras", None) or {}
    out: dict[str, Any] = {}
    for k in ("solve_time_s", "setup_time_s", "memory_mb"):
        v = ex.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out[k] = float(v)
    prog = ex.get("progress")
    if prog:
        out["progress"] = [[float(t), int(it), float(c)] for t, it, c in prog]
    return {DETAILS_KEY: out}


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def _failure(task: RunTask, status: str, error: str, wall_s: float = math.nan) -> RunRecord:
    return RunRecord(task.key, status, status, False, wall_s=wall_s, error=error, host=socket.gethostname(),
                     pid=os.getpid(), finished_at=_now())


# -- query mode --------------------------------------------------------------------------------

def random_pair(field: Any, seed: int, pair: int, min_fraction: float = 0.4
                ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """A seeded random start/goal pair (m) of passable cells of ``field`` (a GridCostField) at
    least ``min_fraction`` of the map's diagonal apart, or None when there is none."""
    from ..costs import LETHAL

    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(pair)]))
    rows, cols = np.nonzero(field.costs < LETHAL)
    if rows.size < 2:
        return None
    pts = field.cell_centers(rows, cols)
    xmin, ymin, xmax, ymax = field.bounds
    need = min_fraction * math.hypot(xmax - xmin, ymax - ymin)
    for _ in range(200):
        i, j = rng.integers(rows.size, size=2)
        a, b = pts[i], pts[j]
        if math.hypot(*(a - b)) >= need:
            return (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
    return None


_QUERY_STATUS = {"exact": "ok", "no_path": "no_path", "timeout": "timeout", "invalid_start": "invalid",
                 "invalid_goal": "invalid"}


def _run_query(task: RunTask, t0: float) -> RunRecord:
    from ..beliefs import InstanceCosts
    from ..costmap import costmap_for
    from ..plugins.planner import warm_up
    from ..registry import make_planner

    k, s = task.key, task.scenario
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(k.seed))
    cm = costmap_for(s, state)
    if k.pair == 0:
        start, goal = s.start.xy, s.goal.xy
    else:
        got = random_pair(cm.field, k.seed, k.pair)
        if got is None:
            return RunRecord(k, "invalid", "no_pair", False, wall_s=time.perf_counter() - t0,
                             error="no two passable cells far enough apart", host=socket.gethostname(),
                             pid=os.getpid(), finished_at=_now())
        start, goal = got
    planner = make_planner(k.planner, **_options(k))
    try:
        warm_up(planner)
        r = planner.plan(cm.field, start, goal)
    finally:
        close = getattr(planner, "close", None)
        if callable(close):
            close()
    ok = r.ok
    details = {"start": list(start), "goal": list(goal),
               "path": np.round(np.asarray(r.path, dtype=float), 3).tolist() if ok else []}
    details.update(arena_details(r))  # solve and set-up time, memory, progress: for the OMPL log
    return RunRecord(k, _QUERY_STATUS.get(r.status.value, "crashed"), r.status.value, ok, time_s=float(r.time_s),
                     expansions=int(r.expansions), length_m=float(r.length) if ok else math.nan,
                     cost=float(r.cost) if ok and math.isfinite(r.cost) else math.nan,
                     wall_s=time.perf_counter() - t0, host=socket.gethostname(), pid=os.getpid(),
                     finished_at=_now(), details=details)


def _options(k: RunKey) -> dict[str, Any]:
    import json

    return dict(json.loads(k.options))


# -- mission mode ------------------------------------------------------------------------------

_MISSION_STATUS = {"goal": "ok", "no_path": "no_path", "stuck": "stuck", "time_limit": "timeout"}


def _run_mission(task: RunTask, t0: float) -> RunRecord:
    from ..mission import MissionConfig, run_mission

    from ..learners.base import DEFAULT_LEARNER

    k = task.key
    baseline, _, learner = k.baseline.partition(":")  # learning:<learner>
    rep = run_mission(MissionConfig(task.scenario, planner=k.planner, planner_options=_options(k),
                                    simulator=k.simulator, baseline=baseline, seed=k.seed,
                                    time_limit_s=task.sim_time_limit_s, learner=learner or DEFAULT_LEARNER))
    traj = rep.trajectory[:, 1:3]
    if len(traj) > 400:
        traj = traj[np.unique(np.linspace(0, len(traj) - 1, 400).round().astype(int))]
    details = {"start": list(task.scenario.start.xy), "goal": list(task.scenario.goal.xy),
               "trajectory": np.round(traj, 3).tolist(),
               "belief_history": {t: [list(map(float, p)) for p in h] for t, h in rep.belief_history.items()},
               "true_costs": {t: float(v) for t, v in rep.true_costs.items()}}
    return RunRecord(k, _MISSION_STATUS[rep.end.value], rep.end.value, rep.reached,
                     time_s=rep.planning_s,
                     expansions=int(sum(rep.plan_expansions)), length_m=float(rep.distance_m),
                     cost=float(rep.time_driven_s), time_driven_s=float(rep.time_driven_s), replans=rep.replans,
                     measurements=len(rep.measurements),
                     replan_median_s=math.nan if rep.replan_median_s is None else rep.replan_median_s,
                     replan_max_s=math.nan if rep.replan_max_s is None else rep.replan_max_s,
                     wall_s=time.perf_counter() - t0, host=socket.gethostname(), pid=os.getpid(),
                     finished_at=_now(), details=details)


# -- execution ---------------------------------------------------------------------------------

def _guarded(task: RunTask) -> RunRecord:
    """Run in this process; an exception becomes a ``crashed`` record."""
    t0 = time.perf_counter()
    try:
        rec = (_run_query if task.key.mode == "query" else _run_mission)(task, t0)
    except Exception as e:  # noqa: BLE001 - a crash is an outcome, not the end of a sweep
        log.debug("run %s crashed", task.key.id, exc_info=True)
        tb = traceback.extract_tb(e.__traceback__)
        where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        return _failure(task, "crashed", f"{type(e).__name__}: {e}{where}", time.perf_counter() - t0)
    if rec.wall_s > task.time_limit_s:  # only reachable without isolation: nothing could stop the run
        return _failure(task, "timeout", f"took {rec.wall_s:.3g} s, over the time limit of {task.time_limit_s:g} s",
                        rec.wall_s)
    return rec


_warmed: set[tuple[str, ...]] = set()


def _warm(task: RunTask) -> None:
    """JIT-compile and cache what the run needs, once per process, so forked children inherit it."""
    from ..plugins.planner import warm_up
    from ..registry import make_planner

    k = task.key
    if ("planner", k.planner) not in _warmed:
        _warmed.add(("planner", k.planner))
        try:
            p = make_planner(k.planner)
            warm_up(p)
            close = getattr(p, "close", None)
            if callable(close):
                close()
        except Exception:  # noqa: BLE001 - the run itself will report what is wrong
            log.debug("warm-up of %s failed", k.planner, exc_info=True)
    if k.simulator and ("simulator", k.simulator) not in _warmed:
        _warmed.add(("simulator", k.simulator))
        try:
            from ..registry import make_simulator

            sim = make_simulator(k.simulator)
            warm_up(sim)  # PyBullet's drag calibration, inherited by every forked run
            sim.close()
        except Exception:  # noqa: BLE001 - the run itself will report what is wrong
            log.debug("warm-up of simulator %s failed", k.simulator, exc_info=True)
    if k.mode != "query" and k.simulator:
        # the contact world of the scenario, built once per worker (the simulators of every run of
        # this scenario share it: forked children inherit it)
        try:
            from ..geometry.contact import shared_sensor

            shared_sensor([o.vertices for o in task.scenario.obstacles])
        except Exception:  # noqa: BLE001 - the run itself will report what is wrong
            log.debug("contact sensor warm-up failed", exc_info=True)
    if ("costmap",) not in _warmed:
        _warmed.add(("costmap",))
        try:
            from ..costmap import costmap_for

            costmap_for(task.scenario, [float(t.prior_mean) for t in (task.scenario.types[o.type]
                                                                      for o in task.scenario.obstacles)])
        except Exception:  # noqa: BLE001
            log.debug("costmap warm-up failed", exc_info=True)


def _read_child(fd: int, pid: int, limit_s: float) -> tuple[bytes | None, int | None]:
    """Read the child's answer until EOF; None on the time limit (the child is then killed)."""
    chunks: list[bytes] = []
    deadline = time.monotonic() + limit_s
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return None, None
        ready, _, _ = select.select([fd], [], [], min(left, 1.0))
        if ready:
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    _, status = os.waitpid(pid, 0)
    return b"".join(chunks), status


def _forked(task: RunTask) -> RunRecord:
    t0 = time.perf_counter()
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, answer, leave without running the parent's exit handlers
        code = 0
        try:
            os.close(r)
            # pool and Dask workers are often daemonic, and a daemonic process may not start the
            # worker processes some planners use; this child is ours and is always reaped
            multiprocessing.process.current_process()._config["daemon"] = False  # type: ignore[attr-defined]
            answer = pickle.dumps(_guarded(task))
            with os.fdopen(w, "wb") as fh:
                fh.write(answer)
        except KeyboardInterrupt:
            code = 130
        except BaseException:  # noqa: BLE001
            code = 70
        finally:
            os._exit(code)
    os.close(w)
    try:
        data, status = _read_child(r, pid, task.time_limit_s)
    except BaseException:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except OSError:
            pass
        raise
    finally:
        os.close(r)
    wall = time.perf_counter() - t0
    if data is None:
        return _failure(task, "timeout", f"killed after the time limit of {task.time_limit_s:g} s (wall clock)", wall)
    if data:
        try:
            rec: RunRecord = pickle.loads(data)
            return rec
        except Exception as e:  # noqa: BLE001
            return _failure(task, "crashed", f"unreadable answer from the run's process: {e}", wall)
    assert status is not None
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        if sig == signal.SIGINT:
            raise Interrupted(task.key.id)
        return _failure(task, "crashed", f"the run's process died of signal {sig} ({signal.Signals(sig).name})", wall)
    code = os.waitstatus_to_exitcode(status)
    if code == 130:
        raise Interrupted(task.key.id)
    return _failure(task, "crashed", f"the run's process exited with status {code} and no answer", wall)


def execute(task: RunTask) -> RunRecord:
    """Execute one run and return its record; never raises (but for Ctrl-C, :class:`Interrupted`).

    Parameters
    ----------
    task : RunTask

    Returns
    -------
    RunRecord
        ``crashed`` with the error for an exception or a dead process, ``timeout`` when the wall
        clock limit passed (the run's process is killed).
    """
    try:
        _warm(task)
        if task.isolate and hasattr(os, "fork"):
            return _forked(task)
        return _guarded(task)
    except Interrupted:
        raise
    except KeyboardInterrupt:
        raise Interrupted(task.key.id) from None
    except BaseException as e:  # noqa: BLE001 - e.g. fork failing for lack of memory
        return _failure(task, "crashed", f"{type(e).__name__}: {e}")
