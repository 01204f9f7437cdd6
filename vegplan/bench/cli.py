"""The ``vegplan bench`` and ``vegplan generate`` commands.

:func:`add_parsers` adds both to the ``vegplan`` command line's subparsers; :func:`main` runs them
on their own (``python -m vegplan.bench.cli bench ...``). The command builds the executor: a
process pool (``--jobs``), or a Dask cluster's (``--cluster tcp://host:port``, the ``cluster``
extra); the rest of :mod:`vegplan.bench` never imports Dask.

Exit status of ``bench``: 0 when every run of the sweep is recorded (runs that crashed or timed
out are recorded outcomes), 1 when some were lost with their worker (run the command again), 2
for a user error, 130 when interrupted (what finished is kept; run the command again to resume).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import logging
import math
import os
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Sequence

from ..cli_common import ExitCode
from ..errors import VegplanError
from .request import MODES, BenchError, BenchRequest, parse_planners
from .run import RunRecord, RunTask

__all__ = ["add_parsers", "main", "cmd_bench", "cmd_generate"]

log = logging.getLogger("vegplan")

# a sweep with runs lost to a worker is incomplete (1): run it again to finish it
EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INTERRUPTED = (ExitCode.OK, ExitCode.NO_PATH, ExitCode.USAGE_ERROR,
                                                         ExitCode.INTERRUPTED)


MAX_GENERATE_COUNT = 100_000
"""Most scenarios one ``vegplan generate`` writes."""


def _check_output_path(path: Path, what: str, *, folder: bool) -> None:
    """:func:`vegplan._io.check_output_path`, refusing with a :class:`BenchError`."""
    from .._io import check_output_path

    check_output_path(path, what, folder=folder, error=BenchError)


def _positive(kind: type, what: str):  # argparse type: a positive number
    def conv(s: str) -> Any:
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, got {s!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{what} must be > 0, got {s!r}")
        return v
    return conv


def _load_scenarios(names: Sequence[str]) -> dict[str, Any]:
    from ..scenario import load_scenario

    out: dict[str, Any] = {}
    for n in names:
        s = load_scenario(n)
        if s.name in out:
            raise BenchError(f"two scenarios are named {s.name!r} ({n}); give each file its own name = \"...\"")
        out[s.name] = s
    return out


def _connect_cluster(address: str, timeout: float) -> Any:
    """A Dask client of the scheduler at ``address``, connected within ``timeout`` seconds (plus 5)
    whatever the peer does: Dask's own ``timeout`` bounds the connection, not the handshake, so a
    server that accepts and never answers (or an HTTP server, whose reply Dask reads as a message
    length) would block or exhaust memory. The connection runs in a daemon thread, given up on at
    the deadline."""
    try:
        from distributed import Client
    except ImportError:
        raise BenchError("--cluster needs Dask distributed: pip install 'vegplan[cluster]'") from None
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = Client(address, timeout=timeout)
        except BaseException as e:  # noqa: BLE001 - whatever a foreign peer makes Dask raise (MemoryError, ...)
            box["error"] = e

    thread = threading.Thread(target=connect, name="vegplan-cluster-connect", daemon=True)
    thread.start()
    thread.join(timeout + 5.0)
    if thread.is_alive():
        raise BenchError(f"--cluster {address}: cannot reach the scheduler: nothing answered as a Dask scheduler "
                         f"within {timeout + 5.0:g} s (a server that accepts connections but does not speak Dask)")
    if "error" in box:
        e = box["error"]
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise e
        raise BenchError(f"--cluster {address}: cannot reach the scheduler ({type(e).__name__}: "
                         f"{' '.join(str(e).split())[:160]})") from None
    return box["client"]


def _local_jobs(requested: int, runs: int) -> int:
    """``--jobs`` capped at the runs to execute and the CPUs this process may use."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    jobs = max(1, min(requested, runs, cpus))
    if jobs < requested:
        log.info("--jobs %d capped at %d (%d runs to execute, %d CPUs)", requested, jobs, runs, cpus)
    return jobs


