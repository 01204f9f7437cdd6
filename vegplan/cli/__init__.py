"""The ``vegplan`` command line: :func:`main` is the console entry point (``vegplan``,
``python -m vegplan``, ``python -m vegplan.cli``).

One module per command, each with ``add_parser(subparsers)`` and a ``cmd_*(args) -> exit code``:

- :mod:`~vegplan.cli.plugins`: ``vegplan plugins``;
- :mod:`~vegplan.cli.scenarios`: ``vegplan scenarios``;
- :mod:`~vegplan.cli.plan`: ``vegplan plan``;
- :mod:`~vegplan.cli.run`: ``vegplan run``;
- :mod:`~vegplan.cli.bench`: ``vegplan bench`` (the sweep itself is :func:`vegplan.bench.run_bench`);
- :mod:`~vegplan.cli.generate`: ``vegplan generate``;
- :mod:`~vegplan.cli.export`: ``vegplan export``;
- :mod:`~vegplan.cli.learn`: ``vegplan learn`` (the learning is :func:`vegplan.bridges.bag.learn_from_bags`);
- :mod:`~vegplan.cli.ros2`: ``vegplan ros2`` (the node is :mod:`vegplan.bridges.ros2`);
- :mod:`~vegplan.cli.common`: what they share: :class:`ExitCode`, the one-line errors, the
  argument types, ``-o key=value`` parsing, the output checks.

The commands parse their arguments, call the library and print; argparse Namespaces stay in
this package.

Exit status: an :class:`ExitCode` (0 ok, 1 no path / goal not reached, 2 user error, 3 internal
error, 4 result computed but an output file not written). Every error is reported on one line on
stderr, without a traceback; ``--debug`` (or ``VEGPLAN_DEBUG=1``) adds the traceback of an
internal error. Subcommands are added by functions taking the subparsers object (see
:data:`COMMANDS`), and :func:`main` gives each of them the same error handling.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import warnings
from typing import Any, Callable, Sequence

from ..errors import VegplanError
from . import bench, export, generate, learn, plan, plugins, ros2, run, scenarios
from .bench import cmd_bench
from .common import (DEBUG_ENV, ExitCode, Parser, Terminated, UsageError, common_options, debug_enabled,
                     debug_traceback, debug_wanted, err, guard_interrupted, interrupt_guard, parse_options, set_debug, show_warning)
from .export import cmd_export
from .generate import cmd_generate
from .learn import cmd_learn
from .plan import cmd_plan
from .plugins import cmd_plugins
from .ros2 import cmd_ros2
from .run import cmd_run
from .scenarios import cmd_scenarios

__all__ = ["main", "build_parser", "COMMANDS", "ExitCode", "UsageError", "parse_options", "cmd_plugins",
           "cmd_scenarios", "cmd_plan", "cmd_run", "cmd_bench", "cmd_generate", "cmd_export", "cmd_learn", "cmd_ros2"]

log = logging.getLogger("vegplan")


def _add_bench(sub: Any) -> None:
    common_options(bench.add_parser(sub), top=False)  # -v and --debug after the command's own options


def _add_generate(sub: Any) -> None:
    common_options(generate.add_parser(sub), top=False)


def _add_export(sub: Any) -> None:
    common_options(export.add_parser(sub), top=False)


COMMANDS: list[Callable[[Any], Any]] = [plugins.add_parser, scenarios.add_parser, plan.add_parser, run.add_parser,
                                        _add_bench, _add_generate, _add_export, learn.add_parser,
                                        ros2.add_parser]
"""The functions adding each subcommand to the subparsers object, in ``--help`` order."""


def _handlers() -> dict[str, Callable[[argparse.Namespace], int]]:
    """What each subcommand runs, read from this package when the parser is built: replacing
    ``vegplan.cli.cmd_run`` (a test, an application embedding the command line) replaces what
    ``vegplan run`` does."""
    return {"plugins": cmd_plugins, "scenarios": cmd_scenarios, "plan": cmd_plan, "run": cmd_run,
            "bench": cmd_bench, "generate": cmd_generate, "export": cmd_export, "learn": cmd_learn,
            "ros2": cmd_ros2}


_EPILOG = """\
exit status: 0 ok, 1 no path / goal not reached, 2 user error, 3 internal error,
4 result printed but an output file not written

in Python: vegplan (cost model, scenarios, costmaps, make_planner), vegplan.mission
(run_mission, iter_mission), vegplan.bench, vegplan.bridges (Nav2, MCAP), vegplan.plot"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser: every function of :data:`COMMANDS` adds its subcommand."""
    p = Parser(prog="vegplan", description="Plan a ground robot's path through vegetation.",
               formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EPILOG)
    common_options(p, top=True)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    for name, func in _handlers().items():
        if name in sub.choices:
            sub.choices[name].set_defaults(func=func)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns an :class:`ExitCode`.

    Whatever happens, the user sees at most one line per problem on stderr: user errors exit 2,
    anything unexpected exits 3 naming the exception (with the traceback under ``--debug`` or
    ``VEGPLAN_DEBUG=1``), an interrupt 130.
    """
    try:
        return _guarded(list(sys.argv[1:] if argv is None else argv))
    except KeyboardInterrupt as e:  # one that came before the guard was in place, or after it
        err("terminated" if isinstance(e, Terminated) else "interrupted")
        return ExitCode.TERMINATED if isinstance(e, Terminated) else ExitCode.INTERRUPTED


def _guarded(argv: list[str]) -> int:
    """:func:`main` with the interrupt guard and the error reports in place."""
    set_debug(debug_wanted(argv))
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        # as Python's own default filters: a file left to the collector is a developer's
        # diagnostic, and an import an interrupt broke half-way leaves some (while it unwinds)
        warnings.simplefilter("ignore", ResourceWarning)
        warnings.showwarning = show_warning
        try:
            with interrupt_guard() as guard:
                code = int(_main(argv))
            if guard.interrupted:  # an interrupt swallowed on its way (see check_interrupted)
                raise Terminated if guard.terminated else KeyboardInterrupt
            return code
        except KeyboardInterrupt as e:  # SIGINT, or SIGTERM (Terminated): cleaned up on the way here
            err("terminated" if isinstance(e, Terminated) else "interrupted")
            return ExitCode.TERMINATED if isinstance(e, Terminated) else ExitCode.INTERRUPTED
        except BrokenPipeError:  # the reader of stdout went away (`vegplan plugins | head -1`)
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            return ExitCode.OK
        except VegplanError as e:
            err(f"error: {e}")
            return ExitCode.USAGE_ERROR
        except BaseException as e:  # a bug (ours or a plugin's): one line, the traceback with --debug
            how = guard_interrupted()
            if how:  # an interrupt broke an import half-way (numpy's ImportError): not a bug
                err(how)
                return ExitCode.TERMINATED if how == "terminated" else ExitCode.INTERRUPTED
            err(f"internal error: {type(e).__name__}: {e} (a bug in vegplan or a plugin"
                + ("" if debug_enabled() else f"; --debug or {DEBUG_ENV}=1 shows the traceback") + ")")
            debug_traceback(e)
            return ExitCode.INTERNAL_ERROR


def _main(argv: list[str]) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version: argparse exits after printing
        return int(e.code or 0) if isinstance(e.code, int) or e.code is None else ExitCode.USAGE_ERROR
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose or 0, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    return int(args.func(args))
