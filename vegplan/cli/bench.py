"""``vegplan bench``: planners compared on the same worlds (queries, whole missions, or campaigns).

The command parses its arguments into a :class:`~vegplan.bench.BenchRequest`, runs it with
:func:`vegplan.bench.run_bench` (which spreads the runs: local processes or a Dask cluster),
shows a progress bar, draws the pictures (:mod:`vegplan.plot.bench`) and prints the table.
:func:`main` runs ``bench`` and ``generate`` on their own.

Exit status of ``bench``: 0 when every run of the sweep is recorded (runs that crashed or timed
out are recorded outcomes), 1 when some were lost with their worker (run the command again), 2
for a user error, 130 when interrupted (what finished is kept; run the command again to resume).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from .._json import strict_json
from ..errors import VegplanError
from .common import ExitCode, positive_arg

if TYPE_CHECKING:
    from ..bench import BenchResult, RunRecord

__all__ = ["add_parser", "add_parsers", "main", "cmd_bench"]

log = logging.getLogger("vegplan")

# a sweep with runs lost to a worker is incomplete (1): run it again to finish it
EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INTERRUPTED = (ExitCode.OK, ExitCode.NO_PATH, ExitCode.USAGE_ERROR,
                                                         ExitCode.INTERRUPTED)


class _Bar:
    """:class:`vegplan.bench.BenchProgress` as a tqdm bar on stderr (runs done of the runs to
    execute, the rate, the time left, the failures), with a line per crash."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.bar: Any = None
        self.failures = 0

    def retrying(self, runs: int) -> None:
        if not self.quiet:
            print(f"vegplan bench: running {runs} crashed or timed-out runs again", file=sys.stderr)

    def started(self, todo: int, skipped: int, store: Path) -> None:
        from tqdm import tqdm

        if skipped and not self.quiet:
            print(f"vegplan bench: {skipped} of {todo + skipped} runs already in {store}; running the other {todo}",
                  file=sys.stderr)
        self.bar = tqdm(total=todo, unit="run", desc="vegplan bench", disable=self.quiet, file=sys.stderr,
                        dynamic_ncols=True, smoothing=0.1)

    def recorded(self, record: RunRecord) -> None:
        self.failures += record.status in ("crashed", "timeout")
        self.bar.set_postfix(failures=self.failures, refresh=False)
        self.bar.update(1)
        if record.status == "crashed" and not self.quiet:
            k = record.key
            self.bar.write(f"  crashed: {k.scenario} {k.label} seed {k.seed}: {record.error}")

    def stopped(self) -> None:
        if self.bar is not None:
            self.bar.close()


_OUTPUTS = {"campaign": ("campaign.sqlite", "campaign.csv", "campaign.json"),
            "query": ("results.sqlite", "runs.csv", "summary.csv", "summary.json"),
            "mission": ("results.sqlite", "runs.csv", "summary.csv", "summary.json")}
"""The files a bench of each mode writes into ``--out`` (the pictures of a sweep apart)."""


def _names(text: str | None) -> tuple[str, ...]:
    return tuple(n.strip() for n in (text or "").split(",") if n.strip())


