"""OMPL's benchmark log format, so that Planner Arena can read a vegplan sweep.

:func:`write_ompl_logs` writes one log per (scenario, mode), in the text format
``ompl::tools::Benchmark::saveResultsToStream`` writes (OMPL 1.x and 2.x): a header (library
version, experiment name, host, date, set-up, seed, time and memory limits, run count, total
time), the ``status`` enum, then per planner its name, its "common properties" (the options), the
names and SQL types of the per-run properties, and one line of values per run. The
``ompl_benchmark_statistics`` script shipped with the ompl wheel turns such logs into a Planner
Arena SQLite database (``ompl_benchmark_statistics LOG... -d results.db``).

Planners are named by label (and, in mission mode, ``label[baseline]`` for baselines); each
experiment's runs are its seeds x pairs. Per-run properties: ``time`` (s: as OMPL's
Benchmark, the solve alone, which ``time_limit`` bounds, when the planner reports it apart, as
``ompl_rrtstar``'s ``solve_time_s`` does; otherwise the planning time), ``setup time`` (s: the
rest of the plan call, NaN when not reported), ``plan time`` (s: the whole plan call),
``memory`` (MB: peak resident memory of the solve's process, NaN when not reported), ``solved``,
``status`` (OMPL's planner status numbers: 6 exact solution, 4 timeout, 7 crash, 1/2 invalid
start/goal, 9 infeasible: no path), ``states expanded``, ``solution length`` (m), ``path cost``
(the vegplan cost model), ``seed``, ``pair``, ``wall time``; in mission mode also ``time driven``,
``regret``, ``replans``, ``measurements``, ``replan time median`` (mission mode's ``time`` is
the planning time of the mission, summed).

Progress properties (query mode, Planner Arena's "Progress" tab): for the runs whose record
carries the planner's progress (``ompl_rrtstar``: its best cost each time it improved),
``time`` (s since the solve started), ``best cost`` and ``iterations``, as OMPL's RRT* reports
them. A run without progress gets one sample at its solve time with its path cost, so that every
planner has a curve.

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


_QUERY_PROPS = (("time", "REAL"), ("setup time", "REAL"), ("plan time", "REAL"), ("memory", "REAL"),
                ("solved", "BOOLEAN"), ("status", "ENUM"), ("states expanded", "INTEGER"),
                ("solution length", "REAL"), ("path cost", "REAL"), ("seed", "INTEGER"), ("pair", "INTEGER"),
                ("wall time", "REAL"))
_MISSION_PROPS = _QUERY_PROPS + (("time driven", "REAL"), ("regret", "REAL"), ("replans", "INTEGER"),
                                 ("measurements", "INTEGER"), ("replan time median", "REAL"))


_PROGRESS_PROPS = (("time", "REAL"), ("best cost", "REAL"), ("iterations", "INTEGER"))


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


def _one_line(s: str) -> str:
    return re.sub(r"[\r\n]+", " ", s).strip()


def ompl_log_text(experiment: str, records: Sequence[RunRecord], *, setup: str = "", time_limit_s: float = 0.0,
                  regret: dict[str, float] | None = None, version: str = "") -> str:
    """One experiment's log text (all records of one scenario and mode)."""
    from .. import __version__

    mode = records[0].key.mode if records else "query"
    props = _MISSION_PROPS if mode == "mission" else _QUERY_PROPS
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
        for r in ordered:
            a = _arena(r)
            solve = a.get("solve_time_s", r.time_s) if mode == "query" else r.time_s
            vals: list[Any] = [solve, a.get("setup_time_s", math.nan), r.time_s, a.get("memory_mb", math.nan),
                               r.success, _status(r), r.expansions, r.length_m, r.cost, r.key.seed, r.key.pair,
                               r.wall_s]
            if mode == "mission":
                vals += [r.time_driven_s, regret.get(r.key.id, math.nan), r.replans, r.measurements,
                         r.replan_median_s]
            out.append("".join(f"{_val(v)}; " for v in vals))
        if mode == "query":
            out.append(f"{len(_PROGRESS_PROPS)} progress properties for each run")
            out += [f"{n} {t}" for n, t in _PROGRESS_PROPS]
            out.append(f"{len(ordered)} runs")
            out += [_progress_line(r) for r in ordered]
        out.append(".")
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
