"""The old home of the ``vegplan export`` command, now :mod:`vegplan.cli.export`; kept so that
``from vegplan.bridges.cli import main`` still works.

Part of the command line, not of :mod:`vegplan.bridges`: nothing in the library imports it.
"""

from __future__ import annotations

import sys

from ..cli.export import add_parsers, cmd_export, main

__all__ = ["add_parsers", "cmd_export", "main"]

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
