"""What every ``vegplan`` subcommand shares: the exit status (:class:`ExitCode`), the one-line
error report, the argument types, ``-o key=value`` parsing, the output-file checks, the ``-v`` /
``--debug`` options and the interrupt guard.

Each command module of :mod:`vegplan.cli` (``plugins``, ``scenarios``, ``plan``, ``run``,
``bench``, ``generate``, ``export``) imports this module; none imports another command.
"""

from __future__ import annotations

import argparse
import enum
import json
import logging
import math
import os
import signal
import sys
import traceback
from pathlib import Path
from typing import Any, Callable, Literal, Mapping, Sequence

from ..errors import OutputFileError, VegplanError
from ..specs import parse_option_value

__all__ = ["interrupt_guard", "guard_interrupted", "check_interrupted", "Terminated", "ExitCode", "EXIT_OK", "EXIT_NO_PATH", "EXIT_USAGE",
           "EXIT_INTERNAL", "EXIT_OUTPUT", "UsageError", "DEBUG_ENV", "Parser", "one_line", "err", "seed_arg",
           "port_arg", "seconds_arg", "positive_arg", "parse_options", "check_plugin_options", "learner_arguments", "check_png", "write_output", "report_outputs", "map_learnt_lines", "print_json", "common_options",
           "add_command", "debug_wanted", "set_debug", "debug_enabled", "debug_traceback", "show_warning"]

log = logging.getLogger("vegplan")

DEBUG_ENV = "VEGPLAN_DEBUG"
"""Set to a non-empty value other than ``0`` to print the traceback of an internal error."""


class ExitCode(enum.IntEnum):
    """The exit status of ``vegplan`` (as pytest's ``ExitCode``)."""

    #: The command succeeded: ``plan`` found a path, ``run`` reached the goal.
    OK = 0
    #: The command ran and the answer is no: ``plan`` found no path (or the start or goal is
    #: invalid), ``run`` did not reach the goal (no path, stuck, time limit).
    NO_PATH = 1
    #: A user error (bad option, unknown name, malformed or unreadable file): one line on stderr,
    #: nothing computed, nothing written.
    USAGE_ERROR = 2
    #: An internal error: an exception vegplan (or a plugin) did not expect, i.e. a bug. One line
    #: naming the exception; ``--debug`` or ``VEGPLAN_DEBUG=1`` adds the traceback.
    INTERNAL_ERROR = 3
    #: The result was computed and printed, but an output file (the ``--plot`` picture, the
    #: ``--beliefs`` write-back) could not be written; the message names the file. Takes
    #: precedence over ``NO_PATH`` (the printed result says whether a path was found).
    OUTPUT_ERROR = 4
    #: Interrupted (Ctrl-C, SIGINT).
    INTERRUPTED = 130
    #: Terminated (SIGTERM: what systemd, docker and ``ros2 launch`` send), cleaned up as an
    #: interrupt is.
    TERMINATED = 143


EXIT_OK, EXIT_NO_PATH, EXIT_USAGE = ExitCode.OK, ExitCode.NO_PATH, ExitCode.USAGE_ERROR
EXIT_INTERNAL, EXIT_OUTPUT = ExitCode.INTERNAL_ERROR, ExitCode.OUTPUT_ERROR


class UsageError(VegplanError):
    """A command-line mistake."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose mistakes are one-line :class:`UsageError` s (not usage + error)."""

    def error(self, message: str) -> Any:
        # the top-level parser is "vegplan", which the error line already starts with
        where = "" if self.prog == "vegplan" else f"{self.prog}: "
        raise UsageError(f"{where}{message} (see {self.prog} --help)")


def one_line(text: str) -> str:
    """``text`` on one line, its runs of white space as single spaces."""
    return " ".join(str(text).split())


def err(msg: str) -> None:
    """Write ``vegplan: MSG`` on one line of stderr."""
    sys.stderr.write(f"vegplan: {one_line(msg)}\n")
    sys.stderr.flush()


def seed_arg(text: str) -> int:
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {text!r}") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {text}")
    return v