def _executor(args: argparse.Namespace, runs: int) -> tuple[cf.Executor | None, Any, str]:
    """The executor, what to close after it (a Dask client) and its description."""
    if args.cluster:
        client = _connect_cluster(args.cluster, args.cluster_timeout)
        return client.get_executor(pure=False), client, f"dask {args.cluster}"
    jobs = _local_jobs(args.jobs, runs)
    if jobs <= 1:
        return None, None, "processes x 1"
    return cf.ProcessPoolExecutor(jobs), None, f"processes x {jobs}"


MAX_RUNS = 1_000_000
"""Most runs one sweep may have (scenarios x planners x seeds x pairs or baselines)."""
MAX_SEEDS = 1_000_000
"""Largest ``--seeds``."""
MAX_PAIRS = 10_000
"""Largest ``--pairs``."""


def _check_counts(args: argparse.Namespace, n_scenarios: int, n_planners: int, n_baselines: int) -> int:
    """The number of runs, refused above :data:`MAX_RUNS` before any is listed."""
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise BenchError(f"--seeds must be in [1, {MAX_SEEDS:,}], got {args.seeds}")
    if not 0 <= args.pairs <= MAX_PAIRS:
        raise BenchError(f"--pairs must be in [0, {MAX_PAIRS:,}], got {args.pairs}")
    per_seed = max(args.pairs, 1) if args.mode == "query" else n_baselines
    total = n_scenarios * n_planners * args.seeds * per_seed
    if total > MAX_RUNS:
        raise BenchError(f"the sweep has {total:,} runs ({n_scenarios} scenarios x {n_planners} planners x {args.seeds} "
                         f"seeds x {per_seed} {'pairs' if args.mode == 'query' else 'baselines'}), more than the "
                         f"{MAX_RUNS:,} one sweep may have")
    return total


def _check_planner_options(entries: Sequence[Any], req: Any) -> None:
    """Make each planner once with its options, so that an option ``vegplan run`` refuses is a user
    error here too, before any run (not a sweep of crashed runs)."""
    from ..registry import make_planner

    for e in entries:
        opts = json.loads(req.options_for(e, 0))
        try:
            planner = make_planner(e.planner, **opts)
        except VegplanError as err:
            raise BenchError(f"--planners {e.label}: {err}") from None
        except (TypeError, ValueError) as err:
            raise BenchError(f"--planners {e.label}: option refused: {err}") from None
        close = getattr(planner, "close", None)
        if callable(close):
            close()


