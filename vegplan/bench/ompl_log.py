"""OMPL's benchmark log format, so that Planner Arena can read a vegplan sweep.

:func:`write_ompl_logs` writes one log per (scenario, mode), in the text format
``ompl::tools::Benchmark::saveResultsToStream`` writes (OMPL 1.x and 2.x): a header (library
version, experiment name, host, date, set-up, seed, time and memory limits, run count, total
time), the ``status`` enum, then per planner its name, its "common properties" (the options), the
names and SQL types of the per-run properties, and one line of values per run. The
``ompl_benchmark_statistics`` script shipped with the ompl wheel turns such logs into a Planner
Arena SQLite database (``ompl_benchmark_statistics LOG... -d results.db``).

Planners are named by label (and, in mission mode, ``label[baseline]`` for baselines); each
experiment's runs are its seeds x pairs. Every property has one meaning wherever it appears: a
column that would mean something else in mission mode has a mission name of its own. A value
that does not exist is NULL in the database (``nan`` in the log), never 0: a failed run has no
solution, so no length, cost or time driven.

Per-run properties of both modes: ``time`` (s, planning: as OMPL's Benchmark, the solve alone,
which ``time_limit`` bounds, when the planner reports it apart, as ``ompl_rrtstar``'s
``solve_time_s`` does, otherwise the plan call; in mission mode every plan of the mission summed;
kept for a failed run, as OMPL keeps it, since the planner spent it), ``plan time`` (s: the whole
plan calls), ``solved`` (the run reached its goal: a path to it, or the robot driven there),
``status`` (OMPL's planner status numbers: 6 exact solution, 4 timeout, 7 crash, 8 abort: stuck,
1/2 invalid start/goal, 9 infeasible: no path), ``states expanded`` (by all the run's plans),
``seed``, ``pair``, ``wall time`` (s, the whole run).

Query mode adds ``setup time`` (s: the rest of the plan call, NULL when not reported),
``memory`` (MB: peak resident memory of the solve's process, NULL when not reported),
``solution length`` (m) and ``path cost`` (the vegplan cost model), both NULL without a path.

Mission mode adds, instead of a solution's length and cost, ``time driven`` (simulated s to the
goal) and ``distance driven`` (m to the goal), both NULL when the robot did not reach it,
``regret`` (time driven over the oracle's on the same world; NULL without one), ``replans``,
``measurements``, ``replan time median`` and ``replan time max`` (s, wall; NULL without replans).

Progress properties (Planner Arena's "Progress" tab), a curve per run over ``time``, the run's
own clock from its start:

- query mode, for the runs whose record carries the planner's progress (``ompl_rrtstar``: its
  best cost each time it improved): ``time`` (s of the solve), ``best cost`` and ``iterations``,
  as OMPL's RRT* reports them. A run without progress gets one sample at its solve time with its
  path cost, so that every planner has a curve;
- mission mode, for the runs that learn (not the baselines, whose plans do not follow a belief):
  ``time`` (simulated s of the mission), ``belief error`` (costmap units: the mean over the
  scenario's types of ``|belief mean - true cost|``) and ``belief std`` (the mean of the types'
  standard deviations), at the start and after every belief update, from the record's belief
  history: how fast each planner's missions learn the vegetation.

These per-run values come from the record's ``details`` under :data:`DETAILS_KEY`, which
:func:`arena_details` makes from a :class:`~vegplan.types.PlanResult`.
"""

from __future__ import annotations

import json
import math
import os
import re
import socket
from collections import defaultdict
from datetime import datetime
from pathlib import Path
from typing import Any, Iterable, Sequence

from .._io import atomic_write
from .report import regrets
from .run import DETAILS_KEY, RunRecord, arena_details

__all__ = ["write_ompl_logs", "ompl_log_text", "arena_details", "OMPL_STATUS", "DETAILS_KEY"]

# ompl::base::PlannerStatus::StatusType, in order
_ENUM = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
         "Approximate solution", "Exact solution", "Crash", "Abort", "Infeasible")
OMPL_STATUS = {"ok": 6, "timeout": 4, "crashed": 7, "no_path": 9, "stuck": 8}
"""vegplan status to OMPL's planner status number (``invalid`` is 1 or 2, from the outcome)."""


