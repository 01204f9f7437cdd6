"""``vegplan plan``: one plan on a scenario's initial costmap (exit 1 when there is no path)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from .common import (EXIT_NO_PATH, EXIT_OK, UsageError, add_command, check_plugin_options, check_png, parse_options,
                     print_json, report_outputs, seed_arg, write_output)

__all__ = ["add_parser", "cmd_plan"]


def cmd_plan(args: argparse.Namespace) -> int:
    """Draw the instance costs from the beliefs with ``--seed``, plan once, print the result."""
    from .._io import check_outputs, inputs_read
    from ..beliefs import BeliefDB, InstanceCosts, warn_unknown_types
    from ..costmap import costmap_for
    from ..plugins.planner import warm_up
    from ..registry import checked_plan_result, get_registry, make_planner
    from ..scenario import load_scenario

    plot = check_png(args.plot)
    options = parse_options(args.option)
    entry = get_registry().planner(args.planner)
    if "seeded" in entry.spec.capabilities:
        options.setdefault("seed", args.seed)  # one seed for the whole run
    check_plugin_options("-o", "planner", args.planner, options)  # before the scenario loads
    with inputs_read() as inputs:  # the scenario and its files, the belief file: --plot may name none
        scenario = load_scenario(args.scenario)
        loaded = BeliefDB.load(args.beliefs) if args.beliefs else None
    if plot is not None:
        check_outputs({"--plot": args.plot}, inputs=inputs, error=UsageError)
    beliefs = scenario.prior_beliefs()
    if loaded is not None:
        warn_unknown_types(loaded, scenario.types, args.beliefs)
        beliefs = beliefs.merged(loaded)
    planner = make_planner(args.planner, **options)
    warm_s = warm_up(planner)
    import numpy as np

    rng = np.random.default_rng(args.seed)
    state = InstanceCosts.draw(beliefs, scenario.obstacle_types(), rng)
    cm = costmap_for(scenario, state)
    result = checked_plan_result(planner.plan(cm.field, scenario.start, scenario.goal), args.planner)
    failures: list[tuple[str, BaseException]] = []
    if plot is not None:
        from ..plot.mission import plot_plan

        title = (f"{scenario.name}: {args.planner}, {result.status.value}, "
                 f"cost {result.cost:.2f}, length {result.length:.2f} m")
        failed_plot = write_output("--plot", lambda: plot_plan(plot, scenario, cm.field,
                                                                [(args.planner, result.path)], title=title))
        if failed_plot is not None:
            failures.append(("--plot", failed_plot))
    if args.json:
        print_json({**result.to_dict(), "warm_up_s": warm_s})
    else:
        cost = f"{result.cost:.4f}" if math.isfinite(result.cost) else "inf"
        print(f"scenario   {scenario.name}\nplanner    {args.planner}\nstatus     {result.status.value}\n"
              f"cost       {cost}\nlength     {result.length:.3f} m\nexpansions {result.expansions}\n"
              f"time       {result.time_s * 1000:.2f} ms (JIT warm-up apart: {warm_s * 1000:.0f} ms)")
        if plot is not None and not failures:
            print(f"picture    {plot}")
    sys.stdout.flush()
    return report_outputs(failures, EXIT_OK if result.ok else EXIT_NO_PATH)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``plan`` to the ``vegplan`` subparsers."""
    pl = add_command(sub, "plan", cmd_plan, "plan once on a scenario's initial costmap")
    pl.add_argument("scenario", help="a built-in scenario name or a scenario .toml file")
    pl.add_argument("--planner", default="astar", help="planner name (see `vegplan plugins`); default astar")
    pl.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="planner option, repeatable (values are JSON literals or strings)")
    pl.add_argument("--seed", type=seed_arg, default=0,
                    help="seed of the initial cost draws, and of a seeded planner unless -o seed= is given "
                         "(an integer in [0, 2**63), default 0)")
    pl.add_argument("--beliefs", metavar="FILE", help="a belief database (JSON) to start from instead of the priors")
    pl.add_argument("--json", action="store_true", help="print the result as one JSON object")
    pl.add_argument("--plot", metavar="FILE.png", help="save a picture of the costmap and path")
    return pl