def _progress_bar(total: int, quiet: bool) -> Any:
    """A tqdm bar on stderr: runs done of the runs to execute, the rate and the time left."""
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="vegplan bench", disable=quiet, file=sys.stderr, dynamic_ncols=True,
                smoothing=0.1)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run (or resume) a sweep, then write its table, CSV, JSON, OMPL logs and pictures."""
    from ..generate import scenario_to_toml
    from ..registry import get_registry
    from .ompl_log import write_ompl_logs
    from .report import format_table, summarize, write_csv, write_json
    from .store import ResultStore
    from .sweep import STALL_MARGIN_S, run_sweep, workers_die_with_parent

    if args.jobs < 1:
        raise BenchError(f"--jobs must be >= 1, got {args.jobs}")
    out = Path(args.out)
    _check_output_path(out, "--out", folder=True)
    scenarios = _load_scenarios(args.scenario)
    entries = parse_planners(args.planners, args.option)
    reg = get_registry()
    seeded = frozenset(e.planner for e in entries if "seeded" in reg.planner(e.planner).spec.capabilities)
    if args.mode in ("mission", "campaign"):
        reg.simulator(args.sim)
    baselines = tuple(b.strip() for b in args.baselines.split(",") if b.strip())
    learners = tuple(n.strip() for n in (args.learners or "").split(",") if n.strip())
    for n in learners:
        reg.learner(n)  # an unknown name fails before anything runs
    if args.mode == "campaign":
        return _cmd_campaign(args, scenarios, entries, learners)
    req = BenchRequest(tuple(scenarios), entries, args.mode, args.seeds, args.pairs, baselines or ("learning",),
                       args.sim, seeded, learners)
    _check_counts(args, len(scenarios), len(entries), len(req.mission_baselines))
    _check_planner_options(entries, req)
    limit = args.time_limit if args.time_limit is not None else (60.0 if args.mode == "query" else 600.0)
    tasks = [RunTask(k, scenarios[k.scenario], limit, args.sim_time_limit) for k in req.expand()]
    quiet = args.quiet or args.json
    with ResultStore(out) as store:
        for name, s in scenarios.items():
            try:
                store.put_scenario(name, scenario_to_toml(s))
            except ValueError as e:  # a static map layer: the store keeps no copy of this one
                log.info("%s", e)
        if args.retry_failed:
            n = store.forget(("crashed", "timeout"))
            if n and not quiet:
                print(f"vegplan bench: running {n} crashed or timed-out runs again", file=sys.stderr)
        done = store.finished()
        executor, client, executor_name = _executor(args, sum(t.key.id not in done for t in tasks))
        bar: Any = None
        failures = 0

        def on_start(todo: int, skipped: int) -> None:
            nonlocal bar
            if skipped and not quiet:
                print(f"vegplan bench: {skipped} of {todo + skipped} runs already in {store.path}; "
                      f"running the other {todo}", file=sys.stderr)
            bar = _progress_bar(todo, quiet)

        def on_record(rec: RunRecord) -> None:
            nonlocal failures
            failures += rec.status in ("crashed", "timeout")
            bar.set_postfix(failures=failures, refresh=False)
            bar.update(1)
            if rec.status == "crashed" and not quiet:
                bar.write(f"  crashed: {rec.key.scenario} {rec.key.label} seed {rec.key.seed}: {rec.error}")

        t0 = time.perf_counter()
        try:
            with workers_die_with_parent():
                res = run_sweep(tasks, store, executor, on_record=on_record, on_start=on_start,
                                stall_timeout_s=limit + STALL_MARGIN_S)
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            print(f"vegplan bench: interrupted; {len(store)} runs are in {store.path}: run the same command "
                  f"again to resume", file=sys.stderr)
            return EXIT_INTERRUPTED
        finally:
            if bar is not None:
                bar.close()
            if isinstance(executor, cf.ProcessPoolExecutor):
                executor.shutdown(wait=True, cancel_futures=True)
            elif executor is not None:  # Dask's takes no cancel_futures (the sweep cancelled what it left)
                executor.shutdown(wait=False)  # waiting would wait on a scheduler that stopped answering
            if client is not None:
                try:
                    client.close(timeout=args.cluster_timeout)
                except Exception as e:  # noqa: BLE001 - a scheduler gone or silent: the results are stored
                    log.warning("--cluster %s: closing the client: %s: %s", args.cluster, type(e).__name__, e)
        wall = time.perf_counter() - t0
        order = {t.key.id: i for i, t in enumerate(tasks)}
        records = sorted(store.records(order), key=lambda r: order[r.key.id])
    summary = summarize(records)
    write_csv(out / "runs.csv", [r.to_dict() for r in records])
    write_csv(out / "summary.csv", summary)
    info = {"scenarios": list(scenarios), "planners": [e.__dict__ for e in entries], "mode": args.mode,
            "seeds": args.seeds, "pairs": args.pairs, "baselines": list(req.mission_baselines) if args.mode ==
            "mission" else [], "simulator": args.sim if args.mode == "mission" else None, "time_limit_s": limit,
            "total": res.total, "skipped": res.skipped, "executed": res.executed, "failed": res.failed,
            "lost": res.lost, "wall_s": wall,
            "executor": executor_name}
    write_json(out / "summary.json", {"sweep": info, "summary": summary, "runs": [r.to_dict() for r in records]})
    setup = " ".join(["vegplan", *sys.argv[1:]]) if args.command_line is None else args.command_line
    logs = write_ompl_logs(out / "ompl", records, setup=setup, time_limit_s=limit)
    pictures: list[Path] = []
    if not args.no_plot:
        from ..plot.bench import plot_sweep

        pictures = plot_sweep(out, records, scenarios)
    if args.json:
        sys.stdout.write(json.dumps({"sweep": info, "summary": summary},
                                    default=lambda o: None) .replace("NaN", "null") + "\n")
    else:
        print(format_table(summary))
        print(f"\n{res.executed} runs executed ({res.failed} crashed or timed out), {res.skipped} already recorded"
              + (f", {res.lost} lost (run again)" if res.lost else "") + f", {wall:.1f} s wall")
        print(f"results   {store.path}\ntables    {out / 'summary.csv'}, {out / 'runs.csv'}, {out / 'summary.json'}")
        print(f"OMPL logs {', '.join(str(p) for p in logs)}  (ompl_benchmark_statistics LOG... -d arena.db)")
        if pictures:
            print(f"pictures  {', '.join(str(p) for p in pictures)}")
    return EXIT_OK if res.lost == 0 else EXIT_INCOMPLETE


def _cmd_campaign(args: argparse.Namespace, scenarios: dict[str, Any], entries: Sequence[Any],
                  learners: Sequence[str]) -> int:
    """``vegplan bench --mode campaign``: run, then write the rows, the summary and the picture."""
    from .campaign import InlineExecutor, run_campaign, summarize_campaign, write_campaign

    if len(entries) != 1:
        raise BenchError(f"a campaign runs one planner, got {len(entries)} (--planners NAME)")
    if not learners:
        from ..mission.learners import DEFAULT_LEARNER

        learners = (DEFAULT_LEARNER,)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {args.out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BenchError(f"--out {args.out}: cannot create the folder ({e.strerror or e})") from None
    t0 = time.perf_counter()
    jobs = max(1, min(int(args.jobs), len(learners) * args.seeds + len(scenarios) * args.seeds))
    with cf.ProcessPoolExecutor(jobs) if jobs > 1 else InlineExecutor() as ex:
        rows = run_campaign(list(scenarios.values()), learners, seeds=args.seeds, planner=entries[0],
                            simulator=args.sim, time_limit_s=float(args.sim_time_limit), executor=ex)
    summary = summarize_campaign(rows)
    files = write_campaign(out, rows, summary, {"scenarios": list(scenarios), "learners": list(learners),
                                                "seeds": args.seeds, "simulator": args.sim})
    picture = None
    if not args.no_plot:
        from ..plot.bench import plot_campaign

        picture = out / "campaign-regret.png"
        plot_campaign(picture, rows)
    if args.json:
        sys.stdout.write(json.dumps({"summary": summary}).replace("Infinity", "null").replace("NaN", "null") + "\n")
        return EXIT_OK
    print("| learner | mission | campaigns | median regret | worst regret | measurements | bounds |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in summary:
        print(f"| {r['learner']} | {r['mission']} | {r['campaigns']} | {r['median_regret']:.3f} | "
              f"{r['worst_regret']:.3f} | {r['measurements']:.1f} | {r['bounds']:.1f} |")
    print(f"\n{len(rows)} missions of {len(learners)} learners x {args.seeds} seeds, {time.perf_counter() - t0:.1f} s wall")
    print(f"tables    {files[0]}, {files[1]}" + (f"\npicture   {picture}" if picture else ""))
    return EXIT_OK


def _size(s: str) -> tuple[float, float]:
    w, sep, h = s.lower().partition("x")
    try:
        size = (float(w), float(h)) if sep else (float(w), float(w))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like WIDTHxHEIGHT in metres (40x30), got {s!r}") from None
    return size


def _mix(s: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in s.split(","):
        k, sep, v = item.partition("=")
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"mix must look like grass=0.6,bush=0.3,tree=0.1, got {s!r}") from None
        if not sep:
            raise argparse.ArgumentTypeError(f"mix must look like grass=0.6,bush=0.3,tree=0.1, got {s!r}")
    return out


def cmd_generate(args: argparse.Namespace) -> int:
    """Write ``--count`` random scenarios (seeds ``seed`` on) as TOML."""
    from ..generate import generate_scenario, write_scenario

    out = Path(args.out)
    if not 1 <= args.count <= MAX_GENERATE_COUNT:
        raise BenchError(f"--count must be in [1, {MAX_GENERATE_COUNT:,}], got {args.count}")
    if not 0 <= args.seed or args.seed + args.count > 2**63:
        raise BenchError(f"--seed must be an integer in [0, 2**63 - count), got {args.seed}")
    single = args.count == 1 and out.suffix == ".toml"
    if single:
        if not out.parent.is_dir():
            raise BenchError(f"{out}: folder {out.parent} does not exist")
        _check_output_path(out, "OUT", folder=False)
        targets: Any = [(args.seed, out)]
    else:
        if out.suffix == ".toml":
            raise BenchError(f"{out}: with --count {args.count} give a folder, not a .toml file")
        _check_output_path(out, "OUT", folder=True)
        targets = [(args.seed + i, out / f"{args.name or 'random'}-{args.seed + i}.toml") for i in range(args.count)]
    site = args.site
    if site is not None:  # one site's fields: mission k has seed site * 1000 + k, the site's priors
        if not 0 <= site < 2**53:
            raise BenchError(f"--site must be an integer in [0, 2**53), got {site}")
        targets = [(site * 1000 + k, out if single else out / f"site-{site}-{k}.toml")
                   for k in range(1, args.count + 1)]
    made = single
    for seed, path in targets:
        name = (args.name if single else f"{args.name}-{seed}") if args.name else None
        if site is not None and not args.name:
            name = f"site-{site}-{seed - site * 1000}"
        try:
            s = generate_scenario(seed, size_m=args.size, density=args.density, mix=args.mix, priors=args.priors,
                                  belts=args.belts, resolution=args.resolution, patch_radius_m=args.patch_radius,
                                  name=name, prior_seed=site)
        except ValueError as e:  # every argument is checked before anything is drawn, or a file written
            raise BenchError(str(e)) from None
        if not made:  # the folder, once the first scenario is there to go in it
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise BenchError(f"{out}: cannot create the folder ({e.strerror or e})") from None
            made = True
        try:
            write_scenario(path, s)
        except ValueError as e:
            raise BenchError(f"{path}: {e}") from None
        print(f"{path}: {s.description}")
    return EXIT_OK


def add_parsers(subparsers: Any) -> None:
    """Add ``bench`` and ``generate`` to the ``vegplan`` command line's subparsers."""
    from ..generate import PRIORS

    b = subparsers.add_parser(
        "bench", help="compare planners on the same worlds: queries or whole missions, resumable",
        description="Run planners x scenarios x seeds (x random start/goal pairs, or x baselines) and report per "
                    "planner: planning time, states expanded, path length and cost, success; in mission mode also "
                    "time driven, regret against the oracle, replans. Every run is a row of OUT/results.sqlite, "
                    "written as it finishes: the same command again skips the finished runs.")
    b.add_argument("scenario", nargs="+", help="built-in scenario names or scenario .toml files")
    b.add_argument("--planners", default="astar,dstar_lite",
                   help="comma-separated planners, each NAME or LABEL=NAME (one planner twice under two labels); "
                        "default astar,dstar_lite")
    b.add_argument("-o", "--option", action="append", default=[], metavar="LABEL.KEY=VALUE",
                   help="a planner option, repeatable (astar.heuristic_weight=1.5); values are JSON literals or text")
    b.add_argument("--mode", choices=MODES + ("campaign",), default="query",
                   help="query: one plan per world (default); mission: a whole learning mission per world; "
                        "campaign: the scenarios as one site's missions in order, beliefs carried from each to "
                        "the next, regret by mission index per learner")
    b.add_argument("--learners", default=None, metavar="A,B",
                   help="mission and campaign modes: the learners to compare (see `vegplan plugins`; default the "
                        "default learner)")
    b.add_argument("--sim", default="kinematic", help="mission mode: the simulator (default kinematic)")
    b.add_argument("--baselines", default="learning",
                   help="mission mode: comma-separated, of learning, prior-only, obstacle-layer, oracle "
                        "(default learning; the oracle always runs, regret is measured against it)")
    b.add_argument("--seeds", type=int, default=1, metavar="N", help="seeds 0..N-1 (default 1)")
    b.add_argument("--pairs", type=int, default=0, metavar="K",
                   help="query mode: K random start/goal pairs per seed instead of the scenario's own (default 0)")
    b.add_argument("--time-limit", type=_positive(float, "--time-limit"), default=None, metavar="S",
                   help="wall-clock seconds a run may take before it is killed and recorded as a timeout "
                        "(default 60 in query mode, 600 in mission mode)")
    b.add_argument("--sim-time-limit", type=_positive(float, "--sim-time-limit"), default=600.0, metavar="S",
                   help="mission mode: simulated seconds before a mission gives up (default 600)")
    b.add_argument("--out", default="bench-results", metavar="DIR",
                   help="folder of results.sqlite, the tables, OMPL logs and pictures (default bench-results)")
    b.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="J",
                   help=f"local worker processes (default: the CPU count, {os.cpu_count() or 1})")
    b.add_argument("--cluster", metavar="ADDR", help="run on a Dask distributed scheduler (tcp://host:port) "
                   "instead of local processes (pip install 'vegplan[cluster]')")
    b.add_argument("--cluster-timeout", type=_positive(float, "--cluster-timeout"), default=10.0,
                   help=argparse.SUPPRESS)
    b.add_argument("--retry-failed", action="store_true", help="run the recorded crashed or timed-out runs again")
    b.add_argument("--no-plot", action="store_true", help="write no pictures")
    b.add_argument("--json", action="store_true", help="print the summary as JSON instead of the table")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_bench, command_line=None)

    g = subparsers.add_parser("generate", help="write seeded random vegetation scenarios (TOML)",
                              description="Write random vegetation fields as scenario TOML files that `vegplan run`, "
                                          "`vegplan plan` and `vegplan bench` read; same seed, same field.")
    g.add_argument("out", help="the .toml file to write, or a folder with --count N")
    g.add_argument("--seed", type=int, default=0, help="seed (default 0); with --count N, seeds seed..seed+N-1")
    g.add_argument("--count", type=int, default=1, help="how many scenarios (default 1)")
    g.add_argument("--site", type=int, default=None, metavar="S",
                   help="write the --count fields of site S for a campaign (`vegplan bench --mode campaign`): same "
                        "types, true costs and priors, new layouts, named site-S-1, site-S-2, ... (--seed is unused)")
    g.add_argument("--size", type=_size, default=(40.0, 30.0), metavar="WxH", help="field size in m (default 40x30)")
    g.add_argument("--density", type=float, default=4.0, help="obstacles per 100 m^2 (default 4; field has ~9)")
    g.add_argument("--mix", type=_mix, default=None, metavar="TYPE=W,...",
                   help="relative frequency of grass, bush, tree, rock (default grass=0.55,bush=0.3,tree=0.1,rock=0.05)")
    g.add_argument("--priors", choices=PRIORS, default="right",
                   help="the priors: right (near the truth, default), swapped (grass and bush), pessimistic "
                        "(vegetation near-lethal), optimistic (vegetation free), random")
    g.add_argument("--belts", type=int, default=0, help="obstacles in K bands across the way (default 0: anywhere)")
    g.add_argument("--resolution", type=_positive(float, "--resolution"), default=0.2, help="cell size in m (0.2)")
    g.add_argument("--patch-radius", type=_positive(float, "--patch-radius"), default=2.0,
                   help="mean radius of grass and bush patches in m (default 2)")
    g.add_argument("--name", help="scenario name (default random-<seed>)")
    g.set_defaults(func=cmd_generate)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bench`` or ``generate`` as the ``vegplan`` command line does (one-line errors, exit 2)."""
    p = argparse.ArgumentParser(prog="vegplan", description="vegplan benchmarks and scenario generation")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = p.add_subparsers(dest="command", required=True)
    add_parsers(sub)
    args = p.parse_args(argv)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    warnings.simplefilter("default")
    try:
        return int(args.func(args))
    except VegplanError as e:
        print(f"vegplan: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:
        print(f"vegplan: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