def _status(rec: RunRecord) -> int:
    if rec.status == "invalid":
        return 2 if rec.outcome == "invalid_goal" else 1
    return OMPL_STATUS.get(rec.status, 0)


def _val(v: Any) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if math.isinf(v) else repr(v))
    return str(v)


_COMMON_PROPS = (("time", "REAL"), ("plan time", "REAL"), ("solved", "BOOLEAN"), ("status", "ENUM"),
                 ("states expanded", "INTEGER"), ("seed", "INTEGER"), ("pair", "INTEGER"), ("wall time", "REAL"))
_QUERY_PROPS = _COMMON_PROPS + (("setup time", "REAL"), ("memory", "REAL"), ("solution length", "REAL"),
                                ("path cost", "REAL"))
_MISSION_PROPS = _COMMON_PROPS + (("time driven", "REAL"), ("distance driven", "REAL"), ("regret", "REAL"),
                                  ("replans", "INTEGER"), ("measurements", "INTEGER"),
                                  ("replan time median", "REAL"), ("replan time max", "REAL"))


_PROGRESS_PROPS = (("time", "REAL"), ("best cost", "REAL"), ("iterations", "INTEGER"))
_MISSION_PROGRESS_PROPS = (("time", "REAL"), ("belief error", "REAL"), ("belief std", "REAL"))


def _arena(r: RunRecord) -> dict[str, Any]:
    a = r.details.get(DETAILS_KEY) if isinstance(r.details, dict) else None
    return a if isinstance(a, dict) else {}


def _progress_line(r: RunRecord) -> str:
    """One run's progress samples, ``time,best cost,iterations,;`` each (OMPL's format); times
    strictly increasing (Planner Arena keys a sample by run and time)."""
    a = _arena(r)
    samples = [(float(t), float(c), int(it)) for t, it, c in a.get("progress", [])]
    if not samples and r.success and math.isfinite(r.cost):
        samples = [(float(a.get("solve_time_s", r.time_s)), float(r.cost), int(r.expansions))]
    out, last = [], -math.inf
    for t, c, it in samples:
        if t > last and math.isfinite(t):
            out.append(f"{_val(t)},{_val(c)},{it},;")
            last = t
    return "".join(out)


def _learns(r: RunRecord) -> bool:
    return r.key.baseline.partition(":")[0] == "learning"


def _mission_progress_line(r: RunRecord) -> str:
    """A learning mission's belief error and spread over simulated time, ``time,belief error,belief
    std,;`` at the start and after each update (from the record's ``belief_history`` and
    ``true_costs``); empty for a baseline or a record without them."""
    d = r.details if isinstance(r.details, dict) else {}
    history, truth = d.get("belief_history") or {}, d.get("true_costs") or {}
    types = [t for t in history if t in truth and history[t]]
    if not _learns(r) or not types:
        return ""
    out = []
    for t in sorted({float(p[0]) for name in types for p in history[name]}):
        now = [[p for p in history[name] if float(p[0]) <= t] for name in types]
        if not all(now):  # a type not yet in the history at t
            continue
        err = [abs(float(h[-1][1]) - float(truth[name])) for h, name in zip(now, types)]
        std = [float(h[-1][2]) for h in now]
        out.append(f"{_val(t)},{_val(sum(err) / len(err))},{_val(sum(std) / len(std))},;")
    return "".join(out)


def _run_values(r: RunRecord, mode: str, regret: dict[str, float]) -> list[Any]:
    """One run's values, in the order of the mode's properties; NaN for what it does not have."""
    a = _arena(r)
    solve = a.get("solve_time_s", r.time_s) if mode == "query" else r.time_s
    vals: list[Any] = [solve, r.time_s, r.success, _status(r), r.expansions, r.key.seed, r.key.pair, r.wall_s]
    if mode == "query":
        return vals + [a.get("setup_time_s", math.nan), a.get("memory_mb", math.nan),
                       r.length_m if r.success else math.nan, r.cost if r.success else math.nan]
    arrived = r.success
    return vals + [r.time_driven_s if arrived else math.nan, r.length_m if arrived else math.nan,
                   regret.get(r.key.id, math.nan) if arrived else math.nan, r.replans, r.measurements,
                   r.replan_median_s, r.replan_max_s]


