"""The old home of the ``vegplan bench`` and ``vegplan generate`` commands, now
:mod:`vegplan.cli.bench` and :mod:`vegplan.cli.generate`; kept so that ``python -m
vegplan.bench.cli bench ...`` and ``from vegplan.bench.cli import main`` still work.

Part of the command line, not of :mod:`vegplan.bench`: nothing in the library imports it.
"""

from __future__ import annotations

import sys

from ..cli.bench import add_parsers, cmd_bench, main
from ..cli.generate import MAX_GENERATE_COUNT, cmd_generate

__all__ = ["add_parsers", "main", "cmd_bench", "cmd_generate", "MAX_GENERATE_COUNT"]

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
