"""Comparison benchmarks: planners and missions side by side on the same worlds.

- :mod:`~vegplan.bench.request`: what a sweep asks for, expanded into run keys;
- :mod:`~vegplan.bench.run`: execute one run (query or mission); never raises;
- :mod:`~vegplan.bench.store`: ``DIR/results.sqlite``, a row per run as it finishes; resume;
- :mod:`~vegplan.bench.sweep`: run the missing keys on an executor;
- :mod:`~vegplan.bench.executors`: the executor a sweep asks for (local worker processes or a
  Dask cluster: the only module that imports Dask, and only for a cluster);
- :mod:`~vegplan.bench.workers`: long-lived worker processes, replaced when a run kills them;
- :mod:`~vegplan.bench.report`: per-planner summary, console table, CSV, JSON;
- :mod:`~vegplan.bench.ompl_log`: OMPL's benchmark log format (Planner Arena);
- :mod:`~vegplan.bench.campaign`: missions in a row on one site's fields, beliefs carried;
- :mod:`~vegplan.bench.runner`: :func:`run_bench`, the whole of ``vegplan bench`` in one call.

The ``vegplan bench`` and ``vegplan generate`` commands are :mod:`vegplan.cli.bench` and
:mod:`vegplan.cli.generate`; the pictures are :mod:`vegplan.plot.bench` (which imports this
package, never the reverse).

Examples
--------
>>> import tempfile
>>> from vegplan.bench import BenchRequest, ResultStore, RunTask, parse_planners, run_sweep
>>> from vegplan import load_scenario
>>> s = load_scenario("boxed_in")
>>> req = BenchRequest((s.name,), parse_planners("astar,dstar_lite"), seeds=2)
>>> with ResultStore(tempfile.mkdtemp()) as store:
...     res = run_sweep([RunTask(k, s) for k in req.expand()], store)
...     statuses = sorted({r.status for r in store.records()})
>>> res.executed, statuses
(4, ['ok'])
"""

from __future__ import annotations

from .request import BenchError, BenchRequest, Mode, PlannerEntry, RunKey, parse_planners
from .report import format_table, regrets, summarize
from .run import RunRecord, RunTask, execute
from .runner import BenchInterrupted, BenchProgress, BenchResult, checked_request, load_scenarios, run_bench
from .store import ResultStore
from .sweep import SweepResult, run_sweep

__all__ = ["BenchError", "BenchRequest", "Mode", "PlannerEntry", "RunKey", "parse_planners", "RunRecord", "RunTask",
           "execute", "ResultStore", "SweepResult", "run_sweep", "format_table", "regrets", "summarize",
           "run_bench", "checked_request", "load_scenarios", "BenchResult", "BenchProgress", "BenchInterrupted"]
