"""A whole benchmark, as ``vegplan bench`` runs it, in one call: :func:`run_bench`.

:func:`checked_request` builds a :class:`~vegplan.bench.request.BenchRequest` whose planner,
simulator and learner names the registry knows (every planner made once with its options, so
that an option ``vegplan run`` refuses is refused here too, before any run); :func:`run_bench`
runs it into a folder:

- ``query`` and ``mission`` modes: the missing runs of the sweep on an executor (this process,
  a process pool, or a Dask cluster: :mod:`vegplan.bench.executors`), each recorded in
  ``OUT/results.sqlite`` as it finishes (:mod:`vegplan.bench.store`), then ``runs.csv``,
  ``summary.csv``, ``summary.json`` and the OMPL logs ``ompl/<scenario>-<mode>.log``;
- ``campaign`` mode: each learner's chain of missions (:mod:`vegplan.bench.campaign`), each
  mission recorded in ``OUT/campaign.sqlite`` as it ends, then ``campaign.csv`` and
  ``campaign.json``.

Pictures are not drawn here: :mod:`vegplan.plot.bench` draws them from the :class:`BenchResult`
(``vegplan bench`` does, unless ``--no-plot``).

Examples
--------
>>> import tempfile
>>> from vegplan.bench import checked_request, load_scenarios, parse_planners, run_bench
>>> scenarios = load_scenarios(["boxed_in"])
>>> req = checked_request(scenarios, parse_planners("astar,dstar_lite"), seeds=2)
>>> result = run_bench(req, tempfile.mkdtemp(), scenarios=scenarios)
>>> result.sweep.executed, result.complete, [row["planner"] for row in result.summary]
(4, True, ['astar', 'dstar_lite'])
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Protocol, Sequence

from ..errors import VegplanError
from .request import BenchError, BenchRequest, Mode, PlannerEntry
from .run import RunRecord, RunTask
from .sweep import SweepResult

if TYPE_CHECKING:
    from ..scenario import Scenario
    from .store import ResultStore

__all__ = ["run_bench", "checked_request", "load_scenarios", "BenchResult", "BenchProgress", "BenchInterrupted",
           "MAX_RUNS", "MAX_SEEDS", "MAX_PAIRS"]

log = logging.getLogger(__name__)

MAX_RUNS = 1_000_000
"""Most runs one sweep may have (scenarios x planners x seeds x pairs or baselines)."""
MAX_SEEDS = 1_000_000
"""Largest number of seeds."""
MAX_PAIRS = 10_000
"""Largest number of random start/goal pairs."""


def load_scenarios(names: Sequence[str]) -> dict[str, Scenario]:
    """The scenarios of a sweep by their names: built-in names or scenario ``.toml`` files.

    Raises
    ------
    BenchError
        When two of them carry one name.
    """
    from ..scenario import load_scenario

    out: dict[str, Scenario] = {}
    for n in names:
        s = load_scenario(n)
        if s.name in out:
            raise BenchError(f"two scenarios are named {s.name!r} ({n}); give each file its own name = \"...\"")
        out[s.name] = s
    return out


def _check_counts(request: BenchRequest) -> int:
    """The number of runs, refused above :data:`MAX_RUNS` before any is listed."""
    seeds, pairs, query = request.seeds, request.pairs, request.mode == "query"
    if not 1 <= seeds <= MAX_SEEDS:
        raise BenchError(f"--seeds must be in [1, {MAX_SEEDS:,}], got {seeds}")
    if not 0 <= pairs <= MAX_PAIRS:
        raise BenchError(f"--pairs must be in [0, {MAX_PAIRS:,}], got {pairs}")
    n_scenarios, n_planners = len(request.scenarios), len(request.planners)
    per_seed = max(pairs, 1) if query else len(request.mission_baselines)
    total = n_scenarios * n_planners * seeds * per_seed
    if total > MAX_RUNS:
        raise BenchError(f"the sweep has {total:,} runs ({n_scenarios} scenarios x {n_planners} planners x {seeds} "
                         f"seeds x {per_seed} {'pairs' if query else 'baselines'}), more than the "
                         f"{MAX_RUNS:,} one sweep may have")
    return total


def _check_planner_options(request: BenchRequest) -> None:
    """Make each planner once with its options, so that an option ``vegplan run`` refuses is a user
    error here too, before any run (not a sweep of crashed runs)."""
    from ..registry import make_planner

    for e in request.planners:
        opts = json.loads(request.options_for(e, 0))
        try:
            planner = make_planner(e.planner, **opts)
        except VegplanError as err:
            raise BenchError(f"--planners {e.label}: {err}") from None
        except (TypeError, ValueError) as err:
            raise BenchError(f"--planners {e.label}: option refused: {err}") from None
        close = getattr(planner, "close", None)
        if callable(close):
            close()


def checked_request(scenarios: Mapping[str, Scenario] | Sequence[str], planners: Sequence[PlannerEntry], *,
                    mode: Mode = "query", seeds: int = 1, pairs: int = 0, baselines: Sequence[str] = ("learning",),
                    simulator: str = "kinematic", learners: Sequence[str] = ()) -> BenchRequest:
    """A :class:`BenchRequest` checked against the registry, before anything runs.

    The simulator (mission and campaign modes) and the learners must be registered; the planners
    that take a ``seed`` option are found from their capabilities (each run gives them its seed,
    unless an option sets one); in query and mission modes the number of runs is bounded
    (:data:`MAX_RUNS`) and every planner is made once with its options.

    Parameters
    ----------
    scenarios : mapping of str to Scenario, or sequence of str
        The scenarios (:func:`load_scenarios`) or their names.
    planners : sequence of PlannerEntry
        :func:`~vegplan.bench.request.parse_planners`.
    mode, seeds, pairs, baselines, simulator, learners
        As :class:`BenchRequest`'s fields; an empty ``baselines`` is ``("learning",)``.

    Raises
    ------
    vegplan.errors.VegplanError
        An unknown name (:class:`~vegplan.errors.UnknownPlannerError`), or a request that cannot
        run (:class:`BenchError`).
    """
    from ..registry import get_registry

    reg = get_registry()
    seeded = frozenset(e.planner for e in planners if "seeded" in reg.planner(e.planner).spec.capabilities)
    if mode in ("mission", "campaign"):
        reg.simulator(simulator)
    for n in learners:
        reg.learner(n)  # an unknown name fails before anything runs
    request = BenchRequest(tuple(scenarios), tuple(planners), mode, seeds, pairs, tuple(baselines) or ("learning",),
                           simulator, seeded, tuple(learners))
    if mode != "campaign":
        _check_counts(request)
        _check_planner_options(request)
    return request


class BenchProgress(Protocol):
    """What :func:`run_bench` tells as a sweep goes (a progress bar; every method may do nothing)."""

    def retrying(self, runs: int) -> None:
        """``runs`` crashed or timed-out runs were forgotten, to run again (``retry_failed``)."""

    def started(self, todo: int, skipped: int, store: Path) -> None:
        """The sweep starts: ``todo`` runs to execute, ``skipped`` already in the ``store`` file."""

    def recorded(self, record: RunRecord) -> None:
        """A run finished and is stored."""

    def stopped(self) -> None:
        """The sweep ended, finished or not (before its executor is shut down)."""


class BenchInterrupted(KeyboardInterrupt):
    """A sweep or a campaign interrupted (Ctrl-C): what finished is stored; the same call again
    resumes.

    Attributes
    ----------
    recorded : int
        Runs (a campaign's missions) in the store.
    store : Path
        The store file (``OUT/results.sqlite``, a campaign's ``OUT/campaign.sqlite``).
    """

    def __init__(self, recorded: int, store: Path) -> None:
        super().__init__(f"interrupted; {recorded} runs are in {store}")
        self.recorded, self.store = recorded, store


@dataclass(frozen=True)
class BenchResult:
    """What :func:`run_bench` did and wrote.

    Attributes
    ----------
    request : BenchRequest
    out_dir : Path
        The folder of every file written.
    info : dict
        The sweep's description (``summary.json``'s ``sweep``: scenarios, planners, mode, counts,
        time limit, executor, ``wall_s``), or the campaign's (scenarios, learners, seeds,
        simulator).
    summary : list of dict
        One row per planner (and baseline) of a sweep (:func:`~vegplan.bench.report.summarize`),
        or per learner and mission index of a campaign.
    wall_s : float
        Wall-clock seconds the runs took.
    records : tuple of RunRecord
        A sweep's runs, all of them (also those recorded before), in the request's order.
    rows : tuple of dict
        A campaign's missions (:func:`~vegplan.bench.campaign.run_campaign`).
    sweep : SweepResult, optional
        A sweep's counts (executed, skipped, failed, lost); None for a campaign.
    tables : tuple of Path
        The tables written (CSV, JSON).
    ompl_logs : tuple of Path
        A sweep's OMPL benchmark logs.
    store : Path, optional
        A sweep's result store (``results.sqlite``).
    """

    request: BenchRequest
    out_dir: Path
    info: dict[str, Any]
    summary: list[dict[str, Any]]
    wall_s: float
    records: tuple[RunRecord, ...] = ()
    rows: tuple[dict[str, Any], ...] = ()
    sweep: SweepResult | None = None
    tables: tuple[Path, ...] = field(default_factory=tuple)
    ompl_logs: tuple[Path, ...] = field(default_factory=tuple)
    store: Path | None = None

    @property
    def complete(self) -> bool:
        """Every run of the sweep is recorded (none lost with its worker: else run it again)."""
        return self.sweep is None or self.sweep.lost == 0


def _check_out(out: Path) -> None:
    from .._io import check_output_path

    check_output_path(out, "--out", folder=True, error=BenchError)


def run_bench(request: BenchRequest, out_dir: str | os.PathLike[str], *,
              scenarios: Mapping[str, Scenario] | None = None, jobs: int = 1, cluster: str | None = None,
              cluster_timeout_s: float = 10.0, time_limit_s: float | None = None, sim_time_limit_s: float = 600.0,
              retry_failed: bool = False, setup: str = "", progress: BenchProgress | None = None,
              memory_limit_mb: float | None = None) -> BenchResult:
    """Run a benchmark into ``out_dir`` as ``vegplan bench`` does (see the module notes).

    A sweep (``query``, ``mission``) resumes: the runs already in ``out_dir/results.sqlite`` are
    not run again; so does a campaign, with the missions in ``out_dir/campaign.sqlite``.

    Parameters
    ----------
    request : BenchRequest
        What to run (:func:`checked_request` checks it against the registry first).
    out_dir : str or path-like
        The output folder (created).
    scenarios : mapping of str to Scenario, optional
        The request's scenarios by name; default: each name loaded (:func:`load_scenarios`).
    jobs : int
        Local worker processes (capped at the runs to execute and the CPUs), long-lived: each
        runs one run after the other, and is replaced when a run kills it.
    cluster : str, optional
        A Dask scheduler's address (``tcp://host:port``; the ``cluster`` extra) to run a sweep on
        instead of local processes.
    cluster_timeout_s : float
        Seconds to reach the scheduler.
    time_limit_s : float, optional
        Wall-clock seconds a run may take before it is killed and recorded as a timeout
        (default 60 in query mode, 600 in mission mode).
    sim_time_limit_s : float
        Simulated seconds before a mission gives up.
    retry_failed : bool
        Run the recorded crashed or timed-out runs again.
    setup : str
        The experiment's description in the OMPL logs (``vegplan bench`` gives its command line).
    progress : BenchProgress, optional
        Told as the sweep goes.
    memory_limit_mb : float, optional
        Resident memory a local worker may use (MB) before it is killed and its run recorded as
        crashed (default: 80 % of the machine's memory shared by the workers).

    Returns
    -------
    BenchResult

    Raises
    ------
    BenchError
        A request or folder that cannot be used.
    BenchInterrupted
        On Ctrl-C, once the executor is shut down; what finished is stored.
    """
    if jobs < 1:
        raise BenchError(f"--jobs must be >= 1, got {jobs}")
    out = Path(out_dir)
    _check_out(out)
    if scenarios is None:
        scenarios = load_scenarios(request.scenarios)
    missing = [n for n in request.scenarios if n not in scenarios]
    if missing:
        raise BenchError(f"scenarios {missing} are not given (scenarios= has {sorted(scenarios)})")
    if request.mode == "campaign":
        return _run_campaign(request, out, scenarios, jobs=jobs, sim_time_limit_s=sim_time_limit_s,
                             shown=os.fspath(out_dir), memory_limit_mb=memory_limit_mb, time_limit_s=time_limit_s)
    _check_counts(request)
    limit = time_limit_s if time_limit_s is not None else (60.0 if request.mode == "query" else 600.0)
    tasks = [RunTask(k, scenarios[k.scenario], limit, sim_time_limit_s) for k in request.expand()]
    return _run_sweep(request, out, scenarios, tasks, limit, jobs=jobs, cluster=cluster,
                      cluster_timeout_s=cluster_timeout_s, retry_failed=retry_failed, setup=setup, progress=progress,
                      memory_limit_mb=memory_limit_mb)


def _keep_scenarios(store: ResultStore, scenarios: Mapping[str, Scenario]) -> None:
    from ..generate import scenario_to_toml

    for name, s in scenarios.items():
        try:
            store.put_scenario(name, scenario_to_toml(s))
        except ValueError as e:  # a static map layer: the store keeps no copy of this one
            log.info("%s", e)


def _run_sweep(request: BenchRequest, out: Path, scenarios: Mapping[str, Scenario], tasks: list[RunTask],
               limit: float, *, jobs: int, cluster: str | None, cluster_timeout_s: float, retry_failed: bool,
               setup: str, progress: BenchProgress | None, memory_limit_mb: float | None) -> BenchResult:
    from .executors import sweep_executor
    from .store import ResultStore
    from .sweep import STALL_MARGIN_S, run_sweep, workers_die_with_parent

    with ResultStore(out) as store:
        _keep_scenarios(store, {n: scenarios[n] for n in request.scenarios})
        if retry_failed:
            n = store.forget(("crashed", "timeout"))
            if n and progress is not None:
                progress.retrying(n)
        done = store.finished()
        on_start = None if progress is None else (lambda todo, skipped: progress.started(todo, skipped, store.path))
        try:
            with sweep_executor(sum(t.key.id not in done for t in tasks), jobs=jobs, cluster=cluster,
                                cluster_timeout_s=cluster_timeout_s, memory_limit_mb=memory_limit_mb
                                ) as (executor, executor_name):
                t0 = time.perf_counter()
                try:
                    with workers_die_with_parent():
                        res = run_sweep(tasks, store, executor, on_record=None if progress is None else
                                        progress.recorded, on_start=on_start, stall_timeout_s=limit + STALL_MARGIN_S)
                finally:
                    if progress is not None:
                        progress.stopped()
        except KeyboardInterrupt:
            raise BenchInterrupted(len(store), store.path) from None
        wall = time.perf_counter() - t0
        order = {t.key.id: i for i, t in enumerate(tasks)}
        records = sorted(store.records(order), key=lambda r: order[r.key.id])
        store_path = store.path
    info = {"scenarios": list(request.scenarios), "planners": [e.__dict__ for e in request.planners],
            "mode": request.mode, "seeds": request.seeds, "pairs": request.pairs,
            "baselines": list(request.mission_baselines) if request.mode == "mission" else [],
            "simulator": request.simulator if request.mode == "mission" else None, "time_limit_s": limit,
            "total": res.total, "skipped": res.skipped, "executed": res.executed, "failed": res.failed,
            "lost": res.lost, "wall_s": wall, "executor": executor_name}
    return _write_sweep(BenchResult(request, out, info, [], wall, tuple(records), sweep=res, store=store_path),
                        setup=setup, time_limit_s=limit)


def _write_sweep(result: BenchResult, *, setup: str, time_limit_s: float) -> BenchResult:
    """The sweep's tables and OMPL logs, written; the result with its summary and file names."""
    import dataclasses

    from .ompl_log import write_ompl_logs
    from .report import summarize, write_csv, write_json

    out, records = result.out_dir, list(result.records)
    summary = summarize(records)
    runs = [r.to_dict() for r in records]
    write_csv(out / "runs.csv", runs)
    write_csv(out / "summary.csv", summary)
    write_json(out / "summary.json", {"sweep": result.info, "summary": summary, "runs": runs})
    logs = write_ompl_logs(out / "ompl", records, setup=setup, time_limit_s=time_limit_s)
    return dataclasses.replace(result, summary=summary, tables=(out / "summary.csv", out / "runs.csv",
                                                                out / "summary.json"), ompl_logs=tuple(logs))


def _run_campaign(request: BenchRequest, out: Path, scenarios: Mapping[str, Scenario], *, jobs: int,
                  sim_time_limit_s: float, shown: str, memory_limit_mb: float | None = None,
                  time_limit_s: float | None = None) -> BenchResult:
    """The campaign of a request (``mode="campaign"``): run on worker processes, each mission
    recorded in ``OUT/campaign.sqlite`` as it ends (resumed when run again), then write its rows
    and summary (``shown``: the folder as given, for the messages)."""
    from .campaign import CampaignStore, run_campaign, summarize_campaign, write_campaign
    from .executors import local_jobs
    from .sweep import workers_die_with_parent
    from .workers import WorkerPool

    learners = request.learners
    if not learners:
        from ..learners.base import DEFAULT_LEARNER

        learners = (DEFAULT_LEARNER,)
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {shown}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BenchError(f"--out {shown}: cannot create the folder ({e.strerror or e})") from None
    t0 = time.perf_counter()
    seeds = request.seeds
    n = local_jobs(int(jobs), len(learners) * seeds + len(request.scenarios) * seeds)
    with CampaignStore(out) as store, workers_die_with_parent():
        try:
            rows = run_campaign([scenarios[s] for s in request.scenarios], learners, seeds=seeds,
                                planner=request.planners[0], simulator=request.simulator,
                                time_limit_s=float(sim_time_limit_s),
                                executor=WorkerPool(n, memory_limit_mb=memory_limit_mb), store=store,
                                wall_limit_s=600.0 if time_limit_s is None else float(time_limit_s))
        except KeyboardInterrupt:  # the finished missions are in the store: the same call resumes
            raise BenchInterrupted(len(store), store.path) from None
    wall = time.perf_counter() - t0
    summary = summarize_campaign(rows)
    info = {"scenarios": list(request.scenarios), "learners": list(learners), "seeds": seeds,
            "simulator": request.simulator}
    files = write_campaign(out, rows, summary, info)
    return BenchResult(request, out, info, summary, wall, rows=tuple(rows), tables=tuple(files))