def _one_line(s: str) -> str:
    return re.sub(r"[\r\n]+", " ", s).strip()


def _planner_block(name: str, rs: list[RunRecord], mode: str, regret: dict[str, float]) -> list[str]:
    """One planner's part of a log: its common properties, its runs, their progress, and ``.``."""
    props = _MISSION_PROPS if mode == "mission" else _QUERY_PROPS
    out: list[str] = []
    k = rs[0].key
    common = {"planner": k.planner, **json.loads(k.options)}
    if mode == "mission":
        common.update(baseline=k.baseline, simulator=k.simulator)
    common.pop("seed", None)  # a per-run property here
    out.append(name)
    out.append(f"{len(common)} common properties")
    out += [f"{_one_line(str(a))} = {_one_line(json.dumps(b) if not isinstance(b, str) else b)}"
            for a, b in common.items()]
    out.append(f"{len(props)} properties for each run")
    out += [f"{n} {t}" for n, t in props]
    out.append(f"{len(rs)} runs")
    ordered = sorted(rs, key=lambda r: (r.key.seed, r.key.pair))
    out += ["".join(f"{_val(v)}; " for v in _run_values(r, mode, regret)) for r in ordered]
    progress = ([_progress_line(r) for r in ordered] if mode == "query"
                else [_mission_progress_line(r) for r in ordered])
    if any(progress):
        pprops = _PROGRESS_PROPS if mode == "query" else _MISSION_PROGRESS_PROPS
        out.append(f"{len(pprops)} progress properties for each run")
        out += [f"{n} {t}" for n, t in pprops]
        out.append(f"{len(ordered)} runs")
        out += progress
    out.append(".")
    return out


def ompl_log_text(experiment: str, records: Sequence[RunRecord], *, setup: str = "", time_limit_s: float = 0.0,
                  regret: dict[str, float] | None = None, version: str = "") -> str:
    """One experiment's log text (all records of one scenario and mode)."""
    from .. import __version__

    mode = records[0].key.mode if records else "query"
    regret = regret or {}
    by_planner: dict[str, list[RunRecord]] = defaultdict(list)
    for r in records:
        k = r.key
        name = k.label if k.mode == "query" or k.baseline == "learning" else f"{k.label}[{k.baseline}]"
        by_planner[_one_line(name).replace(" ", "_")].append(r)
    runs = max((len(v) for v in by_planner.values()), default=0)
    total = sum(r.wall_s for r in records if math.isfinite(r.wall_s))
    out = [f"vegplan version {version or __version__}", "Experiment " + re.sub(r"\s+", "_", _one_line(experiment)),
           "0 experiment properties", f"Running on {socket.gethostname()}",
           f"Starting at {datetime.now().strftime('%Y-%m-%d %H:%M:%S')}", "<<<|",
           setup.rstrip("\n") or f"vegplan bench, {mode} mode", "|>>>",
           "0 is the random seed", f"{time_limit_s:g} seconds per run", "0 MB per run", f"{runs} runs per planner",
           f"{total!r} seconds spent to collect the data", "1 enum type", "status|" + "|".join(_ENUM),
           f"{len(by_planner)} planners"]
    for name, rs in by_planner.items():
        out += _planner_block(name, rs, mode, regret)
    return "\n".join(out) + "\n"


def _write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda fh: fh.write(data))


def write_ompl_logs(folder: str | os.PathLike[str], records: Iterable[RunRecord], *, setup: str = "",
                    time_limit_s: float = 0.0) -> list[Path]:
    """Write ``folder/<scenario>-<mode>.log`` per scenario and mode, atomically; returns the paths."""
    recs = list(records)
    reg = regrets(recs)
    groups: dict[tuple[str, str], list[RunRecord]] = defaultdict(list)
    for r in recs:
        groups[(r.key.scenario, r.key.mode)].append(r)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for (scenario, mode), rs in groups.items():
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", scenario)
        p = folder / f"{safe}-{mode}.log"
        text = ompl_log_text(f"{scenario}-{mode}", rs, setup=setup, time_limit_s=time_limit_s, regret=reg)
        _write_bytes(p, text.encode("utf-8"))
        paths.append(p)
    return paths