def port_arg(text: str) -> int:
    """A TCP port: an integer in [0, 65535] (0: any free port)."""
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a TCP port, an integer in [0, 65535], got {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port, an integer in [0, 65535], got {text}")
    return v


def seconds_arg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive, finite number of seconds, got {text!r}")
    return v


def positive_arg(kind: Callable[[str], float], what: str) -> Callable[[str], Any]:
    """An argparse type: a positive, finite number read by ``kind`` (``int``, ``float``), its
    mistakes naming ``what`` (the option)."""
    def conv(s: str) -> Any:
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, got {s!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{what} must be > 0, got {s!r}")
        return v
    return conv


def parse_options(pairs: Sequence[str]) -> dict[str, Any]:
    """``["key=value", ...]`` to a dict; values are JSON literals where they parse (``3``,
    ``0.5``, ``true``, ``"text"``), else plain strings."""
    out: dict[str, Any] = {}
    for item in pairs:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise UsageError(f"option {item!r} must look like key=value")
        out[key] = parse_option_value(raw)
    return out


def check_plugin_options(flag: str, kind: Literal["planner", "simulator", "learner"], name: str,
                         options: dict[str, Any]) -> dict[str, Any]:
    """``options`` of the installed ``kind`` ``name`` checked against its option table before
    anything runs; a refusal is a :class:`UsageError` naming the flag and the item
    (``-o self=1: planner 'astar' has no option 'self'; ...``)."""
    from ..errors import PluginOptionError
    from ..registry import get_registry

    reg = get_registry()
    for key, value in options.items():  # one at a time, so that the message names the item given
        try:
            reg.check_options(kind, name, {key: value})
        except PluginOptionError as e:
            shown = value if isinstance(value, str) else json.dumps(value, default=repr)
            raise UsageError(f"{flag} {key}={shown}: {e}") from None
    try:
        reg.check_options(kind, name, options)  # the presets with them
    except PluginOptionError as e:
        raise UsageError(f"{flag}: {e}") from None
    return options


def learner_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--learner NAME`` (default the default learner) and ``--learner-option KEY=VALUE``
    (repeatable), which :func:`checked_learner_options` reads."""
    from ..learners.base import DEFAULT_LEARNER

    parser.add_argument("--learner", default=DEFAULT_LEARNER, help=f"the learner (default {DEFAULT_LEARNER})")
    parser.add_argument("--learner-option", action="append", default=[], metavar="KEY=VALUE",
                        help="an option of the learner (repeatable)")


def checked_learner_options(args: argparse.Namespace) -> dict[str, Any]:
    """``--learner-option`` values of ``args.learner`` (the default learner when None), checked
    against its option table before any file is read."""
    from ..learners.base import DEFAULT_LEARNER

    return check_plugin_options("--learner-option", "learner", args.learner or DEFAULT_LEARNER,
                                parse_options(args.learner_option))


def read_scenario_and_beliefs(scenario: str, beliefs: str | None, outputs: dict[str, str],
                              inputs: Sequence[tuple[str, str]] = ()) -> tuple[Any, Any]:
    """The scenario and the ``--beliefs`` file (a :class:`~vegplan.beliefstore.SharedBeliefFile`,
    or None without one), read with every output checked before, between and after: no output may
    name an input (``inputs``, the scenario and its files, the belief file), and only ``--beliefs``
    may name the belief file it rewrites. A refusal is a :class:`UsageError`."""
    from .._io import check_outputs, inputs_read
    from ..beliefstore import SharedBeliefFile
    from ..scenario import load_scenario

    rewrites = {"--beliefs": "belief file"}
    check_outputs(outputs, inputs=inputs, rewrites=rewrites, error=UsageError)
    with inputs_read() as read:  # the scenario and its files, the belief file
        loaded = load_scenario(scenario)
        check_outputs(outputs, inputs=[*inputs, *read], rewrites=rewrites, error=UsageError)
        shared = SharedBeliefFile.open(beliefs) if beliefs is not None else None
    check_outputs(outputs, inputs=[*inputs, *read], rewrites=rewrites, error=UsageError)
    return loaded, shared


def check_png(path: str | None) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if "\0" in path:
        raise UsageError(f"--plot {path!r}: a file name cannot contain a NUL byte")
    if p.suffix.lower() != ".png":
        raise UsageError(f"--plot {path}: the picture is written as PNG; give a file name ending in .png")
    from .._io import check_output_path

    check_output_path(path, "--plot", folder=False, error=UsageError)  # names the system takes, ...
    if not p.parent.is_dir():
        raise UsageError(f"--plot {path}: folder {p.parent} does not exist")
    if p.is_dir():
        raise UsageError(f"--plot {path}: is a folder")
    return p


def write_output(what: str, write: Callable[[], object]) -> BaseException | None:
    """Run ``write`` (a picture, a belief file); its failure is returned, to be reported after the
    result is printed."""
    try:
        write()
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:
        log.debug("%s failed", what, exc_info=True)
        return e
    return None


def report_outputs(failures: Sequence[tuple[str, BaseException]], code: int) -> int:
    """Report the output failures (after the result was printed) and the exit code they give."""
    for what, e in failures:
        if isinstance(e, OSError):
            err(f"error: {what}: {e}" if isinstance(e, OutputFileError) else
                 f"error: {what}: cannot write {e.filename or ''}: {e.strerror or e}")
        else:
            err(f"internal error: {what} failed: {type(e).__name__}: {e}")
            debug_traceback(e)
    if any(not isinstance(e, OSError) for _, e in failures):
        return ExitCode.INTERNAL_ERROR
    return ExitCode.OUTPUT_ERROR if failures else code


def map_learnt_lines(m: Mapping[str, Any]) -> list[str]:
    """The lines ``vegplan run`` and ``vegplan learn`` print on where the map was found wrong
    (:func:`vegplan.mission.events.map_learnt`); none when the beliefs say nothing of it."""
    out = []
    n, held, apart = m["resistance_cells"], m["held_cells"], m["apart"]
    if n:
        lethal = f", {held} of them lethal (the robot was held there)" if held else ""
        out.append(f"map learnt    {n} resistance cell{'' if n == 1 else 's'} where no mapped vegetation explains "
                   f"a slowdown{lethal}")
    if apart:
        shown = [f"{k} ({v['type']} on the map) {v['cost']:.1f}" for k, v in list(apart.items())[:5]]
        more = f", and {len(apart) - 5} more" if len(apart) > 5 else ""
        out.append(f"learnt apart  {len(apart)} obstacle{' unlike its' if len(apart) == 1 else 's unlike their'} "
                   f"mapped type: " + ", ".join(shown) + more)
    return out


def print_json(obj: Any) -> None:
    """``obj`` on stdout as strict JSON (non-finite floats as ``null``, :mod:`vegplan._json`)."""
    from .._json import strict_json

    sys.stdout.write(strict_json(obj, indent=2) + "\n")


def common_options(parser: argparse.ArgumentParser, top: bool) -> None:
    """``-v`` and ``--debug``, accepted before or after the subcommand."""
    d: dict[str, Any] = {} if top else {"default": argparse.SUPPRESS}
    parser.add_argument("-v", "--verbose", action="count", help="more log output (-vv for debug)",
                        **({"default": 0} if top else d))
    parser.add_argument("--debug", action="store_true", help=f"print the traceback of an internal error "
                        f"(or set {DEBUG_ENV}=1)", **({"default": False} if top else d))


def add_command(sub: Any, name: str, func: Callable[[argparse.Namespace], int], help: str) -> argparse.ArgumentParser:
    """Add subcommand ``name`` running ``func(args) -> exit code``, with the common options."""
    sp: argparse.ArgumentParser = sub.add_parser(name, help=help, description=help)
    common_options(sp, top=False)
    sp.set_defaults(func=func)
    return sp


def debug_wanted(argv: Sequence[str]) -> bool:
    env = os.environ.get(DEBUG_ENV, "")
    if env and env.strip().lower() not in ("0", "false", "no"):
        return True
    for a in argv:
        if a == "--":
            break
        if a == "--debug":
            return True
    return False


_DEBUG = False


def set_debug(on: bool) -> None:
    """Print the traceback of internal errors from now on (``--debug``)."""
    global _DEBUG
    _DEBUG = bool(on)


def debug_enabled() -> bool:
    """Whether ``--debug`` (or ``VEGPLAN_DEBUG``) is in force."""
    return _DEBUG


def debug_traceback(e: BaseException) -> None:
    if _DEBUG:
        traceback.print_exception(e, file=sys.stderr)


def show_warning(message: Any, category: type[Warning], filename: str, lineno: int, file: Any = None,
                  line: str | None = None) -> None:
    sys.stderr.write(f"vegplan: warning: {one_line(str(message))}\n")


class Terminated(KeyboardInterrupt):
    """SIGTERM taken while :func:`interrupt_guard` was in place: raised where the program is,
    as an interrupt is, so that every temporary file and half-written output is cleaned up on
    the way out (``finally`` blocks, generators closed); the command exits 143."""


class _Interrupts:
    """Interrupts (SIGINT, SIGTERM) taken while :func:`interrupt_guard` was in place, and the
    process that placed it (a child forked since dies of SIGTERM as before)."""

    count = 0
    terminated = False
    pid = 0


def _on_interrupt(signum: int, frame: Any) -> None:
    if signum == signal.SIGTERM and os.getpid() != _Interrupts.pid:  # a forked worker: the default, at once
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    _Interrupts.count += 1
    if signum == signal.SIGTERM:
        _Interrupts.terminated = True
        raise Terminated
    raise KeyboardInterrupt


def check_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if an interrupt came and was swallowed on its way.

    Python raises an interrupt where the main thread happens to be; when that is a callback from
    C (numba's compiler calls back into Python through ctypes), the exception is printed as
    "ignored" and lost, and the command would run on. Long loops call this at safe points.
    """
    if _Interrupts.count:
        raise Terminated if _Interrupts.terminated else KeyboardInterrupt


def _replaceable(handler: Any, default: Any) -> bool:
    """Whether the guard may take ``handler``'s place: the default, or the ``vegplan`` script's
    start-up handler (:mod:`vegplan_entry`)."""
    return handler is default or handler == default or bool(getattr(handler, "_vegplan_placeholder", False))


def guard_interrupted() -> str | None:
    """``"terminated"`` (SIGTERM) or ``"interrupted"`` (SIGINT) when one came since the last
    :func:`interrupt_guard` was entered, else None."""
    if not _Interrupts.count:
        return None
    return "terminated" if _Interrupts.terminated else "interrupted"


class interrupt_guard:
    """A context in which SIGINT is counted as well as raised (see :func:`check_interrupted`),
    and SIGTERM too, as :class:`Terminated`; ``interrupted`` (and ``terminated``) tell, on the way
    out, whether one came. The previous handlers are restored after; a signal that was ignored
    (``SIG_IGN``) or has a handler of the application's stays so."""

    def __enter__(self) -> "interrupt_guard":
        _Interrupts.pid = os.getpid()
        _Interrupts.terminated = False
        _Interrupts.count = 0
        self._previous_term: Any = None
        try:
            if _replaceable(signal.getsignal(signal.SIGTERM), signal.SIG_DFL):
                self._previous_term = signal.signal(signal.SIGTERM, _on_interrupt)
        except ValueError:  # not the main thread
            self._previous_term = None
        self._previous = signal.getsignal(signal.SIGINT)
        self._unraisable = sys.unraisablehook
        previous_hook = self._unraisable

        def hook(u: Any) -> None:  # the swallowed interrupt: counted, not printed as "ignored"
            if not (isinstance(u.exc_type, type) and issubclass(u.exc_type, KeyboardInterrupt)):
                previous_hook(u)

        sys.unraisablehook = hook
        self._excepthook = sys.excepthook
        previous_excepthook = self._excepthook

        def excepthook(kind: Any, value: Any, tb: Any) -> None:  # C code that prints what it runs (PyErr_Print)
            if not (isinstance(kind, type) and issubclass(kind, KeyboardInterrupt)):
                previous_excepthook(kind, value, tb)

        sys.excepthook = excepthook
        if _replaceable(self._previous, signal.default_int_handler):
            try:
                signal.signal(signal.SIGINT, _on_interrupt)
            except ValueError:  # not the main thread: leave Python's handler alone
                self._previous = None
        else:
            self._previous = None
        return self

    @property
    def interrupted(self) -> bool:
        return _Interrupts.count > 0

    @property
    def terminated(self) -> bool:
        return _Interrupts.terminated

    def __exit__(self, *exc: object) -> None:
        sys.unraisablehook = self._unraisable
        sys.excepthook = self._excepthook
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        if self._previous_term is not None:
            signal.signal(signal.SIGTERM, self._previous_term)