def cmd_bench(args: argparse.Namespace) -> int:
    """Run (or resume) a sweep or a campaign, then print its table and draw its pictures."""
    from .._io import check_output_path
    from ..bench import BenchError, BenchInterrupted, checked_request, load_scenarios, parse_planners, run_bench
    from ..bench.request import BenchRequest

    if args.jobs < 1:  # the arguments first, before any scenario loads (run_bench checks them too)
        raise BenchError(f"--jobs must be >= 1, got {args.jobs}")
    out = Path(args.out)
    check_output_path(args.out, "--out", folder=True, error=BenchError)  # the name given: "" is no folder
    for name in _OUTPUTS[args.mode] + (() if args.no_plot or args.mode != "campaign" else ("campaign-regret.png",)):
        check_output_path(out / name, "--out", folder=False, error=BenchError)  # each file, before any run
    planners = parse_planners(args.planners, args.option)
    BenchRequest(("-",), planners, mode="query").check_planner_options()  # every mode's, before a scenario loads
    scenarios = load_scenarios(args.scenario)
    request = checked_request(scenarios, planners, mode=args.mode,
                              seeds=args.seeds, pairs=args.pairs, baselines=_names(args.baselines),
                              simulator=args.sim, learners=_names(args.learners))
    setup = " ".join(["vegplan", *sys.argv[1:]]) if args.command_line is None else args.command_line
    try:
        result = run_bench(request, out, scenarios=scenarios, jobs=args.jobs, cluster=args.cluster,
                           cluster_timeout_s=args.cluster_timeout, time_limit_s=args.time_limit,
                           sim_time_limit_s=args.sim_time_limit, retry_failed=args.retry_failed, setup=setup,
                           progress=_Bar(args.quiet or args.json))
    except BenchInterrupted as e:
        print(f"vegplan bench: interrupted; {e.recorded} runs are in {e.store}: run the same command "
              f"again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if request.mode == "campaign":
        return _show_campaign(args, result)
    pictures: list[Path] = []
    if not args.no_plot:
        from ..plot.bench import plot_sweep

        pictures = plot_sweep(out, result.records, scenarios)
    _show_sweep(args, result, pictures)
    return EXIT_OK if result.complete else EXIT_INCOMPLETE


def _show_sweep(args: argparse.Namespace, result: BenchResult, pictures: Sequence[Path]) -> None:
    """Print a sweep's summary: JSON, or the table and where the files are."""
    from ..bench.report import format_table

    if args.json:
        sys.stdout.write(strict_json({"sweep": result.info, "summary": result.summary}) + "\n")
        return
    res, out = result.sweep, result.out_dir
    assert res is not None  # a sweep's result
    print(format_table(result.summary))
    print(f"\n{res.executed} runs executed ({res.failed} crashed or timed out), {res.skipped} already recorded"
          + (f", {res.lost} lost (run again)" if res.lost else "") + f", {result.wall_s:.1f} s wall")
    print(f"results   {result.store}\ntables    {out / 'summary.csv'}, {out / 'runs.csv'}, {out / 'summary.json'}")
    print(f"OMPL logs {', '.join(str(p) for p in result.ompl_logs)}  (ompl_benchmark_statistics LOG... -d arena.db)")
    if pictures:
        print(f"pictures  {', '.join(str(p) for p in pictures)}")


def _show_campaign(args: argparse.Namespace, result: BenchResult) -> int:
    """Draw a campaign's picture and print its summary (JSON, or a Markdown table)."""
    picture = None
    if not args.no_plot:
        from ..plot.bench import plot_campaign

        picture = result.out_dir / "campaign-regret.png"
        plot_campaign(picture, result.rows)
    if args.json:
        sys.stdout.write(strict_json({"summary": result.summary}) + "\n")
        return EXIT_OK
    print("| learner | mission | campaigns | median regret | worst regret | measurements | bounds |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in result.summary:
        print(f"| {r['learner']} | {r['mission']} | {r['campaigns']} | {r['median_regret']:.3f} | "
              f"{r['worst_regret']:.3f} | {r['measurements']:.1f} | {r['bounds']:.1f} |")
    info = result.info
    print(f"\n{len(result.rows)} missions of {len(info['learners'])} learners x {info['seeds']} seeds, "
          f"{result.wall_s:.1f} s wall")
    files = result.tables
    print(f"tables    {files[0]}, {files[1]}" + (f"\npicture   {picture}" if picture else ""))
    return EXIT_OK


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``bench`` to the ``vegplan`` subparsers."""
    from ..bench.request import MODES

    b: argparse.ArgumentParser = sub.add_parser(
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
    b.add_argument("--mode", choices=MODES, default="query",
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
    b.add_argument("--time-limit", type=positive_arg(float, "--time-limit"), default=None, metavar="S",
                   help="wall-clock seconds a run may take before it is killed and recorded as a timeout "
                        "(default 60 in query mode, 600 in mission mode)")
    b.add_argument("--sim-time-limit", type=positive_arg(float, "--sim-time-limit"), default=600.0, metavar="S",
                   help="mission mode: simulated seconds before a mission gives up (default 600)")
    b.add_argument("--out", default="bench-results", metavar="DIR",
                   help="folder of results.sqlite, the tables, OMPL logs and pictures (default bench-results)")
    b.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="J",
                   help=f"local worker processes (default: the CPU count, {os.cpu_count() or 1})")
    b.add_argument("--cluster", metavar="ADDR", help="run on a Dask distributed scheduler (tcp://host:port) "
                   "instead of local processes (pip install 'vegplan[cluster]')")
    b.add_argument("--cluster-timeout", type=positive_arg(float, "--cluster-timeout"), default=10.0,
                   help=argparse.SUPPRESS)
    b.add_argument("--retry-failed", action="store_true", help="run the recorded crashed or timed-out runs again")
    b.add_argument("--no-plot", action="store_true", help="write no pictures")
    b.add_argument("--json", action="store_true", help="print the summary as JSON instead of the table")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_bench, command_line=None)
    return b


def add_parsers(subparsers: Any) -> None:
    """Add ``bench`` and ``generate`` to the ``vegplan`` command line's subparsers."""
    from .generate import add_parser as add_generate

    add_parser(subparsers)
    add_generate(subparsers)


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
