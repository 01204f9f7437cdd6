"""The ``vegplan`` command's entry point: :func:`main`, which runs :func:`vegplan.cli.main`.

Importing the package and its command line (logging, typing, the commands, argparse) takes tens
of milliseconds before :func:`vegplan.cli.main` puts its interrupt guard in place. This module,
a package of its own so that the console script imports it before ``vegplan`` itself, importing
nothing but :mod:`os`, :mod:`signal` and :mod:`sys`, puts a handler in place at once: an interrupt (Ctrl-C, SIGINT) or a
SIGTERM in that window ends the command quietly, ``vegplan: interrupted`` and exit 130 (143 for
SIGTERM), with no traceback; nothing has been written yet. After the command, while the
interpreter shuts down, an interrupt is ignored.
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["main"]


def _quiet_exit(signum: int, frame: object) -> None:
    try:
        os.write(2, b"vegplan: terminated\n" if signum == signal.SIGTERM else b"vegplan: interrupted\n")
    finally:
        os._exit(128 + signum)


_quiet_exit._vegplan_placeholder = True  # type: ignore[attr-defined]  # vegplan.cli's guard replaces it


def _install() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            if signal.getsignal(sig) in (signal.default_int_handler, signal.SIG_DFL):
                signal.signal(sig, _quiet_exit)
        except (ValueError, OSError):  # not the main thread
            pass


def main() -> int:
    """Run ``vegplan`` with :data:`sys.argv`; returns the exit status."""
    _install()
    from vegplan.cli import main as cli_main

    code = 128 + signal.SIGINT
    try:  # the command's guard replaces the handlers while it runs, and puts them back after
        code = int(cli_main())
    finally:
        _on_the_way_out(code)
    if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
        # cleaned up already (finally blocks, closed generators); leave now, with this status: an
        # interrupt caught inside C code that runs Python source (PyRun_String) makes CPython kill
        # itself with SIGINT at exit otherwise, whatever the status
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    return code


def _on_the_way_out(code: int) -> None:
    """The command is over (its outputs written or cleaned up): a signal now ends the process at
    once with the command's status, with no traceback from the interpreter's shutdown."""
    def leave(signum: int, frame: object) -> None:
        os._exit(code)

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            if signal.getsignal(sig) is _quiet_exit:
                signal.signal(sig, leave)
        except (ValueError, OSError):
            pass


_install()  # at import: the console script imports this module before it calls main


if __name__ == "__main__":
    sys.exit(main())
